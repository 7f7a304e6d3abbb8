"""Compiled time-varying Riccati recursion of the preview LQ solution, and its rollout, with numba.

The backward recursion of :func:`r50lib.lq.preview_lq` (its module docstring gives the
problem) runs here as one compiled loop over the stages, so that a stage costs its
arithmetic and no Python-level call: from the cost-to-go ``(P_k+1, s_k+1)`` of stage
``k + 1`` and the linearization ``(Phi_k, Gamma_k, w_k)``,

    m_k = P_k+1 w_k + s_k+1,
    (R + Gamma_k' P_k+1 Gamma_k) [K_k, -u_ff_k] = [Gamma_k' P_k+1 Phi_k, Gamma_k' m_k],
    s_k = (Phi_k - Gamma_k K_k)' m_k,
    P_k = sym(Q + Phi_k' P_k+1 (Phi_k - Gamma_k K_k)),

``sym(M) = (M + M') / 2``; the small system by Cholesky (``R`` is positive definite,
``Gamma' P Gamma`` semidefinite), the products as plain loops (at 17 states and 4 inputs
as fast as calls into BLAS, and compiled in less than half the time). The NumPy loop of
:func:`r50lib.lq.preview_lq` stays the reference: the tests require the two to agree to
1e-12 relative. The module holds one concept, that recursion compiled, and the probe that
says whether it runs here.

:mod:`r50lib.lq` imports this module at its first solution that may run compiled, when
numba loads (:func:`r50lib._numba.load`), and uses it when :func:`probe` passes; otherwise
the preview LQ solution says once that it runs on the slower reference path.
"""

from __future__ import annotations

import math

import numpy as np

from . import _numba

__all__ = ["probe", "backward", "rollout"]

_jit = _numba.jit


