"""The weight sweep as a job, ``python -m r50lib sweep``: a table file and a Pareto figure.

:func:`weight_sweep` evaluates a grid of weights ``(eta, q, r)`` on one reference
(:func:`r50lib.sweep.run`, in this process, in worker processes or on a
dask.distributed cluster), writes the table to a ``.csv`` or ``.parquet`` file
(resumable: the same call again finishes an interrupted sweep), draws the Pareto
front of control energy against position MSE (:func:`r50lib.plots.pareto`) beside it
and prints the front, and why the designs that are not stable are not. Every argument
and output path is checked before a cluster is contacted or a file written, and
``workers`` capped by the work and the cores. Worker processes (``workers > 1``) never
outlive the job (:func:`r50lib._store.process_pool`); Ctrl-C keeps the finished chunks
and says so (:class:`r50lib.Interrupted`). The table and the figure obey the
rules of every job's output paths (:func:`r50lib._output.check_out`).
"""

from __future__ import annotations

import re
import sys
from contextlib import ExitStack
from pathlib import Path

import pandas as pd

from . import _output, _store, digits, model, plots, trajectories
from . import sweep as _sweep
from ._validation import as_choice
from .cases import sample_period
from .tradeoff import pareto_front

__all__ = ["SWEEP_DEFAULTS", "LAWS", "weight_sweep"]

#: Default grid of ``sweep``: the paper's values (Cases 1-4) and a few between.
SWEEP_DEFAULTS = {"eta": (0.01, 0.1, 1.0, 5.0), "q": (0.01, 0.1, 1.0), "r": (0.01, 0.1, 1.0)}
#: The law each ``bounds`` flies, as the figure and the summary name it.
LAWS = {None: "unbounded LQR", "saturate": "saturated LQR"}
#: The job in the messages about its files.
_WHAT = "this sweep"
#: Columns of the Pareto front that :func:`weight_sweep` prints.
_SHOWN = ("eta", "q", "r", "energy", "mse_n", "mse_e", "mse_a", "max_abs_lat_deg",
          "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg")


def _reference(trajectory: str):
    """A paper trajectory by name, or a reference CSV file (trajectories.from_csv)."""
    if trajectory in trajectories.PAPER_TRAJECTORIES:
        return trajectories.paper_trajectory(trajectory)
    if not Path(trajectory).is_file():
        raise ValueError(f"--trajectory must be one of {', '.join(trajectories.PAPER_TRAJECTORIES)} "
                         f"or a reference CSV file, got {trajectory!r}")
    return trajectories.from_csv(trajectory)


