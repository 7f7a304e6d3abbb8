"""Performance measures of a flight: Table 2, control expenditure, limits and stability.

One concept (the per-run rules), hence one module over 500 lines.

Each rule is written once, as an **array kernel** that takes plain arrays with any
number of leading batch axes (one run, the designs of a sweep, the draws of a Monte
Carlo study), and every caller uses it: :class:`r50lib.simulation.Simulation`, the
batched engine of :mod:`r50lib.sweep` and the functions below that score one run.

A run has samples k = 0..N at ``t_k = t_0 + k dt`` and inputs ``u_k`` held over
``[t_k, t_{k+1})``, k = 0..N-1. For a stack of S runs the kernels take

- states ``x`` of shape (S, N + 1, n), inputs ``u`` (S, N, m) and input bounds
  ``lower, upper`` (m,);
- :func:`mse`: ``mean_k (y_k - y_ref,k)^2`` per axis (Table 2);
- :func:`energy`: ``sum_k u_k^2 dt`` per input; :func:`peak_abs`:
  ``max_k |u_k|`` per input; :func:`peak_over_limit`: the largest peak over its limit;
- :func:`saturation_mask`: whether some input is at or beyond a bound at step k;
- :func:`divergence_index`: the first sample at which a state is non-finite or beyond
  :data:`DIVERGENCE_THRESHOLD`;
- :func:`spectral_radius`: ``max |eig|`` of each matrix (< 1: a stable sampled loop);
  :func:`loop_stable`: no divergence, and for a fixed linear feedback a stable
  continuous design and a stable sampled loop;
- :func:`quadratic_cost`: the cost J of eq. (44) on the zero-order-hold grid.

The functions of a single run (:func:`flown_path`, :func:`tracking_mse`,
:func:`control_energy`, :func:`peak_input_deg`, :func:`saturated_fraction`,
:func:`cost`, :func:`summary`) take a :class:`r50lib.simulation.Simulation` or any
object with its attributes (:func:`as_run`; anything else is a TypeError). A run
that diverged (:func:`divergence_index`) is a result, but not one to average: its
Table 2 errors and :func:`summary` measures are NaN (empty cells in a CSV), as the
sweep's are.

Result columns
--------------
:data:`MEASURES` is the one list of per-run result columns; the tables of the package
take theirs from it: :data:`SUMMARY_COLUMNS` (``cases.csv``,
:data:`r50lib.cases.ROW_COLUMNS`), :data:`MSE_COLUMNS` (Table 2,
:data:`r50lib.claims.TABLE2_COLUMNS`) and the sweep's
(:data:`r50lib.sweep.COLUMNS`). :data:`DESCRIPTIONS` says what each is, with its unit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ._validation import InputTypeError, as_choice, as_finite_array, as_finite_float
from .limits import PAPER_LIMITS_DEG
from .model import INPUT_NAMES

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = [
    "TABLE2_COLUMNS",
    "MSE_COLUMNS",
    "PEAK_COLUMNS",
    "MEASURES",
    "SUMMARY_COLUMNS",
    "DESCRIPTIONS",
    "FRAMES",
    "SATURATION_RTOL",
    "DIVERGENCE_THRESHOLD",
    "mse",
    "energy",
    "peak_abs",
    "peak_over_limit",
    "saturation_mask",
    "divergence_index",
    "divergence_time",
    "spectral_radius",
    "loop_stable",
    "quadratic_cost",
    "as_run",
    "flown_path",
    "tracking_mse",
    "control_energy",
    "peak_input_deg",
    "saturated_fraction",
    "cost",
    "summary",
]

#: Table 2's columns: velocity MSE in (ft/s)^2, then position MSE in ft^2.
TABLE2_COLUMNS = ("Vx", "Vy", "Vz", "N", "E", "A")
#: The Table 2 MSE as result columns, in Table 2's order: ``mse_vx`` ... ``mse_a``.
MSE_COLUMNS = tuple(f"mse_{c.lower()}" for c in TABLE2_COLUMNS)
#: Peak applied input per channel in degrees, in the order of INPUT_NAMES.
PEAK_COLUMNS = tuple(f"max_abs_{name.removeprefix('delta_')}_deg" for name in INPUT_NAMES)
#: Every per-run result column, in the order every result table uses: the Table 2
#: MSE, the control energy (rad^2 s), the peak inputs (deg), the fraction of steps on
#: a limit, the cost J of eq. (44) and whether the run is stable.
MEASURES = MSE_COLUMNS + ("energy",) + PEAK_COLUMNS + ("saturated_fraction", "cost", "stable")
#: The keys of :func:`summary`: :data:`MEASURES` without the energy.
SUMMARY_COLUMNS = tuple(c for c in MEASURES if c != "energy")
#: What each column of :data:`MEASURES` holds, with its unit.
DESCRIPTIONS = {
    **{c: f"mean square error of {axis} over the samples, (ft/s)^2 (a column of Table 2)"
       for c, axis in zip(MSE_COLUMNS[:3], ("V_N", "V_E", "the climb rate V_A"), strict=True)},
    **{c: f"mean square error of {axis} over the samples, ft^2 (a column of Table 2)"
       for c, axis in zip(MSE_COLUMNS[3:], ("N", "E", "the altitude A"), strict=True)},
    "energy": "control energy, the sum over the steps of u'u dt, rad^2 s",
    **{c: f"largest magnitude of {name} applied, deg (limit {PAPER_LIMITS_DEG[name]:g} deg, "
          f"eqs. 45-48)" for c, name in zip(PEAK_COLUMNS, INPUT_NAMES, strict=True)},
    "saturated_fraction": "fraction of the steps at which at least one input is at or beyond "
                          "a limit of eqs. (45)-(48); for a law that does not enforce the limits "
                          "(unbounded LQR) the fraction of steps at which it violates them",
    "cost": "the cost J of eq. (44) on the sample grid (no factor 1/2; its unit is that of "
            "the weights Q and R)",
    "stable": "True when the run did not diverge and, for a fixed linear feedback, its "
              "continuous design and sampled-data loop are stable",
}
#: An input within this fraction of its range from a bound counts as on it.
SATURATION_RTOL = 1e-9
#: A run whose states exceed this magnitude (ft, ft/s or rad) has diverged.
DIVERGENCE_THRESHOLD = 1e9
#: Frames in which :func:`tracking_mse` measures the flown path.
FRAMES = ("local", "body", "inertial")


# ------------------------------------------------------------------- array kernels


def _stack(value, name: str, min_ndim: int) -> np.ndarray:
    """``value`` as a float array (no copy when it is one) with at least ``min_ndim`` axes."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers") from None
    if arr.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} axes, got shape {arr.shape}")
    return arr


