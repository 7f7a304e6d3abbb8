"""The Monte-Carlo study as a job, ``python -m r50lib robustness``: a table file and a figure.

:func:`robustness` flies the flight-worthy tracker or the paper's design (designed on
the nominal model) on ``samples`` aircraft whose recalled derivatives are drawn
(:func:`r50lib.robustness.monte_carlo`, on the feasible version of a paper trajectory,
optionally in Dryden turbulence, in this process, in worker processes or on a
dask.distributed cluster), writes the table to a ``.csv`` or ``.parquet`` file
(resumable: the same call again finishes an interrupted study), draws
:func:`r50lib.plots.robustness_histograms` beside it and prints the summary and the
parameters that matter most (with a warning when the samples are too few to trust the
ranking). Every argument and output path is checked before any flight, the memory of
the study estimated before anything is drawn, and ``--workers`` capped by the work and
the cores. The table and the figure obey the rules of every job's output paths
(:func:`r50lib._output.check_out`).
"""

from __future__ import annotations

import sys
from contextlib import ExitStack

import pandas as pd

from . import _output, _store, digits, plots, robustness, trajectories
from ._validation import as_choice
from .cases import load_cases
from .controller import paper_law
from .disturbance import INTENSITIES
from .nonlinear import R50
from .tracker import tracker

__all__ = ["CONTROLLERS", "DESIGN_MODELS", "DT", "SHOWN_PARAMETERS", "robustness_study"]

#: The controllers ``--controller`` offers.
CONTROLLERS = ("tracker", "paper")
#: The models the paper's design can be designed on (``--design-model``): the hover model,
#: the nominal model of the flight, or the cruise model, as published.
DESIGN_MODELS = ("hover", "cruise")
#: Controller sample period of the study, s.
DT = 0.01
#: How many of the ranked parameters the job prints.
SHOWN_PARAMETERS = 6
#: The job in the messages about its files.
_WHAT = "this study"


def _design_note(controller: str, design_model: str) -> str | None:
    """What the output says of the model the paper's law is designed on."""
    if controller != "paper":
        return None
    if design_model == "hover":
        return ("designed on the hover model (the flight's nominal model); the paper designs "
                "on cruise: --design-model cruise flies the law as published")
    return "designed on the cruise model, as published (the flight's nominal model is hover)"


def _controller(kind: str, case_number: int, design_model: str, heli: R50, reference):
    """The nominal controller of the study, and its label."""
    if kind == "tracker":
        ctl = tracker(heli, reference, DT)
        return ctl, ctl.label
    case = load_cases()[case_number]
    law = paper_law(case.design(design_model), reference, DT,
                    bounds="saturate" if case.bounded else None)
    return law, f"paper's law, Case {case_number} weights ({case.weights}), {law.label}"


