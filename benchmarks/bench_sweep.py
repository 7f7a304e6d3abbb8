"""Benchmark: a 1,000-design weight sweep against python-control, in one run.

Run from the repository root::

    python benchmarks/bench_sweep.py [--per-axis 10] [--workers 2] [--chunk-size 100]
                                     [--repeat 3] [--distinct]

1. :func:`r50lib.sweep.run` over a ``per-axis``-cubed grid of log-spaced weights
   (eta, q, r each ``logspace(-2, 1)``: 0.01 ... 10, containing the paper's Case 1
   weights) on our rectangle (``paper_trajectory("rectangle")``) at dt = 0.01 s, in a
   ``ProcessPoolExecutor`` with ``workers`` processes. Wall time includes the
   Riccati designs and the process start-up. Peak memory is the peak resident set of
   this process plus ``workers`` times that of the largest worker (an upper bound:
   forked workers share pages with their parent). Best of ``repeat`` runs (the
   machine may be shared). Goals: <= 10 s, <= 1 GB. The LQR gain depends on q / r
   only, so the 1,000 grid points are 10 x 19 distinct loops; the throughput is
   given per grid point (the goal's "per design") and per distinct loop. With
   ``--distinct`` the grid is eta (``per-axis`` values) x q (``per-axis`` squared
   values, ``logspace(-4, 1)``) x r = 1 instead: as many distinct loops as designs.
2. ``control.input_output_response`` on the same sampled-data closed loop of one
   design (the paper's Case 3 weights) over the same reference, built two ways a
   python-control user would: the closed loop as one discrete ``control.StateSpace``,
   and the plant (discrete ``control.StateSpace``) interconnected with the
   state-feedback law (a static ``control.nlsys``) by ``control.interconnect``. Both
   are checked against :func:`r50lib.simulation.simulate` (same states to 1e-6 ft).
   Best of ``repeat`` runs. Throughput is compared per design per simulated second,
   as information: no goal (the floor of 3 caps this ratio near 1,300-1,800x, so an
   earlier goal of 2,000x could not be met by any sweep that steps its loops this way).
3. A floor for the NumPy design of the engine (its reference path, ``compiled=False``),
   in this process with one BLAS thread, for
   every distinct loop of the sweep: the two NumPy products of each time step alone
   (the feedback laws of a chunk, ``einsum``, and the shared plant, ``dot``, with
   the engine's array shapes), and the six sines and cosines per loop and step that
   the local-frame MSE needs (of the Case 3 loop's Euler angles, block by block), and
   the AREs of the distinct loops solved in one stack (``riccati.care_eig``, the
   cheapest solver we have for many); no other metrics, no bookkeeping. Divided by
   the number of workers it bounds from below the wall time of any sweep that steps
   its loops this way, and so bounds the ratio of step 2 from above.

   That floor leaves out work every sweep that fills the table must do: of the MSE it
   holds the sines and cosines but not the rotation they serve (eq. 58) nor the squared
   errors, and it holds none of the energy, the peak inputs, the saturated steps and
   the divergence check. These kernels, block by block with the engine's shapes (the
   two rotations of :func:`r50lib.frames.north_east_up` and the six sums of squared
   errors, the energy's ``einsum``, the largest and smallest input, one dot product of
   the block), are timed too and a second floor with them is shown, with the sweep's
   ratio to it, as information: what is left above it is the engine's own
   bookkeeping.
4. The floor of the compiled engine (``r50lib._engine_kernel``, which runs unless numba
   is missing or ``R50LIB_NO_NUMBA`` is set), measured the same way: its own minimal
   arithmetic, compiled as it compiles it, in this process, for every distinct loop of
   the sweep in chunks of ``chunk-size``: the two products of each time step written as
   the kernel writes them (the feedback laws of the chunk, then the shared plant), the
   six sines and cosines per loop and step of the Case 3 loop's Euler angles, and the
   same stack of AREs as in 3.; no metrics, no bookkeeping. It bounds, divided by the
   workers, the wall time of any sweep that steps its loops this way from below, and so
   the ratio of step 2 from above, for the compiled engine.

   Goal: the sweep's wall time at most 1.5x the floor **of the engine that ran** on its
   workers: the compiled floor (4.) when the compiled engine ran, the NumPy floor (3.)
   on the reference path. The ratio measures what an engine spends beyond its own
   unavoidable arithmetic; judging the compiled engine against the NumPy floor would
   count the NumPy design's per-step calls as arithmetic that the compiled engine no
   longer does, and so hide its own bookkeeping. Both ratios are printed.
"""