def mse(flown, reference) -> np.ndarray:
    """Mean square error per axis over the samples, as in Table 2.

    .. math::

        \\mathrm{MSE}_j = \\frac{1}{N+1} \\sum_{k=0}^{N} (y_{k,j} - y_{ref,k,j})^2

    Parameters
    ----------
    flown : (..., N + 1, d) array_like
        The flown signal (e.g. N, E, A in ft) of one or several runs.
    reference : (N + 1, d) array_like
        The reference, broadcast against ``flown``.

    Returns
    -------
    (..., d) numpy.ndarray

    Examples
    --------
    >>> mse([[[1.0, 0.0], [3.0, 0.0]], [[0.0, 0.0], [0.0, 2.0]]], [[0.0, 0.0], [0.0, 0.0]])
    array([[5., 0.],
           [0., 2.]])
    """
    flown = _stack(flown, "flown", 2)
    reference = _stack(reference, "reference", 2)
    return np.mean((flown - reference) ** 2, axis=-2)


def energy(u, dt) -> np.ndarray:
    """Control energy per input, :math:`\\sum_k u_{i,k}^2\\, dt` (rad^2 s for inputs in rad).

    Parameters
    ----------
    u : (..., N, m) array_like
        Inputs held over steps of ``dt``.
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    (..., m) numpy.ndarray
    """
    u = _stack(u, "u", 2)
    return np.sum(u ** 2, axis=-2) * as_finite_float(dt, "dt", positive=True)


def peak_abs(u) -> np.ndarray:
    """Largest :math:`|u_i|` over the steps, per input, in the unit of ``u``.

    Parameters
    ----------
    u : (..., N, m) array_like

    Returns
    -------
    (..., m) numpy.ndarray
    """
    return np.max(np.abs(_stack(u, "u", 2)), axis=-2)


def peak_over_limit(peak, limit) -> np.ndarray:
    """The largest ratio of a peak input to its limit: above 1 the limits were exceeded.

    Parameters
    ----------
    peak : (..., m) array_like
        Peak magnitude per input (:func:`peak_abs`), in any unit.
    limit : (m,) array_like
        Positive limit per input in the same unit (the half-widths of eqs. 45-48).

    Returns
    -------
    (...) numpy.ndarray

    Examples
    --------
    >>> peak_over_limit([[5.0, 2.5, 0.0, 1.0], [1.0, 1.0, 44.0, 1.0]], [5.0, 5.0, 22.0, 10.0])
    array([1., 2.])
    """
    peak = _stack(peak, "peak", 1)
    limit = _stack(limit, "limit", 1)
    if limit.shape != peak.shape[-1:] or not np.all(limit > 0):
        raise ValueError(f"limit must hold {peak.shape[-1]} values > 0 (one per input), got "
                         f"{limit.tolist()}")
    return np.max(peak / limit, axis=-1)


