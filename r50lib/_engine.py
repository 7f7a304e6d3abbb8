"""The batched engine of the weight sweep: many tracking loops integrated together.

Every design of a sweep (:mod:`r50lib.sweep`) shares the plant and the sample
period, so the plant ``z = [position, x]`` (eqs. 38-39) is discretized once,
``z_{k+1} = Phi z_k + Gamma u_k``. With ``x_aug = M z + c``,
``M = blockdiag(-eta I_3, I_14)``, ``c = [eta r_k, 0]`` (the error state of eq. 37 for
a moving reference point), the control ``u_k = -K x_aug`` is
``u_k = -K M z_k - eta K_e r_k`` where ``K_e`` are the first three columns of K.

The designs of a chunk are integrated **together**: the states of D designs are the
columns of a ``(17, D)`` array and each step is two products (the D feedback laws,
then the shared plant for all D at once), while the metrics are accumulated block by
block, so memory is O(designs x states) and no trajectory is kept. The per-step
semantics are those of :func:`r50lib.simulation.simulate` and every per-run rule is
the one of :mod:`r50lib.metrics` (its kernels, applied to a block of samples of all
designs; the MSE and the energy are their sums, accumulated block by block), so each
row equals a single simulation. Where numba runs, a chunk's loops are stepped by the
compiled batch of :mod:`r50lib._engine_kernel` instead, every step and its metrics in one
pass; this NumPy engine is its reference (``Problem.compiled``).

The gain depends on q and r only through q / r (scaling eq. 32 by r), so grid points
with the same eta and q / r share one simulated loop (:func:`distinct`), and the AREs
(eq. 32) of a chunk's grid points are solved together
(:func:`r50lib.riccati.care_eig`), each checked as :func:`r50lib.riccati.care` checks
its answer (a solution whose closed loop is not stable by a margin above rounding is
not accepted) and by its residual.

A chunk is plain data (:class:`Problem`, triples, :class:`Gain`) so that it can be
pickled to another process or a cluster.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from threadpoolctl import ThreadpoolController

from . import _numba, frames, metrics, riccati, tracking
from .model import INPUT_NAMES, STATE_NAMES, VELOCITY_INDEX, uncontrollable_modes

__all__ = ["COLUMNS", "FLOAT_COLUMNS", "BLOCK", "FLOATS_PER_SAMPLE", "ARE_RESIDUAL", "Problem",
           "Gain", "simulate_batch", "grid_gains", "designable", "distinct", "prepare",
           "run_chunk"]

#: Columns of a sweep table, in order (:data:`r50lib.sweep.COLUMNS`): the weights, the
#: measures of :data:`r50lib.metrics.MEASURES` but the cost, and why a design failed.
COLUMNS = ("eta", "q", "r") + tuple(c for c in metrics.MEASURES if c != "cost") + ("error",)
#: The float columns of :data:`COLUMNS`.
FLOAT_COLUMNS = tuple(c for c in COLUMNS if c not in ("stable", "error"))
#: Time steps integrated between two metric updates (memory: block x designs x 24).
BLOCK = 128
#: float64 values a sweep holds per sample of its grid, whatever its size: the
#: resampled reference (7) and the :class:`Problem`'s copy of it (9), twice over for
#: the copy an executor sends to a worker.
FLOATS_PER_SAMPLE = 32
#: Largest relative ARE residual (:func:`r50lib.riccati.residual`) at which a batched
#: solution is kept; a design above it is solved again by ``tracking.design``.
ARE_RESIDUAL = 1e-11

_N_AUG = 3 + len(STATE_NAMES)
# Positions of the needed quantities in z = [x_pos, y_pos, z_pos, x] (eqs. 38-39).
_VEL = np.array([3 + i for i in VELOCITY_INDEX])
_PHI, _THETA, _PSI = (3 + STATE_NAMES.index(s) for s in ("phi", "theta", "psi"))
_ANGLES = np.array([_PHI, _THETA, _PSI])


@dataclass(frozen=True)
class Problem:
    """What every chunk of one sweep shares: the plant matrices, their discretization
    and the resampled reference (plain arrays: a chunk may be pickled to another
    process, and control.StateSpace objects do not pickle).

    Attributes
    ----------
    A, B : numpy.ndarray
        The 14-state plant.
    Phi, Gamma : numpy.ndarray
        ZOH matrices of the position-augmented plant at step ``dt``.
    t0, dt : float
        First sample time and sample period, s.
    xyz, position, velocity : numpy.ndarray
        The reference on the grid: (x, y, z) with z down, and N, E, A and its velocity.
    lower, upper : (4,) numpy.ndarray
        Input bounds in rad.
    saturate : bool
        Clip the inputs to the bounds.
    compiled : bool, optional
        Integrate in the compiled batch (:mod:`r50lib._engine_kernel`, numba) or in NumPy
        (the reference), which agree to rounding; None: compiled when the kernel runs
        there (see :func:`simulate_batch`).
    """

    A: np.ndarray
    B: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    t0: float
    dt: float
    xyz: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    saturate: bool
    compiled: bool | None = None


@dataclass(frozen=True)
class Gain:
    """What the sweep needs of an explicit design, in picklable form."""

    eta: float
    q: float
    r: float
    K: np.ndarray
    max_real_pole: float

    @classmethod
    def of(cls, design: tracking.TrackingDesign) -> Gain:
        return cls(eta=design.eta, q=_identity_scale(design.Q), r=_identity_scale(design.R),
                   K=design.K, max_real_pole=float(design.closed_loop_poles.real.max()))


def _identity_scale(matrix: np.ndarray) -> float:
    """``s`` when ``matrix == s I``, NaN otherwise (the q, r columns of a design)."""
    s = float(matrix[0, 0])
    return s if np.array_equal(matrix, s * np.eye(matrix.shape[0])) else float("nan")


# ------------------------------------------------------------------- integration


def simulate_batch(problem: Problem, Kz: np.ndarray, G: np.ndarray) -> dict:
    """Integrate D closed loops together and return their accumulated metrics.

    ``u_k = -Kz z_k - G r_k`` with ``Kz = K M`` (D, 4, 17) and ``G = eta K_e``
    (D, 4, 3), clipped to the bounds when ``problem.saturate``;
    ``z_{k+1} = Phi z_k + Gamma u_k`` from ``z_0 = 0`` for k = 0..N-1; the state
    metrics over k = 0..N. These are the semantics of
    :func:`r50lib.simulation.simulate`.

    The designs are the last (contiguous) axis. In the compiled batch
    (:mod:`r50lib._engine_kernel`, ``problem.compiled`` True, or None where it runs)
    every step of every design and its metrics are one pass; the NumPy engine, its
    reference, holds each sample as one column ``s_k = [z_k; r_k; u_k]`` (24 rows) per
    design, so that a step is two products: ``u_k = -[Kz, G] [z_k; r_k]`` for every
    design, then ``z_{k+1} = [Phi, 0, Gamma] s_k`` for all designs at once, and
    accumulates the metrics block by block.

    Raises
    ------
    ValueError
        ``problem.compiled`` not True, False or None, or True without the kernel.
    """
    gain = np.ascontiguousarray(-np.concatenate([Kz, G], axis=2).transpose(1, 2, 0))
    kernel = _KERNELS.module(problem.compiled)
    if kernel is not None:
        return _simulate_compiled(kernel, problem, gain)
    n_designs = Kz.shape[0]
    n_steps = problem.xyz.shape[0] - 1
    nz, nr = _N_AUG, problem.xyz.shape[1]
    nu = len(INPUT_NAMES)
    u_rows = slice(nz + nr, nz + nr + nu)
    step = np.zeros((nz, nz + nr + nu))
    step[:, :nz], step[:, u_rows] = problem.Phi, problem.Gamma
    lower, upper = problem.lower[:, None], problem.upper[:, None]
    s = np.zeros((BLOCK + 1, nz + nr + nu, n_designs))
    # the views a step reads and writes, made once: [z; r] and u of sample b, z of b + 1
    fed = [(s[b, :nz + nr], s[b, u_rows], s[b], s[b + 1, :nz]) for b in range(BLOCK)]
    acc = {
        "sq": np.zeros((len(metrics.MSE_COLUMNS), n_designs)),
        "energy": np.zeros(n_designs),
        "peak": np.zeros((nu, n_designs)),
        "n_saturated": np.zeros(n_designs),
        "diverged_at": np.full(n_designs, np.nan),
    }
    with np.errstate(over="ignore", invalid="ignore"):
        for k0 in range(0, n_steps, BLOCK):
            nb = min(BLOCK, n_steps - k0)
            s[:nb, nz:nz + nr] = problem.xyz[k0:k0 + nb, :, None]
            for zr, u, sample, z_next in fed[:nb]:
                np.einsum("ijd,jd->id", gain, zr, out=u)
                if problem.saturate:
                    np.clip(u, lower, upper, out=u)
                np.dot(step, sample, out=z_next)
            _stop_diverged(s, nb, k0, gain, problem, acc)
            _accumulate_states(s[:nb, :nz], problem, k0, acc)
            _accumulate_inputs(s[:nb, u_rows], problem, acc)
            s[0] = s[nb]
        _accumulate_states(s[:1, :nz], problem, n_steps, acc)
    return acc


def _simulate_compiled(kernel, problem: Problem, gain: np.ndarray) -> dict:
    """:func:`simulate_batch` in the compiled batch ``kernel`` (:mod:`r50lib._engine_kernel`),
    its accumulators scaled as the NumPy engine's are; ``gain`` (4, 20, D) is overwritten."""
    n_designs = gain.shape[-1]
    nu = len(INPUT_NAMES)
    margin = metrics.SATURATION_RTOL * (problem.upper - problem.lower)  # as saturation_mask
    sq, energy = np.zeros((len(metrics.MSE_COLUMNS), n_designs)), np.zeros(n_designs)
    peak, n_saturated = np.zeros((nu, n_designs)), np.zeros(n_designs)
    first = np.empty(n_designs, dtype=np.int64)
    with np.errstate(over="ignore", invalid="ignore"):
        kernel.simulate(gain, np.ascontiguousarray(problem.Phi),
                        np.ascontiguousarray(problem.Gamma),
                        *(np.ascontiguousarray(a, dtype=float)
                          for a in (problem.xyz, problem.position, problem.velocity)),
                        _VEL, _ANGLES, problem.lower, problem.upper,
                        problem.lower + margin, problem.upper - margin, problem.saturate,
                        metrics.DIVERGENCE_THRESHOLD, sq, energy, peak, n_saturated, first)
    diverged_at = np.where(first >= 0, problem.t0 + first * problem.dt, np.nan)
    return {"sq": sq, "energy": energy * problem.dt, "peak": peak, "n_saturated": n_saturated,
            "diverged_at": diverged_at}


