"""Benchmark: the targets of the receding-horizon tracker on the paper's sharp-cornered paths.

Run from the repository root (the machine is usually shared: the load average is
printed, and the solver's own benchmark window is re-measured in the same run as a
peer; compare ratios, not absolute times)::

    python benchmarks/bench_mpc.py [--skip-peers] [--skip-scan]

Everything flies the quasi-nonlinear R-50 (hover, :mod:`r50lib.nonlinear`) from hover
at the start, on the **sharp-cornered** paper trajectories
(:func:`r50lib.trajectories.paper_trajectory`, no ``max_accel``: the reference leaves
at 10 ft/s at t = 0 and turns 90 deg in no time at every corner); errors are inertial.
The MPC tracker samples at dt = 0.05 s (20 Hz); the truth model is integrated with
``substeps = 5`` RK4 steps per sample, i.e. at 0.01 s, the step of the flight-worthy tracker's flights, so
that every flight of the comparison integrates the truth model alike: the rotor's
flapping modes (|lambda| up to 21 1/s) have h |lambda| = 0.21 there, against 1.05 with one
step per sample. Section 4 measures what the choice changes (little: the closed loop
hardly excites those modes).

1. :func:`r50lib.mpc_tracker.mpc_tracker` (dt 0.05 s, 3 s horizon, default Bryson weights) on
   the sharp rectangle and rectangle + circle. Targets: inertial RMS error <= 4 ft in N
   and E, finite, inside the limits of eqs. (45)-(48); median solve <= 1 ms, worst
   <= 10 ms (``ctl.solve_times``: ``time.perf_counter`` around each window's solve inside
   the controller, single-threaded BLAS).
2. Peers on the same paths, in the same run: the paper's saturated LQR (eq. 56; Case 3
   weights on the rectangle, Case 4 on the rectangle + circle, designed on the cruise
   model as published and on hover) and the flight-worthy tracker
   (:func:`r50lib.tracker.tracker`), both at dt = 0.01 s (as the flight-worthy tracker's flights); the
   tracker and the MPC also on the **feasible** rectangle (max_accel = 1 ft/s^2).
3. Speed peers: (a) Clarabel (generic sparse interior point, ``r50lib.generic_qp``,
   single-threaded, setup + solve) and our solver from the cold start, on every 25th
   window of the rectangle flight, same tolerance, with Clarabel at tol 1e-10 as the
   accurate optimum of each window (not timed); (b) the solver's own time-varying
   receding-horizon benchmark (``bench_bounded.py`` section 2: 20 states, 60 stages;
   measured at median 7.7 ms, worst 21.8 ms when that benchmark was written) re-run now.
4. The integration: the first 20 s of the rectangle with 1, 5 and 20 substeps.
5. Scan on the sharp rectangle, for what it takes to reach <= 2 ft RMS in N and E: the
   horizon (2, 4, 6 s at dt 0.05 s; 3 s is section 1), dt (0.025 and 0.1 s at 3 s), the
   flight-worthy tracker's plan weights (0.25 ft of position error instead of 1 ft), and
   a flying start (in trim at the reference's first velocity, on it, instead of hover)
   at 2 and 3 s and at dt 0.1 s.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from r50lib import controller, flight, mpc_tracker, qp, sampled, tracker, trajectories
from r50lib.cases import load_cases
from r50lib.generic_qp import solve_clarabel
from r50lib.lq import PLAN_MAXIMA
from r50lib.nonlinear import R50

DT = 0.05
HORIZON = 3.0
SUBSTEPS = 5
FLIGHT_DT = 0.01          # the paper's law and the flight-worthy tracker, as in notebook 08
TARGET_RMS = 4.0
TARGET_MEDIAN_MS, TARGET_WORST_MS = 1.0, 10.0
SCAN_GOAL = 2.0
CASE_OF = {"rectangle": 3, "rectangle_circle": 4}


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _line(s: dict) -> str:
    return (f"RMS N/E/A {s['rms_n']:.3f}/{s['rms_e']:.3f}/{s['rms_a']:.3f} ft, max {s['max_error']:.2f} ft, "
            f"heading {s['max_heading_error_deg']:.2f} deg, on a limit {100 * s['saturated_fraction']:.1f} % "
            f"(peak |u| lat/lon/ped/col {s['max_abs_lat_deg']:.2f}/{s['max_abs_lon_deg']:.2f}/"
            f"{s['max_abs_ped_deg']:.2f}/{s['max_abs_col_deg']:.2f} deg)")


def _lost(fl, s: dict) -> str:
    if fl.diverged:
        return f"DIVERGES at t = {s['divergence_time']:.1f} s"
    return _line(s)


def _inside(fl) -> bool:
    return bool(np.all(np.isfinite(fl.u)) and (fl.u >= fl.lower).all() and (fl.u <= fl.upper).all())


def _after(fl, t0: float) -> np.ndarray:
    keep = fl.t >= t0
    return np.sqrt(np.mean(fl.inertial_error[keep] ** 2, axis=0))


def fly_mpc(heli, ref, dt=DT, horizon=HORIZON, x0=None, substeps=SUBSTEPS, **weights):
    start = time.perf_counter()
    ctl = mpc_tracker.mpc_tracker(heli, ref, dt, horizon, x0=x0, **weights)
    built = time.perf_counter() - start
    fl = flight.fly(heli, ctl, ref, dt, x0=x0, substeps=substeps)
    return ctl, fl, built, time.perf_counter() - start - built


def bench_targets(heli) -> tuple[bool, dict]:
    print(f"\n1. MPC tracker, dt = {DT} s, horizon {HORIZON:g} s, {SUBSTEPS} substeps, sharp paths, "
          f"nonlinear model, inertial frame")
    ok, runs = True, {}
    for name in trajectories.PAPER_TRAJECTORIES:
        ref = trajectories.paper_trajectory(name)
        ctl, fl, built, flown = fly_mpc(heli, ref)
        s = flight.summary(fl)
        ms = 1e3 * ctl.solve_times
        met_rms = s["rms_n"] <= TARGET_RMS and s["rms_e"] <= TARGET_RMS
        met_time = np.median(ms) <= TARGET_MEDIAN_MS and ms.max() <= TARGET_WORST_MS
        sane = _inside(fl) and np.isfinite(fl.states).all() and not fl.diverged
        ok &= met_rms and sane and met_time
        worst = int(np.argmax(ms))
        rest = _after(fl, 10.0)
        print(f"  {name} ({ref.duration:.1f} s, {ms.size} windows): {_line(s)}")
        print(f"     inside the limits and finite: {sane}; RMS N/E <= {TARGET_RMS:g} ft: "
              f"{'met' if met_rms else 'NOT met'}; after the start (t >= 10 s) RMS N/E/A "
              f"{rest[0]:.3f}/{rest[1]:.3f}/{rest[2]:.3f} ft; largest error at t = "
              f"{fl.t[np.argmax(np.linalg.norm(fl.inertial_error, axis=1))]:.2f} s, largest heading "
              f"error at t = {fl.t[np.argmax(np.abs(fl.heading_error))]:.2f} s")
        print(f"     solve median {np.median(ms):.2f} ms, 90 % {np.percentile(ms, 90):.2f}, 99 % "
              f"{np.percentile(ms, 99):.2f}, worst {ms.max():.2f} ms (t = {fl.t[worst]:.2f} s, "
              f"{ctl.iterations[worst]} iterations) [goals <= {TARGET_MEDIAN_MS:g} / <= "
              f"{TARGET_WORST_MS:g} ms: {'met' if met_time else 'NOT met'}]; first window "
              f"{ms[0]:.2f} ms (pre-solved at construction)")
        print(f"     iterations per window median {np.median(ctl.iterations):.0f}, max "
              f"{ctl.iterations.max()}; windows not converged {ctl.failures}; construction "
              f"{built:.2f} s, flight {flown:.1f} s wall")
        runs[name] = (ctl, fl)
    return ok, runs


def bench_peers(heli, runs) -> None:
    print(f"\n2. Peers on the same sharp paths (the paper's law and the tracker at dt = {FLIGHT_DT} s)")
    cases = load_cases()
    for name in trajectories.PAPER_TRAJECTORIES:
        ref = trajectories.paper_trajectory(name)
        case = cases[CASE_OF[name]]
        for condition in ("cruise", "hover"):
            law = controller.paper_law(case.design(condition), ref, FLIGHT_DT, bounds="saturate")
            fl = flight.fly(heli, law, ref, FLIGHT_DT)
            print(f"  {name}: Case {case.number} saturated LQR (eq. 56), {condition} design: "
                  f"{_lost(fl, flight.summary(fl))}")
        fl = flight.fly(heli, tracker.tracker(heli, ref, FLIGHT_DT), ref, FLIGHT_DT)
        print(f"  {name}: flight-worthy tracker: {_lost(fl, flight.summary(fl))}")
        print(f"  {name}: MPC tracker (section 1): {_line(flight.summary(runs[name][1]))}")
    feasible = trajectories.feasible_trajectory("rectangle", dt=FLIGHT_DT)
    fl = flight.fly(heli, tracker.tracker(heli, feasible, FLIGHT_DT), feasible, FLIGHT_DT)
    print(f"  feasible rectangle (max_accel = 1 ft/s^2): flight-worthy tracker: {_line(flight.summary(fl))}")
    ctl, fl, _, _ = fly_mpc(heli, trajectories.feasible_trajectory("rectangle", dt=DT))
    ms = 1e3 * ctl.solve_times
    print(f"  feasible rectangle: MPC tracker: {_line(flight.summary(fl))}; solve median "
          f"{np.median(ms):.2f} ms, worst {ms.max():.2f} ms")


def bench_speed_peers(runs) -> None:
    ctl, fl = runs["rectangle"]
    print(f"\n3a. The same windows, cold start, ours against Clarabel (every 25th window of the "
          f"rectangle flight, tol = {ctl.tol:g}, single-threaded)")
    times = {"ours": [], "Clarabel": []}
    gaps = {"ours": [], "Clarabel": []}
    first = {"ours": [], "Clarabel": []}
    with threadpool_limits(limits=1, user_api="blas"):
        for k in range(0, fl.u.shape[0], 25):
            problem = ctl.window(k, fl.states[k])
            start = time.perf_counter()
            sol = qp.solve(problem, ctl.tol, ctl.max_iter, warn=False)
            times["ours"].append(time.perf_counter() - start)
            u, z, info = solve_clarabel(problem, ctl.tol)
            times["Clarabel"].append(info["solve_time"])
            u_best, z_best, _ = solve_clarabel(problem, 1e-10)
            best = problem.objective(z_best, u_best)
            for key, (zk, uk) in (("ours", (sol.z, sol.u)), ("Clarabel", (z, u))):
                gaps[key].append((problem.objective(zk, uk) - best) / (1.0 + abs(best)))
                first[key].append(np.abs(uk[0] - u_best[0]).max())
    ms = {key: 1e3 * np.asarray(v) for key, v in times.items()}
    print(f"   {ms['ours'].size} windows, ratio of medians (Clarabel / ours) "
          f"{np.median(ms['Clarabel']) / np.median(ms['ours']):.1f}x:")
    for key in ms:
        print(f"   {key:8s}: median {np.median(ms[key]):.2f} ms, worst {ms[key].max():.2f} ms; against "
              f"Clarabel at tol 1e-10, cost gap (f - f*) / (1 + |f*|) at most {max(gaps[key]):.1e}, "
              f"first input off by at most {np.rad2deg(max(first[key])):.1e} deg")
    print("3b. The solver's own receding-horizon benchmark re-run now (bench_bounded.py section 2; "
          "median 7.7 ms, worst 21.8 ms when written):")
    from bench_bounded import LTV_SAMPLES, bench_ltv

    bench_ltv(LTV_SAMPLES)


def bench_substeps(heli) -> None:
    ref = trajectories.paper_trajectory("rectangle")
    short = trajectories.Reference(t=ref.t[ref.t <= 20.0], position=ref.position[ref.t <= 20.0],
                                   velocity=ref.velocity[ref.t <= 20.0])
    print("\n4. Integration of the truth model between samples: the first 20 s of the rectangle")
    flights = {m: fly_mpc(heli, short, substeps=m)[1] for m in (1, SUBSTEPS, 20)}
    fine = flights[20]
    for m in (1, SUBSTEPS):
        gap = np.abs(flights[m].inertial_position - fine.inertial_position).max()
        rate = np.abs(flights[m].states[:, :14] - fine.states[:, :14]).max()
        print(f"   {m:2d} substeps (h = {DT / m:.4f} s) against 20: position differs by at most "
              f"{gap:.2e} ft, the 14 states by at most {rate:.2e}")


def bench_scan(heli) -> None:
    ref = trajectories.paper_trajectory("rectangle")
    print(f"\n5. Scan on the sharp rectangle: what it takes to get <= {SCAN_GOAL:g} ft RMS in N and E")
    flying = sampled.trim_start(heli, ref)
    plan = {"max_position_error": PLAN_MAXIMA["max_position_error"]}
    configs = [(DT, h, None, "hover start", {}) for h in (2.0, 4.0, 6.0)]
    configs += [(d, HORIZON, None, "hover start", {}) for d in (0.025, 0.1)]
    configs += [(DT, HORIZON, None, "hover start, 0.25 ft weights", plan)]
    configs += [(DT, h, flying, "flying start", {}) for h in (2.0, 3.0)]
    configs += [(0.1, HORIZON, flying, "flying start", {})]
    for dt, horizon, x0, start, weights in configs:
        ctl, fl, _, flown = fly_mpc(heli, ref, dt=dt, horizon=horizon, x0=x0,
                                    substeps=int(np.ceil(dt / (DT / SUBSTEPS) - 1e-9)), **weights)
        s = flight.summary(fl)
        rest = _after(fl, 10.0)
        ms = 1e3 * ctl.solve_times
        goal = s["rms_n"] <= SCAN_GOAL and s["rms_e"] <= SCAN_GOAL
        print(f"   dt {dt:5.3f} s, horizon {horizon:g} s, {start}: RMS N/E {s['rms_n']:.3f}/"
              f"{s['rms_e']:.3f} ft (after t = 10 s {rest[0]:.3f}/{rest[1]:.3f}), max "
              f"{s['max_error']:.2f} ft, inside {_inside(fl)} -> {'<= 2 ft' if goal else '> 2 ft'}; "
              f"solve median {np.median(ms):.2f} / worst {ms.max():.2f} ms; {flown:.0f} s wall")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-peers", action="store_true", help="skip sections 2-4")
    parser.add_argument("--skip-scan", action="store_true", help="skip section 5")
    args = parser.parse_args(argv)
    print(f"load average at start: {_load()} ({os.cpu_count()} cores, shared with other work)")
    blas = ", ".join(f"{i['internal_api']} {i.get('version')} ({i.get('architecture')} kernel)"
                     for i in threadpool_info() if i["user_api"] == "blas")
    print(f"BLAS: {blas}; OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}; QP "
          f"kernels: {'compiled (numba)' if qp._KERNELS.usable() else 'NumPy reference'}")
    heli = R50()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", qp.ConvergenceWarning)    # counted in the output
        ok, runs = bench_targets(heli)
        if not args.skip_peers:
            bench_peers(heli, runs)
            bench_speed_peers(runs)
            bench_substeps(heli)
        if not args.skip_scan:
            bench_scan(heli)
    print(f"\nload average at end: {_load()}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
