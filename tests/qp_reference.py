"""Reference answers for r50lib.qp that only the tests need (``from qp_reference import
...``; pytest puts ``tests/`` on the path): the unconstrained problem by a Riccati
recursion, and the states an input sequence produces. The generic sparse QP and its
solvers are :mod:`r50lib.generic_qp`.
"""

from __future__ import annotations

import numpy as np

from r50lib.qp import BoxLQ


def _stages(M, steps):
    return [M] * steps if M.ndim == 2 else list(M)


def riccati_lq(problem: BoxLQ):
    """The unconstrained optimum by the time-varying discrete Riccati recursion (no bounds).

    ``P_N = Hz_{N-1} (+ H_N)``, ``p_N = h_{N-1} (+ h_N)``; backwards
    ``S = Hu_k + Gamma_k' P Gamma_k``, ``K = S^-1 Gamma_k' P Phi_k``,
    ``k = S^-1 Gamma_k' (P e_k + p)``, ``P <- Phi_k' P (Phi_k - Gamma_k K) (+ Hz_{k-1})``,
    ``p <- (Phi_k - Gamma_k K)' (P e_k + p) (+ h_{k-1})``; then ``u_k = -K_k z_k - k_k``
    forward. Returns ``(z, u)``.
    """
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    Phi, Gamma = _stages(problem.Phi, N), _stages(problem.Gamma, N)
    Hz, Hu = _stages(problem.Hz, N), _stages(problem.Hu, N)
    e = np.zeros((N, n)) if problem.offset is None else problem.offset
    P, p = Hz[N - 1].copy(), problem.hz[N - 1].copy()
    if problem.terminal is not None:
        P, p = P + problem.terminal[0], p + problem.terminal[1]
    gains = [None] * N
    for k in range(N - 1, -1, -1):
        S = Hu[k] + Gamma[k].T @ P @ Gamma[k]
        K = np.linalg.solve(S, Gamma[k].T @ P @ Phi[k])
        v = P @ e[k] + p
        kff = np.linalg.solve(S, Gamma[k].T @ v)
        gains[k] = (K, kff)
        Acl = Phi[k] - Gamma[k] @ K
        P, p = Phi[k].T @ P @ Acl, Acl.T @ v
        if k >= 1:
            P, p = P + Hz[k - 1], p + problem.hz[k - 1]
        P = 0.5 * (P + P.T)
    z = np.zeros((N + 1, n))
    u = np.zeros((N, m))
    z[0] = problem.z0
    for k in range(N):
        K, kff = gains[k]
        u[k] = -K @ z[k] - kff
        z[k + 1] = Phi[k] @ z[k] + Gamma[k] @ u[k] + e[k]
    return z, u


def simulate(problem: BoxLQ, u) -> np.ndarray:
    """States ``z`` (N + 1, n) under inputs ``u`` (N, m), open loop (short horizons only)."""
    N = problem.steps
    Phi, Gamma = _stages(problem.Phi, N), _stages(problem.Gamma, N)
    z = np.empty((N + 1, problem.z0.size))
    z[0] = problem.z0
    for k in range(N):
        z[k + 1] = Phi[k] @ z[k] + Gamma[k] @ u[k]
        if problem.offset is not None:
            z[k + 1] += problem.offset[k]
    return z
