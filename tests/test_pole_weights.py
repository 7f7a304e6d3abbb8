"""Tests of r50lib.pole_weights: weights from poles, placement, and their comparison."""

import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla
from matplotlib.figure import Figure
from scipy.optimize import minimize_scalar

from r50lib import controller, flight, margins, model, plots, pole_weights, simulation, tracking, trajectories

DOUBLE = (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]))


def _second_order(wn, zeta):
    """The poles of s^2 + 2 zeta wn s + wn^2."""
    return np.roots([1.0, 2.0 * zeta * wn, wn ** 2])


@pytest.fixture(scope="module")
def hover():
    return model.r50("hover")


@pytest.fixture(scope="module")
def hover3(hover):
    return tracking.design(hover, 5.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def targets(hover3):
    """Case 3's poles on hover, damped to at least 0.7, between 1 and 35 rad/s (distinct)."""
    return pole_weights.project(hover3.closed_loop_poles, min_damping=0.7, min_frequency=1.0,
                                max_frequency=35.0)


# ------------------------------------------------------------------------- the targets


def test_check_poles_pairs_sorts_and_makes_pairs_exact():
    out = pole_weights.check_poles([-3, -1 - 2j * (1 - 1e-12), -1 + 2j * (1 - 1e-12)], 4)
    assert out.tolist() == [-1 - 2j * (1 - 1e-12), -1 + 2j * (1 - 1e-12), -3 + 0j]
    near = pole_weights.check_poles([-1 - 2j, -1 + 2j * (1 + 2e-12)], 2)
    assert near[0] == near[1].conjugate()       # made an exact pair
    # repeated pairs pair up one for one
    assert pole_weights.check_poles([-1 + 1j, -1 + 1j, -1 - 1j, -1 - 1j], 4).size == 4


@pytest.mark.parametrize("poles, n, message", [
    ([-1, 0.5], 3, "open left half-plane"),
    ([-1, 0.0], 3, "open left half-plane"),
    ([1j, -1j], 3, "open left half-plane"),
    ([-1 + 1j, -2 - 1j], 3, "conjugate pairs"),
    ([-1 + 1j, -1 + 1j, -1 - 1j], 3, "conjugate pairs"),
    ([-1 + 1j], 3, "conjugate pairs"),
    ([-1, -2, -3, -4], 3, "at most 3"),
    ([-1, np.nan], 3, "finite"),
    ([], 3, "non-empty"),
    ("fast", 3, "real or complex"),
])
def test_check_poles_refuses_naming_the_argument(poles, n, message):
    with pytest.raises(ValueError, match=f"^poles.*{message}"):
        pole_weights.check_poles(poles, n)


def test_project_moves_poles_into_the_region_in_closed_form():
    wn, zeta = 5.0, 0.3
    p = _second_order(wn, zeta)
    out = pole_weights.project(np.concatenate([p, [-0.2, -100.0]]), min_damping=0.6,
                               min_frequency=1.0, max_frequency=40.0)
    np.testing.assert_allclose(np.sort_complex(out), np.sort_complex(
        np.concatenate([_second_order(wn, 0.6), [-1.0, -40.0]])), atol=1e-12)
    with pytest.raises(ValueError, match="^min_damping"):
        pole_weights.project([-1.0], min_damping=1.5)
    with pytest.raises(ValueError, match="^max_frequency"):
        pole_weights.project([-1.0], min_frequency=2.0, max_frequency=1.0)


def test_match_assigns_by_relative_distance():
    # jointly: -50 to -54 and -1.2 to -1.15 beat any other pairing; -1.0 and -60 stay free
    matched, distance = pole_weights.match([-1.0, -1.2, -50.0, -60.0], [-54.0, -1.15])
    assert matched.tolist() == [-50.0, -1.2]
    np.testing.assert_allclose(distance, [4.0 / 54.0, 0.05 / 1.15])


def test_lqr_poles_from_the_hamiltonian_are_those_of_the_riccati_gain(hover3):
    p = pole_weights.lqr_poles(hover3.A, hover3.B, hover3.Q, hover3.R)
    np.testing.assert_allclose(p, hover3.closed_loop_poles, rtol=1e-8)


# ---------------------------------------------------------------- the inverse problem


@pytest.mark.parametrize("r", [1.0, 3.0])
@pytest.mark.parametrize("wn, zeta", [(2.0, 0.9), (0.5, 0.75), (3.0, 1.3)])
def test_inverse_lqr_recovers_the_double_integrator_weights(wn, zeta, r):
    # s^2 + sqrt(q2/r + 2 sqrt(q1/r)) s + sqrt(q1/r): wn^2 = sqrt(q1/r) and
    # (2 zeta wn)^2 = q2/r + 2 wn^2, reachable for zeta >= 1/sqrt(2).
    fit = pole_weights.inverse_lqr(*DOUBLE, _second_order(wn, zeta), R=r, regularization=0.0)
    q1, q2 = r * wn ** 4, r * wn ** 2 * (4.0 * zeta ** 2 - 2.0)
    np.testing.assert_allclose(np.diag(fit.Q), [q1, q2], rtol=1e-7)
    assert fit.R[0, 0] == r
    assert fit.max_distance < 1e-9 and fit.converged
    # the default regularization keeps the answer within a small bias of it
    near = pole_weights.inverse_lqr(*DOUBLE, _second_order(wn, zeta), R=r)
    np.testing.assert_allclose(np.diag(near.Q), [q1, q2], rtol=1e-3)
    assert near.max_distance < 1e-4


def test_inverse_lqr_reports_the_distance_to_an_unreachable_target():
    # zeta = 0.3 < 1/sqrt(2): no diagonal Q reaches it. The reachable poles are
    # wn (-zeta' +/- j sqrt(1 - zeta'^2)) with zeta' >= 1/sqrt(2); the pair is fitted by
    # its sum -2 zeta' wn and product wn^2, whose misfit falls as zeta' falls, so the fit
    # ends on the edge zeta' = 1/sqrt(2) (q2 on its lower bound), at the wn that a scalar
    # minimization of that misfit over the closed-form family gives.
    wn, zeta = 2.0, 0.3
    fit = pole_weights.inverse_lqr(*DOUBLE, _second_order(wn, zeta), regularization=0.0)
    assert fit.Q[1, 1] <= 1.1 * tracking.WEIGHT_RANGE[0]

    def misfit(w):
        return ((2 ** 0.5 * w - 2 * zeta * wn) / wn) ** 2 + ((w ** 2 - wn ** 2) / wn ** 2) ** 2

    best = minimize_scalar(misfit, bounds=(0.1, 10.0), method="bounded",
                           options={"xatol": 1e-12}).x
    np.testing.assert_allclose(np.abs(fit.matched), best, rtol=1e-5)
    edge = best * np.exp(1j * 3 * np.pi / 4)
    t = _second_order(wn, zeta)
    np.testing.assert_allclose(fit.max_distance, abs(edge - t[np.argmax(t.imag)]) / wn, rtol=1e-5)
    assert fit.max_distance > 0.4


def test_inverse_lqr_with_fewer_targets_leaves_the_other_poles_free():
    fit = pole_weights.inverse_lqr(*DOUBLE, [-1.5], regularization=0.0)
    assert fit.targets.size == 1 and fit.poles.size == 2
    assert fit.max_distance < 1e-9
    assert fit.to_frame().shape == (1, 5)


def test_inverse_lqr_recovers_r50_weights_from_a_nearby_start(hover):
    # targets reachable by construction (the poles of a diagonal design); from a start
    # within a factor 2 of its weights the fit lands on the targets
    Q0 = 10.0 ** np.linspace(-2.0, 2.0, 17)
    R0 = np.array([1.0, 3.0, 0.5, 2.0])
    goal = tracking.design(hover, 5.0, Q0, R0)
    rng = np.random.default_rng(3)
    start_Q = Q0 * 10.0 ** rng.uniform(-0.3, 0.3, 17)
    start_R = R0 * 10.0 ** np.r_[0.0, rng.uniform(-0.3, 0.3, 3)]
    d, fit = pole_weights.weights_from_poles(hover, 5.0, goal.closed_loop_poles, Q=start_Q,
                                             R=start_R, regularization=0.0)
    assert fit.max_distance < 1e-8
    np.testing.assert_allclose(np.sort_complex(d.closed_loop_poles),
                               np.sort_complex(goal.closed_loop_poles), rtol=1e-7)
    np.testing.assert_array_equal(fit.poles, d.closed_loop_poles)
    assert d.riccati_residual <= tracking.MAX_RESIDUAL


def test_inverse_lqr_is_deterministic_for_a_seed(hover, targets):
    A, B = tracking.augment(hover, 5.0)
    one = pole_weights.inverse_lqr(A, B, targets, starts=2, seed=7, max_evaluations=60)
    two = pole_weights.inverse_lqr(A, B, targets, starts=2, seed=7, max_evaluations=60)
    np.testing.assert_array_equal(one.Q, two.Q)
    np.testing.assert_array_equal(one.R, two.R)
    assert one.starts == 2


def test_weights_from_poles_beats_the_paper_weights_on_projected_targets(hover3, targets):
    d, fit = pole_weights.weights_from_poles(hover3.plant, 5.0, targets)
    assert fit.converged
    _, paper = pole_weights.match(hover3.closed_loop_poles, fit.targets)
    assert fit.max_distance < 0.5 * paper.max()       # the fit moves the poles a long way
    matched, distance = pole_weights.match(d.closed_loop_poles, fit.targets)
    np.testing.assert_array_equal(distance, fit.distance)
    assert fit.R[0, 0] == 1.0


@pytest.mark.parametrize("kwargs, name", [
    ({"Q": 0.0}, "Q"), ({"Q": np.ones(3)}, "Q"), ({"R": -1.0}, "R"), ({"starts": 0}, "starts"),
    ({"max_evaluations": 0}, "max_evaluations"), ({"regularization": -1.0}, "regularization"),
])
def test_inverse_lqr_refuses_bad_options_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        pole_weights.inverse_lqr(*DOUBLE, [-1.0, -2.0], **kwargs)


def test_inverse_lqr_refuses_bad_targets_before_any_work(hover):
    for poles, message in (([-1.0] * 18, "at most 17"), ([0.5, -1.0], "left half-plane"),
                           ([-1 + 1j, -1.0], "conjugate")):
        with pytest.raises(ValueError, match=f"^poles.*{message}"):
            pole_weights.weights_from_poles(hover, 5.0, poles)


# ------------------------------------------------------------------------ placement


def test_placed_puts_every_pole_on_its_target(hover, targets):
    d = pole_weights.placed(hover, 5.0, targets)
    assert isinstance(d, tracking.TrackingDesign)
    _, distance = pole_weights.match(d.closed_loop_poles, targets)
    assert distance.max() <= pole_weights.PLACE_TOLERANCE
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)),
                               np.sort_complex(targets), rtol=1e-6)
    assert repr(d) == ("PlacedDesign(R-50 hover, eta=5, 17 poles placed, judged by Q=I, R=I; "
                       "max Re(pole) = -1)")


