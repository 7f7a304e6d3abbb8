"""Tests of r50lib.flight: flying controllers on the quasi-nonlinear R-50."""

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from r50lib import (
    controller,
    flight,
    metrics,
    model,
    mpc_tracker,
    sampled,
    simulation,
    tracker,
    tracking,
)
from r50lib import trajectories as tr
from r50lib.discretize import zoh, zoh_stack
from r50lib.nonlinear import R50

HELI = R50()
DT = 0.01
#: A short feasible reference: 36 ft diagonal with a 5 ft climb at 5 ft/s, 1 ft/s^2, 3 s hover.
HOP = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, DT, hold=3.0, max_accel=1.0)


class Zero:
    """The smallest controller of the interface: no input at all."""

    def __init__(self, reference, dt=DT):
        self.dt, self.t0, self.steps = dt, reference.t[0], reference.resample(dt).t.size
        self.heading = np.zeros(self.steps)
        self.lower, self.upper = -np.ones(4), np.ones(4)
        self.label = "zero"

    def reset(self):
        pass

    def __call__(self, t, x):
        return np.zeros(np.shape(x)[:-1] + (4,))


@pytest.fixture(scope="module")
def hop_tracker():
    return tracker.tracker(HELI, HOP)


@pytest.fixture(scope="module")
def hop_baseline():
    return tracker.tracker(HELI, HOP, feedforward="trim")


# ------------------------------------------------------------------------------ integration

def test_rk4_on_a_linear_model_equals_the_exact_solution():
    # Unforced hover linearization from a perturbed state: x(t) = expm(A t) x0.
    sys = HELI.linearize()
    ref = tr.Reference(t=[0.0, 2.0], position=np.zeros((2, 3)), velocity=np.zeros((2, 3)))
    x0 = np.zeros(17)
    x0[[0, 4, 8, 13]] = [1.0, 0.02, -0.5, 0.1]
    exact = sla.expm(np.asarray(sys.A) * 2.0) @ x0
    errors = [np.abs(flight.fly(sys, Zero(ref), ref, x0=x0, substeps=m).states[-1] - exact).max()
              for m in (1, 2)]
    assert errors[1] < 1e-9
    assert 12 < errors[0] / errors[1] < 20          # fourth order: half the step, 1/16 the error


def test_a_step_too_long_for_the_truth_model_is_refused_not_flown_as_a_divergence():
    # At dt = 0.5 s one RK4 step per sample diverges on its own (the rotor-fuselage mode,
    # 20.9 1/s, needs h <= 2.5 / 20.9 s); five steps fly the same tracker to 0.1 ft.
    ctl = tracker.tracker(HELI, HOP, dt=0.5)
    assert flight.fastest_mode(HELI) == pytest.approx(20.87, abs=0.01)
    assert flight.min_substeps(HELI, 0.5) == 5 and flight.min_substeps(HELI, DT) == 1
    for given in (1, 4):
        with pytest.raises(ValueError, match=rf"^substeps = {given} at dt = 0.5 s is an RK4 step "
                                             rf".* fastest mode \(20.9 1/s\).* substeps must be "
                                             rf"at least 5 \(or None: chosen\)$"):
            flight.fly(HELI, ctl, HOP, 0.5, substeps=given)
    chosen = flight.fly(HELI, ctl, HOP, 0.5)
    given = flight.fly(HELI, ctl, HOP, 0.5, substeps=5)
    assert chosen.substeps == 5 and chosen.stable and flight.summary(chosen)["max_error"] < 0.15
    np.testing.assert_array_equal(chosen.states, given.states)
    assert flight.fly(HELI, Zero(HOP), HOP).substeps == 1
    # the linear truth model: its own eigenvalues
    assert flight.fastest_mode(HELI.linearize()) == pytest.approx(flight.fastest_mode(HELI))


def test_paper_law_on_the_linear_model_is_simulate():
    # The same system twice: r50("hover") + position through fly (RK4, the law integrating
    # u, v, w by the trapezoidal rule) and simulation.simulate (exact ZOH).
    ref = tr.from_waypoints([(20.0, 10.0, 5.0)], 2.0, DT, hold=3.0, max_accel=0.5)
    for weights in ((0.01, 0.01, 0.01), (5.0, 1.0, 1.0)):
        design = tracking.design(model.r50("hover"), *weights)
        sim = simulation.simulate(design, ref, DT)
        got = flight.fly(HELI.linearize(), controller.paper_law(design, ref), ref)
        np.testing.assert_allclose(got.x, sim.x, atol=1e-4)
        np.testing.assert_allclose(got.states[:, 14:], sim.position, atol=1e-4)   # 20 ft scale
        np.testing.assert_allclose(got.u, sim.u, atol=1e-5)
        assert metrics.cost(got) == pytest.approx(metrics.cost(sim), rel=1e-4)


def test_paper_law_on_the_nonlinear_model_in_the_linear_limit():
    # The nonlinear terms are second order: on a hop scaled by s, the nonlinear flight differs
    # from the linear one (same fly, same law) by O(s^2), i.e. relatively by O(s).
    design = tracking.design(model.r50("hover"), 5.0, 1.0, 1.0)
    gaps = []
    for scale in (1e-2, 1e-3):
        hop = tr.from_waypoints([(2 * scale, scale, scale)], scale / 2, DT, hold=2.0,
                                max_accel=scale / 2)
        law = controller.paper_law(design, hop)
        linear = flight.fly(HELI.linearize(), law, hop).inertial_position
        nonlinear = flight.fly(HELI, law, hop).inertial_position
        gaps.append(np.abs(nonlinear - linear).max() / scale)
    assert gaps[0] < 1e-3 and 5 < gaps[0] / gaps[1] < 20


