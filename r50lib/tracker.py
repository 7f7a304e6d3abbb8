"""The flight-worthy tracker: a preview plan along the reference and a gain-scheduled regulator.

One concept: the flight-worthy tracker (plan, schedule and regulator).

It flies the path on the truth model (:mod:`r50lib.nonlinear`; a controller of the
interface of :mod:`r50lib.controller`, flown by :func:`r50lib.flight.fly`), judged in
the inertial frame.

The flight-worthy tracker (:func:`tracker`) is a two-degree-of-freedom design:

1. *Preview plan.* The reference is known in advance (a predefined path), so the
   tracker plans the whole flight offline. The target is the straight-flight trim
   ``(x_bar_k, u_bar_k)`` at each reference velocity and heading (:meth:`r50lib.
   nonlinear.R50.trim`), at the reference position. The nominal truth model is
   linearized along the target and sampled at ``dt`` (ZOH, :func:`r50lib.sampled.
   linearize_along`):
   ``dx_k+1 = Phi_k dx_k + Gamma_k du_k + w_k``, where ``w_k = F(x_bar_k, u_bar_k) -
   x_bar_k+1`` (F: one RK4 step of the truth model) is what the moving target asks
   beyond trim: the reference acceleration, the velocity turning in body axes. The
   finite-horizon discrete LQ tracker over the known future (:func:`r50lib.lq.preview_lq`:
   the time-varying Riccati recursion backward from the hover at the end, and its
   costate recursion for ``w``)
   gives ``du_k = -K_k dx_k + du_ff,k``: the feedforward starts every manoeuvre before
   the reference does (the tilt that an acceleration needs takes time to build, see
   :func:`r50lib.trajectories.from_waypoints`), which no causal law can. Rolled out on
   the linearization from the assumed start, this is the plan ``(x*_k, u*_k)``, a
   trajectory of the truth model to second order. Its inputs are not clipped: on a
   feasible reference they stay inside eqs. (45)-(48) but for moments (the start), and
   on an infeasible one a plan clipped in its own rollout is the saturated LQR of eq.
   (56) again, which can run away; the regulator clips.
2. *Regulator.* Online, ``u_k = clip(u*_k - K(sigma_k) [x_k - x*_k; xi_k])`` with
   ``xi`` the integral of the inertial position error ``(N, E, D) - (N*, E*, D*)``
   (forward Euler). The gain is scheduled over ``sigma``, the reference velocity in
   the heading frame (forward, right; the climb rate is left out), on a grid of trims
   spaced ``schedule_step``: at each grid point the discrete LQR (ZOH) of the
   linearization with the 17 states plus ``xi``, interpolated bilinearly between
   them. The position and integral errors are rotated into the heading frame, where
   the linearization at any heading is the one at zero heading. On the nominal model
   the regulator only removes the plan's linearization error (millimetres); it acts
   on what the plan did not know: wind, a different aircraft, a different start.
   *Anti-windup and error limiting*: the integral is frozen while an input is on its
   limit, and the regulator sees (and integrates) at most :data:`ERROR_LIMIT` of
   position error (the horizontal error keeps its direction). Without the limit a
   position error of a few feet drives the cyclic onto its limits, where the loop
   starts the same runaway as the saturated LQR of eq. (56); with it a large error is
   closed at a bounded approach speed, and a steady wind is still integrated out.

Why this and not the alternatives: a time-varying LQR along the reference gives the
same plan, but its gains (a 4 x 20 matrix per sample) are not a schedule another
program can load, and a causal gain schedule with trim (and acceleration) feedforward
lags each acceleration step: that is ``feedforward="trim"``, the baseline the
benchmark measures. The linearization along the plan is also what a receding-horizon
tracker needs (:func:`r50lib.sampled.linearize_along`).

**Weights, Bryson's rule** (:func:`r50lib.lq.bryson_weights`, shared with the
receding-horizon tracker, :mod:`r50lib.lq`): the plan takes the tracker's RMS targets
(:data:`r50lib.lq.PLAN_MAXIMA`), the regulator the targets' largest error and the
integral over 2 s, four times gentler (:data:`r50lib.lq.REGULATOR_MAXIMA`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from threadpoolctl import threadpool_limits

from . import _numba, metrics, riccati
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance
from .controller import Controller, hover_start
from .discretize import zoh, zoh_stack
from .frames import UP, wrap_angle
from .limits import to_bounds
from .lq import PLAN_MAXIMA, REGULATOR_MAXIMA, bryson_weights, preview_lq
from .model import NINPUTS, STATE_INDEX
from .nonlinear import NSTATES, POSITION_INDEX, R50
from .sampled import linearize_along, trim_targets
from .trajectories import Reference

__all__ = [
    "HEADINGS",
    "FEEDFORWARDS",
    "INTEGRAL_NAMES",
    "ERROR_LIMIT",
    "COURSE_MIN_SPEED",
    "Tracker",
    "tracker",
]

#: Heading references of :func:`tracker`: hold the initial heading, or follow the course.
HEADINGS = ("hold", "course")
#: Feedforwards of :func:`tracker`: the preview plan, or the trim only (the baseline).
FEEDFORWARDS = ("preview", "trim")
#: The integrals of the inertial position error that the regulator adds, ft s.
INTEGRAL_NAMES = ("xi_N", "xi_E", "xi_D")
#: Largest horizontal and vertical position error (ft) the regulator acts on: beyond it
#: the error is limited (module docstring).
ERROR_LIMIT = (1.0, 0.5)
#: Below this horizontal speed (ft/s) the course is undefined and held.
COURSE_MIN_SPEED = 0.5

_WEIGHT_KEYS = ("plan_Q", "plan_R", "regulator_Q", "regulator_R")
_NO_ROWS = np.zeros((0, 3))


def _load_kernel():
    from . import _truth_kernel
    return _truth_kernel


#: The batched law compiled with the truth model (:mod:`r50lib._truth_kernel`), imported at
#: the first batched sample that may run in it: ``import r50lib`` does not load numba.
_KERNELS = _numba.Kernels("r50lib's batched tracker law", "install numba for the compiled law",
                          _load_kernel)
#: A batch of tracker flights flown whole in the same module
#: (:func:`r50lib._truth_kernel.fly_tracker_rows`), probed (so compiled) at the first batch
#: flown there, not with the single flight's kernels.
_BATCH_KERNELS = _numba.Kernels("r50lib's batch of tracker flights",
                                "install numba for the compiled batch", _load_kernel,
                                probe="probe_batch")


def _heading_rotation(psi) -> np.ndarray:
    """``R(psi)`` (..., 3, 3): local (N, E, D) components to the heading frame (forward,
    right, down)."""
    c, sn = np.cos(psi), np.sin(psi)
    R = np.zeros(np.shape(psi) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, sn, -sn, c
    R[..., 2, 2] = 1.0
    return R


def _bilinear(grid_a, grid_b, values, a, b) -> np.ndarray:
    """``values`` (na, nb, ...) interpolated bilinearly at the points ``(a, b)`` (k,),
    held constant beyond the grid."""
    i = np.clip(np.searchsorted(grid_a, a, side="right") - 1, 0, grid_a.size - 2)
    j = np.clip(np.searchsorted(grid_b, b, side="right") - 1, 0, grid_b.size - 2)
    wa = np.clip((a - grid_a[i]) / (grid_a[i + 1] - grid_a[i]), 0.0, 1.0)
    wb = np.clip((b - grid_b[j]) / (grid_b[j + 1] - grid_b[j]), 0.0, 1.0)
    extra = (slice(None),) + (None,) * (values.ndim - 2)
    wa, wb = wa[extra], wb[extra]
    return ((1 - wa) * (1 - wb) * values[i, j] + wa * (1 - wb) * values[i + 1, j]
            + (1 - wa) * wb * values[i, j + 1] + wa * wb * values[i + 1, j + 1])


class Tracker(Controller):
    """The flight-worthy tracker (module docstring); see :func:`tracker`.

    Attributes
    ----------
    plan_x : (steps, 17) numpy.ndarray
        The planned states ``x*_k`` (the trim targets for ``feedforward="trim"``).
    plan_u : (steps, 4) numpy.ndarray
        The planned inputs ``u*_k``, rad.
    sigma : (steps, 2) numpy.ndarray
        The scheduling variable: reference velocity forward and right in the heading
        frame, ft/s.
    grid_forward, grid_right : numpy.ndarray
        The schedule's grid of ``sigma``, ft/s.
    gains : (n_forward, n_right, 4, 20) numpy.ndarray
        The discrete LQR gain at each grid point, on ``[x - x_trim (17, position in the
        heading frame); xi (3, heading frame)]``.
    trims_x, trims_u : numpy.ndarray
        The trim state (17) and input (4) at each grid point (heading 0).
    feedforward : {"preview", "trim"}
    heading_mode : {"hold", "course"}
    """

    kind = "tracker"
    keys = ("feedforward", "heading_mode", "integral_names", "law", "plan_x", "plan_u", "sigma",
            "grid_forward", "grid_right", "gains", "trims_x", "trims_u", "weights",
            "error_limit", "reference_position")

    def __init__(self, plan_x, plan_u, sigma, heading, grid_forward, grid_right, gains,
                 trims_x, trims_u, dt, t0, lower, upper, label, feedforward, heading_mode,
                 weights, error_limit, reference_position):
        plan_x = np.asarray(plan_x, float)
        super().__init__(dt, t0, heading, lower, upper, label, reference_position)
        self.error_limit = np.asarray(error_limit, float)
        self.plan_x = plan_x
        self.plan_u = np.asarray(plan_u, float)
        self.sigma = np.asarray(sigma, float)
        self.grid_forward = np.asarray(grid_forward, float)
        self.grid_right = np.asarray(grid_right, float)
        self.gains = np.asarray(gains, float)
        self.trims_x = np.asarray(trims_x, float)
        self.trims_u = np.asarray(trims_u, float)
        self.feedforward = feedforward
        self.heading_mode = heading_mode
        self.weights = {k: np.asarray(v, float) for k, v in weights.items()}
        # Per-sample gain on [x - x*_k (17, NED); xi (3, NED)]: the schedule at sigma_k,
        # with the position and integral columns rotated from the heading frame.
        K = _bilinear(self.grid_forward, self.grid_right, self.gains, self.sigma[:, 0],
                      self.sigma[:, 1])
        rot = _heading_rotation(self.heading)
        K[:, :, 14:17] = K[:, :, 14:17] @ rot
        K[:, :, 17:20] = K[:, :, 17:20] @ rot
        self.sample_gains = K
        self._gains_t = np.ascontiguousarray(np.swapaxes(K, -1, -2))
        self._limits = tuple(float(v) for v in self.error_limit)
        self._xi = None

    def _details(self) -> list[str]:
        """The heading mode, the feedforward and the size of the gain schedule."""
        return [f"heading {self.heading_mode}", f"{self.feedforward} feedforward",
                f"{self.grid_forward.size}x{self.grid_right.size} gain schedule"]

    def reset(self) -> None:
        super().reset()
        self._xi = None

    @property
    def integral(self) -> np.ndarray | None:
        """The integral ``xi`` (ft s, NED) after the last sample (None before the first)."""
        return None if self._xi is None else self._xi.copy()

    def _used_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Grid indices (i, j) of the schedule's points with weight in the bilinear
        interpolation at some sample."""
        n_f, n_r = self.grid_forward.size, self.grid_right.size
        weight = _bilinear(self.grid_forward, self.grid_right,
                           np.eye(n_f * n_r).reshape(n_f, n_r, n_f * n_r), self.sigma[:, 0],
                           self.sigma[:, 1])
        return np.unravel_index(np.flatnonzero(weight.max(axis=0) > 0.0), (n_f, n_r))

    @property
    def schedule_points(self) -> np.ndarray:
        """The grid points of the gain schedule this flight uses, ``(G, 2)`` (forward,
        right in ft/s): those with weight in the bilinear interpolation at some sample."""
        i, j = self._used_points()
        return np.column_stack([self.grid_forward[i], self.grid_right[j]])

    def sampled_models(self, heli: R50) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The regulator's sampled model and gain at each of :attr:`schedule_points`.

        The pieces of :meth:`sampled_loops` before they are closed: ``Phi``, ``Gamma``
        of ``[x; xi]_k+1 = Phi [x; xi]_k + Gamma du_k`` and the gain ``K`` of
        ``du_k = -K [x - x_trim; xi]_k`` (for the margins at the plant input,
        :func:`r50lib.margins.sampled_loop`).

        Parameters
        ----------
        heli : R50
            As for :meth:`sampled_loops`.

        Returns
        -------
        Phi : numpy.ndarray
            ``(G,) + heli.batch_shape + (20, 20)``.
        Gamma : numpy.ndarray
            ``(G,) + heli.batch_shape + (20, 4)``.
        K : numpy.ndarray
            ``(G,) + (1,) * len(heli.batch_shape) + (4, 20)``.

        Raises
        ------
        ValueError
            When ``heli`` (some row of it) has no straight-flight trim at a point.
        """
        i, j = self._used_points()
        expand = (i.size,) + (1,) * len(heli.batch_shape)
        velocity = np.stack([self.grid_forward[i], self.grid_right[j], np.zeros(i.size)],
                            axis=-1).reshape(expand + (3,))
        trims = heli.trim(velocity, 0.0)
        A, B = heli.jacobian(trims.x, trims.u)
        Phi, Gamma = zoh_stack(A.reshape(-1, NSTATES, NSTATES), B.reshape(-1, NSTATES, NINPUTS), self.dt)
        Phi_a, Gamma_a = _with_integral(Phi.reshape(A.shape), Gamma.reshape(B.shape), self.dt)
        return Phi_a, Gamma_a, self.gains[i, j].reshape(expand + (NINPUTS, NSTATES + 3))

    def sampled_loops(self, heli: R50) -> np.ndarray:
        """The regulator's sampled linear loop on ``heli`` at each of :attr:`schedule_points`.

        At a point ``sigma = (forward, right)``: the straight-flight trim of ``heli`` at
        that velocity (heading 0, :meth:`r50lib.nonlinear.R50.trim`), the truth model's
        Jacobian there sampled by ZOH at ``dt``, with the position integral ``xi``
        (``xi_k+1 = xi_k + dt (N, E, D)_k``), closed by the point's gain
        ``u = -K [x - x_trim; xi]``, unsaturated and without the error limit (both act on
        large errors only). On the nominal model these are the loops the schedule was
        checked with when designed; on another model (a scaled one) the trims and
        Jacobians are that model's and the gains the nominal ones.

        Parameters
        ----------
        heli : R50
            The aircraft the frozen loops are evaluated on: one, or a batch made by
            :meth:`r50lib.nonlinear.R50.scaled`.

        Returns
        -------
        numpy.ndarray
            ``(G,) + heli.batch_shape + (20, 20)``: ``[x; xi]_k+1 = M [x; xi]_k`` about
            the trim, state order :data:`r50lib.nonlinear.NL_STATE_NAMES` and
            :data:`INTEGRAL_NAMES`.

        Raises
        ------
        ValueError
            When ``heli`` (some row of it) has no straight-flight trim at a point.
        """
        Phi_a, Gamma_a, gains = self.sampled_models(heli)
        return Phi_a - Gamma_a @ gains

    def loop_radius(self, heli: R50) -> np.ndarray:
        """The largest spectral radius of :meth:`sampled_loops` over the schedule's points
        (below 1: every frozen loop is stable at ``dt``), of shape ``heli.batch_shape``."""
        return metrics.spectral_radius(self.sampled_loops(heli)).max(axis=0)

    def __call__(self, t, x):
        """The input at the sample ``t`` (module docstring, step 2) for one flight, ``x``
        (17,), or a batch, (S, 17): a batch in the compiled kernels when they run here
        (:func:`r50lib._truth_kernel.tracker_law`), else in NumPy (:meth:`_batch`), which
        agree to rounding."""
        k = self._sample(t)
        if x.ndim == 1:
            return self._one(k, x)
        kernels = _KERNELS.module()
        if kernels is None:
            return self._batch(k, x)
        if x.dtype != np.float64 or not x.flags.c_contiguous:
            x = np.ascontiguousarray(x, dtype=float)
        u, self._xi = kernels.tracker_law(x.reshape(-1, NSTATES), self.plan_x[k], self.plan_u[k],
                                          self._gains_t[k], self._xi_rows(k, x), k == 0,
                                          *self._limits, self.lower, self.upper, self.dt)
        self._xi = self._xi.reshape(x.shape[:-1] + (3,))
        return u.reshape(x.shape[:-1] + (NINPUTS,))

    def _xi_rows(self, k: int, x: np.ndarray) -> np.ndarray:
        """The integral before sample ``k`` as rows (S, 3) for the compiled law (not read at
        k = 0)."""
        if k == 0:
            return _NO_ROWS
        xi = self._xi
        if xi.shape != x.shape[:-1] + (3,):
            xi = np.broadcast_to(xi, x.shape[:-1] + (3,))
        return np.ascontiguousarray(xi, dtype=float).reshape(-1, 3)

    def _batch(self, k: int, x: np.ndarray) -> np.ndarray:
        """:meth:`__call__` of a batch (``x`` (..., 17)) in NumPy: the reference of the
        compiled law (:func:`r50lib._truth_kernel.tracker_law`)."""
        dx = x - self.plan_x[k]
        xi = np.zeros(dx.shape[:-1] + (3,)) if k == 0 else self._xi
        seen = dx.copy()
        horizontal = np.sqrt(dx[..., 14] ** 2 + dx[..., 15] ** 2)
        seen[..., 14:16] *= np.minimum(1.0, self.error_limit[0] / np.maximum(horizontal, 1e-300))[..., None]
        seen[..., 16] = np.minimum(np.maximum(dx[..., 16], -self.error_limit[1]), self.error_limit[1])
        wanted = self.plan_u[k] - np.concatenate([seen, xi], axis=-1) @ self._gains_t[k]
        u = np.minimum(np.maximum(wanted, self.lower), self.upper)
        # Anti-windup: the integral is frozen while an input is on a limit, and integrates
        # the limited error.
        free = (u == wanted).all(axis=-1)[..., None]
        self._xi = xi + free * (self.dt * seen[..., POSITION_INDEX])
        return u

    def _one(self, k: int, x: np.ndarray) -> np.ndarray:
        """:meth:`__call__` of one flight (``x`` (17,)) with the same arithmetic: the error
        limits on Python floats, one product with the gain."""
        seen = np.empty(NSTATES + 3)
        np.subtract(x, self.plan_x[k], out=seen[:NSTATES])
        xi = np.zeros(3) if k == 0 else self._xi
        seen[NSTATES:] = xi
        n, e, d = seen[14:17].tolist()
        limit, climb = self.error_limit.tolist()
        # NaN propagates as in numpy's minimum and maximum: it is the first argument.
        scale = min(limit / max(math.sqrt(n * n + e * e), 1e-300), 1.0)
        seen[14], seen[15], seen[16] = n * scale, e * scale, min(max(d, -climb), climb)
        wanted = self.plan_u[k] - seen @ self._gains_t[k]
        u = np.minimum(np.maximum(wanted, self.lower), self.upper)
        free = bool((u == wanted).all())
        self._xi = xi + free * (self.dt * seen[POSITION_INDEX])
        return u

    def _fly_compiled(self, kernels, model, t, x0, h, substeps, start, slope, threshold,
                      states, inputs):
        """:meth:`r50lib.controller.Controller._fly_compiled`: the law of :meth:`_one`
        flown in :func:`r50lib._truth_kernel.fly_tracker`, or a batch's (the law of
        :meth:`__call__`) in :func:`r50lib._truth_kernel.fly_tracker_rows`."""
        k0 = self._next_samples(t)
        batch = x0.shape[:-1]
        if k0 is None or (k0 and np.shape(self._xi) != batch + (3,)):
            return None
        xi = np.zeros(batch + (3,)) if k0 == 0 else np.array(self._xi, float)
        law = (k0, np.ascontiguousarray(self.plan_x), np.ascontiguousarray(self.plan_u),
               self._gains_t, xi, *self._limits, self.lower, self.upper, self.dt)
        if batch:
            if _BATCH_KERNELS.module() is None:
                return None
            x = x0.copy()
            kernels.fly_tracker_rows(*model, x, h, substeps, start, slope, threshold, *law,
                                     states, inputs)
            flown, self._xi = inputs.shape[0], xi
        else:
            flown, x, self._xi = kernels.fly_tracker(*model, x0, h, substeps, start, slope,
                                                     threshold, *law, states, inputs)
        self._next = k0 + flown
        return flown, x

    def _to_dict(self) -> dict:
        return {**self._common(), "feedforward": self.feedforward,
                "heading_mode": self.heading_mode,
                "integral_names": list(INTEGRAL_NAMES),
                "law": "u_k = clip(u*_k - K_k [e; xi_k]), e = x - x*_k with its horizontal "
                       "position error scaled to norm <= error_limit[0] and the vertical one "
                       "clipped to +/- error_limit[1]; K_k = bilinear interpolation of gains at "
                       "sigma_k, columns 14:17 and 17:20 times R(heading_k) (NED to "
                       "forward/right/down); xi_0 = 0, xi_k+1 = xi_k + dt (x - x*_k)[14:17] "
                       "unless an input was clipped or the error limited",
                "plan_x": self.plan_x.tolist(), "plan_u": self.plan_u.tolist(),
                "sigma": self.sigma.tolist(), "grid_forward": self.grid_forward.tolist(),
                "grid_right": self.grid_right.tolist(), "gains": self.gains.tolist(),
                "trims_x": self.trims_x.tolist(), "trims_u": self.trims_u.tolist(),
                "weights": {k: v.tolist() for k, v in self.weights.items()},
                "error_limit": self.error_limit.tolist(),
                "reference_position": self.reference_position.tolist()}

    @classmethod
    def _from_dict(cls, d) -> Tracker:
        c = cls._checked_common(d)
        n = c["steps"]
        cls._expect(d, "integral_names", list(INTEGRAL_NAMES))
        as_instance(d["law"], "law", str, "a string")
        grids = {}
        for key in ("grid_forward", "grid_right"):
            grid = as_finite_array(d[key], key, ndim=1)
            if grid.size < 2 or np.any(np.diff(grid) <= 0):
                raise ValueError(f"{key} must be at least two strictly increasing speeds (ft/s), "
                                 f"got {grid.tolist()}")
            grids[key] = grid
        grid = (grids["grid_forward"].size, grids["grid_right"].size)
        weights = cls._mapping(d, "weights", _WEIGHT_KEYS)
        for key, value in weights.items():
            size = NINPUTS if key.endswith("_R") else NSTATES + 3
            diagonal = as_finite_array(value, f"weights[{key!r}]", shape=(size,))
            if np.any(diagonal < 0) or (key.endswith("_R") and np.any(diagonal == 0)):
                raise ValueError(f"weights[{key!r}] must be the diagonal of a weight, "
                                 f"{'> 0' if key.endswith('_R') else '>= 0'}, got "
                                 f"{diagonal.tolist()}")
        error_limit = as_finite_array(d["error_limit"], "error_limit", shape=(2,))
        if np.any(error_limit <= 0):
            raise ValueError(f"error_limit must be > 0 (horizontal, vertical ft), got "
                             f"{error_limit.tolist()}")
        return cls(as_finite_array(d["plan_x"], "plan_x", shape=(n, NSTATES)),
                   as_finite_array(d["plan_u"], "plan_u", shape=(n, NINPUTS)),
                   as_finite_array(d["sigma"], "sigma", shape=(n, 2)), c["heading"],
                   grids["grid_forward"], grids["grid_right"],
                   as_finite_array(d["gains"], "gains", shape=grid + (NINPUTS, NSTATES + 3)),
                   as_finite_array(d["trims_x"], "trims_x", shape=grid + (NSTATES,)),
                   as_finite_array(d["trims_u"], "trims_u", shape=grid + (NINPUTS,)), c["dt"],
                   c["t0"], c["lower"], c["upper"], c["label"],
                   as_choice(d["feedforward"], "feedforward", FEEDFORWARDS),
                   as_choice(d["heading_mode"], "heading_mode", HEADINGS), weights, error_limit,
                   as_finite_array(d["reference_position"], "reference_position", shape=(n, 3)))


def _heading_reference(ref: Reference, mode: str, initial: float) -> np.ndarray:
    """Hold ``initial``, or follow the course ``atan2(V_E, V_N)`` (held below
    :data:`COURSE_MIN_SPEED`), unwrapped so that it never jumps by a full turn."""
    if mode == "hold":
        return np.full(ref.t.size, initial)
    speed = np.hypot(ref.velocity[:, 0], ref.velocity[:, 1])
    course = np.arctan2(ref.velocity[:, 1], ref.velocity[:, 0])
    moving = speed > COURSE_MIN_SPEED
    last = np.maximum.accumulate(np.where(moving, np.arange(ref.t.size), -1))
    held = np.where(last >= 0, course[np.maximum(last, 0)], initial)
    held = initial + wrap_angle(held - initial)
    return np.unwrap(held)


def _grid(values: np.ndarray, step: float) -> np.ndarray:
    lo, hi = np.floor(values.min() / step), np.ceil(values.max() / step)
    return step * np.arange(lo, max(hi, lo + 1) + 1)


def _with_integral(Phi, Gamma, dt) -> tuple[np.ndarray, np.ndarray]:
    """The sampled model (..., 17, 17), (..., 17, 4) with the integral of the position
    error, ``xi_k+1 = xi_k + dt (N, E, D)_k``: (..., 20, 20), (..., 20, 4)."""
    shape = Phi.shape[:-2]
    Phi_a = np.zeros(shape + (NSTATES + 3, NSTATES + 3))
    Phi_a[..., :NSTATES, :NSTATES] = Phi
    Phi_a[..., NSTATES:, POSITION_INDEX] = dt * np.eye(3)
    Phi_a[..., NSTATES:, NSTATES:] = np.eye(3)
    Gamma_a = np.zeros(shape + (NSTATES + 3, NINPUTS))
    Gamma_a[..., :NSTATES, :] = Gamma
    return Phi_a, Gamma_a


def _schedule(heli: R50, sigma, dt, step, Q, R):
    """Trims and discrete LQR gains (with the position integral) on a grid of sigma."""
    grid_f, grid_r = _grid(sigma[:, 0], step), _grid(sigma[:, 1], step)
    F, Rr = np.meshgrid(grid_f, grid_r, indexing="ij")
    velocity = np.stack([F, Rr, np.zeros_like(F)], axis=-1)
    trims = heli.trim(velocity, 0.0)
    A, B = heli.jacobian(trims.x, trims.u)
    gains = np.empty(F.shape + (NINPUTS, NSTATES + 3))
    for idx in np.ndindex(F.shape):
        Phi_a, Gamma_a = _with_integral(*zoh(A[idx], B[idx], dt), dt)
        try:    # dlqr checks that the sampled loop is stable
            K, _ = riccati.dlqr(Phi_a, Gamma_a, Q, R)
        except ValueError as exc:
            raise ValueError(f"the weights give no stable sampled loop at sigma = "
                             f"{velocity[idx][:2].tolist()} ft/s: {exc}") from None
        gains[idx] = K
    return grid_f, grid_r, gains, trims.x, trims.u


def _preview_plan(heli: R50, target_x, target_u, x0, dt, Q, R):
    """The preview plan (module docstring, step 1): the planned states and inputs (n + 1
    samples each), :func:`preview_lq` on the linearization along the target rolled out
    from ``x0``. The inputs are not clipped here: a plan clipped in its own rollout is
    the saturated LQR of eq. (56) again, which can run away; the regulator clips."""
    Phi, Gamma, w = linearize_along(heli, target_x, target_u, dt)
    return preview_lq(Phi, Gamma, w, Q, R).rollout(Phi, Gamma, w, target_x, target_u, x0)


def tracker(heli: R50, reference: Reference, dt=0.01, *, heading: str = "hold",
            feedforward: str = "preview", x0=None, limits=None, schedule_step=5.0, plan=None,
            regulator=None, error_limit=ERROR_LIMIT, label: str | None = None) -> Tracker:
    """The flight-worthy tracker for a reference (module docstring).

    Parameters
    ----------
    heli : R50
        The nominal truth model (unscaled): the plan is computed on its linearization
        along the reference, the gain schedule at its trims.
    reference : Reference
        Resampled to ``dt``; best a feasible one (:func:`r50lib.trajectories.
        feasible_trajectory`). A trim must exist at every reference velocity.
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``.
    heading : {"hold", "course"}
        Hold the initial heading (that of ``x0``), or follow the course of the reference
        velocity (held while the reference moves slower than :data:`COURSE_MIN_SPEED`).
    feedforward : {"preview", "trim"}
        The preview plan (default), or the trim at the reference velocity only: the
        plain gain-scheduled LQR with trim feedforward, the baseline.
    x0 : (17,) array_like, optional
        The start the plan assumes; default :func:`r50lib.controller.hover_start` (also
        :func:`r50lib.flight.fly`'s).
    limits : optional
        Input limits in degrees (:func:`r50lib.limits.to_bounds`); the inputs are
        clipped to them. Default eqs. (45)-(48).
    schedule_step : float
        Grid spacing of the gain schedule in ft/s, > 0.
    plan, regulator : mapping, optional
        Bryson maxima (keywords of :func:`r50lib.lq.bryson_weights`) that replace those of
        :data:`r50lib.lq.PLAN_MAXIMA` (the preview plan) and
        :data:`r50lib.lq.REGULATOR_MAXIMA` (the gain
        schedule). The plan asks for the targets' accuracy; the regulator is four times
        gentler, so that the errors it sees (a gust, a different aircraft) do not hold
        the cyclic on its limits.
    error_limit : pair of float
        The largest horizontal and vertical position error (ft, > 0) the regulator acts
        on; beyond it the error keeps its direction and that length, also in the
        integral (module docstring). Default :data:`ERROR_LIMIT`.
    label : str, optional

    Returns
    -------
    Tracker

    Raises
    ------
    ValueError
        Before any work for a bad argument; for a reference velocity without trim.
    """
    if not isinstance(heli, R50) or heli.batch_shape:
        raise ValueError("heli must be an unscaled r50lib.nonlinear.R50 (the nominal model)")
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a Reference, got {type(reference).__name__}")
    as_choice(heading, "heading", HEADINGS)
    as_choice(feedforward, "feedforward", FEEDFORWARDS)
    dt = as_finite_float(dt, "dt", positive=True)
    schedule_step = as_finite_float(schedule_step, "schedule_step", positive=True)
    lower, upper = to_bounds(limits)
    weights = {}
    for name, given, default in (("plan", plan, PLAN_MAXIMA), ("regulator", regulator,
                                                                 REGULATOR_MAXIMA)):
        given = {} if given is None else given
        if not isinstance(given, Mapping) or set(given) - set(REGULATOR_MAXIMA):
            raise ValueError(f"{name} must be a mapping with keys among "
                             f"{sorted(REGULATOR_MAXIMA)} (see bryson_weights), got {given!r}")
        try:
            weights[name] = bryson_weights(**{**default, **given})
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    error_limit = as_finite_array(error_limit, "error_limit", shape=(2,))
    if np.any(error_limit <= 0):
        raise ValueError(f"error_limit must be > 0 (horizontal, vertical ft), got "
                         f"{error_limit.tolist()}")
    ref = reference.resample(dt)
    x0 = hover_start(ref) if x0 is None else as_finite_array(x0, "x0", shape=(NSTATES,))
    psi = _heading_reference(ref, heading, float(x0[STATE_INDEX["psi"]]))
    sigma = np.einsum("kij,kj->ki", _heading_rotation(psi), ref.velocity * UP)[:, :2]
    target_x, target_u = trim_targets(heli, ref, psi, limits)
    with threadpool_limits(limits=1, user_api="blas"):   # small matrices: threads cost more
        grid_f, grid_r, gains, trims_x, trims_u = _schedule(heli, sigma, dt, schedule_step,
                                                            *weights["regulator"])
        if feedforward == "preview":
            Q, R = weights["plan"]
            plan_x, plan_u = _preview_plan(heli, target_x, target_u, x0, dt, Q[:NSTATES, :NSTATES], R)
        else:
            plan_x, plan_u = target_x, target_u
    kind = "preview plan" if feedforward == "preview" else "trim feedforward only"
    name = label or f"flight-worthy tracker ({kind}, heading {heading})"
    return Tracker(plan_x, plan_u, sigma, psi, grid_f, grid_r, gains, trims_x, trims_u, dt,
                   ref.t[0], lower, upper, name, feedforward, heading,
                   {f"{name}_{m}": np.diag(w) for name, pair in weights.items()
                    for m, w in zip("QR", pair, strict=True)}, error_limit, ref.position)
