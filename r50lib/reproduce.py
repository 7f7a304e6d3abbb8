"""The paper's reproduction, ``python -m r50lib reproduce``, as library functions.

The module holds one concept: the reproduce job and every file it writes, its README
included.

The job flies the paper's Cases 1-4 (Section 4, :mod:`r50lib.cases`) with every method
that applies, judges the paper's Table 2 and claims on the paper's method of each
case in the three frames of the linear model and on the truth model
(:mod:`r50lib.claims`) and writes to a folder:

- ``claims.csv``: one row per claim of the paper, the paper's figure, ours in each
  frame and on the truth model, and whether it holds (:func:`r50lib.claims.judge`);
- ``table2.csv``: the paper's Table 2 and ours, one row per case, source and frame
  (:data:`r50lib.claims.TABLE2_COLUMNS`);
- ``cases.csv``: one row per case and method (:data:`r50lib.cases.ROW_COLUMNS`), the
  paper's method first;
- ``nonlinear.csv``: beyond the paper, each case flown on the quasi-nonlinear R-50 (the
  truth model, :mod:`r50lib.nonlinear`) along the **feasible** version of its trajectory
  (:func:`r50lib.trajectories.feasible_trajectory`, ``max_accel`` =
  :data:`NONLINEAR_MAX_ACCEL`): the paper's law as published (cruise design), the same
  weights designed on hover, and the flight-worthy tracker
  (:func:`r50lib.truth_cases.fly_case`; columns :data:`r50lib.truth_cases.ROW_COLUMNS`,
  inertial frame);
- ``figures/fig02.png`` ... ``figures/fig13.png``: our analogs of Figs. 2-13,
  ``figures/table2.png``: Table 2 as bars, and ``figures/nonlinear_caseN.png``: the flights
  of ``nonlinear.csv`` (plan view, altitude, heading, inertial error);
- ``README.md``: what each file, column and row is (:func:`readme`).

Numbers in the CSV files have 4 significant digits; a run that diverged has empty
measure cells and ``stable = False``.

Each step is a function that a notebook can call on its own::

    planned = reproduce.plan(dt=0.01)      # which case flies which methods (checked)
    result = reproduce.run(planned)        # the flights, cases.csv, Table 2, the claims
    figures = reproduce.draw(result)       # Figs. 2-13 and Table 2
    reproduce.write("results", result, figures)
    print(reproduce.report(result))

:func:`reproduce` chains them as the command line does: every argument and every
output path is checked first (:func:`check_out`), then everything is computed and
drawn, and only then written, through a staging folder, so that a failure leaves the
folder as it was. The folder is never one of r50lib's own (the repository root, its
``data/``, ``r50lib/``, ``notebooks/``, ... : :func:`r50lib._output.own_folder`), and it
is tried by writing a temporary file: the rules of every job's output paths
(:func:`r50lib._output.check_out`).
Beside the results, :data:`MANIFEST` lists the files the job wrote: ``force`` replaces
only those (a file of the same name that reproduce did not write is refused), and a
link in their place is replaced by a file: a link's target is never written.
"""

from __future__ import annotations

import functools
import io
import sys
import textwrap
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import as_completed
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from tqdm.auto import tqdm

from . import _output, _store, claims, digits, flight, metrics, plots, tracker, truth_cases
from ._validation import as_instance, as_names, check_memory
from .cases import (
    FIGURE_KINDS,
    METHODS,
    Case,
    case_methods,
    case_rows,
    load_cases,
    memory_estimate,
    paper_method,
    paper_table2,
    run_case,
    sample_period,
)
from .nonlinear import R50
from .robustness import TRACK_BOUND
from .simulation import Simulation
from .trajectories import feasible_trajectory

__all__ = ["FILES", "MANIFEST", "TABLE2_FIGURE", "REPORT_WIDTH", "Plan", "Reproduction", "plan", "run",
           "draw", "check_out",
           "write", "report", "readme", "reproduce"]

#: The files :func:`write` puts in the output folder, besides the figures.
FILES = ("claims.csv", "table2.csv", "cases.csv", "nonlinear.csv", "README.md")
#: The job's record beside the results: ``{"job": "reproduce", "files": [...]}``, the
#: paths it wrote (relative to the output folder), the only ones ``force`` replaces.
MANIFEST = ".r50lib-reproduce.json"
#: The ``job`` of :data:`MANIFEST`.
_JOB = "reproduce"
#: Acceleration limit (ft/s^2) of the feasible trajectories flown on the truth model for
#: ``nonlinear.csv``: the target of the flight-worthy tracker (>= 1 for the circle).
NONLINEAR_MAX_ACCEL = 1.0
#: Width in characters of the Table 2 that :func:`report` prints.
REPORT_WIDTH = 100
#: Folder of the figures, inside the output folder.
FIGURES = "figures"
#: File name of the Table 2 bar chart (:func:`r50lib.plots.table2`) in :data:`FIGURES`.
TABLE2_FIGURE = "table2.png"
#: The figure function of each kind of :data:`r50lib.cases.FIGURE_KINDS`.
_DRAW = dict(zip(FIGURE_KINDS, (plots.trajectory, plots.velocity, plots.controls), strict=True))