def _load_kernel():
    from . import _engine_kernel
    return _engine_kernel


#: The compiled batch (:mod:`r50lib._engine_kernel`), imported at the first batch that may
#: run in it: ``import r50lib`` does not load numba.
_KERNELS = _numba.Kernels("r50lib's weight sweep", "install numba for the compiled batch of "
                          "loops", _load_kernel)


def _stop_diverged(s, nb, k0, gain, problem, acc) -> None:
    """Mark the designs whose state diverged in this block
    (:func:`r50lib.metrics.divergence_index` of samples k0 + 1 .. k0 + nb) and freeze
    them at zero (their metrics are discarded).

    A block whose values (states, reference and inputs) have a sum of squares of at
    most a quarter of the threshold's square holds no value beyond the threshold, with
    a margin far above the rounding of that sum: that common case is settled by one
    dot product over the contiguous block, the others by ``divergence_index``."""
    block, limit = s[1:nb + 1], metrics.DIVERGENCE_THRESHOLD
    flat = block.reshape(-1)
    if np.dot(flat, flat) <= 0.25 * limit**2:  # False for a NaN
        return
    first = metrics.divergence_index(np.moveaxis(block[:, :_N_AUG], -1, 0))
    bad = first >= 0
    if not bad.any():
        return
    acc["diverged_at"][bad] = problem.t0 + (k0 + 1 + first[bad]) * problem.dt
    gain[..., bad] = 0.0
    s[..., bad] = 0.0


