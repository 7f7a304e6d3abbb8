"""Benchmark: the robustness study against its targets, turbulence and the recalled derivatives.

Run from the repository root::

    python benchmarks/bench_robustness.py [--samples 1000] [--workers 2] [--speed-only]

Every flight is on the quasi-nonlinear R-50 (hover), at dt = 0.01 s, from hover at the
start, along the **feasible** rectangle (165 s, max_accel = 1 ft/s^2); errors are
inertial. Each study is :func:`r50lib.robustness.monte_carlo` in a process pool of
``workers`` processes, one chunk per worker.

1. Turbulence: the flight-worthy tracker, nominal model (sigma = 0), in ``samples``
   independent Dryden records (the records a study draws, seed 0) of light (15 kt) and
   moderate (30 kt at 20 ft) turbulence at 20 ft. Targets: inertial RMS <= 1 ft (light)
   and <= 2 ft (moderate) per horizontal axis, inside the limits. One record is one
   random draw, so the target is reported over the records: the median and the 95th
   percentile of the RMS per axis, the fraction of records within the target, the
   fraction that tracks (largest error <= 10 ft), and how often an input is on a limit.
2. ``samples`` aircraft at sigma = 20 % (every recalled derivative scaled by a
   log-normal factor): the fraction stable (target >= 95 %) and the 95th-percentile
   RMS 3-D error over the nominal model's (target <= 2), for the tracker and for the
   paper's law with the Case 1 weights (unbounded, eq. 33) and the Case 3 weights
   (saturated, eq. 56), each designed on the hover model (the flight's nominal model) and
   on the cruise model (as published). The fraction that tracks is printed beside the
   fraction stable: a saturated law can lose the path and stay "stable".
3. Speed: the wall time of the first study of 2 (``samples`` x one 165 s flight,
   batched; target <= 12 s for the default 1,000 flights on 2 workers), the tracker's
   design excluded, with a peer measured in the same run: one flight of the same
   tracker by ``flight.fly`` (the single-flight path) times ``samples``. On a shared
   machine the absolute time is noisy; the ratio less so. The load average is printed.
   ``--speed-only`` runs this and nothing else (to compare two versions of the code
   side by side on a shared machine).
4. The same study on a dask.distributed ``LocalCluster`` (``workers`` processes, one
   thread each): the table must be identical.

The BLAS library and kernel that ran are printed (threadpoolctl), and whether the truth
model and the tracker's batched law ran compiled (:mod:`r50lib._truth_kernel`, numba) or on
their NumPy reference path. Missed targets are
reported as missed, with the number; the exit status is 1 if any is.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_info

from r50lib import controller, flight, robustness, sampled, tracker, trajectories
from r50lib.cases import load_cases
from r50lib.nonlinear import R50

DT = 0.01
SIGMA = 0.2
GUST_TARGETS_FT = {"light": 1.0, "moderate": 2.0}
STABLE_TARGET = 0.95
RATIO_TARGET = 2.0
SPEED_TARGET_S = 12.0


def _study(heli, ctl, ref, samples, workers, executor, **kwargs):
    start = time.perf_counter()
    table = robustness.monte_carlo(heli, ctl, ref, samples, executor=executor, progress=False,
                                   chunk_size=-(-samples // workers), **kwargs)
    return table, time.perf_counter() - start


def _blas() -> str:
    return "; ".join(f"{i['internal_api']} {i.get('version')} ({i.get('architecture')} kernel, "
                     f"{i['num_threads']} threads, {os.path.basename(i['filepath'])})"
                     for i in threadpool_info() if i["user_api"] == "blas")


def _speed(heli, ctl, ref, n, workers, wall) -> bool:
    """Print 3.: the study's wall time against its target and its peer, one flight by
    ``flight.fly`` times ``n``; whether the target is met."""
    single = time.perf_counter()
    flight.fly(heli, ctl, ref, DT)
    single = time.perf_counter() - single
    verdict = "ok" if wall <= SPEED_TARGET_S else "TOO SLOW"
    print(f"\n3. speed: {n} x one {ref.duration:g} s flight ({ref.t.size - 1} steps), tracker, "
          f"{workers} processes: {wall:.1f} s wall (target <= {SPEED_TARGET_S:g} s) -> {verdict}; "
          f"peer: flight.fly of one flight {single:.2f} s, x {n} = {n * single:.0f} s "
          f"(ratio {n * single / wall:.1f}x in favour of the batch)")
    return wall <= SPEED_TARGET_S


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--speed-only", action="store_true",
                        help="time the study of 3. and its peer only")
    args = parser.parse_args(argv)
    n, workers = args.samples, args.workers
    heli = R50()
    ref = trajectories.feasible_trajectory("rectangle", dt=DT)
    ok = True
    path = "compiled (numba)" if sampled.runs_compiled(heli) else "NumPy reference"
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} cores); BLAS: {_blas()}; truth model and tracker law: {path}")
    start = time.perf_counter()
    ctl = tracker.tracker(heli, ref, DT)
    design_s = time.perf_counter() - start
    calm = robustness.nominal(heli, ctl, ref)
    print(f"tracker designed in {design_s:.1f} s; nominal model, calm air: RMS N/E/A "
          f"{calm['rms_n']:.4f}/{calm['rms_e']:.4f}/{calm['rms_a']:.4f} ft, 3-D {calm['rms']:.4f} ft")

    if args.speed_only:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            table, wall = _study(heli, ctl, ref, n, workers, pool, sigma=SIGMA)
        ok = _speed(heli, ctl, ref, n, workers, wall)
        print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
        return 0 if ok else 1

    with ProcessPoolExecutor(max_workers=workers) as pool:
        print(f"\n2./3. {n} aircraft at sigma = {100 * SIGMA:g} %, calm air")
        cruise = {k: load_cases()[k].design("cruise") for k in (1, 3)}
        hover = {k: load_cases()[k].design("hover") for k in (1, 3)}
        controllers = {"tracker": ctl}
        for number in (1, 3):
            bounds = "saturate" if load_cases()[number].bounded else None
            for model, designs in (("hover", hover), ("cruise", cruise)):
                controllers[f"paper Case {number} ({'saturated' if bounds else 'unbounded'}), "
                            f"{model} design"] = controller.paper_law(designs[number], ref, DT,
                                                                      bounds=bounds)
        first = None
        for label, law in controllers.items():
            table, wall = _study(heli, law, ref, n, workers, pool, sigma=SIGMA)
            first = (table, wall) if first is None else first
            base = robustness.nominal(heli, law, ref)
            s = robustness.summary(table)
            ratio = s.quantiles.loc["q95", "rms"] / base["rms"]
            met = s.stable >= STABLE_TARGET and ratio <= RATIO_TARGET
            verdict = "targets met" if met else "MISSED"
            if label == "tracker":
                ok &= met
            print(f"  {label:38s} stable {100 * s.stable:5.1f} % (target >= "
                  f"{100 * STABLE_TARGET:g} %), tracks {100 * s.tracks:5.1f} %; RMS 3-D nominal "
                  f"{base['rms']:.4g} ft, q50 {s.quantiles.loc['q50', 'rms']:.4g}, q95 "
                  f"{s.quantiles.loc['q95', 'rms']:.4g} ft: q95 / nominal {ratio:.3g} (target "
                  f"<= {RATIO_TARGET:g}); radius max {table['spectral_radius'].max():.6g}; "
                  f"{wall:.1f} s -> {verdict}{'' if label == 'tracker' else ' (reported)'}")
            if label == "tracker":
                ranking = robustness.sensitivity(table).head(5)
                print("    most influential (Spearman rho with RMS, elasticity): " + ", ".join(
                    f"{p} {r.rho:+.2f} ({r.elasticity:+.2f})" for p, r in ranking.iterrows()))

        table, wall = first
        ok &= _speed(heli, ctl, ref, n, workers, wall)

        print(f"\n1. Turbulence: tracker, nominal model, {n} Dryden records each, 20 ft")
        for intensity, target in GUST_TARGETS_FT.items():
            gusty, wall = _study(heli, ctl, ref, n, workers, pool, sigma=0.0, wind=intensity)
            horizontal = gusty[["rms_n", "rms_e"]]
            within = float((horizontal <= target).all(axis=1).mean())
            q = robustness.summary(gusty).quantiles
            verdict = "met" if q.loc["q50", ["rms_n", "rms_e"]].max() <= target else "MISSED"
            ok &= verdict == "met"
            print(f"  {intensity:8s} RMS N/E median {q.loc['q50', 'rms_n']:.3f}/"
                  f"{q.loc['q50', 'rms_e']:.3f} ft, q95 {q.loc['q95', 'rms_n']:.3g}/"
                  f"{q.loc['q95', 'rms_e']:.3g} ft; both <= {target:g} ft in {100 * within:.1f} % "
                  f"of the records (median -> {verdict}); tracks {100 * float(gusty['tracks'].mean()):.1f} "
                  f"%; on a limit median {100 * q.loc['q50', 'saturated_fraction']:.2f} %, q95 "
                  f"{100 * q.loc['q95', 'saturated_fraction']:.2f} % of the steps; peak |lat|/|lon|/"
                  f"|col| median {q.loc['q50', 'max_abs_lat_deg']:.2f}/{q.loc['q50', 'max_abs_lon_deg']:.2f}/"
                  f"{q.loc['q50', 'max_abs_col_deg']:.2f} deg ({wall:.1f} s)")

    distributed = __import__("distributed")
    print(f"\n4. The study of 3. on a dask.distributed LocalCluster ({workers} worker processes)")
    # Each chunk carries the controller (its plan and gains, ~24 MB): dask warns of a large
    # graph; sending it once per chunk is the cost of chunks that are plain data.
    warnings.filterwarnings("ignore", message="Sending large graph", category=UserWarning)
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask_table, wall = _study(heli, ctl, ref, n, workers, client.get_executor(), sigma=SIGMA)
    try:
        pd.testing.assert_frame_equal(dask_table, table, check_exact=True)
        same = "identical"
    except AssertionError as exc:
        same = f"DIFFERENT ({str(exc).splitlines()[0]})"
        ok = False
    print(f"  {wall:.1f} s wall; table {same} to the process pool's "
          f"(largest |difference| {np.nanmax(np.abs(dask_table['rms'] - table['rms'])):.3g} ft)")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
