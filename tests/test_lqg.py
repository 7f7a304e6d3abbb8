"""The estimator in the loop: separation, flights with sensor noise, the file, the Monte Carlo."""

import json

import numpy as np
import pandas as pd
import pytest

from r50lib import controller, estimation, flight, lqg, model, robustness, sensors, tracking, trajectories
from r50lib.nonlinear import R50
from r50lib.tracker import tracker

DT = 0.01


@pytest.fixture(scope="module")
def heli():
    return R50()


@pytest.fixture(scope="module")
def hop():
    return trajectories.from_waypoints([(20.0, 0.0, 0.0)], 5.0, DT, hold=1.0, max_accel=1.0)


@pytest.fixture(scope="module")
def trk(heli, hop):
    return tracker(heli, hop)


@pytest.fixture(scope="module")
def rtk_tracker(trk):
    return lqg.lqg(trk, sensors.load("rtk"), seed=3)


def _match(a, b) -> float:
    """The largest distance between the eigenvalues ``a`` and their nearest partners in ``b``."""
    rest, worst = list(b), 0.0
    for x in a:
        i = int(np.argmin([abs(x - y) for y in rest]))
        worst = max(worst, abs(x - rest.pop(i)))
    return worst


def test_separation_the_loops_poles_are_the_regulators_and_the_filters(heli, hop, single_rate):
    """On the design model at hover, single rate: the LQG loop's eigenvalues are those of
    the full-state loop, those of the estimator error and three zeros (the last velocity
    estimate the paper's trapezoid keeps is a delay)."""
    law = controller.paper_law(tracking.design(model.r50("hover"), eta=1, Q=1, R=1), hop)
    c = lqg.lqg(law, single_rate)
    loop = c.sampled_loop(heli)[0]
    f = c.filter
    expected = np.concatenate([np.linalg.eigvals(law.sampled_loop(heli)),
                               np.linalg.eigvals(f.Phi @ (np.eye(estimation.NFILTER) - f.gains[0] @ f.C)),
                               np.zeros(3)])
    assert loop.shape == (40, 40)
    assert _match(np.linalg.eigvals(loop), expected) < 1e-9
    assert float(c.loop_radius(heli)) == pytest.approx(float(law.loop_radius(heli)), abs=1e-9)


def test_the_tracker_with_the_filter_is_a_stable_loop(heli, rtk_tracker):
    radius = rtk_tracker.loop_radius(heli)
    assert 0.9 < radius < 1.0
    # A much slower filter on a faster aircraft: still a number, computed per model.
    scaled = heli.scaled({"L_b": [0.8, 1.2]})
    assert rtk_tracker.loop_radius(scaled).shape == (2,)


def test_an_lqg_flight_tracks_and_its_estimate_is_the_offline_filters(heli, hop, rtk_tracker, trk):
    wind = robustness.gusts(hop, "light", seed=2)[0]
    fl = flight.fly(heli, rtk_tracker, hop, wind=wind)
    full = flight.fly(heli, trk, hop, wind=wind)
    s, s_full = flight.summary(fl), flight.summary(full)
    assert s["max_error"] < 1.0 and not fl.diverged
    assert np.all(fl.u >= rtk_tracker.lower - 1e-15) and np.all(fl.u <= rtk_tracker.upper + 1e-15)
    # The sensors cost accuracy: the full-state flight in the same gusts does better.
    assert s_full["rms_a"] < s["rms_a"]
    # Replayed offline from the same seed, the filter gives the controller's estimate.
    y, _ = sensors.measure(rtk_tracker.suite, fl.states, DT, seed=3)
    replay = estimation.run(rtk_tracker.filter, y, fl.u, rtk_tracker.x0)
    assert np.allclose(replay[-2], rtk_tracker.estimate, rtol=0, atol=1e-9)   # its last sample
    table = estimation.error_table(fl.states, replay, rtk_tracker.filter.posterior, skip=50)
    assert table.loc["N", "rms"] < 3 * sensors.load("rtk").noise[0]


