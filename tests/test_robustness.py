"""Tests of r50lib.robustness: the draws, the flights against single flights, determinism,
resume, executors, the summary and the sensitivity ranking, and bad input."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

from r50lib import _paths, controller, disturbance, flight, metrics, model, robustness, tracker, tracking
from r50lib import trajectories as tr
from r50lib._store import EXACT_FLOATS
from r50lib.nonlinear import R50

HELI = R50()
DT = 0.02
#: A short feasible hop (7 ft diagonal with a 1 ft climb, 0.5 s hover): about 250 steps.
HOP = tr.from_waypoints([(6.0, 3.0, 1.0)], 2.0, DT, hold=0.5, max_accel=1.0).resample(DT)
MEASURED = [c for c in robustness.MEASURES if c != "divergence_time"]


@pytest.fixture(scope="module")
def ctl():
    return tracker.tracker(HELI, HOP, DT)


def _mc(controller, **kwargs):
    kwargs.setdefault("samples", 4)
    kwargs.setdefault("progress", False)
    return robustness.monte_carlo(HELI, controller, HOP, **kwargs)


# ------------------------------------------------------------------------------ the draws

def test_factors_are_log_normal_with_the_stated_spread():
    names = robustness.drawn_parameters()
    f = robustness.draw_factors(names, 20_000, 0.2, seed=3)
    log = np.log(f)
    se = 0.2 / np.sqrt(f.shape[0])
    assert np.all(np.abs(log.mean(axis=0)) < 4 * se)                      # median 1
    np.testing.assert_allclose(log.std(axis=0), 0.2, rtol=0.03)             # spread sigma
    assert np.abs(np.corrcoef(log.T) - np.eye(len(names))).max() < 0.04     # independent
    assert np.all(robustness.draw_factors(names, 3, 0.0) == 1.0)
    # row i does not depend on the number of samples; the seed decides
    np.testing.assert_array_equal(f[:5], robustness.draw_factors(names, 5, 0.2, seed=3))
    assert not np.array_equal(f[:5], robustness.draw_factors(names, 5, 0.2, seed=4))


def test_only_recalled_and_assumed_nonzero_parameters_are_drawn(tmp_path):
    table = HELI.parameters
    names = robustness.drawn_parameters(HELI)
    assert set(table.loc[list(names), "basis"]) == {"recalled"}
    assert (table.loc[list(names), "value"] != 0).all()
    others = table.drop(list(names))
    assert (~others["basis"].isin(robustness.DRAWN_BASES) | (others["value"] == 0)).all()
    assert len(names) == 17 and "N_rfb" not in names and "X_a" not in names
    # a parameter whose basis is an assumption is drawn too
    csv = pd.read_csv(_paths.DATA_DIR / "r50_parameters.csv")
    csv.loc[csv["name"] == "B_lat", "basis"] = "assumption"
    path = tmp_path / "params.csv"
    csv.to_csv(path, index=False)
    assert "B_lat" in robustness.drawn_parameters(R50(path=path))


def test_the_table_holds_the_drawn_factors_and_its_columns(ctl):
    table = _mc(ctl, samples=3, sigma=0.3, seed=7)
    names = robustness.drawn_parameters()
    assert list(table.columns) == list(robustness.columns(names))
    assert table.index.name == "sample" and table.index.tolist() == [0, 1, 2]
    np.testing.assert_array_equal(table[[f"f_{n}" for n in names]].to_numpy(),
                                  robustness.draw_factors(names, 3, 0.3, seed=7))


# ------------------------------------------------------------------------------ the flights

def test_sigma_zero_is_the_nominal_flight(ctl):
    table = _mc(ctl, samples=2, sigma=0.0)
    assert (table.filter(like="f_") == 1.0).all().all()
    nominal = flight.summary(flight.fly(HELI, ctl, HOP, DT))
    for name in ("rms_n", "rms_e", "rms_a", "max_error", *metrics.PEAK_COLUMNS, "saturated_fraction"):
        np.testing.assert_allclose(table[name], nominal[name], rtol=1e-9, atol=1e-12)
    assert table["rms"].iloc[0] == pytest.approx(np.sqrt(sum(nominal[f"rms_{c}"] ** 2 for c in "nea")))
    assert table["spectral_radius"].iloc[0] == pytest.approx(ctl.loop_radius(HELI), rel=1e-12)
    assert table["stable"].all() and table["tracks"].all() and table["divergence_time"].isna().all()
    alone = robustness.nominal(HELI, ctl, HOP)
    assert list(alone.index) == list(robustness.VERDICTS + robustness.MEASURES)
    np.testing.assert_allclose(alone[MEASURED[:-1]].to_numpy(float),
                               table[MEASURED[:-1]].iloc[0].to_numpy(float), rtol=1e-9, atol=1e-12)
    assert alone["spectral_radius"] == table["spectral_radius"].iloc[0]
    assert alone["stable"] is True and alone["tracks"] is True


def test_a_batch_equals_the_samples_flown_one_by_one(ctl):
    batch = _mc(ctl, samples=3, chunk_size=3)
    alone = _mc(ctl, samples=3, chunk_size=1)
    pd.testing.assert_frame_equal(batch, alone, check_exact=False, rtol=1e-9, atol=1e-12)
    # and a sample flown by integrate on its own scaled model (no robustness code)
    names = robustness.drawn_parameters()
    row = batch.iloc[2]
    one = HELI.scaled({n: [row[f"f_{n}"]] for n in names})
    ctl.reset()
    states, _ = flight.integrate(one, ctl, HOP.t, controller.hover_start(HOP)[None])
    error = states[:, 0, 14:17] * [1.0, 1.0, -1.0] - HOP.position
    np.testing.assert_allclose(row[["rms_n", "rms_e", "rms_a"]].to_numpy(float),
                               np.sqrt(np.mean(error ** 2, axis=0)), rtol=1e-9)
    assert row["spectral_radius"] == pytest.approx(ctl.loop_radius(one)[0], rel=1e-12)


def test_same_seed_same_table_and_gust_records_per_sample(ctl):
    first = _mc(ctl, samples=3, wind="moderate", seed=5)
    pd.testing.assert_frame_equal(first, _mc(ctl, samples=3, wind="moderate", seed=5))
    assert not first.equals(_mc(ctl, samples=3, wind="moderate", seed=6))
    # sample i's record is gusts(..., first=i): the same table from the records as an array
    records = robustness.gusts(HOP, "moderate", seed=5, samples=3, dt=DT)
    np.testing.assert_array_equal(records[1:], robustness.gusts(HOP, "moderate", seed=5,
                                                                samples=2, first=1, dt=DT))
    pd.testing.assert_frame_equal(first, _mc(ctl, samples=3, wind=records, seed=5, chunk_size=2))
    # each record is a Dryden realization at 20 ft, 2 ft/s (the hop's top speed), of its own seed
    expected = disturbance.dryden(HOP.t, 2.0, robustness.GUST_ALTITUDE, "moderate",
                                  seed=np.random.default_rng(np.random.SeedSequence(5, spawn_key=(1, 2))))
    np.testing.assert_allclose(records[2], expected, rtol=0, atol=0)
    # the nominal model in sample 0's gusts is flight.fly in that record
    calm_model = _mc(ctl, samples=1, sigma=0.0, wind="moderate", seed=5)
    fl = flight.summary(flight.fly(HELI, ctl, HOP, DT, wind=records[0]))
    assert calm_model["rms_e"].iloc[0] == pytest.approx(fl["rms_e"], rel=1e-9)
    steady = _mc(ctl, samples=2, sigma=0.0, wind=[0.0, 3.0, 0.0])
    assert steady["rms_e"].iloc[0] == pytest.approx(
        flight.summary(flight.fly(HELI, ctl, HOP, DT, wind=[0.0, 3.0, 0.0]))["rms_e"], rel=1e-9)


def test_paper_law_lost_or_diverged_flights_are_told_apart(ctl):
    hover = model.r50("hover")
    # a design flown as the paper's law: stable, but 'tracks' only with a bound it meets
    design = tracking.design(hover, 5.0, 1.0, 1.0)
    law = robustness.monte_carlo(HELI, design, tr.from_waypoints([(6.0, 3.0, 1.0)], 2.0, 0.01,
                                                                 hold=0.5, max_accel=1.0),
                                 samples=2, progress=False, track_bound=1e-3)
    assert law["stable"].all() and not law["tracks"].any()
    assert (law["max_error"] > 1e-3).all()
    # q / r = 100 at dt = 0.01 s: the sampled loop is unstable and the flights diverge
    hot = controller.paper_law(tracking.design(hover, 1.0, 1.0, 0.01), HOP.resample(0.01))
    table = robustness.monte_carlo(HELI, hot, HOP, samples=2, sigma=0.1, progress=False)
    assert (table["spectral_radius"] > 1).all() and not table["stable"].any()
    assert table["divergence_time"].notna().all()
    assert table[["rms", "max_error", "saturated_fraction"]].isna().all().all()
    s = robustness.summary(table)
    assert s.stable == 0.0 and s.tracks == 0.0 and np.isinf(s.quantiles.loc["q50", "rms"])


# ------------------------------------------------------------------------------ resume, executors

@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_a_resumed_run_equals_an_uninterrupted_one(ctl, tmp_path, monkeypatch, suffix):
    out = tmp_path / f"mc{suffix}"
    full = _mc(ctl, samples=5, chunk_size=2)
    real = robustness._run_chunk
    calls = []

    def interrupted(problem, chunk):
        if len(calls) == 1:
            raise KeyboardInterrupt
        calls.append(chunk[0])
        return real(problem, chunk)

    monkeypatch.setattr(robustness, "_run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _mc(ctl, samples=5, chunk_size=2, out=out)
    assert not out.exists()
    calls.clear()

    def counting(problem, chunk):
        calls.append(chunk[0])
        return real(problem, chunk)

    monkeypatch.setattr(robustness, "_run_chunk", counting)
    resumed = _mc(ctl, samples=5, chunk_size=2, out=out)
    assert calls == [2, 4]                                        # only the missing chunks
    pd.testing.assert_frame_equal(resumed, full)
    # to_csv writes the shortest repr of each float, which reads back exactly with the
    # parser options the chunk store uses (pandas' default parser before 3.0 can be some
    # ulps off: 1.7e-15 relative, measured with pandas 2.1)
    stored = (pd.read_parquet(out) if suffix == ".parquet"
              else pd.read_csv(out, index_col=0, **EXACT_FLOATS))
    np.testing.assert_array_equal(stored["rms"].to_numpy(), full["rms"].to_numpy())
    # another study is refused, the file kept
    before = out.read_bytes()
    with pytest.raises(ValueError, match="out: .* belongs to a different Monte-Carlo study"):
        _mc(ctl, samples=5, chunk_size=2, out=out, sigma=0.3)
    assert out.read_bytes() == before
    mine = tmp_path / f"mine{suffix}"
    mine.write_text("a\n1\n")
    with pytest.raises(ValueError, match="exists and was not written by this Monte-Carlo study"):
        _mc(ctl, out=mine)
    assert mine.read_text() == "a\n1\n"


@pytest.mark.slow
def test_executors_give_the_same_table(ctl):
    serial = _mc(ctl, samples=4, chunk_size=2, wind="light")
    with ProcessPoolExecutor(max_workers=2) as pool:
        pd.testing.assert_frame_equal(_mc(ctl, samples=4, chunk_size=2, wind="light",
                                          executor=pool), serial)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:   # threads: chunks share the controller
        pd.testing.assert_frame_equal(_mc(ctl, samples=4, chunk_size=2, wind="light",
                                          executor=client.get_executor()), serial)


# ------------------------------------------------------------------------------ results

def test_sensitivity_finds_a_known_dependence():
    rng = np.random.default_rng(0)
    n = 2000
    f = np.exp(0.2 * rng.standard_normal((n, 3)))
    rms = f[:, 1] ** 2 * np.exp(0.01 * rng.standard_normal(n))    # elasticity 2 in b only
    table = pd.DataFrame({"f_a": f[:, 0], "f_b": f[:, 1], "f_c": f[:, 2], "rms": rms})
    ranking = robustness.sensitivity(table)
    assert ranking.index.tolist()[0] == "b"
    assert ranking.loc["b", "rho"] > 0.99 and ranking.loc["b", "significant"]
    assert ranking.loc["b", "elasticity"] == pytest.approx(2.0, abs=0.01)
    assert np.all(np.abs(ranking.loc[["a", "c"], "elasticity"]) < 0.01)
    assert np.all(np.abs(ranking.loc[["a", "c"], "rho"]) < 0.1)
    # a diverged flight (NaN) ranks as the worst
    table.loc[np.argmax(f[:, 1]), "rms"] = np.nan
    assert robustness.sensitivity(table).loc["b", "rho"] > 0.99


def test_summary_quantiles_and_fractions():
    table = pd.DataFrame({"stable": [True, True, False, True], "tracks": [True, False, False, True],
                          "rms": [1.0, 3.0, np.nan, 2.0]})
    s = robustness.summary(table, measures=["rms"], quantiles=[0.5, 0.75, 1.0])
    assert (s.samples, s.stable, s.tracks) == (4, 0.75, 0.5)
    assert s.quantiles["rms"].tolist() == [2.0, 3.0, np.inf]
    assert s.quantiles.index.tolist() == ["q50", "q75", "max"]
    assert str(s).startswith("4 samples: 75.0 % stable, 50.0 % tracking")


# ------------------------------------------------------------------------------ bad input

@pytest.mark.parametrize("kwargs, error, name", [
    ({"sigma": -0.1}, ValueError, "sigma"),
    ({"sigma": float("nan")}, ValueError, "sigma"),
    ({"sigma": float("inf")}, ValueError, "sigma"),
    ({"sigma": 1e6}, ValueError, "sigma"),               # factors that overflow
    ({"samples": 10**9}, ValueError, "samples"),         # 100s of GB, estimated first
    ({"samples": 0}, ValueError, "samples"),
    ({"samples": 2.0}, TypeError, "samples"),
    ({"seed": -1}, ValueError, "seed"),
    ({"wind": "gale"}, ValueError, "wind"),
    ({"wind": "light", "altitude": 0.0}, ValueError, "altitude"),
    ({"altitude": -5.0}, ValueError, "altitude"),
    ({"wind": [1.0, np.nan, 0.0]}, ValueError, "wind"),
    ({"wind": np.zeros((7, 3))}, ValueError, "wind"),
    ({"wind": np.zeros((3, HOP.t.size, 3))}, ValueError, "wind"),      # 3 records, 2 samples
    ({"out": "/proc/mc.csv"}, ValueError, "out"),
    ({"out": "mc.xlsx"}, ValueError, "out"),
    ({"track_bound": 0.0}, ValueError, "track_bound"),
    ({"chunk_size": 0}, ValueError, "chunk_size"),
    ({"executor": "pool"}, TypeError, "executor"),
    ({"progress": "yes"}, TypeError, "progress"),
])
def test_bad_input_is_refused_before_any_flight(ctl, tmp_path, monkeypatch, kwargs, error, name):
    monkeypatch.chdir(tmp_path)

    def no_flight(*args):
        raise AssertionError("a flight started")

    monkeypatch.setattr(robustness, "_run_chunk", no_flight)
    args = {"samples": 2, "out": tmp_path / "mc.parquet", **kwargs}
    with pytest.raises(error, match=rf"^{name}\b"):
        _mc(ctl, **args)
    assert list(tmp_path.iterdir()) == []


def test_bad_models_controllers_and_references(ctl):
    with pytest.raises(TypeError, match="^heli must be"):
        robustness.monte_carlo(model.r50("hover"), ctl, HOP)
    with pytest.raises(ValueError, match="^heli must be the nominal"):
        robustness.monte_carlo(HELI.scaled({"X_u": [1.0]}), ctl, HOP)
    with pytest.raises(TypeError, match="^controller must be"):
        robustness.monte_carlo(HELI, "tracker", HOP)
    with pytest.raises(TypeError, match="^reference must be"):
        robustness.monte_carlo(HELI, ctl, HOP.position)
    with pytest.raises(ValueError, match="^controller: planned for"):
        robustness.monte_carlo(HELI, ctl, tr.from_waypoints([(30.0, 0, 0)], 2.0, DT, hold=0.5))
    # another reference of the same duration and samples: refused, not judged on it
    mirrored = tr.Reference(t=HOP.t, position=HOP.position * [1.0, -1.0, 1.0],
                            velocity=HOP.velocity * [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match=r"^controller: planned for another reference \(.*\) than "
                                         r"the one flown \(.*\); they first differ at sample 1"):
        robustness.monte_carlo(HELI, ctl, mirrored)
    with pytest.raises(ValueError, match="^intensity"):
        robustness.gusts(HOP, "gale")
    with pytest.raises(ValueError, match="^first"):
        robustness.gusts(HOP, "light", first=-1)


def test_a_coarse_sample_period_is_integrated_with_enough_substeps():
    # At dt = 0.5 s one RK4 step per sample diverges by itself (flight.min_substeps): the
    # study integrates with the substeps the nominal model needs, so a tracker that flies
    # the path is not reported as diverging.
    ctl = tracker.tracker(HELI, HOP, dt=0.5)
    table = robustness.monte_carlo(HELI, ctl, HOP, samples=2, sigma=0.01, progress=False)
    assert table["stable"].all() and table["tracks"].all()