def test_placed_cost_matrix_is_the_integral_of_its_cost(hover, targets):
    # Van Loan: int_0^h e^{F't} W e^{Ft} dt from one matrix exponential over h = 1/64 s,
    # then doubled (X_2h = X_h + Phi_h' X_h Phi_h) to T = 64 s: with the slowest pole at
    # -1 the tail beyond is e^-128.
    d = pole_weights.placed(hover, 5.0, targets)
    F = d.A - d.B @ d.K
    W = d.Q + d.K.T @ d.R @ d.K
    n = 17
    E = sla.expm(np.block([[-F.T, W], [np.zeros((n, n)), F]]) / 64.0)
    Phi, gramian = E[n:, n:], E[n:, n:].T @ E[:n, n:]
    for _ in range(12):
        gramian, Phi = gramian + Phi.T @ gramian @ Phi, Phi @ Phi
    np.testing.assert_allclose(gramian, d.P, rtol=1e-6, atol=1e-9 * np.abs(d.P).max())
    # not optimal for the weights it is judged by, unlike the LQR design
    assert d.riccati_residual > 1e-3
    lqr = tracking.design(hover, 5.0, 1.0, 1.0)
    x0 = np.zeros(17)
    x0[:3] = 5.0 * np.array([10.0, 10.0, 2.0])      # a 10 ft, 10 ft, 2 ft step in position
    assert x0 @ d.P @ x0 > x0 @ lqr.P @ x0


