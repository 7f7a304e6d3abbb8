"""Benchmark: the bounded optimum against OSQP and python-control, and MPC, in one run.

Run from the repository root::

    python benchmarks/bench_bounded.py [--repeat 3] [--skip-mpc] [--skip-ocp]

Problem: the paper's Case 3 weights (eta 5, Q = I17, R = I4, cruise model), the
limits of eqs. (45)-(48), our rectangle (``paper_trajectory("rectangle")``, 125 s) at
dt = 0.05 s: N = 2,500 held inputs, 17 states, 4 inputs, tol = 1e-6.

1. :func:`r50lib.bounded.optimal` (structured interior point, best of ``repeat``)
   against the same problem as one generic sparse QP solved by OSQP through its own
   API (``eps_abs = eps_rel = tol``, polishing on; setup + solve wall time). Goals:
   <= 1 s, and >= 4x faster than OSQP. Also the relative cost difference.
2. :func:`r50lib.bounded.mpc` over the whole run (2 s and 5 s horizons): total and
   per-step solve times, iterations, and whether the loop stays bounded.
3. ``control.optimal.solve_ocp`` (python-control) on a 40-step (2 s) horizon of the
   same problem (the rectangle's first leg; the reference is carried as extra states
   so the cost is the same quadratic): its time, whether it succeeds, and its cost
   against ours on the same window.

Both solvers in (1) run single-threaded: OSQP is, and :mod:`r50lib.bounded` limits BLAS
to one thread around its solves (``threadpoolctl``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from r50lib import _qp, bounded, metrics
from r50lib.model import r50
from r50lib.simulation import Simulation, loop_matrices
from r50lib.tracking import design
from r50lib.trajectories import Reference, paper_trajectory

DT = 0.05
TOL = 1e-6
OCP_STEPS = 40


def case3():
    return design(r50("cruise"), eta=5, Q=1, R=1)


def bench_optimal(d, ref, repeat: int) -> None:
    best, sol = np.inf, None
    for _ in range(repeat):
        sol = bounded.optimal(d, ref, dt=DT, tol=TOL)
        best = min(best, sol.solve_time)
    grid = ref.resample(DT)
    setup = bounded._Setup(d, grid, DT, sol.lower, sol.upper)
    problem = setup.problem(np.zeros(17), 0, grid.t.size - 1)
    u, z, info = _qp.solve_osqp(problem, tol=TOL)
    osqp_cost = metrics.cost(Simulation.from_states(d, grid, z, u))
    print(f"1. bounded optimum, rectangle, dt = {DT} s, N = {sol.u.shape[0]}, tol = {TOL:g}")
    print(f"   r50lib.bounded.optimal: {best:.3f} s (best of {repeat}), "
          f"{sol.iterations} iterations, pmp_residual {sol.pmp_residual:.1e} rad, "
          f"J = {sol.cost:.6f}  [goal <= 1 s: {'met' if best <= 1.0 else 'NOT met'}]")
    print(f"   OSQP {info['status']} (polished: {info['polished']}): {info['solve_time']:.3f} s, "
          f"{info['iterations']} iterations, J = {osqp_cost:.6f}")
    ratio = info["solve_time"] / best
    print(f"   speed-up {ratio:.1f}x  [goal >= 4x: {'met' if ratio >= 4 else 'NOT met'}]; "
          f"relative cost difference {(osqp_cost - sol.cost) / abs(sol.cost):+.1e}; "
          f"max |u - u_osqp| = {np.max(np.abs(u - sol.u)):.1e} rad")


def bench_mpc(d, ref) -> None:
    print("2. receding horizon over the whole rectangle (warm-started, LQR terminal cost)")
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
    sys = control.ss(A, B, np.eye(n + 6), np.zeros((n + 6, 4)), DT)
    L = np.hstack([M, np.zeros((n, 6))])                 # x_aug = M z + [eta rho; 0]
    L[:3, n:n + 3] = d.eta * np.eye(3)
    Qs = DT * L.T @ d.Q @ L
    cost = opt.quadratic_cost(sys, Qs, DT * d.R)
    terminal = opt.quadratic_cost(sys, Qs, np.zeros((4, 4)))
    constraints = [opt.input_range_constraint(sys, ours.lower, ours.upper)]
    x0 = np.concatenate([np.zeros(n), window.xyz[0], window.velocity[0] * [1.0, 1.0, -1.0]])
    timepts = DT * np.arange(OCP_STEPS + 1)
    start = time.perf_counter()
    res = opt.solve_ocp(sys, timepts, x0, cost, constraints, terminal_cost=terminal)
    elapsed = time.perf_counter() - start
    u = np.asarray(res.inputs).T[:OCP_STEPS]
    z = np.zeros((OCP_STEPS + 1, n))
    for k in range(OCP_STEPS):
        z[k + 1] = Phi @ z[k] + Gamma @ u[k]
    their = metrics.cost(Simulation.from_states(d, window.resample(DT), z, u))
    print(f"3. python-control solve_ocp, {OCP_STEPS}-step horizon ({OCP_STEPS * DT:g} s) of the "
          f"same problem")
    excess = float(np.max(np.maximum(u - ours.upper, ours.lower - u)))
    print(f"   solve_ocp: {elapsed:.2f} s, success {res.success} ({res.message!s}), "
          f"J = {their:.6f}, largest bound violation {max(excess, 0.0):.1e} rad")
    print(f"   r50lib.bounded.optimal on the same window: {ours.solve_time * 1e3:.1f} ms, "
          f"J = {ours.cost:.6f}; ratio {elapsed / ours.solve_time:.0f}x; "
          f"max |u - u_ocp| = {np.max(np.abs(u - ours.u)):.1e} rad")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-mpc", action="store_true")
    parser.add_argument("--skip-ocp", action="store_true")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    d = case3()
    ref = paper_trajectory("rectangle")
    bench_optimal(d, ref, args.repeat)
    if not args.skip_mpc:
        bench_mpc(d, ref)
    if not args.skip_ocp:
        bench_solve_ocp(d, ref)


if __name__ == "__main__":
    main()