@_jit
def _product(A, B, out, transpose):
    """``out = A B``, or ``A' B`` with ``transpose``: (r, c) from 2-D arrays."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = 0.0
    if transpose:
        for c in range(A.shape[0]):
            for i in range(out.shape[0]):
                a = A[c, i]
                for j in range(out.shape[1]):
                    out[i, j] += a * B[c, j]
    else:
        for i in range(out.shape[0]):
            for c in range(A.shape[1]):
                a = A[i, c]
                for j in range(out.shape[1]):
                    out[i, j] += a * B[c, j]


@_jit
def backward(Phi, Gamma, w, Q, R, K, u_ff, P, s):
    """The recursion (module docstring) for ``k = n - 1, ..., 0``, in place.

    ``Phi`` (n + 1, nx, nx), ``Gamma`` (n + 1, nx, nu), ``w`` (n, nx), ``Q`` (nx, nx),
    ``R`` (nu, nu): C-contiguous floats. ``P`` (n + 1, nx, nx) and ``s`` (n + 1, nx) hold
    the last stage's ``P_n, s_n`` on entry; the recursion fills the others, and ``K``
    (n, nu, nx) and ``u_ff`` (n, nu).
    """
    n = w.shape[0]
    nx, nu = Gamma.shape[1], Gamma.shape[2]
    PG, m = np.empty((nx, nu)), np.empty(nx)
    S, X, y = np.empty((nu, nu)), np.empty((nu, nx)), np.empty(nu)
    closed, PC, M = np.empty((nx, nx)), np.empty((nx, nx)), np.empty((nx, nx))
    for k in range(n - 1, -1, -1):
        F, G, Pk, sk = Phi[k], Gamma[k], P[k + 1], s[k + 1]
        _product(Pk, G, PG, False)
        for i in range(nx):
            v = sk[i]
            for c in range(nx):
                v += Pk[i, c] * w[k, c]
            m[i] = v
        _product(G, PG, S, True)
        for i in range(nu):
            v = 0.0
            for c in range(nx):
                v += G[c, i] * m[c]
            y[i] = v
            for j in range(nu):
                S[i, j] += R[i, j]
        _product(PG, F, X, True)
        # S = L L' in place (its lower triangle), then [X, y] <- S^-1 [X, y].
        for j in range(nu):
            d = S[j, j]
            for i in range(j):
                d -= S[j, i] * S[j, i]
            d = math.sqrt(d)
            S[j, j] = d
            for i in range(j + 1, nu):
                v = S[i, j]
                for c in range(j):
                    v -= S[i, c] * S[j, c]
                S[i, j] = v / d
        for i in range(nu):
            for c in range(i):
                y[i] -= S[i, c] * y[c]
                for j in range(nx):
                    X[i, j] -= S[i, c] * X[c, j]
            inv = 1.0 / S[i, i]
            y[i] *= inv
            for j in range(nx):
                X[i, j] *= inv
        for i in range(nu - 1, -1, -1):
            for c in range(i + 1, nu):
                y[i] -= S[c, i] * y[c]
                for j in range(nx):
                    X[i, j] -= S[c, i] * X[c, j]
            inv = 1.0 / S[i, i]
            y[i] *= inv
            for j in range(nx):
                X[i, j] *= inv
        for i in range(nu):
            u_ff[k, i] = -y[i]
            for j in range(nx):
                K[k, i, j] = X[i, j]
        _product(G, X, closed, False)
        for i in range(nx):
            for j in range(nx):
                closed[i, j] = F[i, j] - closed[i, j]
        for j in range(nx):
            s[k, j] = 0.0
        for c in range(nx):
            for j in range(nx):
                s[k, j] += closed[c, j] * m[c]
        _product(Pk, closed, PC, False)
        _product(F, PC, M, True)
        Pnew = P[k]
        for i in range(nx):
            for j in range(i, nx):
                Pnew[i, j] = Pnew[j, i] = 0.5 * ((Q[i, j] + M[i, j]) + (Q[j, i] + M[j, i]))


@_jit
def rollout(Phi, Gamma, w, K, u_ff, K_end, x_target, u_target, x0, x, u):
    """The solution rolled out from ``x0`` along its linearization about the target
    (:meth:`r50lib.lq.PreviewLQ.rollout`): ``x`` (n + 1, nx) and ``u`` (n + 1, nu) filled
    with ``u_k = u_target_k + u_ff_k - K_k dx_k`` (``u_n`` with ``K_end`` and no
    feedforward), ``dx_k+1 = Phi_k dx_k + Gamma_k (u_k - u_target_k) + w_k`` and
    ``x_k = x_target_k + dx_k``, ``dx_0 = x0 - x_target_0``."""
    n = w.shape[0]
    nx, nu = Gamma.shape[1], Gamma.shape[2]
    dx, nxt, du = np.empty(nx), np.empty(nx), np.empty(nu)
    for i in range(nx):
        dx[i] = x0[i] - x_target[0, i]
        x[0, i] = x_target[0, i] + dx[i]
    for k in range(n):
        for j in range(nu):
            v = 0.0
            for i in range(nx):
                v += K[k, j, i] * dx[i]
            u[k, j] = u_target[k, j] + u_ff[k, j] - v
            du[j] = u[k, j] - u_target[k, j]
        for i in range(nx):
            a = 0.0
            for c in range(nx):
                a += Phi[k, i, c] * dx[c]
            b = 0.0
            for j in range(nu):
                b += Gamma[k, i, j] * du[j]
            nxt[i] = a + b + w[k, i]
        for i in range(nx):
            dx[i] = nxt[i]
            x[k + 1, i] = x_target[k + 1, i] + dx[i]
    for j in range(nu):
        v = 0.0
        for i in range(nx):
            v += K_end[j, i] * dx[i]
        u[n, j] = u_target[n, j] - v


def probe() -> None:
    """One stage of ``x_k+1 = x_k + u_k + w`` with ``Q = R = 1`` from the discrete ARE of
    ``Phi = Gamma = 1``, ``P_1 = (1 + sqrt 5) / 2``, ``s_1 = 0``: by hand, ``K_0 = P_1 /
    (1 + P_1)``, ``u_ff_0 = -K_0 w``, ``s_0 = (1 - K_0) P_1 w``, ``P_0 = 1 + (1 - K_0) P_1``;
    and that stage rolled out from ``x_0 = 1``."""
    one, w = np.ones((2, 1, 1)), 0.3
    P, s = np.zeros((2, 1, 1)), np.zeros((2, 1))
    P[1, 0, 0] = P1 = 0.5 * (1.0 + math.sqrt(5.0))
    K, u_ff = np.empty((1, 1, 1)), np.empty((1, 1))
    backward(one, one, np.full((1, 1), w), np.eye(1), np.eye(1), K, u_ff, P, s)
    K0 = P1 / (1.0 + P1)
    got = [K[0, 0, 0], u_ff[0, 0], s[0, 0], P[0, 0, 0]]
    if not np.allclose(got, [K0, -K0 * w, (1.0 - K0) * P1 * w, 1.0 + (1.0 - K0) * P1],
                       rtol=1e-12, atol=0.0):
        raise RuntimeError("the probe's one-stage solution is wrong")
    # Rolled out from x0 = 1 about a zero target: u_0 = u_ff_0 - K_0, x_1 = 1 + u_0 + w,
    # u_1 = -K_end x_1.
    x, u = np.empty((2, 1)), np.empty((2, 1))
    rollout(one, one, np.full((1, 1), w), K, u_ff, np.full((1, 1), 0.5), np.zeros((2, 1)),
            np.zeros((2, 1)), np.ones(1), x, u)
    u0 = -K0 * w - K0
    if not np.allclose([x[0, 0], u[0, 0], x[1, 0], u[1, 0]],
                       [1.0, u0, 1.0 + u0 + w, -0.5 * (1.0 + u0 + w)], rtol=1e-12, atol=0.0):
        raise RuntimeError("the probe's rollout is wrong")

