"""Benchmark: the main job, ``python -m r50lib reproduce``, as a user runs it, in one and two processes.

Run from the repository root::

    python benchmarks/bench_reproduce.py [--repeat 3] [--methods M ...]

Each run is a fresh ``python -m r50lib reproduce --out <temporary folder> --no-progress
--workers W`` (a new interpreter: the imports and the load of numba's cache count, as they
do for a user), for W = 1 and W = 2 in turn, ``repeat`` times each, alternating so that a
change in the machine's load falls on both. The environment is warm: a first, untimed run
fills numba's disk cache (its compile time is not the job's). Printed: the median and the
fastest wall time of each, their ratio (the same work in one process is the peer), and
whether the two wrote the same tables and README (they must: each flight is flown whole
in one process), and the start-up alone: ``import r50lib`` in a new interpreter, the
median of ``repeat`` (at least 5) runs. Goal: the job in its default setting (two
processes) at most 40 s. The load average and the BLAS kernel are printed (the machine is
usually shared); the exit status is 1 if the goal is missed or the outputs differ.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info

GOAL_S = 40.0
TABLES = ("claims.csv", "table2.csv", "cases.csv", "nonlinear.csv", "README.md")


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def job(out: Path, workers: int, methods) -> float:
    """Wall time of one ``reproduce`` into ``out`` in a new interpreter, s."""
    command = [sys.executable, "-m", "r50lib", "reproduce", "--out", str(out), "--no-progress",
               "--workers", str(workers), *(["--methods", *methods] if methods else [])]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def startup(repeat: int) -> float:
    """Median wall time of ``import r50lib`` in a new interpreter, s."""
    walls = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import r50lib"], check=True)
        walls.append(time.perf_counter() - start)
    return float(np.median(walls))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per process count")
    parser.add_argument("--methods", nargs="+", default=None,
                        help="as reproduce's --methods (default: all)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    print(f"load average at start: {_load()} ({os.cpu_count()} cores, shared with other work)")
    blas = ", ".join(f"{i['internal_api']} {i.get('version')} ({i.get('architecture')} kernel)"
                     for i in threadpool_info() if i["user_api"] == "blas")
    print(f"BLAS: {blas}; OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}; "
          f"R50LIB_NO_NUMBA={os.environ.get('R50LIB_NO_NUMBA', 'unset')}")
    print(f"import r50lib in a new interpreter: median {startup(max(args.repeat, 5)):.2f} s")
    walls: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        warm = job(root / "warm", 2, args.methods)
        print(f"untimed first run (fills numba's cache when empty): {warm:.1f} s")
        for i in range(args.repeat):
            for workers in (1, 2):
                walls[workers].append(job(root / f"w{workers}-{i}", workers, args.methods))
                print(f"  run {i + 1}, {workers} process{'es' if workers > 1 else ''}: "
                      f"{walls[workers][-1]:.1f} s (load {_load()})")
        same = all(filecmp.cmp(root / f"w1-{i}" / name, root / f"w2-{i}" / name, shallow=False)
                   for i in range(args.repeat) for name in TABLES)
    one, two = (np.median(walls[w]) for w in (1, 2))
    met = two <= GOAL_S
    print(f"\nreproduce{' --methods ' + ' '.join(args.methods) if args.methods else ''}: "
          f"1 process median {one:.1f} s (fastest {min(walls[1]):.1f}), 2 processes median "
          f"{two:.1f} s (fastest {min(walls[2]):.1f}): {one / two:.2f}x "
          f"[goal <= {GOAL_S:g} s with 2: {'met' if met else 'MISSED'}]")
    print(f"tables and README the same in 1 and 2 processes: {same}")
    print(f"load average at end: {_load()}")
    return 0 if met and same else 1


if __name__ == "__main__":
    sys.exit(main())
