"""Preview tracking on the quasi-nonlinear model: the bounded problem re-solved at every sample.

A receding-horizon (model-predictive) tracker of the interface of
:mod:`r50lib.controller`, flown on the truth model by :func:`r50lib.flight.fly` and
judged in the inertial frame. Where the flight-worthy tracker (:mod:`r50lib.tracker`)
plans the whole flight once, without the limits, and clips its regulator, this one
plans the next ``horizon`` seconds from the measured state at every sample, with the
limits of eqs. (45)-(48) in the plan: it is the paper's bounded problem (eqs. 44-48,
:mod:`r50lib.bounded`) on the truth model linearized along the reference, solved in
closed loop. That is what the paper's sharp-cornered references need: with 5 deg of
cyclic the helicopter cannot turn a 90 deg corner at 10 ft/s, and only a controller
that sees the corner coming and knows its limits can start the turn early enough and
stay near the path.

**The design model.** The target is the straight-flight trim ``(x_bar_j, u_bar_j)``
at each reference velocity, with the heading held, at the reference position
(:func:`r50lib.sampled.trim_targets`). The nominal truth model is linearized along it
and sampled at ``dt`` (ZOH, :func:`r50lib.sampled.linearize_along`),
``dz_j+1 = Phi_j dz_j + Gamma_j du_j + w_j`` with ``dz = x - x_bar``, ``du = u - u_bar``
and ``w_j = F(x_bar_j, u_bar_j) - x_bar_j+1`` (F: one RK4 step). Once per reference,
at construction. On a sharp-cornered reference the velocity jumps at each corner, and
so does the target; each trim is still well defined (a point of straight flight at the
velocity before or after the corner), and the jump is the offset ``w_j`` of that one
stage, which the window sees coming. (Linearizing about a smoothed path would need a
path the helicopter can fly, which is what the sharp reference is not; linearizing
about the previous plan would make the model change from sample to sample.) The
reference is extended by one sample at its last velocity, so that the last sample has
a window too.

**The window.** At sample k, from the measured ``x_k``:

.. math::

    \\min_{du} \\; \\sum_{j=k}^{l-1} \\tfrac12 \\left(dz_{j+1}^T Q\\, dz_{j+1}
        + du_j^T R\\, du_j\\right) + \\tfrac12 dz_l^T (P_l - Q)\\, dz_l + s_l^T dz_l

    \\text{s.t.} \\quad dz_{j+1} = \\Phi_j dz_j + \\Gamma_j du_j + w_j, \\quad
    dz_k = x_k - \\bar x_k, \\quad lower - \\bar u_j \\le du_j \\le upper - \\bar u_j

with ``l = min(k + H, steps)``, ``H = round(horizon / dt)`` stages, the position error
inertial (N, E, D states) and the heading error wrapped to +/-180 deg. The first input
``u_k = u_bar_k + du_k`` is applied (clipped to the limits against rounding). The
problem is a :class:`r50lib.qp.BoxLQ` window cut from one checked problem over the
whole reference (per-stage matrices, offsets and bounds; :class:`r50lib.qp.
RecedingHorizon`, with the terminal costs below, checked once), solved by the structured
interior point of :mod:`r50lib.qp`.

**The terminal cost** ``(P_l, s_l)`` is the optimal cost-to-go of the *unconstrained*
problem from stage l to the end of the reference: the time-varying Riccati recursion
and its costate recursion, backward from the discrete ARE at the end
(:func:`r50lib.lq.preview_lq`, computed once). On a straight leg a few seconds
from the next corner it is the discrete LQR cost-to-go of the linearization at the
window's end (the closure of :func:`r50lib.bounded.mpc`, since the recursion has
converged to it); near a corner it also knows the corner beyond the window, as far as
the limits allow an unconstrained plan to. With a window that reaches the end, it is
the ARE of the final hover, so a horizon covering the whole reference gives the
unconstrained time-varying LQ plan of :func:`r50lib.lq.preview_lq` when the limits
are wide (the tests check it).

**Weights, Bryson's rule** (:func:`r50lib.lq.bryson_weights`, its 17 state
entries; each weight one over the square of the largest acceptable deviation): 1 ft of
horizontal and 0.2 ft of vertical position error, the largest error the flight-worthy
tracker is designed for (its regulator, :data:`r50lib.lq.REGULATOR_MAXIMA`:
the sharp corners make errors of feet unavoidable, and with the plan's RMS maxima of
0.25 ft a 3 s window loses the sharp rectangle at its start, ``benchmarks/bench_mpc.py``),
1 ft/s (0.5 ft/s vertically) of velocity, 0.5 rad/s of body rate, 5 deg of roll and
pitch, 2 deg of heading (:data:`r50lib.lq.MAX_STATE`; flapping, stabilizer bar and
yaw-rate feedback unweighted) and the input limits of eqs. (45)-(48). The heading is
held through its weight, not as a constraint: where both cyclic inputs are on their
limits the rotor tilts along the diagonal of their square box, and the plan turns the
nose a few degrees to point more of that tilt where it must accelerate.

**Warm starts and failures.** The first window is solved at construction, from the
start the controller assumes (``x0``, by default hovering at the reference's first
point with the heading held), as an onboard computer would before take-off; the
flight's first window is warm-started from that plan, and every later one from the
previous window's solution moved on by a stage (:func:`r50lib.qp.shift`), with at
most :data:`WARM_ITERATIONS` Newton systems; if that does not reach the tolerance, the
window is solved again from the cold start, with at most ``max_iter``. A window that
still does not converge is counted (:attr:`MPCTracker.failures`) and warned about
(:class:`r50lib.qp.ConvergenceWarning`, which Python shows once per calling line), and
its first input -- an interior-point iterate, inside the limits -- is applied: the
input is always inside the limits.

**Batch input** (S, 17): the rows are solved one after the other, each with its own warm
start (S times the work of one flight); a row that is not finite (a flight that has
diverged, :func:`r50lib.flight.integrate`) gets a NaN input and no window.

**Timing.** Each row's solve (cutting the window, the shift, the solves) is timed with
``time.perf_counter``, single-threaded BLAS (``threadpoolctl``): :attr:`MPCTracker.
solve_times` since the last ``reset()``.

**Export.** ``export`` writes the configuration (the reference, ``dt``, the horizon,
the held heading, Q, R, the limits, the tolerance, the model's condition and
parameters), not the stage matrices: :func:`r50lib.controller.load` rebuilds the
controller from it on ``R50(condition)``, which must have the same parameters, by the
same computation, so its outputs are identical.
"""

