"""Tests of r50lib.mpc_tracker: receding-horizon tracking on the quasi-nonlinear R-50."""

import json
import warnings

import numpy as np
import pytest

from r50lib import controller, flight, model, mpc_tracker, nonlinear, qp, sampled, tracker, tracking
from r50lib import trajectories as tr
from r50lib.mpc_tracker import MPC_MAXIMA, MPCTracker
from r50lib.nonlinear import R50

HELI = R50()
DT = 0.05
#: RK4 at 0.01 s between the 20 Hz samples, the flight-worthy tracker's step (as benchmarks/bench_mpc.py).
SUBSTEPS = 5
SPEED = 4.0
#: The paper's two shapes, small and sharp-cornered: a 24 x 12 ft rectangle flown from
#: rest at 4 ft/s (the velocity jumps at the start and at every corner), then a 12 ft
#: circle at the same speed (1.3 ft/s^2 centripetal), 2 s of hover.
SHARP = tr.chain(
    tr.from_waypoints([(24.0, 0.0, 2.0), (24.0, 12.0, 2.0), (0.0, 12.0, 2.0), (0.0, 0.0, 2.0)],
                      SPEED, DT, hold=0.0),
    tr.circle(12.0, SPEED, DT, hold=2.0, start=(0.0, 0.0, 2.0), heading=1.5 * np.pi))
CIRCLE_START = 18.0          # s: 24 + 12 + 24 + 12 ft of legs at 4 ft/s
#: A corner at 5 ft/s for the short tests.
CORNER = tr.from_waypoints([(15.0, 0.0, 0.0), (15.0, 15.0, 0.0)], 5.0, DT, hold=1.0)


@pytest.fixture(scope="module")
def sharp_flight():
    ctl = mpc_tracker.mpc_tracker(HELI, SHARP, DT)
    return ctl, flight.fly(HELI, ctl, SHARP, DT, substeps=SUBSTEPS)


def _inside(fl):
    return bool((fl.u >= fl.lower).all() and (fl.u <= fl.upper).all())


# ------------------------------------------------------------------------------ flying

@pytest.mark.slow
def test_sharp_rectangle_and_circle_inside_the_limits_and_near_the_path(sharp_flight):
    ctl, fl = sharp_flight
    assert np.isfinite(fl.states).all() and not fl.diverged and _inside(fl)
    assert ctl.failures == 0 and ctl.solve_times.size == fl.u.shape[0]
    # The cyclic is on its limit at the corners: the limits are what the plan is about.
    assert np.isclose(np.abs(fl.u[:, :2]), ctl.upper[:2]).any()
    # Loose bounds, about twice what was measured (RMS N/E/A 1.0/0.19/0.02 ft, largest
    # error 4.5 ft at t = 1.7 s: the reference leaves at 4 ft/s while the helicopter
    # hovers; 0.09 ft RMS on the circle, heading within 0.5 deg).
    error = fl.inertial_error
    rms = np.sqrt(np.mean(error ** 2, axis=0))
    assert rms[0] < 2.0 and rms[1] < 0.5 and rms[2] < 0.1
    assert np.linalg.norm(error, axis=1).max() < 9.0
    on_circle = fl.t >= CIRCLE_START
    assert np.sqrt(np.mean(error[on_circle, :2] ** 2)) < 0.25
    assert np.rad2deg(np.abs(fl.heading_error).max()) < 1.0


def test_the_saturated_paper_law_loses_the_same_path(sharp_flight):
    law = controller.paper_law(tracking.design(model.r50("hover"), 5.0, 1.0, 1.0), SHARP, DT,
                               bounds="saturate")
    paper = flight.fly(HELI, law, SHARP, DT, substeps=SUBSTEPS)
    worst = np.nanmax(np.linalg.norm(paper.inertial_error, axis=1))
    assert _inside(paper) and worst > 10 * np.linalg.norm(sharp_flight[1].inertial_error, axis=1).max()


def test_full_horizon_with_wide_limits_is_the_unconstrained_lq_plan():
    # Known answer: with the limits out of reach and one window over the whole reference,
    # the bounded problem is the finite-horizon time-varying LQ tracker along the same
    # trims (the flight-worthy tracker's preview plan, a Riccati recursion).
    wide = [1000.0] * 4
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, horizon=CORNER.duration, limits=wide, tol=1e-10)
    plan = tracker.tracker(HELI, CORNER, DT, plan=MPC_MAXIMA, limits=wide)
    states, inputs = ctl.plan(0, controller.hover_start(CORNER))
    assert states.shape == (CORNER.resample(DT).t.size, 17)
    assert np.abs(np.rad2deg(inputs)).max() < 100.0                 # the box is inactive
    np.testing.assert_allclose(states, plan.plan_x, atol=1e-7 * np.abs(plan.plan_x).max())
    np.testing.assert_allclose(inputs, plan.plan_u[:-1], atol=1e-9)
    np.testing.assert_allclose(ctl(0.0, controller.hover_start(CORNER)), inputs[0], atol=1e-9)


