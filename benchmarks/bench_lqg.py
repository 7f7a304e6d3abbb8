"""Benchmark: the tracker fed the Kalman filter's estimate (LQG); the cyclic authority of moderate gusts.

Run from the repository root::

    python benchmarks/bench_lqg.py [--samples 1000] [--workers 2] [--authority-samples 200]

Every flight is on the quasi-nonlinear R-50 (hover, nominal: sigma = 0), at dt = 0.01 s,
from hover at the start, along the **feasible** rectangle (165 s); errors are inertial.
Each study is :func:`r50lib.robustness.monte_carlo` in a process pool of ``workers``
processes, one chunk per worker: sample ``i`` flies Dryden record ``i`` of the study's seed
(0) and, with the filter, its own sensor noise.

1. Accuracy: the flight-worthy tracker fed the estimate of the RTK-grade filter
   (:func:`r50lib.lqg.lqg`, sensors ``data/sensors.csv``) in ``samples`` records of light
   turbulence. Targets: inertial RMS <= 0.5 ft per horizontal axis and <= 0.2 ft
   vertically, inputs inside eqs. (45)-(48) (the regulator clips: the peaks are printed,
   and how often an input is on a limit). One record is one draw: reported over the
   records, the median and the 95th percentile of each RMS, the fraction of records
   within all three targets. The full-state tracker in the same records beside it, and the
   standard-GPS grade as measured (no target).
2. Speed: the wall time of the RTK study of 1 (``samples`` LQG flights of 165 s, batched;
   target <= 90 s on this 2-core machine), the tracker's design excluded, with a peer
   measured in the same run: the full-state tracker's study of 1 (the ratio is less
   noisy than the time on a shared machine). The load average is printed.
3. Authority: :func:`r50lib.authority.cyclic_authority` on the rectangle in moderate
   turbulence, ``authority-samples`` flights per limit (full state), bisection between 5
   and 15 deg to 0.25 deg; and the RTK LQG tracker's fraction at the limit found.

Missed targets are reported as missed, with the number; the exit status is 1 if any is.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from r50lib import authority, lqg, robustness, sensors, tracker, trajectories
from r50lib.nonlinear import R50

DT = 0.01
TARGETS_FT = {"rms_n": 0.5, "rms_e": 0.5, "rms_a": 0.2}
SPEED_TARGET_S = 90.0


def _study(heli, ctl, ref, samples, workers, executor, **kwargs):
    start = time.perf_counter()
    table = robustness.monte_carlo(heli, ctl, ref, samples, sigma=0.0, seed=0, executor=executor,
                                   progress=False, chunk_size=-(-samples // workers), **kwargs)
    return table, time.perf_counter() - start


def _report(label: str, table) -> bool:
    q = table[list(TARGETS_FT)].quantile([0.5, 0.95])
    within = np.all([table[c] <= v for c, v in TARGETS_FT.items()], axis=0)
    peaks = {c: table[c].max() for c in ("max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg",
                                         "max_abs_col_deg")}
    print(f"{label}: {len(table)} records")
    for c in TARGETS_FT:
        print(f"  {c}: median {q.loc[0.5, c]:.3g} ft, q95 {q.loc[0.95, c]:.3g} ft "
              f"(target <= {TARGETS_FT[c]:g} ft)")
    print(f"  within all three targets: {100 * within.mean():.1f} % of the records; "
          f"tracking (<= 10 ft): {100 * table['tracks'].mean():.1f} %")
    print("  largest input peaks (deg): " + ", ".join(f"{k.split('_')[2]} {v:.3g}" for k, v in peaks.items())
          + f"; median time on a limit {100 * table['saturated_fraction'].median():.2g} %")
    return bool(np.all([q.loc[0.5, c] <= v for c, v in TARGETS_FT.items()]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--authority-samples", type=int, default=200)
    parser.add_argument("--skip-authority", action="store_true")
    args = parser.parse_args(argv)
    heli = R50()
    ref = trajectories.feasible_trajectory("rectangle")
    trk = tracker.tracker(heli, ref, DT)
    rtk, gps = (lqg.lqg(trk, sensors.load(g), seed=1) for g in ("rtk", "gps"))
    print(f"load average before: {os.getloadavg()}")
    missed = []
    with ProcessPoolExecutor(args.workers) as pool:
        table, seconds = _study(heli, rtk, ref, args.samples, args.workers, pool, wind="light")
        peer, peer_seconds = _study(heli, trk, ref, args.samples, args.workers, pool, wind="light")
        coarse, _ = _study(heli, gps, ref, max(args.samples // 5, 1), args.workers, pool,
                           wind="light")
    print(f"load average after: {os.getloadavg()}")
    print("\n1. Accuracy, light turbulence, feasible rectangle (inertial)")
    if not _report("LQG tracker, RTK sensors", table):
        missed.append("RTK accuracy (median)")
    _report("full-state tracker, same records", peer)
    _report("LQG tracker, standard GPS (as measured)", coarse)
    print("\n2. Speed")
    print(f"  {args.samples} LQG flights of {ref.duration:g} s: {seconds:.1f} s on {args.workers} "
          f"processes (target <= {SPEED_TARGET_S:g} s); the full-state tracker's study "
          f"{peer_seconds:.1f} s: LQG / full state = {seconds / peer_seconds:.2f}")
    if seconds > SPEED_TARGET_S:
        missed.append(f"speed ({seconds:.0f} s)")
    if not args.skip_authority:
        print("\n3. Authority, moderate turbulence, feasible rectangle")
        with ProcessPoolExecutor(args.workers) as pool:
            start = time.perf_counter()
            found = authority.cyclic_authority(heli, ref, samples=args.authority_samples,
                                               tolerance=0.25, executor=pool,
                                               chunk_size=-(-args.authority_samples // args.workers))
            print(f"  {found} [{time.perf_counter() - start:.0f} s]")
            print(found.trials.sort_values("cyclic_deg").to_string(float_format=lambda v: f"{v:.3g}"))
            if np.isfinite(found.limit):
                with_filter = authority.trial(heli, ref, found.limit, samples=args.authority_samples,
                                              suite=sensors.load("rtk"), sensor_seed=1,
                                              executor=pool,
                                              chunk_size=-(-args.authority_samples // args.workers))
                print(f"  LQG tracker, RTK, at {found.limit:.3g} deg: "
                      f"{100 * with_filter['tracks'].mean():.1f} % track")
    print("\nmissed: " + (", ".join(missed) if missed else "none"))
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
