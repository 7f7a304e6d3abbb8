"""Monte Carlo over the model's uncertainty: the nominal controller flown on aircraft that differ.

The module holds one concept: the Monte-Carlo study: draws, batched flights, verdicts,
summary and ranking.

The R-50's stability derivatives are recalled, not checked against Mettler et al.
(NOTES section 1), and the paper leaves wind to future work. :func:`monte_carlo` asks how
much of a controller's performance survives both: it draws S plant samples, flies each
with the controller designed on the **nominal** model (as it would be on the real
aircraft), optionally in turbulence, and returns one row per sample.

**The samples.** Every parameter of the model's parameter file (the hover column of
``data/r50_parameters.csv``, the quasi-nonlinear model's) whose basis is "recalled" or
"assumption" (:data:`DRAWN_BASES`) and whose nominal value is not zero
(:func:`drawn_parameters`: 17 of them) is multiplied by an independent log-normal factor

.. math::

    f = e^{\\sigma z}, \\qquad z \\sim N(0, 1),

median 1 and ``log f`` of standard deviation ``sigma`` (spread 20 % by default: two
samples in three within a factor ``e^{0.2} = 1.22`` of the nominal). Not drawn: the
paper's Table 3 values (control derivatives and time constants, authoritative), the
theory values (``X_a = -g``, ``Y_b = g``), ``N_rfb = -N_ped`` (derived, eq. 6) and the
seven recalled parameters that are zero because they are not in the recalled set: a
factor times zero is zero, so drawing them would add columns that cannot matter (the
uncertainty of a zero is additive, not a factor; it is not modelled). The deviates come
from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(0,)))``, one row per
sample in order (:func:`draw_factors`): sample i is the same in every run with that seed
and more than i samples, so a study can grow.

**The flights.** The samples are flown together on :meth:`r50lib.nonlinear.R50.scaled`
(its batch axis) by :func:`r50lib.flight.integrate` (RK4, one integrator per row, NaN
after a divergence), from hover at the reference's start, at the controller's sample
period: the flight-worthy tracker (:func:`r50lib.tracker.tracker`) or the paper's law
(:func:`r50lib.controller.paper_law`; a ``TrackingDesign`` is flown as its unbounded law).
The samples are split into chunks (``chunk_size``) flown in this process or on any
``concurrent.futures`` executor (a process pool, a dask.distributed cluster), each
written to disk as it finishes when ``out`` is given (``r50lib._store``, as the weight
sweep): an interrupted study resumes, and a file that is not the same study is never
overwritten.

**Wind.** None; a steady wind (3,) NED ft/s; one record on the flight's grid (N + 1, 3)
for every sample; one per sample (samples, N + 1, 3); or an intensity name of
:data:`r50lib.disturbance.INTENSITIES`: one independent Dryden record per sample
(:func:`gusts`): :func:`r50lib.disturbance.dryden` at ``altitude`` (default
:data:`GUST_ALTITUDE`, 20 ft: the paths fly between 0 and 20 ft, and 20 ft is where the
standard's reference wind W20 is defined), airspeed the reference's largest speed (the
frozen field is carried at the larger of it and the gust intensity,
:func:`r50lib.disturbance.transport_speed`), the longitudinal component along north, no
mean wind, from ``SeedSequence(seed, spawn_key=(1, i))`` for sample i. A seed per sample
instead of one generator drawn in pieces: a chunk draws its own records in whatever
process flies it, in any order, so the whole batch (1000 x 16 501 x 3 values, 400 MB) is
never held at once and never sent between processes.

**The measures** (columns, :func:`columns`), each the rule of :mod:`r50lib.metrics`
applied block by block while the flight runs (no history is kept), inertial: ``rms_n,
rms_e, rms_a`` (RMS error of N, E, A against the reference, ft, as
:func:`r50lib.flight.summary`), ``rms`` (their root sum of squares: the RMS of the 3-D
error), ``max_error`` (largest 3-D error, ft), ``max_abs_lat_deg`` ... ``max_abs_col_deg``,
``saturated_fraction`` (steps with an input on a bound), ``spectral_radius`` (of the
sampled linear loop on the sample's model: :meth:`r50lib.controller.PaperLaw.loop_radius`,
:meth:`r50lib.tracker.Tracker.loop_radius`; infinite when the sample has no trim the
schedule needs), ``divergence_time`` (s, NaN if none), and two verdicts:

- ``stable``: the spectral radius below 1 and the flight finite
  (:func:`r50lib.metrics.loop_stable`);
- ``tracks``: stable, and the largest error at most ``track_bound`` (default
  :data:`TRACK_BOUND`, 10 ft). Stability alone cannot tell a lost flight from a good
  one: the paper's saturated Case 3-4 law on the nonlinear model ends 14,000 to 21,000 ft
  from its path with the heading through 180 deg (notebook 08), never crossing the
  divergence threshold and with a stable linear loop. Its rows are ``stable``; they do
  not ``track``.

A diverged flight has NaN measures (but ``spectral_radius``). The table is deterministic:
the same arguments (including ``chunk_size``) give the same table bit for bit, in this
process, in a process pool or on a cluster; a row equals the same sample flown alone to
rounding (the same arithmetic on arrays of another shape).

**Summary and sensitivity.** :func:`summary` gives the quantiles of every measure and the
fractions stable and tracking; :func:`sensitivity` ranks the drawn parameters by the
Spearman rank correlation of their factor with a measure (default ``rms``), with the
elasticity of the measure. Why a correlation of the Monte-Carlo draws and not
one-at-a-time perturbations: it needs no flight beyond the study's; it measures each
factor's effect averaged over the uncertainty of all the others (one-at-a-time sees only
the neighbourhood of the nominal, where the others are exact); and ranks are robust to
the heavy tail of the errors and to diverged flights (counted as the worst). What it
misses: an effect that is not monotone in the factor (a correlation near 0 is not proof
of no effect).
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats
from threadpoolctl import threadpool_limits

from . import _store, digits, disturbance, flight, metrics
from ._validation import (
    as_choice,
    as_finite_array,
    as_finite_float,
    as_instance,
    check_count_memory,
)
from .controller import PaperLaw, hover_start, paper_law
from .frames import UP
from .lqg import LQG
from .nonlinear import POSITION_INDEX, R50
from .tracker import Tracker
from .tracking import TrackingDesign
from .trajectories import Reference

__all__ = [
    "DRAWN_BASES",
    "TRACK_BOUND",
    "GUST_ALTITUDE",
    "DEFAULT_CHUNK_SIZE",
    "MAX_SIGMA",
    "RANKING_SAMPLES_PER_UNKNOWN",
    "MEASURES",
    "VERDICTS",
    "SUMMARY_QUANTILES",
    "drawn_parameters",
    "draw_factors",
    "check_study",
    "ranking_samples",
    "gusts",
    "columns",
    "monte_carlo",
    "nominal",
    "Summary",
    "summary",
    "sensitivity",
]

#: Bases of ``data/r50_parameters.csv`` whose parameters are drawn.
DRAWN_BASES = ("recalled", "assumption")
#: Default largest 3-D inertial error (ft) of a flight that ``tracks``: ten times the
#: largest error the flight-worthy tracker is designed for (1 ft), a twentieth of the rectangle's short side.
TRACK_BOUND = 10.0
#: Default altitude (ft) of the Dryden records of an intensity name (module docstring).
GUST_ALTITUDE = 20.0
#: Samples per chunk unless told otherwise: the unit of batching, parallelism and resume
#: (each chunk is flown as one batch).
DEFAULT_CHUNK_SIZE = 250
#: Largest ``sigma``: a spread of 100 %, one aircraft in twenty with a derivative off by
#: more than a factor e^1.96 = 7 and one in a thousand by e^3.3 = 27. Beyond it the draws
#: are no longer an R-50 whose derivatives were recalled to tens of percent, and from a
#: few hundred the factors overflow to infinity.
MAX_SIGMA = 1.0
#: Samples per fitted unknown that a :func:`sensitivity` ranking needs to be trusted
#: (:func:`ranking_samples`): the usual ten observations per coefficient of a
#: least-squares fit; with fewer, the elasticities are fitted to noise.
RANKING_SAMPLES_PER_UNKNOWN = 10
#: The measured columns (module docstring), after the factors and the verdicts.
MEASURES = ("rms_n", "rms_e", "rms_a", "rms", "max_error") + metrics.PEAK_COLUMNS + (
    "saturated_fraction", "spectral_radius", "divergence_time")
#: The verdict columns.
VERDICTS = ("stable", "tracks")
#: Quantile levels of :func:`summary` (1.0: the largest).
SUMMARY_QUANTILES = (0.05, 0.5, 0.95, 1.0)

#: Spawn keys of the seed sequences of the factors and of the gust records.
_FACTOR_STREAM, _GUST_STREAM = 0, 1
#: Samples of a flight between two metric updates (memory: block x samples x 7 floats).
_BLOCK = 256


# --------------------------------------------------------------------------- the samples


def drawn_parameters(heli: R50 | None = None) -> tuple[str, ...]:
    """The parameters a Monte-Carlo study draws (module docstring), in file order.

    Parameters
    ----------
    heli : R50, optional
        The nominal model whose :attr:`~r50lib.nonlinear.R50.parameters` are read;
        default ``R50()``.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> names = drawn_parameters()
    >>> len(names), names[:3], "L_w" in names, "B_lat" in names
    (17, ('X_u', 'Y_v', 'L_u'), False, False)
    """
    table = (R50() if heli is None else heli).parameters
    keep = table["basis"].isin(DRAWN_BASES) & (table["value"] != 0.0) & (table.index != "N_rfb")
    return tuple(table.index[keep])   # N_rfb = -N_ped (eq. 6) whatever its basis says


def draw_factors(names: Sequence[str], samples: int, sigma, seed: int = 0) -> np.ndarray:
    """Log-normal factors ``exp(sigma z)`` for ``names``, one row per sample (module docstring).

    Parameters
    ----------
    names : sequence of str
        The parameters (their number sets the row length).
    samples : int
        >= 1.
    sigma : float
        Standard deviation of ``log f``, ``0 <= sigma <= MAX_SIGMA`` (0: every factor
        exactly 1; :data:`MAX_SIGMA`).
    seed : int
        >= 0.

    Returns
    -------
    (samples, len(names)) numpy.ndarray
        Row i is the same for every ``samples > i``.

    Raises
    ------
    ValueError
        For ``samples``, ``sigma`` or ``seed`` out of range, or factors that would not fit
        in memory (estimated before they are drawn).

    Examples
    --------
    >>> f = draw_factors(["X_u", "L_b"], 4, 0.2, seed=1)
    >>> f.shape, bool(np.array_equal(f[:2], draw_factors(["X_u", "L_b"], 2, 0.2, seed=1)))
    ((4, 2), True)
    >>> draw_factors(["X_u"], 2, 0.0).tolist()
    [[1.0], [1.0]]
    """
    samples = _count(samples, "samples")
    sigma = _sigma(sigma, "sigma")
    check_count_memory(samples, 8.0 * max(len(names), 1), "samples", "the drawn factors")
    rng = np.random.default_rng(np.random.SeedSequence(_seed(seed), spawn_key=(_FACTOR_STREAM,)))
    return np.exp(sigma * rng.standard_normal((samples, len(names))))


def _gust_records(t, intensity: str, altitude: float, airspeed: float, seed: int, first: int,
                  count: int) -> np.ndarray:
    """The Dryden records (count, n, 3) of samples ``first .. first + count - 1``."""
    out = np.empty((count, t.size, 3))
    for i in range(count):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_GUST_STREAM, first + i)))
        out[i] = disturbance.dryden(t, airspeed, altitude, intensity, seed=rng)
    return out


def _airspeed(reference: Reference) -> float:
    """The reference's largest speed, ft/s: the airspeed of its Dryden records."""
    return float(np.max(np.linalg.norm(reference.velocity, axis=1)))


