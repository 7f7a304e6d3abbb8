"""The paper's four simulation cases (Section 4) and the methods that fly them.

``data/cases.csv`` holds the cases: the reference trajectory, the weights
``eta``, ``Q = q I_17``, ``R = r I_4`` of eq. (44) and whether the inputs are bounded
by eqs. (45)-(48). Cases 1-2: ``eta = 0.01, q = r = 0.01``, unbounded; Cases 3-4:
``eta = 5, q = r = 1``, bounded.

:data:`METHODS` is the registry of the ways to fly a case. A bounded case runs every
method, bounded ones first, and the first bounded method stands for the paper's
bounded optimum (Section 3.3); an unbounded case runs the unbounded methods, the
first being the paper's LQR law (eq. 33) (:func:`paper_method`). The bounded methods
are the bounded optimum of :func:`r50lib.bounded.optimal` (the paper's method of
Cases 3-4), the saturated LQR law (eq. 56 with p = K x) and receding horizon
(:func:`r50lib.bounded.mpc`). Adding a method is one entry
``key: Method(label, fly, bounded)``; ``fly(design, reference, dt, limits)`` returns
a :class:`r50lib.simulation.Simulation` (:meth:`Simulation.from_states` builds one
from states and inputs), normally on the grid ``reference.resample(dt)``; receding
horizon uses a grid no finer than :data:`MPC_MIN_DT`.

The sample period
-----------------
The jobs accept ``0 < dt <=`` :data:`MAX_DT` (:func:`sample_period`) and every such
``dt`` completes. The sampled LQR loops of the paper's weights lose stability above
about 0.031 s (Cases 3-4) and 0.033 s (Cases 1-2): their fastest closed-loop pole is
near -60 1/s. Such a run is a result, not an error: it diverges, its measures are
empty and ``stable`` is False. A ``dt`` so small that the flights cannot fit in
memory is refused before any work (:func:`memory_estimate`).

The results of a case: :func:`case_rows` (its rows of ``cases.csv``) and
:meth:`Case.figure_title` (the titles of our analogs of Figs. 2-13); Table 2 and
the paper's claims are judged in :mod:`r50lib.claims`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import bounded, metrics
from ._paths import DATA_DIR
from ._validation import as_choice, as_finite_float, as_instance, as_names, as_progress, read_csv
from .model import r50
from .simulation import FLOATS_PER_SAMPLE, Simulation, simulate
from .tracking import TrackingDesign, design
from .trajectories import PAPER_TRAJECTORIES, Reference, paper_trajectory

__all__ = [
    "Case",
    "Method",
    "METHODS",
    "FIGURE_KINDS",
    "ROW_COLUMNS",
    "MAX_DT",
    "FIGURE_FLOATS_PER_SAMPLE",
    "sample_period",
    "weights_text",
    "load_cases",
    "case_methods",
    "paper_method",
    "memory_estimate",
    "run_case",
    "case_rows",
    "paper_table2",
]

#: Columns of ``cases.csv`` written by ``python -m r50lib reproduce``: the measures of
#: :func:`r50lib.metrics.summary` (:data:`r50lib.metrics.SUMMARY_COLUMNS`), the time in
#: s at which a diverged run passed :data:`r50lib.metrics.DIVERGENCE_THRESHOLD` (NaN
#: for a run that did not) and the sample period ``dt`` (s) of the run (receding horizon
#: runs on a coarser grid than the others; costs compare best on one grid).
ROW_COLUMNS = ("case", "method") + metrics.SUMMARY_COLUMNS + ("diverged_at", "dt")
#: The figure kinds of a case, in the order of :attr:`Case.figures` (trajectory,
#: velocity and control: e.g. Figs. 2, 3 and 4 for Case 1).
FIGURE_KINDS = ("trajectory", "velocity", "control")
#: Largest controller sample period in s accepted by the command-line jobs: the
#: trajectory files are sampled every 0.1 s, and a coarser controller would skip their
#: corners (see the module docstring for what happens between 0.03 s and this).
MAX_DT = 0.1
#: float64 values the three figures of a case hold per sample of its run (their line
#: data: 4 paths in 3-D and plan view, 3 x 3 velocity curves, 4 x 2 input steps, with
#: matplotlib's copies); 195 measured with tracemalloc at dt = 0.01 s.
FIGURE_FLOATS_PER_SAMPLE = 200

_CASE_COLUMNS = ("case", "trajectory", "eta", "q", "r", "bounded", "fig_trajectory",
                 "fig_velocity", "fig_control", "caption_trajectory", "caption_velocity",
                 "caption_control")


def weights_text(eta, q, r) -> str:
    """``eta``, ``Q = q I_17`` and ``R = r I_4`` as the paper's captions write them.

    Examples
    --------
    >>> weights_text(5, 1, 1), weights_text(0.01, 0.01, 0.01)
    ('eta = 5, Q = I17, R = I4', 'eta = 0.01, Q = 0.01 I17, R = 0.01 I4')
    """
    def times(scale: float, identity: str) -> str:
        return identity if scale == 1 else f"{scale:g} {identity}"

    return f"eta = {eta:g}, Q = {times(q, 'I17')}, R = {times(r, 'I4')}"


@dataclass(frozen=True)
class Case:
    """One of the paper's simulation cases (Section 4).

    Attributes
    ----------
    number : int
        1-4.
    trajectory : str
        Name in :data:`r50lib.trajectories.PAPER_TRAJECTORIES`.
    eta, q, r : float
        Weights: ``eta`` of eq. (37), ``Q = q I_17``, ``R = r I_4`` (eq. 44).
    bounded : bool
        Whether the inputs are limited by eqs. (45)-(48).
    figures : tuple of int
        The paper's figure numbers: trajectory, velocity, control.
    captions : tuple of str
        Their captions, without the weights.
    """

    number: int
    trajectory: str
    eta: float
    q: float
    r: float
    bounded: bool
    figures: tuple[int, int, int]
    captions: tuple[str, str, str]

    @property
    def weights(self) -> str:
        """The weights as the paper's captions write them (:func:`weights_text`)."""
        return weights_text(self.eta, self.q, self.r)

    def reference(self) -> Reference:
        """The case's reference trajectory (``data/trajectories/``)."""
        return paper_trajectory(self.trajectory)

    def design(self, condition: str = "cruise") -> TrackingDesign:
        """The LQR tracking design of eqs. (40)-(44) for the case's weights."""
        return design(r50(condition), self.eta, self.q, self.r)

    def figure_title(self, kind: str, note: str | None = None) -> str:
        """The title of our analog of the case's figure of ``kind``.

        ``"Fig. <n> (r50lib): <caption>, <weights>"`` and, on a second line, ``note``
        (e.g. the label of the method flown).

        Parameters
        ----------
        kind : {"trajectory", "velocity", "control"}
            :data:`FIGURE_KINDS`.
        note : str, optional

        Examples
        --------
        >>> case = load_cases()[1]
        >>> case.figure_title("control", "unbounded LQR (eq. 33)").splitlines()[1]
        'unbounded LQR (eq. 33)'
        >>> case.figure_title("trajectory")[:15]
        'Fig. 2 (r50lib)'
        """
        i = FIGURE_KINDS.index(as_choice(kind, "kind", FIGURE_KINDS))
        title = f"Fig. {self.figures[i]} (r50lib): {self.captions[i]}, {self.weights}"
        return f"{title}\n{note}" if note else title