def robustness_study(out, *, samples: int = 1000, sigma=0.2, controller: str = "tracker",
                     case: int | None = None, design_model: str | None = None,
                     gusts: str | None = None,
                     trajectory: str = "rectangle", seed: int = 0, workers: int = 1,
                     scheduler: str | None = None,
                     chunk_size: int = robustness.DEFAULT_CHUNK_SIZE, figure=None,
                     progress: bool = True, stream=None) -> pd.DataFrame:
    """Run a Monte-Carlo study; write the table and the figure; print the summary.

    Parameters
    ----------
    out : str or path-like
        ``.csv`` or ``.parquet`` file for the table (see
        :func:`r50lib.robustness.monte_carlo`: resumable, and an existing file of another
        study is never overwritten).
    samples : int
        Aircraft drawn, >= 1, as many as fit in memory (estimated first,
        :func:`r50lib.robustness.check_study`).
    sigma : float
        Spread of the log-normal factors, ``0 <= sigma <=``
        :data:`r50lib.robustness.MAX_SIGMA` (0.2: 20 %).
    controller : {"tracker", "paper"}
        The flight-worthy tracker (:func:`r50lib.tracker.tracker`), or the paper's law of
        Case ``case`` (its weights; saturated by eq. 56 for Cases 3-4).
    case : int, optional
        1-4, for ``controller="paper"`` only (default 3); refused with the tracker,
        which has its own weights.
    design_model : {"hover", "cruise"}, optional
        The model the paper's law is designed on, for ``controller="paper"`` only
        (default hover: the flight's nominal model; cruise: as published). The output
        says which.
    gusts : {None, "light", "moderate", "severe"}
        One Dryden record per sample (:func:`r50lib.robustness.gusts`), or calm air.
    trajectory : {"rectangle", "rectangle_circle"}
        The path, flown in its feasible version
        (:func:`r50lib.trajectories.feasible_trajectory`).
    seed : int
        >= 0.
    workers : int
        Processes to run chunks in (1: this process), capped by the chunks and the
        cores (:func:`r50lib._store.pool_size`, which says so).
    scheduler : str, optional
        Address of a dask.distributed scheduler to run the chunks on instead.
    chunk_size : int
        Samples per chunk, >= 1.
    figure : str or path-like, optional
        Where :func:`r50lib.plots.robustness_histograms` goes (``.png``, ``.pdf`` or
        ``.svg``); default ``out`` with the suffix ``.robustness.png``. An existing file
        there is replaced only when this study wrote it (its manifest in ``<out>.parts``
        records it); a link in its place is replaced, never written through.
    progress : bool
        Show a progress bar over the aircraft (on stderr).
    stream : file-like, optional
        Where the summary and the ranking go; default stdout.

    Returns
    -------
    pandas.DataFrame
        The table of :func:`r50lib.robustness.monte_carlo`.

    Raises
    ------
    TypeError, ValueError
        For an invalid argument or output path, before any flight.
    r50lib.Interrupted
        On Ctrl-C, saying how many chunks are kept (or that the table is written and the
        figure is not); the same call resumes.
    r50lib.WorkerLost
        When a worker process dies, saying how many chunks are kept.
    """
    out = _store.check_table(out, "--out", _WHAT)
    figure = _output.check_figure(out.with_suffix(".robustness.png") if figure is None else figure,
                                  _store.parts_manifest(out), _WHAT)
    as_choice(controller, "--controller", CONTROLLERS)
    cases = load_cases()
    if case is not None and case not in cases:
        raise ValueError(f"--case must be one of {', '.join(map(str, cases))}, got {case!r}")
    if design_model is not None:
        as_choice(design_model, "--design-model", DESIGN_MODELS)
    if controller == "tracker" and (case is not None or design_model is not None):
        raise ValueError("--case and --design-model choose the paper's law: they need "
                         "--controller paper (the tracker has weights of its own)")
    case = 3 if case is None else case
    design_model = "hover" if design_model is None else design_model
    if gusts is not None:
        as_choice(gusts, "--gusts", tuple(INTENSITIES))
    as_choice(trajectory, "--trajectory", trajectories.PAPER_TRAJECTORIES)
    _store.check_workers(workers, scheduler)
    stream = sys.stdout if stream is None else stream
    heli = R50()
    names = robustness.drawn_parameters(heli)
    reference = trajectories.feasible_trajectory(trajectory, dt=DT)
    samples, sigma, chunk_size = robustness.check_study(
        names, samples, sigma, chunk_size, reference.samples(DT), gusts=gusts is not None,
        options={"samples": "--samples", "sigma": "--sigma", "chunk_size": "--chunk-size"})
    robustness.draw_factors(names, 1, sigma, seed)   # checks the seed
    if scheduler is None:
        workers = _store.pool_size(workers, -(-samples // chunk_size))
    ctl, label = _controller(controller, case, design_model, heli, reference)
    with ExitStack() as stack:
        table = robustness.monte_carlo(heli, ctl, reference, samples, sigma, seed, wind=gusts,
                                       executor=_store.executor(stack, workers, scheduler),
                                       out=out, progress=progress, chunk_size=chunk_size)
    weather = f"{gusts} turbulence" if gusts else "calm air"
    title = (f"{label}\n{samples} aircraft, sigma = {100 * float(sigma):g} %, {weather}, "
             f"feasible {trajectory}, quasi-nonlinear R-50")
    try:
        _report(table, out, figure, (heli, ctl, reference), label,
                _design_note(controller, design_model), title, weather, stream)
    except KeyboardInterrupt:
        raise _output.Interrupted(f"the table {out} is written, the figure {figure} and the "
                                 f"summary are not") from None
    return table


def _report(table: pd.DataFrame, out, figure, flown: tuple, label: str, note: str | None,
            title: str, weather: str, stream) -> None:
    """Draw the figure of a finished study and print its summary and ranking; ``flown`` is
    the nominal model, controller and reference, ``note`` a line after the label."""
    calm = robustness.nominal(*flown)["rms"]
    fig = plots.robustness_histograms(table, nominal=calm, track_bound=robustness.TRACK_BOUND,
                                      title=title)
    _output.install(figure.parent, {figure.name: lambda tmp: fig.savefig(
        tmp, dpi=110, format=figure.suffix.lstrip(".").lower())}, _store.parts_manifest(out),
        what=_WHAT)
    print(f"{label}; {weather}; nominal model in calm air: RMS 3-D error {digits.short(calm)} ft",
          file=stream)
    if note is not None:
        print(note, file=stream)
    print(robustness.summary(table), file=stream)
    ranking = robustness.sensitivity(table)
    print(f"\nparameters that matter most (rank correlation with the RMS error, "
          f"{len(table)} samples):", file=stream)
    need = robustness.ranking_samples(len(ranking))
    if len(table) < need:
        print(f"warning: {len(table)} samples are too few to rank {len(ranking)} parameters: "
              f"trust the ranking from about {need} samples on ("
              f"{robustness.RANKING_SAMPLES_PER_UNKNOWN} per unknown of the elasticity fit); "
              f"below, a correlation within +-{1.96 / max(len(table) - 1, 1) ** 0.5:.2f} is "
              f"noise", file=stream)
    with pd.option_context("display.width", 200):
        print(ranking.head(SHOWN_PARAMETERS).to_string(float_format=lambda v: f"{v:.3f}"),
              file=stream)
    print(f"\nwrote {out} and {figure}", file=stream)
