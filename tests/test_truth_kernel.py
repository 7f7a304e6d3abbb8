"""The compiled truth model (r50lib._truth_kernel) against the NumPy reference of r50lib.nonlinear.

The state derivative and the Runge-Kutta steps must agree with the reference
(:meth:`r50lib.nonlinear.R50.f_unchecked`, the NumPy steps of :mod:`r50lib.sampled`) to
1e-12 relative on random states, inputs and winds, for one model and for scaled ones,
one row and a batch; whole flights to 1e-9 ft; without numba the package must fly the
same flights on the reference path, saying so once; the public checks stay as they were.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from r50lib import _numba, _truth_kernel, controller, flight, model, sampled, tracker, tracking
from r50lib import trajectories as tr
from r50lib.nonlinear import NSTATES, R50

pytestmark = pytest.mark.skipif(
    not sampled._KERNELS.usable(),
    reason=f"the compiled kernels are not available: {sampled._KERNELS.reason}")

HELI = R50()
SCALED = HELI.scaled({"X_u": [0.8, 1.0, 1.3, 0.9, 1.1], "M_a": [1.2, 1.0, 0.7, 1.05, 0.95],
                      "g": [1.0, 1.01, 0.99, 1.0, 1.02], "Z_col": [0.9, 1.1, 1.0, 1.2, 0.8]})
S = SCALED.batch_shape[0]
DT = 0.01


def _states(rng, rows=()):
    """Random states far from hover: speeds to 20 ft/s, rates to 1 rad/s, attitudes to
    60 deg of bank and pitch, any heading, positions to 1000 ft."""
    x = rng.uniform(-1.0, 1.0, size=rows + (NSTATES,))
    x[..., [0, 1, 8]] *= 20.0
    x[..., [4, 5]] *= np.deg2rad(60.0)
    x[..., 13] *= np.pi
    x[..., 14:] *= 1000.0
    return x


def _inputs(rng, rows=()):
    return rng.uniform(-0.2, 0.2, size=rows + (4,))


def _close(got, want, rtol=1e-12):
    """Agreement to ``rtol`` relative to the size of each row (a component that cancels
    to near zero is compared on the scale of its row)."""
    assert got.shape == want.shape
    gap = np.abs(got - want) / np.max(np.abs(want), axis=-1, keepdims=True)
    assert np.all(gap <= rtol), f"largest relative gap {gap.max():.3g} > {rtol:g}"


def _winds(rng, rows):
    """Calm, a wind shared by every row, and one per row (N, E, D ft/s)."""
    return [None, rng.normal(scale=8.0, size=3)] + ([rng.normal(scale=8.0, size=(rows, 3))]
                                                    if rows > 1 else [])


@pytest.mark.parametrize("heli, rows", [(HELI, 1), (HELI, 7), (SCALED, S)], ids=["one", "batch", "scaled"])
def test_the_derivative_is_the_reference(heli, rows):
    rng = np.random.default_rng(1)
    x, u = _states(rng, (rows,)), _inputs(rng, (rows,))
    for wind in _winds(rng, rows):
        want = heli.f_unchecked(x, u, wind)
        arg = np.zeros((0, 3)) if wind is None else np.atleast_2d(wind)
        _close(_truth_kernel.derivative(*heli._sparse, x, u, arg), want)
        if rows == 1:                  # the reference's path on Python floats, (17,)
            _close(_truth_kernel.derivative(*heli._sparse, x, u, arg)[0],
                   heli.f_unchecked(x[0], u[0], None if wind is None else wind))


@pytest.mark.parametrize("heli, shape", [(HELI, ()), (HELI, (6,)), (SCALED, (S,))],
                         ids=["one", "batch", "scaled"])
def test_one_step_is_the_reference(heli, shape):
    rng = np.random.default_rng(2)
    x, u = _states(rng, shape), _inputs(rng, shape)
    rows = shape[0] if shape else 1
    for wind in _winds(rng, rows):
        winds = (None,) * 3 if wind is None else (wind, 1.1 * wind, 0.9 * wind)
        for h in (1e-3, 0.01, 0.1):
            got = sampled.rk4_step(heli, x, u, h, winds, compiled=True)
            want = sampled.rk4_step(heli, x, u, h, winds, compiled=False)
            assert got.shape == want.shape == shape + (NSTATES,)
            _close(got, want)
            assert not np.array_equal(got, x)


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("heli, shape", [(HELI, ()), (HELI, (6,)), (SCALED, (S,))],
                         ids=["one", "batch", "scaled"])
def test_a_sample_of_substeps_is_the_reference(heli, shape, substeps):
    rng = np.random.default_rng(3)
    x, u = _states(rng, shape), _inputs(rng, shape)
    rows = shape[0] if shape else 1
    for wind in _winds(rng, rows):
        over = None if wind is None else (wind, rng.normal(size=np.shape(wind)))
        got = sampled.rk4_sample(heli, x, u, DT / substeps, substeps, over, compiled=True)
        want = sampled.rk4_sample(heli, x, u, DT / substeps, substeps, over, compiled=False)
        _close(got, want)


def test_arguments_the_kernels_do_not_take_step_on_the_reference_path():
    rng = np.random.default_rng(4)
    x, u = _states(rng, (2, 3)), _inputs(rng, (2, 3))          # two batch axes
    np.testing.assert_array_equal(sampled.rk4_step(HELI, x, u, DT, compiled=True),
                                  sampled.rk4_step(HELI, x, u, DT, compiled=False))
    one, u = _states(rng), _inputs(rng)                         # one state, S models
    got = sampled.rk4_step(SCALED, one, u, DT, compiled=True)
    assert got.shape == (S, NSTATES)
    np.testing.assert_array_equal(got, sampled.rk4_step(SCALED, one, u, DT, compiled=False))


def test_a_sample_is_its_steps():
    """One compiled call of 4 substeps is 4 steps, each with its stage winds."""
    rng = np.random.default_rng(5)
    x, u = _states(rng, (4,)), _inputs(rng, (4,))
    start, slope = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    h, m = 0.005, 4
    want = x
    for j in range(m):
        want = sampled.rk4_step(HELI, want, u, h, tuple(start + (s / m) * slope
                                                         for s in (j, j + 0.5, j + 1)),
                                compiled=True)
    _close(sampled.rk4_sample(HELI, x, u, h, m, (start, slope), compiled=True), want)


HOP = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, DT, hold=1.0, max_accel=1.0)


@pytest.fixture(scope="module")
def hop_tracker():
    return tracker.tracker(HELI, HOP)


def _fly(ctl, heli, x0, compiled, **kw):
    ctl.reset()
    return flight.integrate(heli, ctl, HOP.t, x0, compiled=compiled, **kw)


def test_a_tracker_flight_is_the_reference(hop_tracker):
    x0 = controller.hover_start(HOP)
    n = HOP.t.size
    t = HOP.t
    gust = np.column_stack([2.0 * np.sin(t), np.cos(0.5 * t), 0.2 * t])
    for kw in ({}, {"wind": [0.0, 6.0, -1.0]}, {"wind": gust},
               {"wind": lambda s: np.array([np.sin(s), 2.0, 0.0])}, {"substeps": 3}):
        got, u_got = _fly(hop_tracker, HELI, x0, True, **kw)
        want, u_want = _fly(hop_tracker, HELI, x0, False, **kw)
        assert got.shape == (n, NSTATES) and np.isfinite(got).all()
        np.testing.assert_allclose(got[:, 14:], want[:, 14:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(u_got, u_want, rtol=0, atol=1e-10)
    # the tracker tracks: within a foot of the reference at every sample
    assert np.abs(got[:, 14:] * [1, 1, -1] - HOP.position).max() < 1.0


def test_a_monte_carlo_batch_is_the_reference(hop_tracker):
    """S scaled aircraft, one gust record each: the batch of :func:`r50lib.robustness.monte_carlo`."""
    rng = np.random.default_rng(6)
    x0 = np.tile(controller.hover_start(HOP), (S, 1))
    gusts = rng.normal(scale=2.0, size=(S, HOP.t.size, 3))
    got, _ = _fly(hop_tracker, SCALED, x0, True, wind=gusts)
    want, _ = _fly(hop_tracker, SCALED, x0, False, wind=gusts)
    np.testing.assert_allclose(got[..., 14:], want[..., 14:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_a_batch_of_tracker_flights_is_each_row_flown_alone(hop_tracker):
    """A batch flown compiled (:func:`r50lib._truth_kernel.fly_tracker_rows`: in one call,
    and in the observer's blocks) is each row flown alone (:func:`r50lib._truth_kernel.
    fly_tracker`) and the NumPy batch sample by sample: calm, a constant wind, a record
    for every row, one record per row, several substeps; a row beyond the threshold at
    its start and a row thrown out by a gust in the second block stop where they stop
    alone, NaN from then on, while the others fly on."""
    rng = np.random.default_rng(12)
    rows, t = 5, HOP.t
    x0 = np.tile(controller.hover_start(HOP), (rows, 1))
    x0[:, 14:17] += rng.normal(scale=[2.0, 2.0, 0.5], size=(rows, 3))
    x0[:, :4] += rng.normal(scale=0.3, size=(rows, 4))
    x0[3, 14] = 2e9                                     # beyond the threshold at once
    records = rng.normal(scale=2.0, size=(rows, t.size, 3))
    records[4, 300] = [1e12, 0.0, 0.0]                  # row 4 is thrown out at sample 299
    for kw in ({}, {"wind": [0.0, 6.0, -1.0]}, {"wind": records[0]}, {"wind": records},
               {"wind": records, "substeps": 3}):
        got, u_got = _fly(hop_tracker, HELI, x0, True, **kw)
        seen = []
        hop_tracker.reset()
        last = flight.integrate(HELI, hop_tracker, t, x0, compiled=True,
                                observer=lambda k, x, u, seen=seen: seen.append((k, x, u)), **kw)
        assert seen[0][1].shape[0] == flight.OBSERVER_BLOCK < t.size
        _same_blocks(seen, got, u_got)
        np.testing.assert_array_equal(last, got[-1])
        want, u_want = _fly(hop_tracker, HELI, x0, False, **kw)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(u_got, u_want, rtol=0, atol=1e-10)
        for s in range(rows):
            one = {**kw, "wind": records[s]} if kw.get("wind") is records else kw
            alone, u_alone = _fly(hop_tracker, HELI, x0[s], True, **one)
            np.testing.assert_allclose(got[:, s], alone, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(u_got[:, s], u_alone, rtol=0, atol=1e-12)
        lost = [int(np.argmax(np.isnan(got[:, s]).any(axis=-1))) for s in range(rows)]
        assert lost[3] == 1 and np.isfinite(u_got[0, 3]).all() and np.isnan(u_got[1:, 3]).all()
        assert (lost[4] == 300) is (kw.get("wind") is records)
        assert np.isfinite(got[:, :3]).all()


_PROBES = textwrap.dedent("""
    import json
    import numpy as np
    from r50lib import _truth_kernel as kernel, controller, flight, tracker, trajectories as tr
    from r50lib.nonlinear import R50
    kernel.probe()
    single = len(kernel.fly_tracker_rows.signatures)
    ref = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, 0.1, hold=1.0, max_accel=1.0)
    ctl = tracker.tracker(R50(), ref, 0.1)
    fleet = R50().scaled({"X_u": [0.8, 1.2], "M_a": [1.1, 0.9]})
    states, _ = flight.integrate(fleet, ctl, ref.t, np.tile(controller.hover_start(ref), (2, 1)),
                                 compiled=True)
    print(json.dumps([single, len(kernel.fly_tracker_rows.signatures),
                      bool(np.isfinite(states).all())]))
""")


@pytest.mark.slow
def test_the_batch_of_flights_is_compiled_once_at_its_own_probe_not_with_the_single_flights():
    """A user who never flies a batch never compiles (nor loads) its kernel, and a batch of
    scaled models (a Monte Carlo's) runs the one the batch's probe compiled."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", _PROBES], env=env, capture_output=True,
                         text=True, timeout=600, check=True).stdout
    assert json.loads(out) == [0, 1, True]


def test_a_batch_whose_kernel_fails_its_probe_flies_sample_by_sample(hop_tracker, monkeypatch):
    """The batch's own probe failing sends a batch to the per-sample path (the compiled law
    of :meth:`r50lib.tracker.Tracker.__call__`), which flies it alike, saying so once."""
    def failing():
        raise TypeError("no such signature")
    broken = _numba.Kernels("the test's batch", "install numba", lambda: _truth_kernel,
                                    probe="probe_broken")
    monkeypatch.setattr(_truth_kernel, "probe_broken", failing, raising=False)
    monkeypatch.setattr(tracker, "_BATCH_KERNELS", broken)
    monkeypatch.setattr(_numba, "_warned", set())
    x0 = np.tile(controller.hover_start(HOP), (3, 1))
    x0[:, 14] += [0.0, 1.0, -2.0]
    with pytest.warns(RuntimeWarning, match=r"the test's batch runs on its slower NumPy reference "
                                            r"path: its compiled kernels fail here \(TypeError"):
        got, u_got = _fly(hop_tracker, HELI, x0, True)
    assert broken.reason and not broken.usable()
    monkeypatch.undo()
    want, u_want = _fly(hop_tracker, HELI, x0, True)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u_got, u_want, rtol=0, atol=1e-12)


def test_the_saturated_paper_law_flies_alike():
    """The paper's Case 3 law (cruise design) saturated by eq. 56 on the truth model: the
    same flight on both paths (and, were it to diverge, the same sample where it stops)."""
    ref = tr.from_waypoints([(200.0, 0.0, 0.0)], 10.0, DT, hold=0.0)
    law = controller.paper_law(tracking.design(model.r50("cruise"), eta=5, Q=1, R=1), ref,
                               bounds="saturate")
    runs = []
    for compiled in (True, False):
        law.reset()
        runs.append(flight.integrate(HELI, law, ref.t, controller.hover_start(ref),
                                     compiled=compiled)[0])
    lost = [int(np.flatnonzero(~np.isfinite(r).all(axis=1))[0]) if not np.isfinite(r).all()
            else r.shape[0] for r in runs]
    assert lost[0] == lost[1]
    early = slice(0, min(lost[0], 200))
    np.testing.assert_allclose(runs[0][early], runs[1][early], rtol=1e-9, atol=1e-9)


def test_the_tracker_flies_one_aircraft_as_a_batch_of_one(hop_tracker):
    """The single-flight arithmetic of the tracker (its error limits on floats) is the
    batched one, also where the error limits act."""
    rng = np.random.default_rng(7)
    for k in range(0, 200, 7):
        x = controller.hover_start(HOP) + 0.05 * _states(rng) / 20.0
        x[14:17] += rng.normal(scale=[3.0, 3.0, 1.0])
        hop_tracker.reset()
        hop_tracker._next = k
        hop_tracker._xi = rng.normal(scale=0.1, size=3)
        xi = hop_tracker._xi.copy()
        one = hop_tracker(HOP.t[k], x)
        after = hop_tracker.integral
        hop_tracker._next, hop_tracker._xi = k, xi[None]
        batch = hop_tracker(HOP.t[k], x[None])
        np.testing.assert_allclose(one, batch[0], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(after, hop_tracker.integral[0], rtol=1e-13, atol=1e-15)


def test_the_compiled_tracker_law_is_the_single_flight_law_row_by_row(hop_tracker):
    """The batched law in the kernels (:func:`r50lib._truth_kernel.tracker_law`) against
    the tracker flown one row at a time (``Tracker._one``) and against its NumPy batch:
    rows near the plan, beyond the error limits, on an input limit, and a row of NaN."""
    rng = np.random.default_rng(8)
    S = 40
    limited = saturated = free = 0
    for k in (0, 1, 57, 150, HOP.t.size - 2):
        x = hop_tracker.plan_x[k] + 0.02 * _states(rng, (S,)) / 20.0
        x[:, 14:17] = hop_tracker.plan_x[k, 14:17] + rng.normal(scale=[2.0, 2.0, 1.0], size=(S, 3))
        x[:8, 14:17] = hop_tracker.plan_x[k, 14:17] + rng.normal(scale=0.1, size=(8, 3))
        x[8:12, 2:4] += 5.0                       # rates that put the cyclic on its limits
        x[-1] = np.nan
        xi = rng.normal(scale=0.2, size=(S, 3))
        hop_tracker._next, hop_tracker._xi = k, xi.copy()
        got = hop_tracker(HOP.t[k], x)
        got_xi = hop_tracker.integral
        hop_tracker._next, hop_tracker._xi = k, xi.copy()
        batch = hop_tracker._batch(k, x)
        np.testing.assert_allclose(got, batch, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(got_xi, hop_tracker.integral, rtol=1e-13, atol=1e-15)
        for s in range(S):
            hop_tracker._next, hop_tracker._xi = k, xi[s].copy()
            one = hop_tracker(HOP.t[k], x[s])
            np.testing.assert_allclose(got[s], one, rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(got_xi[s], hop_tracker.integral, rtol=1e-13, atol=1e-15)
        assert np.isnan(got[-1]).all() and np.isnan(got_xi[-1]).all()
        error = np.hypot(*(x[:-1, 14:16] - hop_tracker.plan_x[k, 14:16]).T)
        limited += int((error > hop_tracker.error_limit[0]).sum())
        on_limit = ((got[:-1] == hop_tracker.lower) | (got[:-1] == hop_tracker.upper)).any(axis=1)
        saturated += int(on_limit.sum())
        free += int((~on_limit & (error < hop_tracker.error_limit[0])).sum())
    assert limited and saturated and free      # every branch of the law was taken
    hop_tracker.reset()


def test_bad_compiled_is_refused_before_any_work(hop_tracker):
    calls = []

    class Counting:
        def __call__(self, t, x):
            calls.append(t)
            return np.zeros(4)

    for bad in ("yes", 1, 0.0):
        with pytest.raises(ValueError, match="compiled must be True, False or None"):
            flight.integrate(HELI, Counting(), HOP.t, controller.hover_start(HOP), compiled=bad)
        with pytest.raises(ValueError, match="compiled must be True, False or None"):
            sampled.rk4_step(HELI, np.zeros(NSTATES), np.zeros(4), DT, compiled=bad)
    assert calls == []
    # the public checks are where they were
    with pytest.raises(ValueError, match="x must have shape"):
        HELI.f(np.zeros(16), np.zeros(4))
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        flight.integrate(HELI, Counting(), HOP.t, controller.hover_start(HOP), substeps=0)
    with pytest.raises(ValueError, match="substeps must be at least 5"):
        flight.fly(HELI, tracker.tracker(HELI, HOP, 0.5), HOP, 0.5, substeps=1)
    assert calls == []


_WITHOUT = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import r50lib
    print(json.dumps("r50lib._truth_kernel" in sys.modules))
    from r50lib import controller, flight, model, sampled, tracking, trajectories as tr
    from r50lib.nonlinear import R50
    ref = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, 0.01, hold=1.0, max_accel=1.0)
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), ref)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = flight.fly(R50(), law, ref, wind=[1.0, 2.0, 0.0])
        second = flight.fly(R50(), law, ref)
    notes = [str(w.message) for w in caught if "reference path" in str(w.message)]
    try:
        sampled.rk4_step(R50(), np.zeros(17), np.zeros(4), 0.01, compiled=True)
        refused = "no"
    except ValueError as exc:
        refused = str(exc)
    print(json.dumps({"first": first.states.tolist(), "second": second.states.tolist(),
                      "notes": notes, "refused": refused,
                      "loaded": "r50lib._truth_kernel" in sys.modules}))
""")


@pytest.mark.slow
@pytest.mark.parametrize("variable", ["1", ""])
def test_without_numba_the_reference_path_flies_the_same_and_says_so_once(variable):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "R50LIB_NO_NUMBA": variable}
    lines = subprocess.run([sys.executable, "-c", _WITHOUT], env=env, capture_output=True,
                           text=True, timeout=600, check=True).stdout.splitlines()
    assert json.loads(lines[0]) is False           # import r50lib does not load the kernels
    out = json.loads(lines[1])
    assert out["loaded"] is not bool(variable)    # the kernels are imported only where numba runs
    ref = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, DT, hold=1.0, max_accel=1.0)
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), ref)
    here = [flight.fly(HELI, law, ref, wind=[1.0, 2.0, 0.0]).states, flight.fly(HELI, law, ref).states]
    for there, mine in zip((out["first"], out["second"]), here, strict=True):
        np.testing.assert_allclose(np.array(there), mine, rtol=1e-9, atol=1e-9)
    if variable:
        assert len(out["notes"]) == 1 and "R50LIB_NO_NUMBA" in out["notes"][0]
        assert "truth model" in out["notes"][0]
        assert "compiled=True needs the compiled kernels" in out["refused"]
    else:
        assert out["notes"] == [] and out["refused"] == "no"


def _law_state(ctl):
    """What a controller keeps between samples: its sample counter and its integrals."""
    if isinstance(ctl, tracker.Tracker):
        return ctl._next, [None if ctl._xi is None else np.array(ctl._xi)]
    return ctl._next, [None if v is None else np.array(v) for v in (ctl._position, ctl._velocity)]


def _same_law_state(got, want, atol):
    assert got[0] == want[0]
    for a, b in zip(got[1], want[1], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=atol)


def _hop_laws(hop_tracker):
    """The tracker and the paper's law, unbounded and saturated by eq. 56 (Case 3 weights on
    the hover model, whose inputs leave the limits)."""
    hover = tracking.design(model.r50("hover"), eta=5, Q=1, R=1)
    return {"tracker": hop_tracker,
            "paper": controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), HOP),
            "paper_saturated": controller.paper_law(hover, HOP, bounds="saturate")}


def _same_blocks(seen, states, inputs):
    """The observer's blocks ``seen`` ((k, states, inputs) each) are consecutive from
    sample 0, the last one with one input fewer, and make up ``states`` and ``inputs``."""
    starts = [k for k, _, _ in seen]
    sizes = [x.shape[0] for _, x, _ in seen]
    assert starts == list(np.cumsum([0] + sizes[:-1]))
    assert [u.shape[0] for _, _, u in seen] == sizes[:-1] + [sizes[-1] - 1]
    np.testing.assert_array_equal(np.concatenate([x for _, x, _ in seen]), states)
    np.testing.assert_array_equal(np.concatenate([u for _, _, u in seen]), inputs)


@pytest.mark.parametrize("law", ["tracker", "paper", "paper_saturated"])
def test_a_whole_compiled_flight_is_the_reference_flown_sample_by_sample(hop_tracker, law):
    """:func:`r50lib.flight.integrate` flies a controller with a compiled law in one call
    (its ``_fly_compiled``): calm, a constant wind, a record on the grid, several substeps,
    with an observer; the same states, inputs and controller state as the NumPy samples."""
    ctl = _hop_laws(hop_tracker)[law]
    x0 = controller.hover_start(HOP) + np.r_[np.zeros(14), 0.4, -0.3, 0.2]
    t = HOP.t
    gust = np.column_stack([2.0 * np.sin(t), np.cos(0.5 * t), 0.2 * t])
    saturated = 0
    for kw in ({}, {"wind": [0.0, 6.0, -1.0]}, {"wind": gust}, {"substeps": 3}):
        got, u_got = _fly(ctl, HELI, x0, True, **kw)
        after = _law_state(ctl)
        want, u_want = _fly(ctl, HELI, x0, False, **kw)
        assert np.isfinite(got).all()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        np.testing.assert_allclose(u_got, u_want, rtol=0, atol=1e-10)
        _same_law_state(after, _law_state(ctl), 1e-9)
        saturated += int(((u_got == ctl.lower) | (u_got == ctl.upper)).any(axis=1).sum())
        seen = []
        ctl.reset()
        last = flight.integrate(HELI, ctl, t, x0, compiled=True,
                                observer=lambda k, x, u, seen=seen: seen.append((k, x.copy(), u)),
                                **kw)
        _same_blocks(seen, got, u_got)
        assert np.array_equal(last, got[-1])
    assert (saturated > 0) is (law != "paper")     # the bounded laws meet their limits


@pytest.mark.parametrize("law", ["tracker", "paper", "paper_saturated"])
def test_one_compiled_sample_is_the_reference_to_rounding(hop_tracker, law):
    """A flight of one sample from random states far from the plan, the controller part
    way along its plan with its integrals set: the law's branches (error limits, inputs on
    their limits, the integral frozen) each to 1e-12 relative."""
    rng = np.random.default_rng(11)
    ctl = _hop_laws(hop_tracker)[law]
    branches = set()
    for trial in range(60):
        k = int(rng.integers(0, HOP.t.size - 1))
        x = ctl.reference_position[k] * [1, 1, -1]
        near = trial % 3 == 0
        x0 = np.r_[_states(rng)[:14] * (0.002 if near or trial % 2 else 0.05),
                   x + rng.normal(scale=0.05 if near else 1.0, size=3)]
        if law == "tracker" and near:
            x0[:14] += ctl.plan_x[k, :14]
        memory = ([rng.normal(scale=0.3, size=3)] if law == "tracker" else
                  [x + rng.normal(size=3), rng.normal(size=3)])
        if near and law == "tracker":
            memory = [0.01 * memory[0]]
        runs = []
        for compiled in (True, False):
            ctl.reset()
            ctl._next = k
            if k and law == "tracker":
                ctl._xi = memory[0].copy()
            elif k:
                ctl._position, ctl._velocity = memory[0].copy(), memory[1].copy()
            states, u = flight.integrate(HELI, ctl, HOP.t[k:k + 2], x0, compiled=compiled)
            runs.append((states, u, _law_state(ctl)))
        (x_c, u_c, s_c), (x_r, u_r, s_r) = runs
        _close(x_c, x_r)
        _close(u_c, u_r)
        assert s_c[0] == s_r[0] == k + 1
        for a, b in zip(s_c[1], s_r[1], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
        clipped = bool(((u_r == ctl.lower) | (u_r == ctl.upper)).any())
        branches.add(("clipped" if clipped else "free",
                      law == "tracker" and bool(np.hypot(*(x0[14:16] - ctl.plan_x[k, 14:16]))
                                                > ctl.error_limit[0])))
    wanted = {"tracker": {("free", False), ("clipped", True), ("free", True)},
              "paper": {("free", False)}, "paper_saturated": {("clipped", False)}}[law]
    assert wanted <= branches


def test_a_compiled_flight_stops_where_the_reference_stops():
    """A law that diverges (the Case 3 gain with its sign turned), one whose input is NaN
    at once (an infinite gain on a zero error), and one beyond the threshold in the first
    sample: both paths stop after the same sample, NaN from there on, and leave the
    controller at the same sample."""
    design = tracking.design(model.r50("hover"), eta=5, Q=1, R=1)
    x0 = controller.hover_start(HOP) + np.r_[0.5, np.zeros(16)]
    turned = controller.paper_law(design, HOP)
    turned.K, turned._ke, turned._kx = -turned.K, -turned._ke, -turned._kx
    turned._keT, turned._kxT = turned._ke.T, turned._kx.T
    turned._kernel_gains = (np.ascontiguousarray(turned._keT), np.ascontiguousarray(turned._kxT))
    nan = controller.paper_law(design, HOP, bounds="saturate")
    nan._kernel_gains = (np.full((3, 4), np.inf), nan._kernel_gains[1])
    nan._keT = nan._kernel_gains[0]
    huge = controller.paper_law(design, HOP)
    huge._kernel_gains = tuple(1e12 * g for g in huge._kernel_gains)
    huge._keT, huge._kxT = huge._kernel_gains
    stops = []
    for law in (turned, nan, huge):
        runs = [_fly(law, HELI, x0, compiled) + (law._next,) for compiled in (True, False)]
        (x_c, u_c, n_c), (x_r, u_r, n_r) = runs
        lost = [int(np.flatnonzero(np.isnan(x).any(axis=1))[0]) for x in (x_c, x_r)]
        assert lost[0] == lost[1] == n_c == n_r < HOP.t.size - 1
        assert np.isnan(x_c[lost[0]:]).all() and np.isnan(u_c[lost[0]:]).all()
        np.testing.assert_allclose(x_c[:lost[0]], x_r[:lost[0]], rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(np.isnan(u_c), np.isnan(u_r))
        stops.append(lost[0])
    assert stops[0] > 10 and stops[1] == stops[2] == 1


def test_times_other_than_the_controllers_samples_fly_sample_by_sample(hop_tracker):
    """A grid the controller is not planned for is flown sample by sample (the compiled
    flight declines it), so the controller refuses it at its first wrong time, as before."""
    t = HOP.t.copy()
    t[40:] += 0.5 * DT
    for law in _hop_laws(hop_tracker).values():
        law.reset()
        with pytest.raises(ValueError, match=r"expects its next sample t = 0\.4 s \(k = 40\)"):
            flight.integrate(HELI, law, t, controller.hover_start(HOP), compiled=True)
        assert law._next == 40