def gusts(reference: Reference, intensity: str, seed: int = 0, samples: int = 1, *, first: int = 0,
          dt=0.01, altitude=GUST_ALTITUDE) -> np.ndarray:
    """The Dryden records that :func:`monte_carlo` gives samples ``first`` ...
    ``first + samples - 1`` for ``wind=intensity`` (module docstring).

    Parameters
    ----------
    reference : Reference
        The flight's reference, resampled to ``dt`` (the records' grid).
    intensity : {"light", "moderate", "severe"}
    seed : int
        The study's seed, >= 0.
    samples : int
        How many records, >= 1.
    first : int
        The first sample's index, >= 0.
    dt : float
        The controller's sample period in s, > 0.
    altitude : float
        ft, ``0 < altitude <= 1000`` (:func:`r50lib.disturbance.dryden_parameters`).

    Returns
    -------
    (samples, N + 1, 3) numpy.ndarray
        Gust velocities N, E, D in ft/s, usable as ``wind`` of :func:`r50lib.flight.fly`
        (one row) or :func:`r50lib.flight.integrate`.
    """
    as_instance(reference, "reference", Reference, "a r50lib.trajectories.Reference")
    as_choice(intensity, "intensity", tuple(disturbance.INTENSITIES))
    disturbance.dryden_parameters(altitude, intensity)
    if isinstance(first, bool) or not isinstance(first, numbers.Integral) or first < 0:
        raise ValueError(f"first must be an integer >= 0, got {first!r}")
    ref = reference.resample(as_finite_float(dt, "dt", positive=True))
    return _gust_records(ref.t, intensity, float(altitude), _airspeed(ref), _seed(seed),
                         int(first), _count(samples, "samples"))


