"""Tests of r50lib.tracking: the augmented design of eqs. (40)-(44)."""

import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from r50lib import limits, model, riccati, tracking

PAPER_WEIGHTS = {  # Section 4: Cases 1-2 and Cases 3-4 (each set is used on two trajectories)
    "case1": (0.01, 0.01, 0.01), "case2": (0.01, 0.01, 0.01),
    "case3": (5.0, 1.0, 1.0), "case4": (5.0, 1.0, 1.0),
}


def test_augmented_matrices_select_u_v_w(plant):
    A, B = tracking.augment(plant, 2.5)
    expected = np.zeros((3, 17))
    expected[0, 3 + model.STATE_NAMES.index("u")] = -2.5   # column 3
    expected[1, 3 + model.STATE_NAMES.index("v")] = -2.5   # column 4
    expected[2, 3 + model.STATE_NAMES.index("w")] = -2.5   # column 11 (erratum 1: not p)
    np.testing.assert_array_equal(A[:3], expected)
    assert A[2, 3 + model.STATE_NAMES.index("p")] == 0.0
    np.testing.assert_array_equal(A[3:, 3:], plant.A)
    np.testing.assert_array_equal(B[:3], 0.0)
    np.testing.assert_array_equal(B[3:], plant.B)


def test_position_augmented_is_augment_with_unit_rate(plant):
    A_p, B_p = tracking.position_augmented(plant)
    A_e, B_e = tracking.augment(plant, 1.0)
    np.testing.assert_array_equal(A_p[:3], -A_e[:3])
    np.testing.assert_array_equal(A_p[3:], A_e[3:])
    np.testing.assert_array_equal(B_p, B_e)


@pytest.mark.parametrize("case", PAPER_WEIGHTS)
def test_paper_weights_give_stable_designs(plant, case):
    eta, q, r = PAPER_WEIGHTS[case]
    d = tracking.design(plant, eta, q, r)
    assert d.K.shape == (4, 17) and d.P.shape == (17, 17)
    assert d.A.shape == (17, 17) and d.B.shape == (17, 4)
    assert d.is_stable and d.closed_loop_poles.real.max() < 0
    assert d.riccati_residual <= 1e-10
    np.testing.assert_allclose(d.K, np.linalg.solve(d.R, d.B.T @ d.P))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)),
                               np.sort_complex(d.closed_loop_poles), rtol=1e-9)


