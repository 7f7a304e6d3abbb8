"""Tests of r50lib.sweep: rows equal single simulations, failures, resume, executors.

The engine's internals are tested in test_engine.py, the chunk store's in test_store.py.
"""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import control
import numpy as np
import pandas as pd
import pytest

from r50lib import _engine, derivation, limits, metrics, model, simulation, sweep, tracking, trajectories
from r50lib._store import EXACT_FLOATS

DT = 0.01


@pytest.fixture(scope="module")
def reference():
    """A short climbing L: 30 ft north with a 5 ft climb, 20 ft east, 1 s hover (6.4 s)."""
    return trajectories.from_waypoints([[30.0, 0.0, 5.0], [30.0, 20.0, 5.0]], speed=10.0,
                                       dt=0.1, hold=1.0)


def _small(plant, reference, **kwargs):
    kwargs.setdefault("progress", False)
    return sweep.run(plant, reference, eta=[0.5, 5.0], Q=[1.0], R=[0.1, 1.0], dt=DT, **kwargs)


def _expected_row(sim):
    """The sweep's row computed from one Simulation with r50lib.metrics."""
    row = metrics.summary(sim)
    row["energy"] = float(metrics.control_energy(sim).sum())
    return row


def _assert_row_matches(row, sim):
    expected = _expected_row(sim)
    for name in sweep.COLUMNS[3:-2]:
        assert row[name] == pytest.approx(expected[name], rel=1e-9, abs=1e-12), name
    assert bool(row["stable"]) == expected["stable"]
    np.testing.assert_allclose(row[list(metrics.MSE_COLUMNS)].to_numpy(float),
                               sim.mse().to_numpy(), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("bounds", [None, "saturate"])
def test_rows_equal_single_simulations(plant, reference, bounds):
    table = _small(plant, reference, bounds=bounds, chunk_size=3)
    assert list(table.columns) == list(sweep.COLUMNS)
    assert table[["eta", "q", "r"]].to_numpy().tolist() == [
        [0.5, 1.0, 0.1], [0.5, 1.0, 1.0], [5.0, 1.0, 0.1], [5.0, 1.0, 1.0]]
    for _, row in table.iterrows():
        design = tracking.design(plant, row["eta"], row["q"], row["r"])
        sim = simulation.simulate(design, reference, DT, bounds=bounds)
        _assert_row_matches(row, sim)
        assert row["stable"] and row["error"] == ""
    # the grid is aggressive enough that the limits matter: the test covers the clip
    assert table["saturated_fraction"].max() > 0.05
    if bounds == "saturate":
        peak = np.rad2deg(limits.to_radians())
        cols = ["max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg"]
        assert np.all(table[cols].to_numpy() <= peak + 1e-9)


def test_result_does_not_depend_on_chunking(plant, reference):
    one = _small(plant, reference, chunk_size=1)
    pd.testing.assert_frame_equal(one, _small(plant, reference, chunk_size=4),
                                  check_exact=False, rtol=1e-12)


def test_equal_ratio_grid_points_share_one_loop(plant, reference, monkeypatch):
    # K depends on q / r only: (q, r) = (0.1, 0.1) and (1, 1) fly the same loop
    real = _engine.run_chunk
    flown = []

    def counting(problem, items):
        flown.extend(items)
        return real(problem, items)

    monkeypatch.setattr(_engine, "run_chunk", counting)
    table = sweep.run(plant, reference, eta=[2.0], Q=[0.1, 1.0], R=[0.1, 1.0], dt=DT,
                      progress=False)
    assert flown == [(2.0, 0.1, 0.1), (2.0, 0.1, 1.0), (2.0, 1.0, 0.1)]
    assert table[["q", "r"]].to_numpy().tolist() == [[0.1, 0.1], [0.1, 1.0], [1.0, 0.1],
                                                     [1.0, 1.0]]
    for _, row in table.iterrows():
        design = tracking.design(plant, row["eta"], row["q"], row["r"])
        _assert_row_matches(row, simulation.simulate(design, reference, DT))


def test_explicit_designs_including_bryson(plant, reference):
    Q, R = tracking.bryson(1.0, 5.0, {"u": 5, "v": 5, "w": 2, "p": 0.5, "q": 0.5, "r": 0.5,
                                   "phi": 0.2, "theta": 0.2, "psi": 0.3})
    designs = [tracking.design(plant, 5.0, 1.0, 1.0), tracking.design(plant, 1.0, Q, R)]
    table = sweep.run(plant, reference, designs=designs, dt=DT, progress=False)
    assert table.loc[0, ["eta", "q", "r"]].tolist() == [5.0, 1.0, 1.0]
    assert table.loc[1, "eta"] == 1.0
    assert np.isnan(table.loc[1, "q"]) and np.isnan(table.loc[1, "r"])
    for i, design in enumerate(designs):
        _assert_row_matches(table.loc[i], simulation.simulate(design, reference, DT))


def test_diverging_design_is_recorded_and_others_unaffected(plant, reference):
    # q / r = 100 at dt = 0.01: the continuous loop is stable, the sampled one is not
    table = sweep.run(plant, reference, eta=[1.0], Q=[1.0], R=[0.01, 1.0], dt=DT,
                      progress=False)
    bad, good = table.loc[0], table.loc[1]
    design = tracking.design(plant, 1.0, 1.0, 0.01)
    with np.errstate(over="ignore", invalid="ignore"):  # the single run overflows
        sim = simulation.simulate(design, reference, DT)
    assert design.is_stable and sim.spectral_radius > 1 and sim.diverged
    assert not bad["stable"]
    assert "sampled-data loop unstable" in bad["error"] and "diverged" in bad["error"]
    assert f"{sim.spectral_radius:.6g}" in bad["error"]
    assert bad[list(metrics.MSE_COLUMNS) + ["energy"]].isna().all()
    design = tracking.design(plant, 1.0, 1.0, 1.0)
    _assert_row_matches(good, simulation.simulate(design, reference, DT))
    assert good["error"] == ""


def test_riccati_failure_is_recorded(reference):
    # B = 0: nothing can move the marginal modes, so no stabilizing ARE solution exists
    A = model.r50("cruise").A
    frozen = control.ss(A, np.zeros((14, 4)), np.eye(14), np.zeros((14, 4)))
    table = sweep.run(frozen, reference, eta=[1.0, 2.0], Q=1.0, R=1.0, dt=DT, progress=False)
    assert (~table["stable"]).all()
    assert table["error"].str.startswith("design failed: ").all()
    assert table["error"].str.contains("not stabilizable").all()
    assert table[list(sweep.COLUMNS[3:-2])].isna().all().all()


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_resume_after_interruption(plant, reference, tmp_path, monkeypatch, suffix):
    out = tmp_path / f"sweep{suffix}"
    full = _small(plant, reference, chunk_size=1)
    real = _engine.run_chunk
    calls = []

    def interrupted(problem, items):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(items)
        return real(problem, items)

    monkeypatch.setattr(_engine, "run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _small(plant, reference, chunk_size=1, out=out)
    assert not out.exists()
    parts = sorted(p.name for p in out.with_name(out.name + ".parts").glob("chunk-*"))
    assert parts == [f"chunk-00000{i}-of-000004{suffix}" for i in (0, 1)]

    def counting(problem, items):
        calls.append(items)
        return real(problem, items)

    calls.clear()
    monkeypatch.setattr(_engine, "run_chunk", counting)
    resumed = _small(plant, reference, chunk_size=1, out=out)
    assert calls == [[(5.0, 1.0, 0.1)], [(5.0, 1.0, 1.0)]]  # only the missing chunks
    pd.testing.assert_frame_equal(resumed, full)
    # to_csv writes the shortest repr of each float, which reads back exactly with the
    # parser options the chunk store uses (pandas' default parser before 3.0 can be some
    # ulps off: 1.7e-15 relative, measured with pandas 2.1)
    stored = (pd.read_parquet(out) if suffix == ".parquet"
              else pd.read_csv(out, index_col=0, **EXACT_FLOATS))
    np.testing.assert_array_equal(stored["mse_n"].to_numpy(), full["mse_n"].to_numpy())

    calls.clear()
    pd.testing.assert_frame_equal(_small(plant, reference, chunk_size=1, out=out), full)
    assert calls == []


def test_out_of_another_kind_is_never_overwritten(plant, reference, tmp_path):
    mine = tmp_path / "results.csv"
    mine.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="out: .* exists and was not written by this sweep"):
        _small(plant, reference, out=mine)
    assert mine.read_text() == "a,b\n1,2\n"
    assert not (tmp_path / "results.csv.parts").exists()

    out = tmp_path / "sweep.parquet"
    _small(plant, reference, out=out)
    before = out.read_bytes()
    with pytest.raises(ValueError, match="out: .* belongs to a different sweep"):
        sweep.run(plant, reference, eta=[0.5], Q=[1.0], R=[1.0], dt=DT, out=out,
                  progress=False)
    assert out.read_bytes() == before


def test_process_and_thread_executors(plant, reference):
    serial = _small(plant, reference, chunk_size=1)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pd.testing.assert_frame_equal(_small(plant, reference, chunk_size=1, executor=pool),
                                      serial)
    with ThreadPoolExecutor(max_workers=2) as pool:
        pd.testing.assert_frame_equal(_small(plant, reference, chunk_size=3, executor=pool),
                                      _small(plant, reference, chunk_size=3))


def test_dask_distributed_executor(plant, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    serial = _small(plant, reference, chunk_size=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        table = _small(plant, reference, chunk_size=2, executor=client.get_executor(),
                       out=tmp_path / "dask.parquet")
    pd.testing.assert_frame_equal(table, serial)


@pytest.mark.parametrize("kwargs, name", [
    ({"eta": []}, "eta"),
    ({"eta": [1.0, -1.0]}, "eta"),
    ({"eta": 0.0}, "eta"),
    ({"Q": [np.nan]}, "Q"),
    ({"Q": np.eye(17)}, "Q"),
    ({"R": [1.0, np.inf]}, "R"),
    ({"R": None}, "R"),
    ({"dt": 0.0}, "dt"),
    ({"dt": float("nan")}, "dt"),
    ({"dt": 100.0}, "dt"),
    ({"bounds": "clip"}, "bounds"),
    ({"chunk_size": 0}, "chunk_size"),
    ({"out": "table.xlsx"}, "out"),
    ({"limits": [5.0, 5.0, 22.0, -1.0]}, "limits"),
])
def test_bad_input_raises_before_writing(plant, reference, tmp_path, monkeypatch, kwargs, name):
    monkeypatch.chdir(tmp_path)
    args = {"eta": [1.0], "Q": [1.0], "R": [1.0], "dt": DT, "progress": False,
            "out": tmp_path / "s.parquet"}
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        sweep.run(plant, reference, **args)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs, name", [
    ({"chunk_size": 2.5}, "chunk_size"),
    ({"chunk_size": True}, "chunk_size"),
    ({"executor": "pool"}, "executor"),
    ({"progress": "yes"}, "progress"),
])
def test_wrong_types_raise_type_error_before_writing(plant, reference, tmp_path, kwargs, name):
    args = {"eta": [1.0], "Q": [1.0], "R": [1.0], "dt": DT, "progress": False,
            "out": tmp_path / "s.parquet", **kwargs}
    with pytest.raises(TypeError, match=rf"^{name} must be"):
        sweep.run(plant, reference, **args)
    assert list(tmp_path.iterdir()) == []


def test_options_are_keyword_only(plant, reference):
    with pytest.raises(TypeError, match="positional"):
        sweep.run(plant, reference, 1.0, 1.0, 1.0, DT, None, None)


def test_bad_designs_and_arguments(plant, reference, tmp_path):
    other = control.ss(2 * plant.A, plant.B, np.eye(14), np.zeros((14, 4)))
    good = tracking.design(plant, 1.0, 1.0, 1.0)
    foreign = tracking.design(other, 1.0, 1.0, 1.0)
    out = tmp_path / "s.csv"
    cases = [
        ({"designs": [good, foreign]}, ValueError, r"designs\[1\] was designed for another plant"),
        ({"designs": []}, ValueError, "designs must not be empty"),
        ({"designs": [good, "K"]}, TypeError, r"designs\[1\] must be"),
        ({"designs": good}, TypeError, "designs must be a sequence"),
        ({"designs": [good], "eta": 1.0}, ValueError, "designs: give either"),
    ]
    for kwargs, error, message in cases:
        with pytest.raises(error, match=message):
            sweep.run(plant, reference, out=out, progress=False, **kwargs)
    with pytest.raises(TypeError, match="^reference"):
        sweep.run(plant, reference.position, eta=1, Q=1, R=1, out=out)
    with pytest.raises(TypeError, match="^plant"):
        sweep.run(plant.A, reference, eta=1, Q=1, R=1, out=out)
    with pytest.raises(ValueError, match="^out: directory"):
        sweep.run(plant, reference, eta=1, Q=1, R=1, out=tmp_path / "no" / "s.csv")
    assert list(tmp_path.iterdir()) == []


def test_weights_design_refuses_fail_in_their_own_rows_only(plant, reference):
    # design() refuses R = r I for r outside tracking.WEIGHT_RANGE; such grid points
    # must record that error, must not share a loop with a valid point of the same
    # q / r, and must not stop the sweep (1e-308 would overflow a batched ARE)
    low = tracking.WEIGHT_RANGE[0]
    table = sweep.run(plant, reference, eta=[1.0], Q=[low * 100, 1.0], R=[1e-308, low / 10, 1.0],
                      dt=DT, progress=False)
    refused = table["r"] < low
    assert table.loc[refused, "error"].str.startswith(
        "design failed: R must have its largest entry in [1e-08, 1e+08]").all()
    assert not table.loc[refused, "stable"].any()
    assert table.loc[refused, list(metrics.MSE_COLUMNS)].isna().all().all()
    ok = table.loc[(table["q"] == 1.0) & (table["r"] == 1.0)].iloc[0]
    assert ok["stable"] and ok["error"] == ""
    design = tracking.design(plant, 1.0, 1.0, 1.0)
    _assert_row_matches(ok, simulation.simulate(design, reference, DT))
    for q, r in ((low * 100, 1.0), (1.0, 1.0)):
        with pytest.raises(ValueError, match="R must have its largest entry"):
            tracking.design(plant, 1.0, q, low / 10)
        assert not pd.isna(table.loc[(table["q"] == q) & (table["r"] == r), "mse_n"]).any()


def test_designs_without_a_stabilizing_are_solution_are_failed_not_stable(plant, reference,
                                                                          monkeypatch):
    # The augmentation as eq. (42) prints it (NOTES erratum 1) leaves an uncontrollable
    # mode on the imaginary axis: the batched solver's Hamiltonian eigenvalues still
    # split (by ~1e-7), but its closed-loop check marks the row, and the one-by-one
    # design refuses it, so each row says why and none is called stable.
    monkeypatch.setattr(tracking, "augment", derivation.augment_as_printed)
    table = sweep.run(plant, reference, eta=[5.0], Q=[1.0], R=[0.1, 1.0], dt=DT, progress=False)
    assert not table["stable"].any()
    assert table["error"].str.startswith("design failed: ").all()
    assert table["error"].str.contains("is not stabilizable: the mode at the eigenvalue 0 of A, "
                                       "on the imaginary axis, cannot be moved by B",
                                       regex=False).all()
    assert table[list(metrics.MSE_COLUMNS)].isna().all().all()


def test_designs_the_batch_does_not_accept_are_designed_one_by_one(plant, reference,
                                                                  monkeypatch):
    batched = _small(plant, reference)
    monkeypatch.setattr(_engine, "ARE_RESIDUAL", -1.0)  # accept no batched solution
    assert all(g is None for g in _engine.grid_gains(plant, [(1.0, 1.0, 1.0)]))
    one_by_one = _small(plant, reference)
    pd.testing.assert_frame_equal(batched, one_by_one, check_exact=False, rtol=1e-9)
    for _, row in one_by_one.iterrows():
        design = tracking.design(plant, row["eta"], row["q"], row["r"])
        _assert_row_matches(row, simulation.simulate(design, reference, DT))