from __future__ import annotations

import contextlib
import functools
import time
import warnings

import numpy as np
from threadpoolctl import ThreadpoolController

from . import qp
from ._validation import InputTypeError, as_finite_array, as_finite_float, as_instance, as_weight
from .bounded import checked_box
from .controller import Controller, hover_start
from .digits import number
from .frames import wrap_angle
from .lq import MAX_STATE, REGULATOR_MAXIMA, bryson_weights, preview_lq
from .model import NINPUTS, STATE_INDEX
from .nonlinear import NSTATES, R50
from .sampled import linearize_along, trim_targets
from .trajectories import Reference

__all__ = ["MPC_MAXIMA", "WARM_ITERATIONS", "MPCTracker", "mpc_tracker"]

#: Bryson maxima of :func:`mpc_tracker` (keywords of :func:`r50lib.lq.bryson_weights`;
#: module docstring): the regulator's position errors, :data:`r50lib.lq.MAX_STATE`.
MPC_MAXIMA = {"max_position_error": REGULATOR_MAXIMA["max_position_error"],
              "max_state": MAX_STATE, "max_input": None}
#: Newton systems allowed to a warm-started window before it is solved from the cold start
#: (on the sharp paper trajectories both need at most 14; a warm start that takes more
#: than 20 has gone astray).
WARM_ITERATIONS = 20

_WEIGHT_KEYS = ("Q", "R", *MPC_MAXIMA)


@functools.cache
def _blas() -> ThreadpoolController:
    """The BLAS libraries, found once: ``threadpool_limits`` looks them up again at every
    call (milliseconds, as long as a window's solve, once scipy is loaded)."""
    return ThreadpoolController()


@functools.cache
def _blas_libraries() -> tuple:
    """The BLAS libraries of :func:`_blas`, selected once."""
    return tuple(_blas().select(user_api="blas").lib_controllers)


@contextlib.contextmanager
def _single_threaded():
    """Single-threaded BLAS inside, the caller's setting restored after: ``limit(limits=1,
    user_api="blas")`` of :func:`_blas` by its libraries' own calls, without the look-ups
    of every library's state that ``limit`` makes on entry and exit (a sample's work)."""
    libs = _blas_libraries()
    before = [lib.num_threads for lib in libs]
    try:
        for lib, threads in zip(libs, before, strict=True):
            if threads != 1:
                lib.set_num_threads(1)
        yield
    finally:
        for lib, threads in zip(libs, before, strict=True):
            if threads != 1:
                lib.set_num_threads(threads)