@dataclass(frozen=True)
class Plan:
    """What :func:`run` flies.

    Attributes
    ----------
    cases : dict of int to Case
        The cases of ``data/cases.csv`` by number.
    methods : dict of int to tuple of str
        Per case, the keys of :data:`r50lib.cases.METHODS` to fly, the paper's first.
    dt : float
        Controller sample period in s.
    """

    cases: dict[int, Case]
    methods: dict[int, tuple[str, ...]]
    dt: float

    @property
    def n_runs(self) -> int:
        """Number of flights."""
        return sum(len(keys) for keys in self.methods.values())

    @property
    def figures(self) -> list[str]:
        """File names of the figures :func:`draw` makes: ``fig02.png`` ... and Table 2's."""
        return ([f"fig{n:02d}.png" for c in self.cases.values() for n in c.figures] + [TABLE2_FIGURE]
                + [_nonlinear_figure(n) for n in self.cases])

    @property
    def outputs(self) -> list[str]:
        """Every path :func:`write` writes, relative to the output folder."""
        return [*FILES, *(f"{FIGURES}/{name}" for name in self.figures)]


@dataclass(frozen=True)
class Reproduction:
    """The results of :func:`run`.

    Attributes
    ----------
    plan : Plan
    runs : dict of int to dict of str to Simulation
        Per case, the flight of each method (the paper's first).
    flights : dict of str to dict of int to r50lib.claims.View
        The paper's method of each case in each frame (:func:`r50lib.claims.flights`).
    rows : pandas.DataFrame
        ``cases.csv``.
    truth : dict of int to dict of str to r50lib.flight.Flight
        Per case, the flights on the truth model of :func:`r50lib.truth_cases.fly_case`.
    nonlinear : pandas.DataFrame
        ``nonlinear.csv``.
    table2 : pandas.DataFrame
        ``table2.csv``.
    claims : pandas.DataFrame
        ``claims.csv``.
    """

    plan: Plan
    runs: dict[int, dict[str, Simulation]] = field(repr=False)
    flights: dict[str, dict[int, claims.View]] = field(repr=False)
    rows: pd.DataFrame = field(repr=False)
    truth: dict[int, dict[str, flight.Flight]] = field(repr=False)
    nonlinear: pd.DataFrame = field(repr=False)
    table2: pd.DataFrame = field(repr=False)
    claims: pd.DataFrame = field(repr=False)


def plan(*, dt=0.01, methods=None) -> Plan:
    """Which case flies which methods at which sample period; checked, nothing flown.

    Parameters
    ----------
    dt : float, optional
        Controller sample period in s, ``0 < dt <= 0.1`` (:data:`r50lib.cases.MAX_DT`;
        default 0.01, 100 Hz). Every such ``dt`` flies; above about 0.03 s the sampled
        LQR loops diverge, which the results report (:mod:`r50lib.cases`). A ``dt`` so
        small that the flights would not fit in memory is refused
        (:func:`r50lib.cases.memory_estimate`).
    methods : sequence of str, optional
        Keys of :data:`r50lib.cases.METHODS` to run, where they apply to a case
        (default: all). Every case needs its paper method
        (:func:`r50lib.cases.paper_method`): Table 2, the claims and the figures are
        about it.

    Raises
    ------
    ValueError
        For ``dt`` out of range or too small for the memory, an unknown method, or
        methods that leave out a case's paper method.

    Examples
    --------
    >>> p = plan(dt=0.05, methods=["lqr", "optimal"])
    >>> p.methods
    {1: ('lqr',), 2: ('lqr',), 3: ('optimal', 'lqr'), 4: ('optimal', 'lqr')}
    >>> p.figures[:3], p.figures[-6:-4]
    (['fig02.png', 'fig03.png', 'fig04.png'], ['fig13.png', 'table2.png'])
    """
    dt = sample_period(dt)
    cases = load_cases()
    planned = {n: case_methods(c) for n, c in cases.items()}
    if methods is not None:
        methods = as_names(methods, "methods", tuple(METHODS), like=("lqr", "optimal"))
        planned = {n: tuple(k for k in keys if k in methods) for n, keys in planned.items()}
        lacking = {n: paper_method(c) for n, c in cases.items()
                   if paper_method(c) not in planned[n]}
        if lacking:
            need = sorted(set(lacking.values()))
            raise ValueError(f"methods {list(methods)} leave out the paper's method of case(s) "
                             f"{sorted(lacking)}; include {need}")
    check_memory(memory_estimate(cases, planned, dt), "dt", dt)
    return Plan(cases=cases, methods=planned, dt=dt)


def _nonlinear_figure(number: int) -> str:
    return f"nonlinear_case{number}.png"