from __future__ import annotations

import argparse
import math
import resource
import time
from concurrent.futures import ProcessPoolExecutor

import control
import numpy as np
from threadpoolctl import threadpool_limits

from r50lib import (
    _engine,
    _engine_kernel,
    _numba,
    frames,
    model,
    riccati,
    simulation,
    sweep,
    tracking,
    trajectories,
)

DT = 0.01
GOAL_WALL_S = 10.0
GOAL_MEMORY_MB = 1024.0
#: The sweep's wall time over the floor of the engine that ran (sections 3 and 4, per
#: worker) it must stay within.
GOAL_FLOOR_RATIO = 1.5
#: The parts of that floor; ``"metrics"`` is the second floor's addition (information).
FLOOR_PARTS = ("products", "trig", "riccati")


def _peak_rss_mb(who) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux reports KiB


def _cpu_s() -> float:
    """User + system CPU seconds of this process and its finished children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def time_sweep(plant, reference, per_axis: int, workers: int, chunk_size: int,
               repeat: int, distinct: bool) -> dict:
    """Best wall time, peak memory and stability count of the log-spaced grid sweep."""
    eta = np.logspace(-2, 1, per_axis)
    if distinct:
        Q, R = np.logspace(-4, 1, per_axis**2), [1.0]
    else:
        Q = R = eta
    walls, cpus = [], []
    for _ in range(repeat):
        cpu = _cpu_s()
        start = time.perf_counter()
        if workers > 1:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                table = sweep.run(plant, reference, eta, Q, R, dt=DT, executor=pool,
                                  progress=False, chunk_size=chunk_size)
        else:
            table = sweep.run(plant, reference, eta, Q, R, dt=DT, progress=False,
                              chunk_size=chunk_size)
        walls.append(time.perf_counter() - start)
        cpus.append(_cpu_s() - cpu)
    parent = _peak_rss_mb(resource.RUSAGE_SELF)
    child = _peak_rss_mb(resource.RUSAGE_CHILDREN) if workers > 1 else 0.0
    grid = list(table[["eta", "q", "r"]].itertuples(index=False, name=None))
    loops = _engine.distinct(grid)[0]  # the loops the sweep simulated
    return {"designs": len(table), "loops": len(loops), "loop_list": loops,
            "wall_s": min(walls), "walls": walls, "cpu_s": min(cpus),
            "stable": int(table["stable"].sum()), "parent_mb": parent, "worker_mb": child,
            "memory_mb": parent + workers * child}


def _closed_loop_ss(design, Phi, Gamma, M) -> control.StateSpace:
    """``z+ = (Phi - Gamma K M) z - Gamma eta K_e r``, output z."""
    n = Phi.shape[0]
    Ke = design.eta * design.K[:, :3]
    return control.ss(Phi - Gamma @ design.K @ M, -Gamma @ Ke, np.eye(n), np.zeros((n, 3)),
                      DT)


def _closed_loop_interconnect(design, Phi, Gamma, M) -> control.InterconnectedSystem:
    """The discrete plant and the static law ``u = -K (M z + [eta r; 0])``, connected."""
    n, m = Gamma.shape
    z_names = [f"z{i}" for i in range(n)]
    u_names = [f"u{i}" for i in range(m)]
    r_names = ["r_x", "r_y", "r_z"]
    KM, Ke = design.K @ M, design.eta * design.K[:, :3]
    plant = control.ss(Phi, Gamma, np.eye(n), np.zeros((n, m)), DT, inputs=u_names,
                       outputs=z_names, name="plant")
    law = control.nlsys(None, lambda t, x, v, params: -KM @ v[:n] - Ke @ v[n:],
                        inputs=z_names + r_names, outputs=u_names, dt=DT, name="law")
    return control.interconnect([plant, law], inplist=r_names, outlist=z_names, dt=DT)


def time_python_control(plant, reference, repeat: int) -> tuple[list[dict], np.ndarray]:
    """Best seconds per simulated second of ``input_output_response`` on the Case 3 loop,
    and that loop's Euler angles (for :func:`time_floor`)."""
    design = tracking.design(plant, 5.0, 1.0, 1.0)
    sim = simulation.simulate(design, reference, DT)
    Phi, Gamma, M = simulation.loop_matrices(design, DT)
    ref = sim.reference
    simulated = ref.t[-1] - ref.t[0]
    expected = np.hstack([sim.position, sim.x])
    rows = []
    for label, system in (("closed loop as one control.ss",
                           _closed_loop_ss(design, Phi, Gamma, M)),
                          ("plant + law via control.interconnect",
                           _closed_loop_interconnect(design, Phi, Gamma, M))):
        seconds = np.inf
        for _ in range(repeat):
            start = time.perf_counter()
            resp = control.input_output_response(system, ref.t - ref.t[0], ref.xyz.T)
            seconds = min(seconds, time.perf_counter() - start)
        z = np.asarray(resp.outputs).T
        diff = float(np.max(np.abs(z - expected)))
        if diff > 1e-6:
            raise RuntimeError(f"{label}: not the same loop as simulate (max diff {diff:.3g})")
        rows.append({"label": label, "seconds": seconds,
                     "per_simulated_s": seconds / simulated, "max_diff": diff})
    angles = sim.x[:, [model.STATE_NAMES.index(a) for a in ("phi", "theta", "psi")]]
    return rows, angles