def test_wind_forms_agree():
    ref = tr.from_waypoints([(5.0, 0.0, 0.0)], 1.0, DT, hold=0.5)
    n = ref.resample(DT).t.size
    constant = flight.fly(HELI, Zero(ref), ref, wind=[3.0, -1.0, 0.5])
    on_grid = flight.fly(HELI, Zero(ref), ref, wind=np.tile([3.0, -1.0, 0.5], (n, 1)))
    called = flight.fly(HELI, Zero(ref), ref, wind=lambda t: np.array([3.0, -1.0, 0.5]))
    np.testing.assert_array_equal(constant.states, on_grid.states)
    np.testing.assert_array_equal(constant.states, called.states)
    # a ramp on the grid is interpolated linearly inside the steps: as the callable ramp
    t = ref.resample(DT).t
    ramp = flight.fly(HELI, Zero(ref), ref, wind=np.column_stack([2 * t, 0 * t, 0 * t]))
    ramp_fn = flight.fly(HELI, Zero(ref), ref, wind=lambda s: np.array([2 * s, 0.0, 0.0]))
    np.testing.assert_allclose(ramp.states, ramp_fn.states, rtol=1e-12, atol=1e-12)
    # the drag first pushes the hovering helicopter downwind: u_dot = X_u (0 - 3 ft/s) > 0
    first = (constant.states[1, 0] - constant.states[0, 0]) / DT
    assert first == pytest.approx(-HELI.parameters.loc["X_u", "value"] * 3.0, rel=0.05)


def test_a_wind_that_returns_nan_is_refused_not_flown_as_a_divergence():
    ref = tr.from_waypoints([(5.0, 0.0, 0.0)], 1.0, DT, hold=0.5)

    def gust(t):
        return np.array([np.nan if t > 1.0 else 1.0, 0.0, 0.0])

    with pytest.raises(ValueError, match=r"wind\(t\) must return finite values of shape \(3,\) "
                                         r".* at t = 1.005 s it returned \[nan, 0.0, 0.0\]"):
        flight.fly(HELI, Zero(ref), ref, wind=gust)
    with pytest.raises(ValueError, match=r"wind\(t\) must return finite values of shape \(3,\)"):
        flight.fly(HELI, Zero(ref), ref, wind=lambda t: np.zeros(3 if t < 1.0 else 2))


def test_batch_flight_is_a_loop_of_flights(hop_tracker):
    t = HOP.resample(DT).t[:201]                  # the first 2 s
    x0 = np.tile(controller.hover_start(HOP), (3, 1))
    x0[1, 14] += 0.5
    x0[2, 13] += 0.05

    def run(heli, start):
        hop_tracker.reset()
        return flight.integrate(heli, hop_tracker, t, start, wind=[0.0, 2.0, 0.0])

    states, inputs = run(HELI, x0)
    for s in range(3):
        one_x, one_u = run(HELI, x0[s])
        np.testing.assert_allclose(states[:, s], one_x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(inputs[:, s], one_u, rtol=1e-12, atol=1e-13)
    # one gust record per row, (S, N + 1, 3): as each row flown with its own record
    gusts = np.stack([np.column_stack([np.sin(t + s), np.cos(2 * t), 0.1 * t]) for s in range(3)])
    hop_tracker.reset()
    gusty, _ = flight.integrate(HELI, hop_tracker, t, x0, wind=gusts)
    for s in range(3):
        hop_tracker.reset()
        one, _ = flight.integrate(HELI, hop_tracker, t, x0[s], wind=gusts[s])
        np.testing.assert_allclose(gusty[:, s], one, rtol=1e-12, atol=1e-12)
    # S different aircraft at once: rows as one-aircraft scaled models
    factors = {"X_u": [0.8, 1.0, 1.25], "M_a": [1.2, 1.0, 0.8]}
    batch, _ = run(HELI.scaled(factors), x0)
    for s in range(3):
        single, _ = run(HELI.scaled({k: v[s:s + 1] for k, v in factors.items()}), x0[s:s + 1])
        np.testing.assert_allclose(batch[:, s], single[:, 0], rtol=1e-10, atol=1e-10)


def test_observer_sees_every_sample_without_a_history():
    ref = tr.from_waypoints([(2.0, 0.0, 0.0)], 1.0, DT, hold=0.0)
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), ref)
    for compiled in (None, False):      # None: compiled where numba runs
        seen = []
        law.reset()
        last = flight.integrate(HELI, law, ref.t, controller.hover_start(ref), compiled=compiled,
                                observer=lambda k, x, u, seen=seen: seen.append((k, x, u)))
        law.reset()
        states, inputs = flight.integrate(HELI, law, ref.t, controller.hover_start(ref),
                                          compiled=compiled)
        blocks = [(k, x.shape[0], u.shape[0]) for k, x, u in seen]
        # compiled: the whole flight at once; else one sample at a time, the last without input
        whole = compiled is None and sampled.runs_compiled(HELI)
        assert blocks == ([(0, ref.t.size, ref.t.size - 1)] if whole else
                          [(k, 1, 1) for k in range(ref.t.size - 1)] + [(ref.t.size - 1, 1, 0)])
        np.testing.assert_array_equal(np.concatenate([x for _, x, _ in seen]), states)
        np.testing.assert_array_equal(np.concatenate([u for _, _, u in seen]), inputs)
        np.testing.assert_array_equal(last, states[-1])


