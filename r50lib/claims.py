"""What reproduces: the paper's Table 2 and its claims, judged in every frame.

The module holds one concept: the paper's claims, judged in each frame and on the truth model.

The paper states its results as a table of mean square errors (Table 2) and as
claims in words (Sections 4-5). Both are measured here on our flights of Cases 1-4,
each case flown by the paper's method (:func:`r50lib.cases.paper_method`: unbounded
LQR for Cases 1-2, the bounded optimum for Cases 3-4), in the three frames of the
linear model and on the truth model (the entries of :data:`FRAMES`):

- ``body``: the body-integrated position (x, y, -z) and velocity (u, v, -w), what
  the controller compares with the reference (eqs. 38-39);
- ``local``: eq. (58) applied to the position and the velocity, the local horizon
  frame in which the paper presents its results (Section 4; erratum 8);
- ``inertial``: the physical flight path, the local velocity of eq. (58) integrated;
- ``truth``: not a frame of the same flight but another plant: the paper's law flown
  on the quasi-nonlinear R-50 of :mod:`r50lib.nonlinear` (the truth model, not the
  model it was designed on), along the same reference, measured in the inertial
  frame (:func:`paper_law_on_truth`). For Cases 3-4 it is also another law: the
  bounded optimum is an open-loop plan, so the truth model flies the saturated LQR
  (eq. 56 with ``p = K x``), the feedback form of eq. (56) as the paper writes it.

The first three are views of one flight on the linear design model; they agree while
the attitude is small, and with the paper's Case 3-4 weights the heading swings far
from zero and they part (:mod:`r50lib.metrics`, notebook 05). The fourth is another
flight: the one that says what a helicopter flying the paper's law would do.

Frames
------
An entry of :data:`FRAMES` is ``key: Frame(name, meaning, view, plant)``:
``view(case, sim)`` takes a case and the flight of its paper method (a
:class:`r50lib.simulation.Simulation`) and returns the run to measure (a
:class:`r50lib.metrics.Run`, :func:`r50lib.metrics.as_run`), the frame of
:func:`r50lib.metrics.flown_path` to measure it in and the label of the method flown.
Adding an entry is enough for Table 2 (:func:`table2`), the claims (:func:`judge`),
``claims.csv``, the printed verdicts and the Table 2 figure to carry it. The ``truth``
entry is such an entry: its view flies the case on the truth model
(:func:`paper_law_on_truth`) and measures the flight in the inertial frame.

Claims
------
:data:`CLAIMS` lists the paper's claims, each with the paper's own figure and a test
that gives, per frame, our figure and whether the claim holds
(``judge(flights, paper) -> Finding``). A claim that needs a run which diverged or
was not flown cannot be judged in that frame (``holds = None``). A claim is judged on
the law flown, and a finding that holds by construction of that law (the saturated
LQR keeps its inputs within the limits because it clips them) says so, in its text
and in the verdict. :func:`verdict` sums the entries up: "holds", "does not hold", or
"holds only in the <frame> frame" (or "on the truth model, inertial frame").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import controller, digits, flight, metrics
from ._validation import as_instance
from .cases import METHODS, Case, paper_method, paper_table2
from .nonlinear import R50
from .simulation import Simulation

__all__ = ["Frame", "FRAMES", "TRUTH_STEP", "View", "Finding", "Claim", "CLAIMS", "TABLE2_COLUMNS",
           "truth_substeps", "paper_law_on_truth", "flights", "table2", "judge", "verdict",
           "claim_lines"]

#: Columns of ``table2.csv`` (:func:`table2`): the MSE of Table 2 in the paper's order
#: (:data:`r50lib.metrics.MSE_COLUMNS`: Vx, Vy, Vz, N, E, A).
TABLE2_COLUMNS = ("case", "source", "method", "frame") + metrics.MSE_COLUMNS


@dataclass(frozen=True)
class Frame:
    """A way to look at the flight of a case (see the module docstring).

    Attributes
    ----------
    name : str
        How verdicts and tables name it.
    meaning : str
        What is measured in it, in a few words.
    view : callable
        ``view(case, sim) -> (run, frame, method)``: the run to measure, a frame of
        :func:`r50lib.metrics.flown_path` and the label of the method flown.
    plant : {"linear", "truth"}, optional
        The model flown: the linear design model (a frame of its flight, the default)
        or the truth model (another flight).
    """

    name: str
    meaning: str
    view: Callable[[Case, Simulation], tuple[Simulation, str, str]]
    plant: str = "linear"


def _kinematic(frame: str) -> Callable[[Case, Simulation], tuple[Simulation, str, str]]:
    """The view of the flight itself in one of :data:`r50lib.metrics.FRAMES`."""
    return lambda case, sim: (sim, frame, METHODS[paper_method(case)].label)


#: The truth model's integration step is at most this (s): RK4 substeps of the sample
#: period (the rotor-fuselage modes reach 20 rad/s).
TRUTH_STEP = 0.01


def truth_substeps(dt: float) -> int:
    """RK4 substeps per sample period ``dt`` (s) that keep the truth model's step <=
    :data:`TRUTH_STEP`."""
    return max(1, int(np.ceil(dt / TRUTH_STEP - 1e-9)))


def paper_law_on_truth(case: Case, reference, dt: float):
    """The paper's law of ``case`` flown on the quasi-nonlinear R-50 (hover), inertial.

    The law as published: designed on the cruise model (``case.design()``), unbounded
    for Cases 1-2 (eq. 33) and the saturated LQR, eq. (56) with ``p = K x``, for Cases
    3-4. The bounded optimum, the paper's method of Cases 3-4, is an open-loop plan on
    the design model (:func:`r50lib.bounded.optimal`), not a feedback law: its feedback
    form as the paper writes it (eq. 56) is the saturated LQR. Returns a
    :class:`r50lib.flight.Flight` on ``reference`` at ``dt``.
    """
    bounds = "saturate" if case.bounded else None
    law = controller.paper_law(case.design(), reference, dt, bounds=bounds)
    return flight.fly(R50(), law, reference, dt, substeps=truth_substeps(dt))


def _truth_label(case: Case) -> str:
    """The label of the truth model's view of ``case``: the law :func:`paper_law_on_truth` flies."""
    return (f"{METHODS['saturated' if case.bounded else 'lqr'].label}, cruise design, on the "
            f"quasi-nonlinear R-50")