def columns(names: Sequence[str]) -> tuple[str, ...]:
    """The columns of a :func:`monte_carlo` table drawing ``names``: ``f_<name>`` per
    parameter, :data:`VERDICTS`, :data:`MEASURES` (the index is ``sample``)."""
    return tuple(f"f_{n}" for n in names) + VERDICTS + MEASURES


# --------------------------------------------------------------------------- arguments


def _count(value, name: str) -> int:
    as_instance(value, name, numbers.Integral, "an integer >= 1")
    if value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _sigma(value, name: str) -> float:
    sigma = as_finite_float(value, name, nonnegative=True)
    if sigma > MAX_SIGMA:
        raise ValueError(f"{name} must be at most {MAX_SIGMA:g} (a spread of "
                         f"{100 * MAX_SIGMA:g} %; see robustness.MAX_SIGMA), got {value!r}")
    return sigma


def check_study(names: Sequence[str], samples, sigma, chunk_size, steps: int, *,
                gusts: bool = False, options: dict | None = None) -> tuple[int, float, int]:
    """Check the size of a Monte-Carlo study before anything is drawn or flown.

    Parameters
    ----------
    names : sequence of str
        The drawn parameters (:func:`drawn_parameters`).
    samples : int
        >= 1, such that the factors and the table fit in memory.
    sigma : float
        ``0 <= sigma <=`` :data:`MAX_SIGMA`.
    chunk_size : int
        >= 1, such that a chunk's flights (and its gust records) fit in memory.
    steps : int
        Samples of each flight (the reference on the controller's grid).
    gusts : bool
        Whether each chunk draws one Dryden record per aircraft.
    options : dict, optional
        How the messages name ``samples``, ``sigma`` and ``chunk_size`` (the command line
        says ``--samples``, ...); default their own names.

    Returns
    -------
    tuple
        ``(samples, sigma, chunk_size)``.

    Raises
    ------
    TypeError, ValueError
        Naming the argument and its range; for memory, the largest value that fits
        (:func:`r50lib._validation.check_count_memory`).
    """
    name = {"samples": "samples", "sigma": "sigma", "chunk_size": "chunk_size", **(options or {})}
    samples = _count(samples, name["samples"])
    sigma = _sigma(sigma, name["sigma"])
    chunk_size = _count(chunk_size, name["chunk_size"])
    columns_ = len(columns(names))
    # the factors, then the chunk tables, their concatenation and the written table
    check_count_memory(samples, 8.0 * (len(names) + 3 * columns_), name["samples"],
                       "the drawn factors and the table")
    # a chunk's gust records, the observer's blocks, the integrator's blocks and states
    per_aircraft = 8.0 * ((3 * steps if gusts else 0) + _BLOCK * 7 + flight.OBSERVER_BLOCK * 21
                          + 200)
    check_count_memory(min(chunk_size, samples), per_aircraft, name["chunk_size"],
                       "the flights of one chunk" + (" and their gust records" if gusts else ""))
    return samples, sigma, chunk_size