def test_placed_refuses_what_place_cannot_do(hover, targets):
    for poles, message in ((targets[:16], "moves all 17"), (np.r_[targets, -2.0], "at most 17"),
                           (np.r_[targets[:-1], 0.5], "left half-plane"),
                           (np.r_[np.full(5, -2.0), targets[5:]], "repeated 5 times")):
        with pytest.raises(ValueError, match=f"^poles.*{message}"):
            pole_weights.placed(hover, 5.0, poles)
    with pytest.raises(ValueError, match="^eta"):
        pole_weights.placed(hover, -1.0, targets)


def test_a_placed_design_flies_through_the_simulator(hover, targets, short_ref):
    d = pole_weights.placed(hover, 5.0, targets)
    sim = simulation.simulate(d, short_ref, 0.01)
    assert sim.design is d and sim.u.shape[1] == 4 and np.isfinite(sim.u).all()


# ----------------------------------------------------------------------- comparison


@pytest.fixture(scope="module")
def leg():
    """A 40 ft feasible leg north at 1 ft/s^2, then hover: a short flight for both models."""
    return trajectories.from_waypoints([(40.0, 0.0, 0.0)], 10.0, 0.01, hold=3.0, max_accel=1.0)


def test_compare_tabulates_the_designs_on_both_models(hover3, leg):
    alpha = tracking.design(hover3.plant, 5.0, 1.0, 1.0, alpha=1.0)
    table = pole_weights.compare({"Case 3": hover3, "alpha = 1": alpha}, leg)
    assert list(table.columns) == list(pole_weights.COMPARE_COLUMNS)
    assert list(table.index) == ["Case 3", "alpha = 1"]
    assert table.loc["alpha = 1", "slowest_pole"] <= -1.0
    assert table.loc["Case 3", "slowest_pole"] == hover3.closed_loop_poles.real.max()
    # the truth-model columns are those of the same flight, flown and summarized alone
    alone = flight.fly(pole_weights.R50(), controller.paper_law(hover3, leg, 0.01,
                                                                bounds="saturate"), leg)
    summary = flight.summary(alone)
    assert table.loc["Case 3", "truth_max_error_ft"] == pytest.approx(summary["max_error"])
    assert table.loc["Case 3", "truth_rms_error_ft"] == pytest.approx(
        np.sqrt(summary["rms_n"] ** 2 + summary["rms_e"] ** 2 + summary["rms_a"] ** 2))
    sim = simulation.simulate(hover3, leg)
    assert table.loc["Case 3", "linear_peak_lon_deg"] == pytest.approx(
        np.rad2deg(np.abs(sim.u[:, 1]).max()))
    assert bool(table.loc["Case 3", "truth_stable"])
    assert np.isnan(table.loc["Case 3", "truth_lost_at_s"])      # within 100 ft throughout
    worst = margins.at_input(hover3, 0.01).min()
    for name in ("gm_down_db", "gm_up_db", "pm_deg", "disk_gm_db", "disk_pm_deg"):
        assert table.loc["Case 3", name] == worst[name]
    assert table.loc["Case 3", "pm_deg"] > 45.0     # the sampled LQR keeps most of its 60 deg


