r"""Authority in turbulence: the smallest cyclic limit at which a tracker holds its path in a given weather.

One concept: the search over the symmetric cyclic limit.

The paper bounds the lateral and longitudinal cyclic at 5 deg (eqs. 45-48). In moderate
Dryden turbulence (MIL-F-8785C at 20 ft: ``sigma_u`` about 10 ft/s, gusts of 20 ft/s
lasting seconds) a gust asks for more tilt than 5 deg gives, and the flight-worthy tracker
loses its path (chapter 09). :func:`cyclic_authority` asks how much authority that
weather takes: the smallest symmetric limit ``L`` (deg, on both cyclic inputs; the pedal
and the collective keep eqs. 47-48) at which at least ``required`` (default 95 %) of the
flights of a seeded Monte Carlo track (:func:`r50lib.robustness.monte_carlo`: largest
inertial error at most ``track_bound``, default 10 ft).

At each limit tried the tracker is designed again with that limit
(:func:`r50lib.tracker.tracker`, ``limits=``: its clip and the trims it may use) and,
given a sensor suite, wrapped with the Kalman filter (:func:`r50lib.lqg.lqg`); every limit
flies the same aircraft in the same gust records (the study's seed: common random
numbers), so the fraction tracking changes with the limit only. The search is a bisection
on ``[low, high]`` down to ``tolerance``: the fraction is taken to grow with the limit
(more authority never forces a clip; with common random numbers a flight that tracks at
one limit tracks at a larger one but for rare exceptions, which the table of trials
shows). The answer is the smallest limit tried that passed; the search says so when
``low`` already passes (the paper's limit suffices) or ``high`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from . import robustness
from ._validation import as_choice, as_finite_float, as_instance
from .disturbance import INTENSITIES
from .lqg import lqg
from .nonlinear import R50
from .robustness import TRACK_BOUND
from .sensors import Suite
from .tracker import tracker
from .trajectories import Reference

__all__ = ["PAPER_CYCLIC_LIMIT", "REQUIRED_FRACTION", "Authority", "limits_for", "trial",
           "cyclic_authority"]

#: The paper's cyclic limit, deg (eqs. 45-46).
PAPER_CYCLIC_LIMIT = 5.0
#: The fraction of flights that must track by default.
REQUIRED_FRACTION = 0.95
_PEDAL, _COLLECTIVE = 22.0, 10.0


def limits_for(cyclic) -> list[float]:
    """The input limits (deg, lat, lon, ped, col) with the cyclic at ``cyclic`` deg and the
    pedal and collective of eqs. (47)-(48)."""
    cyclic = as_finite_float(cyclic, "cyclic", positive=True)
    return [cyclic, cyclic, _PEDAL, _COLLECTIVE]


def trial(heli: R50, reference: Reference, cyclic, *, intensity="moderate", samples=40,
          sigma=0.0, seed=0, suite: Suite | None = None, sensor_seed=0,
          track_bound=TRACK_BOUND, **options) -> pd.DataFrame:
    """The Monte Carlo of one limit: the tracker designed with ``cyclic`` deg of cyclic
    (wrapped with the filter given ``suite``) flown on ``samples`` aircraft in
    ``intensity`` turbulence (:func:`r50lib.robustness.monte_carlo`, its keywords in
    ``options``)."""
    controller = tracker(heli, reference, limits=limits_for(cyclic))
    if suite is not None:
        controller = lqg(controller, suite, seed=sensor_seed, heli=heli, intensity=intensity)
    return robustness.monte_carlo(heli, controller, reference, samples=samples, sigma=sigma,
                                  seed=seed, wind=intensity, track_bound=track_bound,
                                  progress=False, **options)


@dataclass(frozen=True)
class Authority:
    """The result of :func:`cyclic_authority`.

    Attributes
    ----------
    limit : float
        The smallest cyclic limit tried (deg) at which the required fraction tracked; NaN
        when even ``high`` did not.
    trials : pandas.DataFrame
        One row per limit tried, in order of trial: ``cyclic_deg``, ``tracks`` (fraction),
        ``q95_max_error`` (ft, the 95th percentile of the largest error, a diverged flight
        counted as infinite) and ``median_rms`` (ft).
    required : float
    intensity : str
    samples : int
    tolerance : float
        deg: ``limit`` is within it of the true threshold of this study.
    """

    limit: float
    trials: pd.DataFrame
    required: float
    intensity: str
    samples: int
    tolerance: float

    def __str__(self) -> str:
        if math.isnan(self.limit):
            verdict = f"no limit up to {self.trials['cyclic_deg'].max():.3g} deg"
        else:
            verdict = f"{self.limit:.3g} deg (within {self.tolerance:.2g} deg)"
        return (f"smallest cyclic limit with {100 * self.required:.0f} % of {self.samples} "
                f"{self.intensity}-turbulence flights tracking: {verdict}")


def cyclic_authority(heli: R50, reference: Reference, *, intensity="moderate", samples=40,
                     sigma=0.0, seed=0, suite: Suite | None = None, sensor_seed=0,
                     low=PAPER_CYCLIC_LIMIT, high=15.0, tolerance=0.5,
                     required=REQUIRED_FRACTION, track_bound=TRACK_BOUND, **options) -> Authority:
    """The smallest symmetric cyclic limit at which ``required`` of the flights track
    (module docstring).

    Parameters
    ----------
    heli : R50
        The nominal model (the tracker's design model and the Monte Carlo's).
    reference : Reference
        A feasible path (:func:`r50lib.trajectories.feasible_trajectory`).
    intensity : {"light", "moderate", "severe"}
        The Dryden turbulence (:data:`r50lib.disturbance.INTENSITIES`).
    samples : int
        Flights per limit, >= 1.
    sigma : float
        Spread of the drawn derivatives (:func:`r50lib.robustness.monte_carlo`); default 0:
        the nominal aircraft, the weather alone.
    seed : int
        Of the aircraft and the gust records, the same at every limit.
    suite : Suite, optional
        Fly the tracker with the Kalman filter on these sensors (:func:`r50lib.lqg.lqg`);
        default the full state.
    sensor_seed : int
        Of the sensor noise.
    low, high : float
        The bracket, deg, ``0 < low < high``; default the paper's 5 deg and 15 deg.
    tolerance : float
        Width (deg, > 0) at which the bisection stops.
    required : float
        The fraction that must track, ``0 < required <= 1``.
    track_bound : float
        ft, > 0 (``tracks``).
    **options
        ``executor``, ``chunk_size`` of :func:`r50lib.robustness.monte_carlo`.

    Returns
    -------
    Authority

    Raises
    ------
    ValueError
        Before any flight, for an argument out of range.
    """
    as_instance(heli, "heli", R50, "an r50lib.nonlinear.R50")
    as_instance(reference, "reference", Reference, "a r50lib.trajectories.Reference")
    as_choice(intensity, "intensity", tuple(INTENSITIES))
    low = as_finite_float(low, "low", positive=True)
    high = as_finite_float(high, "high", positive=True)
    if not low < high:
        raise ValueError(f"low and high must bracket the limit, 0 < low < high (deg), got "
                         f"low = {low:g}, high = {high:g}")
    tolerance = as_finite_float(tolerance, "tolerance", positive=True)
    required = as_finite_float(required, "required", positive=True)
    if required > 1:
        raise ValueError(f"required must be a fraction in (0, 1], got {required:g}")
    if suite is not None:
        as_instance(suite, "suite", Suite, "a r50lib.sensors.Suite")
    rows = []

    def passes(limit: float) -> bool:
        table = trial(heli, reference, limit, intensity=intensity, samples=samples, sigma=sigma,
                      seed=seed, suite=suite, sensor_seed=sensor_seed, track_bound=track_bound,
                      **options)
        q = robustness.summary(table, measures=("max_error", "rms")).quantiles
        fraction = float(table["tracks"].mean())
        rows.append({"cyclic_deg": limit, "tracks": fraction,
                     "q95_max_error": float(q.loc["q95", "max_error"]),
                     "median_rms": float(q.loc["q50", "rms"])})
        return fraction >= required

    if passes(low):
        best = low
    elif not passes(high):
        best = math.nan
    else:
        lo, hi = low, high
        while hi - lo > tolerance:
            mid = 0.5 * (lo + hi)
            if passes(mid):
                hi = mid
            else:
                lo = mid
        best = hi
    return Authority(limit=best, trials=pd.DataFrame(rows), required=required,
                     intensity=intensity, samples=int(samples), tolerance=tolerance)


