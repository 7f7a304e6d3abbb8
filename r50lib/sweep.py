"""Weight sweeps: the eta / Q / R trade-off of the paper's Section 5, all at once.

The paper compares two weightings (Cases 1 and 3: ``eta = 0.01, Q = 0.01 I_17,
R = 0.01 I_4`` against ``eta = 5, Q = I_17, R = I_4``; Table 2) and concludes that
"weight assignments play a significant role" but are chosen "on an ad-hoc and
case-by-case basis" (Section 5). :func:`run` evaluates a whole grid of weights
``(eta, q, r)`` -- the design ``Q = q I_17``, ``R = r I_4`` of eq. (44), the gain of
eq. (33) -- on one reference trajectory and returns one table row per design: the
Table 2 mean square errors in the local horizon frame (eqs. 57-58), the control
energy, the peak inputs against the limits of eqs. (45)-(48), and stability.

How it is computed
------------------
Every design of a sweep shares the plant and the sample period, so the plant
``z = [position, x]`` (eqs. 38-39) is discretized once, ``z_{k+1} = Phi z_k +
Gamma u_k``. With ``x_aug = M z + c``, ``M = blockdiag(-eta I_3, I_14)``,
``c = [eta r_k, 0]`` (the error state of eq. 37 for a moving reference point), the
control ``u_k = -K x_aug`` is ``u_k = -K M z_k - eta K_e r_k`` where ``K_e`` are the
first three columns of K. The designs are integrated **together**: the states of
D designs are the columns of a ``(17, D)`` array and each step is two products (the
D feedback laws, then the shared plant for all D at once), while the metrics are
accumulated block by block, so memory is O(designs x states) and no trajectory is
kept. The per-step semantics are those of :func:`r50lib.simulation.simulate`, so
each row equals a single simulation. The gain depends on q and r only through q / r
(scaling eq. 32 by r), so grid points with the same eta and q / r share one
simulated loop, and the AREs (eq. 32) of a chunk's grid points are solved together
(:func:`r50lib.riccati.care_eig`), each checked by its residual.

Designs are grouped in chunks that are independent of each other: a chunk can run
in another process or on a cluster (``executor``), and a finished chunk can be
written to disk at once (``out``), which makes a long sweep resumable.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from . import frames, metrics, riccati, tracking
from ._validation import as_choice, as_finite_array, as_finite_float, as_weight
from .discretize import zoh
from .limits import to_bounds, to_radians
from .model import INPUT_NAMES, STATE_NAMES, uncontrollable_modes
from .simulation import BOUNDS, DIVERGENCE_THRESHOLD
from .trajectories import Reference

__all__ = [
    "grid",
    "COLUMNS",
    "MSE_COLUMNS",
    "DEFAULT_CHUNK_SIZE",
    "run",
    "pareto_front",
    "column_sum",
    "bryson",
]

#: Mean-square-error columns, Table 2 order: V_N, V_E, V_A (ft/s)^2 then N, E, A ft^2.
MSE_COLUMNS = ("mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a")
#: Columns of the table :func:`run` returns, in order.
COLUMNS = (
    ("eta", "q", "r") + MSE_COLUMNS
    + ("energy", "max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg",
       "saturated_fraction", "stable", "error")
)
#: Distinct loops per chunk unless told otherwise: large enough that the per-step
#: Python overhead is shared by many designs, small enough for a few chunks per worker.
DEFAULT_CHUNK_SIZE = 100

#: Chunks submitted to an executor at a time: each carries the reference, so a sweep of
#: many chunks on a cluster should not send them all at once.
_MAX_IN_FLIGHT = 256
#: Time steps integrated between two metric updates (memory: block x designs x 24).
_BLOCK = 128
#: Largest relative ARE residual (:func:`r50lib.riccati.residual`) at which a batched
#: solution is kept; a design above it is solved again by ``tracking.design``.
_ARE_RESIDUAL = 1e-11
#: Version of the on-disk layout written with ``out``.
_STORE_VERSION = 1

_N_AUG = 3 + len(STATE_NAMES)
# Positions of the needed quantities in z = [x_pos, y_pos, z_pos, x] (eqs. 38-39).
_VEL = np.array([3 + i for i in tracking.VELOCITY_INDEX])
_PHI, _THETA, _PSI = (3 + STATE_NAMES.index(s) for s in ("phi", "theta", "psi"))
_FLOAT_COLUMNS = tuple(c for c in COLUMNS if c not in ("stable", "error"))


@dataclass(frozen=True)
class _Problem:
    """What every chunk of one sweep shares: the plant matrices, their discretization
    and the resampled reference (plain arrays: a chunk may be pickled to another
    process, and control.StateSpace objects do not pickle)."""

    A: np.ndarray
    B: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    t0: float
    dt: float
    xyz: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    saturate: bool


# --------------------------------------------------------------------------- engine


def _simulate_batch(problem: _Problem, Kz: np.ndarray, G: np.ndarray) -> dict:
    """Integrate D closed loops together and return their accumulated metrics.

    ``u_k = -Kz z_k - G r_k`` with ``Kz = K M`` (D, 4, 17) and ``G = eta K_e``
    (D, 4, 3), clamped to the bounds when ``problem.saturate``;
    ``z_{k+1} = Phi z_k + Gamma u_k`` from ``z_0 = 0`` for k = 0..N-1; the state
    metrics over k = 0..N. These are the semantics of
    :func:`r50lib.simulation.simulate`.

    The designs are the last (contiguous) axis. Each sample is one column
    ``s_k = [z_k; r_k; u_k]`` (24 rows) per design, so a step is two products:
    ``u_k = -[Kz, G] [z_k; r_k]`` for every design, then ``z_{k+1} = [Phi, 0, Gamma] s_k``
    for all designs at once.
    """
    n_designs = Kz.shape[0]
    n_steps = problem.xyz.shape[0] - 1
    nz, nr = _N_AUG, problem.xyz.shape[1]
    nu = len(INPUT_NAMES)
    u_rows = slice(nz + nr, nz + nr + nu)
    gain = np.ascontiguousarray(-np.concatenate([Kz, G], axis=2).transpose(1, 2, 0))
    step = np.zeros((nz, nz + nr + nu))
    step[:, :nz], step[:, u_rows] = problem.phi, problem.gamma
    lower, upper = problem.lower[:, None], problem.upper[:, None]
    s = np.zeros((_BLOCK + 1, nz + nr + nu, n_designs))
    # the views a step reads and writes, made once: [z; r] and u of sample b, z of b + 1
    fed = [(s[b, :nz + nr], s[b, u_rows], s[b], s[b + 1, :nz]) for b in range(_BLOCK)]
    acc = {
        "sq": np.zeros((len(MSE_COLUMNS), n_designs)),
        "energy": np.zeros(n_designs),
        "peak": np.zeros((nu, n_designs)),
        "n_saturated": np.zeros(n_designs),
        "diverged_at": np.full(n_designs, np.nan),
    }
    with np.errstate(over="ignore", invalid="ignore"):
        for k0 in range(0, n_steps, _BLOCK):
            nb = min(_BLOCK, n_steps - k0)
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


def _stop_diverged(s, nb, k0, gain, problem, acc) -> None:
    """Mark the designs whose state left ``DIVERGENCE_THRESHOLD`` in this block and
    freeze them at zero (their metrics are discarded)."""
    states = s[1:nb + 1, :_N_AUG]
    low, high = states.min(axis=(0, 1)), states.max(axis=(0, 1))  # NaN propagates: bad
    bad = ~((high <= DIVERGENCE_THRESHOLD) & (low >= -DIVERGENCE_THRESHOLD))
    if not bad.any():
        return
    inside = np.abs(states[..., bad]).max(axis=1) <= DIVERGENCE_THRESHOLD
    first = np.argmin(inside, axis=0)
    acc["diverged_at"][bad] = problem.t0 + (k0 + 1 + first) * problem.dt
    gain[..., bad] = 0.0
    s[..., bad] = 0.0


def _accumulate_states(zs, problem, k0, acc) -> None:
    """Add the squared local-frame errors (eqs. 57-58, erratum 8) of states k0.. .

    ``zs`` is (samples, 17, designs); the rotation is :func:`r50lib.frames.to_local`'s,
    with its sines and cosines shared by the velocity and the position.
    """
    m = zs.shape[0]
    trig = frames._sines_cosines(zs[:, _PHI], zs[:, _THETA], zs[:, _PSI])
    for body, ref, cols in ((zs[:, _VEL], problem.velocity, slice(0, 3)),
                            (zs[:, :3], problem.position, slice(3, 6))):
        local = frames._north_east_up(body.transpose(1, 0, 2), trig)
        target = ref[k0:k0 + m].T[:, :, None]
        acc["sq"][cols] += [((c - t) ** 2).sum(axis=0) for c, t in zip(local, target,
                                                                          strict=True)]


def _accumulate_inputs(u, problem, acc) -> None:
    """Add the control energy, peak inputs and saturated steps of one block of inputs
    ``u`` (samples, 4, designs): :func:`r50lib.metrics.control_energy`,
    ``peak_input_deg`` and ``saturated_fraction``."""
    acc["energy"] += np.einsum("bid,bid->d", u, u) * problem.dt
    np.maximum(acc["peak"], np.abs(u).max(axis=0), out=acc["peak"])
    margin = metrics.SATURATION_RTOL * (problem.upper - problem.lower)
    hit = ((u <= (problem.lower + margin)[:, None])
           | (u >= (problem.upper - margin)[:, None])).any(axis=1)
    acc["n_saturated"] += hit.sum(axis=0)


@dataclass(frozen=True)
class _Gain:
    """What the sweep needs of an explicit design, in picklable form."""

    eta: float
    q: float
    r: float
    K: np.ndarray
    max_real_pole: float

    @classmethod
    def of(cls, design: tracking.TrackingDesign) -> _Gain:
        return cls(eta=design.eta, q=_identity_scale(design.Q), r=_identity_scale(design.R),
                   K=design.K, max_real_pole=float(design.closed_loop_poles.real.max()))


def _identity_scale(matrix: np.ndarray) -> float:
    """``s`` when ``matrix == s I``, NaN otherwise (the q, r columns of a design)."""
    s = float(matrix[0, 0])
    return s if np.array_equal(matrix, s * np.eye(matrix.shape[0])) else float("nan")


def _grid_gains(plant, triples: Sequence) -> list:
    """The designs ``(eta, q, r)`` of :func:`r50lib.tracking.design`, solved together.

    With ``Q = q I`` (positive definite, so every mode is detectable) and a plant whose
    position-augmented pair is stabilizable (tested once, as ``design`` does), the
    AREs of all triples whose weights ``design`` accepts are solved in one stack by
    :func:`r50lib.riccati.care_eig`. A solution is kept when its relative residual is
    at most :data:`_ARE_RESIDUAL`, so the gains agree with ``design``'s to about 1e-10;
    ``None`` is returned for the others, which the caller designs one by one (and
    whose error it records).
    """
    gains = [None] * len(triples)
    batch = np.flatnonzero(_designable(triples))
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
        if res[j] <= _ARE_RESIDUAL:
            gains[i] = _Gain(eta=eta[j], q=q[j], r=r[j], K=K[j],
                             max_real_pole=float(poles[j].real.max()))
    return gains


def _designable(triples: Sequence) -> np.ndarray:
    """For each ``(eta, q, r)``: whether ``tracking.design`` accepts the weights
    ``Q = q I_17`` and ``R = r I_4`` (its checks, :func:`r50lib._validation.as_weight`,
    whose tolerances are absolute: ``R = r I`` with ``r <= 4e-12`` is refused)."""
    accepted: dict = {}

    def accepts(value, n, name, definite) -> bool:
        if (value, name) not in accepted:
            try:
                as_weight(value, n, name, definite=definite)
                accepted[value, name] = True
            except ValueError:
                accepted[value, name] = False
        return accepted[value, name]

    return np.array([accepts(q, _N_AUG, "Q", False) and accepts(r, len(INPUT_NAMES), "R", True)
                     for _, q, r in triples], dtype=bool)


def _run_chunk(problem: _Problem, items: Sequence) -> pd.DataFrame:
    """Design (if needed), simulate and tabulate one chunk of designs.

    ``items`` are ``(eta, q, r)`` triples, designed here (:func:`_grid_gains`, or
    :func:`r50lib.tracking.design` one by one where the batch is not accepted), or
    :class:`_Gain` objects. A failing Riccati design is recorded in its row, never
    raised. BLAS runs single-threaded: for 17 x 17 matrices its threads cost more
    than they give (a single Riccati solve took ~16 ms with two OpenBLAS threads,
    ~3 ms with one), and parallelism comes from running chunks side by side.
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _tabulate(problem, items)


