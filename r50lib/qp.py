"""A structure-exploiting interior-point solver for box-constrained LQ problems.

Engine of :mod:`r50lib.bounded` and of the receding-horizon tracker's windows
(:meth:`r50lib.mpc_tracker.MPCTracker.window`), public because its types are theirs:
a caller builds or inspects a :class:`BoxLQ`, solves it with :func:`solve`, reads a
:class:`BoxLQSolution`, cuts receding-horizon windows (:class:`RecedingHorizon`),
warm-starts the next window with :func:`shift` and filters its
:class:`ConvergenceWarning`: the module holds one concept, the solver and its types.
The problem, with stages ``k = 0..N-1`` that may all differ (time-varying),

.. math::

    \\min_{u, z} \\; f = \\sum_{k=0}^{N-1} \\left(\\tfrac12 z_{k+1}^T H_{z,k} z_{k+1}
        + h_{k}^T z_{k+1} + \\tfrac12 u_k^T H_{u,k} u_k\\right)
        + \\tfrac12 z_N^T H_N z_N + h_N^T z_N

    \\text{s.t.} \\quad z_{k+1} = \\Phi_k z_k + \\Gamma_k u_k + e_k, \\quad z_0 \\text{ given},
    \\qquad l_k \\le u_k \\le h_k,

with ``H_z,k`` and the optional terminal weight ``H_N`` positive semi-definite and
``H_u,k`` positive definite: the discrete form of the bounded problem of eqs. (44)-(48),
on one model (time-invariant, the fast special case) or on models linearized along a
reference. It is solved by a primal-dual interior point method (Mehrotra's
predictor-corrector) on the box, finished by active-set (Newton) steps on the
optimality conditions. Every Newton step is a time-varying unconstrained LQ problem
(the barrier adds the diagonal ``Sigma_k = w_l/s_l + w_u/s_u`` to ``H_u,k``), solved by
a backward Riccati recursion and a forward pass, so one step costs O(N) and never forms
the (N (n + m))-sized KKT matrix.

Speed in Python
---------------
The stages are grouped into blocks of ``L`` steps and each block is *condensed* into a
single stage with ``m L`` inputs (:class:`Condenser`; computed once per model, or once
per problem when the stages vary). The Riccati recursion runs over the N / L blocks in
square-root form: per block one product, one symmetric rank-n update and one Cholesky
factorization of the block's Newton matrix, whose trailing factor is the square root of
the next cost-to-go Hessian (so it stays symmetric positive semi-definite by
construction). Everything else -- the within-block propagation, the feedback gains, the
feedforward terms -- is batched over all blocks with numpy. That is the reference
implementation; by default the recursion and its two passes run instead as compiled
kernels (:mod:`r50lib._qp_kernel`, numba, calling the same BLAS and LAPACK; imported at
the first solve, so importing the package does not load numba), which agree
with it to rounding and leave no Python-level call per block; so do the solver's steps
that use them, each one compiled call: the active-set steps of one attempt, and one
interior-point iteration with its factorization, the predictor's and corrector's
directions and the step. ``solve(..., compiled=False)`` asks for the reference, which
also runs, with a warning once, where numba is missing. The receding-horizon windows of
one time-varying problem (:meth:`BoxLQ.window`) condense each block of stages once and
share it. The recursion is the numerically stable way to handle an open-loop unstable
plant over a long horizon: states and costates are always propagated in closed loop,
never by simulating an input sequence open loop (which grows the plant's unstable mode
by ``exp(0.36 t)`` and loses every digit after a minute of flight).

Iterations
----------
The cold start is primal feasible: the unconstrained optimum's response to ``z_0`` and
the offsets, plus its reference-driven part scaled into the box, tracked in closed loop
by the unconstrained Riccati feedback with the inputs clipped inside the box. (Starting
off the dynamics instead lets a tight box block every Newton step when ``z_0`` is
large: the step wants to restore the unconstrained input at once.) Once the active set
predicted by the interior point settles, active-set steps (primal-dual active set
method: fix the active inputs at their bounds, solve the remaining equality-constrained
LQ problem exactly, re-classify) finish the solve; they are accepted only when they
meet the tolerance, and the interior point resumes otherwise. A warm start (e.g. the
previous receding-horizon window, :func:`shift`) tries those steps first, from the
warm solution's active set, releasing a pinned input before it may switch bounds
(switching at once, the classical rule, can make the steps diverge from afar).

The costate ``lam[k]`` (k = 0..N) is the multiplier of the dynamics, i.e. the gradient
of the optimal cost-to-go ``f`` with respect to ``z_k``; ``lam[0] = Phi_0' lam[1]``. At the
optimum ``u_k = clip(-H_u,k^-1 Gamma_k' lam[k+1])`` for diagonal ``H_u`` (eq. 56).
"""

from __future__ import annotations

import time
import warnings
import weakref
from dataclasses import dataclass, fields

import numpy as np
from scipy.linalg import blas, lapack

from . import _numba
from ._validation import as_finite_array, as_weight, as_weight_stack
from .digits import bound, number

__all__ = ["BLOCK_INVARIANT", "BLOCK_VARYING", "BoxLQ", "BoxLQSolution", "ConvergenceWarning",
           "Condenser", "Factorization", "RecedingHorizon", "solve", "shift", "projected_residual",
           "box_residual"]


#: Default stages per condensed block: time-invariant and time-varying stages.
BLOCK_INVARIANT = 10
BLOCK_VARYING = 5


class ConvergenceWarning(RuntimeWarning):
    """A solve stopped before reaching its tolerance: the result is not the optimum.

    Issued by :func:`solve` and, for their windows, by :func:`r50lib.bounded.optimal`,
    :func:`r50lib.bounded.mpc` and the receding-horizon tracker
    (:class:`r50lib.mpc_tracker.MPCTracker`).
    """


# --- stage arithmetic: a stage array is shared (2-D) or one matrix per stage (3-D) ----

def _mv(M, x):
    """``M_k x_k`` for every row of ``x`` (..., n'): ``M`` (n, n') shared or (..., n, n')."""
    if M.ndim == 2:
        return x @ M.T
    return np.matmul(M, x[..., None])[..., 0]


def _mtv(M, x):
    """``M_k' x_k`` for every row of ``x`` (..., n): ``M`` (n, n') shared or (..., n, n')."""
    if M.ndim == 2:
        return x @ M
    return np.matmul(x[..., None, :], M)[..., 0, :]


def _tail(M):
    """The stages 1..N-1 of a stage array (the whole array when it is shared)."""
    return M if M.ndim == 2 else M[1:]


def _stage(M, j):
    """Stage ``j`` of a group's stage array (shared 2-D, or (count, length, ...))."""
    return M if M.ndim == 2 else M[:, j]


def _stage_matrix(value, name: str, steps: int, shape: tuple[int, int]) -> np.ndarray:
    arr = as_finite_array(value, name)
    if arr.shape != shape and arr.shape != (steps, *shape):
        raise ValueError(f"{name} must have shape {shape[0]}x{shape[1]} or "
                         f"{steps}x{shape[0]}x{shape[1]} (one per stage), got {arr.shape}")
    return arr


def _stage_weight(value, name: str, steps: int, n: int, *, definite: bool) -> np.ndarray:
    arr = as_finite_array(value, name)
    if arr.ndim == 3:
        return as_weight_stack(arr, steps, n, name, definite=definite)
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape {n}x{n} or {steps}x{n}x{n} (one per stage), "
                         f"got {arr.shape}")
    return as_weight(arr, n, name, definite=definite)