def test_a_diverging_flight_is_a_result():
    ref = tr.Reference(t=[0.0, 20.0], position=np.zeros((2, 3)), velocity=np.zeros((2, 3)))

    class Destabilizing(Zero):
        def __call__(self, t, x):               # positive pitch-rate feedback
            return np.array([0.0, 50.0 * x[3], 0.0, 0.0])

    with np.errstate(all="raise"):
        got = flight.fly(HELI, Destabilizing(ref), ref, x0=controller.hover_start(ref) + 1e-3)
    assert got.diverged and 0 < got.divergence_time < 20
    assert np.isnan(got.states[-1]).all() and not got.stable


# ------------------------------------------------------------------------------ the paper's law

def test_saturated_paper_law_stays_within_the_limits():
    design = tracking.design(model.r50("cruise"), 5.0, 1.0, 1.0)
    law = controller.paper_law(design, HOP, bounds="saturate")
    got = flight.fly(HELI, law, HOP)
    assert np.all(got.u >= got.lower - 1e-15) and np.all(got.u <= got.upper + 1e-15)
    assert got.design is design and got.bounds == "saturate"


def test_controller_refuses_samples_out_of_order():
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP)
    law(0.0, np.zeros(17))
    with pytest.raises(ValueError, match="t: the controller expects its next sample t = 0.01"):
        law(0.05, np.zeros(17))
    law.reset()
    law(0.0, np.zeros(17))


# ------------------------------------------------------------------------------ the tracker

def test_tracker_flies_a_feasible_path_on_the_nonlinear_model(hop_tracker, hop_baseline):
    got = flight.summary(flight.fly(HELI, hop_tracker, HOP))
    # Loose bounds for this short, steep hop (the benchmark measures the paper paths):
    assert got["stable"] and max(got["rms_n"], got["rms_e"]) < 0.05 and got["rms_a"] < 0.01
    assert got["max_error"] < 0.2 and got["max_heading_error_deg"] < 0.5
    assert got["saturated_fraction"] < 0.05
    base = flight.summary(flight.fly(HELI, hop_baseline, HOP))
    assert base["rms_n"] > 3 * got["rms_n"]        # the preview beats trim feedforward alone


def test_tracker_rejects_wind_and_an_offset_start(hop_tracker):
    ref = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, DT, hold=10.0, max_accel=1.0)
    ctl = tracker.tracker(HELI, ref)
    windy = flight.fly(HELI, ctl, ref, wind=[0.0, 10.0, 0.0])
    assert np.abs(windy.inertial_error[-1]).max() < 0.01        # the integral removes the offset
    x0 = controller.hover_start(ref)
    x0[14:17] += [10.0, -5.0, 2.0]
    late = flight.fly(HELI, ctl, ref, x0=x0)
    assert late.stable and np.abs(late.inertial_error[-1]).max() < 0.5     # from 11.4 ft


def test_anti_windup_and_error_limit():
    ref = tr.Reference(t=[0.0, 1.0], position=np.zeros((2, 3)), velocity=np.zeros((2, 3)))
    x = controller.hover_start(ref)
    ctl = tracker.tracker(HELI, ref)
    x[14] = 0.05                                  # 0.05 ft off: integrated as it is
    ctl(0.0, x)
    np.testing.assert_allclose(ctl.integral, [0.05 * DT, 0.0, 0.0])
    wide = tracker.tracker(HELI, ref, limits=[50.0, 50.0, 50.0, 50.0])
    x[14], x[15] = 3.0, 4.0                       # 5 ft off: the error seen is 1 ft long
    u = wide(0.0, x)
    np.testing.assert_allclose(wide.integral, [0.6 * DT, 0.8 * DT, 0.0])
    wide.reset()
    x[14], x[15] = 0.6, 0.8                       # 1 ft off: the same input
    np.testing.assert_allclose(wide(0.0, x), u, rtol=1e-12)
    ctl.reset()
    x[14], x[15] = 3.0, 4.0                       # with the paper's limits the cyclic clips
    u = ctl(0.0, x)
    assert np.any(np.isclose(np.abs(u), ctl.upper))
    np.testing.assert_array_equal(ctl.integral, 0.0)   # frozen while an input is on a limit


def test_course_heading_follows_the_path():
    east = tr.from_waypoints([(0.0, 30.0, 0.0)], 5.0, DT, hold=2.0, max_accel=1.0)
    ctl = tracker.tracker(HELI, east, heading="course")
    moving = np.hypot(*east.velocity[:, :2].T) > tracker.COURSE_MIN_SPEED
    np.testing.assert_allclose(ctl.heading[moving], np.pi / 2)
    assert ctl.heading[0] == 0.0                  # held from the start until the point moves
    got = flight.fly(HELI, ctl, east)
    assert got.stable and np.rad2deg(abs(got.heading_error[-1])) < 0.5