def _accumulate_states(zs, problem, k0, acc) -> None:
    """Add the squared local-frame errors (eqs. 57-58, erratum 8) of states k0.. .

    ``zs`` is (samples, 17, designs); the rotation is :func:`r50lib.frames.to_local`'s,
    with its sines and cosines shared by the velocity and the position.
    """
    m = zs.shape[0]
    trig = frames.sines_cosines(zs[:, _PHI], zs[:, _THETA], zs[:, _PSI])
    for body, ref, cols in ((zs[:, _VEL], problem.velocity, slice(0, 3)),
                            (zs[:, :3], problem.position, slice(3, 6))):
        local = frames.north_east_up(body.transpose(1, 0, 2), trig)
        target = ref[k0:k0 + m].T[:, :, None]
        acc["sq"][cols] += [((c - t) ** 2).sum(axis=0) for c, t in zip(local, target,
                                                                          strict=True)]


def _accumulate_inputs(u, problem, acc) -> None:
    """Add the control energy, peak inputs and saturated steps of one block of inputs
    ``u`` (samples, 4, designs): :func:`r50lib.metrics.energy` summed over the inputs,
    :func:`r50lib.metrics.peak_abs` and :func:`r50lib.metrics.saturation_mask`.

    The peak and the bounds need only the block's largest and smallest value of each
    input: ``max |u|`` is the larger magnitude of the two, and a design has a step on a
    bound in the block exactly when its extremes are on it, so only those designs'
    steps are counted one by one (a diverged design was zeroed before)."""
    acc["energy"] += np.einsum("bid,bid->d", u, u) * problem.dt
    extremes = np.stack([u.max(axis=0), u.min(axis=0)]).transpose(2, 0, 1)  # (designs, 2, 4)
    np.maximum(acc["peak"], metrics.peak_abs(extremes).T, out=acc["peak"])
    on_bound = metrics.saturation_mask(extremes, problem.lower, problem.upper).any(axis=-1)
    hit = np.flatnonzero(on_bound)
    if hit.size:
        steps = np.moveaxis(u[..., hit], -1, 0)
        acc["n_saturated"][hit] += metrics.saturation_mask(steps, problem.lower,
                                                           problem.upper).sum(axis=-1)


