"""The LQ design of both truth-model trackers: Bryson's weights and the preview LQ solution.

The flight-worthy tracker (:mod:`r50lib.tracker`) and the receding-horizon tracker
(:mod:`r50lib.mpc_tracker`) are two controllers built on one design: the nominal truth
model (:mod:`r50lib.nonlinear`) linearized and sampled along the reference's trims
(:func:`r50lib.sampled.linearize_along`), weighted by Bryson's rule, and the
finite-horizon discrete LQ tracker over the known future. This module holds that shared
design, the linear-quadratic design on the sampled truth model: the flight-worthy tracker rolls the preview LQ
solution out into its plan and designs its gain schedule with the same weights; the
receding-horizon tracker takes the solution's cost-to-go as the terminal cost of its
windows. What only one tracker uses (the gain schedule, the position-error integral,
the error limit; the windows, warm starts and timing) stays in its module.

**Weights, Bryson's rule** (:func:`bryson_weights`): each weight is one over the square
of the largest acceptable deviation. The flight-worthy tracker's plan
(:data:`PLAN_MAXIMA`) takes that tracker's RMS targets as its maxima: 0.25 ft
horizontally, 0.05 ft vertically. Its regulator (:data:`REGULATOR_MAXIMA`) takes the
targets' largest error, 1 ft (0.2 ft vertically), and the integral over 2 s: four times
gentler, because what it corrects is a disturbance, and with the plan's weights its
gains are so high (some 25 deg of cyclic per ft/s) that any gust holds the cyclic on
its limits. The receding-horizon tracker takes the regulator's position errors
(:data:`r50lib.mpc_tracker.MPC_MAXIMA`). All: 1 ft/s (0.5 ft/s vertically) of velocity,
0.5 rad/s of body rate, 5 deg of roll and pitch, 2 deg of heading (:data:`MAX_STATE`)
and the input limits of eqs. (45)-(48); flapping, stabilizer bar and yaw-rate feedback
unweighted. :func:`r50lib.tracking.bryson` is the same rule for the paper's 17-state
design (both read the maxima with :func:`r50lib.tracking.acceptable_maxima`).

**The preview LQ solution** (:func:`preview_lq`): along the linearization
``dx_k+1 = Phi_k dx_k + Gamma_k du_k + w_k`` (``w_k`` what the moving target asks beyond
trim), the time-varying Riccati recursion backward from the discrete ARE of the last
stage (:func:`r50lib.riccati.dlqr`) and its costate recursion for ``w``: the feedback
gains, the feedforward and the optimal cost-to-go at every stage; rolled out from a start
(:meth:`PreviewLQ.rollout`), the states and inputs it plans. The recursion and the rollout
run compiled (:mod:`r50lib._lq_kernel`, numba, imported at the first solution: ``import
r50lib`` does not load numba) when numba runs here; the NumPy loops of this module are
their reference, which they equal to rounding.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import _numba, riccati
from ._validation import as_finite_array, as_finite_float
from .limits import to_bounds
from .model import STATE_NAMES
from .tracking import acceptable_maxima

__all__ = ["MAX_STATE", "PLAN_MAXIMA", "REGULATOR_MAXIMA", "PreviewLQ", "bryson_weights",
           "preview_lq"]

#: Bryson maxima of the 14 states of both trackers (module docstring): ft/s, rad/s, rad.
MAX_STATE = {"u": 1.0, "v": 1.0, "w": 0.5, "p": 0.5, "q": 0.5, "r": 0.5,
             "phi": np.deg2rad(5.0), "theta": np.deg2rad(5.0), "psi": np.deg2rad(2.0)}
#: Bryson maxima of the flight-worthy tracker's plan (:func:`bryson_weights` keywords): the
#: targets' RMS errors.
PLAN_MAXIMA = {"max_position_error": (0.25, 0.05), "max_state": MAX_STATE, "max_input": None}
#: Bryson maxima of the flight-worthy tracker's regulator: the targets' largest error
#: (1 ft), vertically 0.2 ft.
REGULATOR_MAXIMA = {"max_position_error": (1.0, 0.2), "integral_time": 2.0,
                    "max_state": MAX_STATE, "max_input": None}

def bryson_weights(max_position_error=PLAN_MAXIMA["max_position_error"], integral_time=2.0,
                   max_state=None, max_input=None) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's-rule weights of the trackers: ``Q_ii = 1 / x_i,max^2``, ``R_jj = 1 / u_j,max^2``.

    Parameters
    ----------
    max_position_error : pair of float
        Largest acceptable horizontal (any direction) and vertical position error, ft, > 0.
    integral_time : float
        s, > 0: the integral of the position error is weighted as an error held that long.
    max_state : mapping, optional
        Largest acceptable deviation of the 14 states of :data:`r50lib.model.STATE_NAMES`
        (ft/s, rad/s, rad); a state left out is not weighted. Default :data:`MAX_STATE`.
    max_input : optional
        Degrees, as :func:`r50lib.limits.to_radians`; default the limits of eqs. (45)-(48).

    Returns
    -------
    Q : (20, 20) numpy.ndarray
        Diagonal, for ``[x (17: the 14 states, N, E, D); xi (3)]`` (position errors in the
        heading frame: forward, right, down; ``xi`` their integrals). The
        receding-horizon tracker uses the leading 17 x 17 block.
    R : (4, 4) numpy.ndarray
        Diagonal, 1/rad^2.

    Raises
    ------
    ValueError
        For a maximum that is not positive and finite, naming the argument.

    Examples
    --------
    >>> Q, R = bryson_weights()
    >>> [round(float(v), 1) for v in (Q[14, 14], Q[16, 16], Q[17, 17], R[0, 0])]
    [16.0, 400.0, 4.0, 131.3]
    """
    error = as_finite_array(max_position_error, "max_position_error", shape=(2,))
    if np.any(error <= 0):
        raise ValueError(f"max_position_error must be > 0 (horizontal, vertical ft), got "
                         f"{error.tolist()}")
    integral_time = as_finite_float(integral_time, "integral_time", positive=True)
    states = acceptable_maxima(MAX_STATE if max_state is None else max_state,
                               STATE_NAMES, "max_state")
    position = error[[0, 0, 1]]
    try:
        inputs = to_bounds(max_input)[1]
    except ValueError as exc:
        raise ValueError(f"max_input: {exc}") from None
    Q = np.diag(1.0 / np.concatenate([states, position, integral_time * position]) ** 2)
    return Q, np.diag(1.0 / inputs ** 2)