def _on_truth(case: Case, sim: Simulation):
    return paper_law_on_truth(case, sim.reference, sim.dt), "inertial", _truth_label(case)


#: What every claim and Table 2 are judged in, in the order shown: the three frames of
#: the linear model's flight, then the flight on the truth model (inertial frame).
FRAMES: dict[str, Frame] = {
    "body": Frame("body-integrated", "the body-integrated position and the body velocity, "
                  "what the controller tracks (eqs. 38-39)", _kinematic("body")),
    "local": Frame("local (eq. 58)", "eq. (58) applied to position and velocity, as the "
                   "paper prints its results", _kinematic("local")),
    "inertial": Frame("inertial", "the physical flight path: the local velocity of eq. (58) "
                      "integrated", _kinematic("inertial")),
    "truth": Frame("truth model, inertial", "not a frame but another plant: the paper's law "
                   "flying the quasi-nonlinear R-50 (the truth model) on the same reference, in "
                   "the inertial frame; for Cases 3-4 another law too, the saturated LQR (eq. "
                   "56 with p = Kx, the feedback form of the bounded law)", _on_truth,
                   plant="truth"),
}


@dataclass(frozen=True)
class View:
    """One case's run seen in one frame: what the claims measure.

    Attributes
    ----------
    run : r50lib.metrics.Run
        The flight of the case's paper method (:class:`r50lib.simulation.Simulation`) or,
        for the ``truth`` entry, the paper's law flown on the truth model
        (:class:`r50lib.flight.Flight`).
    frame : str
        The frame of :func:`r50lib.metrics.flown_path` it is measured in.
    method : str
        Label of the method flown (:data:`r50lib.cases.METHODS`).
    """

    run: metrics.Run
    frame: str
    method: str

    def mse(self) -> np.ndarray:
        """Table 2's six MSE (Vx, Vy, Vz, N, E, A); NaN if the run diverged."""
        return metrics.tracking_mse(self.run, self.frame).to_numpy()

    def position_error(self) -> np.ndarray:
        """Flown minus reference position, N, E, A in ft, per sample."""
        return metrics.flown_path(self.run, self.frame)[0] - self.run.reference.position

    def peak_over_limit(self) -> float:
        """The largest peak input over its limit (eqs. 45-48); NaN if the run diverged."""
        if self.run.diverged:
            return float("nan")
        return float(metrics.peak_over_limit(metrics.peak_abs(self.run.u), self.run.upper))

    @property
    def why_unmeasured(self) -> str:
        """``"diverged at t = 1.6 s"`` for a diverged run, else ``""``."""
        return f"diverged at t = {self.run.divergence_time:.1f} s" if self.run.diverged else ""