class MPCTracker(Controller):
    """The receding-horizon tracker (module docstring); see :func:`mpc_tracker`.

    Built from checked arguments (limits in rad); everything is derived from them, once.

    Attributes
    ----------
    heli : R50
        The design model.
    reference : Reference
        As given (the configuration); resampled to ``dt`` for the plan.
    horizon : float
        s; the window has ``horizon_steps = round(horizon / dt)`` stages.
    hold : float
        The heading held, rad.
    Q : (17, 17) numpy.ndarray
    R : (4, 4) numpy.ndarray
    tol : float
        KKT tolerance of every window (:func:`r50lib.qp.solve`).
    max_iter : int
        Newton systems allowed to a cold-started window.
    x0 : (17,) numpy.ndarray
        The start the first window was solved from before the flight.
    failures : int
        Windows that did not converge since ``reset()`` (module docstring).
    target_x : (steps + 1, 17) numpy.ndarray
        The trim target at each sample (and the extension).
    target_u : (steps + 1, 4) numpy.ndarray
    problem : r50lib.qp.BoxLQ
        The bounded problem over the whole reference (``steps`` stages), the windows'
        source.
    terminal_P, terminal_s : numpy.ndarray
        ``(steps + 1, 17, 17)`` and ``(steps + 1, 17)``: the unconstrained cost-to-go at
        each stage (module docstring).
    """

    kind = "mpc_tracker"
    keys = ("horizon", "hold", "x0", "Q", "R", "tol", "max_iter", "reference", "model", "law")

    def __init__(self, heli: R50, reference: Reference, dt, horizon, hold, Q, R, lower, upper,
                 tol, max_iter, label, x0=None):
        ref = reference.resample(dt)
        steps = ref.t.size
        super().__init__(dt, ref.t[0], np.full(steps, float(hold)), lower, upper, label,
                         ref.position)
        self.heli, self.reference = heli, reference
        self.horizon, self.hold = float(horizon), float(hold)
        self.horizon_steps = int(round(self.horizon / self.dt))
        self.Q, self.R = np.asarray(Q, float), np.asarray(R, float)
        self.tol, self.max_iter = float(tol), int(max_iter)
        # The reference and one more sample at its last velocity (the last window's stage).
        ext = Reference(t=np.append(ref.t, ref.t[-1] + self.dt),
                        position=np.vstack([ref.position, ref.position[-1] + self.dt * ref.velocity[-1]]),
                        velocity=np.vstack([ref.velocity, ref.velocity[-1]]))
        limits_deg = np.rad2deg(np.stack([self.lower, self.upper]))   # the trims' check only
        self.target_x, self.target_u = trim_targets(heli, ext, np.full(steps + 1, self.hold),
                                                    limits_deg)
        self.x0 = hover_start(ref, self.hold) if x0 is None else np.asarray(x0, float)
        with _blas().limit(limits=1, user_api="blas"):
            Phi, Gamma, w = linearize_along(heli, self.target_x, self.target_u, self.dt)
            lq = preview_lq(Phi, Gamma, w, self.Q, self.R)
            self.terminal_P, self.terminal_s = lq.P, lq.s
            u_bar = self.target_u[:steps]
            self.problem = qp.BoxLQ(Phi=Phi[:steps], Gamma=Gamma[:steps], z0=np.zeros(NSTATES),
                                     Hz=self.Q, hz=np.zeros((steps, NSTATES)), Hu=self.R,
                                     lower=self.lower - u_bar, upper=self.upper - u_bar, offset=w)
            self._windows = qp.RecedingHorizon(self.problem, self.horizon_steps,
                                               (lq.P - self.Q, lq.s))
            self._first = qp.solve(self.window(0, self.x0), self.tol, self.max_iter, warn=False)
        self._warm: list = []
        self._times: list[float] = []
        self._iterations: list[int] = []
        self.failures = 0

    def _details(self) -> list[str]:
        """The horizon, the heading held (degrees) and the windows that failed so far."""
        failed = [f"{self.failures} failed windows"] if self.failures else []
        return [f"horizon {number(self.horizon)} s ({self.horizon_steps} steps)",
                f"heading hold {number(np.rad2deg(self.hold))} deg", *failed]

    def reset(self) -> None:
        super().reset()
        self._warm = []
        self._times, self._iterations = [], []
        self.failures = 0

    @property
    def solve_times(self) -> np.ndarray:
        """Wall time (s) of every window solved since ``reset()``, in order (row by row)."""
        return np.asarray(self._times, float)

    @property
    def iterations(self) -> np.ndarray:
        """Newton systems of every window since ``reset()`` (warm attempt plus cold)."""
        return np.asarray(self._iterations, int)

    def plan(self, k: int, x) -> tuple[np.ndarray, np.ndarray]:
        """The window of sample ``k`` from the state ``x`` (17,), solved from the cold start:
        what the controller plans there (without a warm start; no counter changes).

        Returns
        -------
        states : (l - k + 1, 17) numpy.ndarray
            The planned states at samples k..l (``l = min(k + horizon_steps, steps)``), on the
            linearization.
        inputs : (l - k, 4) numpy.ndarray
            The planned inputs, rad, inside the limits.
        """
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < self.steps:
            raise ValueError(f"k must be a sample index in [0, {self.steps}), got {k!r}")
        with _blas().limit(limits=1, user_api="blas"):
            sol = qp.solve(self.window(int(k), as_finite_array(x, "x", shape=(NSTATES,))), self.tol,
                            self.max_iter, warn=False)
        last = k + sol.u.shape[0]
        return self.target_x[k:last + 1] + sol.z, self.target_u[k:last] + sol.u

    def window(self, k: int, x) -> qp.BoxLQ:
        """The bounded problem of sample ``k`` from the state ``x`` (17,), unchecked: a
        :class:`r50lib.qp.BoxLQ` in deviations ``dz = x - x_bar``, ``du = u - u_bar``
        (module docstring)."""
        z0 = x - self.target_x[k]
        z0[STATE_INDEX["psi"]] = wrap_angle(z0[STATE_INDEX["psi"]])
        return self._windows.window(k, z0)

    def _solve(self, t: float, k: int, x, previous):
        start = time.perf_counter()
        problem = self.window(k, x)
        warm = self._first if k == 0 else None if previous is None else qp.shift(previous, problem)
        sol = qp.solve(problem, self.tol, self.max_iter if warm is None else
                        min(WARM_ITERATIONS, self.max_iter), warm=warm, warn=False)
        iterations = sol.iterations
        if not sol.converged and warm is not None:
            sol = qp.solve(problem, self.tol, self.max_iter, warn=False)
            iterations += sol.iterations
        self._times.append(time.perf_counter() - start)
        self._iterations.append(iterations)
        if not sol.converged:
            self.failures += 1
            warnings.warn(f"mpc_tracker: the window at t = {t:.6g} s did not converge ({iterations} "
                          f"iterations, KKT residual {sol.residual:.2e} > tol = {self.tol:.1e}); its "
                          f"first input, inside the limits, is applied", qp.ConvergenceWarning,
                          stacklevel=3)
        return sol

    def __call__(self, t, x):
        k = self._sample(t)
        x = np.asarray(x, float)
        rows = x.reshape(-1, NSTATES)
        if k == 0:
            self._warm = [None] * rows.shape[0]
        elif len(self._warm) != rows.shape[0]:
            raise ValueError(f"x: {rows.shape[0]} rows, but this flight has {len(self._warm)}; "
                             f"call reset() to start another")
        du = np.full((rows.shape[0], NINPUTS), np.nan)
        with _single_threaded():
            for i, row in enumerate(rows):
                if np.isfinite(row).all():    # a diverged row (NaN, r50lib.flight.integrate) has none
                    self._warm[i] = sol = self._solve(float(t), k, row, self._warm[i])
                    du[i] = sol.u[0]
        u = np.minimum(np.maximum(self.target_u[k] + du, self.lower), self.upper)
        return u.reshape(x.shape[:-1] + (NINPUTS,))

    def _to_dict(self) -> dict:
        ref = self.reference
        return {**self._common(), "horizon": self.horizon, "hold": self.hold, "x0": self.x0.tolist(),
                "Q": self.Q.tolist(), "R": self.R.tolist(), "tol": self.tol,
                "max_iter": self.max_iter,
                "reference": {"t": ref.t.tolist(), "position": ref.position.tolist(),
                              "velocity": ref.velocity.tolist(),
                              "acceleration": ref.acceleration.tolist()},
                "model": {"class": "r50lib.nonlinear.R50", "condition": self.heli.condition,
                          "parameters": self.heli.parameters["value"].to_dict()},
                "law": "u_k = clip(u_bar_k + du_0), du_0 the first input of the window of "
                       "r50lib.mpc_tracker's module docstring, rebuilt from this configuration "
                       "(the reference, dt, horizon, hold, Q, R, lower, upper, tol, max_iter, "
                       "model)"}

    @classmethod
    def _from_dict(cls, d) -> MPCTracker:
        c = cls._checked_common(d)
        as_instance(d["law"], "law", str, "a string")
        model = cls._mapping(d, "model", ("class", "condition", "parameters"))
        cls._expect(model, "class", "r50lib.nonlinear.R50")
        try:
            heli = R50(model["condition"])
        except ValueError as exc:
            raise ValueError(f"model: {exc}") from None
        nominal = heli.parameters["value"].to_dict()
        given = model["parameters"] if isinstance(model["parameters"], dict) else {}
        differ = sorted(k for k in set(nominal) | set(given) if nominal.get(k) != given.get(k))
        if differ:
            raise ValueError(f"model: the controller was designed on an R50 whose parameters differ "
                             f"from R50({model['condition']!r}) in {differ}; load rebuilds it on the "
                             f"nominal model only")
        r = cls._mapping(d, "reference", ("t", "position", "velocity", "acceleration"))
        try:
            reference = Reference(t=r["t"], position=r["position"], velocity=r["velocity"],
                                  acceleration=r["acceleration"])
            ref = reference.resample(c["dt"])
        except ValueError as exc:
            raise ValueError(f"reference: {exc}") from None
        if ref.t.size != c["steps"] or ref.t[0] != c["t0"]:
            raise ValueError(f"steps and t0 must be those of the reference at dt = {c['dt']:g} s "
                             f"({ref.t.size} samples from t0 = {ref.t[0]:g} s), got "
                             f"{c['steps']} from {c['t0']:g} s")
        horizon = cls._number(d["horizon"], "horizon", positive=True)
        if round(horizon / c["dt"]) < 1 or horizon > reference.duration * (1 + 1e-9):
            raise ValueError(f"horizon must be in [{c['dt']:g}, {reference.duration:g}] s (a step "
                             f"to the reference's duration), got {horizon:g}")
        hold = cls._number(d["hold"], "hold")
        if np.any(c["heading"] != hold):
            raise ValueError(f"heading must be the held heading hold = {hold:g} rad at every sample")
        if np.any(c["lower"] > 0) or np.any(c["upper"] < 0):
            raise ValueError(f"lower and upper must contain zero input (lower <= 0 <= upper), got "
                             f"lower = {c['lower'].tolist()}, upper = {c['upper'].tolist()}")
        tol = checked_box(None, cls._number(d["tol"], "tol"))[2]
        max_iter = as_instance(d["max_iter"], "max_iter", int, "an integer >= 0")
        if max_iter < 0:
            raise ValueError(f"max_iter must be an integer >= 0, got {max_iter}")
        as_weight(d["Q"], NSTATES, "Q", definite=False)
        as_weight(d["R"], NINPUTS, "R", definite=True)
        return cls(heli, reference, c["dt"], horizon, hold, d["Q"], d["R"], c["lower"], c["upper"],
                   tol, max_iter, c["label"], as_finite_array(d["x0"], "x0", shape=(NSTATES,)))