def test_exported_tracker_reproduces_the_controller(tmp_path, hop_tracker):
    path = hop_tracker.export(tmp_path / "tracker.json")
    loaded = controller.load(path)
    x0 = controller.hover_start(HOP)
    x0[15] += 0.3
    a = flight.fly(HELI, hop_tracker, HOP, x0=x0, wind=[1.0, 2.0, 0.0])
    b = flight.fly(HELI, loaded, HOP, x0=x0, wind=[1.0, 2.0, 0.0])
    # JSON holds each float's repr, which reads back bit-identical: the very same flight
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.states, b.states)
    data = json.loads(path.read_text())
    assert data["kind"] == "tracker" and data["dt"] == DT and "units" in data
    assert np.shape(data["gains"])[-2:] == (4, 20) and np.shape(data["trims_x"])[-1] == 17
    with pytest.raises(ValueError, match="exists; pass overwrite=True"):
        hop_tracker.export(path)
    hop_tracker.export(path, overwrite=True)


def test_exported_paper_law_reproduces_the_controller(tmp_path):
    law = controller.paper_law(tracking.design(model.r50("cruise"), 5.0, 1.0, 1.0), HOP,
                               bounds="saturate")
    loaded = controller.load(law.export(tmp_path / "law.json"))
    a, b = flight.fly(HELI, law, HOP), flight.fly(HELI, loaded, HOP)
    np.testing.assert_array_equal(a.u, b.u)          # a bit-identical reload, as above
    assert loaded.bounds == "saturate" and loaded.label == law.label


def test_load_refuses_other_files(tmp_path):
    (tmp_path / "x.json").write_text('{"format": "something else"}')
    (tmp_path / "y.json").write_text("not json")
    for name, match in (("x.json", "not a controller"), ("y.json", "not JSON"),
                        ("z.json", "no such file")):
        with pytest.raises(ValueError, match=match):
            controller.load(tmp_path / name)
    with pytest.raises(ValueError, match="folder"):
        controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0),
                             HOP).export(tmp_path / "missing" / "a.json")


def test_a_controller_flies_only_the_reference_it_is_planned_for(tmp_path, hop_tracker):
    # Same duration and samples, another path: a climb of 5 ft more from t = 2 s on.
    other = tr.Reference(t=HOP.t, position=HOP.position + np.outer(HOP.t >= 2.0, [0, 0, 5.0]),
                         velocity=HOP.velocity)
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP)
    loaded = controller.load(hop_tracker.export(tmp_path / "tracker.json"))
    grid = HOP.resample(DT).t
    n = grid.size
    for ctl in (law, hop_tracker, loaded):
        with pytest.raises(ValueError, match=rf"^controller: planned for another reference \({n} "
                                             rf"samples, t = 0 .. {grid[-1]:g} s, .* than the "
                                             rf"one flown \({n} samples, .*; they first differ at "
                                             rf"sample 200: t = 2 s at \[.*\] ft against t = 2 s"):
            flight.fly(HELI, ctl, other)
    # the first part of its reference is another reference too
    first = tr.Reference(t=HOP.t[:300], position=HOP.position[:300], velocity=HOP.velocity[:300])
    with pytest.raises(ValueError, match="their first 300 samples agree"):
        flight.fly(HELI, law, first)
    # the same reference rebuilt through a CSV file (12 significant digits) flies
    again = tr.from_csv(tr.to_csv(HOP, tmp_path / "hop.csv"))
    assert not np.array_equal(again.position, HOP.position)
    flown = flight.fly(HELI, loaded, again)
    np.testing.assert_array_equal(flown.u, flight.fly(HELI, hop_tracker, HOP).u)


def _exported(tmp_path, kind, hop_tracker):
    if kind == "paper_law":
        ctl = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP,
                                   bounds="saturate")
    elif kind == "tracker":
        ctl = hop_tracker
    else:
        ctl = mpc_tracker.mpc_tracker(HELI, SHORT, 0.05, horizon=1.0)
    return json.loads(ctl.export(tmp_path / f"{kind}.json").read_text())


#: A short reference for an MPC tracker's file.
SHORT = tr.from_waypoints([(4.0, 0.0, 0.0)], 2.0, 0.05, hold=1.0, max_accel=1.0)


def _set(key, value):
    def tamper(d):
        d[key] = value
    return tamper


def _swap(d):
    d["lower"], d["upper"] = d["upper"], d["lower"]


def _nan(key, *index):
    """Set a NaN into ``d[key][index...]``, at the first scalar below it."""
    def tamper(d):
        parent, i = d, key
        for j in index:
            parent, i = parent[i], j
        while isinstance(parent[i], list):
            parent, i = parent[i], 0
        parent[i] = float("nan")
    return tamper


def _drop(key):
    return lambda d: d.pop(key)


def _nested(key, inner, value):
    def tamper(d):
        d[key][inner] = value
    return tamper


