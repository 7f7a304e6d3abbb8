"""Flights on the quasi-nonlinear R-50: a controller flown along a reference and judged.

The module holds one concept, the flight: every controller is judged on the truth
model of :mod:`r50lib.nonlinear`, in the inertial frame, while its design model is a
different, linear one. The
controllers implement the interface of :mod:`r50lib.controller` and live in their own
modules: the paper's law (:func:`r50lib.controller.paper_law`), the flight-worthy
tracker (:func:`r50lib.tracker.tracker`) and the receding-horizon tracker
(:func:`r50lib.mpc_tracker.mpc_tracker`); :func:`r50lib.controller.load` reads any of
them back from its file.

The controller runs at its sample period ``dt``: at ``t_k = t_0 + k dt`` it reads the
17-state ``x_k`` and returns ``u_k``, held over ``[t_k, t_k+1)`` (zero-order hold, as
an onboard computer). Between samples the model is integrated by the classical
fourth-order Runge-Kutta method with ``substeps`` equal steps
(:func:`r50lib.sampled.rk4_step`); by default the fewest whose step resolves the truth
model's fastest mode (:func:`min_substeps`, :func:`fastest_mode`). A flight starts
hovering at the reference's first point (:func:`r50lib.controller.hover_start`) unless
told otherwise (e.g. :func:`r50lib.sampled.trim_start`, in trim on the reference: a
flying start).

:func:`fly` checks its arguments (:func:`check_controller`: the controller is planned
for this reference at this ``dt``) and flies one aircraft; :func:`integrate` is its
batched core, which flies S aircraft at once (the Monte Carlo study of
:mod:`r50lib.robustness`). The result is a :class:`Flight`, a
:class:`r50lib.metrics.Run` like the runs on the linear model, measured by
:func:`summary`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from threadpoolctl import threadpool_limits

from . import metrics
from ._validation import as_finite_array, as_finite_float, is_state_space
from .controller import hover_start
from .frames import UP, wrap_angle
from .metrics import DIVERGENCE_THRESHOLD
from .model import INPUT_NAMES, NINPUTS, STATE_INDEX, VELOCITY_INDEX
from .nonlinear import NL_STATE_NAMES, NSTATES, POSITION_INDEX, R50
from .sampled import _kernel as _step_kernel
from .sampled import rk4_sample, rk4_step, runs_compiled
from .tracking import TrackingDesign
from .trajectories import Reference

if TYPE_CHECKING:
    import control

__all__ = ["Flight", "REFERENCE_TOLERANCE", "RK4_RADIUS", "OBSERVER_BLOCK", "fastest_mode",
           "min_substeps", "integrate", "check_controller", "fly", "summary"]

#: The largest ``|h lambda|`` at which an RK4 step ``h`` resolves a mode ``lambda`` of the
#: truth model (:func:`min_substeps`): the disc of radius 2.5 lies inside RK4's region of
#: stability ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` in the left half-plane, whose
#: boundary is nearest the origin at 2.62 (2.79 on the real axis), with a margin for the
#: model away from its trim.
RK4_RADIUS = 2.5
#: The most samples of a batch that :func:`integrate` flies in one compiled call and shows
#: its ``observer`` at once (memory: a block of states and inputs, 21 floats a sample and
#: aircraft).
OBSERVER_BLOCK = 256


# ---------------------------------------------------------------------------------
# The truth model's integrator.
# ---------------------------------------------------------------------------------

class _LinearTruth:
    """A 17-state linear model flown by :func:`fly` instead of the nonlinear one."""

    batch_shape = ()

    def __init__(self, sys: control.StateSpace):
        if sys.nstates != NSTATES or sys.ninputs != NINPUTS:
            raise ValueError(f"heli as a linear model must have {NSTATES} states and {NINPUTS} inputs "
                             f"(e.g. R50().linearize()), got {sys.nstates} and {sys.ninputs}")
        self._AT = np.asarray(sys.A, float).T
        self._BT = np.asarray(sys.B, float).T

    def f_unchecked(self, x, u, wind=None):
        return x @ self._AT + u @ self._BT


def _truth(heli, wind_given: bool):
    if isinstance(heli, R50):
        return heli
    if is_state_space(heli):
        if wind_given:
            raise ValueError("wind: a linear truth model (control.StateSpace) flies without wind")
        return _LinearTruth(heli)
    raise ValueError(f"heli must be an r50lib.nonlinear.R50 or a 17-state control.StateSpace, "
                     f"got {type(heli).__name__}")


@functools.cache
def _fastest_rate(jacobian: bytes) -> float:
    """The largest ``|lambda|`` (1/s) of a 17 x 17 Jacobian given by its bytes (cached:
    one eigenvalue problem per truth model)."""
    return float(np.abs(np.linalg.eigvals(np.frombuffer(jacobian).reshape(NSTATES, NSTATES))).max())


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
         else truth.jacobian(np.zeros(NSTATES), np.zeros(NINPUTS))[0])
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


def _wind_schedule(wind, t: np.ndarray, batch: tuple[int, ...]) -> tuple | None:
    """The wind over each sample of the grid ``t``: None (calm), ``("linear", at, rows)``
    with ``at(k)`` the wind at the start of sample k and its change over it (a constant or
    a record on the grid, linear in time in between: :func:`r50lib.sampled.rk4_sample`)
    and ``rows`` those as two arrays (W, ...) with the sample first (W = 1 for a
    constant), or ``("stages", stages, None)`` with ``stages(k, j, m)`` the wind at the
    three RK4 stage times of substep j of m of sample k (a callable, evaluated there).

    ``wind`` is None, a constant (3,), an array on the grid ``t`` ((N+1, 3), or
    (S, N+1, 3) for a batch) or a callable ``wind(t)`` returning (3,) or (S, 3).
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

        return "stages", stages, None
    arr = as_finite_array(wind, "wind")
    if arr.shape == (3,):
        still = np.zeros(3)
        return "linear", lambda k: (arr, still), (arr[None], still[None])
    grid_shapes = [(n, 3)] + ([batch[:1] + (n, 3)] if batch else [])
    if arr.shape not in grid_shapes:
        raise ValueError(f"wind must be None, a constant (3,), an array on the flight's grid "
                         f"{' or '.join(map(str, grid_shapes))} (N, E, D in ft/s) or a callable, "
                         f"got shape {arr.shape}")
    grid = np.ascontiguousarray(np.moveaxis(arr, -2, 0))     # (N+1, ..., 3)
    slope = np.diff(grid, axis=0)
    return "linear", lambda k: (grid[k], slope[k]), (grid, slope)


