"""Weight sweeps: the eta / Q / R trade-off of the paper's Section 5, all at once.

The paper compares two weightings (Cases 1 and 3: ``eta = 0.01, Q = 0.01 I_17,
R = 0.01 I_4`` against ``eta = 5, Q = I_17, R = I_4``; Table 2) and concludes that
"weight assignments play a significant role" but are chosen "on an ad-hoc and
case-by-case basis" (Section 5). :func:`run` evaluates a whole grid of weights
``(eta, q, r)`` (:func:`grid`) -- the design ``Q = q I_17``, ``R = r I_4`` of eq. (44),
the gain of eq. (33) -- on one reference trajectory and returns one table row per
design (:data:`COLUMNS`): the Table 2 mean square errors in the local horizon frame
(eqs. 57-58), the control energy, the peak inputs against the limits of eqs. (45)-(48),
and stability.

The designs are flown in chunks by a batched engine (``r50lib._engine``: many loops
integrated together, each row equal to one :func:`r50lib.simulation.simulate`, with
the rules of :mod:`r50lib.metrics`). Chunks are independent of each other: a chunk can
run in another process or on a cluster (``executor``), and a finished chunk can be
written to disk at once (``out``, ``r50lib._store``), which makes a long sweep
resumable. Trade-offs across the table (the Pareto front) are in
:mod:`r50lib.tradeoff`; Bryson's-rule weights for explicit ``designs`` in
:func:`r50lib.tracking.bryson`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pandas as pd

from . import _engine, _store, tracking
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance, check_memory
from .discretize import zoh
from .limits import to_bounds
from .simulation import BOUNDS
from .trajectories import Reference

__all__ = ["COLUMNS", "DEFAULT_CHUNK_SIZE", "grid", "chunk_count", "run"]

#: Columns of the table :func:`run` returns, in order: ``eta, q, r``, the measures of
#: :data:`r50lib.metrics.MEASURES` but the cost, and ``error``.
COLUMNS = _engine.COLUMNS
#: Distinct loops per chunk unless told otherwise: large enough that the per-step
#: Python overhead is shared by many designs, small enough for a few chunks per worker.
DEFAULT_CHUNK_SIZE = 100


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

    Examples
    --------
    >>> grid([0.01, 5], 1.0, [0.1, 1])
    [(0.01, 1.0, 0.1), (0.01, 1.0, 1.0), (5.0, 1.0, 0.1), (5.0, 1.0, 1.0)]
    """
    axes = [_positive_values(v, n) for v, n in ((eta, "eta"), (Q, "Q"), (R, "R"))]
    return [tuple(float(v) for v in t) for t in itertools.product(*axes)]


def _items(plant, eta, Q, R, designs) -> list:
    """The designs of the sweep, as (eta, q, r) triples or ``_engine.Gain`` objects."""
    if designs is None:
        return grid(eta, Q, R)
    if any(v is not None for v in (eta, Q, R)):
        raise ValueError("designs: give either the grid (eta, Q, R) or designs, not both")
    as_instance(designs, "designs", Sequence, "a sequence of r50lib.tracking.TrackingDesign")
    if len(designs) == 0:
        raise ValueError("designs must not be empty")
    A, B = np.asarray(plant.A, float), np.asarray(plant.B, float)
    for i, d in enumerate(designs):
        as_instance(d, f"designs[{i}]", tracking.TrackingDesign, "a r50lib.tracking.TrackingDesign")
        if not (np.array_equal(np.asarray(d.plant.A, float), A)
                and np.array_equal(np.asarray(d.plant.B, float), B)):
            raise ValueError(f"designs[{i}] was designed for another plant than plant "
                             f"(its A or B matrix differs)")
    return [_engine.Gain.of(d) for d in designs]


def _chunk_size(value) -> int:
    as_instance(value, "chunk_size", (int, np.integer), "an integer >= 1")
    if value < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {value!r}")
    return int(value)


