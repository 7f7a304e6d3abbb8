"""Tests of r50lib.bounded.minimum_time: the first design criterion of the paper's
concluding remarks, checked against closed forms and independent solvers."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

from r50lib import bounded, waypoint
from r50lib.generic_qp import solve_clarabel
from r50lib.model import r50

DT = 0.05


@pytest.fixture(scope="module")
def double_integrator():
    return control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])


@pytest.fixture(scope="module")
def hover_north():
    """Minimum time from hover to hover 100 ft north, eqs. (45)-(48), dt = 0.05 s."""
    target = np.zeros(17)
    target[0] = 100.0
    return bounded.minimum_time(r50("hover"), target, dt=DT)


def _zoh(A, B, dt):
    """ZOH written out here (augmented matrix exponential), independent of r50lib.discretize."""
    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return E[:n, :n], E[:n, n:]


def _lp_feasible(plant, target, steps, lower, upper, box):
    """HiGHS on the linear feasibility problem: |x_N - target|_inf <= box, inputs in the box."""
    Phi, Gamma = _zoh(np.asarray(plant.A, float), np.asarray(plant.B, float), DT)
    n, m = Gamma.shape
    G = np.empty((n, steps * m))
    power = np.eye(n)
    for k in range(steps - 1, -1, -1):
        G[:, k * m:(k + 1) * m] = power @ Gamma
        power = Phi @ power
    A_ub = np.vstack([G, -G])
    b_ub = np.concatenate([target + box, -(target - box)])
    bounds = list(zip(np.tile(lower, steps), np.tile(upper, steps), strict=True))
    return linprog(np.zeros(steps * m), A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs").status == 0


def _lp_minimum(plant, target, lower, upper, box, low, high):
    """Smallest feasible horizon by bisection on the LP, ``low`` infeasible and ``high`` feasible."""
    assert not _lp_feasible(plant, target, low, lower, upper, box)
    assert _lp_feasible(plant, target, high, lower, upper, box)
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if _lp_feasible(plant, target, mid, lower, upper, box) else (mid, high)
    return high


@pytest.mark.parametrize("d", [1.0, 2.25, 4.0])
def test_double_integrator_rest_to_rest_is_bang_bang_with_one_switch(double_integrator, d):
    """Closed form: u = +1 for sqrt(d), then -1 for sqrt(d); t_min = 2 sqrt(d). With
    sqrt(d) a multiple of dt the discrete optimum is that same input on the grid."""
    sol = bounded.minimum_time(double_integrator, [d, 0.0], dt=DT, limits=(-1, 1))
    assert sol.feasible
    assert sol.t_min == pytest.approx(2 * np.sqrt(d), abs=DT + 1e-9)
    assert sol.t_min % DT == pytest.approx(0, abs=1e-9) or sol.t_min % DT == pytest.approx(DT)
    u = sol.u[:, 0]
    assert sol.interior()[0] <= 2
    on = np.abs(np.abs(u) - 1) < 1e-3
    signs = np.sign(u[on])
    assert np.count_nonzero(np.diff(signs)) == 1 and signs[0] == 1 and signs[-1] == -1
    assert abs(sol.x[-1, 0] - d) <= 0.01 and abs(sol.x[-1, 1]) <= 0.01
    assert sol.t[-1] == pytest.approx(sol.t_min) and sol.x.shape == (sol.steps + 1, 2)


@pytest.mark.parametrize("d", [2.0, 10.0])
def test_double_integrator_off_the_grid_is_within_a_sample_of_the_closed_form(double_integrator, d):
    sol = bounded.minimum_time(double_integrator, [d, 0.0], dt=DT, limits=(-1, 1))
    assert 2 * np.sqrt(d) - DT <= sol.t_min <= 2 * np.sqrt(d) + DT


def test_double_integrator_minimal_one_sample_less_is_infeasible(double_integrator):
    sol = bounded.minimum_time(double_integrator, [2.0, 0.0], dt=DT, limits=(-1, 1))
    tp = sol.problem
    for steps in range(sol.steps - 3, sol.steps):
        assert waypoint.reach(tp, steps)[0] > 1.0
    assert waypoint.reach(tp, sol.steps)[0] <= 1.0
    assert sol.searched[sol.steps - 1] > 1.0


def test_hover_north_meets_the_terminal_condition_with_inputs_in_the_box(hover_north):
    sol = hover_north
    assert sol.feasible and sol.converged
    tp = sol.problem
    assert tp.state_names[:3] == waypoint.POSITION_STATE_NAMES
    assert np.all(sol.u >= tp.lower) and np.all(sol.u <= tp.upper)
    miss = sol.x[-1] - tp.target
    assert np.linalg.norm(miss / waypoint.TERMINAL_TOLERANCE) <= 1.0
    assert abs(miss[0]) <= 0.01 and sol.miss <= 1.0
    # independent propagation of the inputs from hover
    Phi, Gamma = _zoh(np.asarray(tp.plant.A, float), np.asarray(tp.plant.B, float), DT)
    x = np.zeros(17)
    for u in sol.u:
        x = Phi @ x + Gamma @ u
    np.testing.assert_allclose(x, sol.x[-1], atol=1e-8)


def test_hover_north_is_minimal_and_one_sample_less_is_infeasible(hover_north):
    tp = hover_north.problem
    assert hover_north.searched[hover_north.steps - 1] > 1.0
    for steps in (hover_north.steps - 3, hover_north.steps - 2):
        assert waypoint.reach(tp, steps)[0] > 1.0


def test_hover_north_agrees_with_clarabel_on_the_same_qp_to_one_sample(hover_north):
    tp = hover_north.problem
    scale = waypoint.TERMINAL_TOLERANCE ** 2

    def clarabel_miss(steps):
        """The same feasibility QP, its objective divided by tol^2 (the same minimizer; at
        the structured solver's scale Clarabel stops short, "AlmostSolved")."""
        problem, mid, half = waypoint._miss_problem(tp, steps)
        HN, hN = problem.terminal
        problem = dataclasses.replace(problem, Hu=problem.Hu / scale, terminal=(HN / scale, hN / scale))
        v, _, info = solve_clarabel(problem, tol=1e-10)
        assert "Solved" in info["status"]
        return tp.scaled_miss(tp.propagate(np.clip(mid + half * v, tp.lower, tp.upper))[-1])

    low, high = hover_north.steps - 8, hover_north.steps + 8
    assert clarabel_miss(low) > 1.0 and clarabel_miss(high) <= 1.0
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if clarabel_miss(mid) <= 1.0 else (mid, high)
    assert abs(high - hover_north.steps) <= 1


def test_hover_north_lies_between_the_lp_horizons_of_the_inner_and_outer_boxes(hover_north):
    """The Euclidean ball of radius tol lies between the boxes of half-width tol/sqrt(17)
    and tol, so its minimal horizon lies between theirs (HiGHS, exact LP feasibility)."""
    tp = hover_north.problem
    tol = waypoint.TERMINAL_TOLERANCE
    N = hover_north.steps
    outer = _lp_minimum(tp.plant, tp.target, tp.lower, tp.upper, tol, N - 20, N + 1)
    inner = _lp_minimum(tp.plant, tp.target, tp.lower, tp.upper, tol / np.sqrt(17), N - 1, N + 20)
    assert outer <= N <= inner
    assert inner - outer <= 10


def test_hover_north_pontryagin_structure(hover_north):
    """The cyclics, which move the helicopter north, are on their bounds but at a few
    switches; pedal and collective are not needed for a waypoint straight ahead and stay
    near trim throughout (singular: their switching functions vanish)."""
    inside = hover_north.interior()
    steps = hover_north.steps
    assert inside[0] <= 0.1 * steps and inside[1] <= 0.05 * steps
    assert inside[2] == steps and inside[3] == steps
    assert np.all(np.abs(hover_north.u[:, 3]) < np.deg2rad(1.0))


def test_the_search_is_a_doubling_then_a_bisection(hover_north):
    order = list(hover_north.searched)
    doubling = [s for s in order if s & (s - 1) == 0]
    assert order[:len(doubling)] == [2 ** k for k in range(len(doubling))]


def test_a_far_waypoint_within_a_short_max_time_is_infeasible_without_trajectory():
    target = np.zeros(17)
    target[0] = 100.0
    sol = bounded.minimum_time(r50("hover"), target, dt=DT, max_time=2.0)
    assert not sol.feasible and sol.t is None and sol.x is None and sol.u is None
    assert np.isnan(sol.t_min) and "infeasible" in repr(sol)
    with pytest.raises(ValueError, match="no trajectory"):
        sol.to_frame()


def test_tolerance_both_sides(double_integrator):
    """A horizon is feasible when the best miss is within 0.9 tolerance and never beyond 1."""
    tp = waypoint.terminal_problem(double_integrator, [1.0, 0.0], dt=DT, limits=(-1, 1))
    # 39 samples: the best miss, from a much tighter tolerance's solve, in units of 0.01
    tight = waypoint.terminal_problem(double_integrator, [1.0, 0.0], dt=DT, limits=(-1, 1),
                                      tolerance=1e-4)
    best = tp.scaled_miss(tp.propagate(waypoint.reach(tight, 39)[1])[-1])
    loose = waypoint.terminal_problem(double_integrator, [1.0, 0.0], dt=DT, limits=(-1, 1),
                                      tolerance=0.01 * best / 0.85)
    strict = waypoint.terminal_problem(double_integrator, [1.0, 0.0], dt=DT, limits=(-1, 1),
                                       tolerance=0.01 * best / 1.05)
    assert waypoint.reach(loose, 39)[0] <= 1.0
    assert waypoint.reach(strict, 39)[0] > 1.0


@pytest.mark.parametrize("kwargs, match", [
    ({"target": [np.nan, 0.0]}, "target"),
    ({"target": [1.0]}, "target"),
    ({"target": [1.0, 1.0]}, "target must be an equilibrium"),
    ({"dt": -0.05}, "dt"),
    ({"max_time": -1.0}, "max_time"),
    ({"max_time": 0.01}, "max_time"),
    ({"x0": [0.0, np.inf]}, "x0"),
    ({"limits": (1, -1)}, "limits"),
    ({"limits": (0.5, 1)}, "limits"),
    ({"limits": None}, "limits"),
    ({"tolerance": 0.0}, "tolerance"),
])
def test_bad_input_is_refused_naming_the_argument(double_integrator, kwargs, match):
    args = {"target": [1.0, 0.0], "dt": DT, "limits": (-1, 1)} | kwargs
    with pytest.raises(ValueError, match=match):
        bounded.minimum_time(double_integrator, **args)


def test_a_wrong_plant_type_is_refused():
    from r50lib import InputTypeError
    with pytest.raises(InputTypeError, match="plant"):
        bounded.minimum_time("R-50", [1.0, 0.0], limits=(-1, 1))


def test_with_position_adds_the_integrators_of_eq_39():
    plant = waypoint.with_position(r50("hover"))
    A = np.asarray(plant.A)
    assert plant.nstates == 17
    assert A[0, 3] == 1 and A[1, 4] == 1 and A[2, 11] == 1
    assert np.count_nonzero(A[:3]) == 3


def test_the_reference_is_the_optimal_path_then_hover(hover_north):
    ref = hover_north.reference(hold=2.0)
    k = hover_north.steps
    np.testing.assert_allclose(ref.position[:k + 1, 0], hover_north.x[:, 0])
    np.testing.assert_allclose(ref.position[:k + 1, 2], -hover_north.x[:, 2])
    np.testing.assert_allclose(ref.velocity[:k + 1, 0], hover_north.x[:, 3])
    assert ref.duration == pytest.approx(hover_north.t_min + 2.0)
    np.testing.assert_allclose(ref.position[k:], np.repeat(ref.position[k:k + 1], ref.t.size - k, axis=0))
    with pytest.raises(ValueError, match="hold"):
        hover_north.reference(hold=-1.0)


def test_the_reference_needs_an_r50_plant(double_integrator):
    sol = bounded.minimum_time(double_integrator, [1.0, 0.0], dt=DT, limits=(-1, 1))
    with pytest.raises(ValueError, match="R-50"):
        sol.reference()


def test_the_receding_horizon_tracker_flies_it_on_the_truth_model(hover_north):
    """Inertial frame: within 2 ft of the waypoint at t_min, within 0.1 ft after 3 s of
    hover, the inputs within eqs. (45)-(48)."""
    import r50lib
    from r50lib import frames, mpc_tracker, nonlinear

    heli = r50lib.R50()
    ref = hover_north.reference(hold=3.0)
    flown = r50lib.fly(heli, mpc_tracker.mpc_tracker(heli, ref, DT), ref, dt=DT)
    ned = flown.states[:, nonlinear.POSITION_INDEX] * frames.UP
    at = int(round(hover_north.t_min / DT))
    assert np.linalg.norm(ned[at] - [100.0, 0.0, 0.0]) < 2.0
    assert np.linalg.norm(ned[-1] - [100.0, 0.0, 0.0]) < 0.1
    lower, upper = hover_north.problem.lower, hover_north.problem.upper
    assert np.all(flown.u[:-1] >= lower - 1e-12) and np.all(flown.u[:-1] <= upper + 1e-12)


@pytest.mark.parametrize("kwargs, match", [
    ({"waypoint": [100.0, np.nan, 0.0]}, "waypoint"),
    ({"duration": -1.0}, "duration"),
    ({"duration": 0.01}, "duration"),
])
def test_to_waypoint_refuses_bad_input(kwargs, match):
    from r50lib.tracking import design
    args = {"waypoint": [100.0, 0.0, 0.0], "duration": 5.0} | kwargs
    with pytest.raises(ValueError, match=match):
        bounded.to_waypoint(design(r50("hover"), eta=5, Q=1, R=1), **args)


@pytest.mark.parametrize("x0, target", [([0.0, 1.0], [2.0, 0.0]), ([0.0, 2.0], [1.0, 0.0]),
                                        ([3.0, -1.0], [0.0, 0.0])])
def test_double_integrator_from_any_state_matches_the_switching_curve(double_integrator, x0, target):
    """Closed form to the origin of (x, v) = x0 - target: T = v + 2 sqrt(v^2/2 + x) above the
    switching curve x = -v|v|/2, T = -v + 2 sqrt(v^2/2 - x) below it."""
    x, v = np.subtract(x0, target)
    above = x > -v * abs(v) / 2
    expected = v + 2 * np.sqrt(v ** 2 / 2 + x) if above else -v + 2 * np.sqrt(v ** 2 / 2 - x)
    sol = bounded.minimum_time(double_integrator, target, x0=x0, dt=DT, limits=(-1, 1))
    assert expected - DT <= sol.t_min <= expected + DT
    assert sol.x[0] == pytest.approx(x0)


def test_double_integrator_with_an_asymmetric_box(double_integrator):
    """-1 <= u <= 2, rest to rest over d: 2 for t1, then -1 for 2 t1, d = 3 t1^2, T = sqrt(3 d)."""
    sol = bounded.minimum_time(double_integrator, [3.0, 0.0], dt=DT, limits=(-1, 2))
    assert sol.t_min == pytest.approx(3.0, abs=DT + 1e-9)
    assert sol.u.max() == pytest.approx(2.0) and sol.u.min() == pytest.approx(-1.0)