class PreviewLQ(NamedTuple):
    """The finite-horizon discrete LQ tracker along a linearization (:func:`preview_lq`).

    Attributes
    ----------
    K : (n, nu, nx) numpy.ndarray
        The feedback gains, ``du_k = -K_k dx_k + u_ff_k`` (on the truth model 4 x 17).
    u_ff : (n, nu) numpy.ndarray
        The feedforward: what the offsets ``w`` ask for.
    P : (n + 1, nx, nx) numpy.ndarray
        Hessians of the optimal cost-to-go ``dx' P_k dx + 2 s_k' dx + c_k`` from ``dx_k``
        (``P_n``: the discrete ARE of the last stage).
    s : (n + 1, nx) numpy.ndarray
        Its linear terms (``s_n = 0``).
    K_end : (nu, nx) numpy.ndarray
        The LQR gain of the last stage (the infinite-horizon law after sample n).
    """

    K: np.ndarray
    u_ff: np.ndarray
    P: np.ndarray
    s: np.ndarray
    K_end: np.ndarray

    def rollout(self, Phi, Gamma, w, x_target, u_target, x0, *,
                compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The solution rolled out from ``x0`` along the linearization it was solved on,
        about the target sequence it linearizes: the states and inputs it plans.

        ``u_k = u_target_k + u_ff_k - K_k dx_k`` (``u_n = u_target_n - K_end dx_n``),
        ``dx_k+1 = Phi_k dx_k + Gamma_k (u_k - u_target_k) + w_k``, ``x_k = x_target_k +
        dx_k`` from ``dx_0 = x0 - x_target_0``; unclipped.

        Parameters
        ----------
        Phi, Gamma, w : numpy.ndarray
            As :func:`preview_lq` took them: (n + 1, nx, nx), (n + 1, nx, nu), (n, nx).
        x_target : (n + 1, nx) numpy.ndarray
        u_target : (n + 1, nu) numpy.ndarray
        x0 : (nx,) array_like
        compiled : bool, optional
            As for :func:`preview_lq`: in the compiled kernel (:mod:`r50lib._lq_kernel`)
            or the NumPy loop (the reference), which agree to rounding.

        Returns
        -------
        x : (n + 1, nx) numpy.ndarray
        u : (n + 1, nu) numpy.ndarray
        """
        n, nu, nx = self.K.shape
        x_target = _stages(x_target, "x_target", (n + 1, nx))
        u_target = _stages(u_target, "u_target", (n + 1, nu))
        x0 = as_finite_array(x0, "x0", shape=(nx,))
        kernel = _KERNELS.module(compiled)
        x, u = np.empty((n + 1, nx)), np.empty((n + 1, nu))
        if kernel is not None:
            kernel.rollout(*map(np.ascontiguousarray, (Phi, Gamma, w, self.K, self.u_ff,
                                                       self.K_end, x_target, u_target, x0)),
                           x, u)
            return x, u
        dx = x0 - x_target[0]
        x[0] = x_target[0] + dx
        for k in range(n):
            u[k] = u_target[k] + self.u_ff[k] - self.K[k] @ dx
            dx = Phi[k] @ dx + Gamma[k] @ (u[k] - u_target[k]) + w[k]
            x[k + 1] = x_target[k + 1] + dx
        u[n] = u_target[n] - self.K_end @ dx
        return x, u


def preview_lq(Phi, Gamma, w, Q, R, *, compiled: bool | None = None) -> PreviewLQ:
    """The finite-horizon discrete LQ tracker along a linearization (module docstring).

    Minimizes ``sum_{k<n} (dx_k' Q dx_k + du_k' R du_k) + dx_n' P_n dx_n`` subject to
    ``dx_k+1 = Phi_k dx_k + Gamma_k du_k + w_k`` (:func:`r50lib.sampled.linearize_along`),
    with ``P_n`` the discrete ARE of ``(Phi_n, Gamma_n)`` (:func:`r50lib.riccati.dlqr`):
    the time-varying Riccati recursion backward from there, and its costate recursion
    for ``w``.

    Parameters
    ----------
    Phi : (n + 1, nx, nx) array_like
        On the truth model ``nx = 17`` (:data:`r50lib.nonlinear.NL_STATE_NAMES`).
    Gamma : (n + 1, nx, nu) array_like
        On the truth model ``nu = 4``.
    w : (n, nx) array_like
    Q : (nx, nx) array_like
    R : (nu, nu) array_like
    compiled : bool, optional
        Run the recursion compiled (:mod:`r50lib._lq_kernel`, numba) or in NumPy (the
        reference), which agree to rounding. Default: compiled when the kernel runs here
        (otherwise a warning, once); True refuses to run without it.

    Returns
    -------
    PreviewLQ

    Raises
    ------
    ValueError
        For arrays of other shapes than these or not finite, naming the argument;
        ``compiled`` not True, False or None, or True without the kernel; as
        :func:`r50lib.riccati.dlqr`, when the last stage has no stabilizing solution.
    """
    w = _stages(w, "w", (None, None))
    n, nx = w.shape
    Phi = _stages(Phi, "Phi", (n + 1, nx, nx))
    Gamma = _stages(Gamma, "Gamma", (n + 1, nx, None))
    nu = Gamma.shape[2]
    Q = as_finite_array(Q, "Q", shape=(nx, nx))
    R = as_finite_array(R, "R", shape=(nu, nu))
    kernel = _KERNELS.module(compiled)
    K_end, P = riccati.dlqr(Phi[-1], Gamma[-1], Q, R)
    if kernel is not None:
        K, u_ff = np.empty((n, nu, nx)), np.empty((n, nu))
        Ps, ss = np.empty((n + 1, nx, nx)), np.zeros((n + 1, nx))
        Ps[n] = P
        kernel.backward(*map(np.ascontiguousarray, (Phi, Gamma, w, Q, R)), K, u_ff, Ps, ss)
        return PreviewLQ(K, u_ff, Ps, ss, K_end)
    K = np.empty((n, nu, nx))
    u_ff = np.empty((n, nu))
    Ps, ss = np.empty((n + 1, nx, nx)), np.zeros((n + 1, nx))
    Ps[n] = P
    s = ss[n]
    for k in range(n - 1, -1, -1):
        F, G = Phi[k], Gamma[k]
        PG = P @ G
        m = P @ w[k] + s
        sol = np.linalg.solve(R + G.T @ PG, np.column_stack([PG.T @ F, G.T @ m]))
        K[k], u_ff[k] = sol[:, :nx], -sol[:, nx]
        closed = F - G @ K[k]
        s = closed.T @ m
        P = Q + F.T @ P @ closed
        P = 0.5 * (P + P.T)
        Ps[k], ss[k] = P, s
    return PreviewLQ(K, u_ff, Ps, ss, K_end)


def _stages(value, name: str, shape) -> np.ndarray:
    """:func:`r50lib._validation.as_finite_array` of ``value`` with ``shape``, but no copy
    of a finite float array of that shape already (the stages of a long reference take
    tens of MB)."""
    arr = np.asarray(value)
    if (arr.dtype == np.float64 and arr.ndim == len(shape)
            and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=True))
            and np.isfinite(arr).all()):
        return arr
    return as_finite_array(value, name, shape=shape)


def _load_kernel():
    from . import _lq_kernel
    return _lq_kernel


#: The compiled recursion (:mod:`r50lib._lq_kernel`), imported at the first solution that
#: may run in it: ``import r50lib`` does not load numba.
_KERNELS = _numba.Kernels("r50lib's preview LQ solution", "install numba for the compiled Riccati "
                          "recursion", _load_kernel)