def test_gain_matches_python_control(plant):
    d = tracking.design(plant, 5.0, 1.0, 1.0)
    K, P, _ = control.lqr(d.A, d.B, d.Q, d.R)
    np.testing.assert_allclose(d.K, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(d.P, P, rtol=1e-8, atol=1e-10)


def test_schur_method_agrees(plant):
    a = tracking.design(plant, 5.0, 1.0, 1.0, method="scipy")
    b = tracking.design(plant, 5.0, 1.0, 1.0, method="schur")
    assert np.linalg.norm(a.K - b.K) <= 1e-8 * np.linalg.norm(a.K)


def test_weight_forms_are_equivalent(plant):
    scalar = tracking.design(plant, 1.0, 0.5, 2.0)
    diag = tracking.design(plant, 1.0, np.full(17, 0.5), np.full(4, 2.0))
    full = tracking.design(plant, 1.0, 0.5 * np.eye(17), 2.0 * np.eye(4))
    np.testing.assert_array_equal(scalar.Q, full.Q)
    np.testing.assert_allclose(scalar.K, diag.K, rtol=1e-12)
    np.testing.assert_allclose(scalar.K, full.K, rtol=1e-12)


def test_named_augmented_system(plant):
    d = tracking.design(plant, 5.0, 1.0, 1.0)
    sys = d.system
    assert list(sys.state_labels) == list(tracking.AUG_STATE_NAMES)
    assert sys.state_labels[:3] == ["e_x", "e_y", "e_z"]
    cl = d.closed_loop
    assert cl.noutputs == 21


@settings(max_examples=25, deadline=None)
@given(eta=st.floats(1e-3, 1e2), q=st.lists(st.floats(1e-3, 1e2), min_size=17, max_size=17),
       r=st.lists(st.floats(1e-3, 1e2), min_size=4, max_size=4))
def test_random_diagonal_weights_are_stable(eta, q, r):
    d = tracking.design(model.r50("cruise"), eta, np.array(q), np.array(r))
    assert d.is_stable
    assert d.riccati_residual <= 1e-9


def test_tiny_eta_is_still_a_valid_design(plant):
    d = tracking.design(plant, 1e-7, 1.0, 1.0)
    assert d.is_stable and d.riccati_residual <= 1e-9


def test_error_states_need_weight(plant):
    Q = np.ones(17)
    Q[:3] = 0.0
    with pytest.raises(ValueError, match="Q must weight"):
        tracking.design(plant, 1.0, Q, 1.0)


@pytest.mark.parametrize("eta", [0.0, -1.0, np.nan, np.inf, "big"])
def test_bad_eta(plant, eta):
    with pytest.raises(ValueError, match="eta"):
        tracking.design(plant, eta, 1.0, 1.0)


@pytest.mark.parametrize("Q,R,match", [
    (np.eye(14), 1.0, "Q"),
    (1.0, np.eye(3), "R"),
    (-1.0, 1.0, "Q must be positive semi-definite"),
    (1.0, np.diag([1.0, 1.0, 1.0, 0.0]), "R must be positive definite"),
    (np.triu(np.ones((17, 17))), 1.0, "Q must be symmetric"),
    (np.inf, 1.0, "Q must contain only finite"),
])
def test_bad_weights(plant, Q, R, match):
    with pytest.raises(ValueError, match=match):
        tracking.design(plant, 1.0, Q, R)


@pytest.mark.parametrize("eta, Q, R, match", [
    (1e300, 1.0, 1.0, r"^eta must be in \[1e-08, 1e\+08\], got 1e\+300"),
    (1e-300, 1.0, 1.0, r"^eta must be in \[1e-08, 1e\+08\], got 1e-300"),
    (5.0, 1e300, 1.0, r"^Q must have its largest entry in \[1e-08, 1e\+08\], got 1e\+300"),
    (5.0, 1.0, 1e300, r"^R must have its largest entry in \[1e-08, 1e\+08\], got 1e\+300"),
    (5.0, 1.0, 1e-300, r"^R must have its largest entry in \[1e-08, 1e\+08\], got 1e-300"),
    (5.0, np.eye(17) * (1 + 1j), 1.0, r"^Q must be real, got complex values"),
    (5.0, 1.0, np.array([1, 1, 1, 1j]), r"^R must be real, got complex values"),
    (5.0, 1.0, [1, 1, 1, 1 + 2j], r"^R must be real"),
])
def test_extreme_or_complex_weights_name_the_weight(plant, eta, Q, R, match):
    # these used to blame detectability or stabilizability, or to drop the imaginary part
    with pytest.raises(ValueError, match=match):
        tracking.design(plant, eta, Q, R)


def test_weights_at_the_ends_of_the_range_design_or_name_the_weights(plant):
    low, high = tracking.WEIGHT_RANGE
    for eta, q, r in ((low, 1.0, 1.0), (high, 1.0, 1.0), (5.0, high, 1.0), (5.0, 1.0, high),
                      (1.0, low, low), (high, low, low)):
        d = tracking.design(plant, eta, q, r)
        assert d.is_stable and d.riccati_residual <= tracking.MAX_RESIDUAL
    # opposite ends together: refused as a combination, naming all three weights
    with pytest.raises(ValueError, match=r"^the weights eta = 1, Q \(largest entry 1e\+08\) and "
                                         r"R \(largest entry 1e-08\) are too far apart"):
        tracking.design(plant, 1.0, high, low)


def test_complex_weights_with_zero_imaginary_part_are_real(plant):
    d = tracking.design(plant, 5.0, np.eye(17) + 0j, 1.0)
    np.testing.assert_array_equal(d.K, tracking.design(plant, 5.0, 1.0, 1.0).K)


def test_bad_plant():
    with pytest.raises(TypeError, match="^plant must be a control.StateSpace"):
        tracking.design(np.eye(14), 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="plant"):
        tracking.design(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), 1.0, 1.0, 1.0)


def test_not_stabilizable_plant_is_rejected():
    A, B = model.matrices("cruise")
    B = B.copy()
    B[:, :] = 0.0
    B[model.STATE_NAMES.index("w"), 3] = 1.0    # only heave can be actuated
    sys = control.ss(A, B, np.eye(14), np.zeros((14, 4)))
    with pytest.raises(ValueError, match="not stabilizable"):
        tracking.design(sys, 1.0, 1.0, 1.0)


def test_riccati_residual_is_reported(plant):
    d = tracking.design(plant, 5.0, 1.0, 1.0)
    assert d.riccati_residual == riccati.residual(d.A, d.B, d.Q, d.R, d.P)