# ----------------------------------------------------------------------- designs


def grid_gains(plant, triples: Sequence) -> list:
    """The designs ``(eta, q, r)`` of :func:`r50lib.tracking.design`, solved together.

    With ``Q = q I`` (positive definite, so every mode is detectable) and a plant whose
    position-augmented pair is stabilizable (tested once, as ``design`` does), the
    AREs of all triples whose weights ``design`` accepts are solved in one stack by
    :func:`r50lib.riccati.care_eig`. A solution is kept when it passes the check of
    :func:`r50lib.riccati.care` (else ``care_eig`` returns NaN) and its relative residual
    is at most :data:`ARE_RESIDUAL`, so the gains agree with ``design``'s to about 1e-10
    and ``max_real_pole`` is the largest real part of the checked closed-loop poles;
    ``None`` is returned for the others, which the caller designs one by one (and
    whose error, e.g. the refusal of ``care``, it records: such a design is failed,
    never stable).
    """
    gains = [None] * len(triples)
    batch = np.flatnonzero(designable(triples))
    if not batch.size or uncontrollable_modes(*tracking.position_augmented(plant)).size:
        return gains
    eta, q, r = np.array([triples[i] for i in batch], dtype=float).T
    A = np.stack([tracking.augment(plant, e)[0] for e in eta])
    B = tracking.augment(plant, 1.0)[1]
    n, m = B.shape
    try:
        P, poles, res = riccati.care_eig(A, B, q[:, None, None] * np.eye(n),
                                         r[:, None, None] * np.eye(m))
    except np.linalg.LinAlgError:
        return gains
    K = np.einsum("ji,djk->dik", B, P) / r[:, None, None]
    for j, i in enumerate(batch):
        if res[j] <= ARE_RESIDUAL:
            gains[i] = Gain(eta=eta[j], q=q[j], r=r[j], K=K[j],
                            max_real_pole=float(poles[j].real.max()))
    return gains