def integrate(heli, controller, t, x0, wind=None, substeps: int = 1, observer=None, *,
              compiled: bool | None = None):
    """Fly ``controller`` on ``heli`` over the grid ``t`` (the core of :func:`fly`).

    Vectorized over a batch: ``x0`` of shape (S, 17) flies S aircraft at once (with a
    scaled :class:`r50lib.nonlinear.R50` of batch (S,), S different aircraft), each
    sample one integration of the whole batch. A row whose state is non-finite or exceeds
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
        ``observer(k, states, inputs)`` for consecutive blocks of samples, in order:
        ``states`` (m, ..., 17) the samples ``x_k .. x_k+m-1`` and ``inputs`` (m, ..., 4)
        theirs, but for the last block, which ends with ``x_N`` and has one input fewer
        (``u_N`` does not exist); a single flight that stops (a divergence) shows the
        state it stopped at as the last block, sample N. When given, no history is kept
        (for long batches), and the final state is returned. A batch flown compiled
        shows it blocks of :data:`OBSERVER_BLOCK` samples; a single flight flown in one
        compiled call, its samples after the flight; the samples flown one by one, one
        at a time.
    compiled : bool, optional
        As for :func:`r50lib.sampled.rk4_step`: the truth model's steps in the compiled
        kernels (default when they run here; a whole sample per call unless the wind is
        a callable) or on the NumPy reference path (False). Compiled, a flight of a
        controller whose law is compiled (the paper's law, the tracker:
        :meth:`r50lib.controller.Controller._fly_compiled`; a batch, the tracker's) on
        an :class:`R50`, calm or in a constant or recorded wind, is one compiled call
        for the whole flight (a batch with an observer: one per block of
        :data:`OBSERVER_BLOCK` samples), equal to the samples flown one by one to
        rounding. The environment variable ``R50LIB_NO_NUMBA`` forces the reference
        path for the whole process.

    Returns
    -------
    states : (N + 1, ..., 17) numpy.ndarray
    inputs : (N, ..., 4) numpy.ndarray
        Without ``observer``. Time is the first axis.
    """
    t = as_finite_array(t, "t", ndim=1)
    x = as_finite_array(x0, "x0")
    if x.ndim not in (1, 2) or x.shape[-1] != NSTATES:
        raise ValueError(f"x0 must have shape (17,) or (S, 17), got {x.shape}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    truth = _truth(heli, wind is not None)
    batch = x.shape[:-1]
    schedule = _wind_schedule(wind, t, batch)
    compiled = runs_compiled(truth, compiled)
    steps = t.size - 1
    h = float(t[1] - t[0]) / substeps
    keep = observer is None
    if keep:
        states = np.full((steps + 1,) + x.shape, np.nan)
        inputs = np.full((steps,) + batch + (NINPUTS,), np.nan)
        states[0] = x
    kind, over, rows = schedule if schedule is not None else ("linear", None, (_CALM, _CALM))
    if kind == "linear" and compiled:
        flown = _fly_compiled(truth, controller, t, x, h, substeps, rows, observer)
        if flown is not None:
            return flown
    with np.errstate(over="ignore", invalid="ignore"), threadpool_limits(limits=1, user_api="blas"):
        for k in range(steps):
            u = np.asarray(controller(float(t[k]), x), float)
            if keep:
                inputs[k] = u
            else:
                observer(k, x[None], u[None])
            if kind == "linear":
                x = rk4_sample(truth, x, u, h, substeps, None if over is None else over(k),
                               compiled=compiled)
            else:
                for j in range(substeps):
                    x = rk4_step(truth, x, u, h, over(k, j, substeps), compiled=compiled)
            if not batch:
                if not np.abs(x).max() <= DIVERGENCE_THRESHOLD:
                    break
            elif not (x.max() <= DIVERGENCE_THRESHOLD and -x.min() <= DIVERGENCE_THRESHOLD):
                gone = ~(np.abs(x) <= DIVERGENCE_THRESHOLD).all(axis=-1)   # a row, or NaN
                x = np.where(gone[..., None], np.nan, x)
            if keep:
                states[k + 1] = x
    if keep:
        return states, inputs
    observer(steps, x[None], np.empty((0,) + batch + (NINPUTS,)))
    return x

_CALM = np.zeros((0, 3))


def _block_wind(wind: np.ndarray, k: int, m: int) -> np.ndarray:
    """The wind (start or slope) of samples ``k .. k + m - 1`` of a batch as the kernels
    take it, (T, R, 3) (:func:`r50lib._truth_kernel.fly_tracker_rows`), from one of
    :func:`_wind_schedule`'s rows: (0, 3) calm, (1, 3) constant, a record (N + 1 or N,
    3) or one per row (N + 1 or N, S, 3)."""
    if wind.shape[0] > 1:
        wind = wind[k:k + m]
    return np.ascontiguousarray(wind if wind.ndim == 3 else wind[:, None], dtype=float)


def _fly_compiled(truth: R50, controller, t, x0, h, substeps, wind, observer):
    """:func:`integrate` in compiled calls, when the controller's law is compiled
    (``controller._fly_compiled``, :meth:`r50lib.controller.Controller._fly_compiled`):
    a single flight in one call, a batch in one (no observer) or one per block of
    :data:`OBSERVER_BLOCK` samples. Returns what :func:`integrate` returns, or None
    (nothing done) for a controller without a compiled law for these samples."""
    fly_compiled = getattr(controller, "_fly_compiled", None)
    batch = x0.shape[:-1]
    if fly_compiled is None or len(batch) > 1 or truth.batch_shape not in ((), batch):
        return None
    steps = t.size - 1
    kernel, model = _step_kernel(truth), truth._sparse
    x0 = np.ascontiguousarray(x0, dtype=float)
    if not batch or observer is None:
        states = np.full((steps + 1,) + x0.shape, np.nan)
        inputs = np.full((steps,) + batch + (NINPUTS,), np.nan)
        winds = ([np.ascontiguousarray(w, dtype=float) for w in wind] if not batch
                 else [_block_wind(w, 0, steps) for w in wind])
        flown = fly_compiled(kernel, model, t, x0, h, substeps, *winds, DIVERGENCE_THRESHOLD,
                             states, inputs)
        if flown is None:
            return None
        if observer is None:
            return states, inputs
        done, x = flown
        if done == steps and np.array_equal(states[-1], x):
            observer(0, states, inputs)
        else:                               # stopped after sample done - 1
            observer(0, states[:done], inputs[:done])
            observer(steps, x[None], inputs[:0])
        return x
    x = x0
    for k in range(0, steps, OBSERVER_BLOCK):
        m = min(OBSERVER_BLOCK, steps - k)
        states = np.full((m + 1,) + x.shape, np.nan)
        inputs = np.full((m,) + batch + (NINPUTS,), np.nan)
        flown = fly_compiled(kernel, model, t[k:k + m + 1], x, h, substeps,
                             *(_block_wind(w, k, m) for w in wind), DIVERGENCE_THRESHOLD,
                             states, inputs)
        if flown is None:
            if k:
                raise RuntimeError("the controller's compiled flight declined a block of "
                                   "samples that follows on from the one before")
            return None
        x = flown[1]
        observer(k, states if k + m == steps else states[:m], inputs)
    return x


# ---------------------------------------------------------------------------------
# Results.
# ---------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True, repr=False)
class Flight(metrics.Run):
    """One flight on the truth model, a :class:`r50lib.metrics.Run`.

    Its views of the flight and its verdicts are the run record's, with two of the truth
    model's own: the inertial position is a state (N, E, D) and :meth:`mse` measures in
    the inertial frame by default. ``spectral_radius`` is NaN: a flight on the nonlinear
    model is no fixed linear loop. Sample k is at ``t[k]``; ``u[k]`` is held from
    ``t[k]`` to ``t[k+1]``. After a divergence the states and inputs are NaN.

    Attributes
    ----------
    states : (N + 1, 17) numpy.ndarray
        :data:`r50lib.nonlinear.NL_STATE_NAMES`.
    heading_reference : (N + 1,) numpy.ndarray
        The controller's heading reference, rad.
    label : str
        The controller's label.
    lower, upper : (4,) numpy.ndarray
        The controller's input bounds, rad.
    design : TrackingDesign or None
        For the paper's law: its design (the cost of eq. 44 and its error states).
    bounds : str or None
        ``"saturate"`` for the saturated paper law, None otherwise (the tracker clips
        to ``lower``, ``upper`` always).
    substeps : int
        The RK4 steps of the truth model per sample (:func:`fly`).
    """

    default_frame: ClassVar[str] = "inertial"

    states: np.ndarray
    heading_reference: np.ndarray
    label: str
    design: TrackingDesign | None = None
    bounds: str | None = None
    substeps: int = 1

    def _identity(self) -> list[str]:
        """The controller's label (which says its bounds), and the RK4 steps per sample
        when there are several."""
        return [repr(self.label), *([f"{self.substeps} substeps"] if self.substeps > 1 else [])]

    @property
    def x(self) -> np.ndarray:
        """The 14 states of :data:`r50lib.model.STATE_NAMES`, (N + 1, 14)."""
        return self.states[:, :14]

    @cached_property
    def position(self) -> np.ndarray:
        """The body-integrated position (eqs. 38-39), z down, ft: ``u, v, w`` integrated by
        the trapezoidal rule from the first N, E, D (what the paper's law tracks)."""
        v = self.states[:, list(VELOCITY_INDEX)]
        steps = 0.5 * self.dt * (v[1:] + v[:-1])
        start = self.states[0, POSITION_INDEX]
        return np.vstack([start, start + np.cumsum(steps, axis=0)])

    @property
    def inertial_position(self) -> np.ndarray:
        """Where the helicopter is: N, E, A (= -D) in ft from the N, E, D states."""
        return self.states[:, POSITION_INDEX] * UP

    @property
    def inertial_error(self) -> np.ndarray:
        """``inertial_position - reference.position`` (N, E, A), ft."""
        return self.inertial_position - self.reference.position

    @property
    def heading_error(self) -> np.ndarray:
        """``psi - heading_reference`` wrapped to [-pi, pi), rad."""
        return wrap_angle(self.states[:, STATE_INDEX["psi"]] - self.heading_reference)

    @property
    def stable(self) -> bool:
        """Not diverged, and (paper's law) a stable continuous design: on the truth model
        there is no sampled linear loop whose spectral radius would count."""
        return bool(not self.diverged and (self.design is None or self.design.is_stable))

    def _integrated_states(self) -> np.ndarray:
        """The 17 states of the truth model."""
        return self.states

    def _signals(self) -> list[tuple[tuple[str, ...], np.ndarray]]:
        """Columns of :meth:`to_frame`: the 17 states, the inputs (NaN in the last row), the
        inertial N, E, A as ``<name>_inertial``, the local velocity, the reference and its
        heading ``psi_ref``."""
        return [(NL_STATE_NAMES, self.states), self._held_inputs(),
                (("N_inertial", "E_inertial", "A_inertial"), self.inertial_position),
                (("V_N", "V_E", "V_A"), self.local_velocity), self._reference_signals(),
                (("psi_ref",), self.heading_reference[:, None])]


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
    """Check that ``controller`` implements the interface of :mod:`r50lib.controller` and is planned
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
        raise ValueError(f"controller must implement the interface of r50lib.controller "
                         f"(callable, with dt, t0, steps, heading, lower, upper, label, reset); "
                         f"lacks {missing}")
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
        Default :func:`r50lib.controller.hover_start` (hovering at the reference's start, heading 0).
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
    x0 = hover_start(ref) if x0 is None else as_finite_array(x0, "x0", shape=(NSTATES,))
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