def test_bryson_known_answer():
    Q, R = tracking.bryson(2.0, [10.0, 10.0, 5.0], {"u": 4.0, "psi": 0.5},
                           max_input=[5.0, 5.0, 20.0, 10.0])
    expected = np.zeros(17)
    expected[:3] = 1.0 / (2.0 * np.array([10.0, 10.0, 5.0])) ** 2  # e = eta (r - position)
    expected[3 + model.STATE_NAMES.index("u")] = 1.0 / 16.0
    expected[3 + model.STATE_NAMES.index("psi")] = 4.0
    np.testing.assert_allclose(Q, np.diag(expected))
    np.testing.assert_allclose(R, np.diag(1.0 / np.deg2rad([5.0, 5.0, 20.0, 10.0]) ** 2))
    _, R_paper = tracking.bryson(1.0, 1.0, [1.0] * 14)
    np.testing.assert_allclose(np.diag(R_paper), 1.0 / limits.to_radians() ** 2)
    for args, name in [((0.0, 1.0, {}), "eta"), ((1.0, [1.0, np.inf, 1.0], {}),
                                                  "max_position_error"),
                       ((1.0, 1.0, {"x": 1.0}), "max_state"), ((1.0, 1.0, [1.0] * 13),
                                                              "max_state"),
                       ((1.0, 1.0, {"u": -1.0}), "max_state")]:
        with pytest.raises(ValueError, match=f"^{name}"):
            tracking.bryson(*args)
    with pytest.raises(ValueError, match="^max_input"):
        tracking.bryson(1.0, 1.0, {}, max_input=[1.0, 1.0, 1.0])


def test_bryson_weights_design_a_stable_loop(plant):
    Q, R = tracking.bryson(1.0, 5.0, {"u": 5, "v": 5, "w": 2, "p": 0.5, "q": 0.5, "r": 0.5,
                                      "phi": 0.2, "theta": 0.2, "psi": 0.3})
    d = tracking.design(plant, 1.0, Q, R)
    assert d.is_stable
    np.testing.assert_array_equal(d.Q, Q)


def test_repr_names_the_plant_the_weights_and_the_slowest_pole(plant, case1, case3):
    assert repr(case1) == (
        "TrackingDesign(R-50 cruise, eta=0.01, Q=0.01 I, R=0.01 I; max Re(pole) = -0.009999)")
    assert repr(case3) == "TrackingDesign(R-50 cruise, eta=5, Q=I, R=I; max Re(pole) = -0.8969)"
    R = np.eye(4)
    R[0, 1] = R[1, 0] = 0.5
    other = tracking.design(plant, eta=5, Q=np.arange(1.0, 18.0), R=R)
    assert repr(other) == "TrackingDesign(R-50 cruise, eta=5, Q=diag 1 to 17, R=full; max Re(pole) = -1.096)"
    assert case3 == case3                   # the fields still compare as before


# ---------------------------------------------------------------- prescribed degree of stability


@pytest.mark.parametrize("condition", ["cruise", "hover"])
@pytest.mark.parametrize("weights", ["case1", "case3"])
@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
def test_alpha_puts_every_pole_left_of_minus_alpha(condition, weights, alpha):
    eta, q, r = PAPER_WEIGHTS[weights]
    d = tracking.design(model.r50(condition), eta, q, r, alpha=alpha)
    assert d.alpha == alpha
    assert d.closed_loop_poles.real.max() <= -alpha + 1e-9
    assert np.linalg.eigvals(d.A - d.B @ d.K).real.max() <= -alpha + 1e-9
    assert d.riccati_residual <= tracking.MAX_RESIDUAL


@pytest.mark.parametrize("alpha", [0.5, 2.0])
def test_alpha_design_is_the_discounted_cost_of_its_own_gain(plant, alpha):
    # Independent of the ARE: the cost int e^{2 alpha t} (x'Qx + u'Ru) dt of u = -K x is
    # x0' X x0 with X from the Lyapunov equation of the shifted closed loop; the optimum's
    # P is that X (Anderson and Moore, Section 3.5).
    d = tracking.design(plant, 5.0, 1.0, 1.0, alpha=alpha)
    shifted = d.A - d.B @ d.K + alpha * np.eye(17)
    X = sla.solve_continuous_lyapunov(shifted.T, -(d.Q + d.K.T @ d.R @ d.K))
    np.testing.assert_allclose(X, d.P, rtol=1e-6, atol=1e-8 * np.abs(d.P).max())
    # and an independent ARE solver on the shifted pair gives the same gain
    P = riccati.care_schur(d.A + alpha * np.eye(17), d.B, d.Q, d.R)
    np.testing.assert_allclose(np.linalg.solve(d.R, d.B.T @ P), d.K, rtol=1e-6,
                               atol=1e-8 * np.abs(d.K).max())
    schur = tracking.design(plant, 5.0, 1.0, 1.0, alpha=alpha, method="schur")
    np.testing.assert_allclose(schur.K, d.K, rtol=1e-6, atol=1e-8 * np.abs(d.K).max())


