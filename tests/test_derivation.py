"""Tests of r50lib.derivation: the symbolic steps of eqs. (15)-(33) and the printed forms."""

import numpy as np
import pytest
import sympy as sp

from r50lib import derivation, model, riccati, tracking


def test_stationary_control_zeroes_the_gradient():
    s = derivation.matrix_symbols()
    grad = derivation.control_gradient(s)
    assert grad.subs(s.u, derivation.stationary_control(s)).doit() == sp.ZeroMatrix(*grad.shape)
    # The Hessian of eq. (20) is 1/2 (R + R'), i.e. R for symmetric R.
    hess = derivation.hamiltonian(s).diff(s.u).diff(s.u)
    assert hess.subs(s.R.T, s.R).doit() == s.R


@pytest.mark.slow
@pytest.mark.parametrize("n,m", [(1, 1), (2, 1), (3, 2)])
def test_hjb_residual_vanishes_with_riccati_ode(n, m):
    sys = derivation.concrete_system(n, m)
    assert derivation.hjb_residual(sys) == 0


def test_hjb_residual_before_substitution_is_eq30():
    sys = derivation.concrete_system(2, 1)
    res = derivation.hjb_residual(sys, substitute_riccati=False)
    K_dot = sys.K.diff(sys.t)
    eq30 = (sp.Rational(1, 2) * sys.x.T
            * (K_dot + derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)) * sys.x)[0, 0]
    assert sp.simplify(res - eq30) == 0
    assert res != 0


def test_printed_ansatz_requires_h_to_solve_the_are():
    sys = derivation.concrete_system(2, 1)
    res = derivation.hjb_residual(sys, ansatz="printed")
    are_at_h = (sp.Rational(1, 2) * sys.x.T
                * derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.H) * sys.x)[0, 0]
    assert res != 0
    assert sp.simplify(res - are_at_h) == 0


def test_symmetry_identities():
    sys = derivation.concrete_system(3, 2)
    assert derivation.symmetrization_gap(sys) == 0
    assert derivation.riccati_symmetry_gap(sys) == sp.zeros(3, 3)


def test_printed_eq28_is_ill_formed():
    assert derivation.printed_eq28_last_term().startswith("ShapeError")
    assert derivation.printed_eq28_last_term(3, 3).startswith("ShapeError")
    assert derivation.printed_eq28_last_term(1, 1) == "defined, shape (1, 1)"


def test_scalar_costs_single_integral_is_the_value():
    a, b, q, r = 0.5, 2.0, 3.0, 0.7
    c = derivation.scalar_regulator_costs(a, b, q, r, x0=2)
    assert sp.simplify(c["single_inf"] - c["value"]) == 0
    assert c["double_inf"] == sp.oo
    assert sp.simplify(c["double"] - c["T"] * c["single"]) == 0
    # The exact ARE root equals the numerical solution.
    assert float(c["p"]) == pytest.approx(riccati.care([[a]], [[b]], q, r)[0, 0], rel=1e-12)
    assert float(c["value"]) == pytest.approx(0.5 * float(c["p"]) * 4)


def test_double_integrator_are_has_one_positive_definite_solution():
    (q1, q2, r), sols = derivation.double_integrator_are()
    assert len(sols) == 4
    vals = {q1: 4.0, q2: 1.0, r: 0.25}
    P_num = riccati.care([[0, 1], [0, 0]], [[0], [1]], np.diag([4.0, 1.0]), 0.25)
    pd = []
    for P in sols:
        Pn = np.array(P.subs(vals).evalf(), dtype=complex)
        if np.allclose(Pn.imag, 0) and np.all(np.linalg.eigvalsh(Pn.real) > 0):
            pd.append(Pn.real)
    assert len(pd) == 1
    np.testing.assert_allclose(pd[0], P_num, rtol=1e-12)


def test_augment_as_printed_selects_u_v_p():
    plant = model.r50("cruise")
    A_pr, B_pr = derivation.augment_as_printed(plant, 5.0)
    A_ok, B_ok = tracking.augment(plant, 5.0)
    names = tracking.AUG_STATE_NAMES
    cols_pr = [names[j] for j in np.flatnonzero(A_pr[:3].any(axis=0))]
    cols_ok = [names[j] for j in np.flatnonzero(A_ok[:3].any(axis=0))]
    assert cols_pr == ["u", "v", "p"]
    assert cols_ok == ["u", "v", "w"]
    np.testing.assert_array_equal(A_pr[3:], A_ok[3:])
    np.testing.assert_array_equal(B_pr, B_ok)
    np.testing.assert_array_equal(A_pr[range(3), range(3, 6)], -5.0)


def test_validation():
    with pytest.raises(ValueError, match="n must be"):
        derivation.concrete_system(5, 1)
    with pytest.raises(ValueError, match="m must be"):
        derivation.concrete_system(2, 3)
    with pytest.raises(ValueError, match="ansatz"):
        derivation.hjb_residual(derivation.concrete_system(1, 1), ansatz="other")
    with pytest.raises(ValueError, match="eta"):
        derivation.augment_as_printed(model.r50(), 0.0)
    with pytest.raises(ValueError, match="q > 0"):
        derivation.scalar_regulator_costs(1, 1, 0, 1)