def _time_metrics(rng, d: int, n_steps: int, trig: tuple) -> float:
    """Seconds of the metric kernels of section 3's second floor for ``d`` loops over
    ``n_steps`` steps, block by block; ``trig`` the sines and cosines of a block."""
    n_z, block = 17, _engine.BLOCK
    z = rng.standard_normal((block, n_z, d)) * 1e-2
    u = rng.standard_normal((block, 4, d)) * 1e-2
    s = rng.standard_normal((block, n_z + 3 + 4, d)) * 1e-2
    ref = rng.standard_normal((n_steps + 1, 3))
    rows = ([3 + model.STATE_NAMES.index(v) for v in ("u", "v", "w")], [0, 1, 2])
    start = time.perf_counter()
    for k0 in range(0, n_steps + 1, block):
        nb = min(block, n_steps + 1 - k0)
        for vector in rows:
            local = frames.north_east_up([z[:nb, i] for i in vector], [t[:nb] for t in trig])
            for c, t in zip(local, ref[k0:k0 + nb].T, strict=True):
                ((c - t[:, None]) ** 2).sum(axis=0)
        np.einsum("bid,bid->d", u[:nb], u[:nb])
        u[:nb].max(axis=0), u[:nb].min(axis=0)
        flat = s[:nb].reshape(-1)
        np.dot(flat, flat)
    return time.perf_counter() - start


def time_floor(plant, loops: list, angles: np.ndarray, chunk_size: int, repeat: int) -> dict:
    """Best seconds of the per-step products, of the local-frame sines and cosines along
    ``angles`` ((N + 1, 3) phi, theta, psi) and of the AREs, for the (eta, q, r)
    ``loops`` (see 3.); ``"metrics"``: the metric kernels of the second floor."""
    rng = np.random.default_rng(0)
    n_z, n_r, n_u = 17, 3, 4
    n_steps = angles.shape[0] - 1
    sizes = [min(chunk_size, len(loops) - i) for i in range(0, len(loops), chunk_size)]
    eta, q, r = np.array(loops).T
    A = np.stack([tracking.augment(plant, e)[0] for e in eta])
    B = tracking.augment(plant, 1.0)[1]
    Q, R = q[:, None, None] * np.eye(B.shape[0]), r[:, None, None] * np.eye(B.shape[1])
    best = dict.fromkeys((*FLOOR_PARTS, "metrics"), np.inf)
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(repeat):
            start = time.perf_counter()
            riccati.care_eig(A, B, Q, R)
            seconds = {"products": 0.0, "trig": 0.0, "riccati": time.perf_counter() - start,
                       "metrics": 0.0}
            for d in sizes:
                gain = rng.standard_normal((n_u, n_z + n_r, d)) * 1e-3
                step = rng.standard_normal((n_z, n_z + n_r + n_u)) * 1e-2
                s = np.zeros((2, n_z + n_r + n_u, d))
                start = time.perf_counter()
                for k in range(n_steps):
                    now, nxt = s[k % 2], s[(k + 1) % 2]
                    np.einsum("ijd,jd->id", gain, now[:n_z + n_r], out=now[n_z + n_r:])
                    np.dot(step, now, out=nxt[:n_z])
                seconds["products"] += time.perf_counter() - start
                block = np.repeat(angles[:_engine.BLOCK, :, None], d, axis=2)
                start = time.perf_counter()
                for k0 in range(0, n_steps + 1, _engine.BLOCK):
                    nb = min(_engine.BLOCK, n_steps + 1 - k0)
                    block[:nb] = angles[k0:k0 + nb, :, None]
                    np.cos(block[:nb]), np.sin(block[:nb])
                seconds["trig"] += time.perf_counter() - start
                trig = frames.sines_cosines(*np.moveaxis(block, 1, 0))
                seconds["metrics"] += _time_metrics(rng, d, n_steps, trig)
            best = {key: min(best[key], seconds[key]) for key in best}
    return best