TAMPERED = [
    # the paper's law
    ("paper_law", _swap, r"lower and upper must have lower < upper for every input \(rad\)"),
    ("paper_law", _nan("K"), r"K must contain only finite values"),
    ("paper_law", _nan("xyz"), r"xyz must contain only finite values"),
    ("paper_law", _set("eta", -5), r"eta must be > 0, got -5"),
    ("paper_law", lambda d: d.update(lower=[str(v) for v in d["lower"]]),
     r"lower must be an array of real numbers, got text"),
    ("paper_law", _set("bounds", "explode"), r"bounds must be one of None, 'saturate', got "
                                             r"'explode'"),
    ("paper_law", _drop("K"), r"lacks the key\(s\) \['K'\]; a paper_law controller file has the "
                              r"keys \["),
    ("paper_law", lambda d: d.update(K=[row[:16] for row in d["K"]]),
     r"K must have shape 4x17, got \(4, 16\)"),
    ("paper_law", _set("Kx", 1.0), r"has unknown key\(s\) \['Kx'\]; a paper_law controller"),
    ("paper_law", _set("dt", -0.01), r"dt must be > 0"),
    ("paper_law", _set("dt", "0.01"), r"dt must be a number, got str"),
    ("paper_law", _set("steps", 1), r"steps must be an integer >= 2, got 1"),
    ("paper_law", _set("steps", 12), r"heading must have shape 12, got"),
    ("paper_law", lambda d: d["heading"].__setitem__(3, 0.5), r"heading must be 0 at every sample"),
    ("paper_law", lambda d: d["state_names"].reverse(), r"state_names must be \['u', 'v'"),
    ("paper_law", _set("label", 5), r"label must be a string, got int"),
    ("paper_law", _set("units", {}), r"units must be \{'t': 's'"),
    # the flight-worthy tracker
    ("tracker", _swap, r"lower and upper must have lower < upper for every input"),
    ("tracker", _nan("gains"), r"gains must contain only finite values"),
    ("tracker", _nan("plan_u", 500), r"plan_u must contain only finite values"),
    ("tracker", _nan("plan_x", 7), r"plan_x must contain only finite values"),
    ("tracker", _set("error_limit", [-1.0, 0.5]), r"error_limit must be > 0 \(horizontal, "
                                                  r"vertical ft\), got \[-1.0, 0.5\]"),
    ("tracker", _set("feedforward", "none"), r"feedforward must be one of 'preview', 'trim'"),
    ("tracker", _set("heading_mode", "north"), r"heading_mode must be one of 'hold', 'course'"),
    ("tracker", lambda d: d["grid_forward"].reverse(), r"grid_forward must be at least two "
                                                        r"strictly increasing speeds"),
    ("tracker", lambda d: d["plan_x"].pop(), r"plan_x must have shape \d+x17, got"),
    ("tracker", lambda d: d.update(trims_u=d["trims_x"]), r"trims_u must have shape \d+x\d+x4"),
    ("tracker", _drop("reference_position"), r"lacks the key\(s\) \['reference_position'\]"),
    ("tracker", _nan("reference_position", 9), r"reference_position must contain only finite"),
    ("tracker", lambda d: d["weights"].pop("plan_R"), r"weights must be a mapping with the keys "
                                                      r"\['plan_Q', 'plan_R'"),
    ("tracker", lambda d: d["weights"]["regulator_R"].__setitem__(0, -1.0),
     r"weights\['regulator_R'\] must be the diagonal of a weight, > 0"),
    ("tracker", _set("integral_names", ["x", "y", "z"]), r"integral_names must be \['xi_N'"),
    ("tracker", _nan("sigma", 3), r"sigma must contain only finite values"),
    # the receding-horizon tracker
    ("mpc_tracker", _swap, r"lower and upper must have lower < upper"),
    ("mpc_tracker", lambda d: d.update(lower=[0.01] * 4), r"lower and upper must contain zero "
                                                          r"input \(lower <= 0 <= upper\)"),
    ("mpc_tracker", _nan("Q"), r"Q must contain only finite values"),
    ("mpc_tracker", _set("R", [[0.0] * 4] * 4), r"R must be positive definite"),
    ("mpc_tracker", _set("horizon", -1.0), r"horizon must be > 0"),
    ("mpc_tracker", _set("horizon", 60.0), r"horizon must be in \[0.05, [0-9.]+\] s"),
    ("mpc_tracker", _set("tol", 1.0), r"tol must be in \[1e-12, 0.01\]"),
    ("mpc_tracker", _set("max_iter", -1), r"max_iter must be an integer >= 0, got -1"),
    ("mpc_tracker", _set("max_iter", 2.5), r"max_iter must be an integer >= 0, got float"),
    ("mpc_tracker", _set("x0", [0.0] * 14), r"x0 must have shape 17"),
    ("mpc_tracker", _nan("x0"), r"x0 must contain only finite values"),
    ("mpc_tracker", _set("hold", 0.3), r"heading must be the held heading hold = 0.3 rad"),
    ("mpc_tracker", _set("t0", 1.0), r"steps and t0 must be those of the reference"),
    ("mpc_tracker", lambda d: d["reference"]["position"][2].__setitem__(0, float("nan")),
     r"reference: position must contain only finite values"),
    ("mpc_tracker", lambda d: d["reference"].pop("velocity"), r"reference must be a mapping with "
                                                              r"the keys \['t', 'position'"),
    ("mpc_tracker", _nested("model", "condition", "landing"), r"model: condition must be one of"),
    ("mpc_tracker", _nested("model", "class", "MyHeli"), r"class must be 'r50lib.nonlinear.R50'"),
    ("mpc_tracker", _drop("model"), r"lacks the key\(s\) \['model'\]; a mpc_tracker controller"),
]


@pytest.mark.parametrize("kind, tamper, match", TAMPERED,
                         ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(TAMPERED)])