def saturation_mask(u, lower, upper, rtol=SATURATION_RTOL) -> np.ndarray:
    """Whether at least one input is at or beyond its bound, at each step.

    An input within ``rtol * (upper - lower)`` of a bound counts as on it, so a clamped
    input is on its bound despite rounding.

    Parameters
    ----------
    u : (..., N, m) array_like
        Inputs (rad).
    lower, upper : (m,) array_like
        Bounds of eqs. (45)-(48) (rad), :func:`r50lib.limits.to_bounds`.
    rtol : float, optional
        >= 0.

    Returns
    -------
    (..., N) numpy.ndarray of bool

    Examples
    --------
    >>> saturation_mask([[0.0, 1.0], [-1.0, 0.5], [0.2, -0.3]], [-1.0, -1.0], [1.0, 1.0])
    array([ True,  True, False])
    """
    u = _stack(u, "u", 2)
    lower, upper = _stack(lower, "lower", 1), _stack(upper, "upper", 1)
    rtol = as_finite_float(rtol, "rtol", nonnegative=True)
    margin = rtol * (upper - lower)
    return ((u <= lower + margin) | (u >= upper - margin)).any(axis=-1)


def divergence_index(states, threshold=DIVERGENCE_THRESHOLD) -> np.ndarray:
    """The first sample at which a state is non-finite or exceeds ``threshold``; -1 if none.

    Parameters
    ----------
    states : (..., N + 1, n) array_like
        States of one or several runs (ft, ft/s, rad).
    threshold : float, optional
        > 0; default :data:`DIVERGENCE_THRESHOLD`.

    Returns
    -------
    (...) numpy.ndarray of int
        Sample index k in 0..N, or -1 for a run that never diverges.

    Examples
    --------
    >>> divergence_index([[[0.0, 1.0], [2e9, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0],
    ...                   [np.nan, 0.0]], [[0.0, 0.0], [1.0, 1.0], [1e9, 1.0]]])
    array([ 1,  2, -1])
    """
    states = _stack(states, "states", 2)
    threshold = as_finite_float(threshold, "threshold", positive=True)
    largest = np.maximum(states.max(axis=-1), -states.min(axis=-1))  # max |x|, NaN kept
    beyond = ~(largest <= threshold)
    return np.where(beyond.any(axis=-1), np.argmax(beyond, axis=-1), -1)


def divergence_time(t, states, threshold=DIVERGENCE_THRESHOLD) -> np.ndarray:
    """The time (s) of :func:`divergence_index`; NaN for a run that never diverges.

    Parameters
    ----------
    t : (N + 1,) array_like
        Sample times in s, shared by the runs.
    states, threshold
        As in :func:`divergence_index`.

    Examples
    --------
    >>> divergence_time([0.0, 0.5, 1.0], [[[0.0], [0.0], [np.inf]], [[0.0], [0.0], [1.0]]])
    array([ 1., nan])
    """
    k = divergence_index(states, threshold)
    t = as_finite_array(t, "t", ndim=1)
    if t.size != np.shape(states)[-2]:
        raise ValueError(f"t must have one time per sample of states ({np.shape(states)[-2]}), "
                         f"got {t.size}")
    return np.where(k >= 0, t[np.maximum(k, 0)], np.nan)


def spectral_radius(matrices) -> np.ndarray:
    """Spectral radius ``max |eig(A)|`` of each square matrix of a stack.

    For the sampled-data closed loop ``Phi - Gamma K M`` it is below 1 exactly when
    the (unbounded) loop is stable at that sample period.

    Parameters
    ----------
    matrices : (..., n, n) array_like

    Returns
    -------
    (...) numpy.ndarray

    Examples
    --------
    >>> spectral_radius([[[0.0, -0.5], [0.5, 0.0]], [[2.0, 1.0], [0.0, -3.0]]])
    array([0.5, 3. ])
    """
    A = _stack(matrices, "matrices", 2)
    if A.shape[-1] != A.shape[-2]:
        raise ValueError(f"matrices must be square, got shape {A.shape}")
    return np.abs(np.linalg.eigvals(A)).max(axis=-1)