def _tabulate(problem: _Problem, items: Sequence) -> pd.DataFrame:
    """The rows of one chunk (see :func:`_run_chunk`), in the order of ``items``."""
    n = len(items)
    table = {c: np.full(n, np.nan) for c in _FLOAT_COLUMNS}
    errors = [""] * n
    gains = np.zeros((n, len(INPUT_NAMES), _N_AUG))
    max_real = np.full(n, np.nan)
    designed = np.zeros(n, dtype=bool)
    nx, nu = problem.B.shape
    plant = control.ss(problem.A, problem.B, np.eye(nx), np.zeros((nx, nu)))
    solved = _grid_gains(plant, [item for item in items if not isinstance(item, _Gain)])
    for i, item in enumerate(items):
        if not isinstance(item, _Gain):
            triple, item = item, solved.pop(0)
            if item is None:
                try:
                    item = _Gain.of(tracking.design(plant, *triple))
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
    rho = np.abs(np.linalg.eigvals(problem.phi - problem.gamma @ Kz)).max(axis=1)
    acc = _simulate_batch(problem, Kz, G)

    n_steps = problem.xyz.shape[0] - 1
    diverged = ~np.isnan(acc["diverged_at"])
    good = ~diverged
    metrics = {
        **dict(zip(MSE_COLUMNS, acc["sq"] / (n_steps + 1), strict=True)),
        "energy": acc["energy"],
        **{f"max_abs_{name[len('delta_'):]}_deg": col
           for name, col in zip(INPUT_NAMES, np.rad2deg(acc["peak"]), strict=True)},
        "saturated_fraction": acc["n_saturated"] / n_steps,
    }
    rows = np.flatnonzero(designed)
    for name, values in metrics.items():
        table[name][rows[good]] = values[good]
    stable = np.zeros(n, dtype=bool)
    stable[rows] = (max_real[rows] < 0) & (rho < 1) & good
    for j, i in enumerate(rows):
        why = []
        if max_real[i] >= 0:
            why.append(f"continuous closed loop unstable (max Re pole {max_real[i]:.4g} 1/s)")
        if rho[j] >= 1:
            why.append(f"sampled-data loop unstable at dt = {problem.dt:g} s "
                       f"(spectral radius {rho[j]:.6g})")
        if diverged[j]:
            why.append(f"diverged: a state exceeded {DIVERGENCE_THRESHOLD:g} at "
                       f"t = {acc['diverged_at'][j]:.2f} s; integration stopped")
        errors[i] = "; ".join(why)
    frame = pd.DataFrame(table, columns=list(COLUMNS[:-2]))
    frame["stable"] = stable
    frame["error"] = pd.Series(errors, dtype=str)
    return frame