def flights(cases: Mapping[int, Case], runs: Mapping[int, Mapping[str, Simulation]], *,
            on_truth: Mapping[int, flight.Flight] | None = None) -> dict[str, dict[int, View]]:
    """Each case's paper method seen in each frame of :data:`FRAMES`.

    Parameters
    ----------
    cases : mapping of int to Case
    runs : mapping of int to mapping of str to Simulation
        Per case number, the flights by method key (:func:`r50lib.cases.run_case`);
        each must hold the case's paper method (:func:`r50lib.cases.paper_method`).
    on_truth : mapping of int to r50lib.flight.Flight, optional
        The ``truth`` entry's flights, already flown (in another process, say): per case
        number, :func:`paper_law_on_truth` on the paper method's reference and dt. Default:
        flown here.

    Returns
    -------
    dict of str to dict of int to View
        By frame key, then case number.

    Raises
    ------
    ValueError
        If a case's runs lack its paper method: Table 2 and the claims are about the
        paper's method, never a stand-in; or if a flight of ``on_truth`` is missing or flew
        another reference or dt.
    """
    as_instance(cases, "cases", Mapping, "a mapping of case number to Case (load_cases)")
    as_instance(runs, "runs", Mapping, "a mapping of case number to runs by method")
    chosen = {}
    for number, by_method in runs.items():
        case = as_instance(cases[number], f"cases[{number}]", Case, "a Case (see load_cases)")
        key = paper_method(case)
        if key not in by_method:
            raise ValueError(f"runs[{number}] has no run of Case {number}'s paper method "
                             f"{key!r} ({METHODS[key].label}); Table 2 and the claims use it")
        chosen[number] = (case, metrics.as_run(by_method[key], f"runs[{number}][{key!r}]"))
    given = {} if on_truth is None else _given_truth(on_truth, chosen)
    out: dict[str, dict[int, View]] = {}
    for fkey, frame in FRAMES.items():
        out[fkey] = {}
        for number, (case, sim) in sorted(chosen.items()):
            run, kind, label = ((given[number], "inertial", _truth_label(case))
                                if frame.plant == "truth" and given else frame.view(case, sim))
            out[fkey][number] = View(run=metrics.as_run(run, f"the {fkey} view of Case {number}"),
                                       frame=kind, method=label)
    return out


def _given_truth(on_truth, chosen) -> dict[int, flight.Flight]:
    """``on_truth`` checked against the paper methods' runs (see :func:`flights`)."""
    as_instance(on_truth, "on_truth", Mapping, "a mapping of case number to Flight")
    for number, (_, sim) in chosen.items():
        if number not in on_truth:
            raise ValueError(f"on_truth has no flight of Case {number}")
        flown = as_instance(on_truth[number], f"on_truth[{number}]", flight.Flight,
                            "a Flight (see claims.paper_law_on_truth)")
        if not (flown.dt == sim.dt and np.array_equal(flown.reference.t, sim.reference.t)
                and np.array_equal(flown.reference.position, sim.reference.position)):
            raise ValueError(f"on_truth[{number}] flew another reference or dt than Case "
                             f"{number}'s paper method ({sim.dt:g} s): fly it with "
                             f"claims.paper_law_on_truth(case, run.reference, run.dt)")
    return dict(on_truth)