def test_compare_gives_a_lost_flight_its_time_and_no_error_measures(leg):
    # the paper's Case 3 law designed on cruise swings its heading on the truth model
    published = tracking.design(model.r50("cruise"), 5.0, 1.0, 1.0)
    long_leg = trajectories.from_waypoints([(400.0, 0.0, 0.0)], 10.0, 0.01, hold=3.0,
                                           max_accel=1.0)
    table = pole_weights.compare({"published": published}, long_leg)
    alone = flight.fly(pole_weights.R50(), controller.paper_law(published, long_leg, 0.01,
                                                                bounds="saturate"), long_leg)
    distance = np.linalg.norm(alone.inertial_error, axis=1)
    assert distance.max() > pole_weights.LOST_DISTANCE
    first = np.argmax(distance > pole_weights.LOST_DISTANCE)
    assert table.loc["published", "truth_lost_at_s"] == pytest.approx(alone.t[first] - alone.t[0])
    assert table.loc["published", ["truth_rms_error_ft", "truth_max_error_ft",
                                   "truth_max_heading_deg", "truth_saturated_fraction"]].isna().all()


def test_compare_refuses_what_is_not_a_design(hover3, leg):
    with pytest.raises(ValueError, match="^designs"):
        pole_weights.compare({}, leg)
    with pytest.raises(TypeError, match=r"^designs\['K'\]"):
        pole_weights.compare({"K": hover3.K}, leg)
    with pytest.raises(TypeError, match="^reference"):
        pole_weights.compare({"Case 3": hover3}, "rectangle")


# ------------------------------------------------------------------------- figures


def test_target_poles_figure_marks_targets_and_alpha(hover3, targets):
    fig = plots.target_poles({"Case 3": hover3.closed_loop_poles}, targets, alpha=0.5,
                             title="poles")
    assert isinstance(fig, Figure) and fig.get_suptitle() == "poles"
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["Case 3", "targets", "right of -alpha = -0.5 1/s"]
    stars = ax.collections[1].get_offsets()
    np.testing.assert_allclose(stars[:, 0], targets.real)


def test_design_comparison_figure_draws_every_design():
    table = pd.DataFrame({c: [1.0, 2.0] for c in pole_weights.COMPARE_COLUMNS},
                         index=["a", "b"])
    table["truth_saturated_fraction"] = [0.0, 0.5]
    fig = plots.design_comparison(table, title="side by side")
    peaks, errors, saturated = fig.axes
    assert len(peaks.patches) == 8 and len(errors.patches) == 4
    assert [p.get_width() for p in saturated.patches] == [0.0, 0.5]
    table["truth_lost_at_s"] = [np.nan, 12.0]
    marked = plots.design_comparison(table).axes[1]
    assert [t.get_text() for t in marked.texts] == ["truth model: lost after 12 s"]
    with pytest.raises(TypeError, match="^table"):
        plots.design_comparison({"a": 1})


def test_an_unstabilizable_pair_is_refused_before_the_fit():
    # (A, B) with an uncontrollable unstable mode: no weights stabilize it
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ValueError, match=r"^\(A, B\) is not stabilizable: the eigenvalue\(s\) \['1'\]"):
        pole_weights.inverse_lqr(A, B, [-2.0])