def loop_stable(diverged, radius=np.nan, max_real_pole=np.nan) -> np.ndarray:
    """The stability verdict of a run: no divergence and, for a fixed linear feedback,
    a stable continuous design (every pole with a negative real part) and a stable
    sampled-data loop (spectral radius < 1).

    A clamped law can diverge although its linear loop is stable (saturation opens the
    loop), so divergence counts in every case.

    Parameters
    ----------
    diverged : bool array_like, shape (...)
        :func:`divergence_index` ``>= 0``.
    radius : float array_like, shape (...), optional
        :func:`spectral_radius` of the sampled loop; NaN (the default) for a run that
        is not a fixed linear feedback (a bounded optimum), for which only divergence
        counts.
    max_real_pole : float array_like, shape (...), optional
        Largest real part of the continuous closed-loop poles (1/s).

    Returns
    -------
    numpy.ndarray of bool, the broadcast shape

    Examples
    --------
    >>> loop_stable([False, False, True, False], [0.99, 1.01, 0.5, np.nan], [-0.1, -0.1, -0.1, 5.0])
    array([ True, False, False,  True])
    """
    diverged = np.asarray(diverged, dtype=bool)
    radius, max_real_pole = np.asarray(radius, dtype=float), np.asarray(max_real_pole, dtype=float)
    linear = np.isnan(radius) | ((radius < 1.0) & (max_real_pole < 0.0))
    return ~diverged & linear


def quadratic_cost(x, u, Q, R, dt) -> np.ndarray:
    """The cost J of eq. (44) on the zero-order-hold grid (single integral, erratum 4).

    .. math::

        J = \\sum_{k=0}^{N-1} dt \\left(x_{k+1}^T Q\\, x_{k+1} + u_k^T R\\, u_k\\right)

    Parameters
    ----------
    x : (..., N, n) array_like
        The weighted state *after* each held input (``x_aug`` at k = 1..N).
    u : (..., N, p) array_like
        The inputs.
    Q : (n, n) array_like
        State weight (the design's Q of eq. 44).
    R : (p, p) array_like
        Input weight (the design's R).
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    (...) numpy.ndarray
        ``inf`` where a run has non-finite states.
    """
    x, u = _stack(x, "x", 2), _stack(u, "u", 2)
    Q, R = _stack(Q, "Q", 2), _stack(R, "R", 2)
    total = (np.einsum("...ki,ij,...kj->...", x, Q, x)
             + np.einsum("...ki,ij,...kj->...", u, R, u)) * as_finite_float(dt, "dt", positive=True)
    return np.where(np.isfinite(total), total, np.inf)


# ------------------------------------------------------------------- one run


#: The attributes a run must have for the functions of one run (:func:`as_run`).
_RUN_ATTRIBUTES = ("t", "x", "u", "reference", "design", "lower", "upper", "position",
                   "local_position", "local_velocity")


def as_run(sim, name: str = "sim"):
    """``sim`` if it has the attributes of a :class:`r50lib.simulation.Simulation`.

    Raises
    ------
    r50lib.InputTypeError
        (a TypeError) naming ``name`` otherwise, e.g. for None or a DataFrame.
    """
    if not all(hasattr(sim, a) for a in _RUN_ATTRIBUTES):
        raise InputTypeError(f"{name} must be a Simulation (r50lib.simulation.simulate, "
                             f"r50lib.bounded.optimal, ...), got {type(sim).__name__}")
    return sim


def flown_path(sim: Simulation, frame: str = "local") -> tuple[np.ndarray, np.ndarray]:
    """The flown position (N, E, A in ft) and velocity (ft/s) of a run in ``frame``.

    Parameters
    ----------
    sim : Simulation
    frame : {"local", "body", "inertial"}, optional
        ``"local"`` (Table 2, the default): position and velocity mapped to the local
        horizon frame by eq. (58) (erratum 8). ``"body"``: the body-integrated
        position (x, y, -z) and velocity (u, v, -w) that the controller itself
        compares with the reference (eqs. 38-39). ``"inertial"``: the physical flight
        path, the local velocity of eq. (58) integrated in time
        (:attr:`Simulation.inertial_position`), with the local velocity. The three
        agree while the attitude, above all the heading, stays small.

    Returns
    -------
    position, velocity : (N + 1, 3) numpy.ndarray
    """
    as_run(sim)
    as_choice(frame, "frame", FRAMES)
    if frame == "local":
        return sim.local_position, sim.local_velocity
    if frame == "inertial":
        return sim.inertial_position, sim.local_velocity
    return sim.body_position, sim.body_velocity