# ----------------------------------------------------------------------- arguments


def _positive_values(value, name: str) -> np.ndarray:
    """A scalar or 1-D sequence of finite values > 0 (the grid axes)."""
    if value is None:
        raise ValueError(f"{name} is required when designs is not given: a value > 0 "
                         f"or a non-empty 1-D sequence of them")
    arr = np.atleast_1d(as_finite_array(value, name))
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence of scale factors > 0 "
                         f"(for full matrices pass explicit designs), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {arr[arr <= 0].tolist()}")
    return arr


def grid(eta, Q, R) -> list[tuple[float, float, float]]:
    """Every combination ``(eta, q, r)`` of the grid axes, in the row order of :func:`run`.

    Parameters
    ----------
    eta, Q, R : float or 1-D sequence of float
        Finite values > 0: the tracking weight of eq. (37) and the scale factors of
        ``Q = q I_17`` and ``R = r I_4``.

    Raises
    ------
    ValueError
        Naming the axis that is empty, not 1-D, not finite or not > 0.
    """
    axes = [_positive_values(v, n) for v, n in ((eta, "eta"), (Q, "Q"), (R, "R"))]
    return [tuple(float(v) for v in t) for t in itertools.product(*axes)]


def _items(plant, eta, Q, R, designs) -> list:
    """The designs of the sweep, as (eta, q, r) triples or :class:`_Gain` objects."""
    if designs is None:
        return grid(eta, Q, R)
    if any(v is not None for v in (eta, Q, R)):
        raise ValueError("designs: give either the grid (eta, Q, R) or designs, not both")
    if isinstance(designs, tracking.TrackingDesign) or not isinstance(designs, Sequence):
        raise ValueError("designs must be a sequence of r50lib.tracking.TrackingDesign")
    if len(designs) == 0:
        raise ValueError("designs must not be empty")
    A, B = np.asarray(plant.A, float), np.asarray(plant.B, float)
    for i, d in enumerate(designs):
        if not isinstance(d, tracking.TrackingDesign):
            raise ValueError(f"designs[{i}] must be a r50lib.tracking.TrackingDesign, "
                             f"got {type(d).__name__}")
        if not (np.array_equal(np.asarray(d.plant.A, float), A)
                and np.array_equal(np.asarray(d.plant.B, float), B)):
            raise ValueError(f"designs[{i}] was designed for another plant than plant "
                             f"(its A or B matrix differs)")
    return [_Gain.of(d) for d in designs]