def designable(triples: Sequence) -> np.ndarray:
    """For each ``(eta, q, r)``: whether ``tracking.design`` accepts the weights
    ``Q = q I_17`` and ``R = r I_4`` (its checks, :func:`r50lib.tracking.check_weights`:
    e.g. ``r`` outside :data:`r50lib.tracking.WEIGHT_RANGE` is refused).

    ``check_weights`` checks each of the three weights on its own, so a triple is
    accepted when each of its values is (:func:`_accepted`): every distinct value of a
    grid axis is checked once, not every triple.
    """
    return np.array([all(_accepted(axis, float(v)) for axis, v in enumerate(t))
                     for t in triples], dtype=bool)


@functools.lru_cache(maxsize=4096)
def _accepted(axis: int, value: float) -> bool:
    """Whether :func:`r50lib.tracking.check_weights` accepts ``value`` as its weight
    ``axis`` (0: eta, 1: the scale of Q, 2: that of R) beside weights it always accepts
    (``1``). Kept once found: a forked worker inherits what its parent checked."""
    weights = [1.0, 1.0, 1.0]
    weights[axis] = value
    try:
        tracking.check_weights(*weights)
    except ValueError:
        return False
    return True


def distinct(items: list) -> tuple[list, np.ndarray]:
    """The distinct loops among ``items`` and, for each item, the index of its loop.

    An LQR gain depends on ``Q = q I`` and ``R = r I`` only through ``q / r``: if P
    solves eq. (32) for ``(q/r) I`` and ``I`` then ``r P`` solves it for ``q I`` and
    ``r I``, and ``K = R^-1 B' P`` (eq. 33) is the same. Grid points with the same eta
    and q / r (to 1e-9) fly the same loop, which is simulated once: a 10 x 10 x 10
    log-spaced grid has 10 x 19 distinct loops. Explicit designs (:class:`Gain`) and
    grid points whose weights ``design`` refuses are all kept.
    """
    index: dict = {}
    inverse = np.empty(len(items), dtype=int)
    triples = [i for i, item in enumerate(items) if not isinstance(item, Gain)]
    accepted = dict(zip(triples, designable([items[i] for i in triples]), strict=True))
    for i, item in enumerate(items):
        if not accepted.get(i, False):
            key = ("own", i)
        else:
            eta, q, r = item
            key = (eta, round(float(np.log(q / r)), 9))
        inverse[i] = index.setdefault(key, len(index))
    first = np.unique(inverse, return_index=True)[1]
    return [items[i] for i in first], inverse


# ------------------------------------------------------------------------- chunks


def run_chunk(problem: Problem, items: Sequence) -> pd.DataFrame:
    """Design (if needed), simulate and tabulate one chunk of designs.

    ``items`` are ``(eta, q, r)`` triples, designed here (:func:`grid_gains`, or
    :func:`r50lib.tracking.design` one by one where the batch is not accepted), or
    :class:`Gain` objects. A failing Riccati design is recorded in its row, never
    raised. BLAS runs single-threaded: for 17 x 17 matrices its threads cost more
    than they give (a single Riccati solve took ~16 ms with two OpenBLAS threads,
    ~3 ms with one), and parallelism comes from running chunks side by side.

    Returns
    -------
    pandas.DataFrame
        The rows of ``items`` in their order, columns :data:`COLUMNS`.
    """
    with _blas().limit(limits=1, user_api="blas"):
        return _tabulate(problem, items)