def tracking_mse(sim: Simulation, frame: str = "local") -> pd.Series:
    """Mean square tracking errors per axis, as in the paper's Table 2 (:func:`mse`).

    The flown position N, E, A (ft^2) against the reference's, and the velocities
    V_N, V_E, V_A against the reference's own velocity ((ft/s)^2), in ``frame``
    (:func:`flown_path`). NaN for a run that diverged.

    Parameters
    ----------
    sim : Simulation
    frame : {"local", "body", "inertial"}, optional
        See :func:`flown_path`; default ``"local"``, the frame of Table 2.

    Returns
    -------
    pandas.Series
        Indexed by :data:`TABLE2_COLUMNS` (``Vx = V_N``, ``Vy = V_E``,
        ``Vz = V_A`` the climb rate).
    """
    position, velocity = flown_path(sim, frame)
    values = np.full(len(TABLE2_COLUMNS), np.nan)
    if not sim.diverged:
        values = np.concatenate([mse(velocity, sim.reference.velocity),
                                 mse(position, sim.reference.position)])
    return pd.Series(values, index=list(TABLE2_COLUMNS), name="mse")


def control_energy(sim: Simulation) -> pd.Series:
    """Control energy per input, :math:`\\sum_k u_{i,k}^2\\, dt` in rad^2 s
    (:func:`energy`).

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`; ``.sum()`` is
        :math:`\\int u^T u\\, dt` on the grid.
    """
    return pd.Series(energy(as_run(sim).u, sim.dt), index=list(INPUT_NAMES), name="energy")


def peak_input_deg(sim: Simulation) -> pd.Series:
    """Largest :math:`|u_i|` over the run (:func:`peak_abs`), in degrees (compare eqs. 45-48).

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`.
    """
    return pd.Series(np.rad2deg(peak_abs(as_run(sim).u)), index=list(INPUT_NAMES),
                     name="peak_deg")


def saturated_fraction(sim: Simulation, rtol=SATURATION_RTOL) -> float:
    """Fraction of the steps at which at least one input is at or beyond its bound
    (:func:`saturation_mask`).

    For a bounded run this is the time spent on a limit; for an unbounded run it is
    the time the limits of eqs. (45)-(48) would have been violated.

    Parameters
    ----------
    sim : Simulation
    rtol : float, optional
        An input within ``rtol * (upper - lower)`` of a bound counts as on it, >= 0.

    Returns
    -------
    float
        In [0, 1].
    """
    as_run(sim)
    return float(np.mean(saturation_mask(sim.u, sim.lower, sim.upper, rtol)))


def cost(sim: Simulation) -> float:
    """The cost J of eq. (44) of one run (:func:`quadratic_cost`).

    With the design's Q and R and ``x_aug = [eta (r - position); x]`` (eq. 41): the
    state *after* each held input, and no factor 1/2 (which does not change the
    minimizer). This is exactly the cost that :func:`r50lib.bounded.optimal`
    minimizes, so every run on the same grid can be ranked against the bounded
    optimum.

    Returns
    -------
    float
        ``inf`` when the run diverged to non-finite states.
    """
    as_run(sim)
    return float(quadratic_cost(sim.x_aug[1:], sim.u, sim.design.Q, sim.design.R, sim.dt))


def summary(sim: Simulation) -> dict[str, float | bool]:
    """Every measure of one run, keyed as the columns of ``cases.csv``.

    Returns
    -------
    dict
        Keys :data:`SUMMARY_COLUMNS` (:data:`DESCRIPTIONS`): ``mse_vx, mse_vy, mse_vz,
        mse_n, mse_e, mse_a`` (:func:`tracking_mse`), ``max_abs_lat_deg,
        max_abs_lon_deg, max_abs_ped_deg, max_abs_col_deg`` (:func:`peak_input_deg`),
        ``saturated_fraction``, ``cost`` (eq. 44) and ``stable`` (``sim.stable``: no
        divergence and a stable sampled-data loop). A run that diverged has NaN for
        every measure and ``stable = False``, as in a sweep table.
    """
    if as_run(sim).diverged:
        return {c: False if c == "stable" else float("nan") for c in SUMMARY_COLUMNS}
    values = {**dict(zip(MSE_COLUMNS, tracking_mse(sim).to_numpy(), strict=True)),
              **dict(zip(PEAK_COLUMNS, peak_input_deg(sim).to_numpy(), strict=True)),
              "saturated_fraction": saturated_fraction(sim), "cost": cost(sim),
              "stable": sim.stable}
    return {c: values[c] if c == "stable" else float(values[c]) for c in SUMMARY_COLUMNS}
