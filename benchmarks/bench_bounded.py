"""Benchmark: the bounded optimum against Clarabel, OSQP and python-control, and MPC, in one run.

Run from the repository root (the machine is usually shared: compare the ratios, which
are measured side by side in one run, not the absolute times)::

    python benchmarks/bench_bounded.py [--repeat 3] [--skip-ltv] [--skip-mpc] [--skip-ocp]
                                       [--skip-first]

1. Full horizon, Case 3: the paper's Case 3 weights (eta 5, Q = I17, R = I4, cruise
   model), the limits of eqs. (45)-(48), our rectangle (``paper_trajectory("rectangle")``,
   125 s) at dt = 0.05 s: N = 2,500 held inputs, 17 states, 4 inputs, tol = 1e-6.
   :func:`r50lib.bounded.optimal` (structured interior point, ``repeat`` runs) against
   the same problem as one generic sparse QP (``r50lib.generic_qp``) solved by
   Clarabel (interior point, sparse LDL) and OSQP (ADMM, polishing on), each through its
   own API at the same tolerance, setup + solve wall time, all single-threaded. For each:
   time, iterations, the relative gap of the cost ``J`` to the lowest one, the largest
   bound violation; and Clarabel at tol 1e-10 as the accurate optimum (not timed). Ours
   and Clarabel alternate ``repeat`` times; the ratio reported is the median of the
   pairs' ratios (OSQP, about 30x slower than ours, runs once).
   Goals: >= 10x faster than Clarabel, cost within 1e-6 of the better of the two, no
   bound violation above 1e-9.
2. Receding horizon on time-varying models: the R-50 hover model with three inertial
   positions and three position-error integrals (20 states), discretized by
   :func:`r50lib.discretize.zoh` and perturbed at every stage (1 % of each entry, as
   models linearized along a reference would be), tight cyclic limits (2 deg: the cyclic
   is on a bound in almost every window), a 60-stage (3 s) window slid over a
   sharp-cornered square at 5 ft/s (faster, the loop is lost); each window is warm-started
   from the previous one moved on by :func:`r50lib.qp.shift`. Median and worst solve.
   Goals: median <= 10 ms, worst <= 50 ms.
3. :func:`r50lib.bounded.mpc` over the whole rectangle (2 s and 5 s horizons): total and
   per-step solve times, iterations, and whether the loop stays bounded.
4. ``control.optimal.solve_ocp`` (python-control) on a 40-step (2 s) horizon of the
   problem of 1 (the rectangle's first leg; the reference is carried as extra states so
   the cost is the same quadratic): its time, whether it succeeds, and its cost against
   ours on the same window.

0. The first call: ``bounded.optimal`` on the problem of 1 in a new process, once with
   the compiled kernels (:mod:`r50lib._qp_kernel`) already in numba's disk cache (the
   cost of loading them) and once with an empty cache (the one-time compilation), each
   against the second call of the same process (the steady state). Goal: the first call
   with a warm cache at most 2x the steady state. ``import r50lib`` does not load numba:
   the first solve imports it and loads the kernels, and that start-up is measured
   alone in a third process (warm cache, the same modules imported) and reported beside
   the ratio. Skipped with
   ``--skip-first``.

OSQP and Clarabel run single-threaded (Clarabel with ``max_threads = 1``); r50lib limits
BLAS to one thread around its solves (``threadpoolctl``). The BLAS kernel that ran is
printed first: on machines that set ``OPENBLAS_CORETYPE`` (see the environment notes),
unset it and ``OPENBLAS_L2_SIZE`` for this command alone to time the native kernel.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from r50lib import bounded, metrics, qp
from r50lib.discretize import zoh
from r50lib.generic_qp import solve_clarabel, solve_osqp
from r50lib.model import r50
from r50lib.simulation import Simulation, loop_matrices
from r50lib.tracking import design
from r50lib.trajectories import Reference, from_waypoints, paper_trajectory

DT = 0.05
TOL = 1e-6
REFERENCE_TOL = 1e-10
OCP_STEPS = 40
#: Section 2: window length, perturbation, cyclic limit (deg), windows flown.
LTV_WINDOW = 60
LTV_PERTURBATION = 0.01
LTV_CYCLIC_DEG = 2.0
LTV_SAMPLES = 400


def case3():
    return design(r50("cruise"), eta=5, Q=1, R=1)


def kernel() -> str:
    """The BLAS library and kernel of this process, and the OpenBLAS variables."""
    blas = [f"{i['internal_api']} {i['version']} ({i.get('architecture', '?')})"
            for i in threadpool_info() if i["user_api"] == "blas"]
    env = {k: os.environ.get(k, "unset") for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
    return f"BLAS: {', '.join(blas)}; " + ", ".join(f"{k}={v}" for k, v in env.items())


def violation(u, lower, upper) -> float:
    return float(max(np.max(u - upper), np.max(lower - u), 0.0))


def bench_optimal(d, ref, repeat: int) -> None:
    # Ours and Clarabel alternate, ``repeat`` times each: the ratio of every pair is
    # measured side by side, and the median ratio is the one reported.
    sol = bounded.optimal(d, ref, dt=DT, tol=TOL)
    grid = ref.resample(DT)
    setup = bounded._Setup(d, grid, DT, sol.lower, sol.upper)
    problem = setup.problem(np.zeros(17), 0, grid.t.size - 1)
    walls, clarabel, ratios = [], [], []
    for _ in range(repeat):
        start = time.perf_counter()
        sol = bounded.optimal(d, ref, dt=DT, tol=TOL)
        walls.append(time.perf_counter() - start)
        clarabel.append(solve_clarabel(problem, tol=TOL)[2]["solve_time"])
        ratios.append(clarabel[-1] / walls[-1])
    best = float(np.median(walls))
    ours = "r50lib.bounded.optimal"
    rows = {ours: (best, sol.iterations, sol.cost, violation(sol.u, sol.lower, sol.upper),
                   f"median of {repeat}: " + ", ".join(f"{w:.3f}" for w in walls))}
    for name, solver in (("Clarabel", solve_clarabel), ("OSQP", solve_osqp)):
        u, z, info = solver(problem, tol=TOL)
        if name == "Clarabel":
            info["solve_time"] = float(np.median(clarabel))
        cost = metrics.cost(Simulation.from_states(d, grid, z, u))
        note = info["status"] + (", polished" if info.get("polished") else "")
        rows[name] = (info["solve_time"], info["iterations"], cost,
                      violation(u, sol.lower, sol.upper), note)
    # The accurate optimum, to read the cost gaps against (not timed): Clarabel stops at
    # tol with its bound violations of about tol, which lower its cost below the optimum.
    u, z, info = solve_clarabel(problem, tol=REFERENCE_TOL)
    rows[f"Clarabel, tol {REFERENCE_TOL:g}"] = (
        info["solve_time"], info["iterations"], metrics.cost(Simulation.from_states(d, grid, z, u)),
        violation(u, sol.lower, sol.upper), info["status"] + " (reference, not compared)")
    lowest = min(row[2] for row in rows.values())
    print(f"1. bounded optimum, Case 3 rectangle, dt = {DT} s, N = {sol.u.shape[0]}, tol = {TOL:g} "
          f"(setup + solve wall time, single-threaded)")
    print(f"   {'solver':24s} {'time s':>8s} {'iter':>6s} {'J':>16s} {'gap to lowest':>14s} "
          f"{'bound viol.':>12s}")
    for name, (seconds, iters, cost, viol, note) in rows.items():
        print(f"   {name:24s} {seconds:8.3f} {iters:6d} {cost:16.6f} "
              f"{(cost - lowest) / abs(lowest):+14.1e} {viol:12.1e}  {note}")
    ratio = float(np.median(ratios))
    better = min(rows[ours][2], rows["Clarabel"][2])
    gap = (rows[ours][2] - better) / abs(better)
    print(f"   ours: pmp_residual {sol.pmp_residual:.1e} rad, {sol.iterations} iterations "
          f"(wall time of the whole call, setup included: median of {repeat} runs, each "
          f"beside a Clarabel run)")
    print(f"   RATIO Clarabel / ours: {ratio:.1f}x, median of " + ", ".join(f"{r:.1f}" for r in ratios)
          + f"  [goal >= 10x: {'met' if ratio >= 10 else 'NOT met'}]; "
          f"OSQP / ours: {rows['OSQP'][0] / best:.1f}x (one OSQP run)")
    exact = rows[f"Clarabel, tol {REFERENCE_TOL:g}"][2]
    inside = min(rows[k][2] for k in (ours, "Clarabel") if rows[k][3] <= 1e-9)
    inside_gap = (rows[ours][2] - inside) / abs(inside)
    print(f"   cost gap of ours to the better of ours and Clarabel: {gap:.1e}  [goal <= 1e-6: "
          f"{'met' if gap <= 1e-6 else 'NOT met'}]; to the better of those within 1e-9 of the "
          f"bounds: {inside_gap:.1e} [{'met' if inside_gap <= 1e-6 else 'NOT met'}]; "
          f"to the tol {REFERENCE_TOL:g} reference: "
          f"{(rows[ours][2] - exact) / abs(exact):+.1e}; bound violation of ours "
          f"{rows[ours][3]:.1e} [goal <= 1e-9: {'met' if rows[ours][3] <= 1e-9 else 'NOT met'}]")


_FIRST_CALL = """
import time
start = time.perf_counter()
from r50lib import bounded, tracking, trajectories
from r50lib.model import r50
imported = time.perf_counter() - start
d = tracking.design(r50("cruise"), eta=5, Q=1, R=1)
ref = trajectories.paper_trajectory("rectangle")
times = []
for _ in range(2):
    start = time.perf_counter()
    bounded.optimal(d, ref, dt={dt}, tol={tol})
    times.append(time.perf_counter() - start)
