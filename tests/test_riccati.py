"""Tests of r50lib.riccati against closed forms and each other."""

import os
import subprocess
import sys

import control
import numpy as np
import pytest

from r50lib import derivation, discretize, model, riccati, tracking

# Double integrator x1' = x2, x2' = u, Q = diag(q1, q2), R = r: the ARE has the closed form
# P = [[sqrt(q1) sqrt(2 sqrt(q1 r) + q2), sqrt(q1 r)], [sqrt(q1 r), sqrt(r (2 sqrt(q1 r) + q2))]],
# K = [sqrt(q1 / r), sqrt((2 sqrt(q1 r) + q2) / r)].
A2 = np.array([[0.0, 1.0], [0.0, 0.0]])
B2 = np.array([[0.0], [1.0]])


def closed_form(q1, q2, r):
    s = np.sqrt(q1 * r)
    P = np.array([[np.sqrt(q1) * np.sqrt(2 * s + q2), s], [s, np.sqrt(r * (2 * s + q2))]])
    K = np.array([[np.sqrt(q1 / r), np.sqrt((2 * s + q2) / r)]])
    return P, K


@pytest.mark.parametrize("method", riccati.METHODS)
@pytest.mark.parametrize("q1,q2,r", [(1.0, 0.0, 1.0), (4.0, 1.0, 0.25), (0.01, 0.01, 0.01)])
def test_double_integrator_closed_form(method, q1, q2, r):
    P = riccati.care(A2, B2, np.diag([q1, q2]), r, method=method)
    P_ref, K_ref = closed_form(q1, q2, r)
    np.testing.assert_allclose(P, P_ref, rtol=1e-10)
    np.testing.assert_allclose(B2.T @ P / r, K_ref, rtol=1e-10)
    assert riccati.residual(A2, B2, np.diag([q1, q2]), r, P) < 1e-12


def test_scalar_riccati_ode_closed_form():
    # x' = a x + b u, q, r, H = h: -k' = q + 2 a k - (b^2/r) k^2. With
    # lambda = sqrt(a^2 + b^2 q / r) and k1,2 = r (a +- lambda) / b^2 the solution is
    # k(t) = (k1 - k2 c e^{-2 lambda tau}) / (1 - c e^{-2 lambda tau}), tau = t_f - t,
    # c = (h - k1) / (h - k2).
    a, b, q, r, h, t_f = 0.5, 2.0, 3.0, 0.7, 0.2, 3.0
    lam = np.sqrt(a**2 + b**2 * q / r)
    k1, k2 = r * (a + lam) / b**2, r * (a - lam) / b**2
    c = (h - k1) / (h - k2)
    t = np.linspace(0, t_f, 31)
    e = c * np.exp(-2 * lam * (t_f - t))
    exact = (k1 - k2 * e) / (1 - e)
    sol = riccati.riccati_ode([[a]], [[b]], q, r, h, t_f, t_eval=t)
    np.testing.assert_allclose(sol.K[:, 0, 0], exact, rtol=1e-7)
    assert sol.K[-1, 0, 0] == pytest.approx(h)
    # k(0) tends to the positive ARE root k1.
    assert riccati.care([[a]], [[b]], q, r)[0, 0] == pytest.approx(k1, rel=1e-12)


@pytest.fixture(scope="module", params=[(0.01, 0.01, 0.01), (5.0, 1.0, 1.0)],
                ids=["case1", "case3"])
def augmented(request):
    eta, q, r = request.param
    A, B = tracking.augment(model.r50("cruise"), eta)
    return A, B, q * np.eye(17), r * np.eye(4)


def test_solvers_agree_on_r50(augmented):
    A, B, Q, R = augmented
    P_scipy = riccati.care(A, B, Q, R, method="scipy")
    P_schur = riccati.care(A, B, Q, R, method="schur")
    assert np.linalg.norm(P_scipy - P_schur) <= 1e-8 * np.linalg.norm(P_scipy)
    for P in (P_scipy, P_schur):
        assert riccati.residual(A, B, Q, R, P) <= 1e-10
        np.testing.assert_array_equal(P, P.T)


def test_riccati_ode_converges_to_are():
    A, B = tracking.augment(model.r50("cruise"), 5.0)
    Q, R = np.eye(17), np.eye(4)
    P = riccati.care(A, B, Q, R)
    errors = []
    for t_f in (1.0, 5.0, 40.0):
        sol = riccati.riccati_ode(A, B, Q, R, 0.0, t_f, t_eval=[0.0, t_f])
        np.testing.assert_array_equal(sol.K[-1], 0.0)
        errors.append(np.linalg.norm(sol.K[0] - P) / np.linalg.norm(P))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-8