@_numba.jit
def _compiled_products(gain, Phi, Gamma, xyz, z, nxt, u):
    """The two products of each step of the compiled engine, its own inlined code:
    ``u = gain [z; r]`` for the chunk's designs (:func:`r50lib._engine_kernel.law`), then
    ``z+ = Phi z + Gamma u`` (:func:`r50lib._engine_kernel.step`)."""
    for k in range(xyz.shape[0] - 1):
        _engine_kernel.law(gain, z, xyz, k, u)
        _engine_kernel.step(Phi, Gamma, z, u, nxt)
        z[:] = nxt


@_numba.jit
def _compiled_trig(angles, offset, out):
    """The six sines and cosines of ``angles`` ((N + 1, 3) phi, theta, psi) plus each
    design's ``offset`` ((D,) zeros: the compiler cannot share one design's values with
    another) per step and design of ``out`` ((6, D), the last step's kept), compiled as the
    kernel computes them."""
    for k in range(angles.shape[0]):
        for d in range(out.shape[1]):
            for a in range(3):
                x = angles[k, a] + offset[d]
                out[2 * a, d] = math.cos(x)
                out[2 * a + 1, d] = math.sin(x)


def time_compiled_floor(loops: list, angles: np.ndarray, chunk_size: int, repeat: int) -> dict:
    """Best seconds of the compiled engine's per-step products and sines and cosines along
    ``angles`` for the ``loops``, in chunks of ``chunk_size`` (see 4.; the AREs are those
    of :func:`time_floor`)."""
    rng = np.random.default_rng(0)
    n_z, n_r, n_u = 17, 3, 4
    n_steps = angles.shape[0] - 1
    sizes = [min(chunk_size, len(loops) - i) for i in range(0, len(loops), chunk_size)]
    angles = np.ascontiguousarray(angles)
    for call in range(repeat + 1):          # the first call compiles (or loads the cache)
        seconds = {"products": 0.0, "trig": 0.0}
        for d in sizes[:1] if call == 0 else sizes:
            gain = rng.standard_normal((n_u, n_z + n_r, d)) * 1e-3
            Phi, Gamma = (rng.standard_normal((n_z, n)) * 1e-2 for n in (n_z, n_u))
            xyz = np.zeros((n_steps + 1, n_r))
            z, nxt, u = np.zeros((n_z, d)), np.zeros((n_z, d)), np.zeros((n_u, d))
            start = time.perf_counter()
            _compiled_products(gain, Phi, Gamma, xyz, z, nxt, u)
            seconds["products"] += time.perf_counter() - start
            out = np.empty((6, d))
            start = time.perf_counter()
            _compiled_trig(angles, np.zeros(d), out)
            seconds["trig"] += time.perf_counter() - start
        if call == 1:
            best = seconds
        elif call > 1:
            best = {key: min(best[key], seconds[key]) for key in best}
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-axis", type=int, default=10, help="grid values per weight")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (1: serial)")
    parser.add_argument("--chunk-size", type=int, default=sweep.DEFAULT_CHUNK_SIZE)
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each timing (the best is kept)")
    parser.add_argument("--distinct", action="store_true",
                        help="a grid without equal q / r: every design a distinct loop")
    args = parser.parse_args(argv)

    plant = model.r50("cruise")
    reference = trajectories.paper_trajectory("rectangle")
    simulated = reference.resample(DT).duration
    result = time_sweep(plant, reference, args.per_axis, args.workers, args.chunk_size,
                        args.repeat, args.distinct)
    ours = result["wall_s"] / (result["designs"] * simulated)
    theirs, angles = time_python_control(plant, reference, args.repeat)
    parts = time_floor(plant, result["loop_list"], angles, args.chunk_size, args.repeat)
    floor = sum(parts[p] for p in FLOOR_PARTS)
    floor_wall = floor / max(args.workers, 1)
    ran_compiled = _engine._KERNELS.usable()
    if ran_compiled:    # without numba its kernels would be timed as Python loops
        compiled_parts = {**time_compiled_floor(result["loop_list"], angles, args.chunk_size,
                                                args.repeat), "riccati": parts["riccati"]}
        compiled_floor = sum(compiled_parts[p] for p in FLOOR_PARTS)
        compiled_wall = compiled_floor / max(args.workers, 1)
    second_wall = (floor + parts["metrics"]) / max(args.workers, 1)
    floor_per = floor_wall / (result["designs"] * simulated)

    print(f"sweep: {result['designs']} designs ({result['loops']} distinct loops) x "
          f"{simulated:g} s of the rectangle at dt = {DT} s, {args.workers} worker(s), "
          f"chunk_size {args.chunk_size}")
    ok_wall = result["wall_s"] <= GOAL_WALL_S
    ok_mem = result["memory_mb"] <= GOAL_MEMORY_MB
    runs = ", ".join(f"{w:.2f}" for w in result["walls"])
    print(f"  wall {result['wall_s']:.2f} s, best of {runs} (goal <= {GOAL_WALL_S:g} s) -> "
          f"{'ok' if ok_wall else 'MISSED'}; {result['stable']} designs stable; "
          f"CPU {result['cpu_s']:.2f} s (all processes, best run)")
    print(f"  peak RSS: parent {result['parent_mb']:.0f} MB, largest worker "
          f"{result['worker_mb']:.0f} MB, bound {result['memory_mb']:.0f} MB "
          f"(goal <= {GOAL_MEMORY_MB:g} MB) -> {'ok' if ok_mem else 'MISSED'}")
    per_loop = result["wall_s"] / (result["loops"] * simulated)
    print(f"  per design per simulated second: {ours * 1e6:.1f} us; per distinct loop: "
          f"{per_loop * 1e6:.1f} us (Riccati designs and process start-up included)")
    for row in theirs:
        ratio = row["per_simulated_s"] / ours
        print(f"python-control input_output_response, {row['label']}: {row['seconds']:.2f} s, "
              f"{row['per_simulated_s'] * 1e3:.2f} ms per simulated second "
              f"(states match simulate to {row['max_diff']:.1e}); sweep is {ratio:.0f}x faster "
              f"(information, no goal); per distinct loop {row['per_simulated_s'] / per_loop:.0f}x")
    print(f"floor, {result['loops']} loops x {angles.shape[0] - 1} steps in one process: "
          f"products {parts['products']:.3f} s + sines and cosines {parts['trig']:.3f} s + "
          f"AREs {parts['riccati']:.3f} s = "
          f"{floor:.3f} s, so >= {floor_wall:.3f} s on {args.workers} worker(s) (the sweep "
          f"takes {result['wall_s'] / floor_wall:.1f}x that); "
          "at most " + ", ".join(f"{row['per_simulated_s'] / floor_per:.0f}x" for row in theirs)
          + " against the peers above")
    print(f"second floor, with the metric kernels {parts['metrics']:.3f} s: "
          f"{floor + parts['metrics']:.3f} s, so >= {second_wall:.3f} s on {args.workers} "
          f"worker(s); the sweep takes {result['wall_s'] / second_wall:.2f}x that "
          "(information, no goal)")
    ratios = {"NumPy": result["wall_s"] / floor_wall}
    if ran_compiled:
        print(f"floor of the compiled engine, {result['loops']} loops x {angles.shape[0] - 1} "
              f"steps in one process: products {compiled_parts['products']:.3f} s + sines and "
              f"cosines {compiled_parts['trig']:.3f} s + AREs {compiled_parts['riccati']:.3f} s "
              f"= {compiled_floor:.3f} s, so >= {compiled_wall:.3f} s on {args.workers} "
              "worker(s)")
        ratios["compiled"] = result["wall_s"] / compiled_wall
    engine = "compiled" if ran_compiled else "NumPy"
    print(f"the sweep ran the {engine} engine"
          + ("" if ran_compiled else f" ({_engine._KERNELS.reason}): no compiled floor"))
    for name, over in ratios.items():
        judged = name == engine
        verdict = (f"(goal <= {GOAL_FLOOR_RATIO:g}x) -> "
                   f"{'ok' if over <= GOAL_FLOOR_RATIO else 'MISSED'}" if judged
                   else "(information: not the engine that ran)")
        print(f"sweep wall / floor of the {name} engine on {args.workers} worker(s): "
              f"{over:.2f}x {verdict}")
    ok_floor = ratios[engine] <= GOAL_FLOOR_RATIO
    return 0 if ok_wall and ok_mem and ok_floor else 1


if __name__ == "__main__":
    raise SystemExit(main())