def test_a_tampered_controller_file_is_refused_naming_the_key(tmp_path, hop_tracker, kind,
                                                              tamper, match):
    data = _exported(tmp_path, kind, hop_tracker)
    tamper(data)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match) as info:
        controller.load(path)
    assert str(info.value).startswith(f"path: {str(path)!r}")


def test_a_controller_file_of_another_format_version_is_refused(tmp_path):
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP)
    data = json.loads(law.export(tmp_path / "law.json").read_text())
    assert data["format"] == "r50lib.flight" and data["format_version"] == controller.FORMAT_VERSION == 2
    for change, match in (
        (lambda d: d.pop("format_version"), r"format_version: '.*' has none; r50lib writes and "
                                            r"reads controller files of format_version 2"),
        (lambda d: d.update(format_version=3), r"written by a newer r50lib \(format_version 3\); "
                                               r"this one reads format_version 2: update r50lib"),
        (lambda d: d.update(format="r50lib.flight/1", format_version=None),
         r"written by an older r50lib \(format_version 1\); this one reads format_version 2"),
        (lambda d: d.update(format_version="two"), r"format_version 'two'; it must be the integer 2"),
        (lambda d: d.update(format_version="2"), r"format_version '2'; it must be the integer 2"),
        (lambda d: d.update(format="r50lib.flight/²"), r"format_version '²'; it must be the integer 2"),
    ):
        tampered = dict(data)
        change(tampered)
        (tmp_path / "v.json").write_text(json.dumps(tampered))
        with pytest.raises(ValueError, match=match):
            controller.load(tmp_path / "v.json")


def test_bryson_weights_and_linearize_along():
    Q, R = tracker.bryson_weights((0.5, 0.1), 2.0, {"u": 2.0, "psi": 0.1}, [5, 5, 22, 10])
    np.testing.assert_allclose(np.diag(Q)[[0, 13, 14, 15, 16, 17, 19]],
                               [0.25, 100.0, 4.0, 4.0, 100.0, 1.0, 25.0])
    assert np.diag(Q)[1] == 0.0                   # v not given: no weight
    np.testing.assert_allclose(np.diag(R), 1 / np.deg2rad([5, 5, 22, 10]) ** 2)
    # along a trajectory of the sampled model the mismatch w vanishes
    x = np.empty((4, 17))
    x[0] = HELI.trim([5.0, 0.0, 0.0]).x
    u = np.tile(HELI.trim([5.0, 0.0, 0.0]).u + 0.01, (4, 1))
    for k in range(3):
        x[k + 1] = sampled.rk4_step(HELI, x[k], u[k], DT)
    Phi, Gamma, w = sampled.linearize_along(HELI, x, u, DT)
    np.testing.assert_allclose(w, 0.0, atol=1e-13)
    A, B = HELI.jacobian(x[2], u[2])
    np.testing.assert_allclose(Phi[2], zoh(A, B, DT)[0], atol=1e-13)


def test_zoh_stack_is_zoh_of_each():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 5, 5)) * 30.0         # norms far above the series' 1/4
    B = rng.normal(size=(6, 5, 2))
    Phi, Gamma = zoh_stack(A, B, 0.1)
    for k in range(6):
        P1, G1 = zoh(A[k], B[k], 0.1)
        np.testing.assert_allclose(Phi[k], P1, rtol=1e-10, atol=1e-10 * np.abs(P1).max())
        np.testing.assert_allclose(Gamma[k], G1, rtol=1e-10, atol=1e-10 * np.abs(G1).max())


# ------------------------------------------------------------------------------ linear loops

#: 4 s at rest at the origin: the reference of the loop tests (one schedule point, hover).
REST = tr.Reference(t=[0.0, 4.0], position=np.zeros((2, 3)), velocity=np.zeros((2, 3)))
STEPS = 300


def _perturbed_start():
    x0 = np.zeros(17)
    x0[[0, 1, 4, 8, 9, 13, 14, 15, 16]] = [0.05, -0.04, 0.002, 0.03, 0.01, 0.004, 0.05, -0.03, 0.02]
    return x0


def test_paper_law_sampled_loop_is_the_flown_linear_loop():
    # On the linear truth model (the hover linearization) the flight from a perturbed start,
    # with the law's own trapezoidal position p, is [x; p]_k = M^k [x_0; p_0] (p_0 = N, E, D).
    law = controller.paper_law(tracking.design(model.r50("hover"), 5.0, 1.0, 1.0), REST)
    M = law.sampled_loop(HELI)
    assert M.shape == (17, 17)
    x0 = _perturbed_start()
    fl = flight.fly(HELI.linearize(), law, REST, x0=x0, substeps=8)
    predicted = np.linalg.matrix_power(M, STEPS) @ np.concatenate([x0[:14], x0[14:]])
    np.testing.assert_allclose(fl.states[STEPS, :14], predicted[:14], rtol=0, atol=1e-9)
    law.reset()
    flight.integrate(HELI.linearize(), law, fl.t[:STEPS + 2], x0, substeps=8)  # last call: k = STEPS
    np.testing.assert_allclose(law._position, predicted[14:], rtol=0, atol=1e-9)
    assert law.loop_radius(HELI) == pytest.approx(np.abs(np.linalg.eigvals(M)).max(), rel=1e-14)
    # a batch of scaled models: one loop per row, row s that of the model scaled by row s
    factors = {"L_b": [1.0, 0.5], "Z_w": [1.0, 3.0]}
    loops = law.sampled_loop(HELI.scaled(factors))
    np.testing.assert_allclose(loops[0], M, rtol=1e-12, atol=1e-14)
    one = law.sampled_loop(HELI.scaled({k: v[1:] for k, v in factors.items()}))
    np.testing.assert_allclose(loops[1], one[0], rtol=1e-12, atol=1e-14)
    assert not np.allclose(loops[1], M)