def test_a_window_is_the_bounded_problem_solved():
    # Inside the limits, a clip of the unconstrained plan is not the bounded optimum: the
    # window's solution satisfies the optimality conditions of the box (eq. 56 form).
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT)
    problem = ctl.window(0, controller.hover_start(CORNER))
    sol = qp.solve(problem, tol=1e-9)
    assert sol.converged and qp.projected_residual(problem, sol.u, sol.lam) <= 1e-9
    states, inputs = ctl.plan(0, controller.hover_start(CORNER))
    np.testing.assert_allclose(inputs, ctl.target_u[:inputs.shape[0]] + sol.u, atol=1e-5)
    assert np.isclose(np.abs(inputs[:, :2]), ctl.upper[:2]).any()   # the limits are active


def test_a_window_is_closed_by_the_cost_to_go_at_its_end():
    # Known answer (module docstring): the window of sample k is the whole problem's
    # stages k..l-1 from the wrapped deviation, closed by (P_l - Q, s_l), as the checked
    # public path cuts it; the last windows shrink to the end of the reference.
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, horizon=1.0)
    x = controller.hover_start(CORNER) + 0.01
    x[model.STATE_INDEX["psi"]] += 2 * np.pi                    # wrapped back by the window
    for k in (0, 7, ctl.steps - 5, ctl.steps - 1):
        last = min(k + ctl.horizon_steps, ctl.steps)
        z0 = x - ctl.target_x[k]
        z0[model.STATE_INDEX["psi"]] -= 2 * np.pi
        got = ctl.window(k, x.copy())
        expected = ctl.problem.window(k, last, z0, (ctl.terminal_P[last] - ctl.Q, ctl.terminal_s[last]))
        assert got.steps == last - k
        np.testing.assert_allclose(got.z0, expected.z0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.terminal[0], expected.terminal[0], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(got.terminal[1], expected.terminal[1])
        np.testing.assert_array_equal(got.Phi, expected.Phi)


def test_batch_rows_are_flights_of_their_own():
    t = CORNER.resample(DT).t[:41]                  # the first 2 s
    starts = np.tile(controller.hover_start(CORNER), (2, 1))
    starts[1, 14:16] += [1.0, -2.0]
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT)
    batch, _ = flight.integrate(HELI, ctl, t, starts, substeps=SUBSTEPS)
    assert ctl.solve_times.size == 2 * (t.size - 1)
    for row in range(2):
        ctl.reset()
        single, _ = flight.integrate(HELI, ctl, t, starts[row], substeps=SUBSTEPS)
        np.testing.assert_allclose(batch[:, row], single, atol=1e-7)
    ctl.reset()
    starts[0] = np.nan                              # a diverged row: no window, a NaN input
    u = ctl(0.0, starts)
    assert np.isnan(u[0]).all() and np.isfinite(u[1]).all() and ctl.solve_times.size == 1
    with pytest.raises(ValueError, match="x: 1 rows, but this flight has 2"):
        ctl(DT, starts[0])


# ------------------------------------------------------------------------------ export