def chunk_count(eta, Q, R, chunk_size=DEFAULT_CHUNK_SIZE) -> int:
    """How many chunks :func:`run` splits the grid ``(eta, Q, R)`` into: its distinct loops
    (grid points with the same eta and q / r share one) in chunks of ``chunk_size``.

    Examples
    --------
    >>> chunk_count([0.01, 5], [0.1, 1], [0.1, 1], chunk_size=2)   # q / r in 0.1, 1, 10
    3
    """
    loops, _ = _engine.distinct(grid(eta, Q, R))
    return -(-len(loops) // _chunk_size(chunk_size))


def _fingerprint(problem: _engine.Problem, items: list, chunk_size: int) -> str:
    """A hash of everything that decides the rows: plant, reference, dt, bounds, grid."""
    arrays = [problem.A, problem.B, problem.xyz, problem.position,
              problem.velocity, problem.lower, problem.upper]
    for item in items:
        if isinstance(item, _engine.Gain):
            arrays += [np.array([item.eta, item.q, item.r, item.max_real_pole]), item.K]
        else:
            arrays.append(np.array(item))
    return _store.fingerprint({"t0": problem.t0, "dt": problem.dt, "saturate": problem.saturate,
                               "chunk_size": chunk_size, "n": len(items)}, arrays)


# ------------------------------------------------------------------------- public


def run(plant, reference, eta=None, Q=None, R=None, dt=0.01, bounds=None, *, executor=None,
        out=None, progress=True, chunk_size=DEFAULT_CHUNK_SIZE, designs=None,
        limits=None, compiled: bool | None = None) -> pd.DataFrame:
    """Evaluate a grid of tracking designs on one reference, one row per design.

    Every combination of ``eta``, ``q`` and ``r`` gives the design of eqs. (40)-(44)
    with ``Q = q I_17`` and ``R = r I_4`` (:func:`r50lib.tracking.design`), flown
    along ``reference`` from rest with the control of eq. (33) (or, with
    ``bounds="saturate"``, that control clipped to the limits as in eq. 56). The
    designs of a chunk are integrated together (see the module docstring); every
    row equals ``simulation.simulate(design, reference, dt, bounds, limits)`` (to
    about 1e-9 relative: the grid's AREs are solved by a different method than
    ``design``'s). One exception: a saturated loop whose linear sampled loop is
    unstable (``error`` says so) is held bounded by the saturation but chaotic, so its
    metrics depend on rounding and agree with a single run only roughly.

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model, :func:`r50lib.model.r50`.
    reference : r50lib.trajectories.Reference
        The trajectory to track, resampled onto steps of ``dt``.
    eta, Q, R : float or 1-D sequence of floats, each > 0
        Grid axes: the tracking weight of eq. (37) and the scale factors q, r of
        ``Q = q I_17`` and ``R = r I_4``. Rows follow ``itertools.product(eta, Q, R)``
        (:func:`grid`). Leave all three None when giving ``designs``.
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``.
    bounds : {None, "saturate"}
        None: the unbounded input; "saturate": clipped to ``limits``.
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
        Explicit designs (e.g. Bryson weights, :func:`r50lib.tracking.bryson`) instead
        of the grid; all must be for ``plant``. Their ``q``/``r`` columns are the scale
        of Q, R when these are multiples of the identity, NaN otherwise.
    limits : None, mapping or sequence
        Input limits in degrees as accepted by :func:`r50lib.limits.to_bounds`
        (default: eqs. 45-48). Used to clip (``bounds="saturate"``) and, in every
        case, to count ``saturated_fraction``.
    compiled : bool, optional
        Fly the chunks in the compiled batch (``r50lib._engine_kernel``, numba: every step
        of a chunk's loops and their metrics in one pass) or in the NumPy engine (the
        reference), which agree to rounding (about 1e-12 relative: two summation orders
        over thousands of steps). Default: compiled when the kernel runs here (loaded in
        this process before the chunks start, so that forked workers inherit it).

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
    TypeError
        For an argument of the wrong type (``plant``, ``reference``, ``designs``,
        ``executor``, ``progress``, ``chunk_size``), before any work.
    ValueError
        For any argument out of range (``dt`` too small for the memory included;
        ``compiled`` not True, False or None, or True without the kernel), before
        any work is done or any file written; also when ``out`` exists and is not this
        sweep.
    r50lib.Interrupted
        On Ctrl-C (a KeyboardInterrupt), saying how many chunks ``out``'s parts keep.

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
    as_instance(reference, "reference", Reference, "a r50lib.trajectories.Reference")
    items = _items(plant, eta, Q, R, designs)
    dt = as_finite_float(dt, "dt", positive=True)
    as_choice(bounds, "bounds", BOUNDS)
    lower, upper = to_bounds(limits)
    chunk_size = _chunk_size(chunk_size)
    check_memory(8.0 * _engine.FLOATS_PER_SAMPLE * reference.samples(dt), "dt", dt)
    _engine.prepare(compiled)
    ref = reference.resample(dt)
    Phi, Gamma = zoh(A_p, B_p, dt)
    problem = _engine.Problem(A=np.asarray(plant.A, float), B=np.asarray(plant.B, float),
                              Phi=Phi, Gamma=Gamma, t0=float(ref.t[0]), dt=dt, xyz=ref.xyz,
                              position=ref.position, velocity=ref.velocity,
                              lower=lower, upper=upper, saturate=bounds == "saturate",
                              compiled=compiled)
    loops, inverse = _engine.distinct(items)
    chunks = [loops[i:i + chunk_size] for i in range(0, len(loops), chunk_size)]

    def assemble(table: pd.DataFrame) -> pd.DataFrame:
        table = table.iloc[inverse].reset_index(drop=True)
        table[["eta", "q", "r"]] = [(g.eta, g.q, g.r) if isinstance(g, _engine.Gain) else g
                                    for g in items]
        table.index.name = "design"
        return table

    return _store.run_table(
        _engine.run_chunk, problem, chunks, lambda: _fingerprint(problem, items, chunk_size),
        out=out, dtypes={c: float for c in _engine.FLOAT_COLUMNS} | {"stable": bool, "error": str},
        what="sweep", writer="r50lib.sweep.run",
        inputs="plant, reference, weights, dt, bounds or chunk_size", assemble=assemble,
        executor=executor, progress=progress, desc="sweep")
