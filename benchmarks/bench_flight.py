"""Benchmark: the targets of the flight-worthy tracker, and the paper's designs beside it.

Run from the repository root::

    python benchmarks/bench_flight.py [--repeat 3] [--peer-seconds 20]

Everything flies the quasi-nonlinear R-50 (hover, :mod:`r50lib.nonlinear`) at dt = 0.01 s,
from hover at the start, on the **feasible** paper trajectories at max_accel = 1 ft/s^2
(:func:`r50lib.trajectories.feasible_trajectory`); errors are inertial (N, E, A from the
N, E, D states against the reference).

1. The tracker (preview plan, default Bryson weights) against the targets: RMS error
   <= 0.25 ft in N and E, <= 0.05 ft in A, largest 3-D error <= 1 ft, heading within
   2 deg of its reference, at a bound <= 5 % of the time; and the baseline, the same
   gain-scheduled LQR with trim feedforward only (``feedforward="trim"``).
2. The paper's Cases 1-4 on the same flights (:func:`r50lib.truth_cases.fly_case`): the
   law as published (cruise design; Cases 3-4 saturated by eq. 56) and designed on hover.
3. The tracker in a steady 10 ft/s crosswind, and from a start 5 ft off the path (what
   the regulator is for; no target).
4. Speed: one 165 s flight (the rectangle) in <= 5 s wall, best of ``--repeat``, with
   peers measured in the same run: the same flight with the truth model on its NumPy
   reference path (``flight.integrate(..., compiled=False)``, sample by sample;
   ``flight.fly`` uses the compiled kernels of :mod:`r50lib._truth_kernel` when numba runs
   here, and says which: the tracker's whole flight in one compiled call),
   ``simulation.simulate`` (the linear Case 1 loop, exact ZOH, same grid), and
   python-control on the same nonlinear model: the first ``--peer-seconds`` of the
   tracker's flight replayed open loop (its inputs held over each sample) through
   ``control.nlsys`` and ``control.input_output_response`` (SciPy's RK45, ``max_step`` =
   dt so that no input step is skipped, rtol 1e-8), against
   ``flight.fly`` replaying the same inputs; time per flown second, and how far the two
   trajectories are apart (the open-loop plant is unstable, which is why the replay is
   short). The machine's load average is printed: on a shared machine the absolute time
   is noisy, the ratio less so.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from _timing import best_of

from r50lib import controller, flight, sampled, simulation, tracker, trajectories, truth_cases
from r50lib.cases import load_cases
from r50lib.nonlinear import R50

DT = 0.01
MAX_ACCEL = 1.0
TARGETS = {"rms_n": 0.25, "rms_e": 0.25, "rms_a": 0.05, "max_error": 1.0,
           "max_heading_error_deg": 2.0, "saturated_fraction": 0.05}
SPEED_TARGET_S = 5.0


class Replay:
    """A controller of the flight interface that plays back recorded inputs (held)."""

    def __init__(self, reference, u, label="replay"):
        self.dt, self.t0, self.steps = DT, reference.t[0], reference.t.size
        self.heading = np.zeros(self.steps)
        self.lower, self.upper = -np.full(4, np.inf), np.full(4, np.inf)
        self.label, self._u, self._k = label, u, 0

    def reset(self):
        self._k = 0

    def __call__(self, t, x):
        u = self._u[self._k]
        self._k += 1
        return u


def _python_control_replay(heli, fl, seconds: float, repeat: int):
    """Fly the first ``seconds`` of ``fl`` open loop through python-control and through
    ``flight.fly``: (python-control time, ours, largest state difference)."""
    import control

    k = int(round(seconds / DT))
    u, x0 = fl.u[:k], fl.states[0]

    def update(t, x, _input, _params):
        return heli.f(x, u[min(int(t / DT + 1e-9), k - 1)])

    plant = control.nlsys(update, None, states=17, inputs=1, outputs=17, name="r50")
    T = np.arange(k + 1) * DT
    kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(max_step=DT, rtol=1e-8,
                                                                   atol=1e-10))
    peer, resp = best_of(lambda: control.input_output_response(plant, T, 0.0, X0=x0, **kwargs),
                       repeat)
    ref = trajectories.Reference(T + fl.t[0], fl.reference.position[:k + 1],
                                 fl.reference.velocity[:k + 1])
    ours, mine = best_of(lambda: flight.fly(heli, Replay(ref, u), ref, DT), repeat)
    gap = float(np.abs(np.asarray(resp.states).T - mine.states).max())
    return peer, ours, gap


def _reference_flight(heli, ctl, ref):
    """The flight of ``flight.fly`` with the truth model on its NumPy reference path."""
    ctl.reset()
    return flight.integrate(heli, ctl, ref.t, controller.hover_start(ref),
                            substeps=flight.min_substeps(heli, DT), compiled=False)


def _line(s: dict) -> str:
    return (f"RMS N/E/A {s['rms_n']:.4f}/{s['rms_e']:.4f}/{s['rms_a']:.4f} ft, "
            f"max {s['max_error']:.3f} ft, heading {s['max_heading_error_deg']:.3f} deg, "
            f"on a limit {100 * s['saturated_fraction']:.2f} % "
            f"(peak |u| lat/lon/ped/col {s['max_abs_lat_deg']:.2f}/{s['max_abs_lon_deg']:.2f}/"
            f"{s['max_abs_ped_deg']:.2f}/{s['max_abs_col_deg']:.2f} deg)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timing repeats (best of)")
    parser.add_argument("--peer-seconds", type=float, default=20.0,
                        help="seconds of the flight replayed through python-control")
    args = parser.parse_args(argv)
    heli = R50()
    ok = True
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} cores)")

    trackers = {}
    print(f"\n1. Targets, feasible references at max_accel = {MAX_ACCEL:g} ft/s^2, dt = {DT} s, "
          f"quasi-nonlinear model, inertial frame")
    for name in trajectories.PAPER_TRAJECTORIES:
        ref = trajectories.feasible_trajectory(name, max_accel=MAX_ACCEL, dt=DT)
        for feedforward in ("preview", "trim"):
            design_s, ctl = best_of(lambda r=ref, f=feedforward: tracker.tracker(heli, r, DT,
                                                                                 feedforward=f), 1)
            s = flight.summary(flight.fly(heli, ctl, ref, DT))
            if feedforward == "preview":
                trackers[name] = ctl
                missed = [k for k, v in TARGETS.items() if not s[k] <= v]
                verdict = "all targets met" if not missed else f"MISSED {missed}"
                ok &= not missed
            else:
                verdict = "baseline (no target)"
            print(f"  {name} ({ref.duration:.1f} s), {feedforward:7s}: {_line(s)}; design "
                  f"{design_s:.1f} s -> {verdict}")

    print("\n2. The paper's Cases 1-4 on the same flights (feasible trajectory of each case)")
    for number, case in load_cases().items():
        runs = truth_cases.fly_case(case, DT, max_accel=MAX_ACCEL, heli=heli,
                                    controller=trackers[case.trajectory])
        for key, fl in runs.items():
            s = flight.summary(fl)
            lost = (f"DIVERGES at t = {s['divergence_time']:.1f} s" if fl.diverged
                    else _line(s))
            print(f"  Case {number} {key:12s} [{fl.label}]: {lost}")

    print("\n3. The tracker off-nominal (rectangle): the regulator at work")
    ref = trajectories.feasible_trajectory("rectangle", max_accel=MAX_ACCEL, dt=DT)
    windy = flight.fly(heli, trackers["rectangle"], ref, DT, wind=[0.0, 10.0, 0.0])
    print(f"  steady 10 ft/s wind from the west: {_line(flight.summary(windy))}")
    x0 = controller.hover_start(ref)
    x0[14:17] += [3.0, -4.0, 0.0]
    late = flight.fly(heli, trackers["rectangle"], ref, DT, x0=x0)
    after = late.t >= 20.0
    rms_after = np.sqrt(np.mean(late.inertial_error[after] ** 2, axis=0))
    print(f"  start 5 ft off the path: {_line(flight.summary(late))}; after t = 20 s RMS N/E/A "
          f"{rms_after[0]:.4f}/{rms_after[1]:.4f}/{rms_after[2]:.4f} ft")

    print(f"\n4. Speed: one {ref.duration:g} s flight at dt = {DT} s ({ref.t.size - 1} steps), "
          f"best of {args.repeat}")
    ours, flown = best_of(lambda: flight.fly(heli, trackers["rectangle"], ref, DT), args.repeat)
    design = load_cases()[1].design()
    peer, _ = best_of(lambda: simulation.simulate(design, ref, DT), args.repeat)
    path = "compiled (numba)" if sampled.runs_compiled(heli) else "NumPy reference"
    reference, _ = best_of(lambda: _reference_flight(heli, trackers["rectangle"], ref), args.repeat)
    verdict = "ok" if ours <= SPEED_TARGET_S else "TOO SLOW"
    print(f"  flight.fly (tracker, nonlinear, RK4, truth model {path}) {ours:.2f} s wall (target "
          f"<= {SPEED_TARGET_S:g} s) -> {verdict}; the same flight with the truth model on its "
          f"NumPy reference path {reference:.2f} s ({reference / ours:.1f}x); "
          f"simulation.simulate (linear loop, ZOH) {peer:.3f} s, ratio {ours / peer:.1f}x")
    peer_pc, replay, gap = _python_control_replay(heli, flown, args.peer_seconds, args.repeat)
    print(f"  python-control (nlsys, input_output_response, RK45, max_step dt) on the first "
          f"{args.peer_seconds:g} s replayed open loop: {peer_pc:.2f} s wall against "
          f"flight.fly's {replay:.3f} s, ratio {peer_pc / replay:.0f}x; per flown second "
          f"{peer_pc / args.peer_seconds:.3f} s against {replay / args.peer_seconds:.4f} s; "
          f"the two trajectories differ by at most {gap:.1e} (states, ft, ft/s, rad)")
    print(f"load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    ok &= ours <= SPEED_TARGET_S
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
