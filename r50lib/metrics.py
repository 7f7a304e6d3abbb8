"""Performance measures of a flight: Table 2, control expenditure, limits and stability.

The module holds one concept: the per-run rules and the run record they read.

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
:func:`cost`, :func:`summary`) take a :class:`Run`, the one record of a flown run
that the sampled loop (:class:`r50lib.simulation.Simulation`), the bounded optimum
(:class:`r50lib.bounded.BoundedSolution`) and a flight on the truth model
(:class:`r50lib.flight.Flight`) derive from (:func:`as_run`; anything else is a
TypeError). The record's own views and verdicts (its position in each frame, its
divergence, stability and Table 2 errors) are these rules applied once. A run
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

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pandas as pd

from . import frames
from ._validation import InputTypeError, as_choice, as_finite_array, as_finite_float
from .digits import number
from .limits import PAPER_LIMITS_DEG
from .model import INPUT_NAMES, STATE_INDEX, VELOCITY_INDEX
from .trajectories import Reference

if TYPE_CHECKING:
    from .tracking import TrackingDesign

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
    "Run",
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

    An input within ``rtol * (upper - lower)`` of a bound counts as on it, so a clipped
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

    A saturated law can diverge although its linear loop is stable (saturation opens the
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


# ------------------------------------------------------------------- the run record


@dataclass(frozen=True, kw_only=True)
class Run(ABC):
    """One flown run, whatever flew it: the record every rule of one run reads.

    The sampled linear loop (:class:`r50lib.simulation.Simulation`), the bounded optimum
    (:class:`r50lib.bounded.BoundedSolution`) and a flight on the truth model
    (:class:`r50lib.flight.Flight`) derive from it; :func:`as_run` accepts exactly its
    instances. It holds what every run has (the fields below) and derives, once for all
    of them, the views of the flight in each frame of :data:`FRAMES` and the verdicts
    (divergence, stability, Table 2).

    Like python-control's ``control.TimeResponseData``, it holds the arrays of a
    response on its time grid; a run is never changed once flown (frozen). The kinds of
    run add their own fields (a certificate, a controller's label) and store their
    states differently: each provides ``x`` and ``position`` (as fields, or derived from
    its states) and says which states it integrated (:meth:`_integrated_states`) and
    which columns it shows (:meth:`_signals`).

    Sample k is at ``t[k]``, k = 0..N; the input ``u[k]`` is held from ``t[k]`` to
    ``t[k+1]``.

    Attributes
    ----------
    t : (N + 1,) numpy.ndarray
        Times in s.
    u : (N, 4) numpy.ndarray
        Inputs (:data:`r50lib.model.INPUT_NAMES`) in rad.
    reference : r50lib.trajectories.Reference
        The reference on the grid ``t``.
    design : r50lib.tracking.TrackingDesign or None
        The design whose weights define the cost of eq. (44) and the error states of
        eq. (41); None for a controller that has none.
    bounds : str or None
        How the inputs were bounded (``"saturate"``: eq. 56 with p = K x; a bounded
        method names itself); None for none.
    lower, upper : (4,) numpy.ndarray
        Input limits of eqs. (45)-(48) in rad, used by the rules even when the run did
        not enforce them.
    spectral_radius : float
        Spectral radius of the discrete closed loop ``Phi - Gamma K M`` (< 1: the
        sampled-data linear loop is stable); NaN when the run is not a fixed linear
        feedback (the default).
    x : (N + 1, 14) numpy.ndarray
        Model states (:data:`r50lib.model.STATE_NAMES`), ft/s, rad/s, rad (in a
        subclass).
    position : (N + 1, 3) numpy.ndarray
        The body-integrated position, the integral of (u, v, w) of eqs. (38)-(39), ft, z
        down (in a subclass).
    """

    #: The frame :meth:`mse` measures in by default (:data:`FRAMES`).
    default_frame: ClassVar[str] = "local"

    t: np.ndarray
    u: np.ndarray
    reference: Reference
    design: TrackingDesign | None
    bounds: str | None
    lower: np.ndarray
    upper: np.ndarray
    spectral_radius: float = float("nan")

    def __repr__(self) -> str:
        """One line: what flew (:meth:`_identity`), the time grid, and after a semicolon
        the verdicts (:meth:`_verdicts`). A subclass is a dataclass with ``repr=False``,
        so that it keeps this repr."""
        grid = f"{number(self.t[0])} to {number(self.t[-1])} s at dt {number(self.dt)} s"
        return (f"{type(self).__name__}({', '.join([*self._identity(), grid])}; "
                f"{', '.join(self._verdicts())})")

    def _identity(self) -> list[str]:
        """What flew, for :meth:`__repr__`: the design's plant and eta, and the bounds."""
        design = [] if self.design is None else [self.design.plant.name, f"eta={self.design.eta:g}"]
        return [*design, self.bounds or "unbounded"]

    def _verdicts(self) -> list[str]:
        """The run's verdicts, for :meth:`__repr__`: when it diverged, or whether it is
        stable; then the spectral radius of a fixed linear feedback."""
        verdict = (f"diverged at {number(self.divergence_time)} s" if self.diverged
                   else "stable" if self.stable else "unstable")
        radius = [] if np.isnan(self.spectral_radius) else [f"spectral radius {number(self.spectral_radius)}"]
        return [verdict, *radius]

    @abstractmethod
    def _integrated_states(self) -> np.ndarray:
        """Every state the run integrated, (N + 1, n): what :attr:`divergence_time` judges."""

    @abstractmethod
    def _signals(self) -> list[tuple[Sequence[str], np.ndarray]]:
        """The column blocks of :meth:`to_frame`, each ``(names, (N + 1, len(names)))``."""

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return float(self.t[1] - self.t[0])

    @cached_property
    def error(self) -> np.ndarray:
        """The error states of eq. (41), ``eta (r - position)`` with r the reference as
        (N, E, -A), shape (N + 1, 3); a ValueError for a run without a design."""
        if self.design is None:
            raise ValueError("error: this run has no TrackingDesign (not the paper's law)")
        return self.design.eta * (self.reference.xyz - self.position)

    @property
    def x_aug(self) -> np.ndarray:
        """The augmented state of eq. (41), ``[error; x]``, shape (N + 1, 17)."""
        return np.hstack([self.error, self.x])

    def _attitude(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.x[:, STATE_INDEX["phi"]], self.x[:, STATE_INDEX["theta"]], self.x[:, STATE_INDEX["psi"]]

    @cached_property
    def local_position(self) -> np.ndarray:
        """N, E, A in ft: eq. (58) (erratum 8) applied to the body-integrated position,
        the paper's presentation. Shape (N + 1, 3)."""
        return frames.to_local(self.position, *self._attitude())

    @cached_property
    def local_velocity(self) -> np.ndarray:
        """V_N, V_E, V_A (climb rate) in ft/s: the body velocity rotated by eq. (58)
        (erratum 8). Shape (N + 1, 3)."""
        return frames.to_local(self.x[:, list(VELOCITY_INDEX)], *self._attitude())

    @property
    def body_position(self) -> np.ndarray:
        """The body-integrated position as (x, y, -z), ft: what the controller compares
        with the reference (N, E, A) (eqs. 38-39); equal to :attr:`local_position` at
        zero attitude. Shape (N + 1, 3)."""
        return self.position * frames.UP

    @property
    def body_velocity(self) -> np.ndarray:
        """The body velocity as (u, v, -w), ft/s, shape (N + 1, 3); equal to
        :attr:`local_velocity` at zero attitude."""
        return self.x[:, list(VELOCITY_INDEX)] * frames.UP

    @cached_property
    def inertial_position(self) -> np.ndarray:
        """Where the helicopter physically flies: N, E, A in ft, shape (N + 1, 3).

        The local velocity of eq. (58), ``T^T [u, v, w]`` (which is right at any
        attitude), integrated in time by the trapezoidal rule from the starting point.
        Eq. (58) applied to the *position* rotates the body-integrated position by the
        current attitude, which is only a position while the heading stays near zero;
        the controller itself tracks the body-integrated position (eqs. 38-39). All
        three agree while the attitude is small.
        """
        v = self.local_velocity
        steps = 0.5 * np.diff(self.t)[:, None] * (v[1:] + v[:-1])
        start = self.body_position[0]
        return np.vstack([start, start + np.cumsum(steps, axis=0)])

    @cached_property
    def divergence_time(self) -> float:
        """First time in s at which a state is non-finite or exceeds
        :data:`DIVERGENCE_THRESHOLD` (:func:`divergence_time`); NaN when the run never
        does."""
        return float(divergence_time(self.t, self._integrated_states()))

    @property
    def diverged(self) -> bool:
        """True when a state is non-finite or exceeds :data:`DIVERGENCE_THRESHOLD`."""
        return not np.isnan(self.divergence_time)

    @property
    def stable(self) -> bool:
        """True when the run did not diverge and, for a fixed linear feedback, both the
        continuous design and the sampled-data loop are stable (spectral radius < 1):
        :func:`loop_stable`.

        A saturated law (``bounds="saturate"``) can diverge although its linear loop is
        stable: saturation opens the loop.
        """
        pole = np.nan if self.design is None else self.design.closed_loop_poles.real.max()
        return bool(loop_stable(self.diverged, self.spectral_radius, pole))

    def mse(self, frame: str | None = None) -> pd.Series:
        """Mean square tracking errors as in Table 2 (:func:`tracking_mse`), in ``frame``
        (default :attr:`default_frame`: ``"local"``, ``"inertial"`` on the truth model)."""
        return tracking_mse(self, frame=self.default_frame if frame is None else frame)

    def _held_inputs(self) -> tuple[Sequence[str], np.ndarray]:
        """The inputs as a column block, NaN in the last row (no input after the last sample)."""
        return INPUT_NAMES, np.vstack([self.u, np.full((1, self.u.shape[1]), np.nan)])

    def _reference_signals(self) -> tuple[Sequence[str], np.ndarray]:
        """The reference N, E, A, V_N, V_E, V_A as ``<name>_ref`` columns."""
        return ([f"{c}_ref" for c in frames.LOCAL_NAMES],
                np.hstack([self.reference.position, self.reference.velocity]))

    def to_frame(self) -> pd.DataFrame:
        """Every signal as columns of a DataFrame indexed by ``t`` (s); the columns are the
        subclass's (:meth:`_signals`), the inputs with NaN in the last row."""
        blocks = self._signals()
        columns = [name for names, _ in blocks for name in names]
        return pd.DataFrame(np.hstack([block for _, block in blocks]), columns=columns,
                            index=pd.Index(self.t, name="t"))


# ------------------------------------------------------------------- one run


def as_run(sim, name: str = "sim") -> Run:
    """``sim`` if it is a :class:`Run`.

    Raises
    ------
    r50lib.InputTypeError
        (a TypeError) naming ``name`` otherwise, e.g. for None or a DataFrame.
    """
    if not isinstance(sim, Run):
        raise InputTypeError(f"{name} must be a Run (r50lib.metrics.Run: a Simulation of "
                             f"r50lib.simulation.simulate, a BoundedSolution of "
                             f"r50lib.bounded.optimal, a Flight of r50lib.flight.fly), "
                             f"got {type(sim).__name__}")
    return sim


def flown_path(sim: Run, frame: str = "local") -> tuple[np.ndarray, np.ndarray]:
    """The flown position (N, E, A in ft) and velocity (ft/s) of a run in ``frame``.

    Parameters
    ----------
    sim : Run
    frame : {"local", "body", "inertial"}, optional
        ``"local"`` (Table 2, the default): position and velocity mapped to the local
        horizon frame by eq. (58) (erratum 8). ``"body"``: the body-integrated
        position (x, y, -z) and velocity (u, v, -w) that the controller itself
        compares with the reference (eqs. 38-39). ``"inertial"``: the physical flight
        path, the local velocity of eq. (58) integrated in time
        (:attr:`Run.inertial_position`), with the local velocity. The three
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


def tracking_mse(sim: Run, frame: str = "local") -> pd.Series:
    """Mean square tracking errors per axis, as in the paper's Table 2 (:func:`mse`).

    The flown position N, E, A (ft^2) against the reference's, and the velocities
    V_N, V_E, V_A against the reference's own velocity ((ft/s)^2), in ``frame``
    (:func:`flown_path`). NaN for a run that diverged.

    Parameters
    ----------
    sim : Run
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


def control_energy(sim: Run) -> pd.Series:
    """Control energy per input, :math:`\\sum_k u_{i,k}^2\\, dt` in rad^2 s
    (:func:`energy`).

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`; ``.sum()`` is
        :math:`\\int u^T u\\, dt` on the grid.
    """
    return pd.Series(energy(as_run(sim).u, sim.dt), index=list(INPUT_NAMES), name="energy")


def peak_input_deg(sim: Run) -> pd.Series:
    """Largest :math:`|u_i|` over the run (:func:`peak_abs`), in degrees (compare eqs. 45-48).

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`.
    """
    return pd.Series(np.rad2deg(peak_abs(as_run(sim).u)), index=list(INPUT_NAMES),
                     name="peak_deg")


def saturated_fraction(sim: Run, rtol=SATURATION_RTOL) -> float:
    """Fraction of the steps at which at least one input is at or beyond its bound
    (:func:`saturation_mask`).

    For a bounded run this is the time spent on a limit; for an unbounded run it is
    the time the limits of eqs. (45)-(48) would have been violated.

    Parameters
    ----------
    sim : Run
    rtol : float, optional
        An input within ``rtol * (upper - lower)`` of a bound counts as on it, >= 0.

    Returns
    -------
    float
        In [0, 1].
    """
    as_run(sim)
    return float(np.mean(saturation_mask(sim.u, sim.lower, sim.upper, rtol)))


def cost(sim: Run) -> float:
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


def summary(sim: Run) -> dict[str, float | bool]:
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