@dataclass(frozen=True)
class Method:
    """A way to fly a case.

    Attributes
    ----------
    label : str
        Name in tables and figures.
    fly : callable
        ``fly(design, reference, dt, limits) -> Simulation``.
    bounded : bool
        True if the method keeps the inputs within the limits.
    floats_per_sample : int, optional
        float64 values a flight and its measures hold per sample of its grid at their
        peak (:func:`memory_estimate`); default that of the sampled loop,
        :data:`r50lib.simulation.FLOATS_PER_SAMPLE`.
    min_dt : float, optional
        The method's grid is ``max(dt, min_dt)`` (s); default 0.
    stepwise : bool, optional
        True if the method solves one problem per sample and ``fly`` takes
        ``progress=`` (see :func:`run_case`); default False.
    """

    label: str
    fly: Callable[[TrackingDesign, Reference, float, object], Simulation]
    bounded: bool
    floats_per_sample: int = FLOATS_PER_SAMPLE
    min_dt: float = 0.0
    stepwise: bool = False


def _lqr(design, reference, dt, limits) -> Simulation:
    return simulate(design, reference, dt, limits=limits)


def _optimal(design, reference, dt, limits) -> Simulation:
    return bounded.optimal(design, reference, dt=dt, limits=limits)


#: Receding horizon in ``reproduce``: :data:`r50lib.bounded.COMPARE_HORIZON` of preview
#: on a grid no finer than 0.05 s (one solve per step; 0.01 s would take minutes).
MPC_HORIZON = bounded.COMPARE_HORIZON
MPC_MIN_DT = 0.05


