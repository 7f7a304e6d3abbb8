"""Flights on the quasi-nonlinear R-50: the controllers flown along a reference and judged.

One concept (flying a controller on the truth model and judging the flight), hence one module over 500 lines.

Every controller is judged on the truth model of :mod:`r50lib.nonlinear`, in the
inertial frame; the controller's design model is a different, linear one.

**Flying** (:func:`fly`, batched core :func:`integrate`). The controller runs at its
sample period ``dt``: at ``t_k = t_0 + k dt`` it reads the 17-state ``x_k`` and returns
``u_k``, held over ``[t_k, t_k+1)`` (zero-order hold, as an onboard computer); between
samples the model is integrated by the classical fourth-order Runge-Kutta method with
``substeps`` equal steps (:func:`r50lib.sampled.rk4_step`; by default the fewest whose
step resolves the truth model's fastest mode, :func:`min_substeps`), from :func:`hover_start`
(hovering at the reference's first point) unless told otherwise (e.g. :func:`trim_start`,
in trim on the reference: a flying start). The result is a
:class:`Flight`, measured by :func:`summary`; :func:`case_flights` and :func:`case_rows`
fly the paper's cases for ``reproduce``.

**The controllers** implement the interface of :mod:`r50lib.controller` and live in
their own modules; their constructors are re-exported here, so that ``flight.<name>``
is the one place to reach them:

- :func:`paper_law` (:mod:`r50lib.controller`): the paper's LQR law of a
  :class:`r50lib.tracking.TrackingDesign` on the 17-state, unbounded or clamped by
  eq. (56);
- :func:`tracker` (:mod:`r50lib.tracker`): the flight-worthy tracker, a preview plan
  along the reference plus a gain-scheduled discrete LQR regulator;
- :func:`mpc_tracker` (:mod:`r50lib.mpc_tracker`): the receding-horizon tracker, the
  bounded problem on the linearization along the reference re-solved at every sample
  (for the paper's sharp-cornered references);
- :func:`load`: any of them back from its JSON file (``ctl.export(path)``, format
  version :data:`FORMAT_VERSION`), every key checked as an argument.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from . import frames, metrics
from ._validation import as_finite_array, as_finite_float, as_names
from .controller import FORMAT_VERSION, PaperLaw, hover_start, load, paper_law
from .frames import wrap_angle
from .lq import MAX_STATE, PLAN_MAXIMA, REGULATOR_MAXIMA, bryson_weights
from .metrics import DIVERGENCE_THRESHOLD
from .model import INPUT_NAMES, STATE_NAMES
from .mpc_tracker import MPCTracker, mpc_tracker
from .nonlinear import NL_STATE_NAMES, R50
from .sampled import linearize_along, rk4_step, trim_start
from .tracker import (
    COURSE_MIN_SPEED,
    ERROR_LIMIT,
    FEEDFORWARDS,
    HEADINGS,
    INTEGRAL_NAMES,
    Tracker,
    tracker,
)
from .tracking import TrackingDesign
from .trajectories import Reference, feasible_trajectory

# The controllers' names are re-exported: ``flight.tracker``, ``flight.paper_law``, ...
__all__ = [
    "HEADINGS", "FEEDFORWARDS", "MAX_STATE", "PLAN_MAXIMA", "REGULATOR_MAXIMA", "INTEGRAL_NAMES",
    "ERROR_LIMIT", "COURSE_MIN_SPEED", "Flight", "PaperLaw", "Tracker", "MPCTracker", "hover_start",
    "trim_start", "rk4_step", "REFERENCE_TOLERANCE", "RK4_RADIUS", "fastest_mode",
    "min_substeps", "integrate", "check_controller", "fly", "paper_law",
    "bryson_weights", "linearize_along", "tracker", "mpc_tracker", "load", "summary",
    "CASE_ROW_COLUMNS", "CASE_METHODS", "case_flights", "case_rows", "FORMAT_VERSION",
]

_NX, _NU = len(NL_STATE_NAMES), len(INPUT_NAMES)
#: The largest ``|h lambda|`` at which an RK4 step ``h`` resolves a mode ``lambda`` of the
#: truth model (:func:`min_substeps`): the disc of radius 2.5 lies inside RK4's region of
#: stability ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` in the left half-plane, whose
#: boundary is nearest the origin at 2.62 (2.79 on the real axis), with a margin for the
#: model away from its trim.
RK4_RADIUS = 2.5
_VEL = [STATE_NAMES.index(s) for s in ("u", "v", "w")]
_IPSI = STATE_NAMES.index("psi")
_POS = slice(14, 17)
_UP = np.array([1.0, 1.0, -1.0])


# ---------------------------------------------------------------------------------
# The truth model's integrator.
# ---------------------------------------------------------------------------------

class _LinearTruth:
    """A 17-state linear model flown by :func:`fly` instead of the nonlinear one."""

    batch_shape = ()

    def __init__(self, sys: control.StateSpace):
        if sys.nstates != _NX or sys.ninputs != _NU:
            raise ValueError(f"heli as a linear model must have {_NX} states and {_NU} inputs "
                             f"(e.g. R50().linearize()), got {sys.nstates} and {sys.ninputs}")
        self._AT = np.asarray(sys.A, float).T
        self._BT = np.asarray(sys.B, float).T

    def f_unchecked(self, x, u, wind=None):
        return x @ self._AT + u @ self._BT


def _truth(heli, wind_given: bool):
    if isinstance(heli, R50):
        return heli
    if isinstance(heli, control.StateSpace):
        if wind_given:
            raise ValueError("wind: a linear truth model (control.StateSpace) flies without wind")
        return _LinearTruth(heli)
    raise ValueError(f"heli must be an r50lib.nonlinear.R50 or a 17-state control.StateSpace, "
                     f"got {type(heli).__name__}")


@functools.cache
def _fastest_rate(jacobian: bytes) -> float:
    """The largest ``|lambda|`` (1/s) of a 17 x 17 Jacobian given by its bytes (cached:
    one eigenvalue problem per truth model)."""
    return float(np.abs(np.linalg.eigvals(np.frombuffer(jacobian).reshape(_NX, _NX))).max())


def fastest_mode(heli) -> float:
    """The fastest mode of the truth model, ``max |lambda|`` in 1/s.

    The eigenvalues of its linearization at the hover trim (the origin), computed once
    per model; for the R-50 about 20.9 1/s, the rotor's flapping coupled with the
    fuselage (eqs. 8-9 divided by ``tau_f``, erratum 6). Away from the trim they move
    little (less than 0.01 % up to 20 ft/s).

    Parameters
    ----------
    heli : R50 or control.StateSpace
        As :func:`fly` takes it.

    Returns
    -------
    float
        ``max |lambda|`` over the eigenvalues of the 17 x 17 Jacobian, 1/s.
    """
    truth = _truth(heli, False)
    A = (truth._AT.T if isinstance(truth, _LinearTruth)
         else truth.jacobian(np.zeros(_NX), np.zeros(_NU))[0])
    return _fastest_rate(np.ascontiguousarray(A, dtype=float).tobytes())


def min_substeps(heli, dt) -> int:
    """The fewest RK4 substeps per sample period ``dt`` whose step resolves the truth model.

    The step ``h = dt / substeps`` must keep ``h |lambda| <= RK4_RADIUS`` for the
    :func:`fastest_mode`: with a longer step the integration itself diverges (RK4's
    amplification of that mode exceeds 1), which a flight would report as the
    controller's divergence.

    Parameters
    ----------
    heli : R50 or control.StateSpace
        As :func:`fly` takes it.
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    int
        ``ceil(dt * fastest_mode(heli) / RK4_RADIUS)``, at least 1.

    Examples
    --------
    >>> from r50lib.nonlinear import R50
    >>> min_substeps(R50(), 0.01), min_substeps(R50(), 0.5)
    (1, 5)
    """
    dt = as_finite_float(dt, "dt", positive=True)
    return max(1, math.ceil(dt * fastest_mode(heli) / RK4_RADIUS - 1e-9))


def _wind_schedule(wind, t: np.ndarray, batch: tuple[int, ...]) -> Callable | None:
    """``stages(k, j, m)``: the wind at the three RK4 stage times of substep j of m of step k.

    ``wind`` is None, a constant (3,), an array on the grid ``t`` ((N+1, 3), or
    (S, N+1, 3) for a batch; linear interpolation in time between samples), or a
    callable ``wind(t)`` returning (3,) or (S, 3), evaluated at the stage times.
    """
    if wind is None:
        return None
    n = t.size
    if callable(wind):
        first = as_finite_array(wind(float(t[0])), "wind(t)")
        if first.shape[-1:] != (3,) or first.ndim > 1 + len(batch):
            raise ValueError(f"wind(t) must return the wind N, E, D in ft/s, shape (3,) or "
                             f"{batch + (3,)}, got {first.shape}")
        dt = float(t[1] - t[0])

        def at(time):
            value = np.asarray(wind(time), float)
            if value.shape != first.shape or not np.isfinite(value).all():
                raise ValueError(f"wind(t) must return finite values of shape {first.shape} "
                                 f"(N, E, D in ft/s) at every time; at t = {time:.6g} s it "
                                 f"returned {value.tolist() if value.size <= 3 else value.shape}")
            return value

        def stages(k, j, m):
            t0 = float(t[k]) + dt * j / m
            return at(t0), at(t0 + 0.5 * dt / m), at(t0 + dt / m)

        return stages
    arr = as_finite_array(wind, "wind")
    if arr.shape == (3,):
        return lambda k, j, m: (arr, arr, arr)
    grid_shapes = [(n, 3)] + ([batch[:1] + (n, 3)] if batch else [])
    if arr.shape not in grid_shapes:
        raise ValueError(f"wind must be None, a constant (3,), an array on the flight's grid "
                         f"{' or '.join(map(str, grid_shapes))} (N, E, D in ft/s) or a callable, "
                         f"got shape {arr.shape}")
    grid = np.moveaxis(arr, -2, 0)              # (N+1, ..., 3)
    slope = np.diff(grid, axis=0)

    def stages(k, j, m):
        return tuple(grid[k] + (s / m) * slope[k] for s in (j, j + 0.5, j + 1))

    return stages


def integrate(heli, controller, t, x0, wind=None, substeps: int = 1, observer=None):
    """Fly ``controller`` on ``heli`` over the grid ``t`` (the core of :func:`fly`).

    Vectorized over a batch: ``x0`` of shape (S, 17) flies S aircraft at once (with a
    scaled :class:`r50lib.nonlinear.R50` of batch (S,), S different aircraft), each step
    one RK4 evaluation of the whole batch. A row whose state is non-finite or exceeds
    :data:`r50lib.metrics.DIVERGENCE_THRESHOLD` has diverged: it is set to NaN from
    then on (a single flight stops there).

    Parameters
    ----------
    heli : R50 or 17-state control.StateSpace
    controller : controller (:mod:`r50lib.controller`)
        Called at every sample ``t[k]``, ``k < N``; not reset here.
    t : (N + 1,) array_like
        Sample times, ``t[k] = t[0] + k dt`` with the controller's ``dt``.
    x0 : (17,) or (S, 17) array_like
    wind : optional
        None; a constant (3,); an array on the grid, (N + 1, 3) or (S, N + 1, 3) for a
        batch, linearly interpolated in time inside each step; or a callable
        ``wind(t)`` returning (3,) or (S, 3), evaluated at the RK4 stage times (a value
        that is not finite, or of another shape, is a ValueError naming the wind and
        the time, not a divergence of the flight). NED ft/s.
    substeps : int
        RK4 steps per sample, >= 1 (not checked against the model's fastest mode here:
        :func:`fly` does, :func:`min_substeps`).
    observer : callable, optional
        ``observer(k, x_k, u_k)`` for k = 0..N (``u_N`` is None); when given, no history
        is kept (for long batches), and the final state is returned.

    Returns
    -------
    states : (N + 1, ..., 17) numpy.ndarray
    inputs : (N, ..., 4) numpy.ndarray
        Without ``observer``. Time is the first axis.
    """
    t = as_finite_array(t, "t", ndim=1)
    x = as_finite_array(x0, "x0")
    if x.ndim not in (1, 2) or x.shape[-1] != _NX:
        raise ValueError(f"x0 must have shape (17,) or (S, 17), got {x.shape}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    truth = _truth(heli, wind is not None)
    batch = x.shape[:-1]
    stages = _wind_schedule(wind, t, batch)
    steps = t.size - 1
    h = float(t[1] - t[0]) / substeps
    keep = observer is None
    if keep:
        states = np.full((steps + 1,) + x.shape, np.nan)
        inputs = np.full((steps,) + batch + (_NU,), np.nan)
        states[0] = x
    no_wind = (None, None, None)
    with np.errstate(over="ignore", invalid="ignore"), threadpool_limits(limits=1, user_api="blas"):
        for k in range(steps):
            u = np.asarray(controller(float(t[k]), x), float)
            if keep:
                inputs[k] = u
            else:
                observer(k, x, u)
            for j in range(substeps):
                x = rk4_step(truth, x, u, h, no_wind if stages is None else stages(k, j, substeps))
            if not batch:
                if not np.abs(x).max() <= DIVERGENCE_THRESHOLD:
                    break
            else:
                gone = ~(np.abs(x) <= DIVERGENCE_THRESHOLD).all(axis=-1)
                if gone.any():
                    x = np.where(gone[..., None], np.nan, x)
            if keep:
                states[k + 1] = x
    if keep:
        return states, inputs
    observer(steps, x, None)
    return x

# ---------------------------------------------------------------------------------
# Results.
# ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Flight:
    """One flight on the truth model; attributes as :class:`r50lib.simulation.Simulation`
    where they make sense, so that :mod:`r50lib.metrics` and :mod:`r50lib.plots` apply.

    Sample k is at ``t[k]``; ``u[k]`` is held from ``t[k]`` to ``t[k+1]``. After a
    divergence the states and inputs are NaN.

    Attributes
    ----------
    t : (N + 1,) numpy.ndarray
        s.
    states : (N + 1, 17) numpy.ndarray
        :data:`r50lib.nonlinear.NL_STATE_NAMES`.
    u : (N, 4) numpy.ndarray
        Inputs in rad.
    reference : Reference
        On the grid ``t``.
    heading_reference : (N + 1,) numpy.ndarray
        The controller's heading reference, rad.
    label : str
        The controller's label.
    lower, upper : (4,) numpy.ndarray
        The controller's input bounds, rad.
    design : TrackingDesign or None
        For the paper's law: its design (the cost of eq. 44 and its error states).
    bounds : str or None
        ``"saturate"`` for the clamped paper law, None otherwise (the tracker clamps
        to ``lower``, ``upper`` always).
    substeps : int
        The RK4 steps of the truth model per sample (:func:`fly`).
    """

    t: np.ndarray
    states: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    reference: Reference = field(repr=False)
    heading_reference: np.ndarray = field(repr=False)
    label: str
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    design: TrackingDesign | None = field(default=None, repr=False)
    bounds: str | None = None
    substeps: int = 1

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return float(self.t[1] - self.t[0])

    @property
    def x(self) -> np.ndarray:
        """The 14 states of :data:`r50lib.model.STATE_NAMES`, (N + 1, 14)."""
        return self.states[:, :14]

    @property
    def inertial_position(self) -> np.ndarray:
        """Where the helicopter is: N, E, A (= -D) in ft from the N, E, D states."""
        return self.states[:, _POS] * _UP

    @property
    def inertial_error(self) -> np.ndarray:
        """``inertial_position - reference.position`` (N, E, A), ft."""
        return self.inertial_position - self.reference.position

    @property
    def heading_error(self) -> np.ndarray:
        """``psi - heading_reference`` wrapped to [-pi, pi), rad."""
        return wrap_angle(self.states[:, _IPSI] - self.heading_reference)

    @property
    def local_velocity(self) -> np.ndarray:
        """V_N, V_E, V_A: the body velocity rotated by eq. (58) (erratum 8), ft/s."""
        x = self.states
        return frames.to_local(x[:, _VEL], x[:, 4], x[:, 5], x[:, _IPSI])

    @property
    def position(self) -> np.ndarray:
        """The body-integrated position (eqs. 38-39), z down, ft: ``u, v, w`` integrated by
        the trapezoidal rule from the first N, E, D (what the paper's law tracks)."""
        v = self.states[:, _VEL]
        steps = 0.5 * self.dt * (v[1:] + v[:-1])
        start = self.states[0, _POS]
        return np.vstack([start, start + np.cumsum(steps, axis=0)])

    @property
    def body_position(self) -> np.ndarray:
        """The body-integrated position as (x, y, -z), ft."""
        return self.position * _UP

    @property
    def body_velocity(self) -> np.ndarray:
        """``(u, v, -w)``, ft/s."""
        return self.states[:, _VEL] * _UP

    @property
    def local_position(self) -> np.ndarray:
        """Eq. (58) applied to the body-integrated position (the paper's presentation)."""
        x = self.states
        return frames.to_local(self.position, x[:, 4], x[:, 5], x[:, _IPSI])

    @property
    def error(self) -> np.ndarray:
        """The error states of eq. (41), ``eta (r - position)`` (paper's law only)."""
        if self.design is None:
            raise ValueError("error: this flight has no TrackingDesign (not the paper's law)")
        return self.design.eta * (self.reference.xyz - self.position)

    @property
    def x_aug(self) -> np.ndarray:
        """``[error; x]`` of eq. (41) (paper's law only), for :func:`r50lib.metrics.cost`."""
        return np.hstack([self.error, self.x])

    @property
    def divergence_time(self) -> float:
        """First time (s) with a non-finite state or one beyond the divergence threshold
        (:func:`r50lib.metrics.divergence_time`); NaN when the flight never diverges."""
        return float(metrics.divergence_time(self.t, self.states))

    @property
    def diverged(self) -> bool:
        """True when the flight diverged (:attr:`divergence_time`)."""
        return not np.isnan(self.divergence_time)

    @property
    def stable(self) -> bool:
        """Not diverged, and (paper's law) a stable continuous design."""
        return bool(not self.diverged and (self.design is None or self.design.is_stable))

    def mse(self, frame: str = "inertial") -> pd.Series:
        """Mean square errors per axis, :func:`r50lib.metrics.tracking_mse`."""
        return metrics.tracking_mse(self, frame=frame)

    def to_frame(self) -> pd.DataFrame:
        """Every signal as columns indexed by ``t``: the 17 states, the inputs (NaN in the
        last row), the inertial N, E, A, the local velocity and the reference."""
        u = np.vstack([self.u, np.full((1, _NU), np.nan)])
        ref = np.hstack([self.reference.position, self.reference.velocity])
        names = ("N", "E", "A", "V_N", "V_E", "V_A")
        columns = (list(NL_STATE_NAMES) + list(INPUT_NAMES) + [f"{c}_inertial" for c in names[:3]]
                   + list(names[3:]) + [f"{c}_ref" for c in names] + ["psi_ref"])
        data = np.hstack([self.states, u, self.inertial_position, self.local_velocity, ref,
                          self.heading_reference[:, None]])
        return pd.DataFrame(data, columns=columns, index=pd.Index(self.t, name="t"))


def summary(flight: Flight) -> dict[str, float | bool]:
    """The measures of a flight in the inertial frame (the measures the trackers' targets are stated in).

    Returns
    -------
    dict
        ``rms_n, rms_e, rms_a`` (RMS inertial position error, ft), ``max_error`` (largest
        3-D inertial error, ft), ``max_heading_error_deg``, ``max_abs_lat_deg`` ...
        ``max_abs_col_deg`` (:func:`r50lib.metrics.peak_input_deg`),
        ``saturated_fraction`` (:func:`r50lib.metrics.saturated_fraction`, with the
        controller's bounds), ``stable`` and ``divergence_time`` (s, NaN if none).
    """
    mse = metrics.tracking_mse(flight, frame="inertial")
    peak = metrics.peak_input_deg(flight)
    out: dict[str, float | bool] = {f"rms_{c.lower()}": float(np.sqrt(mse[c])) for c in "NEA"}
    out["max_error"] = float(np.max(np.linalg.norm(flight.inertial_error, axis=1)))
    out["max_heading_error_deg"] = float(np.rad2deg(np.max(np.abs(flight.heading_error))))
    out.update({f"max_abs_{n.removeprefix('delta_')}_deg": float(peak[n]) for n in INPUT_NAMES})
    out["saturated_fraction"] = metrics.saturated_fraction(flight)
    out["stable"] = flight.stable
    out["divergence_time"] = flight.divergence_time
    return out


#: How far (relative, absolute in ft and s) the reference flown may be from the one a
#: controller is planned for (:func:`check_controller`). A controller's own copy is
#: exact: in memory it is the same array, and a file keeps it bit for bit (JSON writes a
#: float as its shortest repr, which reads back as the same float). The tolerance admits
#: only the same reference rebuilt another way, e.g. read back from
#: :func:`r50lib.trajectories.to_csv` (12 significant digits): a nanometre-scale gap.
REFERENCE_TOLERANCE = (1e-10, 1e-9)


def _describe(t: np.ndarray, position: np.ndarray) -> str:
    return (f"{t.size} samples, t = {t[0]:g} .. {t[-1]:g} s, (N, E, A) = "
            f"{np.round(position[0], 6).tolist()} .. {np.round(position[-1], 6).tolist()} ft")


def _check_reference(controller, ref: Reference) -> None:
    """Refuse a reference other than the one ``controller`` is planned for."""
    planned = np.asarray(controller.reference_position, float)
    t = float(controller.t0) + float(controller.dt) * np.arange(planned.shape[0])
    n = min(t.size, ref.t.size)
    rtol, atol = REFERENCE_TOLERANCE
    differ = ~(np.isclose(t[:n], ref.t[:n], rtol=rtol, atol=atol)
               & np.isclose(planned[:n], ref.position[:n], rtol=rtol, atol=atol).all(axis=1))
    if t.size == ref.t.size and not differ.any():
        return
    if differ.any():
        k = int(np.flatnonzero(differ)[0])
        where = (f"they first differ at sample {k}: t = {t[k]:g} s at "
                 f"{np.round(planned[k], 6).tolist()} ft against t = {ref.t[k]:g} s at "
                 f"{np.round(ref.position[k], 6).tolist()} ft")
    else:
        where = f"their first {n} samples agree"
    raise ValueError(f"controller: planned for another reference ({_describe(t, planned)}) than "
                     f"the one flown ({_describe(ref.t, ref.position)}); {where}")


def check_controller(controller, reference, dt) -> Reference:
    """Check that ``controller`` implements the interface (module docstring) and is planned
    for ``reference`` at ``dt``; return the reference resampled to ``dt``.

    A controller with a ``reference_position`` (those of r50lib) must be planned for
    this very reference: the same samples, times and positions within
    :data:`REFERENCE_TOLERANCE`. Without one, its time span must cover the reference's.

    Raises
    ------
    ValueError
        For a reference that is not a :class:`r50lib.trajectories.Reference`, a bad
        ``dt``, an object without the interface, a controller with another ``dt``, or one
        planned for another reference (the message describes both: samples, time span,
        end points, the first sample that differs), or for a shorter or different time
        span.
    """
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a Reference, got {type(reference).__name__}")
    dt = as_finite_float(dt, "dt", positive=True)
    ref = reference.resample(dt)
    missing = [a for a in ("dt", "t0", "steps", "heading", "lower", "upper", "label", "reset")
               if not hasattr(controller, a)]
    if missing or not callable(controller):
        raise ValueError(f"controller must be a controller of r50lib.flight (callable, with "
                         f"dt, t0, steps, heading, lower, upper, label, reset); lacks {missing}")
    if abs(float(controller.dt) - dt) > 1e-12 * max(1.0, dt):
        raise ValueError(f"controller: its sample period {controller.dt:g} s differs from "
                         f"fly's dt = {dt:g} s")
    if getattr(controller, "reference_position", None) is not None:
        _check_reference(controller, ref)
    elif abs(float(controller.t0) - ref.t[0]) > 1e-9 or controller.steps < ref.t.size:
        raise ValueError(f"controller: planned for t = {controller.t0:g} .. "
                         f"{controller.t0 + (controller.steps - 1) * dt:g} s, but the reference "
                         f"runs from {ref.t[0]:g} to {ref.t[-1]:g} s")
    return ref


def fly(heli, controller, reference, dt=0.01, wind=None, x0=None, *,
        substeps: int | None = None) -> Flight:
    """Fly a controller along a reference on the truth model (fixed-step RK4, inputs held).

    Parameters
    ----------
    heli : R50 or control.StateSpace
        The truth model: :class:`r50lib.nonlinear.R50` (unscaled), or a 17-state linear
        model ``x_dot = A x + B u`` in absolute states, i.e. a linearization about the hover
        trim at the origin, ``R50().linearize()`` (flown without wind).
    controller : controller
        See :mod:`r50lib.controller`; its ``dt`` must equal ``dt``. It is reset first.
    reference : Reference
        Resampled to ``t_0 + k dt`` (:meth:`r50lib.trajectories.Reference.resample`).
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``.
    wind : optional
        See :func:`integrate`: None, (3,), (N + 1, 3) on the grid, or ``wind(t)``.
    x0 : (17,) array_like, optional
        Default :func:`hover_start` (hovering at the reference's start, heading 0).
    substeps : int, optional
        RK4 steps per sample, at least :func:`min_substeps` (the step ``dt / substeps``
        must resolve the truth model's fastest mode, or the integration diverges on its
        own). Default: that smallest number, recorded as :attr:`Flight.substeps` (1 up to
        ``dt`` = 0.119 s on the R-50). A number given is never changed: one too small is
        refused, never increased behind the caller's back.

    Returns
    -------
    Flight

    Raises
    ------
    ValueError
        Before any work: a bad argument, a controller with another ``dt`` or planned for
        another reference, a wrongly shaped or non-finite wind, ``substeps`` below
        :func:`min_substeps` (the message names the smallest that works).
    """
    ref = check_controller(controller, reference, dt)
    if isinstance(heli, R50) and heli.batch_shape:
        raise ValueError("heli: fly flies one aircraft; use integrate() for a scaled (batched) "
                         "model")
    x0 = hover_start(ref) if x0 is None else as_finite_array(x0, "x0", shape=(_NX,))
    _truth(heli, wind is not None)
    _wind_schedule(wind, ref.t, ())
    dt = float(ref.t[1] - ref.t[0])
    fewest = min_substeps(heli, dt)
    if substeps is None:
        substeps = fewest
    elif isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1 or None, got {substeps!r}")
    elif substeps < fewest:
        raise ValueError(f"substeps = {substeps} at dt = {dt:g} s is an RK4 step of "
                         f"{dt / substeps:.3g} s, too long for the truth model's fastest mode "
                         f"({fastest_mode(heli):.3g} 1/s): the integration itself would "
                         f"diverge; substeps must be at least {fewest} (or None: chosen)")
    controller.reset()
    states, inputs = integrate(heli, controller, ref.t, x0, wind=wind, substeps=substeps)
    return Flight(t=ref.t, states=states, u=inputs, reference=ref,
                  heading_reference=np.asarray(controller.heading[:ref.t.size], float),
                  label=controller.label, lower=controller.lower, upper=controller.upper,
                  design=getattr(controller, "design", None),
                  bounds=getattr(controller, "bounds", None), substeps=substeps)

# ---------------------------------------------------------------------------------
# The paper's cases on the truth model (rows for ``reproduce``).
# ---------------------------------------------------------------------------------

#: Columns of :func:`case_rows`: the case, what was flown, and the inertial measures.
CASE_ROW_COLUMNS = (
    "case", "method", "design_model", "trajectory", "truth_model", "frame",
    "mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a",
    "rms_n", "rms_e", "rms_a", "max_error", "max_heading_error_deg",
    "max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg",
    "saturated_fraction", "stable", "divergence_time", "dt",
)
#: Keys of :func:`case_flights`, in row order.
CASE_METHODS = ("paper_cruise", "paper_hover", "tracker")


def case_flights(case, dt=0.01, *, max_accel=1.0, heli: R50 | None = None,
                 controller: Tracker | None = None, methods=CASE_METHODS,
                 substeps: int | None = None) -> dict[str, Flight]:
    """One of the paper's cases flown on the truth model, by the paper's law and the tracker.

    All three fly the **feasible** version of the case's trajectory
    (:func:`r50lib.trajectories.feasible_trajectory` at ``max_accel``) on the hover
    quasi-nonlinear model, from hover at its start:

    - ``"paper_cruise"``: the paper's law as published, designed on the cruise model
      (``case.design()``), unbounded for Cases 1-2, clamped by eq. (56) for Cases 3-4
      (the bounded optimum is an open-loop plan, not a law: not flown);
    - ``"paper_hover"``: the same weights designed on the hover model, the model of the
      flight (so the difference to the first is the design model, not the frame);
    - ``"tracker"``: the flight-worthy tracker with its defaults.

    Parameters
    ----------
    case : r50lib.cases.Case
        Used through ``number``, ``trajectory``, ``bounded`` and ``design(condition)``.
    dt : float
        Sample period in s, > 0.
    max_accel : float
        Of the feasible trajectory, ft/s^2 (>= 1 for the circle of Cases 2 and 4).
    heli : R50, optional
        The truth model; default ``R50()``.
    controller : Tracker, optional
        A tracker already designed for this feasible trajectory and ``dt`` (e.g. shared
        by Cases 1 and 3); default: designed here (when ``"tracker"`` is flown).
    methods : sequence of str
        The keys of :data:`CASE_METHODS` to fly (default all).
    substeps : int, optional
        RK4 steps of the truth model per sample period (:func:`fly`: at least
        :func:`min_substeps`; default that smallest number).

    Returns
    -------
    dict of str to Flight
        Keyed by ``methods``, in the order of :data:`CASE_METHODS`.
    """
    methods = as_names(methods, "methods", CASE_METHODS)
    heli = R50() if heli is None else heli
    dt = as_finite_float(dt, "dt", positive=True)
    reference = feasible_trajectory(case.trajectory, max_accel=max_accel, dt=dt)
    bounds = "saturate" if case.bounded else None
    controllers = {}
    for key in CASE_METHODS:
        if key not in methods:
            continue
        if key == "tracker":
            controllers[key] = tracker(heli, reference, dt) if controller is None else controller
        else:
            condition = key.removeprefix("paper_")
            controllers[key] = paper_law(case.design(condition), reference, dt, bounds=bounds)
    return {key: fly(heli, ctl, reference, dt, substeps=substeps)
            for key, ctl in controllers.items()}


def case_rows(case, flights: dict[str, Flight], *, max_accel=1.0) -> pd.DataFrame:
    """The rows of :func:`case_flights`' flights, columns :data:`CASE_ROW_COLUMNS`.

    The MSE columns are Table 2's (:func:`r50lib.metrics.tracking_mse`) in the
    **inertial** frame, against the feasible reference; the other measures are those of
    :func:`summary`.
    """
    rows = []
    for fl in flights.values():
        design_model = fl.design.plant.name if fl.design is not None else "R-50 hover (nonlinear)"
        mse = metrics.tracking_mse(fl, frame="inertial").to_numpy()
        rows.append({"case": case.number, "method": fl.label, "design_model": design_model,
                     "trajectory": f"{case.trajectory}, feasible at max_accel = {max_accel:g} "
                                   f"ft/s^2",
                     "truth_model": "quasi-nonlinear R-50 (hover)", "frame": "inertial",
                     **dict(zip(CASE_ROW_COLUMNS[6:12], mse, strict=True)), **summary(fl),
                     "dt": fl.dt})
    return pd.DataFrame(rows, columns=list(CASE_ROW_COLUMNS))