def _as_flights(flown) -> None:
    """TypeError unless ``flown`` is what :func:`flights` returns."""
    as_instance(flown, "flown", Mapping, "the flights of claims.flights")
    for fkey, by_case in flown.items():
        as_instance(by_case, f"flown[{fkey!r}]", Mapping, "a mapping of case number to View")
        for number, seen in by_case.items():
            as_instance(seen, f"flown[{fkey!r}][{number}]", View, "a View")


def table2(flown: Mapping[str, Mapping[int, View]], paper: pd.DataFrame | None = None
           ) -> pd.DataFrame:
    """Table 2, the paper's and ours side by side, ours in every frame.

    Parameters
    ----------
    flown : mapping
        :func:`flights`.
    paper : pandas.DataFrame, optional
        :func:`r50lib.cases.paper_table2` (the default).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`TABLE2_COLUMNS`; per case the paper's row (source ``"paper"``,
        frame ``"local"``, where Table 2 has one) then ours (source ``"r50lib"``, one
        row per frame of :data:`FRAMES`). A diverged run's MSE are NaN.
    """
    _as_flights(flown)
    paper = paper_table2() if paper is None else paper
    numbers = sorted({n for by_case in flown.values() for n in by_case})
    out = []
    for number in numbers:
        if number in paper.index:
            out.append({"case": number, "source": "paper", "method": "as published",
                        "frame": "local",
                        **paper.loc[number, list(metrics.MSE_COLUMNS)].to_dict()})
        for fkey, by_case in flown.items():
            flight = by_case[number]
            out.append({"case": number, "source": "r50lib", "method": flight.method,
                        "frame": fkey,
                        **dict(zip(metrics.MSE_COLUMNS, flight.mse(), strict=True))})
    return pd.DataFrame(out, columns=list(TABLE2_COLUMNS))