def _mpc(design, reference, dt, limits, progress=None) -> Simulation:
    return bounded.mpc(design, reference, dt=max(dt, MPC_MIN_DT), horizon=MPC_HORIZON,
                       limits=limits, progress=progress)


#: Peak float64 values per sample of the bounded optimum: its interior-point iterate
#: and Newton direction per stage (u, z, costate, two multiplier and slack sets, the
#: residuals: about 150) and, per block of 10 stages, the condensed factorization (a
#: 40 x 40 Cholesky factor, 40 x 17 gains, two 17 x 17 matrices: about 290 a stage),
#: with the solver's temporaries; 951 measured with tracemalloc at dt = 0.01 s. Receding
#: horizon holds one window at a time: 242 per sample of its grid, measured likewise.
_OPTIMAL_FLOATS, _MPC_FLOATS = 1000, 250

#: Registry of methods, in row order (see the module docstring).
METHODS: dict[str, Method] = {
    "optimal": Method("bounded optimum (eqs. 49-56)", _optimal, bounded=True,
                      floats_per_sample=_OPTIMAL_FLOATS),
    "saturated": Method("saturated LQR (eq. 56 with p = Kx)", bounded.saturated, bounded=True),
    "mpc": Method(f"receding horizon ({MPC_HORIZON:g} s preview)", _mpc, bounded=True,
                  floats_per_sample=_MPC_FLOATS, min_dt=MPC_MIN_DT, stepwise=True),
    "lqr": Method("unbounded LQR (eq. 33)", _lqr, bounded=False),
}


def sample_period(dt) -> float:
    """``dt`` as a float in (0, :data:`MAX_DT`] s, or ValueError naming ``dt``.

    Every such ``dt`` flies (see the module docstring): above about 0.03 s the sampled
    LQR loops diverge, which is reported, not raised; :func:`memory_estimate` bounds it
    from below.
    """
    dt = as_finite_float(dt, "dt", positive=True)
    if dt > MAX_DT:
        raise ValueError(f"dt must be in (0, {MAX_DT:g}] s, got {dt:g}")
    return dt