def test_tracker_sampled_loop_is_the_flown_linear_loop():
    # At rest the plan is the hover trim (zero) and the schedule uses one point, sigma = 0;
    # on the linear truth model [x; xi]_k = M^k [x_0; 0] while no input reaches a limit.
    ctl = tracker.tracker(HELI, REST)
    np.testing.assert_array_equal(ctl.schedule_points, [[0.0, 0.0]])
    assert not np.any(ctl.plan_x) and not np.any(ctl.plan_u)
    M = ctl.sampled_loops(HELI)
    assert M.shape == (1, 20, 20)
    x0 = _perturbed_start()
    fl = flight.fly(HELI.linearize(), ctl, REST, x0=x0, substeps=8)
    assert np.all(np.abs(fl.u) < 0.5 * ctl.upper)
    predicted = np.linalg.matrix_power(M[0], STEPS) @ np.concatenate([x0, np.zeros(3)])
    np.testing.assert_allclose(fl.states[STEPS], predicted[:17], rtol=0, atol=1e-9)
    ctl.reset()
    flight.integrate(HELI.linearize(), ctl, fl.t[:STEPS + 1], x0, substeps=8)  # xi after k = STEPS - 1
    np.testing.assert_allclose(ctl.integral, predicted[17:], rtol=0, atol=1e-9)
    assert ctl.loop_radius(HELI) < 1.0


def test_tracker_loop_radius_covers_the_schedule_the_flight_uses(hop_tracker):
    points = hop_tracker.schedule_points
    assert len(points) >= 2 and {0.0} <= set(points[:, 0])       # hover and the leg's speeds
    radius = [float(metrics.spectral_radius(M)) for M in hop_tracker.sampled_loops(HELI)]
    # the same eigenvalue routine on the same matrices, stacked or one by one: equal
    assert hop_tracker.loop_radius(HELI) == max(radius) and max(radius) < 1.0
    # factor 1 is the nominal model; a scaled batch gives one radius per row
    factors = [1.0, 0.7, 1.4]
    batch = hop_tracker.loop_radius(HELI.scaled({"M_a": factors}))
    assert batch.shape == (3,) and batch[0] == pytest.approx(max(radius), rel=1e-12)
    for f, r in zip(factors, batch, strict=True):
        assert r == pytest.approx(hop_tracker.loop_radius(HELI.scaled({"M_a": [f]}))[0], rel=1e-12)
    assert batch[1] != pytest.approx(batch[0], rel=1e-9)


# ------------------------------------------------------------------------------ bad input

def _law():
    return controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP)