def test_the_paper_law_with_the_filter_flies_the_hop(heli, hop):
    law = controller.paper_law(tracking.design(model.r50("hover"), eta=1, Q=1, R=1), hop)
    c = lqg.lqg(law, sensors.load("rtk"), seed=1)
    fl = flight.fly(heli, c, hop)
    assert not fl.diverged and fl.stable
    assert c.design is law.design and c.bounds is None


def test_export_and_load_give_identical_flights(heli, hop, rtk_tracker, tmp_path):
    path = rtk_tracker.export(tmp_path / "lqg.json")
    back = controller.load(path)
    assert isinstance(back, lqg.LQG) and isinstance(back.inner, type(rtk_tracker.inner))
    wind = robustness.gusts(hop, "light", seed=5)[0]
    a = flight.fly(heli, rtk_tracker, hop, wind=wind)
    b = flight.fly(heli, back, hop, wind=wind)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.u, b.u)
    assert repr(back) == repr(rtk_tracker)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["filter"].update(gains=d["filter"]["gains"][:-1]), "filter\\['gains'\\]"),
    (lambda d: d["filter"].update(kinematics="curved"), "kinematics"),
    (lambda d: d.update(seed=-1), "seed"),
    (lambda d: d["sensors"].update(names=d["sensors"]["names"][:-1] + ["X"]), "sensors\\['names'\\]"),
    (lambda d: d["sensors"].update(rate_hz=[300.0] * 12), "rate_hz of channel"),
    (lambda d: d["sensors"].update(noise=[0.0] * 12), "noise"),
    (lambda d: d["inner"].update(kind="mpc_tracker"), "inner"),
])
def test_load_refuses_a_bad_lqg_file(rtk_tracker, tmp_path, edit, message):
    path = rtk_tracker.export(tmp_path / "lqg.json")
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message):
        controller.load(path)


def test_the_monte_carlo_flies_the_estimator_with_noise_per_sample(heli, hop, rtk_tracker):
    whole = robustness.monte_carlo(heli, rtk_tracker, hop, samples=4, sigma=0.1, seed=1,
                                   wind="light", progress=False, chunk_size=4)
    split = robustness.monte_carlo(heli, rtk_tracker, hop, samples=4, sigma=0.1, seed=1,
                                   wind="light", progress=False, chunk_size=1)
    assert whole["tracks"].all()
    pd.testing.assert_frame_equal(whole, split, rtol=1e-9, atol=1e-12)
    # Each sample has its own noise: two aircraft of factor 1 in calm air differ.
    calm = robustness.monte_carlo(heli, rtk_tracker, hop, samples=2, sigma=0.0, seed=1,
                                  progress=False)
    assert calm["rms"].iloc[0] != calm["rms"].iloc[1]
    # Row 0 is the controller flown alone (its noise is that of sample 0).
    alone = robustness.nominal(heli, rtk_tracker, hop)
    assert calm["rms"].iloc[0] == pytest.approx(alone["rms"], rel=1e-6)


def test_bad_arguments_are_refused(trk, hop):
    rtk = sensors.load("rtk")
    with pytest.raises(TypeError, match="controller"):
        lqg.lqg("tracker", rtk)
    with pytest.raises(TypeError, match="suite"):
        lqg.lqg(trk, "rtk")
    with pytest.raises(ValueError, match="seed"):
        lqg.lqg(trk, rtk, seed=-2)
    with pytest.raises(ValueError, match="x0"):
        lqg.lqg(trk, rtk, x0=np.zeros(3))
    slow = tracker(R50(), hop, dt=0.02)      # a 50 Hz controller: the gyros are faster
    with pytest.raises(ValueError, match="rate_hz of channel 'p' is 100 Hz; .* at most 50 Hz"):
        lqg.lqg(slow, rtk)