@pytest.mark.parametrize("module", ["r50lib.derivation", "r50lib.first_example", "r50lib.exercises"])
def test_without_sympy_the_import_says_how_to_get_it(monkeypatch, module):
    import importlib
    import sys

    importlib.import_module(module)
    monkeypatch.setitem(sys.modules, "sympy", None)   # as if sympy were not installed
    for name in ("r50lib.derivation", "r50lib.first_example", "r50lib.exercises"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    with pytest.raises(ImportError, match=rf"{module} needs sympy.*pip install 'r50lib\[notebooks\]'"):
        importlib.import_module(module)


def test_value_function_and_its_derivatives_are_eqs_25_to_27():
    sys = derivation.concrete_system(2, 1)
    J, J_x, J_t = derivation.value_function(sys)
    x1, x2 = sys.x
    k11, k12, k22 = sys.K[0, 0], sys.K[0, 1], sys.K[1, 1]
    assert sp.expand(J - (k11 * x1**2 / 2 + k12 * x1 * x2 + k22 * x2**2 / 2)) == 0
    assert J_x == sp.Matrix([[k11 * x1 + k12 * x2, k12 * x1 + k22 * x2]])      # x' K
    assert sp.expand(J_t - (sys.K.diff(sys.t)[0, 0] * x1**2 / 2
                            + sys.K.diff(sys.t)[0, 1] * x1 * x2
                            + sys.K.diff(sys.t)[1, 1] * x2**2 / 2)) == 0


@pytest.mark.parametrize("n,m", [(2, 1), (3, 1)])
def test_the_riccati_ode_read_off_the_hjb_equation(n, m):
    # matching the coefficients of x_i x_j in eq. (23): eq. (31); as printed, its opposite
    sys = derivation.concrete_system(n, m)
    F = derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
    assert sp.expand(derivation.riccati_from_hjb(sys) + F) == sp.zeros(n, n)
    assert sp.expand(derivation.riccati_from_hjb(sys, as_printed=True) - F) == sp.zeros(n, n)


def test_the_hjb_equation_holds_under_eq31_only_with_its_sign():
    sys = derivation.concrete_system(2, 1)
    K_dot = -derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
    rates = {sp.Derivative(sys.K[i, j], sys.t): K_dot[i, j] for i in range(2) for j in range(i, 2)}
    for printed, gap in ((False, 0), (True, 1)):
        eq = derivation.hjb_equation(sys, as_printed=printed)
        residual = sp.simplify((eq.lhs - eq.rhs).subs(rates))
        assert (residual == 0) == (gap == 0)


def test_matrix_form_of_eq23_becomes_eq28_with_eq26():
    s = derivation.matrix_symbols()
    eq23, eq28 = derivation.hjb_matrix_form(s)
    J_x = [a for a in eq23.rhs.free_symbols if str(a) == "J_x"][0]
    gap = (eq23.rhs.subs(J_x, s.x.T * s.K) - eq28.rhs).subs(s.K.T, s.K).doit()
    assert sp.simplify(gap) == sp.ZeroMatrix(1, 1)
    printed23, printed28 = derivation.hjb_matrix_form(s, as_printed=True)
    assert printed23.rhs == eq23.rhs and sp.simplify(printed23.lhs + eq23.lhs) == sp.ZeroMatrix(1, 1)


@pytest.mark.parametrize("values, complex_pairs", [
    ({"q1": 4, "q2": 1, "r": sp.Rational(1, 4)}, True),      # Hamiltonian poles -sqrt(3) +/- 1j
    ({"q1": 1, "q2": 4, "r": 1}, False),                     # real poles -1.93, -0.518
])
def test_only_one_solution_of_the_double_integrator_are_stabilizes(values, complex_pairs):
    (q1, q2, r), solutions = derivation.double_integrator_are()
    values = {q1: values["q1"], q2: values["q2"], r: values["r"]}
    A, B = sp.Matrix([[0, 1], [0, 0]]), sp.Matrix([0, 1])
    props = [derivation.are_solution_properties(A, B, sp.Matrix([[r]]), P, values)
             for P in solutions]
    assert sum(p["stabilizing"] for p in props) == 1
    best = next(p for p in props if p["stabilizing"])
    assert best["definite"] == "positive"
    mirror = next(p for p in props if p["definite"] == "negative")
    # the anti-stabilizing solution takes the mirror images of the stable poles
    np.testing.assert_allclose(np.sort_complex(-mirror["closed_loop_poles"].conj()),
                               np.sort_complex(best["closed_loop_poles"]), atol=1e-9)
    mixed = [p for p in props if p["definite"] not in ("positive", "negative")]
    assert len(mixed) == 2
    if complex_pairs:       # a mixed choice of complex poles is not a conjugate pair: P complex
        assert all(p["definite"] == "not real" for p in mixed)
    else:                   # one stable and one unstable pole each, P indefinite
        for p in mixed:
            assert p["definite"] == "indefinite"
            assert sorted(np.sign(p["closed_loop_poles"].real)) == [-1.0, 1.0]


@pytest.fixture(scope="module")
def steps21():
    return derivation.steps(2, 1)


def test_each_step_follows_from_the_one_before(steps21):
    st, sys = steps21, steps21.system
    x, u, lam = sys.x, st.u, st.lam
    # (20) is the gradient of (19), and (21) zeroes it
    assert st.gradient == sp.Matrix([sp.diff(st.hamiltonian, ui) for ui in u])
    assert sp.simplify(st.gradient.subs(dict(zip(u, st.control, strict=True)))) == sp.zeros(1, 1)
    # (21) is -R^-1 B' lambda
    assert sp.simplify(st.control + sys.R.inv() * sys.B.T * lam) == sp.zeros(1, 1)
    # (23): (19) with (21) and lambda = J_x' is the matrix form of eq. (23)
    J_x = st.J_x_free
    rhs23 = (J_x * sys.A * x + x.T * sys.Q * x / 2 - J_x * sys.B * sys.R.inv() * sys.B.T * J_x.T / 2)[0, 0]
    assert sp.expand(st.hjb.rhs - rhs23) == 0 and st.hjb.lhs == -st.J_t_free
    # (26)-(27) differentiate (25); (28) is (23) with them substituted
    assert st.J_x == sp.Matrix([[sp.expand(sp.diff(st.ansatz.rhs, xi)) for xi in x]])
    assert sp.expand(st.J_t - sp.diff(st.ansatz.rhs, sys.t)) == 0
    assert sp.expand(st.hjb_quadratic.rhs - st.hjb.rhs.subs(dict(zip(J_x, st.J_x, strict=True)))) == 0
    assert st.hjb_quadratic.lhs == -st.J_t
    # (31) makes (28) hold for every x, and is -(the right side of eq. 31 as riccati_rhs writes it)
    F = derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
    assert sp.expand(st.riccati_ode.rhs + F) == sp.zeros(2, 2)
    rates = {sp.Derivative(sys.K[i, j], sys.t): st.riccati_ode.rhs[i, j]
             for i in range(2) for j in range(i, 2)}
    assert sp.expand((st.hjb_quadratic.lhs - st.hjb_quadratic.rhs).subs(rates)) == 0
    # (32) is (31) at a constant K = P; (33) is (21) with lambda = P x
    assert sp.expand(st.are.rhs - derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, st.P)) == sp.zeros(2, 2)
    assert sp.simplify(st.gain - sys.R.inv() * sys.B.T * st.P) == sp.zeros(1, 2)
    assert list(st.named())[0] == "(19) Hamiltonian" and len(st.named()) == 11