def test_time_varying_gain_shape():
    sol = riccati.riccati_ode(A2, B2, 1.0, 1.0, 0.0, 20.0, t_eval=np.linspace(0, 20, 5))
    gain = sol.gain(B2, 1.0)
    assert gain.shape == (5, 1, 2)
    np.testing.assert_allclose(gain[0], closed_form(1.0, 1.0, 1.0)[1], rtol=1e-6)
    np.testing.assert_allclose(gain[-1], 0.0, atol=1e-15)


@pytest.mark.parametrize("method", riccati.METHODS)
def test_double_integrator_with_unit_weights(method):
    P = riccati.care(A2, B2, np.eye(2), 1.0, method=method)
    np.testing.assert_allclose(P, [[np.sqrt(3), 1.0], [1.0, np.sqrt(3)]], rtol=1e-12)


@pytest.mark.parametrize("method", riccati.METHODS)
def test_not_stabilizable_is_a_clear_error(method):
    # an uncontrollable unstable mode
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ValueError, match=r"^\(A, B, Q\) is not stabilizable: the mode at the "
                                         r"eigenvalue 1 of A, in the right half-plane, cannot be "
                                         r"moved by B \(PBH test"):
        riccati.care(A, B, np.eye(2), 1.0, method=method)


@pytest.mark.parametrize("method", riccati.METHODS)
def test_the_misprinted_eq_42_is_refused(method):
    # NOTES erratum 1: as printed, e_z integrates p, so e_z + eta phi is an uncontrollable
    # mode at the origin. Refused by the PBH test before any solver runs, so on every
    # machine (SciPy's solver itself raises on some, returns a P whose closed-loop pole
    # is -4e-15 on others).
    A, B = derivation.augment_as_printed(model.r50("cruise"), 5.0)
    with pytest.raises(ValueError, match=r"^\(A, B, Q\) is not stabilizable: the mode at the "
                                         r"eigenvalue 0 of A, on the imaginary axis, cannot be "
                                         r"moved by B"):
        riccati.care(A, B, np.eye(17), np.eye(4), method=method)


def test_not_detectable_is_a_clear_error():
    # the unstable mode x1 is controllable but Q does not see it
    A = np.diag([1.0, -1.0])
    with pytest.raises(ValueError, match=r"^\(A, B, Q\) is not detectable: the mode at the "
                                         r"eigenvalue 1 of A, in the right half-plane, is not "
                                         r"seen by Q"):
        riccati.care(A, np.eye(2), np.diag([0.0, 1.0]), np.eye(2))


def test_a_closed_loop_pole_on_the_axis_is_refused_and_named(monkeypatch):
    # A solver that returns P = 0 for a stable A with a pole at -1e-15 (controllable, so
    # the PBH test passes): the closed loop is A itself, its pole -1e-15 is within MARGIN
    # times the largest pole modulus (1) of the axis. Exact eigenvalues of a diagonal
    # matrix: the same message on every machine.
    A = np.diag([-1e-15, -1.0])
    monkeypatch.setattr(riccati.sla, "solve_continuous_are", lambda *args: np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"^\(A, B, Q\) has no computable stabilizing "
                                         r"solution: the closed-loop pole 0 is on the imaginary "
                                         r"axis \(real part -1e-15, not below -1e-13 = -1e-13 "
                                         r"times the largest pole modulus 1\)$"):
        riccati.care(A, np.ones((2, 1)), np.eye(2), 1.0)
    # and one beyond the axis: the solution is not the stabilizing one
    with pytest.raises(ValueError, match=r"^\(A, B, Q\) is not stabilizable/detectable: the "
                                         r"solution leaves the closed-loop pole 0.5 in the right "
                                         r"half-plane$"):
        riccati.care(np.diag([0.5, -1.0]), np.ones((2, 1)), np.eye(2), 1.0)