# ------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class Finding:
    """Our figure for a claim in one frame, and whether the claim holds there.

    Attributes
    ----------
    text : str
        Our figure, in words and numbers.
    holds : bool or None
        None when it cannot be judged (a run diverged or was not flown).
    by_construction : str, optional
        When the claim holds because of how the law flown is built, why (e.g. ``"the
        saturated LQR clips its inputs to the limits"``); empty otherwise.
    """

    text: str
    holds: bool | None
    by_construction: str = ""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper.

    Attributes
    ----------
    key : str
        Short name (the ``claim`` column of ``claims.csv``).
    statement : str
        The claim in words, with the test applied.
    measure : str
        What the figures of the paper and ours are (e.g. ``"Case 3 / Case 1 position
        MSE"``).
    paper : callable
        ``paper(table) -> str``: the paper's own figure, from its Table 2.
    judge : callable
        ``judge(flights, table) -> Finding`` for the flights of one frame
        (case number to :class:`View`).
    """

    key: str
    statement: str
    measure: str
    paper: Callable[[pd.DataFrame], str]
    judge: Callable[[Mapping[int, View], pd.DataFrame], Finding]


_POSITION = slice(3, 6)
_POSITION_AXES = ("N", "E", "A")
#: "Orders of magnitude": at least one, a factor of 10, on every position axis.
_ORDER = 0.1
#: Table 2 reproduces when ours is within this factor of the paper's on every column.
_SAME_ORDER = 10.0
#: Case 1 "degrading towards the end": the last quarter of the flight against the rest.
_END = 0.25


def _g(value: float) -> str:
    """A derived number to 3 significant digits (:mod:`r50lib.digits`): ``0.0142``, ``9.69e-05``."""
    return digits.number(value, 3)


def _given(value: float) -> str:
    """A number of the paper's, as printed: ``2,043``, ``0.77``."""
    return f"{value:,g}"


def _listed(values, axes=_POSITION_AXES, shown=_g) -> str:
    return ", ".join(f"{a} {shown(v)}" for a, v in zip(axes, values, strict=True))


def _times(ratio: float) -> str:
    """A ratio that says which way it points: ``"245x"``, ``"206,000,000x"``, ``"1/46.6"``."""
    return digits.ratio(ratio)


def _over(a, b) -> np.ndarray:
    """``a / b``, NaN for 0 / 0 (a case that tracks perfectly), without a warning."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(a, float) / np.asarray(b, float)


def _unmeasured(flown: Mapping[int, View], numbers) -> Finding | None:
    """A Finding that cannot be judged when a needed case is missing or diverged."""
    missing = [n for n in numbers if n not in flown]
    if missing:
        return Finding(f"Case {missing[0]} not flown", None)
    for n in numbers:
        if flown[n].why_unmeasured:
            return Finding(f"Case {n} {flown[n].why_unmeasured}", None)
    return None


def _ratio_claim(better: int, worse: int) -> Callable[[Mapping[int, View], pd.DataFrame], Finding]:
    """Case ``better``'s position MSE at most :data:`_ORDER` of Case ``worse``'s, per axis."""
    def judge(flown, _paper) -> Finding:
        skip = _unmeasured(flown, (better, worse))
        if skip:
            return skip
        ratio = _over(flown[better].mse()[_POSITION], flown[worse].mse()[_POSITION])
        return Finding(_listed(ratio), bool(np.all(ratio <= _ORDER)))
    return judge


def _paper_ratio(table: pd.DataFrame) -> np.ndarray:
    cols = list(metrics.MSE_COLUMNS[_POSITION])
    return _over(table.loc[3, cols], table.loc[1, cols])


def _e_and_a_most(flown, _paper) -> Finding:
    skip = _unmeasured(flown, (1, 3))
    if skip:
        return skip
    n, e, a = _over(flown[3].mse()[_POSITION], flown[1].mse()[_POSITION])
    return Finding(_listed((n, e, a)), bool(e < n and a < n))


def _within_limits(flown, _paper) -> Finding:
    skip = _unmeasured(flown, (3, 4))
    if skip:
        return skip
    worst = {n: flown[n].peak_over_limit() for n in (3, 4)}
    text = ", ".join(f"Case {n} {v:.3f}" for n, v in worst.items())
    holds = bool(max(worst.values()) <= 1.0 + 1e-9)
    if holds and all(flown[n].run.bounds == "saturate" for n in (3, 4)):
        why = "the saturated LQR clips every input to its limit"
        return Finding(f"{text} (by construction: {why})", holds, why)
    return Finding(text, holds)


def _case1_end(flown, _paper) -> Finding:
    skip = _unmeasured(flown, (1,))
    if skip:
        return skip
    error = flown[1].position_error()
    k = int(round((1.0 - _END) * error.shape[0]))
    late = _over(np.sqrt(np.mean(error[k:] ** 2, axis=0)), np.sqrt(np.mean(error[:k] ** 2, axis=0)))
    holds = bool(late[2] > 1.0 and late[2] >= late[:2].max())
    return Finding(_listed(late), holds)


def _case2_worse(flown, _paper) -> Finding:
    skip = _unmeasured(flown, (1, 2))
    if skip:
        return skip
    ratio = float(_over(flown[2].mse()[_POSITION].sum(), flown[1].mse()[_POSITION].sum()))
    return Finding(f"{_times(ratio)} Case 1's", bool(ratio > 1))


def _reproduces(number: int) -> Callable[[Mapping[int, View], pd.DataFrame], Finding]:
    def judge(flown, paper) -> Finding:
        skip = _unmeasured(flown, (number,))
        if skip:
            return skip
        ratio = _over(flown[number].mse(), paper.loc[number, list(metrics.MSE_COLUMNS)])
        text = ", ".join(f"{c} {_times(r)}" for c, r in zip(metrics.TABLE2_COLUMNS, ratio,
                                                          strict=True))
        holds = bool(np.all((ratio <= _SAME_ORDER) & (ratio >= 1.0 / _SAME_ORDER)))
        return Finding(f"{text} the paper's", holds)
    return judge


def _paper_row(number: int) -> Callable[[pd.DataFrame], str]:
    def paper(table: pd.DataFrame) -> str:
        row = table.loc[number, list(metrics.MSE_COLUMNS)].to_numpy(float)
        return _listed(row, metrics.TABLE2_COLUMNS, _given) + " (Table 2)"
    return paper


#: The paper's claims, in the order of the paper (Sections 4-5, Table 2).
CLAIMS: tuple[Claim, ...] = (
    Claim("case3_vs_case1",
          f"Case 3 tracks with orders of magnitude lower MSE than Case 1 in N, E and A "
          f"(each at most {_ORDER:g} of Case 1's)",
          "Case 3 / Case 1 position MSE",
          lambda table: f"{_listed(_paper_ratio(table))} (Table 2)",
          _ratio_claim(3, 1)),
    Claim("q_acts_most_on_e_and_a",
          "The effect of Q is more pronounced for E and A (their Case 3 / Case 1 ratios "
          "below N's)",
          "Case 3 / Case 1 position MSE",
          lambda table: f"{_listed(_paper_ratio(table))} (Table 2)",
          _e_and_a_most),
    Claim("cases3_4_within_limits",
          "Cases 3-4 keep every input within the limits of eqs. (45)-(48)",
          "largest peak |u| / limit",
          lambda _table: "within the limits (Figs. 10 and 13, no number)",
          _within_limits),
    Claim("case1_degrades_at_the_end",
          "Case 1's tracking degrades towards the end of the trajectory, most in altitude "
          "(RMS error of the last quarter above the rest's, A the most)",
          "Case 1 RMS position error, last quarter / the rest",
          lambda _table: "degrading at the end, especially in altitude (Fig. 2, no number)",
          _case1_end),
    Claim("case2_degrades_more",
          "The degradation is more pronounced on the more complex trajectory of Case 2 "
          "(position MSE above Case 1's)",
          "Case 2 position MSE N + E + A",
          lambda _table: "more pronounced (Fig. 5, no number)",
          _case2_worse),
    Claim("case4_handles_the_complex_path",
          f"The Case 3-4 controller handles the more complex path of Case 4 (N, E, A each "
          f"at most {_ORDER:g} of Case 2's, the same reference with the Case 1-2 weights)",
          "Case 4 / Case 2 position MSE",
          lambda _table: "handled, errors kept minimum (Figs. 11-13, no number)",
          _ratio_claim(4, 2)),
    Claim("table2_case1",
          f"Table 2, Case 1: our MSE within {_SAME_ORDER:g}x of the paper's on every column",
          "Case 1 MSE, (ft/s)^2 and ft^2; ours as a multiple of the paper's",
          _paper_row(1), _reproduces(1)),
    Claim("table2_case3",
          f"Table 2, Case 3: our MSE within {_SAME_ORDER:g}x of the paper's on every column",
          "Case 3 MSE, (ft/s)^2 and ft^2; ours as a multiple of the paper's",
          _paper_row(3), _reproduces(3)),
)


def verdict(holds: Mapping[str, bool | None], by_construction: Mapping[str, str] | None = None
            ) -> str:
    """The verdict over the frames: ``"holds"``, ``"does not hold"``, ``"holds only in
    the body-integrated frame"``, ...; frames that cannot judge are named, and so are
    those where the claim holds only by construction of the law flown.

    Parameters
    ----------
    holds : mapping of frame key to bool or None
        Keys of :data:`FRAMES`, in order.
    by_construction : mapping of frame key to str, optional
        Per key where the claim holds by construction, why (:attr:`Finding.by_construction`).

    Examples
    --------
    >>> verdict({"body": True, "local": False, "inertial": False})
    'holds only in the body-integrated frame'
    >>> verdict({"body": True, "local": True, "inertial": True})
    'holds'
    >>> verdict({"body": False, "local": None, "inertial": False})
    'does not hold (cannot be judged in the local (eq. 58) frame)'
    >>> verdict({"body": False, "truth": True}, {"truth": "the saturated LQR clips its inputs"})
    'holds only on the truth model, inertial frame (by construction: the saturated LQR clips its inputs)'
    >>> verdict({"body": True, "truth": True}, {"truth": "the saturated LQR clips its inputs"})
    'holds (on the truth model, inertial frame: by construction, the saturated LQR clips its inputs)'
    """
    as_instance(holds, "holds", Mapping, "a mapping of frame key to True, False or None")
    by_construction = {} if by_construction is None else by_construction

    def names(keys) -> str:
        linear = [FRAMES[k].name for k in keys if FRAMES[k].plant == "linear"]
        parts = []
        if linear:
            joined = linear[0] if len(linear) == 1 else ", ".join(linear[:-1]) + " and " + linear[-1]
            parts.append(f"in the {joined} frame" + ("s" if len(linear) > 1 else ""))
        parts += [f"on the {FRAMES[k].name} frame" for k in keys if FRAMES[k].plant != "linear"]
        return " and ".join(parts)

    yes = [k for k, v in holds.items() if v is True]
    no = [k for k, v in holds.items() if v is False]
    unknown = [k for k, v in holds.items() if v is None]
    if not yes and not no:
        return "cannot be judged"
    text = "holds" if not no else "does not hold" if not yes else f"holds only {names(yes)}"
    built = [k for k in yes if by_construction.get(k)]
    if built:
        why = "; ".join(dict.fromkeys(by_construction[k] for k in built))
        text += f" (by construction: {why})" if built == yes else \
            f" ({names(built)}: by construction, {why})"
    return text + (f" (cannot be judged {names(unknown)})" if unknown else "")


def judge(flown: Mapping[str, Mapping[int, View]], paper: pd.DataFrame | None = None
          ) -> pd.DataFrame:
    """Every claim of :data:`CLAIMS` in every frame: the table of ``claims.csv``.

    Parameters
    ----------
    flown, paper
        As in :func:`table2`.

    Returns
    -------
    pandas.DataFrame
        One row per claim: ``claim``, ``statement``, ``measure`` (what the figures
        are), ``paper`` (the paper's figure), per frame key of ``flown`` our figure
        (column ``<frame>``) and whether the claim holds there (``<frame>_holds``:
        True, False or empty), and ``verdict`` (:func:`verdict`).
    """
    _as_flights(flown)
    paper = paper_table2() if paper is None else paper
    rows = []
    for claim in CLAIMS:
        found = {fkey: claim.judge(by_case, paper) for fkey, by_case in flown.items()}
        row = {"claim": claim.key, "statement": claim.statement, "measure": claim.measure,
               "paper": claim.paper(paper)}
        for fkey, finding in found.items():
            row[fkey] = finding.text
            row[f"{fkey}_holds"] = finding.holds
        row["verdict"] = verdict({k: f.holds for k, f in found.items()},
                                 {k: f.by_construction for k, f in found.items()})
        rows.append(row)
    return pd.DataFrame(rows)


def claim_lines(table: pd.DataFrame) -> list[str]:
    """The claims as ``reproduce`` prints them: per claim one line with its statement
    and verdict, then what the figures are and, aligned below, the paper's and ours in
    each frame.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`judge`.
    """
    as_instance(table, "table", pd.DataFrame, "the DataFrame of claims.judge")
    frames = [k for k in FRAMES if k in table.columns]
    width = max(len(FRAMES[k].name) for k in frames)
    lines = []
    for number, row in enumerate(table.to_dict("records"), start=1):
        lines += [f"{number}. {row['statement']}: {row['verdict']}",
                  f"     {row['measure']}:",
                  f"       {'paper':<{width}}  {row['paper']}",
                  *(f"       {FRAMES[k].name:<{width}}  {row[k]}" for k in frames)]
    return lines
