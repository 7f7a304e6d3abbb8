"""Benchmark: minimum time to a waypoint, the structured search against Clarabel and HiGHS.

Run from the repository root (the machine is usually shared: compare the ratios, which
are measured side by side in one run, not the absolute times)::

    python benchmarks/bench_minimum_time.py [--repeat 3]

The problem of the targets: the hover model with its position states
(:func:`r50lib.waypoint.with_position`), from hover to hover 100 ft north, the limits of
eqs. (45)-(48), dt = 0.05 s, the default terminal tolerance (0.01 in each state's unit,
Euclidean).

1. :func:`r50lib.bounded.minimum_time` (doubling then bisection, each horizon decided
   by the structured solver): wall time (best of ``repeat``), the horizons solved and
   ``N_min``. Goal: at most 5 s.
2. The same search with Clarabel deciding each horizon on the same QP (its objective
   divided by tol^2, which is the same minimizer and lets Clarabel reach "Solved"),
   through ``r50lib.generic_qp``: its ``N_min`` (goal: within one sample) and its time.
3. HiGHS (``scipy.optimize.linprog``) on the exact LP feasibility of the terminal
   condition as boxes of half-width tol (outer) and tol/sqrt(17) (inner), which enclose
   the Euclidean ball: their minimal horizons bracket ``N_min``; and the exact terminal
   equality (no tolerance).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from _timing import best_of
from scipy.optimize import linprog

from r50lib import bounded, waypoint
from r50lib.generic_qp import solve_clarabel
from r50lib.model import r50

DT = 0.05


def _search(decide, longest):
    """Doubling then bisection with ``decide(N) -> bool``: (N_min, horizons solved)."""
    low, steps, count = 0, 1, 0
    while True:
        count += 1
        if decide(steps):
            high = steps
            break
        low, steps = steps, min(2 * steps, longest)
    while high - low > 1:
        mid = (low + high) // 2
        count += 1
        low, high = (low, mid) if decide(mid) else (mid, high)
    return high, count


def clarabel_decides(tp):
    scale = float(np.min(tp.tolerance)) ** 2

    def decide(steps):
        problem, mid, half = waypoint._miss_problem(tp, steps)
        HN, hN = problem.terminal
        problem = dataclasses.replace(problem, Hu=problem.Hu / scale, terminal=(HN / scale, hN / scale))
        v, _, _ = solve_clarabel(problem, tol=1e-10)
        u = np.clip(mid + half * v, tp.lower, tp.upper)
        return tp.scaled_miss(tp.propagate(u)[-1]) <= 1.0
    return decide


def highs_decides(tp, box):
    n, m = tp.Gamma.shape

    def decide(steps):
        G = np.empty((n, steps * m))
        power = np.eye(n)
        for k in range(steps - 1, -1, -1):
            G[:, k * m:(k + 1) * m] = power @ tp.Gamma
            power = tp.Phi @ power
        free = power @ tp.x0
        bounds = list(zip(np.tile(tp.lower, steps), np.tile(tp.upper, steps), strict=True))
        if box == 0:
            res = linprog(np.zeros(steps * m), A_eq=G, b_eq=tp.target - free, bounds=bounds, method="highs")
        else:
            res = linprog(np.zeros(steps * m), A_ub=np.vstack([G, -G]),
                          b_ub=np.concatenate([tp.target - free + box, -(tp.target - free - box)]),
                          bounds=bounds, method="highs")
        return res.status == 0
    return decide


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    target = np.zeros(17)
    target[0] = 100.0
    plant = r50("hover")
    seconds, sol = best_of(lambda: bounded.minimum_time(plant, target, dt=DT), args.repeat)
    print(f"1. structured search: t_min {sol.t_min:.4g} s = {sol.steps} samples, "
          f"{len(sol.searched)} horizons, {seconds:.3g} s (goal <= 5 s), converged {sol.converged}")
    tp = sol.problem
    longest = int(round(60.0 / DT))
    start = time.perf_counter()
    n_clarabel, count = _search(clarabel_decides(tp), longest)
    clarabel_s = time.perf_counter() - start
    print(f"2. Clarabel deciding the same QP: N_min {n_clarabel} ({n_clarabel - sol.steps:+d} samples, "
          f"goal within 1), {count} horizons, {clarabel_s:.3g} s ({clarabel_s / seconds:.3g}x the "
          f"structured search)")
    tol = waypoint.TERMINAL_TOLERANCE
    for label, box in (("outer box tol", tol), ("inner box tol/sqrt(17)", tol / np.sqrt(17)),
                       ("exact equality", 0.0)):
        start = time.perf_counter()
        n_lp, count = _search(highs_decides(tp, box), longest)
        print(f"3. HiGHS, {label}: N_min {n_lp} ({n_lp - sol.steps:+d} samples), "
              f"{time.perf_counter() - start:.3g} s")
    inside = dict(zip(tp.input_names, sol.interior().tolist(), strict=True))
    print(f"   interior samples per input at the optimum: {inside}")


if __name__ == "__main__":
    main()