def ranking_samples(parameters: int) -> int:
    """The samples a :func:`sensitivity` ranking of ``parameters`` factors needs to be
    trusted: :data:`RANKING_SAMPLES_PER_UNKNOWN` per unknown of its elasticity fit (one
    per factor and the intercept).

    Examples
    --------
    >>> ranking_samples(len(drawn_parameters()))
    180
    """
    return RANKING_SAMPLES_PER_UNKNOWN * (parameters + 1)


def _seed(value) -> int:
    as_instance(value, "seed", numbers.Integral, "an integer >= 0")
    if value < 0:
        raise ValueError(f"seed must be an integer >= 0, got {value!r}")
    return int(value)


def _controller(controller, reference):
    """The flight controller and the reference resampled to its dt."""
    if isinstance(controller, TrackingDesign):
        controller = paper_law(controller, reference)
    as_instance(controller, "controller", (PaperLaw, Tracker, LQG),
                "an r50lib.controller.PaperLaw, Tracker or r50lib.lqg.LQG, or a TrackingDesign")
    ref = flight.check_controller(controller, reference, controller.dt)
    shipped = copy.copy(controller)   # without its design (control.StateSpace does not pickle)
    if isinstance(shipped, PaperLaw):
        shipped.design = None
    if isinstance(shipped, LQG) and isinstance(shipped.inner, PaperLaw):
        shipped.inner.design = None
    shipped.reset()
    return shipped, ref


def _wind(wind, ref: Reference, samples: int) -> tuple[str | None, np.ndarray | None]:
    """``(intensity, array)``: an intensity name, or a wind array (None: calm)."""
    if wind is None:
        return None, None
    if isinstance(wind, str):
        return as_choice(wind, "wind", tuple(disturbance.INTENSITIES)), None
    arr = as_finite_array(wind, "wind")
    n = ref.t.size
    shapes = [(3,), (n, 3), (samples, n, 3)]
    if arr.shape not in shapes:
        raise ValueError(f"wind must be None, an intensity ({', '.join(disturbance.INTENSITIES)}), "
                         f"a steady wind (3,), a record on the flight's grid {(n, 3)} or one per "
                         f"sample {(samples, n, 3)} (N, E, D in ft/s), got shape {arr.shape}")
    return None, arr


@dataclass(frozen=True)
class _Problem:
    """What every chunk of one study shares (plain, picklable data)."""

    heli: R50
    controller: object
    t: np.ndarray
    x0: np.ndarray
    position: np.ndarray
    names: tuple[str, ...]
    wind: np.ndarray | None
    intensity: str | None
    altitude: float
    airspeed: float
    seed: int
    track_bound: float
    #: RK4 steps per sample: :func:`r50lib.flight.min_substeps` of the nominal model.
    substeps: int = 1


def _fingerprint(problem: _Problem, samples: int, sigma: float, chunk_size: int,
                 wind: np.ndarray | None) -> str:
    """A hash of everything that decides the rows."""
    ctl = problem.controller
    arrays = [problem.heli.parameters["value"].to_numpy(float), problem.t, problem.position]
    arrays += [v for _, v in sorted(vars(ctl).items()) if isinstance(v, np.ndarray)]
    arrays += [] if wind is None else [wind]
    meta = {"what": "monte_carlo", "samples": samples, "sigma": sigma, "seed": problem.seed,
            "chunk_size": chunk_size, "names": list(problem.names), "controller": type(ctl).__name__,
            "label": ctl.label, "bounds": getattr(ctl, "bounds", None), "wind": problem.intensity,
            "wind_shape": None if wind is None else list(wind.shape), "altitude": problem.altitude,
            "track_bound": problem.track_bound, "condition": problem.heli.condition}
    if isinstance(ctl, LQG):
        meta["sensors"] = {"grade": ctl.suite.grade, "seed": ctl.seed,
                           "noise": ctl.suite.noise.tolist(), "bias": ctl.suite.bias.tolist(),
                           "rate_hz": ctl.suite.rate_hz.tolist(), "inner": type(ctl.inner).__name__}
        arrays += [v for _, v in sorted(vars(ctl.inner).items()) if isinstance(v, np.ndarray)]
    return _store.fingerprint(meta, arrays)