def _weights(given: dict) -> tuple[np.ndarray, np.ndarray]:
    """Q (17 x 17) and R (4 x 4) from the keywords of :func:`mpc_tracker`."""
    unknown = sorted(set(given) - set(_WEIGHT_KEYS))
    if unknown:
        raise InputTypeError(f"mpc_tracker got unexpected keyword arguments {unknown}; the weights "
                             f"are {list(_WEIGHT_KEYS)}")
    maxima = {k: v for k, v in given.items() if k in MPC_MAXIMA}
    Q, R = bryson_weights(**{**MPC_MAXIMA, **maxima})
    Q = Q[:NSTATES, :NSTATES]
    if "Q" in given:
        Q = as_weight(given["Q"], NSTATES, "Q", definite=False)
    if "R" in given:
        R = as_weight(given["R"], NINPUTS, "R", definite=True)
    return Q, R


def mpc_tracker(heli: R50, reference: Reference, dt=0.05, horizon=3.0, *, hold=0.0, x0=None,
                limits=None, tol=1e-6, max_iter=100, label: str | None = None,
                **weights) -> MPCTracker:
    """The receding-horizon tracker for a reference (module docstring).

    Parameters
    ----------
    heli : R50
        The nominal truth model (unscaled): the windows are its linearization along the
        reference's trims.
    reference : Reference
        Resampled to ``dt``; a sharp-cornered one (:func:`r50lib.trajectories.
        paper_trajectory`) is what this controller is for. A trim must exist at every
        reference velocity, within the limits.
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``. Default 0.05 (20 Hz).
    horizon : float
        Preview window in s, at least one step and at most the reference's duration
        (``dt <= horizon <= reference.duration``). Default 3 s.
    hold : float
        The heading held, rad (default 0, the heading of :func:`r50lib.controller.
        hover_start`).
    x0 : (17,) array_like, optional
        The start the first window is solved from before the flight (module docstring);
        default :func:`r50lib.controller.hover_start` at ``hold`` (also the default start
        of :func:`r50lib.flight.fly` when ``hold`` is 0).
    limits : optional
        Input limits in degrees (:func:`r50lib.limits.to_bounds`), containing zero; the
        plan keeps its inputs within them. Default eqs. (45)-(48).
    tol : float
        KKT tolerance of every window, in ``[1e-12, 1e-2]`` (:func:`r50lib.qp.solve`).
    max_iter : int
        Newton systems allowed to a cold-started window, >= 0 (module docstring: a window
        that does not converge is counted and warned about).
    label : str, optional
    **weights
        ``max_position_error``, ``max_state``, ``max_input``: Bryson maxima replacing those
        of :data:`MPC_MAXIMA` (:func:`r50lib.lq.bryson_weights`); ``Q`` (17 x 17,
        symmetric positive semi-definite, or its diagonal) and ``R`` (4 x 4, symmetric
        positive definite, or its diagonal): weights given directly, replacing Bryson's.

    Returns
    -------
    MPCTracker

    Raises
    ------
    ValueError
        Before any work, for a bad argument (naming it); for a reference velocity
        without trim.
    TypeError
        For a ``heli`` or ``reference`` of the wrong type, an unknown keyword.

    Examples
    --------
    >>> from r50lib import flight, trajectories
    >>> ref = trajectories.from_waypoints([(20.0, 0.0, 0.0)], 5.0, 0.05, hold=2.0)
    >>> ctl = mpc_tracker(R50(), ref, horizon=2.0)
    >>> fl = flight.fly(R50(), ctl, ref, 0.05, substeps=5)
    >>> bool(ctl.failures == 0 and fl.stable and (fl.u >= ctl.lower).all()
    ...      and (fl.u <= ctl.upper).all())
    True
    """
    as_instance(heli, "heli", R50, "an r50lib.nonlinear.R50")
    if heli.batch_shape:
        raise ValueError("heli must be an unscaled r50lib.nonlinear.R50 (the nominal model)")
    as_instance(reference, "reference", Reference, "a Reference (r50lib.trajectories)")
    dt = as_finite_float(dt, "dt", positive=True)
    if dt > reference.duration:
        raise ValueError(f"dt must be in (0, {reference.duration:g}] s (the reference duration), "
                         f"got {dt:g}")
    horizon = as_finite_float(horizon, "horizon", positive=True)
    if round(horizon / dt) < 1:
        raise ValueError(f"horizon must be at least one step (>= {dt:g} s at dt = {dt:g}), got "
                         f"{horizon:g} s")
    if horizon > reference.duration + 1e-9 * max(1.0, reference.duration):
        raise ValueError(f"horizon must be at most the reference's duration, "
                         f"{reference.duration:g} s, got {horizon:g} s")
    hold = as_finite_float(hold, "hold")
    x0 = None if x0 is None else as_finite_array(x0, "x0", shape=(NSTATES,))
    lower, upper, tol = checked_box(limits, tol)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ValueError(f"max_iter must be an integer >= 0, got {max_iter!r}")
    Q, R = _weights(weights)
    name = label or f"MPC tracker (horizon {horizon:g} s, dt {dt:g} s)"
    return MPCTracker(heli, reference, dt, horizon, hold, Q, R, lower, upper, tol, max_iter, name,
                      x0)