def _distinct(items: list) -> tuple[list, np.ndarray]:
    """The distinct loops among ``items`` and, for each item, the index of its loop.

    An LQR gain depends on ``Q = q I`` and ``R = r I`` only through ``q / r``: if P
    solves eq. (32) for ``(q/r) I`` and ``I`` then ``r P`` solves it for ``q I`` and
    ``r I``, and ``K = R^-1 B' P`` (eq. 33) is the same. Grid points with the same eta
    and q / r (to 1e-9) fly the same loop, which is simulated once: a 10 x 10 x 10
    log-spaced grid has 10 x 19 distinct loops. Explicit designs are all kept.
    """
    index: dict = {}
    inverse = np.empty(len(items), dtype=int)
    triples = [i for i, item in enumerate(items) if not isinstance(item, _Gain)]
    designable = dict(zip(triples, _designable([items[i] for i in triples]), strict=True))
    for i, item in enumerate(items):
        if not designable.get(i, False):
            key = ("own", i)
        else:
            eta, q, r = item
            key = (eta, round(float(np.log(q / r)), 9))
        inverse[i] = index.setdefault(key, len(index))
    first = np.unique(inverse, return_index=True)[1]
    return [items[i] for i in first], inverse


def _chunk_size(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {value!r}")
    return int(value)


def _fingerprint(problem: _Problem, items: list, chunk_size: int) -> str:
    """A hash of everything that decides the rows: plant, reference, dt, bounds, grid."""
    h = hashlib.sha256()
    h.update(json.dumps({"version": _STORE_VERSION, "t0": problem.t0, "dt": problem.dt,
                         "saturate": problem.saturate, "chunk_size": chunk_size,
                         "n": len(items)}).encode())
    arrays = [problem.A, problem.B, problem.xyz, problem.position,
              problem.velocity, problem.lower, problem.upper]
    for item in items:
        if isinstance(item, _Gain):
            arrays += [np.array([item.eta, item.q, item.r, item.max_real_pole]), item.K]
        else:
            arrays.append(np.array(item))
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- store


class _NoStore:
    """Stands in for :class:`_Store` when ``out`` is None."""

    def done(self) -> set[int]:
        return set()

    def open(self) -> None:
        pass

    def write(self, index: int, frame: pd.DataFrame) -> None:
        pass

    def finish(self, frame: pd.DataFrame) -> None:
        pass


class _Store:
    """Chunk files beside ``out``: ``<out>.parts/manifest.json`` and one file a chunk.

    Every file is written to a temporary name and renamed into place, so a chunk
    file exists only once complete. The manifest holds the sweep's fingerprint;
    ``out`` and its parts directory are only ever replaced when they carry the
    same fingerprint.
    """

    def __init__(self, out, fingerprint: str, n_chunks: int):
        self.out = Path(out)
        self.format = self.out.suffix.lower().lstrip(".")
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.fingerprint = fingerprint
        self.n_chunks = n_chunks

    def _chunk_path(self, index: int) -> Path:
        return self.parts / f"chunk-{index:06d}-of-{self.n_chunks:06d}.{self.format}"

    def _manifest(self):
        path = self.parts / "manifest.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def done(self) -> set[int]:
        """Indices of finished chunks; raise ValueError if ``out`` is not ours."""
        if self.out.exists() and not self.out.is_file():
            raise ValueError(f"out must be a file path, {self.out} is a directory")
        manifest = self._manifest()
        if manifest is None:
            if self.out.exists():
                raise ValueError(f"out: {self.out} exists and is not a sweep written by "
                                 f"r50lib.sweep.run; remove it or choose another path")
            if self.parts.exists():
                raise ValueError(f"out: {self.parts} exists but holds no sweep manifest; "
                                 f"remove it or choose another path")
            return set()
        if manifest.get("fingerprint") != self.fingerprint:
            raise ValueError(f"out: {self.out} belongs to a different sweep (plant, reference, "
                             f"weights, dt, bounds or chunk_size differ); remove it and "
                             f"{self.parts} or choose another path")
        return {i for i in range(self.n_chunks) if self._chunk_path(i).is_file()}

    def open(self) -> None:
        self.parts.mkdir(exist_ok=True)
        if self._manifest() is None:
            manifest = {"fingerprint": self.fingerprint, "n_chunks": self.n_chunks,
                        "format": self.format, "version": _STORE_VERSION}
            _atomic(self.parts / "manifest.json",
                    lambda p: p.write_text(json.dumps(manifest, indent=1)))

    def write(self, index: int, frame: pd.DataFrame) -> None:
        _atomic(self._chunk_path(index),
                lambda p: _write_frame(frame, p, self.format, index=False))

    def read(self, index: int) -> pd.DataFrame:
        return _read_frame(self._chunk_path(index), self.format)

    def finish(self, frame: pd.DataFrame) -> None:
        _atomic(self.out, lambda p: _write_frame(frame, p, self.format, index=True))


def _atomic(path: Path, write) -> None:
    """Write ``path`` through a temporary file in the same directory and rename it."""
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def _write_frame(frame: pd.DataFrame, path: Path, fmt: str, *, index: bool) -> None:
    if fmt == "parquet":
        frame.to_parquet(path, index=index)
    else:
        frame.to_csv(path, index=index)


def _read_frame(path: Path, fmt: str) -> pd.DataFrame:
    if fmt == "parquet":
        frame = pd.read_parquet(path)
    else:
        frame = pd.read_csv(path, keep_default_na=False, dtype={"error": str},
                            na_values={c: ["", "nan", "NaN"] for c in _FLOAT_COLUMNS})
    return frame.astype({c: float for c in _FLOAT_COLUMNS} | {"stable": bool})


# ------------------------------------------------------------------------- public


def run(plant, reference, eta=None, Q=None, R=None, dt=0.01, bounds=None, executor=None,
        out=None, progress=True, chunk_size=DEFAULT_CHUNK_SIZE, *, designs=None,
        limits=None) -> pd.DataFrame:
    """Evaluate a grid of tracking designs on one reference, one row per design.

    Every combination of ``eta``, ``q`` and ``r`` gives the design of eqs. (40)-(44)
    with ``Q = q I_17`` and ``R = r I_4`` (:func:`r50lib.tracking.design`), flown
    along ``reference`` from rest with the control of eq. (33) (or, with
    ``bounds="saturate"``, that control clamped to the limits as in eq. 56). The
    designs of a chunk are integrated together (see the module docstring); every
    row equals ``simulation.simulate(design, reference, dt, bounds, limits)`` (to
    about 1e-9 relative: the grid's AREs are solved by a different method than
    ``design``'s). One exception: a clamped loop whose linear sampled loop is
    unstable (``error`` says so) is held bounded by the clamp but chaotic, so its
    metrics depend on rounding and agree with a single run only roughly.

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model, :func:`r50lib.model.r50`.
    reference : r50lib.trajectories.Reference
        The trajectory to track, resampled onto steps of ``dt``.
    eta, Q, R : float or 1-D sequence of floats, each > 0
        Grid axes: the tracking weight of eq. (37) and the scale factors q, r of
        ``Q = q I_17`` and ``R = r I_4``. Rows follow ``itertools.product(eta, Q, R)``.
        Leave all three None when giving ``designs``.
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``.
    bounds : {None, "saturate"}
        None: the unbounded input; "saturate": clamped to ``limits``.
    executor : concurrent.futures.Executor, optional
        Runs the chunks, e.g. a ``ProcessPoolExecutor`` or the executor of a
        ``dask.distributed.Client`` (``client.get_executor()``). None: in this process.
    out : str or path-like, optional
        ``*.parquet`` or ``*.csv`` file for the table. Finished chunks are written to
        ``<out>.parts/`` as they complete; running again with the same ``out`` and
        arguments computes only the missing chunks (an interruption loses at most
        the chunks in flight: one without an executor). An existing ``out`` that is
        not this sweep is never overwritten.
    progress : bool
        Show a progress bar over chunks.
    chunk_size : int
        Distinct loops per chunk (>= 1): the unit of batching, of parallelism and of
        resume. Grid points with equal eta and q / r share one loop (the LQR gain
        depends on the ratio only), so a chunk may fill several rows.
    designs : sequence of r50lib.tracking.TrackingDesign, optional
        Explicit designs (e.g. Bryson weights, :func:`bryson`) instead of the grid;
        all must be for ``plant``. Their ``q``/``r`` columns are the scale of Q, R when
        these are multiples of the identity, NaN otherwise.
    limits : None, mapping or sequence
        Input limits in degrees as accepted by :func:`r50lib.limits.to_bounds`
        (default: eqs. 45-48). Used to clamp (``bounds="saturate"``) and, in every
        case, to count ``saturated_fraction``.

    Returns
    -------
    pandas.DataFrame
        Index ``design`` (0..n-1) and the :data:`COLUMNS`: ``eta, q, r``; the mean
        square errors of Table 2 in the local frame over samples k = 0..N
        (``mse_vx, mse_vy, mse_vz`` in (ft/s)^2 for V_N, V_E, V_A; ``mse_n, mse_e,
        mse_a`` in ft^2); ``energy`` = sum_k u_k' u_k dt (rad^2 s) of the applied input;
        ``max_abs_*_deg`` the peak applied inputs; ``saturated_fraction`` the share of
        steps at which the commanded input left the limits; ``stable`` (continuous and
        sampled-data closed loops stable and no divergence); ``error`` saying why a
        design failed or is unstable ("" otherwise). Failed or diverged designs have
        NaN metrics.

    Raises
    ------
    ValueError
        For any invalid argument, before any work is done or any file written;
        also when ``out`` exists and is not this sweep.

    Notes
    -----
    Chunks are independent, so any ``concurrent.futures.Executor`` runs them: processes
    on this machine, or a dask cluster (``pip install 'r50lib[dask]'``)::

        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=2) as pool:
            table = sweep.run(plant, reference, eta, Q, R, executor=pool,
                              out="sweep.parquet")

        from dask.distributed import Client
        with Client("tcp://scheduler:8786") as client:
            table = sweep.run(plant, reference, eta, Q, R,
                              executor=client.get_executor(), out="sweep.parquet")

    The command line does the same: ``python -m r50lib sweep --out sweep.parquet
    --workers 2`` or ``--scheduler tcp://scheduler:8786``.

    Examples
    --------
    The paper's Case 1 and Case 3 weights and their mixtures on the rectangle; with
    q / r = 100 the sampled loop (dt = 0.01 s) is unstable:

    >>> from r50lib import model, sweep, trajectories
    >>> table = sweep.run(model.r50(), trajectories.paper_trajectory("rectangle"),
    ...                   eta=[0.01, 5], Q=[0.01, 1], R=[0.01, 1], progress=False)
    >>> len(table), int(table["stable"].sum())
    (8, 6)
    >>> table.loc[2, "error"].split(";")[0]
    'sampled-data loop unstable at dt = 0.01 s (spectral radius 5.05554)'
    """
    A_p, B_p = tracking.position_augmented(plant)
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a r50lib.trajectories.Reference, "
                         f"got {type(reference).__name__}")
    items = _items(plant, eta, Q, R, designs)
    dt = as_finite_float(dt, "dt", positive=True)
    as_choice(bounds, "bounds", BOUNDS)
    lower, upper = to_bounds(limits)
    chunk_size = _chunk_size(chunk_size)
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError(f"executor must be a concurrent.futures.Executor or None, "
                         f"got {type(executor).__name__}")
    if not isinstance(progress, bool):
        raise ValueError(f"progress must be True or False, got {progress!r}")
    if out is not None:
        suffix = Path(out).suffix.lower()
        if suffix not in (".parquet", ".csv"):
            raise ValueError(f"out must end in .parquet or .csv, got {str(out)!r}")
        if not Path(out).parent.is_dir():
            raise ValueError(f"out: directory {Path(out).parent} does not exist")
    ref = reference.resample(dt)
    phi, gamma = zoh(A_p, B_p, dt)
    problem = _Problem(A=np.asarray(plant.A, float), B=np.asarray(plant.B, float),
                       phi=phi, gamma=gamma, t0=float(ref.t[0]), dt=dt, xyz=ref.xyz,
                       position=ref.position, velocity=ref.velocity,
                       lower=lower, upper=upper, saturate=bounds == "saturate")
    loops, inverse = _distinct(items)
    chunks = [loops[i:i + chunk_size] for i in range(0, len(loops), chunk_size)]
    store = (_NoStore() if out is None
             else _Store(out, _fingerprint(problem, items, chunk_size), len(chunks)))
    done = store.done()

    store.open()
    results = {i: store.read(i) for i in sorted(done)}
    pending = [i for i in range(len(chunks)) if i not in done]
    with tqdm(total=len(chunks), initial=len(done), disable=not progress, desc="sweep",
              unit="chunk") as bar:
        if executor is None:
            for i in pending:
                results[i] = _run_chunk(problem, chunks[i])
                store.write(i, results[i])
                bar.update()
        else:
            queue = iter(pending)
            futures = {}
            try:
                for i in itertools.islice(queue, _MAX_IN_FLIGHT):
                    futures[executor.submit(_run_chunk, problem, chunks[i])] = i
                while futures:
                    finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in finished:
                        i = futures.pop(future)
                        results[i] = future.result()
                        store.write(i, results[i])
                        bar.update()
                    for i in itertools.islice(queue, len(finished)):
                        futures[executor.submit(_run_chunk, problem, chunks[i])] = i
            finally:
                for future in futures:
                    future.cancel()
    table = pd.concat([results[i] for i in range(len(chunks))], ignore_index=True)
    table = table.iloc[inverse].reset_index(drop=True)
    table[["eta", "q", "r"]] = [(g.eta, g.q, g.r) if isinstance(g, _Gain) else g
                                for g in items]
    table.index.name = "design"
    store.finish(table)
    return table