def weight_sweep(out, *, trajectory: str = "rectangle", eta=SWEEP_DEFAULTS["eta"],
                 q=SWEEP_DEFAULTS["q"], r=SWEEP_DEFAULTS["r"], dt=0.01, bounds=None,
                 workers: int = 1, scheduler: str | None = None,
                 chunk_size: int = _sweep.DEFAULT_CHUNK_SIZE, figure=None,
                 progress: bool = True, stream=None) -> pd.DataFrame:
    """Sweep the weights on one reference; write the table and the Pareto figure.

    Parameters
    ----------
    out : str or path-like
        ``.csv`` or ``.parquet`` file for the table (see :func:`r50lib.sweep.run`:
        resumable, and an unrelated existing file is never overwritten).
    trajectory : str
        ``"rectangle"``, ``"rectangle_circle"`` or the path of a reference CSV file.
    eta, q, r : sequences of float > 0
        The grid: tracking weight of eq. (37), ``Q = q I_17``, ``R = r I_4``.
    dt : float
        Controller sample period in s, ``0 < dt <= 0.1`` (:data:`r50lib.cases.MAX_DT`).
    bounds : {None, "saturate"}
        Unbounded LQR (eq. 33) or its saturation at eqs. (45)-(48) (eq. 56 with p = Kx).
    workers : int
        Processes to run chunks in (1: this process), capped by the chunks and the
        cores (:func:`r50lib._store.pool_size`, which says so).
    scheduler : str, optional
        Address of a dask.distributed scheduler to run the chunks on instead.
    chunk_size : int
        Distinct loops per chunk.
    figure : str or path-like, optional
        Where the Pareto figure goes (``.png``, ``.pdf`` or ``.svg``); default ``out``
        with the suffix ``.pareto.png``. An existing file there is replaced only when
        this sweep wrote it (its manifest in ``<out>.parts`` records it); otherwise it is
        refused. A link in its place is replaced, never written through.
    progress : bool
        Show a progress bar (on stderr).
    stream : file-like, optional
        Where the summary is printed; default stdout.

    Returns
    -------
    pandas.DataFrame
        The sweep table.

    Raises
    ------
    TypeError, ValueError
        Before any work, for an invalid argument or an output path that cannot be
        written (naming the option: ``--out``, ``--figure``, ``--scheduler``, ...).
    r50lib.Interrupted
        On Ctrl-C, saying how many chunks are kept (or that the table is written and the
        figure is not); the same call resumes.
    r50lib.WorkerLost
        When a worker process dies, saying how many chunks are kept.
    """
    if Path(trajectory).exists() and Path(trajectory).resolve() == Path(out).resolve():
        raise ValueError(f"--out: {str(out)!r} is the --trajectory the sweep reads; choose "
                         f"another path")
    out = _store.check_table(out, "--out", _WHAT)
    figure = _output.check_figure(out.with_suffix(".pareto.png") if figure is None else figure,
                                  _store.parts_manifest(out), _WHAT)
    dt = sample_period(dt)
    _store.check_workers(workers, scheduler)
    reference = _reference(trajectory)
    chunks = _sweep.chunk_count(eta, q, r, chunk_size)  # checked before a cluster is contacted
    law = LAWS[as_choice(bounds, "--bounds", tuple(LAWS))]
    if scheduler is None:
        workers = _store.pool_size(workers, chunks)
    stream = sys.stdout if stream is None else stream
    with ExitStack() as stack:
        table = _sweep.run(model.r50("cruise"), reference, eta, q, r, dt=dt, bounds=bounds,
                           executor=_store.executor(stack, workers, scheduler), out=out,
                           progress=progress, chunk_size=chunk_size)
    try:
        _report(table, out, figure, f"R-50 weight sweep: {trajectory}, dt = {dt:g} s, {law}",
                law, stream)
    except KeyboardInterrupt:
        raise _output.Interrupted(f"the table {out} is written, the figure {figure} and the "
                                 f"summary are not") from None
    return table


def _why_not(table: pd.DataFrame) -> str:
    """Why the designs that are not stable are not, counted by their first reason (of the
    ``error`` column, without its details), most frequent first: ``"3 sampled-data loop
    unstable at dt = 0.05 s, 1 design failed"``."""
    reasons = table.loc[~table["stable"], "error"].map(
        lambda why: re.sub(r" \(.*", "", why.split("; ")[0].split(":")[0]).strip() or "unstable")
    return ", ".join(f"{n} {reason}" for reason, n in reasons.value_counts().items())


def _report(table: pd.DataFrame, out, figure, title: str, law: str, stream) -> None:
    """Draw the Pareto figure of a finished sweep and print its summary."""
    front = pareto_front(table)
    if front.empty:
        print(f"{len(table)} designs, none stable: no Pareto front, no figure; see the "
              f"error column of {out}", file=stream)
        return
    fig = plots.pareto(table, law=law, title=title)
    _output.install(figure.parent, {figure.name: lambda tmp: fig.savefig(
        tmp, dpi=110, format=figure.suffix.lstrip(".").lower())}, _store.parts_manifest(out),
        what=_WHAT)
    why = ("" if table["stable"].all() else
           f" (not stable: {_why_not(table)}; the error column of {out} says more)")
    print(f"{len(table)} designs, {int(table['stable'].sum())} stable{why}; Pareto front "
          f"(energy in rad^2 s, MSE in ft^2, peak inputs in deg):", file=stream)
    with pd.option_context("display.width", 200):
        print(front[list(_SHOWN)].to_string(float_format=digits.short), file=stream)
    print(f"\nwrote {out} and {figure}", file=stream)