def test_steps_agree_with_the_general_helpers(steps21):
    sys = steps21.system
    assert sp.expand(steps21.hjb_quadratic.rhs - derivation.hjb_equation(sys).rhs) == 0
    assert sp.expand(steps21.riccati_ode.rhs - derivation.riccati_from_hjb(sys)) == sp.zeros(2, 2)


def test_steps_on_the_double_integrator_give_its_are_and_gain():
    q1, q2, r = sp.symbols("q1 q2 r", positive=True)
    st = derivation.steps(A=[[0, 1], [0, 0]], B=[[0], [1]], Q=sp.diag(q1, q2), R=[[r]])
    (sq1, sq2, sr), solutions = derivation.double_integrator_are()
    P = [S for S in solutions if derivation.are_solution_properties(
        sp.Matrix([[0, 1], [0, 0]]), sp.Matrix([0, 1]), sp.Matrix([[sr]]), S,
        {sq1: 4, sq2: 1, sr: sp.Rational(1, 4)})["stabilizing"]][0].subs({sq1: q1, sq2: q2, sr: r})
    values = {st.P[i, j]: P[i, j] for i in range(2) for j in range(2)}
    assert st.are.rhs.subs(values).applyfunc(sp.simplify) == sp.zeros(2, 2)
    gain = np.array(st.gain.subs(values).subs({q1: 4, q2: 1, r: sp.Rational(1, 4)}), dtype=float)
    P_num = riccati.care([[0, 1], [0, 0]], [[0], [1]], np.diag([4.0, 1.0]), 0.25)
    np.testing.assert_allclose(gain, (np.array([[0.0, 1.0]]) @ P_num) / 0.25, rtol=1e-12)


@pytest.mark.slow
def test_steps_with_two_inputs():
    st = derivation.steps(3, 2)
    sys = st.system
    F = derivation.riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
    assert sp.simplify(st.riccati_ode.rhs + F) == sp.zeros(3, 3)


def test_steps_validation():
    with pytest.raises(ValueError, match="A must be 2 x 2"):
        derivation.steps(A=[[0, 1]])
    with pytest.raises(ValueError, match="Q must be symmetric"):
        derivation.steps(Q=[[1, 2], [0, 1]])