def load_cases(path=None) -> dict[int, Case]:
    """Read the cases from ``data/cases.csv`` (or ``path``).

    Parameters
    ----------
    path : str or path-like, optional
        A CSV with the columns of ``data/cases.csv``.

    Returns
    -------
    dict of int to Case
        Keyed by case number.

    Raises
    ------
    ValueError
        For a missing, empty or unparsable file, a missing column, an unknown
        trajectory, a non-positive weight or a ``bounded`` value other than True/False.
    """
    path = DATA_DIR / "cases.csv" if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"path: no such file {str(path)!r}")
    frame = read_csv(path, f"a table of cases with the columns {list(_CASE_COLUMNS)}",
                     dtype={"bounded": str})
    missing = [c for c in _CASE_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    out: dict[int, Case] = {}
    for row in frame.itertuples(index=False):
        where = f"{path}, case {row.case}"
        as_choice(row.trajectory, f"{where}: trajectory", PAPER_TRAJECTORIES)
        as_choice(row.bounded, f"{where}: bounded", ("True", "False"))
        weights = {k: as_finite_float(getattr(row, k), f"{where}: {k}", positive=True)
                   for k in ("eta", "q", "r")}
        number = int(row.case)
        if number in out:
            raise ValueError(f"{path}: case {number} appears twice")
        out[number] = Case(
            number=number, trajectory=row.trajectory, bounded=row.bounded == "True",
            figures=(int(row.fig_trajectory), int(row.fig_velocity), int(row.fig_control)),
            captions=(row.caption_trajectory, row.caption_velocity, row.caption_control),
            **weights,
        )
    return out


def case_methods(case: Case) -> tuple[str, ...]:
    """Keys of :data:`METHODS` run for ``case``, the paper's method first.

    A bounded case runs the bounded methods and then the unbounded ones (to show
    what the limits cost); an unbounded case runs the unbounded methods.
    """
    as_instance(case, "case", Case, "a Case (see load_cases)")
    bounded = tuple(k for k, m in METHODS.items() if m.bounded)
    unbounded = tuple(k for k, m in METHODS.items() if not m.bounded)
    return bounded + unbounded if case.bounded else unbounded


def paper_method(case: Case) -> str:
    """The key of the paper's method of ``case``: the first of :func:`case_methods`
    (the bounded optimum for a bounded case, unbounded LQR otherwise).

    Examples
    --------
    >>> cases = load_cases()
    >>> paper_method(cases[1]), paper_method(cases[3])
    ('lqr', 'optimal')
    """
    return case_methods(case)[0]


def memory_estimate(cases: dict[int, Case], methods: dict[int, tuple[str, ...]], dt) -> float:
    """Bytes the flights of ``methods`` and the figures of the paper's methods would hold.

    The sum over the cases of ``8 floats_per_sample`` bytes (:class:`Method`) per sample
    of each method's grid (``reference.samples(max(dt, min_dt))``), plus
    :data:`FIGURE_FLOATS_PER_SAMPLE` per sample of the case's first method. Nothing is
    allocated: ``reproduce`` compares it with the memory available before any work.

    Parameters
    ----------
    cases : dict of int to Case
    methods : dict of int to tuple of str
        Per case, keys of :data:`METHODS`, the figures' method first.
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    float
        ``inf`` for a ``dt`` so small that a sample count overflows.
    """
    as_instance(cases, "cases", Mapping, "a mapping of case number to Case (load_cases)")
    as_instance(methods, "methods", Mapping, "a mapping of case number to method keys")
    dt = as_finite_float(dt, "dt", positive=True)
    total = 0.0
    for number, keys in methods.items():
        reference = cases[number].reference()
        grids = [reference.samples(max(dt, METHODS[k].min_dt)) for k in keys]
        total += sum(METHODS[k].floats_per_sample * n for k, n in zip(keys, grids, strict=True))
        total += FIGURE_FLOATS_PER_SAMPLE * grids[0]
    return 8.0 * total


def run_case(case: Case, dt=0.01, *, limits=None, methods=None,
             progress=None) -> dict[str, Simulation]:
    """Fly one case with each of its methods.

    Parameters
    ----------
    case : Case
    dt : float, optional
        Controller sample period in s, > 0 (default 0.01, 100 Hz).
    limits : optional
        Input limits in degrees (:func:`r50lib.limits.to_bounds`); default eqs. (45)-(48).
    methods : sequence of str, optional
        Keys of :data:`METHODS`; default :func:`case_methods`.
    progress : callable, optional
        Passed to the stepwise methods (receding horizon): called as
        ``progress(done, total)`` after each of their samples.

    Returns
    -------
    dict of str to Simulation
        In the order of ``methods``.
    """
    as_instance(case, "case", Case, "a Case (see load_cases)")
    dt = as_finite_float(dt, "dt", positive=True)
    keys = case_methods(case) if methods is None else as_names(methods, "methods", tuple(METHODS))
    as_progress(progress)
    des, ref = case.design(), case.reference()
    return {key: (METHODS[key].fly(des, ref, dt, limits, progress=progress)
                  if METHODS[key].stepwise else METHODS[key].fly(des, ref, dt, limits))
            for key in keys}


def case_rows(case: Case, runs: dict[str, Simulation]) -> pd.DataFrame:
    """The ``cases.csv`` rows of one case: one per method, columns :data:`ROW_COLUMNS`."""
    as_instance(case, "case", Case, "a Case (see load_cases)")
    rows = [{"case": case.number, "method": METHODS[key].label,
             **metrics.summary(metrics.as_run(sim, f"runs[{key!r}]")),
             "diverged_at": sim.divergence_time, "dt": sim.dt} for key, sim in runs.items()]
    return pd.DataFrame(rows, columns=list(ROW_COLUMNS))


def paper_table2(path=None) -> pd.DataFrame:
    """The paper's Table 2 from ``data/table2_paper.csv`` (or ``path``), indexed by case."""
    path = DATA_DIR / "table2_paper.csv" if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"path: no such file {str(path)!r}")
    columns = ("case", *metrics.MSE_COLUMNS, "source")
    frame = read_csv(path, f"the paper's Table 2 with the columns {list(columns)}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    return frame.set_index("case")