@pytest.mark.parametrize("call, match", [
    (lambda: flight.fly(HELI, _law(), HOP, dt=0.02), "controller: its sample period 0.01 s differs"),
    (lambda: flight.fly(HELI, _law(), HOP, dt=0.0), "dt must be > 0"),
    (lambda: flight.fly(HELI, _law(), HOP, dt=100.0), "dt must be <= the reference duration"),
    (lambda: flight.fly(HELI, _law(), "rectangle"), "reference must be a Reference"),
    (lambda: flight.fly("R-50", _law(), HOP), "heli must be"),
    (lambda: flight.fly(HELI.scaled({"X_u": [1.0]}), _law(), HOP), "heli: fly flies one aircraft"),
    (lambda: flight.fly(HELI, object(), HOP), "controller must implement the interface of r50lib.controller"),
    (lambda: flight.fly(HELI, controller.paper_law(tracking.design(model.r50("hover"), 1, 1, 1),
                                                   tr.from_waypoints([(3, 0, 0)], 1, DT, 0)), HOP),
     "controller: planned for"),
    (lambda: flight.fly(HELI, _law(), HOP, x0=np.zeros(14)), "x0 must have shape"),
    (lambda: flight.fly(HELI, _law(), HOP, x0=np.full(17, np.nan)), "x0 must contain only finite"),
    (lambda: flight.fly(HELI, _law(), HOP, wind=[1.0, 2.0]), "wind must be None, a constant"),
    (lambda: flight.fly(HELI, _law(), HOP, wind=np.zeros((7, 3))), "wind must be None, a constant"),
    (lambda: flight.fly(HELI, _law(), HOP, wind=[1.0, np.nan, 0.0]), "wind must contain only"),
    (lambda: flight.fly(HELI, _law(), HOP, wind=lambda t: [1.0, 2.0]), r"wind\(t\) must return"),
    (lambda: flight.fly(HELI.linearize(), _law(), HOP, wind=[1.0, 0, 0]), "wind: a linear truth"),
    (lambda: flight.fly(HELI, _law(), HOP, substeps=0), "substeps"),
    (lambda: controller.paper_law("design", HOP), "design must be a TrackingDesign"),
    (lambda: controller.paper_law(tracking.design(model.r50("hover"), 1, 1, 1), HOP, bounds="clip"),
     "bounds"),
    (lambda: tracker.tracker(HELI, HOP, heading="north"), "heading"),
    (lambda: tracker.tracker(HELI, HOP, feedforward="none"), "feedforward"),
    (lambda: tracker.tracker(HELI, HOP, schedule_step=0.0), "schedule_step"),
    (lambda: tracker.tracker(HELI, HOP, dt=-1.0), "dt"),
    (lambda: tracker.tracker(HELI, HOP, plan={"max_position_error": (0.25, -1)}),
     "plan: max_position_error must be > 0"),
    (lambda: tracker.tracker(HELI, HOP, regulator={"max_state": {"nope": 1.0}}),
     "regulator: max_state has unknown"),
    (lambda: tracker.tracker(HELI, HOP, plan={"eta": 1.0}), "plan must be a mapping with keys"),
    (lambda: tracker.tracker(HELI, HOP, error_limit=(1.0, 0.0)), "error_limit"),
    (lambda: tracker.tracker(HELI.scaled({"X_u": [1.0]}), HOP), "heli must be an unscaled"),
    (lambda: tracker.tracker(HELI, tr.from_waypoints([(600.0, 0, 0)], 60.0, 0.1, hold=0)),
     "reference: velocity_ned: no trim"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_kinds_name_every_controller_class():
    for kind, where in controller.KINDS.items():
        module, name = where.split(":")
        cls = getattr(importlib.import_module(module), name)
        assert issubclass(cls, controller.Controller) and cls.kind == kind


def test_load_reads_every_kind_in_a_fresh_interpreter(tmp_path, hop_tracker):
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP)
    mpc = mpc_tracker.mpc_tracker(HELI, HOP, DT, horizon=1.0)
    for ctl, name in ((hop_tracker, "tracker.json"), (mpc, "mpc.json"), (law, "law.json")):
        path = ctl.export(tmp_path / name)
        code = ("import sys; from r50lib.controller import load; c = load(sys.argv[1]); "
                "print(type(c).__module__, type(c).__name__, c.label)")
        done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                              text=True, check=False,
                              env={**os.environ, "PYTHONPATH": str(Path(controller.__file__).parents[1])})
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip().split(maxsplit=2) == [type(ctl).__module__, type(ctl).__name__, ctl.label]


def test_the_package_reaches_the_truth_model_and_its_controllers():
    import r50lib

    assert r50lib.R50 is R50 and r50lib.fly is flight.fly and r50lib.load is controller.load
    assert r50lib.paper_law is controller.paper_law
    assert r50lib.tracker is tracker and r50lib.mpc_tracker is mpc_tracker     # the modules
    assert {"R50", "fly", "paper_law", "tracker", "mpc_tracker", "load"} <= set(r50lib.__all__)


def test_reprs_of_the_controllers_and_their_flights(tmp_path, hop_tracker):
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP,
                               bounds="saturate")
    assert repr(law) == "PaperLaw(dt 0.01 s, R-50 hover, eta=1, saturated (eq. 56), 15.21 s plan)"
    # Read back from its file the law has no design: its plant is not known.
    loaded = controller.load(law.export(tmp_path / "law.json"))
    assert repr(loaded) == "PaperLaw(dt 0.01 s, eta=1, saturated (eq. 56), 15.21 s plan)"
    assert repr(hop_tracker) == (
        "Tracker(dt 0.01 s, heading hold, preview feedforward, 2x2 gain schedule, 15.21 s plan)")
    window = tracker.tracker(HELI, HOP.window(2.0, 8.0), heading="course", feedforward="trim")
    assert repr(window) == (
        "Tracker(dt 0.01 s, heading course, trim feedforward, 2x3 gain schedule, 6 s plan from t = 2 s)")
    flown = flight.fly(HELI, hop_tracker, HOP, substeps=2)
    assert repr(flown) == ("Flight('flight-worthy tracker (preview plan, heading hold)', 2 substeps, "
                           "0 to 15.21 s at dt 0.01 s; stable)")
    fast = flight.fly(HELI, controller.paper_law(tracking.design(model.r50("hover"), 5.0, 1.0, 1.0),
                                                 HOP), HOP, substeps=1)
    text = repr(fast)
    assert text.startswith("Flight(\"paper's law (unbounded, eq. 33; R-50 hover)\", "
                           "0 to 15.21 s at dt 0.01 s; ")
    for obj in (law, hop_tracker, flown, fast):
        assert "\n" not in repr(obj) and len(repr(obj)) <= 120


def test_the_distinct_rows_of_a_linearization_are_numpys_unique_in_order_of_appearance():
    """``linearize_along`` discretizes each distinct (x[:14], u) once: the rows found in one
    pass are those of ``numpy.unique``, each row's index points at its own, and a row
    repeated after others (a leg flown again) is found again; 0 and -0 are one."""
    rng = np.random.default_rng(3)
    legs = rng.normal(size=(6, 5))
    rows = np.repeat(legs[[0, 1, 2, 1, 3, 0, 4, 5, 5]], rng.integers(1, 9, size=9), axis=0)
    rows = np.vstack([rows, rng.normal(size=(20, 5)), np.zeros(5), -np.zeros(5)])
    points, index = sampled._distinct_rows(rows)
    np.testing.assert_array_equal(points[index], rows)
    unique = np.unique(rows, axis=0)
    assert points.shape == unique.shape
    np.testing.assert_array_equal(points[np.lexsort(points.T[::-1])], unique)
    first = [int(np.flatnonzero((rows == p).all(axis=1))[0]) for p in points]
    assert first == sorted(first)
