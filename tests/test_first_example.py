"""Tests of r50lib.first_example: the closed form against two independent solvers, its
limits, and the flights against the closed form's steady states."""

import control
import numpy as np
import pytest
import sympy as sp

from r50lib import first_example, riccati

POINTS = [(5.0, 1.0, 1.0), (0.01, 0.01, 0.01), (0.3, 4.0, 0.25), (20.0, 0.5, 3.0)]


@pytest.fixture(scope="module")
def form():
    return first_example.closed_form()


def test_the_closed_form_solves_the_are_exactly(form):
    # eq. (32) written out here, not taken from the package
    Q, R = form.q * sp.eye(2), sp.Matrix([[form.r]])
    residual = Q + form.P * form.A + form.A.T * form.P - form.P * form.B * R.inv() * form.B.T * form.P
    assert residual.applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert len(form.solutions) == 4


@pytest.mark.parametrize("eta, q, r", POINTS)
def test_the_closed_form_is_what_care_and_control_lqr_compute(form, eta, q, r):
    A, B = first_example.system(eta)
    at = form.at(eta, q, r)
    P_care = riccati.care(A, B, q * np.eye(2), r)
    K_lqr, P_lqr, poles_lqr = control.lqr(A, B, q * np.eye(2), r)
    np.testing.assert_allclose(at["P"], P_care, rtol=1e-9)
    np.testing.assert_allclose(at["P"], P_lqr, rtol=1e-9)
    np.testing.assert_allclose(at["K"], K_lqr, rtol=1e-9)
    # with slycot installed control.lqr takes its poles from SLICOT's Riccati solver (the
    # eigenvalues of the Hamiltonian's Schur form), about 2e-8 from the closed form
    np.testing.assert_allclose(at["poles"], np.sort_complex(poles_lqr), rtol=1e-6)
    np.testing.assert_allclose(at["poles"], np.sort_complex(np.linalg.eigvals(A - B @ K_lqr)),
                               rtol=1e-9)
    # the hand-derived forms of the module docstring
    rho = np.sqrt(q / r)
    np.testing.assert_allclose(at["K"], [[-rho, np.sqrt(rho**2 + 2 * eta * rho)]], rtol=1e-12)


@pytest.mark.parametrize("eta, q, r", POINTS)
def test_the_poles_are_in_the_left_half_plane_and_match_omega_and_zeta(form, eta, q, r):
    at = form.at(eta, q, r)
    assert np.all(at["poles"].real < 0)
    values = {form.eta: eta, form.q: q, form.r: r}
    wn, zeta = float(form.omega_n.subs(values)), float(form.zeta.subs(values))
    np.testing.assert_allclose(np.poly(at["poles"]).real, [1, 2 * zeta * wn, wn**2], rtol=1e-12)
    assert zeta >= 1 / np.sqrt(2)


def test_only_the_positive_definite_solution_stabilizes(form):
    values = {form.eta: 2.0, form.q: 1.0, form.r: 1.0}
    stable = []
    for S in form.solutions:
        closed = np.array((form.A - form.B * form.B.T * S / form.r).subs(values).evalf(), dtype=complex)
        stable.append(bool(np.all(np.linalg.eigvals(closed).real < 0)))
    assert stable == [S == form.P for S in form.solutions]


def test_limits(form):
    eta, rho = form.eta, form.rho
    poles = [form.in_rho(p) for p in form.poles]
    # cheap control (r -> 0, rho -> oo): the slow pole tends to -eta, the fast one to -oo
    assert {sp.limit(p, rho, sp.oo) for p in poles} == {-eta, -sp.oo}
    # eta -> oo: the damping tends to 1/sqrt(2), the natural frequency grows without bound
    assert sp.limit(form.zeta, eta, sp.oo) == 1 / sp.sqrt(2)
    assert sp.limit(form.omega_n, eta, sp.oo) == sp.oo
    # eta -> 0: one pole tends to 0 (the error loop opens), the other to -rho
    assert {sp.simplify(sp.limit(p, eta, 0)) for p in poles} == {0, -rho}
    # the gain and the poles depend on eta and q/r only
    assert form.in_rho(form.K).free_symbols == {eta, rho}


def test_a_step_settles_and_a_ramp_lags_by_the_closed_form(form):
    eta, q, r = 1.0, 1.0, 1.0
    t = np.linspace(0.0, 30.0, 3001)
    step = first_example.response(eta, q, r, t, np.ones_like(t))
    assert abs(step.error[-1]) < 1e-6 and abs(step.v[-1]) < 1e-6
    ramp = first_example.response(eta, q, r, t, 2.0 * t)
    lag = 2.0 * float(form.ramp_lag.subs({form.eta: eta, form.q: q, form.r: r}))
    assert ramp.error[-1] == pytest.approx(lag, rel=1e-6)
    assert ramp.v[-1] == pytest.approx(2.0, rel=1e-6)
    # the input obeys the law u = -K [eta (r - y); v] with the closed-form gain
    K = form.at(eta, q, r)["K"].ravel()
    np.testing.assert_allclose(ramp.u, -(K[0] * eta * ramp.error + K[1] * ramp.v), atol=1e-12)


def test_keeping_the_position_leaves_a_mode_no_input_moves():
    A, B = first_example.system(2.0, with_position=True)
    controllability = np.hstack([B, A @ B, A @ A @ B])
    assert np.linalg.matrix_rank(controllability) == 2
    with pytest.raises(ValueError):
        riccati.care(A, B, np.eye(3), 1.0)


def test_validation():
    with pytest.raises(ValueError, match="eta"):
        first_example.system(0.0)
    with pytest.raises(ValueError, match="t must"):
        first_example.response(1, 1, 1, [0.0], [1.0])
    with pytest.raises(ValueError, match="t must"):
        first_example.response(1, 1, 1, [1.0, 2.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="reference"):
        first_example.response(1, 1, 1, [0.0, 1.0], [1.0])