def test_a_solution_with_a_large_residual_is_refused(monkeypatch):
    # a solver that returns a stabilizing P of the wrong equation (P for Q = 4 I)
    wrong = riccati.care(A2, B2, 4 * np.eye(2), 1.0)
    monkeypatch.setattr(riccati.sla, "solve_continuous_are", lambda *args: wrong)
    with pytest.raises(ValueError, match=r"^\(A, B, Q\): the solution misses eq. \(32\) by a "
                                         r"relative residual of 0.\d+ > 1e-06$"):
        riccati.care(A2, B2, np.eye(2), 1.0)


def test_dare_scalar_closed_form():
    # x_k+1 = 2 x_k + u_k, q = r = 1: P = 4 P - 4 P^2 / (1 + P) + 1, i.e. P^2 - 4 P - 1 = 0,
    # P = 2 + sqrt 5; the closed loop 2 - 2 P / (1 + P) = 2 / (1 + P) = (3 - sqrt 5) / 2
    P = riccati.dare([[2.0]], [[1.0]], 1.0, 1.0)
    assert P[0, 0] == pytest.approx(2 + np.sqrt(5), rel=1e-14)
    assert riccati.residual([[2.0]], [[1.0]], 1.0, 1.0, P, discrete=True) < 1e-15
    K = P[0, 0] * 2 / (1 + P[0, 0])
    assert 2 - K == pytest.approx((3 - np.sqrt(5)) / 2, rel=1e-14)


def test_dare_matches_control_dlqr_on_the_sampled_r50():
    A, B = tracking.augment(model.r50("cruise"), 5.0)
    Phi, Gamma = discretize.zoh(A, B, 0.05)
    Q, R = 0.05 * np.eye(17), 0.05 * np.eye(4)
    P = riccati.dare(Phi, Gamma, Q, R)
    K_ref, P_ref, _ = control.dlqr(Phi, Gamma, Q, R)
    assert np.linalg.norm(P - P_ref) <= 1e-8 * np.linalg.norm(P_ref)
    K = np.linalg.solve(R + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi)
    assert np.linalg.norm(K - K_ref) <= 1e-8 * np.linalg.norm(K_ref)
    assert riccati.residual(Phi, Gamma, Q, R, P, discrete=True) < 1e-12
    np.testing.assert_array_equal(P, P.T)


def test_dlqr_matches_control_dlqr_on_the_sampled_r50():
    A, B = tracking.augment(model.r50("cruise"), 5.0)
    Phi, Gamma = discretize.zoh(A, B, 0.05)
    Q, R = 0.05 * np.eye(17), 0.05 * np.eye(4)
    K, P = riccati.dlqr(Phi, Gamma, Q, R)
    K_ref, P_ref, poles_ref = control.dlqr(Phi, Gamma, Q, R)
    assert K.shape == (4, 17) and P.shape == (17, 17)
    assert np.linalg.norm(K - K_ref) <= 1e-8 * np.linalg.norm(K_ref)
    assert np.linalg.norm(P - P_ref) <= 1e-8 * np.linalg.norm(P_ref)
    poles = np.linalg.eigvals(Phi - Gamma @ K)
    np.testing.assert_allclose(np.sort(np.abs(poles)), np.sort(np.abs(poles_ref)), rtol=0,
                               atol=1e-8)


def test_dlqr_scalar_closed_form():
    # x_k+1 = 2 x_k + u_k, q = r = 1: P = 2 + sqrt 5, K = 2 P / (1 + P) = (1 + sqrt 5) / 2
    K, P = riccati.dlqr(2.0 * np.eye(1), np.eye(1), 1.0, 1.0)
    assert P[0, 0] == pytest.approx(2 + np.sqrt(5), rel=1e-14)
    assert K[0, 0] == pytest.approx((1 + np.sqrt(5)) / 2, rel=1e-14)


def test_dlqr_names_bad_input():
    with pytest.raises(ValueError, match="^Phi must be square"):
        riccati.dlqr(np.ones((2, 3)), np.ones((2, 1)), 1.0, 1.0)
    with pytest.raises(ValueError, match="^Gamma must have 2 rows"):
        riccati.dlqr(np.eye(2), np.ones((3, 1)), 1.0, 1.0)
    with pytest.raises(ValueError, match="R"):
        riccati.dlqr(np.eye(2), np.ones((2, 1)), 1.0, -1.0)
    with pytest.raises(ValueError, match="Q"):
        riccati.dlqr(np.eye(2), np.ones((2, 1)), -np.eye(2), 1.0)
    with pytest.raises(ValueError, match=r"^\(Phi, Gamma, Q\) is not stabilizable"):
        riccati.dlqr(np.diag([1.5, 0.5]), [[0.0], [1.0]], np.eye(2), 1.0)