@dataclass(frozen=True)
class BoxLQ:
    """Data of a box-constrained LQ problem (see the module docstring).

    Every stage array is either shared by all stages (time-invariant) or stacked with
    one entry per stage ``k = 0..N-1``. The arguments are checked on construction
    (shapes, lengths, finite values, symmetric weights of the right definiteness,
    ``lower < upper``); :meth:`window` cuts a sub-problem without checking again.

    Attributes
    ----------
    Phi : (n, n) or (N, n, n) numpy.ndarray
        ``Phi_k``.
    Gamma : (n, m) or (N, n, m) numpy.ndarray
        ``Gamma_k``.
    z0 : (n,) numpy.ndarray
    Hz : (n, n) or (N, n, n) numpy.ndarray
        Symmetric positive semi-definite weight ``H_z,k`` of ``z_{k+1}``.
    hz : (N, n) numpy.ndarray
        Linear cost ``h_k`` of ``z_{k+1}``; its length is the number of stages N >= 1.
    Hu : (m, m) or (N, m, m) numpy.ndarray
        Symmetric positive definite input weight ``H_u,k``.
    lower, upper : (m,) or (N, m) numpy.ndarray
        Bounds, ``lower < upper``.
    terminal : (HN, hN), optional
        Extra terminal cost ``1/2 z_N' HN z_N + hN' z_N`` (HN symmetric PSD); none by
        default.
    offset : (N, n) numpy.ndarray, optional
        Affine terms ``e_k`` of the dynamics; zero by default.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    z0: np.ndarray
    Hz: np.ndarray
    hz: np.ndarray
    Hu: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    terminal: tuple[np.ndarray, np.ndarray] | None = None
    offset: np.ndarray | None = None

    def __post_init__(self):
        hz = as_finite_array(self.hz, "hz", ndim=2)
        N, n = hz.shape
        if N < 1:
            raise ValueError("hz must have at least one stage (a horizon of at least one step)")
        Gamma = as_finite_array(self.Gamma, "Gamma")
        if Gamma.ndim not in (2, 3) or Gamma.shape[-2] != n:
            raise ValueError(f"Gamma must have shape {n}xm or {N}x{n}xm (n = {n} states, from hz), "
                             f"got {Gamma.shape}")
        m = Gamma.shape[-1]
        checked = {
            "hz": hz,
            "Gamma": _stage_matrix(Gamma, "Gamma", N, (n, m)),
            "Phi": _stage_matrix(self.Phi, "Phi", N, (n, n)),
            "z0": as_finite_array(self.z0, "z0", shape=(n,)),
            "Hz": _stage_weight(self.Hz, "Hz", N, n, definite=False),
            "Hu": _stage_weight(self.Hu, "Hu", N, m, definite=True),
        }
        for name in ("lower", "upper"):
            arr = as_finite_array(getattr(self, name), name)
            if arr.shape not in ((m,), (N, m)):
                raise ValueError(f"{name} must have shape ({m},) or ({N}, {m}), got {arr.shape}")
            checked[name] = arr
        if np.any(checked["lower"] >= checked["upper"]):
            raise ValueError("lower must be < upper for every input and stage")
        if self.terminal is not None:
            checked["terminal"] = _checked_terminal(self.terminal, n)
        if self.offset is not None:
            checked["offset"] = as_finite_array(self.offset, "offset", shape=(N, n))
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        """One line: the sizes, and what the problem has beyond a time-invariant one.

        Examples
        --------
        >>> BoxLQ(Phi=np.eye(2), Gamma=np.eye(2), z0=[1.0, 0.0], Hz=np.eye(2), hz=np.zeros((5, 2)),
        ...       Hu=np.eye(2), lower=[-1.0, -1.0], upper=[1.0, 1.0], offset=np.zeros((5, 2)))
        BoxLQ(5 stages, 2 states, 2 inputs, time-invariant, affine dynamics)
        """
        parts = [f"{self.steps} stages", f"{self.hz.shape[1]} states", f"{self.Gamma.shape[-1]} inputs",
                 "time-varying" if self.time_varying else "time-invariant"]
        if self.terminal is not None:
            parts.append("terminal cost")
        if self.offset is not None:
            parts.append("affine dynamics")
        return f"BoxLQ({', '.join(parts)})"

    @classmethod
    def _trusted(cls, **values) -> BoxLQ:
        """A problem from already checked arrays (no validation)."""
        obj = object.__new__(cls)
        obj.__dict__.update(_NO_FIELDS, **values)       # a frozen dataclass's fields, unchecked
        return obj

    @property
    def steps(self) -> int:
        """Number of stages N."""
        return self.hz.shape[0]

    @property
    def time_varying(self) -> bool:
        """True when a model or weight matrix differs between stages."""
        return any(a.ndim == 3 for a in (self.Phi, self.Gamma, self.Hz, self.Hu))

    def window(self, first: int, last: int, z0, terminal=None) -> BoxLQ:
        """The stages ``first..last-1`` from ``z_first = z0``, with a new terminal cost.

        The stage arrays are views of this problem's (checked once, here only ``z0`` and
        ``terminal`` are checked): the receding-horizon windows of one problem.
        """
        N, n = self.hz.shape
        if not (isinstance(first, int | np.integer) and isinstance(last, int | np.integer)
                and 0 <= first < last <= N):
            raise ValueError(f"the window must satisfy 0 <= first < last <= {N}, "
                             f"got first={first!r}, last={last!r}")
        return self._window(int(first), int(last), as_finite_array(z0, "z0", shape=(n,)),
                            None if terminal is None else _checked_terminal(terminal, n))

    def _window(self, first: int, last: int, z0: np.ndarray, terminal) -> BoxLQ:
        """:meth:`window` from checked arguments."""
        cut = slice(first, last)
        window = BoxLQ._trusted(
            Phi=self.Phi[cut] if self.Phi.ndim == 3 else self.Phi,
            Gamma=self.Gamma[cut] if self.Gamma.ndim == 3 else self.Gamma,
            z0=z0,
            Hz=self.Hz[cut] if self.Hz.ndim == 3 else self.Hz,
            hz=self.hz[cut],
            Hu=self.Hu[cut] if self.Hu.ndim == 3 else self.Hu,
            lower=self.lower[cut] if self.lower.ndim == 2 else self.lower,
            upper=self.upper[cut] if self.upper.ndim == 2 else self.upper,
            terminal=terminal,
            offset=None if self.offset is None else self.offset[cut])
        # The windows of one problem share its condensed blocks (see _BlockStore).
        parent, offset = _WINDOWS.get(id(self), (self, 0))
        _WINDOWS[id(window)] = (parent, offset + first)
        weakref.finalize(window, _WINDOWS.pop, id(window), None)
        return window

    def objective(self, z, u) -> float:
        """``f`` of the module docstring for states ``z`` (N + 1, n) and inputs ``u``."""
        zk = z[1:]
        f = (0.5 * np.sum(zk * _mv(self.Hz, zk)) + np.sum(self.hz * zk)
             + 0.5 * np.sum(u * _mv(self.Hu, u)))
        if self.terminal is not None:
            HN, hN = self.terminal
            f += 0.5 * z[-1] @ HN @ z[-1] + hN @ z[-1]
        return float(f)


def _checked_terminal(terminal, n: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        HN, hN = terminal
    except (TypeError, ValueError):
        raise ValueError("terminal must be a pair (HN, hN)") from None
    HN = as_finite_array(HN, "terminal HN", ndim=2)
    if HN.shape == (n, n):
        # The check of as_weight (symmetric, no eigenvalue below -1e-12 scale n) by one
        # Cholesky factorization, which is cheaper than its eigenvalues: a receding-horizon
        # window checks its terminal cost at every step. The full check decides otherwise.
        scale = max(1.0, float(np.max(np.abs(HN))))
        if float(np.max(np.abs(HN - HN.T))) <= 1e-12 * scale:
            sym = 0.5 * (HN + HN.T)
            shifted = sym.copy()
            shifted.flat[::n + 1] += 1e-12 * scale * n
            if lapack.dpotrf(shifted, lower=0, clean=0, overwrite_a=1)[1] == 0:
                return sym, as_finite_array(hN, "terminal hN", shape=(n,))
    return (as_weight(HN, n, "terminal HN", definite=False),
            as_finite_array(hN, "terminal hN", shape=(n,)))


def _checked_terminal_stack(terminal, stages: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_checked_terminal` for ``stages`` terminal costs at once: ``(HN, hN)``, shapes
    ``(stages, n, n)`` and ``(stages, n)``, by the same criterion (a batched Cholesky
    factorization, the full check of ``as_weight_stack`` where it fails)."""
    try:
        HN, hN = terminal
    except (TypeError, ValueError):
        raise ValueError("terminal must be a pair (HN, hN)") from None
    HN = as_finite_array(HN, "terminal HN", shape=(stages, n, n))
    hN = as_finite_array(hN, "terminal hN", shape=(stages, n))
    scale = np.maximum(1.0, np.max(np.abs(HN), axis=(1, 2)))
    if np.all(np.max(np.abs(HN - np.swapaxes(HN, 1, 2)), axis=(1, 2)) <= 1e-12 * scale):
        sym = 0.5 * (HN + np.swapaxes(HN, 1, 2))
        shifted = sym + (1e-12 * n * scale)[:, None, None] * np.eye(n)
        try:
            np.linalg.cholesky(shifted)
            return sym, hN
        except np.linalg.LinAlgError:
            pass
    return as_weight_stack(HN, stages, n, "terminal HN", definite=False), hN


class RecedingHorizon:
    """The receding-horizon windows of one problem, each closed by its own terminal cost.

    Window ``k`` is :meth:`BoxLQ.window` ``(k, l, z0, (HN[l], hN[l]))`` with
    ``l = min(k + steps, N)``: the stages ``k..l-1`` of ``problem`` from ``z_k = z0``. The
    terminal costs are checked once, here, for all ``l`` (a window checks only ``z0``),
    and the windows share the problem's condensed blocks.

    Parameters
    ----------
    problem : BoxLQ
        The whole problem, N stages (its own terminal cost is not used).
    steps : int
        Stages of a window, ``1 <= steps <= N``; fewer where the window reaches stage N.
    terminal : (HN, hN), optional
        ``(N + 1, n, n)`` symmetric positive semi-definite and ``(N + 1, n)``: the terminal
        cost of a window ending at stage ``l`` is ``(HN[l], hN[l])``. None: no terminal cost.

    Raises
    ------
    ValueError
        For a bad ``steps`` or ``terminal``.
    """

    def __init__(self, problem: BoxLQ, steps: int, terminal=None):
        if not isinstance(problem, BoxLQ):
            raise ValueError(f"problem must be a BoxLQ, got {type(problem).__name__}")
        N, n = problem.hz.shape
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or not 1 <= steps <= N:
            raise ValueError(f"steps must be an integer in [1, {N}], got {steps!r}")
        self.problem, self.steps = problem, int(steps)
        self.terminal = None if terminal is None else _checked_terminal_stack(terminal, N + 1, n)

    def window(self, k: int, z0) -> BoxLQ:
        """The window starting at stage ``k`` (``0 <= k < N``) from ``z_k = z0`` (n,)."""
        N = self.problem.steps
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < N:
            raise ValueError(f"k must be a stage in [0, {N}), got {k!r}")
        last = min(int(k) + self.steps, N)
        z0 = np.asarray(z0, float)
        if z0.shape != self.problem.z0.shape or not np.isfinite(z0).all():
            z0 = as_finite_array(z0, "z0", shape=self.problem.z0.shape)      # its message
        return self.problem._window(int(k), last, z0, None if self.terminal is None
                                    else (self.terminal[0][last], self.terminal[1][last]))


#: Every field of a :class:`BoxLQ`, unset (``BoxLQ._trusted``).
_NO_FIELDS = dict.fromkeys(f.name for f in fields(BoxLQ))