# --------------------------------------------------------------------------- flying


class _Measures:
    """The observer of :func:`r50lib.flight.integrate`: the measures of a batch of flights,
    from blocks of samples by the kernels of :mod:`r50lib.metrics`."""

    def __init__(self, position: np.ndarray, lower, upper, rows: int):
        self.position, self.lower, self.upper = position, lower, upper
        self.flown = np.empty((_BLOCK, rows, 3))
        self.inputs = np.empty((_BLOCK, rows, 4))
        self.filled = 0
        self.start = 0
        self.squares = np.zeros((rows, 3))
        self.max_error = np.zeros(rows)
        self.peak = np.zeros((rows, 4))
        self.saturated = np.zeros(rows)
        self.diverged_at = np.full(rows, -1)

    def __call__(self, k: int, states: np.ndarray, inputs: np.ndarray) -> None:
        """A block of samples (:func:`r50lib.flight.integrate`'s observer), measured in
        blocks of :data:`_BLOCK` samples whatever blocks it comes in."""
        m, last = states.shape[0], inputs.shape[0] < states.shape[0]
        done = 0
        while done < m:
            take = min(_BLOCK - self.filled, m - done)
            here = slice(self.filled, self.filled + take)
            np.multiply(states[done:done + take, :, POSITION_INDEX], UP, out=self.flown[here])
            given = inputs[done:done + take]
            self.inputs[self.filled:self.filled + given.shape[0]] = given
            self.filled += take
            done += take
            end = last and done == m
            if self.filled == _BLOCK or end:
                self._flush(last=end)

    def _flush(self, last: bool) -> None:
        m = self.filled
        flown = np.swapaxes(self.flown[:m], 0, 1)                  # (rows, m, 3)
        target = self.position[self.start:self.start + m]
        self.squares += m * metrics.mse(flown, target)
        # The largest norm is the root of the largest sum of squares (the root is monotonic
        # and correctly rounded): one root per flight, not one per sample.
        squared = np.square(flown - target)
        np.maximum(self.max_error, np.sqrt((squared[..., 0] + squared[..., 1] + squared[..., 2])
                                           .max(axis=-1)), out=self.max_error)
        limit = metrics.DIVERGENCE_THRESHOLD
        if not (flown.max() <= limit and -flown.min() <= limit):
            first = metrics.divergence_index(flown)      # some flight diverged (or is NaN)
            new = (first >= 0) & (self.diverged_at < 0)
            self.diverged_at[new] = self.start + first[new]
        inputs = np.swapaxes(self.inputs[:m - last], 0, 1)        # (rows, m or m - 1, 4)
        if inputs.shape[1]:
            np.maximum(self.peak, metrics.peak_abs(inputs), out=self.peak)
            self.saturated += metrics.saturation_mask(inputs, self.lower, self.upper).sum(axis=-1)
        self.start += m
        self.filled = 0

    def table(self, problem: _Problem, radius: np.ndarray) -> dict:
        n_samples = problem.t.size
        diverged = self.diverged_at >= 0
        gone = np.where(diverged, np.nan, 1.0)
        rms = np.sqrt(self.squares / n_samples)
        values = {"rms_n": rms[:, 0], "rms_e": rms[:, 1], "rms_a": rms[:, 2], "rms": _rms(rms),
                  "max_error": self.max_error * gone,
                  **dict(zip(metrics.PEAK_COLUMNS, np.rad2deg(self.peak).T * gone, strict=True)),
                  "saturated_fraction": self.saturated / (n_samples - 1) * gone,
                  "spectral_radius": radius,
                  "divergence_time": np.where(diverged, problem.t[np.maximum(self.diverged_at, 0)],
                                              np.nan)}
        return _verdicts(diverged, radius, values["max_error"], problem.track_bound) | values


def _rms(per_axis: np.ndarray) -> np.ndarray:
    """The RMS 3-D error from the RMS errors per axis (..., 3): their root sum of squares."""
    return np.sqrt(np.sum(np.square(per_axis), axis=-1))


def _verdicts(diverged, radius, max_error, track_bound: float) -> dict:
    """``stable`` and ``tracks`` (module docstring)."""
    stable = metrics.loop_stable(diverged, radius, -np.inf)   # no continuous design to check
    return {"stable": stable, "tracks": stable & (np.asarray(max_error) <= track_bound)}