@contextmanager
def _ticking(bar, every: float = 1.0):
    """Refresh ``bar`` every ``every`` s while one long step runs, so that its clock moves."""
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(every):
            bar.refresh()

    thread = threading.Thread(target=tick, name="r50lib-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


class _Unit(NamedTuple):
    """One piece of :func:`run`'s work, flown in this process or in a worker: a case's
    method on the linear model (``key``; the paper's method with its flight on the truth
    model for the claims), or every case of one trajectory on the truth model
    (``key`` None)."""

    label: str
    numbers: tuple[int, ...]
    key: str | None


def _units(planned: Plan) -> list[_Unit]:
    """The work of :func:`run`, the longest first (the receding-horizon runs, then the
    truth-model flights, then the bounded optimum), so that two workers finish together."""
    units = [_Unit(f"case {n}: {METHODS[k].label}", (n,), k)
             for n, keys in planned.methods.items() for k in keys]
    trajectories = dict.fromkeys(c.trajectory for c in planned.cases.values())
    units += [_Unit(f"{name} cases on the truth model",
                    tuple(n for n, c in planned.cases.items() if c.trajectory == name), None)
              for name in trajectories]
    first = ("mpc", None, "optimal")
    return sorted(units, key=lambda u: first.index(u.key) if u.key in first else len(first))


def _fly(planned: Plan, unit: _Unit, progress=None) -> dict:
    """The flights of ``unit``: ``{"runs": {key: Simulation}, "on_truth": Flight or None}`` for
    a linear one, ``{"truth": {number: {controller: Flight}}}`` for the truth model's."""
    dt = planned.dt
    if unit.key is not None:
        (number,) = unit.numbers
        case = planned.cases[number]
        runs = run_case(case, dt, methods=(unit.key,), progress=progress)
        on_truth = (claims.paper_law_on_truth(case, runs[unit.key].reference, runs[unit.key].dt)
                    if unit.key == paper_method(case) else None)
        return {"runs": runs, "on_truth": on_truth}
    heli = R50()
    first = planned.cases[unit.numbers[0]]
    reference = feasible_trajectory(first.trajectory, max_accel=NONLINEAR_MAX_ACCEL, dt=dt)
    shared = tracker.tracker(heli, reference, dt)
    return {"truth": {n: truth_cases.fly_case(planned.cases[n], dt, max_accel=NONLINEAR_MAX_ACCEL,
                                              heli=heli, controller=shared,
                                              substeps=claims.truth_substeps(dt))
                      for n in unit.numbers}}


def _fly_all(planned: Plan, units: list[_Unit], workers: int, bar, paper: pd.DataFrame,
             render: bool = False) -> tuple[Reproduction, dict[str, bytes] | None]:
    """:func:`_fly` of every unit, in ``workers`` processes (this one for 1), tabulated by
    :func:`_tabulate` against the paper's Table 2, ``paper``; ``bar`` counts the units.
    With ``render`` (and more than one process), also the PNG files of :func:`draw`'s
    figures, each drawn and rendered by a worker as soon as the flights it shows are flown
    (:func:`_figure_jobs`), while the others still fly; else None."""
    if workers == 1:
        done = []
        for unit in units:
            bar.set_postfix_str(unit.label)

            def windows(k: int, steps: int, label=unit.label) -> None:
                bar.set_postfix_str(f"{label}, sample {k}/{steps}", refresh=False)

            with _ticking(bar) if not bar.disable else nullcontext():
                done.append(_fly(planned, unit, None if bar.disable else windows))
            bar.update()
        bar.set_postfix_str("the paper's claims in every frame")
        return _tabulate(planned, units, done, paper), None
    with _store.process_pool(workers) as pool, _ticking(bar) if not bar.disable else nullcontext():
        futures = {pool.submit(_fly, planned, unit): i for i, unit in enumerate(units)}
        done = [None] * len(units)
        rendering = []
        bar.set_postfix_str(f"in {workers} processes")
        for finished, future in enumerate(as_completed(futures), 1):
            i = futures[future]
            done[i] = future.result()
            if render:
                rendering += [pool.submit(_rendered, *job)
                              for job in _figure_jobs(planned, units[i], done[i])]
            bar.set_postfix_str(f"{units[i].label} done, {len(units) - finished} to go", refresh=False)
            bar.update()
        bar.set_postfix_str("the paper's claims in every frame")
        result = _tabulate(planned, units, done, paper)
        if not render:
            return result, None
        rendering.append(pool.submit(_rendered, _table2_figure, result.table2, tuple(result.flights)))
        bar.set_postfix_str("rendering the figures")
        png = {name: data for future in rendering for name, data in future.result().items()}
    return result, {name: png[name] for name in planned.figures}


def run(planned: Plan, *, progress: bool = False, workers: int | None = None) -> Reproduction:
    """Fly the plan and tabulate it: ``cases.csv``, Table 2 and the claims.

    Parameters
    ----------
    planned : Plan
        From :func:`plan`.
    progress : bool, optional
        Show a progress bar over the flights (on stderr), naming the flight in progress;
        its clock moves during a long flight, and a receding-horizon flight (20-30 s)
        counts its samples when flown in this process.
    workers : int, optional
        Processes to fly in (each flight is independent, so the results are the same for
        any number): default two where there are two cores, else one; more than the
        cores are not used. 1 flies everything in this process.
    """
    as_instance(planned, "planned", Plan, "a Plan (see reproduce.plan)")
    as_instance(progress, "progress", bool, "True or False")
    return _flown(planned, progress=progress, workers=workers)[0]


def _flown(planned: Plan, *, progress: bool = False, workers: int | None = None,
           render: bool = False) -> tuple[Reproduction, dict[str, bytes] | None]:
    """:func:`run`; with ``render``, also the PNG files of :func:`draw`'s figures (at
    :data:`_DPI`, keyed as :attr:`Plan.figures`), rendered by the workers while the flights
    still fly, where there are two or more; else None (:func:`_fly_all`)."""
    units = _units(planned)
    workers = _workers(workers, len(units))
    paper = paper_table2()
    with tqdm(total=len(units), desc="flying cases", unit="run", disable=not progress,
              file=sys.stderr) as bar:
        return _fly_all(planned, units, workers, bar, paper, render)


def _tabulate(planned: Plan, units: list[_Unit], done: list[dict],
              paper: pd.DataFrame) -> Reproduction:
    """The :class:`Reproduction` of the flights ``done`` of ``units`` (:func:`_fly`), against
    the paper's Table 2, ``paper``."""
    linear = {(u.numbers[0], u.key): d for u, d in zip(units, done, strict=True) if u.key}
    runs = {n: {k: linear[n, k]["runs"][k] for k in keys} for n, keys in planned.methods.items()}
    on_truth = {n: d["on_truth"] for (n, _), d in linear.items() if d["on_truth"] is not None}
    flown = claims.flights(planned.cases, runs, on_truth=on_truth)
    by_case = {n: f for d in done if "truth" in d for n, f in d["truth"].items()}
    truth = {n: by_case[n] for n in planned.cases}
    rows = pd.concat([case_rows(planned.cases[n], r) for n, r in runs.items()],
                     ignore_index=True)
    nonlinear = pd.concat([truth_cases.case_rows(planned.cases[n], f, max_accel=NONLINEAR_MAX_ACCEL)
                           for n, f in truth.items()], ignore_index=True)
    nonlinear["tracks"] = nonlinear["stable"] & (nonlinear["max_error"] <= TRACK_BOUND)
    return Reproduction(plan=planned, runs=runs, flights=flown, rows=rows, truth=truth,
                        nonlinear=nonlinear, table2=claims.table2(flown, paper),
                        claims=claims.judge(flown, paper))


def _workers(workers, units: int) -> int:
    """``workers`` of :func:`run` checked (an int >= 1; default 2), capped by the cores and
    by ``units``, the pieces of work."""
    if workers is None:
        workers = 2
    _store.check_workers(workers, None)
    return max(1, min(workers, units, _store.cores()))


def draw(result: Reproduction, *, progress: bool = False) -> dict[str, Figure]:
    """Our analogs of Figs. 2-13 (each case's paper method, three figures per case) and
    Table 2 as bars.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        Keyed by file name (:attr:`Plan.figures`): ``fig02.png`` ... ``fig13.png``,
        titled by :meth:`r50lib.cases.Case.figure_title` with the method's label, and
        :data:`TABLE2_FIGURE`.
    """
    as_instance(result, "result", Reproduction, "a Reproduction (see reproduce.run)")
    cases = result.plan.cases
    drawn = {}
    with tqdm(total=len(result.plan.figures), desc="drawing figures", unit="fig",
              disable=not progress, file=sys.stderr) as bar:
        for number, case in cases.items():
            for name, fig in _case_figures(case, result.runs[number][paper_method(case)]).items():
                drawn[name] = fig
                bar.update()
        drawn.update(_table2_figure(result.table2, tuple(result.flights)))
        bar.update()
        for number, flown in result.truth.items():
            drawn.update(_truth_figure(cases[number], flown))
            bar.update()
    return drawn


def _case_figures(case: Case, sim: Simulation) -> dict[str, Figure]:
    """The three figures of ``case`` (trajectory, velocity, controls), of ``sim``, its paper
    method's flight."""
    label = METHODS[paper_method(case)].label
    return {f"fig{fig_no:02d}.png": _DRAW[kind](sim, title=case.figure_title(kind, label))
            for kind, fig_no in zip(FIGURE_KINDS, case.figures, strict=True)}


def _table2_figure(table2: pd.DataFrame, frames: tuple[str, ...]) -> dict[str, Figure]:
    """Table 2 as bars, ours in each of ``frames`` (keys of :data:`r50lib.claims.FRAMES`)."""
    return {TABLE2_FIGURE: plots.table2(
        table2, frames={k: claims.FRAMES[k].name for k in frames},
        title="Table 2: the paper's MSE and ours (the paper's method of each case; on the "
              "truth model, Cases 3-4 fly the saturated LQR)")}


def _truth_figure(case: Case, flown: dict[str, flight.Flight]) -> dict[str, Figure]:
    """The flights of ``case`` on the truth model (:func:`r50lib.truth_cases.fly_case`)."""
    return {_nonlinear_figure(case.number): plots.flight_comparison(
        {fl.label: fl for fl in flown.values()},
        title=f"Case {case.number} on the quasi-nonlinear R-50 (inertial frame), "
              f"{case.trajectory} feasible at {NONLINEAR_MAX_ACCEL:g} ft/s^2")}


def _figure_jobs(planned: Plan, unit: _Unit, done: dict) -> list[tuple]:
    """The figures that the flights ``done`` of ``unit`` complete, as arguments of
    :func:`_rendered`: a case's three for its paper method's flight, a case's flights on
    the truth model for the truth model's unit (Table 2's needs every case)."""
    if unit.key is None:
        return [(_truth_figure, planned.cases[n], flown) for n, flown in done["truth"].items()]
    (number,) = unit.numbers
    case = planned.cases[number]
    return [(_case_figures, case, done["runs"][unit.key])] if unit.key == paper_method(case) else []


def _rendered(make: Callable[..., dict[str, Figure]], *args) -> dict[str, bytes]:
    """The PNG files of the figures ``make(*args)`` draws (in a worker process)."""
    return {name: _png(fig) for name, fig in make(*args).items()}


def _manifest(out) -> _output.Manifest:
    """The job's record in the folder ``out``, :data:`MANIFEST`."""
    return _output.Manifest(Path(out) / MANIFEST, _JOB)


def check_out(out, names: Iterable[str], *, force: bool = False,
              force_option: str = "--force") -> Path:
    """Check that the files ``names`` may be written into the folder ``out``; create nothing.

    The rules of every job's output paths (:func:`r50lib._output.check_out`), with the
    files that reproduce wrote there recorded in :data:`MANIFEST`.

    Parameters
    ----------
    out : str or path-like
        The output folder: an existing folder, empty unless ``force``, or a path whose
        nearest existing ancestor is a folder; not one of r50lib's own
        (:func:`r50lib._output.own_folder`), and a folder in which a file can be created
        (tried: :func:`r50lib._output.check_folder`).
    names : iterable of str
        Paths relative to ``out`` (e.g. :attr:`Plan.outputs`); their folders are
        created, their files written.
    force : bool, optional
        Allow a non-empty ``out``: the files of ``names`` that an earlier reproduce
        wrote there (:data:`MANIFEST` lists them) will be replaced, and links in their
        place (or in place of their folder) replaced, never written through; any other
        file of the same name is refused.
    force_option : str, optional
        How the caller spells ``force`` in the message (the command line run by
        ``make`` says ``make reproduce ARGS=--force``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        Naming ``--out`` and the path: a file or broken link where the folder goes, a
        folder under a file, one of r50lib's own folders, a folder that cannot be
        written, a non-empty folder without ``force``, a manifest that is not
        reproduce's, a file that reproduce did not write where it writes one, or a
        folder (or a file) where a file (or a folder) must go.
    """
    return _output.check_out(out, names, _manifest(out), what=_JOB, force=force,
                             force_option=force_option)


def _csv(frame: pd.DataFrame) -> Callable[[Path], None]:
    return lambda path: frame.to_csv(path, index=False, float_format=digits.FORMAT)


#: The resolution of the figures written, dots per inch.
_DPI = 110

#: The figures being rendered by :func:`_render`'s worker processes, which inherit them.
_RENDERING: dict[str, Figure] = {}


def _png(fig: Figure) -> bytes:
    """The PNG file of ``fig`` at :data:`_DPI`: the bytes of ``fig.savefig(buffer, dpi=_DPI,
    format="png")`` with matplotlib's default ``savefig`` settings, in about four fifths of
    its time.

    ``savefig`` draws a figure twice, once to lay it out (its layout engine, constrained
    here) and once to render it; here the layout engine runs alone, at the same dpi, and
    one draw renders. The figure is left as it was (its dpi, layout engine and canvas).
    """
    engine, dpi, canvas = fig.get_layout_engine(), fig.dpi, fig.canvas
    buffer = io.BytesIO()
    try:
        agg = FigureCanvasAgg(fig)
        fig.dpi = _DPI
        if engine is not None:
            engine.execute(fig)
            fig.set_layout_engine("none")
        agg.print_png(buffer)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
        fig.dpi = dpi
        fig.set_canvas(canvas)
    return buffer.getvalue()


def _png_of(name: str) -> bytes:
    """The PNG file of the figure ``name`` of :data:`_RENDERING` (in a worker process)."""
    return _png(_RENDERING[name])


def _render(figures: dict[str, Figure | bytes], workers: int | None = None) -> dict[str, bytes]:
    """The PNG files of ``figures`` (at :data:`_DPI`), keyed as given; a PNG file given
    (bytes, already rendered) is kept as it is.

    Rendering is most of the time that writing takes (text layout and rasterizing, a second
    or more per figure). Where processes can be forked (Linux), the figures are rendered by
    ``workers`` processes (default as :func:`run`), which inherit them and send back the
    bytes; elsewhere, or with one, one after the other. The bytes are the same either way.
    An error in any figure is raised here, before a file is written.
    """
    drawn = {name: fig for name, fig in figures.items() if not isinstance(fig, bytes)}
    context = _store.fork_context()
    workers = _workers(workers, len(drawn)) if context is not None and drawn else 1
    if workers < 2:
        rendered = {name: _png(fig) for name, fig in drawn.items()}
    else:
        _RENDERING.update(drawn)
        try:
            with context.Pool(workers) as pool:
                rendered = dict(zip(drawn, pool.map(_png_of, list(drawn), chunksize=1), strict=True))
        finally:
            _RENDERING.clear()
    return {name: rendered.get(name, fig) for name, fig in figures.items()}


def write(out, result: Reproduction, figures: dict[str, Figure | bytes], *, force: bool = False,
          force_option: str = "--force", workers: int | None = None) -> list[Path]:
    """Write :data:`FILES` and the figures to the folder ``out``.

    Parameters
    ----------
    out : str or path-like
        Created if needed; checked by :func:`check_out` before anything is written.
    result : Reproduction
    figures : dict of str to Figure or bytes
        From :func:`draw`; a figure may be given as its PNG file, already rendered (bytes).
    force : bool, optional
        Write into a non-empty folder, replacing the files an earlier reproduce wrote
        there (and links in their place); see :func:`check_out`.
    force_option : str, optional
        See :func:`check_out`.
    workers : int, optional
        Processes that render the figures, as for :func:`run`.

    Returns
    -------
    list of pathlib.Path
        The files written, :data:`MANIFEST` first.
    """
    as_instance(result, "result", Reproduction, "a Reproduction (see reproduce.run)")
    names = [*FILES, *(f"{FIGURES}/{name}" for name in figures)]
    out = check_out(out, names, force=force, force_option=force_option)
    png = _render(figures, workers)
    files = {"claims.csv": _csv(result.claims), "table2.csv": _csv(result.table2),
             "cases.csv": _csv(result.rows), "nonlinear.csv": _csv(result.nonlinear),
             "README.md": lambda path: path.write_text(readme(result, figures)),
             **{f"{FIGURES}/{name}": functools.partial(Path.write_bytes, data=data)
                for name, data in png.items()}}
    return _output.install(out, files, _manifest(out), what=_JOB,
                           note=" (README.md there says what each is)")


def _sampling_note(result: Reproduction) -> str:
    """A line when a paper method's sampled loop is unstable at the plan's dt."""
    radius = {n: result.runs[n][paper_method(c)].spectral_radius
              for n, c in result.plan.cases.items()}
    unstable = {n: rho for n, rho in radius.items() if rho >= 1.0}
    if not unstable:
        return ""
    return (f"Note: at dt = {result.plan.dt:g} s the sampled LQR loop of case(s) "
            f"{sorted(unstable)} is unstable (spectral radius up to {max(unstable.values()):.3g}): "
            f"they diverge, and the claims that need them cannot be judged. The loops are "
            f"stable for dt <= 0.03 s (default 0.01 s).")


def _method_key(label: str) -> str:
    """The key of :data:`r50lib.cases.METHODS` whose label starts ``label``, else ``label``."""
    return next((k for k, m in METHODS.items() if label.startswith(m.label)), label)


def _table2_lines(table: pd.DataFrame) -> list[str]:
    """Table 2 as ``report`` prints it, in :data:`REPORT_WIDTH` columns: one row per case, method
    and frame, the methods by their key (a legend below), each MSE column in one format
    (:func:`r50lib.digits.column`)."""
    shown = pd.DataFrame({
        "case": table["case"],
        "method": [("paper" if src == "paper" else _method_key(m))
                   for src, m in zip(table["source"], table["method"], strict=True)],
        "frame": table["frame"],
        **{name: digits.column(table[c].to_numpy(float))
           for name, c in zip(metrics.TABLE2_COLUMNS, metrics.MSE_COLUMNS, strict=True)}})
    used = dict.fromkeys(k for k in shown["method"] if k in METHODS)
    legend = "; ".join(f"{k} = {METHODS[k].label}" for k in used)
    return [shown.to_string(index=False),
            *textwrap.wrap(f"Methods: paper = Table 2 as published; {legend}. The truth rows fly "
                           f"the same law's cruise design on the quasi-nonlinear R-50 (the truth "
                           f"model), inertial frame.", REPORT_WIDTH, initial_indent="  ",
                           subsequent_indent="  ")]


def report(result: Reproduction) -> str:
    """What ``reproduce`` prints: the Table 2 comparison and the paper's claims, each
    with its verdict and the figures behind it (the paper's, ours per frame and on the
    truth model)."""
    as_instance(result, "result", Reproduction, "a Reproduction (see reproduce.run)")
    frames = [f"  {claims.FRAMES[k].name}: {claims.FRAMES[k].meaning}" for k in result.flights]
    linear = sum(claims.FRAMES[k].plant == "linear" for k in result.flights)
    where = f"in {linear} frames of the linear model" + (
        " and on the truth model" if linear < len(frames) else "")
    note = _sampling_note(result)
    return "\n".join([*([note, ""] if note else []),
                      "Table 2: tracking error (MSE; velocities (ft/s)^2, positions ft^2; "
                      "- = diverged)", *_table2_lines(result.table2), "",
                      f"The paper's claims, each judged {where}:", *frames, "",
                      *claims.claim_lines(result.claims), "",
                      *_truth_lines(result.nonlinear)])


def _truth_lines(nonlinear: pd.DataFrame) -> list[str]:
    """The flights of ``nonlinear.csv``, one line each: RMS and largest inertial error."""
    lines = [f"Beyond the paper: each case on the quasi-nonlinear R-50 (the truth model), along "
             f"the feasible version of its trajectory ({NONLINEAR_MAX_ACCEL:g} ft/s^2), "
             f"inertial frame (nonlinear.csv):"]
    for row in nonlinear.itertuples(index=False):
        verdict = "tracks" if row.tracks else ("diverges" if not row.stable else "loses the path")
        lines.append(f"  Case {row.case}, {row.method}: RMS N/E/A {row.rms_n:.3g}/{row.rms_e:.3g}/"
                     f"{row.rms_a:.3g} ft, largest error {row.max_error:.3g} ft: {verdict}")
    return lines


def _table(rows: Iterable[tuple[str, ...]], header: tuple[str, ...]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def readme(result: Reproduction, figures: Iterable[str] | None = None) -> str:
    """``README.md`` of the output folder: each file, each column with its unit, the
    frames, and per row of ``cases.csv`` its method and sample period.

    Parameters
    ----------
    result : Reproduction
    figures : iterable of str, optional
        The figure file names (default :attr:`Plan.figures`).
    """
    as_instance(result, "result", Reproduction, "a Reproduction (see reproduce.run)")
    planned = result.plan
    figures = list(planned.figures if figures is None else figures)
    captions = {f"fig{n:02d}.png": f"analog of the paper's Fig. {n}: {cap}, Case {c.number} "
                                   f"({c.weights}), flown by {METHODS[paper_method(c)].label}"
                for c in planned.cases.values() for n, cap in zip(c.figures, c.captions,
                                                                  strict=True)}
    captions[TABLE2_FIGURE] = ("Table 2 as bars on a log scale: the paper's MSE and ours in each "
                               "frame and on the truth model")
    captions.update({_nonlinear_figure(n): f"Case {n}'s flights of `nonlinear.csv`: plan view, "
                                           f"altitude, heading error and inertial error"
                     for n in planned.cases})
    frames = [k for k in result.flights]
    methods = sorted({(n, k) for n, keys in planned.methods.items() for k in keys})
    lines = [
        "# Results of `python -m r50lib reproduce`",
        "",
        f"Written by r50lib at dt = {planned.dt:g} s (the controller sample period). Every "
        f"file is regenerated by the command; do not edit them by hand. `{MANIFEST}` lists "
        f"the files the command wrote here: run again with `--force`, it replaces those and "
        f"refuses to replace any other file.",
        "Numbers have 4 significant digits. A run that diverged (a state beyond "
        f"{metrics.DIVERGENCE_THRESHOLD:g} ft, ft/s or rad, or not finite) has empty measure "
        "cells and `stable = False`.",
        "",
        "## Files",
        "",
        *_table([("`claims.csv`", "one row per claim of the paper: the paper's figure, ours "
                                  "in each frame and on the truth model, and whether it holds"),
                 ("`table2.csv`", "the paper's Table 2 and ours, per case, source and frame"),
                 ("`cases.csv`", "one row per case and method flown: every measure"),
                 ("`nonlinear.csv`", "beyond the paper: each case flown on the quasi-nonlinear "
                                     "R-50 (the truth model) along the feasible version of its "
                                     "trajectory, by the paper's law and the flight-worthy "
                                     "tracker, measured in the inertial frame"),
                 ("`README.md`", "this file"),
                 (f"`{MANIFEST}`", "the files reproduce wrote here (the only ones `--force` "
                                   "replaces)"),
                 *((f"`{FIGURES}/{name}`", captions.get(name, "")) for name in figures)],
                ("file", "what it is")),
        "",
        "## Frames, and the truth model",
        "",
        "Each case's paper method is measured in three frames of its flight on the linear "
        "model (`body`, `local`, `inertial`), and the paper's law is also flown on the truth "
        "model and measured in the inertial frame (`truth`: another plant, not a frame, and "
        "for Cases 3-4 another law, the saturated LQR). These keys are the `frame` column "
        "of `table2.csv` and the columns of `claims.csv`. The three frames agree while the "
        "attitude is small; with the Case 3-4 weights the heading swings far from zero and "
        "they part.",
        "",
        *_table(((f"`{k}`", claims.FRAMES[k].name, claims.FRAMES[k].meaning)
                 for k in frames), ("key", "name", "what is measured")),
        "",
        "## Columns of `claims.csv`",
        "",
        *_table([("`claim`", "short name of the claim"),
                 ("`statement`", "the claim in words, with the test applied"),
                 ("`measure`", "what the figures of the paper and ours are"),
                 ("`paper`", "the paper's own figure"),
                 *((f"`{k}`", f"our figure, {claims.FRAMES[k].name}") for k in frames),
                 *((f"`{k}_holds`", f"True or False: whether the claim holds there "
                                    f"({claims.FRAMES[k].name}); empty when it cannot be "
                                    f"judged (a run diverged)")
                   for k in frames),
                 ("`verdict`", "holds / does not hold / holds only in the named frame(s); "
                               "where a claim holds only by construction of the law flown "
                               "(the saturated LQR clips its inputs to the limits), it says so")],
                ("column", "meaning")),
        "",
        "## Columns of `table2.csv`",
        "",
        *_table([("`case`", "1-4 (Section 4)"),
                 ("`source`", "`paper` (Table 2 as published) or `r50lib` (ours)"),
                 ("`method`", "the method flown: the paper's method of the case (on the truth "
                              "model, its feedback form: the saturated LQR for Cases 3-4)"),
                 ("`frame`", "see Frames; the paper's rows are marked `local`: the paper says "
                             "that its results are presented in the local horizon frame "
                             "(Section 4, eqs. 57-58), and Table 2's columns carry the names "
                             "of eq. (58), though Table 2 itself names no frame"),
                 *((f"`{c}`", metrics.DESCRIPTIONS[c]) for c in metrics.MSE_COLUMNS)],
                ("column", "meaning")),
        "",
        "## Columns of `cases.csv`",
        "",
        *_table([("`case`", "1-4 (Section 4)"), ("`method`", "the method flown (rows below)"),
                 *((f"`{c}`", metrics.DESCRIPTIONS[c] + (", in the local frame of eq. (58)"
                                                         if c.startswith("mse_") else ""))
                   for c in metrics.SUMMARY_COLUMNS),
                 ("`diverged_at`", "time in s at which the run diverged; empty if it did not"),
                 ("`dt`", "the sample period of the run, s (receding horizon runs on a grid "
                          "no finer than 0.05 s)")],
                ("column", "meaning")),
        "",
        "## The rows of `cases.csv`",
        "",
        *_table(((str(row.case), row.method,
                  "yes" if row.method == METHODS[paper_method(planned.cases[row.case])].label
                  else "no", f"{row.dt:g}", str(bool(row.stable)))
                 for row in result.rows.itertuples(index=False)),
                ("case", "method", "the paper's method", "dt (s)", "stable")),
        "",
        f"Methods flown: {', '.join(sorted({METHODS[k].label for _, k in methods}))}. "
        "Cases 1-2 are the paper's unbounded LQR (eq. 33); Cases 3-4 the bounded optimum "
        "(eqs. 49-56), followed by the other methods to show what the limits cost.",
        "",
        "## `nonlinear.csv`: the cases on the truth model",
        "",
        "Every flight above runs on the linear model the controller was designed on. "
        "`nonlinear.csv` flies each case on the quasi-nonlinear R-50 of `r50lib.nonlinear` "
        "(hover aerodynamics, exact gravity, rigid-body terms, Euler kinematics, inertial "
        "position), from hover, along the **feasible** version of the case's trajectory "
        f"(trapezoidal speed profiles from rest to rest at {NONLINEAR_MAX_ACCEL:g} ft/s^2, "
        "`r50lib.trajectories.feasible_trajectory`: a sharp corner at 10 ft/s cannot be "
        "flown with 5 deg of cyclic), at the same dt, in three rows per case: the paper's "
        "law as published (designed on the cruise model; unbounded for Cases 1-2, the "
        "saturated LQR of eq. 56 with p = Kx for Cases 3-4: the bounded optimum is an open-loop plan, "
        "not a feedback law), the same weights designed on the hover model, and the "
        "flight-worthy tracker of `r50lib.flight`. Every error is inertial: where the "
        "helicopter is against where the reference is.",
        "",
        *_table([("`case`", "1-4 (Section 4)"), ("`method`", "the controller flown"),
                 ("`design_model`", "the model the controller was designed on"),
                 ("`trajectory`", "the reference flown (the feasible version of the case's)"),
                 ("`truth_model`", "the model flown"), ("`frame`", "`inertial`"),
                 *((f"`{c}`", metrics.DESCRIPTIONS[c] + ", inertial frame")
                   for c in metrics.MSE_COLUMNS),
                 *((f"`rms_{a}`", f"RMS inertial position error in {a.upper()}, ft")
                   for a in "nea"),
                 ("`max_error`", "largest 3-D inertial position error, ft"),
                 ("`max_heading_error_deg`", "largest heading error against the controller's "
                                             "heading reference, deg"),
                 *((f"`{c}`", metrics.DESCRIPTIONS[c]) for c in metrics.PEAK_COLUMNS),
                 ("`saturated_fraction`", metrics.DESCRIPTIONS["saturated_fraction"]),
                 ("`stable`", "the flight stayed finite (and, for the paper's law, its "
                              "continuous design is stable): a flight can be stable and "
                              "still lose the path, see `tracks`"),
                 ("`divergence_time`", "time in s at which the flight diverged; empty if it "
                                       "did not"),
                 ("`dt`", "the controller's sample period, s"),
                 ("`tracks`", f"stable and the largest inertial error at most "
                              f"{TRACK_BOUND:g} ft")],
                ("column", "meaning")),
        "",
    ]
    return "\n".join(lines)


def reproduce(out="results", *, force: bool = False, dt=0.01, progress: bool = True,
              stream=None, methods=None, force_option: str = "--force",
              workers: int | None = None) -> pd.DataFrame:
    """Run Cases 1-4 and write the claims, Table 2, ``cases.csv``, the figures and a
    README to ``out``.

    :func:`plan`, :func:`check_out`, :func:`run`, :func:`draw`, :func:`write` and
    :func:`report` in turn. In two or more processes, each figure is drawn and rendered
    by a worker as soon as the flights it shows are flown, while the others still fly;
    the files are the same as in one.

    Parameters
    ----------
    out : str or path-like, optional
        Output folder (default ``results``); created if needed. Must be empty unless
        ``force``, and not one of r50lib's own folders.
    force : bool, optional
        Write into a non-empty folder, replacing the files an earlier reproduce wrote
        there (:data:`MANIFEST`; any other file of the same name is refused, and a link in
        their place is replaced, never followed).
    dt : float, optional
        Controller sample period in s, ``0 < dt <= 0.1`` (default 0.01, 100 Hz); see
        :func:`plan`.
    progress : bool, optional
        Show progress bars (on stderr).
    stream : file-like, optional
        Where the comparison and the claims are printed; default stdout.
    methods : sequence of str, optional
        See :func:`plan`.
    force_option : str, optional
        How the caller spells ``force`` in the message for a non-empty folder.
    workers : int, optional
        Processes that fly and draw (default two where there are two cores; the results
        are the same for any number): :func:`run`.

    Returns
    -------
    pandas.DataFrame
        The ``cases.csv`` table.

    Raises
    ------
    ValueError
        Before any work, for an output path that cannot be written (:func:`check_out`),
        ``dt`` out of range, methods that leave out a case's paper method, or ``workers``
        not an integer >= 1.
    r50lib.Interrupted
        On Ctrl-C once the files are written, saying so (before, nothing is written).
    """
    as_instance(progress, "progress", bool, "True or False")
    _workers(workers, 1)
    planned = plan(dt=dt, methods=methods)
    out = check_out(out, planned.outputs, force=force, force_option=force_option)
    stream = sys.stdout if stream is None else stream
    result, figures = _flown(planned, progress=progress, workers=workers, render=True)
    if figures is None:
        figures = draw(result, progress=progress)
    written = write(out, result, figures, force=force, force_option=force_option,
                    workers=workers)
    try:
        print(report(result), file=stream)
    except KeyboardInterrupt:
        raise _output.Interrupted(f"reproduce had written its {len(written)} files to {out} "
                                 f"(README.md there says what each is); only the printed "
                                 f"report is missing", then="") from None
    print(f"\nwrote {len(written)} files to {out}: {', '.join(FILES)}, {len(figures)} "
          f"figures in {out / FIGURES} and {MANIFEST} (README.md says what each is)",
          file=stream)
    return result.rows