@dataclass(frozen=True)
class BoxLQSolution:
    """Result of :func:`solve`.

    Attributes
    ----------
    u : (N, m) numpy.ndarray
    z : (N + 1, n) numpy.ndarray
    lam : (N + 1, n) numpy.ndarray
        Costate (dynamics multipliers), ``lam[k] = d f* / d z_k``.
    w_lower, w_upper : (N, m) numpy.ndarray
        Multipliers of the lower and upper bounds.
    iterations : int
        Newton systems factored after the starting point: interior-point iterations
        plus active-set steps.
    converged : bool
    residual : float
        Largest scaled KKT residual at exit (primal, dual and :func:`projected_residual`).
    solve_time : float
        Wall time in s.
    """

    u: np.ndarray
    z: np.ndarray
    lam: np.ndarray
    w_lower: np.ndarray
    w_upper: np.ndarray
    iterations: int
    converged: bool
    residual: float
    solve_time: float

    def __repr__(self) -> str:
        """One line: the stages, how the solver ended, its residual (as a bound, when it is
        finite) and time."""
        solver = "converged" if self.converged else "not converged"
        residual = bound(self.residual) if np.isfinite(self.residual) else number(self.residual)
        return (f"BoxLQSolution({self.u.shape[0]} stages, {solver} in {self.iterations} iterations, "
                f"residual {residual}, {number(self.solve_time)} s)")


# --- condensed blocks --------------------------------------------------------------

class _Group:
    """``count`` consecutive blocks of ``length`` stages starting at stage ``start``.

    ``Phi, Gamma, Hz`` are the group's stage arrays (shared 2-D, or (count, length, ...));
    ``T = [G_l, Phi^l]`` (n, m l + n) and the block Hessian ``C0`` (m l + n, m l + n)
    are shared 2-D or one per block.
    """

    def __init__(self, start, length, count, Phi, Gamma, Hz, T, C0):
        self.start, self.length, self.count = start, length, count
        self.stop = start + length * count
        self.Phi, self.Gamma, self.Hz, self.T, self.C0 = Phi, Gamma, Hz, T, C0
        self.mu = Gamma.shape[-1] * length
        self.GL, self.AL = T[..., :self.mu], T[..., self.mu:]
        self._T_fortran = self._kernel = None

    def T_fortran(self, i):
        """``T`` of block ``i`` as a column-major array (LAPACK's, for the reference path's
        Riccati products; copied at the first call)."""
        if self._T_fortran is None:
            T = self.T
            self._T_fortran = (np.asfortranarray(T) if T.ndim == 2
                               else np.ascontiguousarray(np.swapaxes(T, 1, 2)))
        return self._T_fortran if self.T.ndim == 2 else self._T_fortran[i].T

    def kernel_data(self):
        """The group's arrays as the compiled kernels take them (:mod:`r50lib._qp_kernel`).

        ``(Phi, Gamma, Hz, tvs, T, C0, tvT)``: C-ordered stage arrays (count, length, ...)
        or (1, 1, ...) when shared, with ``tvs`` saying which vary, and ``T``, ``C0`` per
        block (count, ...) or (1, ...) when shared (``tvT``).
        """
        if self._kernel is None:
            def stages(a):
                return np.ascontiguousarray(a if a.ndim == 4 else a[None, None], dtype=float)

            def blocks(a):
                return np.ascontiguousarray(a if a.ndim == 3 else a[None], dtype=float)

            self._kernel = (stages(self.Phi), stages(self.Gamma), stages(self.Hz),
                            (self.Phi.ndim == 4, self.Gamma.ndim == 4, self.Hz.ndim == 4),
                            blocks(self.T), blocks(self.C0), self.T.ndim == 3)
        return self._kernel

    def kernel_group(self):
        """:meth:`kernel_data` and ``(start, length, count)``: the group as
        :func:`r50lib._qp_kernel.active_set` takes it."""
        return (*self.kernel_data(), self.start, self.length, self.count)

    def rows(self, x, width):
        """Stage rows of ``x`` (N, width) for this group, shaped (count, length, width)."""
        return x[self.start:self.stop].reshape(self.count, self.length, width)

    def forward(self, r, s=None, U=None):
        """States ``z_{k0+1..k0+l}`` of every block: ``z <- Phi z + Gamma u + r`` from ``s``."""
        z = np.empty_like(r)
        x = s
        for j in range(self.length):
            y = r[:, j].copy() if x is None else _mv(_stage(self.Phi, j), x) + r[:, j]
            if U is not None:
                y += _mv(_stage(self.Gamma, j), U[:, j])
            z[:, j] = x = y
        return z

    def adjoint(self, g, end=None):
        """``a_j = g_j + Phi_{j+1}' a_{j+1}`` backwards from ``a_l = g_l + end``; and ``Phi_0' a_1``."""
        a = np.empty_like(g)
        x = g[:, -1] if end is None else g[:, -1] + end
        a[:, -1] = x
        for j in range(self.length - 2, -1, -1):
            x = g[:, j] + _mtv(_stage(self.Phi, j + 1), x)
            a[:, j] = x
        return a, _mtv(_stage(self.Phi, 0), x)


def _condense(Phi, Gamma, Hz, Hu):
    """``T`` and ``C0`` of blocks with stage arrays (c, l, ...): see :class:`Condenser`."""
    c, length, n, m = Gamma.shape
    mu = length * m
    Z = np.zeros((c, n, mu + n))                       # [G_j, A_j]: z_{k0+j} = Z [U; s]
    Z[:, :, mu:] = np.eye(n)
    C0 = np.zeros((c, mu + n, mu + n))
    for j in range(length):
        Z = Phi[:, j] @ Z
        Z[:, :, j * m:(j + 1) * m] = Gamma[:, j]
        C0 += np.swapaxes(Z, 1, 2) @ (Hz[:, j] @ Z)
    for j in range(length):
        C0[:, j * m:(j + 1) * m, j * m:(j + 1) * m] += Hu[:, j]
    return Z, C0


class Condenser:
    """Condensed blocks of stages and the Riccati factorization of a Newton step.

    Parameters
    ----------
    Phi, Gamma, Hz, Hu : numpy.ndarray
        As in :class:`BoxLQ`: shared (2-D) for a time-invariant model, whose blocks are
        computed once per block length and reused for any N; or stacked (3-D, N stages),
        whose blocks are computed once for that problem.
    block : int
        Stages per condensed block, >= 1.

    Notes
    -----
    A block of ``l`` stages starting at ``s = z_{k0}`` with stacked inputs
    ``U = [u_{k0}; ...; u_{k0+l-1}]`` has ``z_{k0+j} = A_j s + G_j U + rho_j``
    (``rho`` the propagated primal residuals) and the block cost is a quadratic in
    ``(U, s)`` with Hessian ``C0``. With ``T = [G_l, A_l]`` the Riccati step over a block
    is ``W = T' P T + C0 + diag(Sigma, 0) = L L'`` (Cholesky) and the cost-to-go Hessian
    at the block start is ``P = L_ss L_ss'``, the trailing block of the same factor.
    """

    def __init__(self, Phi, Gamma, Hz, Hu, block: int):
        self.Phi, self.Gamma, self.Hz, self.Hu = (np.asarray(a, float) for a in (Phi, Gamma, Hz, Hu))
        if isinstance(block, bool) or not isinstance(block, int | np.integer) or block < 1:
            raise ValueError(f"block must be an integer >= 1, got {block!r}")
        self.block = int(block)
        self.n, self.m = self.Gamma.shape[-2:]
        stacked = {a.shape[0] for a in (self.Phi, self.Gamma, self.Hz, self.Hu) if a.ndim == 3}
        if len(stacked) > 1:
            raise ValueError(f"the stacked stage arrays have different lengths {sorted(stacked)}")
        #: Number of stages of a time-varying condenser (None: time-invariant, any N).
        self.stages = stacked.pop() if stacked else None
        self._cache: dict[int, list[_Group]] = {}
        self._store = None                  # (whole problem, _BlockStore, first stage) of a window

    @classmethod
    def for_problem(cls, problem: BoxLQ, block: int | None = None) -> Condenser:
        """The condenser of ``problem``'s stage matrices.

        ``block`` defaults to :data:`BLOCK_INVARIANT` stages for a time-invariant model
        (condensed once, reused) and :data:`BLOCK_VARYING` when the stages vary (condensed
        for every problem, whose cost grows with the block length).
        """
        varying = problem.time_varying
        if block is None:
            block = BLOCK_VARYING if varying else BLOCK_INVARIANT
        condenser = cls(problem.Phi, problem.Gamma, problem.Hz, problem.Hu, block)
        if varying and id(problem) in _WINDOWS:
            parent, offset = _WINDOWS[id(problem)]
            condenser._store = (parent, _BlockStore.of(parent, condenser.block), offset)
        return condenser

    def check(self, problem: BoxLQ) -> None:
        """ValueError unless this condenser was built for ``problem``'s stage structure."""
        if (self.n, self.m) != problem.Gamma.shape[-2:]:
            raise ValueError(f"condenser is for {self.n} states and {self.m} inputs, the problem "
                             f"has {problem.Gamma.shape[-2]} and {problem.Gamma.shape[-1]}")
        if self.stages is not None and self.stages != problem.steps:
            raise ValueError(f"condenser is for {self.stages} time-varying stages, the problem "
                             f"has {problem.steps}")
        if self.stages is None and problem.time_varying:
            raise ValueError("condenser is time-invariant but the problem's stages vary: use "
                             "Condenser.for_problem(problem)")

    def _groups(self, steps: int) -> list[_Group]:
        """The runs of equal-length blocks covering ``steps`` stages (cached)."""
        if steps in self._cache:
            return self._cache[steps]
        full, rest = divmod(steps, self.block)
        runs = [(0, self.block, full)] if full else []
        if rest:
            runs.append((full * self.block, rest, 1))
        if self.stages is None:
            groups = [self._invariant_group(*run) for run in runs]
        else:
            groups = [self._varying_group(*run) for run in runs]
        if self.stages is None:
            self._cache[steps] = groups
        return groups

    def _invariant_group(self, start, length, count) -> _Group:
        stack = [np.broadcast_to(a, (1, length, *a.shape))
                 for a in (self.Phi, self.Gamma, self.Hz, self.Hu)]
        T, C0 = _condense(*stack)
        return _Group(start, length, count, self.Phi, self.Gamma, self.Hz, T[0], C0[0])

    def _varying_group(self, start, length, count) -> _Group:
        N, stop = self.stages, start + length * count

        def rows(a):
            full = a if a.ndim == 3 else np.broadcast_to(a, (N, *a.shape))
            return full[start:stop].reshape(count, length, *a.shape[-2:])

        if self._store is not None and length == self.block:
            parent, store, offset = self._store
            T, C0 = store.blocks(parent, offset + start, count)
        else:
            T, C0 = _condense(*(rows(a) for a in (self.Phi, self.Gamma, self.Hz, self.Hu)))
        Phi, Gamma, Hz = (rows(a) if a.ndim == 3 else a for a in (self.Phi, self.Gamma, self.Hz))
        return _Group(start, length, count, Phi, Gamma, Hz, T, C0)

    def factor(self, sigma: np.ndarray, terminal: np.ndarray | None = None, *,
               compiled: bool | None = None) -> Factorization:
        """Riccati factorization for the barrier diagonal ``sigma`` (N, m).

        ``terminal`` is the extra terminal Hessian ``H_N`` (the cost-to-go after z_N);
        ``compiled`` as in :func:`solve`.
        """
        return Factorization(self._groups(sigma.shape[0]), sigma, terminal, compiled=compiled)