def test_exported_configuration_rebuilds_an_identical_controller(tmp_path):
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, horizon=2.0, hold=0.1, max_position_error=(2.0, 0.5))
    path = ctl.export(tmp_path / "mpc.json")
    loaded = controller.load(path)
    assert isinstance(loaded, MPCTracker) and loaded.label == ctl.label
    x0 = controller.hover_start(CORNER, 0.1)
    x0[15] += 0.5
    a = flight.fly(HELI, ctl, CORNER, DT, x0=x0, wind=[1.0, 2.0, 0.0], substeps=2)
    b = flight.fly(HELI, loaded, CORNER, DT, x0=x0, wind=[1.0, 2.0, 0.0], substeps=2)
    # JSON holds each float's repr, which reads back bit-identical: the very same flight
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.states, b.states)
    data = json.loads(path.read_text())
    assert data["kind"] == "mpc_tracker" and data["horizon"] == 2.0 and np.shape(data["Q"]) == (17, 17)
    data["model"]["parameters"]["X_u"] *= 1.1
    (tmp_path / "other.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"model: .* differ from R50\('hover'\) in \['X_u'\]"):
        controller.load(tmp_path / "other.json")
    data["kind"] = "nope"
    (tmp_path / "nope.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"kind 'nope'; the kinds known are \['lqg', "
                                         r"'mpc_tracker', 'paper_law', 'tracker'\]"):
        controller.load(tmp_path / "nope.json")


# ------------------------------------------------------------------------------ failures

def test_a_window_that_does_not_converge_is_counted_warned_and_inside_the_box():
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, max_iter=1)
    x = controller.hover_start(CORNER)
    x[[0, 14]] = [-3.0, -4.0]                       # backwards, behind: the cyclic saturates
    with pytest.warns(qp.ConvergenceWarning, match=r"window at t = 0 s did not converge"):
        u = ctl(0.0, x)
    assert ctl.failures == 1 and ctl.iterations[0] >= 1
    assert (u >= ctl.lower).all() and (u <= ctl.upper).all()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", qp.ConvergenceWarning)
        fl = flight.fly(HELI, ctl, CORNER, DT, x0=x)
    assert ctl.failures >= 1 and _inside(fl) and np.isfinite(fl.states).all()
    ctl.reset()
    assert ctl.failures == 0 and ctl.solve_times.size == 0


# ------------------------------------------------------------------------------ bad input

@pytest.mark.parametrize("kwargs, error, match", [
    ({"horizon": 0.02}, ValueError, "horizon must be at least one step"),
    ({"horizon": 100.0}, ValueError, "horizon must be at most the reference's duration"),
    ({"horizon": np.nan}, ValueError, "horizon must be finite"),
    ({"dt": 0.0}, ValueError, "dt must be > 0"),
    ({"dt": -0.05}, ValueError, "dt must be > 0"),
    ({"dt": 100.0}, ValueError, "dt must be in"),
    ({"Q": np.eye(20)}, ValueError, "Q must be a scalar, a length-17 diagonal or 17x17"),
    ({"R": np.ones(3)}, ValueError, "R as a 1-D diagonal must have length 4"),
    ({"R": np.zeros((4, 4))}, ValueError, "R must be positive definite"),
    ({"max_position_error": (1.0, 0.2, 3.0)}, ValueError, "max_position_error must have shape"),
    ({"max_state": {"nope": 1.0}}, ValueError, "max_state has unknown"),
    ({"q": 1.0}, TypeError, r"unexpected keyword arguments \['q'\]"),
    ({"reference": "rectangle"}, TypeError, "reference must be a Reference"),
    ({"heli": model.r50("hover")}, TypeError, "heli must be an r50lib.nonlinear.R50"),
    ({"heli": HELI.scaled({"X_u": [1.0]})}, ValueError, "heli must be an unscaled"),
    ({"limits": ([1.0, -5, -22, -10], [5, 5, 22, 10])}, ValueError, "limits must contain zero"),
    ({"tol": 1.0}, ValueError, "tol must be in"),
    ({"max_iter": -1}, ValueError, "max_iter must be an integer >= 0"),
    ({"x0": np.zeros(14)}, ValueError, "x0 must have shape"),
    ({"hold": "north"}, ValueError, "hold must be a real number"),
    ({"reference": tr.from_waypoints([(600.0, 0, 0)], 60.0, DT, hold=0)}, ValueError,
     "reference: velocity_ned: no trim"),
])
def test_bad_input(kwargs, error, match):
    args = {"heli": HELI, "reference": CORNER, **kwargs}
    with pytest.raises(error, match=match):
        mpc_tracker.mpc_tracker(args.pop("heli"), args.pop("reference"), **args)


def test_plan_refuses_a_sample_outside_the_reference():
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, horizon=1.0)
    with pytest.raises(ValueError, match="k must be a sample index"):
        ctl.plan(ctl.steps, controller.hover_start(CORNER))
    with pytest.raises(ValueError, match="x must have shape"):
        ctl.plan(0, np.zeros(14))


def test_trim_start_is_straight_flight_at_the_first_point():
    x0 = sampled.trim_start(HELI, CORNER, heading=0.2)
    trim = HELI.trim(CORNER.velocity[0] * [1.0, 1.0, -1.0], 0.2)
    # trim_start trims the first two samples as one batch, trim this one alone: the two
    # Newton runs stop at a residual <= TRIM_TOLERANCE / 100 and may round differently
    # (measured 4e-19 apart); a wrong velocity or heading moves the trim by > 1e-4
    np.testing.assert_allclose(x0[:14], trim.x[:14], rtol=1e-10, atol=nonlinear.TRIM_TOLERANCE)
    # the position is the reference's first point with D = -A, copied exactly
    np.testing.assert_array_equal(x0[14:], CORNER.position[0] * [1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="heading must be a real number"):
        sampled.trim_start(HELI, CORNER, heading="north")


def test_repr_is_the_horizon_the_heading_in_degrees_and_the_plan():
    ctl = mpc_tracker.mpc_tracker(HELI, CORNER, DT, horizon=1.0, hold=np.deg2rad(30.0))
    assert repr(ctl) == "MPCTracker(dt 0.05 s, horizon 1 s (20 steps), heading hold 30 deg, 7 s plan)"
    assert repr(ctl.problem) == "BoxLQ(141 stages, 17 states, 4 inputs, time-varying, affine dynamics)"
    ctl.failures = 2
    assert repr(ctl) == ("MPCTracker(dt 0.05 s, horizon 1 s (20 steps), heading hold 30 deg, "
                         "2 failed windows, 7 s plan)")