def _loop_radius(problem: _Problem, model: R50, factors: np.ndarray) -> np.ndarray:
    """The controller's loop radius on each sample; inf for a sample without the trims
    its gain schedule needs (then the batch is evaluated sample by sample)."""
    try:
        return problem.controller.loop_radius(model)
    except ValueError:
        radius = np.empty(factors.shape[0])
        for s, row in enumerate(factors):
            one = problem.heli.scaled(dict(zip(problem.names, row[:, None], strict=True)))
            try:
                radius[s] = problem.controller.loop_radius(one)[0]
            except ValueError:
                radius[s] = np.inf
        return radius


def _observer(measures: _Measures, steps: int):
    """The observer of a chunk's flights: ``measures``, telling the progress bar how far
    the flights are about every 1 % of the ``steps`` (:func:`r50lib._store.chunk_progress`)."""
    every = max(steps // 100, 1)

    def observe(k: int, states: np.ndarray, inputs: np.ndarray) -> None:
        measures(k, states, inputs)
        if (k + states.shape[0] - 1) // every > (k - 1) // every:   # a multiple of every
            _store.chunk_progress(min(k + states.shape[0] - 1, steps - 1) / max(steps - 1, 1))

    return observe


def _run_chunk(problem: _Problem, chunk: tuple) -> pd.DataFrame:
    """Fly one chunk of samples and tabulate it (a module-level function: an executor
    pickles it)."""
    first, factors, wind = chunk
    rows = factors.shape[0]
    with threadpool_limits(limits=1, user_api="blas"):   # small matrices: threads cost more
        model = problem.heli.scaled(dict(zip(problem.names, factors.T, strict=True)))
        radius = _loop_radius(problem, model, factors)
        if problem.intensity is not None:
            wind = _gust_records(problem.t, problem.intensity, problem.altitude, problem.airspeed,
                                 problem.seed, first, rows)
        elif wind is None:
            wind = problem.wind
        ctl = copy.copy(problem.controller)
        if isinstance(ctl, LQG):
            ctl.reset(first)        # the sensor noise of samples first, first + 1, ...
        else:
            ctl.reset()
        measures = _Measures(problem.position, ctl.lower, ctl.upper, rows)
        flight.integrate(model, ctl, problem.t, np.tile(problem.x0, (rows, 1)), wind=wind,
                         substeps=problem.substeps, observer=_observer(measures, problem.t.size))
    frame = pd.DataFrame({"sample": np.arange(first, first + rows)}
                         | {f"f_{n}": factors[:, j] for j, n in enumerate(problem.names)}
                         | measures.table(problem, radius))
    return frame


def monte_carlo(heli, controller, reference, samples=1000, sigma=0.2, seed=0, wind=None,
                executor=None, out=None, progress=True, *, altitude=GUST_ALTITUDE,
                track_bound=TRACK_BOUND, chunk_size=DEFAULT_CHUNK_SIZE) -> pd.DataFrame:
    """Fly the nominal controller on ``samples`` drawn aircraft: one row per sample.

    See the module docstring for the draws, the flights, the wind and the measures. Each
    sample period is integrated with the RK4 substeps the nominal model needs at the
    controller's ``dt`` (:func:`r50lib.flight.min_substeps`), so that an integration
    that diverges by itself is never counted as an aircraft that does.

    Parameters
    ----------
    heli : R50
        The nominal quasi-nonlinear model (unscaled); its parameters are drawn.
    controller : r50lib.tracker.Tracker, r50lib.controller.PaperLaw, r50lib.lqg.LQG or TrackingDesign
        Designed on the nominal model for ``reference``; a ``TrackingDesign`` is flown as
        :func:`r50lib.controller.paper_law` (unbounded, eq. 33, dt = 0.01 s): for the saturated
        law of Cases 3-4 pass ``paper_law(design, reference, bounds="saturate")``. An
        :class:`r50lib.lqg.LQG` (the estimator in the loop) gives sample ``i`` the sensor
        noise of its row ``i`` (:class:`r50lib.sensors.Measurement`), whatever the chunks.
    reference : Reference
        The path, resampled to the controller's ``dt`` (the one it was planned for).
    samples : int
        Number of aircraft, >= 1.
    sigma : float
        Spread of the log-normal factors (standard deviation of their log),
        ``0 <= sigma <=`` :data:`MAX_SIGMA`; 0 flies the nominal model every time.
    seed : int
        >= 0: the factors and the gust records (module docstring).
    wind : None, str or array_like
        None, an intensity name ("light", "moderate", "severe": one Dryden record per
        sample), or a wind in NED ft/s: (3,), (N + 1, 3) or (samples, N + 1, 3).
    executor : concurrent.futures.Executor, optional
        Runs the chunks (a ``ProcessPoolExecutor``, ``dask.distributed.Client(...)
        .get_executor()``); None: one after the other in this process.
    out : str or path-like, optional
        ``.parquet`` or ``.csv`` file for the table, written as the sweep's
        (:func:`r50lib.sweep.run`): finished chunks in ``<out>.parts/``, the same call
        again resumes, an existing file of another study is refused, never overwritten.
    progress : bool
        Show a progress bar over the aircraft (in this process it moves as the flights of
        a chunk advance; on an executor, chunk by chunk).
    altitude : float
        Of the Dryden records, ft, ``0 < altitude <= 1000``; default :data:`GUST_ALTITUDE`.
    track_bound : float
        Largest 3-D error (ft, > 0) of a flight that ``tracks``; default
        :data:`TRACK_BOUND`.
    chunk_size : int
        Samples per chunk, >= 1 (flown as one batch; the unit of resume).

    Returns
    -------
    pandas.DataFrame
        Index ``sample`` (0 .. samples - 1), columns :func:`columns` of
        :func:`drawn_parameters`.

    Raises
    ------
    TypeError
        For an argument of the wrong type, before any flight.
    ValueError
        For an argument out of range (sigma < 0, above :data:`MAX_SIGMA` or not finite,
        samples < 1, samples or chunk_size too large for the memory (:func:`check_study`),
        an unknown intensity, altitude <= 0, a wind array that is not finite or not of a
        shape above, an output path that cannot be written), before any flight or file;
        or when ``out`` exists and is not this study.

    Examples
    --------
    >>> from r50lib import trajectories
    >>> from r50lib.tracker import tracker
    >>> hop = trajectories.from_waypoints([(20.0, 0.0, 0.0)], 5.0, 0.01, hold=1.0, max_accel=1.0)
    >>> heli = R50()
    >>> table = monte_carlo(heli, tracker(heli, hop), hop, samples=4, progress=False)
    >>> len(table), bool(table["stable"].all()), bool(table["rms"].max() < 0.1)
    (4, True, True)
    """
    as_instance(heli, "heli", R50, "an r50lib.nonlinear.R50 (the nominal model)")
    if heli.batch_shape:
        raise ValueError("heli must be the nominal (unscaled) R50: monte_carlo scales it")
    as_instance(reference, "reference", Reference, "a r50lib.trajectories.Reference")
    controller, ref = _controller(controller, reference)
    names = drawn_parameters(heli)
    samples = _count(samples, "samples")
    seed = _seed(seed)
    intensity, wind = _wind(wind, ref, samples)
    altitude = as_finite_float(altitude, "altitude", positive=True)
    disturbance.dryden_parameters(altitude, intensity or "light")
    track_bound = as_finite_float(track_bound, "track_bound", positive=True)
    samples, sigma, chunk_size = check_study(names, samples, sigma, chunk_size, ref.t.size,
                                             gusts=intensity is not None)

    factors = draw_factors(names, samples, sigma, seed)
    per_sample = wind is not None and wind.ndim == 3
    problem = _Problem(heli=heli, controller=controller, t=ref.t, x0=hover_start(ref),
                       position=ref.position, names=names, wind=None if per_sample else wind,
                       intensity=intensity, altitude=altitude, airspeed=_airspeed(ref), seed=seed,
                       track_bound=track_bound, substeps=flight.min_substeps(heli, controller.dt))
    chunks = [(i, factors[i:i + chunk_size], wind[i:i + chunk_size] if per_sample else None)
              for i in range(0, samples, chunk_size)]
    return _store.run_table(
        _run_chunk, problem, chunks, lambda: _fingerprint(problem, samples, sigma, chunk_size, wind),
        out=out, dtypes={"sample": int} | {c: bool if c in VERDICTS else float for c in columns(names)},
        what="Monte-Carlo study", writer="r50lib.robustness.monte_carlo",
        inputs="model, controller, reference, samples, sigma, seed, wind or chunk_size",
        assemble=lambda table: table.set_index("sample"), executor=executor, progress=progress,
        desc="monte carlo", unit="aircraft", sizes=[c[1].shape[0] for c in chunks])


def nominal(heli, controller, reference, wind=None, *, track_bound=TRACK_BOUND) -> pd.Series:
    """The measures of :func:`monte_carlo` for the nominal model, flown alone.

    :func:`r50lib.flight.fly` (one flight, several times faster than a batch of one) of
    ``controller`` on ``heli`` along ``reference``, from hover at its start; equal to a row
    of ``monte_carlo(..., sigma=0)`` in the same wind to rounding.

    Parameters
    ----------
    heli : R50
        The nominal model.
    controller, reference
        As for :func:`monte_carlo`.
    wind : optional
        As for :func:`r50lib.flight.fly`: None, (3,) or (N + 1, 3) (e.g. one of
        :func:`gusts`).
    track_bound : float
        ft, > 0 (``tracks``).

    Returns
    -------
    pandas.Series
        Indexed by :data:`VERDICTS` and :data:`MEASURES`.
    """
    as_instance(heli, "heli", R50, "an r50lib.nonlinear.R50 (the nominal model)")
    as_instance(reference, "reference", Reference, "a r50lib.trajectories.Reference")
    controller, ref = _controller(controller, reference)
    track_bound = as_finite_float(track_bound, "track_bound", positive=True)
    fl = flight.fly(heli, controller, ref, controller.dt, wind=wind)
    values = flight.summary(fl)
    values["rms"] = float(_rms(np.array([values[f"rms_{c}"] for c in "nea"])))
    values["spectral_radius"] = float(controller.loop_radius(heli))
    values.update({k: bool(v) for k, v in _verdicts(fl.diverged, values["spectral_radius"],
                                                    values["max_error"], track_bound).items()})
    return pd.Series({c: values[c] for c in VERDICTS + MEASURES}, name="nominal", dtype=object)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Summary:
    """What a Monte-Carlo table says in a few numbers (:func:`summary`).

    Attributes
    ----------
    samples : int
    stable, tracks : float
        Fractions of the samples whose ``stable`` / ``tracks`` is true.
    quantiles : pandas.DataFrame
        Index the quantile labels (``q05``, ``q50``, ``q95``, ``max``), columns the
        measures; a diverged flight counts as infinitely bad.
    """

    samples: int
    stable: float
    tracks: float
    quantiles: pd.DataFrame

    def __str__(self) -> str:
        head = (f"{self.samples} samples: {100 * self.stable:.1f} % stable, "
                f"{100 * self.tracks:.1f} % tracking")
        return head + "\n" + self.quantiles.to_string(float_format=digits.short)


def _label(level: float) -> str:
    return "max" if level == 1.0 else f"q{round(100 * level):02d}"


def summary(table: pd.DataFrame, measures=MEASURES[:-1], quantiles=SUMMARY_QUANTILES) -> Summary:
    """Quantiles of the measures of a :func:`monte_carlo` table, and the fractions stable
    and tracking.

    The quantiles are empirical (numpy's ``inverted_cdf``: each an actual sample), with
    the NaN measures of a diverged flight counted as infinite, so that a study in which
    more than 5 % of the flights diverge has an infinite 95th percentile.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`monte_carlo` table.
    measures : sequence of str
        Columns to summarize; default :data:`MEASURES` but ``divergence_time``.
    quantiles : sequence of float
        Levels in [0, 1]; default :data:`SUMMARY_QUANTILES`.

    Returns
    -------
    Summary
    """
    missing = [c for c in (*measures, *VERDICTS) if c not in table.columns]
    if missing:
        raise ValueError(f"table must be a monte_carlo table; it lacks the columns {missing}")
    levels = as_finite_array(quantiles, "quantiles", ndim=1)
    if levels.size == 0 or np.any((levels < 0) | (levels > 1)):
        raise ValueError(f"quantiles must be levels in [0, 1], got {levels.tolist()}")
    values = np.nan_to_num(table[list(measures)].to_numpy(float), nan=np.inf, posinf=np.inf)
    q = np.quantile(values, levels, axis=0, method="inverted_cdf")
    frame = pd.DataFrame(q, index=[_label(v) for v in levels], columns=list(measures))
    return Summary(samples=len(table), stable=float(table["stable"].mean()),
                   tracks=float(table["tracks"].mean()), quantiles=frame)


def sensitivity(table: pd.DataFrame, measure: str = "rms") -> pd.DataFrame:
    """Which drawn parameters matter: a ranking by rank correlation with a measure.

    For each factor column ``f_<name>`` of the table: the Spearman rank correlation
    ``rho`` of the factor with ``measure`` (NaN measures, diverged flights, ranked worst),
    whether ``|rho|`` exceeds ``1.96 / sqrt(n - 1)`` (its 95 % band for an independent
    factor with n samples: ``significant``), and the elasticity ``d log(measure) / d log(f)``
    of a least-squares fit of ``log(measure)`` on every ``log(f)`` at once (over the
    finite, positive values; NaN when fewer rows than unknowns). The module docstring
    says why a correlation and not one-at-a-time.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`monte_carlo` table.
    measure : str
        One of its measure columns, default ``"rms"``.

    Returns
    -------
    pandas.DataFrame
        Index ``parameter`` (the drawn names), columns ``rho``, ``significant`` and
        ``elasticity``, sorted by ``|rho|``, largest first.
    """
    as_choice(measure, "measure", MEASURES)
    factors = [c for c in table.columns if c.startswith("f_")]
    if not factors or measure not in table.columns:
        raise ValueError(f"table must be a monte_carlo table with factor columns f_* and "
                         f"{measure!r}")
    y = np.nan_to_num(table[measure].to_numpy(float), nan=np.inf, posinf=np.inf)
    log_f = np.log(table[factors].to_numpy(float))
    ranked_y = stats.rankdata(y)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.array([np.corrcoef(stats.rankdata(col), ranked_y)[0, 1]
                        if np.ptp(col) > 0 and np.ptp(ranked_y) > 0 else np.nan
                        for col in log_f.T])
    usable = np.isfinite(y) & (y > 0)
    elasticity = np.full(len(factors), np.nan)
    if usable.sum() > len(factors) + 1:
        design = np.column_stack([np.ones(usable.sum()), log_f[usable]])
        elasticity = np.linalg.lstsq(design, np.log(y[usable]), rcond=None)[0][1:]
    band = 1.96 / np.sqrt(max(len(table) - 1, 1))
    frame = pd.DataFrame({"rho": rho, "significant": np.abs(rho) > band, "elasticity": elasticity},
                         index=pd.Index([c.removeprefix("f_") for c in factors], name="parameter"))
    return frame.iloc[np.argsort(-np.nan_to_num(np.abs(rho), nan=-1.0), kind="stable")]
