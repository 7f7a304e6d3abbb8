"""Tests of r50lib.riccati against closed forms and each other."""

import numpy as np
import pytest

from r50lib import model, riccati, tracking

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


def test_not_stabilizable_is_a_clear_error():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    for method in riccati.METHODS:
        with pytest.raises(ValueError, match="stabilizable"):
            riccati.care(A, B, np.eye(2), 1.0, method=method)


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
    # (double eigenvalue 0); 2: an uncontrolled undamped oscillator (double eigenvalues
    # +-i, computed ~1e-8 off the axis: a finite P that only its residual exposes);
    # 3: B R^-1 B' overflows
    A = np.stack([A2, np.zeros((2, 2)), [[0.0, 1.0], [-1.0, 0.0]], A2])
    B = np.stack([B2, np.zeros((2, 1)), np.zeros((2, 1)), 1e200 * B2])
    Q = [np.eye(2), np.zeros((2, 2)), np.eye(2), np.eye(2)]
    P, poles, res = riccati.care_eig(A, B, Q, np.ones((4, 1, 1)))
    assert np.all(np.isfinite(P[0])) and res[0] < 1e-14
    for i in (1, 3):
        assert np.isnan(P[i]).all() and np.isnan(poles[i]).all() and np.isnan(res[i]), i
    assert res[2] > 1e-10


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
