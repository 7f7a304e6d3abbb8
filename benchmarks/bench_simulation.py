"""Benchmark: ``python -m r50lib reproduce`` and our simulator against python-control.

Run from the repository root::

    python benchmarks/bench_simulation.py [--skip-reproduce]

1. Wall time of ``python -m r50lib reproduce`` (default settings, dt = 0.01 s) into a
   temporary folder, as a user runs it (a fresh interpreter). Goal: <= 2 min.
2. :func:`r50lib.simulation.simulate` against ``control.input_output_response`` on
   the same sampled-data closed loop, timed in the same run (best of several), with
   the largest position difference (local N, E, A, ft; must be < 0.1 ft):

   - Case 1 (unbounded LQR) on the rectangle: the loop as a discrete linear
     ``control.StateSpace`` driven by the reference;
   - the saturated Case 3 law (eq. 56 with p = K x) on a 5 ft hop at 1 ft/s (a reference
     it survives; on the paper's rectangle it diverges): a discrete ``control.nlsys``
     whose update clips the input.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import control
import numpy as np
from _timing import best_of

from r50lib import metrics, trajectories
from r50lib.cases import load_cases
from r50lib.limits import to_bounds
from r50lib.simulation import Simulation, loop_matrices, simulate

REPO = Path(__file__).resolve().parent.parent
DT = 0.01
TOLERANCE_FT = 0.1



def time_reproduce() -> float:
    """Seconds for ``python -m r50lib reproduce --out <tmp>`` in a fresh interpreter."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "r50lib", "reproduce", "--out", str(Path(tmp) / "r"),
                        "--no-progress"], check=True, cwd=REPO, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def _linear_loop(design, dt) -> control.StateSpace:
    """``z+ = (Phi - Gamma K M) z - Gamma K_e eta r`` with outputs z and u."""
    Phi, Gamma, M = loop_matrices(design, dt)
    Ke = design.K[:, :3] * design.eta
    n = Phi.shape[0]
    C = np.vstack([np.eye(n), -design.K @ M])
    D = np.vstack([np.zeros((n, 3)), -Ke])
    return control.ss(Phi - Gamma @ design.K @ M, -Gamma @ Ke, C, D, dt)


def _saturated_loop(design, dt, lower, upper) -> control.NonlinearIOSystem:
    """The same loop with ``u = clip(-K (M z + [eta r; 0]))``, outputs z and u."""
    Phi, Gamma, M = loop_matrices(design, dt)
    KM, Ke = design.K @ M, design.K[:, :3] * design.eta

    def control_law(z, r):
        return np.clip(-KM @ z - Ke @ r, lower, upper)

    def update(t, z, r, params):
        return Phi @ z + Gamma @ control_law(z, r)

    def output(t, z, r, params):
        return np.concatenate([z, control_law(z, r)])

    n = Phi.shape[0]
    return control.nlsys(update, output, states=n, inputs=3, outputs=n + 4, dt=dt)


def compare(label, design, reference, bounds, system, repeat_ours=5, repeat_theirs=3) -> dict:
    """Time both simulators on one loop and measure their largest position difference."""
    t_ours, sim = best_of(lambda: simulate(design, reference, DT, bounds=bounds), repeat_ours)
    ref = sim.reference
    t_theirs, resp = best_of(lambda: control.input_output_response(system, ref.t - ref.t[0],
                                                                 ref.xyz.T), repeat_theirs)
    out = np.asarray(resp.outputs).T
    theirs = Simulation.from_states(design, ref, out[:, :17], out[:-1, 17:], bounds=bounds)
    diff_local = float(np.max(np.abs(theirs.local_position - sim.local_position)))
    diff_body = float(np.max(np.abs(theirs.position - sim.position)))
    return {"label": label, "steps": ref.t.size - 1, "ours_s": t_ours, "control_s": t_theirs,
            "ratio": t_theirs / t_ours, "max_diff_local_ft": diff_local,
            "max_diff_body_ft": diff_body,
            "saturated_fraction": metrics.saturated_fraction(sim)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-reproduce", action="store_true",
                        help="only compare the simulators")
    args = parser.parse_args(argv)

    cases = load_cases()
    low, high = cases[1].design(), cases[3].design()
    rectangle = cases[1].reference()
    hop = trajectories.from_waypoints([(5.0, 0.0, 0.0)], speed=1.0, dt=0.1, hold=10.0)
    lower, upper = to_bounds()
    results = [
        compare("Case 1 unbounded LQR, rectangle (control.ss)", low, rectangle, None,
                _linear_loop(low, DT)),
        compare("Case 3 saturated LQR, 5 ft hop (control.nlsys)", high, hop, "saturate",
                _saturated_loop(high, DT, lower, upper)),
    ]
    print(f"simulate vs control.input_output_response, dt = {DT} s (best of 5 / best of 3)")
    ok = True
    for r in results:
        agree = r["max_diff_local_ft"] < TOLERANCE_FT
        ok &= agree
        print(f"  {r['label']}: {r['steps']} steps, ours {r['ours_s'] * 1e3:.1f} ms, "
              f"python-control {r['control_s'] * 1e3:.1f} ms, ratio {r['ratio']:.1f}x; "
              f"max |dN,dE,dA| {r['max_diff_local_ft']:.2e} ft (body {r['max_diff_body_ft']:.2e}"
              f" ft), saturated {r['saturated_fraction']:.0%} -> "
              f"{'agree' if agree else 'DISAGREE'} within {TOLERANCE_FT} ft")
    if not args.skip_reproduce:
        seconds = time_reproduce()
        print(f"python -m r50lib reproduce (dt = 0.01 s): {seconds:.1f} s wall "
              f"(goal <= 120 s) -> {'ok' if seconds <= 120 else 'TOO SLOW'}")
        ok &= seconds <= 120
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
