"""Tests of r50lib.lq: Bryson's weights of the trackers and the preview LQ solution."""

import numpy as np
import pytest

from r50lib import lq, riccati
from r50lib.discretize import zoh
from r50lib.nonlinear import R50


def test_bryson_weights_by_hand():
    Q, R = lq.bryson_weights((0.5, 0.1), 2.0, {"u": 2.0, "psi": 0.1}, [5, 5, 22, 10])
    # u: 1/2^2; psi: 1/0.1^2; N, E: 1/0.5^2; D: 1/0.1^2; xi_N: 1/(2 * 0.5)^2; xi_D: 1/0.2^2
    np.testing.assert_allclose(np.diag(Q)[[0, 13, 14, 15, 16, 17, 19]],
                               [0.25, 100.0, 4.0, 4.0, 100.0, 1.0, 25.0], rtol=1e-14)
    assert np.diag(Q)[1] == 0.0                   # v not given: no weight
    np.testing.assert_allclose(np.diag(R), 1 / np.deg2rad([5, 5, 22, 10]) ** 2, rtol=1e-14)
    assert Q.shape == (20, 20) and R.shape == (4, 4)


def test_the_defaults_are_the_plan_maxima():
    Q, R = lq.bryson_weights()
    Q_plan, R_plan = lq.bryson_weights(**lq.PLAN_MAXIMA)
    np.testing.assert_array_equal(Q, Q_plan)
    np.testing.assert_array_equal(R, R_plan)
    # the regulator's maxima are four times the plan's horizontally: weights 1/16
    Q_reg, _ = lq.bryson_weights(**lq.REGULATOR_MAXIMA)
    assert Q_reg[14, 14] == pytest.approx(Q[14, 14] / 16, rel=1e-14)
    assert Q[4, 4] == pytest.approx(1 / np.deg2rad(5.0) ** 2, rel=1e-14)   # phi, MAX_STATE


@pytest.mark.parametrize("kwargs, match", [
    ({"max_position_error": (0.0, 0.1)}, r"^max_position_error must be > 0"),
    ({"max_position_error": (1.0,)}, r"max_position_error"),
    ({"integral_time": -1.0}, r"integral_time"),
    ({"max_state": {"nope": 1.0}}, r"max_state"),
    ({"max_input": [5, 5, 22]}, r"^max_input"),
])
def test_bryson_weights_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lq.bryson_weights(**kwargs)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "reference"])
def test_preview_lq_on_one_model_converges_to_the_dlqr(compiled):
    # Time-invariant stages without offsets: the recursion stays at the discrete ARE, so
    # every gain is the discrete LQR's and the feedforward and linear terms vanish.
    heli = R50()
    trim = heli.trim([5.0, 0.0, 0.0])
    Phi, Gamma = zoh(*heli.jacobian(trim.x, trim.u), 0.05)
    Q, R = lq.bryson_weights()
    Q = Q[:17, :17] + 1e-6 * np.eye(17)           # every mode seen, as the positions are
    n = 30
    sol = lq.preview_lq(np.tile(Phi, (n + 1, 1, 1)), np.tile(Gamma, (n + 1, 1, 1)),
                        np.zeros((n, 17)), Q, R, compiled=compiled)
    K, P = riccati.dlqr(Phi, Gamma, Q, R)
    assert sol.K.shape == (n, 4, 17) and sol.P.shape == (n + 1, 17, 17)
    np.testing.assert_allclose(sol.K_end, K, rtol=0, atol=1e-12 * np.abs(K).max())
    np.testing.assert_allclose(sol.K, np.broadcast_to(K, sol.K.shape), rtol=0,
                               atol=1e-6 * np.abs(K).max())
    np.testing.assert_allclose(sol.P[0], P, rtol=0, atol=1e-6 * np.abs(P).max())
    np.testing.assert_allclose(sol.u_ff, 0.0, atol=1e-12)
    np.testing.assert_allclose(sol.s, 0.0, atol=1e-12)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "reference"])
def test_preview_lq_feedforward_of_a_constant_offset_by_hand(compiled):
    # Scalar x_k+1 = x_k + u_k + w, Q = R = 1, one stage: P_1 = (1 + sqrt 5) / 2 (the ARE of
    # Phi = Gamma = 1), s_1 = 0; K_0 = P_1 / (1 + P_1), u_ff = -P_1 w / (1 + P_1).
    P1 = (1 + np.sqrt(5)) / 2
    w = 0.3
    sol = lq.preview_lq(np.ones((2, 1, 1)), np.ones((2, 1, 1)), np.full((1, 1), w),
                        np.eye(1), np.eye(1), compiled=compiled)
    assert sol.P[1, 0, 0] == pytest.approx(P1, rel=1e-12)
    assert sol.K[0, 0, 0] == pytest.approx(P1 / (1 + P1), rel=1e-12)
    assert sol.u_ff[0, 0] == pytest.approx(-P1 * w / (1 + P1), rel=1e-12)


def _small_problem(n=3):
    """A double integrator of unit step: ``x_k+1 = [[1, 1], [0, 1]] x_k + [0, 1]' u_k + w``."""
    return (np.tile([[1.0, 1.0], [0.0, 1.0]], (n + 1, 1, 1)), np.tile([[0.0], [1.0]], (n + 1, 1, 1)),
            np.ones((n, 2)), np.eye(2), np.eye(1))


@pytest.mark.parametrize("which, bad, match", [
    (2, np.zeros(3), r"^w must have shape nxn"),
    (0, np.ones((3, 2, 2)), r"^Phi must have shape 4x2x2"),
    (0, np.ones((4, 2, 3)), r"^Phi must have shape 4x2x2"),
    (1, np.ones((4, 3, 1)), r"^Gamma must have shape 4x2xn"),
    (1, np.ones((4, 2)), r"^Gamma must have shape 4x2xn"),
    (3, np.eye(3), r"^Q must have shape 2x2"),
    (4, np.eye(2), r"^R must have shape 1x1"),
    (0, np.full((4, 2, 2), np.nan), r"^Phi must contain only finite values"),
    (2, np.full((3, 2), np.inf), r"^w must contain only finite values"),
    (1, np.full((4, 2, 1), "a"), r"^Gamma must be an array of real numbers"),
])
@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "reference"])
def test_preview_lq_bad_input_before_any_work(which, bad, match, compiled):
    args = list(_small_problem())
    args[which] = bad
    with pytest.raises(ValueError, match=match):
        lq.preview_lq(*args, compiled=compiled)


def test_preview_lq_takes_lists_and_integers():
    want = lq.preview_lq(*_small_problem())
    got = lq.preview_lq(*(a.astype(int).tolist() for a in _small_problem()))
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