def prepare(compiled: bool | None = None) -> None:
    """Load once in this process what every chunk needs, so that workers forked after it
    inherit it: the compiled batch for ``compiled`` (:func:`simulate_batch`; a ValueError
    for a ``compiled`` not True, False or None, or True without the kernel) and the BLAS
    libraries of :func:`run_chunk`."""
    _KERNELS.module(compiled)
    _blas()


@functools.cache
def _blas() -> ThreadpoolController:
    """The BLAS libraries, found once: ``threadpool_limits`` looks them up again at every
    call (milliseconds per chunk, once scipy and numba are loaded)."""
    return ThreadpoolController()


def _tabulate(problem: Problem, items: Sequence) -> pd.DataFrame:
    """The rows of one chunk (see :func:`run_chunk`), in the order of ``items``."""
    import control  # at first use: python-control takes seconds to import
    n = len(items)
    table = {c: np.full(n, np.nan) for c in FLOAT_COLUMNS}
    errors = [""] * n
    gains = np.zeros((n, len(INPUT_NAMES), _N_AUG))
    max_real = np.full(n, np.nan)
    designed = np.zeros(n, dtype=bool)
    nx, nu = problem.B.shape
    plant = control.ss(problem.A, problem.B, np.eye(nx), np.zeros((nx, nu)))
    solved = grid_gains(plant, [item for item in items if not isinstance(item, Gain)])
    for i, item in enumerate(items):
        if not isinstance(item, Gain):
            triple, item = item, solved.pop(0)
            if item is None:
                try:
                    item = Gain.of(tracking.design(plant, *triple))
                except (ValueError, np.linalg.LinAlgError) as exc:
                    table["eta"][i], table["q"][i], table["r"][i] = triple
                    errors[i] = f"design failed: {exc}"
                    continue
        table["eta"][i], table["q"][i], table["r"][i] = item.eta, item.q, item.r
        gains[i] = item.K
        max_real[i] = item.max_real_pole
        designed[i] = True

    eta = table["eta"][designed]
    K = gains[designed]
    Kz = K.copy()
    Kz[:, :, :3] *= -eta[:, None, None]  # K M
    G = eta[:, None, None] * K[:, :, :3]  # eta K_e
    rho = metrics.spectral_radius(problem.Phi - problem.Gamma @ Kz)
    acc = simulate_batch(problem, Kz, G)

    n_steps = problem.xyz.shape[0] - 1
    diverged = ~np.isnan(acc["diverged_at"])
    good = ~diverged
    measured = {
        **dict(zip(metrics.MSE_COLUMNS, acc["sq"] / (n_steps + 1), strict=True)),
        "energy": acc["energy"],
        **dict(zip(metrics.PEAK_COLUMNS, np.rad2deg(acc["peak"]), strict=True)),
        "saturated_fraction": acc["n_saturated"] / n_steps,
    }
    rows = np.flatnonzero(designed)
    for name, values in measured.items():
        table[name][rows[good]] = values[good]
    stable = np.zeros(n, dtype=bool)
    stable[rows] = metrics.loop_stable(diverged, rho, max_real[rows])
    for j, i in enumerate(rows):
        why = []
        if max_real[i] >= 0:
            why.append(f"continuous closed loop unstable (max Re pole {max_real[i]:.4g} 1/s)")
        if rho[j] >= 1:
            why.append(f"sampled-data loop unstable at dt = {problem.dt:g} s "
                       f"(spectral radius {rho[j]:.6g})")
        if diverged[j]:
            why.append(f"diverged: a state exceeded {metrics.DIVERGENCE_THRESHOLD:g} at "
                       f"t = {acc['diverged_at'][j]:.2f} s; integration stopped")
        errors[i] = "; ".join(why)
    frame = pd.DataFrame(table, columns=list(COLUMNS[:-2]))
    frame["stable"] = stable
    frame["error"] = pd.Series(errors, dtype=str)
    return frame