def column_sum(df: pd.DataFrame, columns, name: str = "columns") -> np.ndarray:
    """The sum of one or more columns of ``df`` as a float array (a cost to minimize).

    Parameters
    ----------
    df : pandas.DataFrame
    columns : str or sequence of str
    name : str
        Argument name for the error message.
    """
    cols = [columns] if isinstance(columns, str) else list(columns)
    if not cols or any(c not in df.columns for c in cols):
        raise ValueError(f"{name} must name one or more columns of df, got {columns!r}")
    return df[cols].to_numpy(dtype=float).sum(axis=1)


def pareto_front(df: pd.DataFrame, x="energy", y=("mse_n", "mse_e", "mse_a")) -> pd.DataFrame:
    """The designs that no other design beats on both ``x`` and ``y`` (both minimized).

    The paper's trade-off "between tracking performance and control expenditure"
    (Section 4): by default control energy against the position MSE ``N + E + A``
    of Table 2.

    Parameters
    ----------
    df : pandas.DataFrame
        A table from :func:`run`. Rows with ``stable`` False or a non-finite cost are
        left out.
    x, y : str or sequence of str
        Column(s) to minimize; several columns are summed.

    Returns
    -------
    pandas.DataFrame
        The non-dominated rows of ``df``, sorted by increasing ``x`` (so decreasing
        ``y``).

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"energy": [1, 2, 3, 2], "mse_n": [5, 1, 0.5, 4],
    ...                   "mse_e": 0, "mse_a": 0, "stable": True})
    >>> pareto_front(t).index.tolist()
    [0, 1, 2]
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"df must be a pandas.DataFrame, got {type(df).__name__}")
    cx, cy = column_sum(df, x, "x"), column_sum(df, y, "y")
    keep = np.isfinite(cx) & np.isfinite(cy)
    if "stable" in df.columns:
        keep &= df["stable"].to_numpy(dtype=bool)
    rows = np.flatnonzero(keep)
    rows = rows[np.lexsort((cy[rows], cx[rows]))]
    best = np.minimum.accumulate(np.concatenate([[np.inf], cy[rows]]))[:-1]
    return df.iloc[rows[cy[rows] < best]]


def _maxima(value, names: tuple[str, ...], name: str) -> np.ndarray:
    """Positive maxima for ``names`` from a mapping (missing: inf) or a sequence."""
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ValueError(f"{name} has unknown names {unknown}; valid names are {list(names)}")
        value = [value.get(k, np.inf) for k in names]
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a mapping or a sequence of numbers") from None
    arr = np.broadcast_to(arr, (len(names),)) if arr.ndim == 0 else arr
    if arr.shape != (len(names),):
        raise ValueError(f"{name} must have {len(names)} values, got shape {arr.shape}")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 (inf for no weight), got {arr.tolist()}")
    return arr


def bryson(eta, max_position_error, max_state, max_input=None) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's-rule weights for eq. (44): one over the square of the largest acceptable value.

    The paper sets every weight equal (``Q = q I_17``, ``R = r I_4``) and notes that the
    states are then "not treated evenly" (Section 5). Bryson's rule scales each
    weight by what is acceptable: ``Q_ii = 1 / x_i,max^2``, ``R_jj = 1 / u_j,max^2``,
    so each term of the cost is 1 when its signal is at its limit.

    Parameters
    ----------
    eta : float
        Tracking weight of eq. (37), > 0. The error state is ``e = eta (r - position)``,
        so an acceptable position error ``d`` ft is an error state of ``eta d``.
    max_position_error : float or sequence of 3 floats
        Acceptable position error along x, y, z in ft, > 0.
    max_state : mapping or sequence of 14 floats
        Acceptable magnitude of each plant state in its unit (ft/s, rad/s, rad; order
        and names :data:`r50lib.model.STATE_NAMES`). A state missing from a mapping,
        or given as inf, gets no weight. Weight ``psi`` (a marginal mode) or the
        design has no stabilizing solution.
    max_input : None, mapping or sequence of 4 floats
        Acceptable inputs in **degrees**, as accepted by :func:`r50lib.limits.to_radians`;
        default the limits of eqs. (45)-(48).

    Returns
    -------
    Q : (17, 17) numpy.ndarray
        Diagonal state weight for ``x_aug = [e, x]``.
    R : (4, 4) numpy.ndarray
        Diagonal input weight, 1/rad^2.

    Examples
    --------
    >>> Q, R = bryson(1.0, 10.0, {"u": 5, "v": 5, "w": 2, "psi": 0.5})
    >>> float(Q[0, 0]), float(Q[3, 3]), float(Q[4, 4])
    (0.01, 0.04, 0.04)
    """
    eta = as_finite_float(eta, "eta", positive=True)
    error = _maxima(max_position_error, ("x", "y", "z"), "max_position_error")
    if np.any(np.isinf(error)):
        raise ValueError("max_position_error must be finite: the error states carry the "
                         "tracking")
    states = _maxima(max_state, STATE_NAMES, "max_state")
    try:
        inputs = to_radians(max_input)
    except ValueError as exc:
        raise ValueError(f"max_input: {exc}") from None
    Q = np.diag(1.0 / np.concatenate([eta * error, states]) ** 2)
    R = np.diag(1.0 / inputs**2)
    return Q, R