print(imported, times[0], times[1])
"""


_START_UP = """
import sys, time
from r50lib import bounded, qp, tracking, trajectories
from r50lib.model import r50
loaded = "numba" in sys.modules
start = time.perf_counter()
qp._KERNELS.usable()
print(loaded, time.perf_counter() - start)
"""


def bench_first_call() -> None:
    """Section 0: the first call in a new process, warm and empty numba cache."""
    print("0. the first call of bounded.optimal in a new process (problem of 1; wall time of the "
          "call, the import of r50lib apart)")
    code = _FIRST_CALL.format(dt=DT, tol=TOL)
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = {}
        for label in ("empty cache (compiles)", "warm cache (loads)"):
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True).stdout.split()
            runs[label] = [float(v) for v in out]
        loaded, start_up = subprocess.run([sys.executable, "-c", _START_UP], env=env,
                                          capture_output=True, text=True, check=True).stdout.split()
    (_, cold, steady_cold), (imported, warm, steady) = runs.values()
    start_up = float(start_up)
    print(f"   warm cache: first call {warm:.3f} s, steady state {steady:.3f} s: "
          f"RATIO {warm / steady:.2f}x  [goal <= 2x: {'met' if warm <= 2 * steady else 'NOT met'}]; "
          f"import of r50lib {imported:.2f} s (numba {'included' if loaded == 'True' else 'not loaded'})")
    print(f"   of the first call, numba's start-up (import, loading the cached kernels, their probe; "
          f"measured alone in another process) {start_up:.3f} s; the first call without it "
          f"{warm - start_up:.3f} s: {(warm - start_up) / steady:.2f}x the steady state")
    print(f"   one-time compilation (empty cache): first call {cold:.3f} s, i.e. "
          f"{cold - steady_cold:.2f} s above that process's steady state {steady_cold:.3f} s")


def ltv_reference(samples: int) -> np.ndarray:
    """2 s of hover, then a sharp-cornered 60 ft square at 5 ft/s in (N, E, down), repeated."""
    ref = from_waypoints([(60.0, 0.0, 0.0), (60.0, 60.0, 0.0), (0.0, 60.0, 0.0), (0.0, 0.0, 0.0)],
                         speed=5.0, dt=DT, hold=2.0).resample(DT)
    steps = samples + LTV_WINDOW + 1
    laps = -(-steps // ref.t.size)
    position = np.vstack([np.zeros((int(round(2.0 / DT)), 3))] + [ref.position] * laps)
    return position[:steps] * [1.0, 1.0, -1.0]


def ltv_problem(samples: int, seed: int = 0) -> tuple[qp.BoxLQ, np.ndarray]:
    """The time-varying tracking problem of section 2 over the whole flight.

    State ``z = [x (14), p (3), i (3)]`` with ``p_dot = [u, v, w]`` (hover, heading held)
    and ``i_dot = p - r``; the reference ``r_k`` enters as a held input, i.e. the offset
    ``e_k = Gamma_r,k r_k``. Stage k's matrices are the ZOH of the model with every entry
    perturbed by 1 %.
    """
    plant = r50("hover")
    n, m = 20, 4
    A = np.zeros((n, n))
    A[:14, :14] = plant.A
    A[14:17, [0, 1, 8]] = np.eye(3)                      # position from u, v, w
    A[17:, 14:17] = np.eye(3)                            # integral of the position ...
    B = np.vstack([plant.B, np.zeros((6, m))])
    Br = np.zeros((n, 3))
    Br[17:] = -np.eye(3)                                 # ... minus the reference
    r = ltv_reference(samples)
    steps = r.shape[0] - 1
    rng = np.random.default_rng(seed)
    Phi, Gamma, e = np.empty((steps, n, n)), np.empty((steps, n, m)), np.empty((steps, n))
    for k in range(steps):
        Ak = A * (1.0 + LTV_PERTURBATION * rng.normal(size=A.shape))
        Bk = B * (1.0 + LTV_PERTURBATION * rng.normal(size=B.shape))
        P, G = zoh(Ak, np.hstack([Bk, Br]), DT)
        Phi[k], Gamma[k], e[k] = P, G[:, :m], G[:, m:] @ r[k]
    q = np.full(n, 0.1)
    q[14:17], q[17:] = 10.0, 1.0                         # position error, its integral
    hz = np.zeros((steps, n))
    hz[:, 14:17] = -DT * 10.0 * r[1:]                    # dt (p - r)' 10 (p - r) / 2
    upper = np.deg2rad([LTV_CYCLIC_DEG, LTV_CYCLIC_DEG, 22.0, 10.0])
    problem = qp.BoxLQ(Phi=Phi, Gamma=Gamma, z0=np.zeros(n), Hz=DT * np.diag(q), hz=hz,
                        Hu=DT * np.diag([1e3, 1e3, 1e2, 1e2]), lower=-upper, upper=upper, offset=e)
    return problem, r


def bench_ltv(samples: int) -> None:
    problem, r = ltv_problem(samples)
    z = problem.z0.copy()
    times, iterations, converged, saturated, error = [], [], 0, 0, []
    sol = None
    with threadpool_limits(limits=1, user_api="blas"):
        for k in range(samples):
            window = problem.window(k, k + LTV_WINDOW, z)
            warm = None if sol is None else qp.shift(sol, window)
            sol = qp.solve(window, tol=TOL, warm=warm, warn=False)
            times.append(sol.solve_time)
            iterations.append(sol.iterations)
            converged += sol.converged
            saturated += bool(np.any(np.isclose(np.abs(sol.u[0]), problem.upper)))
            z = problem.Phi[k] @ z + problem.Gamma[k] @ sol.u[0] + problem.offset[k]
            error.append(z[14:17] - r[k + 1])
    times = 1e3 * np.asarray(times)
    rms = np.sqrt(np.mean(np.square(error), axis=0))
    print(f"2. receding horizon on time-varying models: {problem.z0.size} states, {LTV_WINDOW}-stage "
          f"window ({LTV_WINDOW * DT:g} s), cyclic limits +-{LTV_CYCLIC_DEG:g} deg, {samples} "
          f"windows, warm-started")
    warm = times[1:]
    print(f"   warm-started solve median {np.median(warm):.1f} ms, 90 % {np.percentile(warm, 90):.1f} "
          f"ms, worst {np.max(warm):.1f} ms  [goals <= 10 / <= 50 ms: "
          f"{'met' if np.median(warm) <= 10 else 'NOT met'} / "
          f"{'met' if np.max(warm) <= 50 else 'NOT met'}]; the first window, cold: {times[0]:.1f} ms")
    print(f"   iterations per window median {np.median(iterations):.0f}, max {np.max(iterations)}; "
          f"converged {converged}/{samples}; first input on a bound in {saturated} windows; "
          f"RMS position error N/E/D {rms[0]:.2f}/{rms[1]:.2f}/{rms[2]:.2f} ft")


def bench_mpc(d, ref) -> None:
    print("3. receding horizon over the whole rectangle (warm-started, LQR terminal cost)")
    for horizon in (2.0, 5.0):
        start = time.perf_counter()
        run = bounded.mpc(d, ref, dt=DT, horizon=horizon, tol=TOL)
        wall = time.perf_counter() - start
        mse = metrics.tracking_mse(run, frame="body")
        steps = run.u.shape[0]
        print(f"   horizon {horizon:g} s ({int(round(horizon / DT))} steps): {wall:.1f} s wall, "
              f"{steps} solves, per solve median {1e3 * np.median(run.solve_times):.1f} ms, "
              f"max {1e3 * np.max(run.solve_times):.1f} ms, {run.iterations / steps:.1f} "
              f"iterations/solve; converged {run.converged}, stable {run.stable}; "
              f"body-frame MSE N/E/A {mse['N']:.3g}/{mse['E']:.3g}/{mse['A']:.3g} ft^2, "
              f"J = {run.cost:.6g}")


def bench_solve_ocp(d, ref) -> None:
    import control
    import control.optimal as opt

    grid = ref.resample(DT)
    window = Reference(t=grid.t[:OCP_STEPS + 1], position=grid.position[:OCP_STEPS + 1],
                       velocity=grid.velocity[:OCP_STEPS + 1])
    ours = bounded.optimal(d, window, dt=DT, tol=TOL)
    # The first leg is a straight line at constant velocity: carry the reference point
    # rho (xyz frame) and its velocity as states, rho_{k+1} = rho_k + dt v.
    Phi, Gamma, M = loop_matrices(d, DT)
    n = 17
    A = np.zeros((n + 6, n + 6))
    A[:n, :n] = Phi
    A[n:n + 3, n:n + 3] = np.eye(3)
    A[n:n + 3, n + 3:] = DT * np.eye(3)
    A[n + 3:, n + 3:] = np.eye(3)
    B = np.vstack([Gamma, np.zeros((6, 4))])
    plant = control.ss(A, B, np.eye(n + 6), np.zeros((n + 6, 4)), DT)
    L = np.hstack([M, np.zeros((n, 6))])                 # x_aug = M z + [eta rho; 0]
    L[:3, n:n + 3] = d.eta * np.eye(3)
    Qs = DT * L.T @ d.Q @ L
    cost = opt.quadratic_cost(plant, Qs, DT * d.R)
    terminal = opt.quadratic_cost(plant, Qs, np.zeros((4, 4)))
    constraints = [opt.input_range_constraint(plant, ours.lower, ours.upper)]
    x0 = np.concatenate([np.zeros(n), window.xyz[0], window.velocity[0] * [1.0, 1.0, -1.0]])
    timepts = DT * np.arange(OCP_STEPS + 1)
    start = time.perf_counter()
    res = opt.solve_ocp(plant, timepts, x0, cost, constraints, terminal_cost=terminal)
    elapsed = time.perf_counter() - start
    u = np.asarray(res.inputs).T[:OCP_STEPS]
    z = np.zeros((OCP_STEPS + 1, n))
    for k in range(OCP_STEPS):
        z[k + 1] = Phi @ z[k] + Gamma @ u[k]
    their = metrics.cost(Simulation.from_states(d, window.resample(DT), z, u))
    print(f"4. python-control solve_ocp, {OCP_STEPS}-step horizon ({OCP_STEPS * DT:g} s) of the "
          f"same problem")
    print(f"   solve_ocp: {elapsed:.2f} s, success {res.success} ({res.message!s}), "
          f"J = {their:.6f}, largest bound violation {violation(u, ours.lower, ours.upper):.1e} rad")
    print(f"   r50lib.bounded.optimal on the same window: {ours.solve_time * 1e3:.1f} ms, "
          f"J = {ours.cost:.6f}; ratio {elapsed / ours.solve_time:.0f}x; "
          f"max |u - u_ocp| = {np.max(np.abs(u - ours.u)):.1e} rad")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-ltv", action="store_true")
    parser.add_argument("--skip-mpc", action="store_true")
    parser.add_argument("--skip-ocp", action="store_true")
    parser.add_argument("--skip-first", action="store_true")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    print(kernel())
    print(f"QP kernels: {'compiled (numba)' if qp._KERNELS.usable() else 'NumPy reference'}")
    if not args.skip_first:
        bench_first_call()
    d = case3()
    ref = paper_trajectory("rectangle")
    bench_optimal(d, ref, args.repeat)
    if not args.skip_ltv:
        bench_ltv(LTV_SAMPLES)
    if not args.skip_mpc:
        bench_mpc(d, ref)
    if not args.skip_ocp:
        bench_solve_ocp(d, ref)


if __name__ == "__main__":
    main()