def test_dare_refuses_a_closed_loop_pole_on_the_unit_circle(monkeypatch):
    monkeypatch.setattr(riccati.sla, "solve_discrete_are", lambda *args: np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"^\(Phi, Gamma, Q\) has no computable stabilizing "
                                         r"solution: the closed-loop pole 1 is on the unit circle "
                                         r"\(\|pole\| = 1 - 1e-15, not below 1 - 1e-13\)$"):
        riccati.dare(np.diag([1 - 1e-15, 0.5]), np.ones((2, 1)), np.eye(2), 1.0)


def test_dare_refuses_a_pair_that_is_not_stabilizable_or_detectable():
    Phi = np.diag([1.5, 0.5])
    with pytest.raises(ValueError, match=r"^\(Phi, Gamma, Q\) is not stabilizable: the mode "
                                         r"at the eigenvalue 1.5 of Phi, outside the unit circle, "
                                         r"cannot be moved by Gamma"):
        riccati.dare(Phi, [[0.0], [1.0]], np.eye(2), 1.0)
    # an integrator on the unit circle that Q does not see
    with pytest.raises(ValueError, match=r"^\(Phi, Gamma, Q\) is not detectable: the mode at "
                                         r"the eigenvalue 1 of Phi, on the unit circle"):
        riccati.dare(np.diag([1.0, 0.5]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))
    with pytest.raises(ValueError, match="^Phi must be square"):
        riccati.dare(np.ones((2, 3)), np.ones((2, 1)), 1.0, 1.0)
    with pytest.raises(ValueError, match="^Gamma must have 2 rows"):
        riccati.dare(np.eye(2), np.ones((3, 1)), 1.0, 1.0)