class _BlockStore:
    """The condensed blocks of a time-varying problem that start at any stage.

    The receding-horizon windows of one problem (:meth:`BoxLQ.window`) cut their blocks
    at other stages every step, and together they use a block starting at every stage:
    each block is condensed once, when a window first needs it, together with the blocks
    that start up to :data:`_CONDENSE_AHEAD` stages after that window's last one (one
    batched ``_condense``; the next windows need those), and every later window reuses
    it (``_condense`` gives the same numbers either way). The blocks are kept by the
    first stage's residue modulo the block length, so that the blocks of a window (every
    ``length``-th stage from its first) are one contiguous slice, used without a copy.
    Kept beside the whole problem (``_STORES``, one per block length, dropped with the
    problem), which it does not keep alive.
    """

    def __init__(self, problem: BoxLQ, length: int):
        self.length = length
        S, (n, m) = problem.steps, problem.Gamma.shape[-2:]
        M = length * m + n
        self.starts = max(S - length + 1, 0)            # the stages a whole block can start at
        rows = -(-self.starts // length)
        self.T = np.empty((length, rows, n, M))
        self.C0 = np.empty((length, rows, M, M))
        self.done = np.zeros((length, rows), bool)

    @classmethod
    def of(cls, problem: BoxLQ, length: int) -> _BlockStore:
        if id(problem) not in _STORES:
            _STORES[id(problem)] = {}
            weakref.finalize(problem, _STORES.pop, id(problem), None)
        stores = _STORES[id(problem)]
        if length not in stores:
            stores[length] = cls(problem, length)
        return stores[length]

    def blocks(self, p: BoxLQ, first: int, count: int):
        """``T`` and ``C0`` of the ``count`` blocks of ``p`` starting at the stages
        ``first, first + length, ...`` (views of the store)."""
        r, q = divmod(first, self.length)[::-1]
        if not self.done[r, q:q + count].all():
            last = first + self.length * (count - 1)
            need = np.arange(first, min(last + _CONDENSE_AHEAD, self.starts - 1) + 1)
            need = need[~self.done[need % self.length, need // self.length]]
            rows = need[:, None] + np.arange(self.length)

            def stages(a):
                return a[rows] if a.ndim == 3 else np.broadcast_to(a, (*rows.shape, *a.shape))

            T, C0 = _condense(stages(p.Phi), stages(p.Gamma), stages(p.Hz), stages(p.Hu))
            at = (need % self.length, need // self.length)
            self.T[at], self.C0[at] = T, C0
            self.done[at] = True
        return self.T[r, q:q + count], self.C0[r, q:q + count]


#: Stages after a window's last block whose blocks are condensed with its own
#: (:class:`_BlockStore`): a window's new blocks in one batch every few windows.
_CONDENSE_AHEAD = 20
#: The whole problem and first stage of every live window (``BoxLQ.window``), and the
#: block stores of every whole problem whose windows were solved, by ``id``.
_WINDOWS: dict[int, tuple[BoxLQ, int]] = {}
_STORES: dict[int, dict[int, _BlockStore]] = {}


def _load_kernels():
    from . import _qp_kernel
    return _qp_kernel


#: The compiled block recursion (:mod:`r50lib._qp_kernel`), imported at the first solve that
#: may run in it: ``import r50lib`` does not load numba.
_KERNELS = _numba.Kernels("r50lib.qp", "install numba for the compiled block recursion",
                          _load_kernels)


def _kernels():
    """The compiled kernels' module, once :func:`_compiled` chose it."""
    return _KERNELS.module(True)


def _compiled(compiled: bool | None) -> bool:
    """Whether a factorization runs in the compiled kernels: ``compiled`` of :func:`solve`."""
    return _KERNELS.module(compiled) is not None


def _inv_upper(U: np.ndarray) -> np.ndarray:
    """Inverses of a stack of upper-triangular matrices (c, k, k), row by row from the bottom.

    ``X_ii = 1 / U_ii`` and ``X_i,>i = -U_i,>i X_>i,>i / U_ii``: k batched products.
    """
    k = U.shape[-1]
    X = np.zeros_like(U)
    diag = np.diagonal(U, axis1=1, axis2=2)
    X[:, k - 1, k - 1] = 1.0 / diag[:, k - 1]
    for i in range(k - 2, -1, -1):
        row = np.matmul(U[:, i:i + 1, i + 1:], X[:, i + 1:, i + 1:])[:, 0]
        X[:, i, i + 1:] = -row / diag[:, i:i + 1]
        X[:, i, i] = 1.0 / diag[:, i]
    return X


def _recurrence(mats, offsets, n: int, *, backward: bool) -> np.ndarray:
    """``x_{b+1} = A_b x_b + c_b`` from ``x_0 = 0``, or backwards ``x_b = A_b x_{b+1} + c_b``.

    ``mats`` (the ``A_b``) and ``offsets`` are lists of per-block views: the loop is
    sequential, and plain ``numpy.dot`` on 1-D rows is the cheapest call.
    """
    nb = len(offsets)
    out = np.empty((nb + 1, n))
    x = np.zeros(n)
    if backward:
        out[nb] = x
        for b in range(nb - 1, -1, -1):
            x = np.dot(mats[b], x) + offsets[b]
            out[b] = x
    else:
        out[0] = x
        for b in range(nb):
            x = np.dot(mats[b], x) + offsets[b]
            out[b + 1] = x
    return out


def _terminal_root(P: np.ndarray) -> np.ndarray:
    """``R`` with ``R' R = P``: the Cholesky factor when ``P`` is definite, else :func:`_psd_root`."""
    R, info = lapack.dpotrf(P, lower=0, clean=1)
    return R if info == 0 else _psd_root(P)


def _psd_root(P: np.ndarray) -> np.ndarray:
    """``R`` with ``R' R = P`` for a symmetric positive semi-definite ``P``."""
    d, V = np.linalg.eigh(0.5 * (P + P.T))
    return np.sqrt(np.maximum(d, 0.0))[:, None] * V.T


class Factorization:
    """Backward square-root Riccati recursion over condensed blocks for one barrier diagonal.

    Per block ``b``: ``W_b = L L'``; the feedback ``U = -K_b s - k_b``
    (``K_b = W_UU^-1 W_Us``), the closed-loop block transition ``Acl_b = A_l - G_l K_b``,
    and ``P[b]``, the cost-to-go Hessian at the block start.
    """

    def __init__(self, groups: list[_Group], sigma: np.ndarray, terminal=None, *,
                 compiled: bool | None = None, terminal_root: np.ndarray | None = None):
        self.groups = groups
        steps, m = sigma.shape
        n = groups[0].T.shape[-2]
        self.steps, self.n, self.m = steps, n, m
        #: True when the compiled kernels (:mod:`r50lib._qp_kernel`) factored and solve.
        self.compiled = _compiled(compiled)
        self._last = None                   # the last solve's (rz, rp, block terms)
        if terminal is not None and terminal_root is None:
            terminal_root = _terminal_root(terminal)
        if self.compiled:
            self._factor_compiled(sigma, terminal_root)
        else:
            self._factor_reference(sigma, terminal_root)

    @property
    def K(self) -> list[np.ndarray]:
        """The block feedback gains ``K_b = W_UU^-1 W_Us``, one (count, m l, n) array per group.

        The compiled path solves without them (:mod:`r50lib._qp_kernel`); they are formed
        here, once, when asked (``F_UU^-1 F_Us`` per block).
        """
        if self._K is None:
            self._K = []
            for FU, Fs, free in zip(self.FU, self.Fs, self.free, strict=True):
                K = np.empty(Fs.shape)
                _kernels().gains(FU, Fs, free, K)
                self._K.append(K)
        return self._K

    def _factor_compiled(self, sigma, terminal_root):
        """The recursion of :meth:`_factor_reference` in the compiled kernel."""
        n, groups, kernels = self.n, self.groups, _kernels()
        nb = sum(grp.count for grp in groups)
        # Per group and block (r50lib._qp_kernel.factor): F_UU packed, F_Us, and the count
        # and indices of the inputs that are not pinned.
        self.FU = [np.empty((grp.count, grp.mu * (grp.mu + 1) // 2)) for grp in groups]
        self.Fs = [np.empty((grp.count, grp.mu, n)) for grp in groups]
        self.free = [np.empty((grp.count, grp.mu + 1), np.int64) for grp in groups]
        self._K = None
        self.P = np.zeros((nb + 1, n, n))
        root = np.zeros((n, n))
        if terminal_root is not None:
            self.P[nb] = terminal_root.T @ terminal_root
            root[...] = terminal_root
        sigma = np.ascontiguousarray(sigma, dtype=float)
        end = nb
        for grp, FU, Fs, free in zip(reversed(groups), reversed(self.FU), reversed(self.Fs),
                                     reversed(self.free), strict=True):
            Phi, Gamma, Hz, tvs, T, C0, tvT = grp.kernel_data()
            W = np.empty((grp.mu + n, grp.mu + n))
            sig = sigma[grp.start:grp.stop].reshape(grp.count, grp.mu)
            P = self.P[end - grp.count:end]
            first = grp.count - 1
            while first >= 0:
                out = kernels.factor(T, C0, tvT, sig, _PINNED, root, first, W, FU, Fs, free, P)
                if out == -1:
                    break
                if out < -1:
                    raise np.linalg.LinAlgError("the condensed Newton matrix is not positive definite")
                k0 = grp.start + out * grp.length
                R = self._semidefinite(W, grp, out, root.T, True, sigma[k0:k0 + grp.length])
                FUU = W[:grp.mu, :grp.mu]
                FU[out] = FUU[np.triu_indices(grp.mu)]       # every input, pinned ones by a pivot
                Fs[out] = W[:grp.mu, grp.mu:]
                free[out] = np.arange(-1, grp.mu)
                free[out, 0] = grp.mu
                P[out] = R.T @ R
                root[...], first = R, out - 1
            end -= grp.count

    def _factor_reference(self, sigma, terminal_root):
        """The recursion with numpy, scipy's BLAS and LAPACK: the reference."""
        groups, n = self.groups, self.n
        order = [(g, i) for g, grp in enumerate(groups) for i in range(grp.count)]
        nb = len(order)
        self.F = [np.empty((grp.count, grp.mu + n, grp.mu + n)) for grp in groups]
        roots = np.zeros((nb + 1, n, n))                 # R_b' R_b = P[b] (upper part of R_b)
        general = {}                                      # blocks whose root is not triangular
        root = None                                       # lower: P[b + 1] = root root'
        if terminal_root is not None:
            general[nb] = terminal_root
            root = general[nb].T
        for b in range(nb - 1, -1, -1):
            g, i = order[b]
            grp = groups[g]
            mu, k0 = grp.mu, grp.start + i * grp.length
            W = self.F[g][i]                         # C order; W.T is LAPACK's matrix
            W[...] = grp.C0 if grp.C0.ndim == 2 else grp.C0[i]
            if root is not None:
                T = grp.T_fortran(i)
                if b + 1 in general:
                    Y = np.asfortranarray(root.T @ T)
                else:                                      # root' T, root lower-triangular
                    Y = blas.dtrmm(1.0, root, T, lower=1, trans_a=1)
                blas.dsyrk(1.0, Y, beta=1.0, c=W.T, trans=1, lower=1, overwrite_c=1)
            W.reshape(-1)[:mu * (mu + n + 1):mu + n + 1] += sigma[k0:k0 + grp.length].ravel()
            _, info = lapack.dpotrf(W.T, lower=1, clean=0, overwrite_a=1)
            if info == 0:
                root = np.asfortranarray(W.T[mu:, mu:])    # L_ss (lower part; LAPACK order)
                roots[b] = W[mu:, mu:]
            elif info > mu:
                general[b] = self._semidefinite(W, grp, i, root, b + 1 in general,
                                                sigma[k0:k0 + grp.length])
                root = general[b].T
            else:
                raise np.linalg.LinAlgError("the condensed Newton matrix is not positive definite")
        roots = np.triu(roots)
        for b, R in general.items():
            roots[b] = R
        self.P = np.swapaxes(roots, 1, 2) @ roots
        self._K, self.Xu = [], []
        self.Acl = np.empty((nb, n, n))
        b0 = 0
        for grp, F in zip(groups, self.F, strict=True):
            mu = grp.mu
            Xu = _inv_upper(np.triu(F[:, :mu, :mu]))      # (L_UU')^-1
            K = Xu @ F[:, :mu, mu:]                       # (L_UU')^-1 L_sU' = W_UU^-1 W_Us
            self.Acl[b0:b0 + grp.count] = grp.AL - grp.GL @ K
            self._K.append(K)
            self.Xu.append(Xu)
            b0 += grp.count
        # Per-block views for the two sequential recurrences of solve().
        self.Acl_rows = list(self.Acl)
        self.Acl_rows_t = list(np.swapaxes(self.Acl, 1, 2))

    @staticmethod
    def _semidefinite(W, grp, i, root, general, sigma_block):
        """Refactor a block whose cost-to-go Hessian is singular (``P`` only semi-definite).

        Returns ``R`` with ``R' R = P`` at the block start (not triangular).
        """
        mu = grp.mu
        T = grp.T if grp.T.ndim == 2 else grp.T[i]
        full = (grp.C0 if grp.C0.ndim == 2 else grp.C0[i]).copy()
        if root is not None:
            Y = root.T @ T if general else np.tril(root).T @ T
            full += Y.T @ Y
        full[range(mu), range(mu)] += sigma_block.ravel()
        try:
            L = np.linalg.cholesky(full[:mu, :mu])
        except np.linalg.LinAlgError:
            raise np.linalg.LinAlgError("the condensed Newton matrix is not positive definite") from None
        B = np.linalg.solve(L, full[:mu, mu:])             # L_sU'
        R = _psd_root(full[mu:, mu:] - B.T @ B)
        W[:mu, :mu] = L.T
        W[:mu, mu:] = B
        return R

    def solve(self, rz: np.ndarray, ru: np.ndarray, rp: np.ndarray):
        """Solve the Newton LQ problem.

        ``min sum_k 1/2 dz_{k+1}' Hz_k dz_{k+1} + rz_k' dz_{k+1} + 1/2 du_k' (Hu_k + Sigma_k) du_k
        + ru_k' du_k`` (plus ``1/2 dz_N' H_N dz_N`` with the factorization's terminal
        Hessian) subject to ``dz_{k+1} = Phi_k dz_k + Gamma_k du_k + rp_k``, ``dz_0 = 0``.

        Parameters
        ----------
        rz : (N, n) numpy.ndarray
            Linear cost on dz_1..dz_N.
        ru : (N, m) numpy.ndarray
        rp : (N, n) numpy.ndarray

        Returns
        -------
        dz : (N + 1, n), du : (N, m), dlam : (N + 1, n)
        """
        rz, rp = (np.ascontiguousarray(a, dtype=float) for a in (rz, rp))
        self._last = (rz, rp, self._terms(rz, rp) if self.compiled else None)
        return self.resolve(ru)

    def resolve(self, ru: np.ndarray):
        """:meth:`solve` again with the last call's ``rz`` and ``rp`` and a new ``ru``.

        The compiled path reuses the within-block terms of that right-hand side (the
        residuals propagated inside every block and the adjoint recursion over them), so
        only the block recursion and the forward pass run again.
        """
        if self._last is None:
            raise ValueError("resolve needs an earlier solve of this factorization")
        rz, rp, terms = self._last
        if not self.compiled:
            return self._solve_reference(rz, ru, rp)
        return self._solve_compiled(rz, np.ascontiguousarray(ru, dtype=float), rp, terms)

    def _terms(self, rz, rp):
        """The block terms ``(qU, qs, rho_end)`` of ``(rz, rp)``, per group
        (:func:`r50lib._qp_kernel.terms`)."""
        n, kernels, out = self.n, _kernels(), []
        for grp in self.groups:
            Phi, Gamma, Hz, tvs, _, _, _ = grp.kernel_data()
            qU, qs, ends = np.empty((grp.count, grp.mu)), np.empty((grp.count, n)), np.empty((grp.count, n))
            if any(tvs):
                kernels.terms(Phi, Gamma, Hz, tvs, grp.start, grp.length, rz, rp, qU, qs, ends)
            else:
                kernels.terms_shared(Phi[0, 0], Gamma[0, 0], Hz[0, 0], grp.start, grp.length, rz, rp,
                                     qU, qs, ends)
            out.append((qU, qs, ends))
        return out

    def _solve_compiled(self, rz, ru, rp, terms):
        """The two passes of :meth:`_solve_reference` in the compiled kernels, from the block
        terms of ``(rz, rp)``."""
        n, m, steps, kernels = self.n, self.m, self.steps, _kernels()
        nb = self.P.shape[0] - 1
        p = np.zeros((nb + 1, n))
        Ys, firsts = [None] * len(self.groups), []
        b0 = nb
        for g in range(len(self.groups) - 1, -1, -1):
            grp = self.groups[g]
            b0 -= grp.count
            _, _, _, _, T, _, tvT = grp.kernel_data()
            Ys[g] = np.empty((grp.count, grp.mu))
            kernels.backward(T, tvT, self.FU[g], self.Fs[g], self.free[g], grp.start, ru, self.P, p,
                             b0, *terms[g], Ys[g])
            firsts.append(b0)
        s = np.zeros((nb + 1, n))
        dz = np.zeros((steps + 1, n))
        du = np.empty((steps, m))
        dlam = np.zeros((steps + 1, n))
        for g, b0 in zip(range(len(self.groups)), reversed(firsts), strict=True):
            grp = self.groups[g]
            Phi, Gamma, Hz, tvs, T, _, tvT = grp.kernel_data()
            ends = terms[g][2]
            if any(tvs) or tvT:
                kernels.forward(Phi, Gamma, Hz, tvs, T, tvT, self.FU[g], self.Fs[g], self.free[g],
                                grp.start, grp.length, rz, rp, self.P, p, b0, Ys[g], ends, s, dz, du,
                                dlam)
            else:
                kernels.forward_shared(Phi[0, 0], Gamma[0, 0], Hz[0, 0], T, self.FU[g], self.Fs[g],
                                       self.free[g], grp.start, grp.length, rz, rp, self.P, p, b0,
                                       Ys[g], ends, s, dz, du, dlam)
        dlam[0] = p[0]
        return dz, du, dlam

    def _solve_reference(self, rz, ru, rp):
        """:meth:`solve` with numpy: the reference."""
        n, m, steps = self.n, self.m, self.steps
        nb = self.Acl.shape[0]
        # Batched over blocks: the propagated residuals rho, the block's linear terms and
        # the affine part e_b of the cost-to-go gradient recursion.
        e = np.empty((nb, n))
        rho_end = np.empty((nb, n))
        rhos, qUs = [], []
        b0 = 0
        for grp, K in zip(self.groups, self.K, strict=True):
            r = grp.rows(rp, n)
            rho = grp.forward(r)
            a, qs = grp.adjoint(_mv(grp.Hz, rho) + grp.rows(rz, n))
            qU = (_mtv(grp.Gamma, a) + grp.rows(ru, m)).reshape(grp.count, grp.mu)
            e[b0:b0 + grp.count] = qs - np.einsum("cun,cu->cn", K, qU)
            rho_end[b0:b0 + grp.count] = rho[:, -1]
            rhos.append(r)
            qUs.append(qU)
            b0 += grp.count
        pr = np.einsum("bij,bj->bi", self.P[1:], rho_end)
        # Backward: p_b = Acl_b' (P_{b+1} rho_b + p_{b+1}) + e_b (one product per block).
        p = _recurrence(self.Acl_rows_t, list(np.einsum("bij,bi->bj", self.Acl, pr) + e), n,
                        backward=True)
        v = pr + p[1:]                                   # gradient of the next cost-to-go
        # Feedforward k_b = W_UU^-1 (qU_b + G_l' v_b) and the forward pass.
        ks = []
        offset = np.empty((nb, n))
        b0 = 0
        for grp, Xu, qU in zip(self.groups, self.Xu, qUs, strict=True):
            sl = slice(b0, b0 + grp.count)
            rhs = qU + _mtv(grp.GL, v[sl])
            k = np.matmul(Xu, np.matmul(rhs[:, None, :], Xu)[:, 0, :, None])[..., 0]
            offset[sl] = rho_end[sl] - _mv(grp.GL, k)
            ks.append(k)
            b0 += grp.count
        s = _recurrence(self.Acl_rows, list(offset), n, backward=False)
        du = np.empty((steps, m))
        dz = np.zeros((steps + 1, n))
        dlam = np.zeros((steps + 1, n))
        b0 = 0
        for grp, K, k, r in zip(self.groups, self.K, ks, rhos, strict=True):
            sl = slice(b0, b0 + grp.count)
            U = -(np.einsum("cun,cn->cu", K, s[sl]) + k).reshape(grp.count, grp.length, m)
            du[grp.start:grp.stop] = U.reshape(-1, m)
            zg = grp.forward(r, s[sl], U)
            dz[grp.start + 1:grp.stop + 1] = zg.reshape(-1, n)
            # Costate: the next block's cost-to-go gradient at the block end, then the
            # adjoint recursion inside the block (short, so stable).
            nxt = np.einsum("cab,cb->ca", self.P[b0 + 1:b0 + 1 + grp.count], s[b0 + 1:b0 + 1 + grp.count])
            nxt += p[b0 + 1:b0 + 1 + grp.count]
            lam, _ = grp.adjoint(_mv(grp.Hz, zg) + grp.rows(rz, n), end=nxt)
            dlam[grp.start + 1:grp.stop + 1] = lam.reshape(-1, n)
            b0 += grp.count
        dlam[0] = p[0]
        return dz, du, dlam


# --- optimality measures --------------------------------------------------------------

def projected_residual(problem: BoxLQ, u: np.ndarray, lam: np.ndarray) -> float:
    """``max_k |u_k - clip(u_k - D_k^-1 (H_u,k u_k + Gamma_k' lam_{k+1}))|``, ``D_k = diag(H_u,k)``.

    For diagonal ``H_u`` this is ``max_k |u_k - clip(-H_u^-1 Gamma' lam_{k+1})|``, the
    violation of eq. (56). For any ``H_u`` it is zero exactly at the optimum (a projected
    gradient step with a positive diagonal scaling is a valid optimality measure; a full
    ``H_u^-1`` scaling is not).
    """
    grad = _mv(problem.Hu, u) + _mtv(problem.Gamma, lam[1:])
    scale = np.diagonal(problem.Hu, axis1=-2, axis2=-1)
    return box_residual(u, grad, scale, problem.lower, problem.upper)


def box_residual(u: np.ndarray, grad: np.ndarray, scale: np.ndarray, lower, upper) -> float:
    """``max |u - clip(u - grad / scale, lower, upper)|``: zero exactly at a box optimum.

    Parameters
    ----------
    u, grad : (N, m) numpy.ndarray
        Inputs and the gradient of the cost with respect to them.
    scale : (m,) or (N, m) numpy.ndarray
        Positive diagonal scaling (e.g. ``diag(R)``).
    lower, upper : (m,) or (N, m) array_like
        The box.
    """
    return float(np.max(np.abs(u - np.clip(u - grad / scale, lower, upper)), initial=0.0))


def _terminal_hessian(problem: BoxLQ) -> np.ndarray | None:
    return None if problem.terminal is None else problem.terminal[0]


def _first(M):
    return M if M.ndim == 2 else M[0]


def _residuals(problem: BoxLQ, u, z, lam, wl, wu):
    """``(r_u, r_z, r_p, g_u, g_z)``: the residuals of the optimality conditions in ``u``, ``z``
    and the dynamics, and the gradients ``g_u = H_u u + Gamma' lam`` and ``g_z = H_z z + h``
    they are made from (the projected residual and the dual scale of :func:`_kkt_residual`)."""
    g_u = _mv(problem.Hu, u) + _mtv(problem.Gamma, lam[1:])
    r_u = g_u - wl + wu
    g_z = _mv(problem.Hz, z[1:]) + problem.hz
    r_z = g_z - lam[1:]
    r_z[:-1] += _mtv(_tail(problem.Phi), lam[2:])
    if problem.terminal is not None:
        HN, hN = problem.terminal
        r_z[-1] += HN @ z[-1] + hN
    r_p = _mv(problem.Phi, z[:-1]) + _mv(problem.Gamma, u) - z[1:]
    if problem.offset is not None:
        r_p += problem.offset
    return r_u, r_z, r_p, g_u, g_z


def _optimality(problem: BoxLQ, u, z, lam, wl, wu, compiled: bool, arrays=None):
    """``(residuals, res)``: :func:`_residuals` and :func:`_kkt_residual` at ``(u, z)``, the
    multipliers ``wl, wu`` (N, m) or 0.0; in one compiled call
    (:func:`r50lib._qp_kernel.residuals`, with the problem's :func:`_kernel_problem`
    ``arrays`` when they are given) or with numpy, the reference."""
    if not compiled:
        residuals = _residuals(problem, u, z, lam, wl, wu)
        return residuals, _kkt_residual(problem, u, z, residuals)
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    out = tuple(np.empty((N, k)) for k in (m, n, n, m, n))
    no_duals = np.zeros((1, m))
    res = _kernels().residuals(
        *(_kernel_problem(problem) if arrays is None else arrays),
        *(np.ascontiguousarray(a, dtype=float) for a in (u, z, lam)),
        no_duals if np.isscalar(wl) else wl, no_duals if np.isscalar(wu) else wu, *out)
    return out, float(res)


def _kernel_setup(problem: BoxLQ, groups, root) -> tuple:
    """``(arrays, first, second, root)``: the problem as the compiled solver takes it
    (:func:`r50lib._qp_kernel.active_set`, :func:`r50lib._qp_kernel.interior_step`): its
    :func:`_kernel_problem` arrays, its one or two groups of blocks (``second`` with no blocks
    when there is one) and the terminal Hessian's root (zero for none)."""
    first = groups[0].kernel_group()
    second = groups[1].kernel_group() if len(groups) > 1 else (*first[:-1], 0)
    n = problem.Gamma.shape[-2]
    return (_kernel_problem(problem), first, second,
            np.zeros((n, n)) if root is None else np.ascontiguousarray(root, dtype=float))


def _kernel_problem(problem: BoxLQ) -> tuple:
    """The problem's arrays as :func:`r50lib._qp_kernel.residuals` takes them: ``(Phi, Gamma,
    Hz, Hu, hz, HN, hN, offset, lower, upper)``, every stage array with one entry per stage or
    one shared (a first axis of length 1), zero for no terminal cost or offset."""
    n, m = problem.Gamma.shape[-2:]
    if problem.terminal is None:
        HN, hN = np.zeros((n, n)), np.zeros(n)
    else:
        HN, hN = problem.terminal
    stages = (np.ascontiguousarray(M[None] if M.ndim == 2 else M, dtype=float)
              for M in (problem.Phi, problem.Gamma, problem.Hz, problem.Hu))
    return (*stages, problem.hz, HN, hN, np.zeros((1, n)) if problem.offset is None else problem.offset,
            *(b[None] if b.ndim == 1 else b for b in (problem.lower, problem.upper)))


def _kkt_residual(problem: BoxLQ, u, z, residuals) -> float:
    """The convergence measure of :func:`solve` (primal and dual scaled, projected in u's
    units: :func:`projected_residual`) from :func:`_residuals` at ``(u, z)``."""
    _, r_z, r_p, g_u, g_z = residuals
    scale_p = 1.0 + float(np.max(np.abs(z)))
    scale_d = 1.0 + float(np.max(np.abs(g_z)))
    projected = box_residual(u, g_u, np.diagonal(problem.Hu, axis1=-2, axis2=-1), problem.lower,
                             problem.upper)
    return max(float(np.max(np.abs(r_p))) / scale_p, float(np.max(np.abs(r_z))) / scale_d, projected)


# --- the interior point and the active-set steps ----------------------------------------

#: Cold start: the initial inputs keep this fraction of the box width from each bound.
_MARGIN = 0.05
#: Warm start: the same for a shifted previous solution, and the floor of its duals
#: relative to their largest value.
_WARM_MARGIN = 0.01
#: Fraction of the step to the boundary of the positive orthant that is taken.
_TO_BOUNDARY = 0.995
#: Mehrotra's second-order correction is used only after an affine step this long.
_SECOND_ORDER_MIN_STEP = 0.1
#: Active-set steps are tried once the KKT residual is below this and the active set
#: predicted by the interior point has settled (at most this fraction of its entries
#: changed in the last iteration), at most this many steps per attempt.
_POLISH_BELOW = 0.1
_SETTLED = 0.01
_ACTIVE_SET_STEPS = 3
#: Active-set steps tried first from a warm start's active set.
_WARM_STEPS = 5
#: Barrier diagonal that pins an input of an active-set step (a Cholesky pivot this
#: large decouples it exactly, in double precision, for any weight below ~1e40).
_PINNED = 1e100


def _direction(fac, residuals, point, targets, again: bool = False):
    """Newton direction; ``targets`` are the complementarity residuals ``s w - sigma mu``.

    ``again``: the last direction of ``fac`` had the same ``residuals`` (only the targets
    changed, which enter the input part of the right-hand side: :meth:`Factorization.resolve`).
    """
    r_u, r_z, r_p = residuals[:3]
    sl, su, wl, wu = point
    c_l, c_u = targets
    ru = r_u + c_l / sl - c_u / su
    dz, du, dlam = fac.resolve(ru) if again else fac.solve(r_z, ru, r_p)
    dwl = -(c_l + wl * du) / sl
    dwu = -(c_u - wu * du) / su
    return dz, du, dlam, dwl, dwu


def _step_length(pairs) -> float:
    """Largest ``a <= 1`` keeping every ``v + a dv > 0`` (``v > 0``): ``1 / max(1, -dv/v)``."""
    worst = max(float(np.max(-dv / v, initial=0.0)) for v, dv in pairs)
    return 1.0 / max(1.0, worst)


def _track(problem: BoxLQ, fac: Factorization, u_ref, z_ref, lower, upper):
    """Clipped closed-loop tracking of ``(u_ref, z_ref)`` with the block feedback of ``fac``.

    Block by block ``U_b = clip(U_ref,b - K_b (s_b - s_ref,b))`` and the exact dynamics:
    a trajectory that obeys the dynamics with every input inside ``[lower, upper]``.
    """
    n, m = fac.n, fac.m
    u = np.empty_like(u_ref)
    z = np.empty_like(z_ref)
    z[0] = problem.z0
    for grp, K in zip(fac.groups, fac.K, strict=True):
        length = grp.length
        r = (np.zeros((grp.count, length, n)) if problem.offset is None
             else grp.rows(problem.offset, n))
        drift = grp.forward(r)[:, -1]                       # the offsets over each block
        lo = np.broadcast_to(lower, u.shape)[grp.start:grp.stop].reshape(grp.count, grp.mu)
        hi = np.broadcast_to(upper, u.shape)[grp.start:grp.stop].reshape(grp.count, grp.mu)
        U_ref = u_ref[grp.start:grp.stop].reshape(grp.count, grp.mu)
        for i in range(grp.count):
            k0 = grp.start + i * length
            s = z[k0]
            U = np.clip(U_ref[i] - K[i] @ (s - z_ref[k0]), lo[i], hi[i])
            u[k0:k0 + length] = U.reshape(length, m)
            GL, AL = (grp.GL, grp.AL) if grp.T.ndim == 2 else (grp.GL[i], grp.AL[i])
            z[k0 + length] = GL @ U + AL @ s + drift[i]
        starts = z[grp.start:grp.stop:length].copy()
        states = grp.forward(r, starts, u[grp.start:grp.stop].reshape(grp.count, length, m))
        z[grp.start + 1:grp.stop + 1] = states.reshape(-1, n)
    return u, z


def _starting_point(problem: BoxLQ, fac: Factorization):
    """Cold start: a primal-feasible interior point near the unconstrained optimum.

    The unconstrained optimum (``fac`` has no barrier) is split into its response to
    ``z_0`` and the offsets and its cost-driven part; the latter is scaled by the
    largest ``theta <= 1`` that keeps the sum inside the box (with a margin), and the
    result is tracked in closed loop with the inputs clipped inside the box
    (:func:`_track`). The bound multipliers start at the level that makes the initial
    complementarity gap equal the cost gap between that point and the unconstrained
    optimum (a lower bound).
    """
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    lo, hi = problem.lower, problem.upper
    width = hi - lo
    inner_lo, inner_hi = lo + _MARGIN * width, hi - _MARGIN * width
    rp = np.zeros((N, n)) if problem.offset is None else problem.offset.copy()
    rp[0] += _first(problem.Phi) @ problem.z0
    zA, uA, lamA = fac.solve(np.zeros((N, n)), np.zeros((N, m)), rp)
    rz = problem.hz.copy()
    if problem.terminal is not None:
        rz[-1] += problem.terminal[1]
    zB, uB, lamB = fac.solve(rz, np.zeros((N, m)), np.zeros((N, n)))
    zA[0] = problem.z0
    base = np.clip(uA, inner_lo, inner_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(uB > 0, (inner_hi - base) / uB, np.where(uB < 0, (inner_lo - base) / uB, np.inf))
    theta = float(np.clip(np.min(room, initial=np.inf), 0.0, 1.0))
    u, z = _track(problem, fac, uA + theta * uB, zA + theta * zB, inner_lo, inner_hi)
    gap = max(problem.objective(z, u) - problem.objective(zA + zB, uA + uB), 0.0) / (2 * N * m)
    w0 = max(1.0, 2.0 * gap / float(np.mean(width)))
    return u, z, lamA + lamB, np.full((N, m), w0), np.full((N, m), w0)


def _warm_point(problem: BoxLQ, warm: BoxLQSolution):
    """A warm solution pushed inside the box, with its duals floored."""
    width = problem.upper - problem.lower
    u = np.clip(warm.u, problem.lower + _WARM_MARGIN * width, problem.upper - _WARM_MARGIN * width)
    z, lam = warm.z.copy(), warm.lam.copy()
    z[0] = problem.z0
    wl, wu = warm.w_lower.copy(), warm.w_upper.copy()
    floor = _WARM_MARGIN * max(1.0, float(np.max(wl)), float(np.max(wu)))
    np.maximum(wl, floor, out=wl)
    np.maximum(wu, floor, out=wu)
    return u, z, lam, wl, wu


def _classify(problem: BoxLQ, u, wl, wu):
    """The active set predicted by multipliers: ``clip(u - (w_l - w_u) / D)`` on a bound."""
    g = (wl - wu) / np.diagonal(problem.Hu, axis1=-2, axis2=-1)
    return g > u - problem.lower, -g > problem.upper - u


def _active_set_steps(problem: BoxLQ, groups, low, up, u, z, lam, tol: float, budget: int,
                      cautious: bool = False, compiled: bool = False, root=None, kernel=None):
    """Primal-dual active-set steps from the active set ``(low, up)``.

    Each step pins the active inputs at their bounds, solves the remaining
    equality-constrained LQ problem exactly (one factorization) and re-classifies the
    inputs by the sign of their multiplier (pinned ones) or their bound violation (free
    ones). Returns
    ``(point, steps)`` with ``point = (u, z, lam, w_lower, w_upper, residual)`` once the
    KKT residual is <= tol, or ``(None, steps)`` after ``budget`` steps or a repeated
    active set. ``compiled``: all steps in one compiled call
    (:func:`r50lib._qp_kernel.active_set`, with the problem's :func:`_kernel_setup`
    ``kernel``), except where a block's cost-to-go Hessian is only semi-definite, which
    this reference handles (with the compiled factorization).
    """
    if compiled:
        arrays, first, second, root0 = _kernel_setup(problem, groups, root) if kernel is None else kernel
        code, steps, res, *point = _kernels().active_set(
            *arrays, first, second, root0, _PINNED, low, up, np.ascontiguousarray(u, dtype=float),
            np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(lam, dtype=float),
            float(tol), int(budget), bool(cautious))
        if code == 1:
            return (*point, float(res)), steps
        if code == 0:
            return None, steps
    lo, hi = problem.lower, problem.upper
    scale = np.diagonal(problem.Hu, axis1=-2, axis2=-1)
    HN = _terminal_hessian(problem)
    seen = set()
    inside = residuals = None
    for step in range(1, budget + 1):
        fixed = low | up
        pinned = np.where(low, lo, np.where(up, hi, u))
        if inside is None or not (pinned == inside).all():
            residuals, _ = _optimality(problem, pinned, z, lam, 0.0, 0.0, compiled,
                                       None if kernel is None else kernel[0])
        # else the last step's residuals are those at the pinned inputs (the usual case: a
        # switch of bounds by the classical rule is the exception)
        r_u, r_z, r_p = residuals[:3]
        r_u[fixed] = 0.0
        dz, du, dlam = Factorization(groups, np.where(fixed, _PINNED, 0.0), HN, compiled=compiled,
                                     terminal_root=root).solve(r_z, r_u, r_p)
        u = np.where(fixed, pinned, pinned + du)
        z, lam = z + dz, lam + dlam
        inside = np.minimum(np.maximum(u, lo), hi)
        residuals, res = _optimality(problem, inside, z, lam, 0.0, 0.0, compiled,
                                     None if kernel is None else kernel[0])
        grad = (residuals[3] if (u == inside).all()
                else _mv(problem.Hu, u) + _mtv(problem.Gamma, lam[1:]))
        if res <= tol:
            wl = np.where(low, np.maximum(grad, 0.0), 0.0)
            wu = np.where(up, np.maximum(-grad, 0.0), 0.0)
            return (inside, z, lam, wl, wu, res), step
        if cautious:
            # A pinned input stays pinned while its multiplier has the right sign, else
            # it is released; a free input is pinned at a bound it violates.
            new_low = np.where(low, grad >= 0.0, ~fixed & (u < lo))
            new_up = np.where(up, grad <= 0.0, ~fixed & (u > hi))
        else:
            # The classical rule clip(u - grad / D): a pinned input can move to the
            # other bound at once (faster from the interior point, riskier from afar).
            trial = u - np.where(fixed, grad, 0.0) / scale
            new_low, new_up = trial < lo, trial > hi
        key = new_low.tobytes() + new_up.tobytes()
        if key in seen or (np.array_equal(new_low, low) and np.array_equal(new_up, up)):
            return None, step
        seen.add(key)
        low, up = new_low, new_up
    return None, budget


def _interior_step(groups, HN, root, residuals, point, compiled: bool = False, kernel=None):
    """One iteration of the interior point, in place: Mehrotra's predictor and corrector
    from the ``residuals`` (:func:`_optimality`) at ``point = (u, s_l, s_u, w_l, w_u, z,
    lam)``, each a Newton direction of the one factorization for the barrier diagonal
    ``w_l / s_l + w_u / s_u``, and the step. ``compiled``: in one compiled call
    (:func:`r50lib._qp_kernel.interior_step`, with the problem's :func:`_kernel_setup`
    ``kernel``), except where a block's cost-to-go Hessian is only semi-definite, which
    this reference handles (with the compiled factorization)."""
    u, sl, su, wl, wu, z, lam = point
    if compiled and _kernels().interior_step(*kernel[1:], *residuals[:3], *point, _PINNED,
                                             _TO_BOUNDARY, _SECOND_ORDER_MIN_STEP) == -1:
        return
    n_c = 2 * u.size
    mu = (np.sum(sl * wl) + np.sum(su * wu)) / n_c
    fac = Factorization(groups, wl / sl + wu / su, HN, compiled=compiled, terminal_root=root)
    slacks = (sl, su, wl, wu)
    # Predictor (affine scaling) ...
    _, du, _, dwl, dwu = _direction(fac, residuals, slacks, (sl * wl, su * wu))
    a = _step_length(((sl, du), (su, -du), (wl, dwl), (wu, dwu)))
    mu_aff = (np.sum((sl + a * du) * (wl + a * dwl)) + np.sum((su - a * du) * (wu + a * dwu))) / n_c
    sigma = (mu_aff / mu) ** 3
    # ... then the corrector, with centring and the second-order term. After a poor
    # predictor (short affine step) the second-order term is unreliable and can make the
    # iterates swing an input from bound to bound: drop it then.
    second = 1.0 if a >= _SECOND_ORDER_MIN_STEP else 0.0
    dz, du, dlam, dwl, dwu = _direction(fac, residuals, slacks,
                                        (sl * wl + second * du * dwl - sigma * mu,
                                         su * wu - second * du * dwu - sigma * mu), again=True)
    a = min(1.0, _TO_BOUNDARY * _step_length(((sl, du), (su, -du), (wl, dwl), (wu, dwu))))
    u += a * du
    sl += a * du
    su -= a * du
    z += a * dz
    lam += a * dlam
    wl += a * dwl
    wu += a * dwu


def solve(problem: BoxLQ, tol: float = 1e-6, max_iter: int = 100, *, block: int | None = None,
          warm: BoxLQSolution | None = None, condenser: Condenser | None = None,
          warn: bool = True, compiled: bool | None = None) -> BoxLQSolution:
    """Solve a :class:`BoxLQ` by Mehrotra's predictor-corrector interior point method.

    Parameters
    ----------
    problem : BoxLQ
    tol : float
        Stop when the projected residual (:func:`projected_residual`, in the units of
        u) and the primal and dual residuals of the dynamics, scaled by
        ``1 + max|z|`` and ``1 + max|H_z z + h|``, are all <= tol.
    max_iter : int
        Newton systems allowed (interior-point iterations, each one factorization and
        two solves, plus active-set steps, each one factorization and one solve).
    block : int, optional
        Stages per condensed block (speed only; the answer does not depend on it);
        default :data:`BLOCK_INVARIANT` or :data:`BLOCK_VARYING`.
    warm : BoxLQSolution, optional
        A solution of a problem with the same N (e.g. the previous window moved on by
        :func:`shift`): its active set is tried first, then it is the interior point's
        starting point after being pushed inside the box.
    condenser : Condenser, optional
        The precomputed blocks of an earlier call with the same stage matrices
        (``Phi, Gamma, Hz, Hu``; for a time-invariant model, any N).
    warn : bool
        Warn (:class:`ConvergenceWarning`) when the tolerance is not reached.
    compiled : bool, optional
        Run the block recursion in the compiled kernels (:mod:`r50lib._qp_kernel`, numba)
        or, False, in the NumPy reference implementation; both give the same answer to
        rounding. By default the kernels when numba is available (else the reference
        path, with a warning once per process that it is slower).

    Returns
    -------
    BoxLQSolution
        ``converged`` is False when ``max_iter`` was reached first; the result is
        then not the optimum.

    Raises
    ------
    ValueError
        For a bad ``tol``, ``max_iter``, ``warm``, ``condenser`` or ``compiled`` (before any
        work).
    """
    start = time.perf_counter()
    compiled = _compiled(compiled)
    if not (isinstance(tol, float | int) and np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ValueError(f"max_iter must be an integer >= 0, got {max_iter!r}")
    N, m = problem.steps, problem.Gamma.shape[-1]
    if condenser is None:
        condenser = Condenser.for_problem(problem, block)
    else:
        condenser.check(problem)
    if warm is not None and warm.u.shape != (N, m):
        raise ValueError(f"warm must be a solution with {N} stages of {m} inputs, "
                         f"got inputs of shape {warm.u.shape}")
    groups = condenser._groups(N)
    HN = _terminal_hessian(problem)
    root = None if HN is None else _terminal_root(HN)    # the terminal cost-to-go, once
    kernel = _kernel_setup(problem, groups, root) if compiled else None
    lo, hi = problem.lower, problem.upper
    it, converged, found = 0, False, None
    if warm is not None:
        z = warm.z.copy()
        z[0] = problem.z0
        found, it = _active_set_steps(problem, groups, *_classify(problem, warm.u, warm.w_lower,
                                                                     warm.w_upper),
                                      warm.u, z, warm.lam, tol, min(_WARM_STEPS, max_iter),
                                      cautious=True, compiled=compiled, root=root, kernel=kernel)
        if found is None:
            u, z, lam, wl, wu = _warm_point(problem, warm)
    else:
        u, z, lam, wl, wu = _starting_point(problem, Factorization(groups, np.zeros((N, m)), HN,
                                                                   compiled=compiled, terminal_root=root))
    if found is None:
        # The slacks are carried (not recomputed from u): near a bound u - lower loses
        # every digit, while the updates below keep them strictly positive.
        sl, su = u - lo, hi - u
        res, previous, tried = np.inf, None, np.zeros(0, bool)
        while True:
            residuals, res = _optimality(problem, u, z, lam, wl, wu, compiled,
                                         None if kernel is None else kernel[0])
            if res <= tol:
                converged = True
                break
            if it >= max_iter:
                break
            low, up = _classify(problem, u, wl, wu)
            key = np.concatenate([low.ravel(), up.ravel()])
            settled = (res <= _POLISH_BELOW and previous is not None
                       and np.count_nonzero(key != previous) <= _SETTLED * np.count_nonzero(key))
            if settled and not np.array_equal(key, tried):
                tried = key
                found, used = _active_set_steps(problem, groups, low, up, u, z, lam, tol,
                                                min(_ACTIVE_SET_STEPS, max_iter - it),
                                                compiled=compiled, root=root, kernel=kernel)
                it += used
                if found is not None or it >= max_iter:
                    break
            previous = key
            it += 1
            _interior_step(groups, HN, root, residuals, (u, sl, su, wl, wu, z, lam), compiled,
                           kernel)
        # The iterates stay strictly inside the box up to rounding (u and its slacks are
        # updated separately); remove any last-digit excursion.
        np.clip(u, lo, hi, out=u)
    if found is not None:
        u, z, lam, wl, wu, res = found
        converged = True
    if not converged and warn:
        warnings.warn(f"the box-constrained LQ solve stopped after {it} iterations with KKT "
                      f"residual {res:.2e} > tol = {tol:.1e}: the result is not the optimum",
                      ConvergenceWarning, stacklevel=2)
    return BoxLQSolution(u=u, z=z, lam=lam, w_lower=wl, w_upper=wu, iterations=it,
                         converged=converged, residual=float(res),
                         solve_time=time.perf_counter() - start)


def shift(solution: BoxLQSolution, problem: BoxLQ) -> BoxLQSolution:
    """A solution moved on by one stage: the warm start of the next receding-horizon window.

    Parameters
    ----------
    solution : BoxLQSolution
        The solution of the window starting at stage k (N stages).
    problem : BoxLQ
        The window starting at stage k + 1: with N stages (the last input, costate and
        multipliers are repeated and the state propagated by ``problem``'s last stage)
        or N - 1 stages (a window that shrinks at the end of a reference).

    Returns
    -------
    BoxLQSolution
        ``iterations`` and ``solve_time`` are zero.
    """
    steps = solution.u.shape[0]
    if problem.steps not in (steps, steps - 1) or steps < 2:
        raise ValueError(f"problem must have {steps} or {steps - 1} stages (the shifted window), "
                         f"got {problem.steps}")
    u, z, lam = solution.u[1:], solution.z[1:], solution.lam[1:]
    wl, wu = solution.w_lower[1:], solution.w_upper[1:]
    if problem.steps == steps:
        last = problem.steps - 1
        Phi = problem.Phi if problem.Phi.ndim == 2 else problem.Phi[last]
        Gamma = problem.Gamma if problem.Gamma.ndim == 2 else problem.Gamma[last]
        # each repeated at its end, the state propagated instead
        u, z, lam, wl, wu = (np.concatenate((a, a[-1:])) for a in (u, z, lam, wl, wu))
        z[-1] = Phi @ z[-2] + Gamma @ u[-1]
        if problem.offset is not None:
            z[-1] += problem.offset[last]
    return BoxLQSolution(u=u, z=z, lam=lam, w_lower=wl, w_upper=wu, iterations=0,
                         converged=solution.converged, residual=solution.residual, solve_time=0.0)