def test_alpha_with_almost_no_state_weight_mirrors_the_shifted_open_loop():
    # Limit case Q -> 0: the poles of the shifted loop are the open-loop eigenvalues of
    # A_aug + alpha I, those right of the axis mirrored into the left half-plane; the
    # poles of A_aug - B K are those minus alpha. Here 0 (4x), 0.36 +/- 0.11j and -0.45
    # are all right of -alpha = -0.5 and end at -1, -1.36 +/- 0.11j and -0.55.
    plant, alpha = model.r50("cruise"), 0.5
    d = tracking.design(plant, 5.0, 1e-8, 1.0, alpha=alpha)
    shifted = np.concatenate([np.zeros(3), np.linalg.eigvals(plant.A)]) + alpha
    expected = np.where(shifted.real > 0, -shifted.conj(), shifted) - alpha
    cost = np.abs(expected[:, None] - d.closed_loop_poles[None, :])
    rows, cols = linear_sum_assignment(cost)
    assert cost[rows, cols].max() < 0.03     # 4 poles at -1 split by about Q^(1/8)
    unshifted = tracking.design(plant, 5.0, 1e-8, 1.0)
    assert unshifted.closed_loop_poles.real.max() > -0.05   # without alpha they stay near 0


def test_alpha_zero_is_the_paper_design(plant, case3):
    d = tracking.design(plant, 5.0, 1.0, 1.0, alpha=0.0)
    np.testing.assert_array_equal(d.K, case3.K)
    assert d.alpha == 0.0 and repr(d) == repr(case3)


def test_repr_shows_alpha_only_when_set(plant, case3):
    d = tracking.design(plant, 5.0, 1.0, 1.0, alpha=0.5)
    assert repr(d).startswith("TrackingDesign(R-50 cruise, eta=5, Q=I, R=I, alpha=0.5; max Re(pole) = -")
    assert "alpha" not in repr(case3)


@pytest.mark.parametrize("alpha", [-0.1, -1e-300, 10.5, np.inf, np.nan, "fast", 1j])
def test_alpha_out_of_range_is_refused_naming_it(plant, alpha):
    with pytest.raises(ValueError, match="^alpha"):
        tracking.design(plant, 5.0, 1.0, 1.0, alpha=alpha)


def test_alpha_beyond_an_uncontrollable_mode_is_refused(plant):
    # Decouple the stabilizer-bar state d into a mode at -0.3 that no input moves: alpha
    # below 0.3 is allowed, alpha above it is refused before the ARE is solved.
    A, B = np.array(plant.A), np.array(plant.B)
    k = model.STATE_NAMES.index("d")
    A[k, :], A[:, k], B[k, :] = 0.0, 0.0, 0.0
    A[k, k] = -0.3
    odd = control.ss(A, B, np.eye(14), np.zeros((14, 4)), name="R-50 decoupled d")
    assert tracking.design(odd, 5.0, 1.0, 1.0, alpha=0.2).closed_loop_poles.real.max() <= -0.2
    with pytest.raises(ValueError, match=r"^alpha = 0.5 is beyond .* \[-0.3\].* below 0.3"):
        tracking.design(odd, 5.0, 1.0, 1.0, alpha=0.5)
    with pytest.raises(ValueError, match="^the augmented system is not stabilizable"):
        A[k, k] = 0.2
        tracking.design(control.ss(A, B, np.eye(14), np.zeros((14, 4))), 5.0, 1.0, 1.0)


def test_alpha_detectability_is_checked_on_the_shifted_pair(plant):
    # A mode at -0.3 that the lateral cyclic moves but that Q does not see and that
    # drives nothing: it costs nothing, so the shifted optimum leaves it where it is,
    # fine for alpha = 0.2, no stabilizing solution for alpha = 0.5 (refused).
    A, B = np.array(plant.A), np.array(plant.B)
    k = model.STATE_NAMES.index("d")
    A[k, :], A[:, k], B[k, :] = 0.0, 0.0, 0.0
    A[k, k], B[k, 0] = -0.3, 1.0
    odd = control.ss(A, B, np.eye(14), np.zeros((14, 4)), name="R-50 unseen d")
    Q = np.ones(17)
    Q[3 + k] = 0.0
    d = tracking.design(odd, 5.0, Q, 1.0, alpha=0.2)
    assert d.closed_loop_poles.real.max() <= -0.2
    assert np.min(np.abs(d.closed_loop_poles + 0.3)) < 1e-9     # left where it was
    with pytest.raises(ValueError, match=r"^Q must weight every mode at or right of -alpha = -0.5 "
                                         r"\(detectability\)"):
        tracking.design(odd, 5.0, Q, 1.0, alpha=0.5)
    assert tracking.design(odd, 5.0, 1.0, 1.0, alpha=0.5).closed_loop_poles.real.max() <= -0.5