@pytest.mark.parametrize("kwargs,match", [
    ({"Q": -np.eye(2)}, "Q must be positive semi-definite"),
    ({"R": 0.0}, "R must be positive definite"),
    ({"Q": np.array([[1.0, 2.0], [0.0, 1.0]])}, "Q must be symmetric"),
    ({"Q": np.ones(3)}, "Q"),
    ({"R": np.nan}, "R must contain only finite"),
    ({"method": "newton"}, "method"),
])
def test_bad_weights(kwargs, match):
    args = {"A": A2, "B": B2, "Q": np.eye(2), "R": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        riccati.care(**args)


def test_bad_ode_arguments():
    with pytest.raises(ValueError, match="t_f"):
        riccati.riccati_ode(A2, B2, 1.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="t_eval"):
        riccati.riccati_ode(A2, B2, 1.0, 1.0, 0.0, 1.0, t_eval=[0.0, 2.0])
    with pytest.raises(ValueError, match="H"):
        riccati.riccati_ode(A2, B2, 1.0, 1.0, -1.0, 1.0)


def test_care_eig_matches_closed_form_and_scipy_on_a_stack():
    # the double integrator at three weightings, and the R-50 tracking problem at the
    # paper's Case 1 and Case 3 weights (eta 0.01 and 5), solved as two stacks
    weights = [(1.0, 1.0, 1.0), (4.0, 0.5, 0.1), (0.01, 2.0, 10.0)]
    P, poles, res = riccati.care_eig(np.broadcast_to(A2, (3, 2, 2)), B2,
                                     [np.diag([q1, q2]) for q1, q2, _ in weights],
                                     [[[r]] for *_, r in weights])
    for i, (q1, q2, r) in enumerate(weights):
        expected_P, expected_K = closed_form(q1, q2, r)
        np.testing.assert_allclose(P[i], expected_P, rtol=1e-12)
        np.testing.assert_allclose(np.sort_complex(poles[i]),
                                   np.sort_complex(np.linalg.eigvals(A2 - B2 @ expected_K)),
                                   rtol=1e-10)
    assert np.all(res < 1e-14)
    cases = [(0.01, 0.01, 0.01), (5.0, 1.0, 1.0)]
    A = np.stack([tracking.augment(model.r50("cruise"), eta)[0] for eta, _, _ in cases])
    B = tracking.augment(model.r50("cruise"), 1.0)[1]
    Q = np.stack([q * np.eye(17) for _, q, _ in cases])
    R = np.stack([r * np.eye(4) for *_, r in cases])
    P, poles, res = riccati.care_eig(A, B, Q, R)
    for i in range(len(cases)):
        expected = riccati.care(A[i], B, Q[i], R[i])
        assert np.linalg.norm(P[i] - expected) <= 1e-10 * np.linalg.norm(expected)
        assert res[i] == pytest.approx(riccati.residual(A[i], B, Q[i], R[i], P[i]), rel=1e-12)
        assert res[i] < 1e-12
        K = np.linalg.solve(R[i], B.T @ P[i])
        np.testing.assert_allclose(np.sort_complex(poles[i]),
                                   np.sort_complex(np.linalg.eigvals(A[i] - B @ K)),
                                   rtol=1e-8, atol=1e-10)
        np.testing.assert_array_equal(P[i], P[i].T)


def test_care_eig_marks_problems_without_a_stabilizing_solution():
    # 0: the double integrator (solvable); 1: an uncontrolled, unweighted integrator
    # (double eigenvalue 0); 2: an uncontrolled undamped oscillator (the Hamiltonian's
    # double eigenvalues +-i are computed ~1e-8 off the axis and split, but the closed
    # loop keeps its poles on the axis); 3: B R^-1 B' overflows
    A = np.stack([A2, np.zeros((2, 2)), [[0.0, 1.0], [-1.0, 0.0]], A2])
    B = np.stack([B2, np.zeros((2, 1)), np.zeros((2, 1)), 1e200 * B2])
    Q = [np.eye(2), np.zeros((2, 2)), np.eye(2), np.eye(2)]
    P, poles, res = riccati.care_eig(A, B, Q, np.ones((4, 1, 1)))
    assert np.all(np.isfinite(P[0])) and res[0] < 1e-14
    for i in (1, 2, 3):
        assert np.isnan(P[i]).all() and np.isnan(poles[i]).all() and np.isnan(res[i]), i


def test_care_eig_marks_the_misprinted_eq_42():
    # its Hamiltonian's eigenvalues split (+-7e-8), but the closed-loop pole of the
    # uncontrollable mode stays at the origin: NaN, as care refuses it
    plant = model.r50("cruise")
    A = np.stack([derivation.augment_as_printed(plant, 5.0)[0], tracking.augment(plant, 5.0)[0]])
    B = tracking.augment(plant, 5.0)[1]
    P, poles, res = riccati.care_eig(A, B, np.stack([np.eye(17)] * 2), np.stack([np.eye(4)] * 2))
    assert np.isnan(P[0]).all() and np.isnan(poles[0]).all() and np.isnan(res[0])
    assert np.isfinite(P[1]).all() and poles[1].real.max() < 0 and res[1] < 1e-12


@pytest.mark.parametrize("kwargs,match", [
    ({"A": np.eye(2)}, "A must be 3-dimensional"),
    ({"A": np.ones((1, 2, 3))}, "A must have shape k x n x n"),
    ({"B": np.ones((3, 1))}, "B must have shape 2 x m"),
    ({"Q": np.eye(2)}, "Q must have shape 1x2x2"),
    ({"R": np.ones((1, 2, 2))}, "R must have shape 1x1x1"),
    ({"Q": np.full((1, 2, 2), np.nan)}, "Q must contain only finite"),
    ({"Q": np.array([[[1.0, 2.0], [0.0, 1.0]]])}, r"Q \[0\] must be symmetric"),
    ({"Q": -np.eye(2)[None]}, r"Q \[0\] must be positive semi-definite"),
    ({"R": -np.ones((1, 1, 1))}, r"R \[0\] must be positive definite"),
    ({"R": np.full((1, 1, 1), 1e-300)}, r"R \[0\] must be positive definite"),
])
def test_care_eig_bad_shapes(kwargs, match):
    args = {"A": A2[None], "B": B2, "Q": np.eye(2)[None], "R": np.ones((1, 1, 1))}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        riccati.care_eig(**args)


def test_the_ode_solver_is_loaded_at_the_first_riccati_ode_not_with_the_package():
    # scipy.integrate brings scipy.optimize: about a second of every `import r50lib`
    code = ("import sys, r50lib\n"
            "heavy = ('scipy.integrate', 'scipy.optimize')\n"
            "print(*(m in sys.modules for m in heavy))\n"
            "r50lib.riccati.riccati_ode([[0.0]], [[1.0]], [[1.0]], [[1.0]], 0.0, 1.0)\n"
            "print(*(m in sys.modules for m in heavy))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.splitlines()
    assert out == ["False False", "True True"]
