"""The box-constrained LQ problem of :mod:`r50lib.qp` as one generic sparse QP, and the
generic solvers the structured one is checked and timed against.

The QP is ``min 1/2 x' P x + q' x`` subject to ``l <= A x <= h`` with
``x = [u_0, ..., u_{N-1}, z_1, ..., z_N]``: the dynamics as equality rows
``z_{k+1} - Phi_k z_k - Gamma_k u_k = e_k`` (``Phi_0 z_0`` on the right for k = 0) and the
box as identity rows (:func:`sparse_qp`). OSQP (ADMM, :func:`solve_osqp`) and Clarabel
(interior point with a sparse LDL factorization, :func:`solve_clarabel`) solve it without
any knowledge of the stage structure that :func:`r50lib.qp.solve` exploits: the tests use
them as an independent answer, the benchmarks as the peers a user would pick today.
Neither solver is a runtime dependency of r50lib (``pip install "r50lib[bench]"``).
"""

from __future__ import annotations

import importlib
import time

import numpy as np
import scipy.sparse as sp

from .qp import BoxLQ

__all__ = ["sparse_qp", "solve_osqp", "solve_clarabel"]


def _solver(name: str):
    """The solver's module, or an ImportError saying how to install it."""
    try:
        return importlib.import_module(name)
    except ImportError as err:
        raise ImportError(f"{name} is not installed: pip install \"r50lib[bench]\" "
                          f"(or pip install {name})") from err


def _stages(M, steps):
    return [M] * steps if M.ndim == 2 else list(M)


def sparse_qp(problem: BoxLQ):
    """The QP data ``(P, q, A, lower, upper)``; ``P`` is the upper triangle (CSC)."""
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    P = sp.block_diag(_stages(problem.Hu, N) + _stages(problem.Hz, N), format="lil")
    q = np.concatenate([np.zeros(N * m), problem.hz.ravel()])
    if problem.terminal is not None:
        HN, hN = problem.terminal
        P[-n:, -n:] = P[-n:, -n:].toarray() + HN
        q[-n:] += hN
    Phi, Gamma = _stages(problem.Phi, N), _stages(problem.Gamma, N)
    shift = sp.csc_matrix((N * n, N * n))                 # z_k feeds the row of z_{k+1}
    if N > 1:
        shift = sp.bmat([[sp.csc_matrix((n, (N - 1) * n)), sp.csc_matrix((n, n))],
                         [sp.block_diag(Phi[1:]), sp.csc_matrix(((N - 1) * n, n))]], format="csc")
    A_dyn = sp.hstack([-sp.block_diag(Gamma), sp.identity(N * n) - shift])
    A_box = sp.hstack([sp.identity(N * m), sp.csc_matrix((N * m, N * n))])
    A = sp.vstack([A_dyn, A_box], format="csc")
    rhs = np.zeros((N, n)) if problem.offset is None else problem.offset.copy()
    rhs[0] += Phi[0] @ problem.z0
    lower = np.concatenate([rhs.ravel(), np.broadcast_to(problem.lower, (N, m)).ravel()])
    upper = np.concatenate([rhs.ravel(), np.broadcast_to(problem.upper, (N, m)).ravel()])
    return sp.triu(P.tocsc(), format="csc"), q, A, lower, upper


def _unpack(problem: BoxLQ, x):
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    return x[:N * m].reshape(N, m), np.vstack([problem.z0, x[N * m:].reshape(N, n)])


def solve_osqp(problem: BoxLQ, tol: float = 1e-6, max_iter: int = 200_000):
    """Solve :func:`sparse_qp` with OSQP (``eps_abs = eps_rel = tol``, polishing on).

    Returns
    -------
    u : (N, m) numpy.ndarray
    z : (N + 1, n) numpy.ndarray
    info : dict
        ``status``, ``iterations``, ``polished`` (bool), ``solve_time`` (wall time of
        OSQP's setup and solve, s).
    """
    osqp = _solver("osqp")

    P, q, A, lower, upper = sparse_qp(problem)
    start = time.perf_counter()
    solver = osqp.OSQP()
    solver.setup(P, q, A, lower, upper, eps_abs=tol, eps_rel=tol, polishing=True,
                 max_iter=max_iter, verbose=False)
    res = solver.solve(raise_error=False)
    elapsed = time.perf_counter() - start
    u, z = _unpack(problem, res.x)
    info = {"status": res.info.status, "iterations": int(res.info.iter),
            "polished": res.info.status_polish == 1, "solve_time": elapsed}
    return u, z, info


def solve_clarabel(problem: BoxLQ, tol: float = 1e-6):
    """Solve :func:`sparse_qp` with Clarabel, single-threaded, at tolerance ``tol``.

    The equality rows go to Clarabel's zero cone and the box rows, as ``u <= h`` and
    ``-u <= -l``, to its nonnegative cone; ``tol_gap_abs = tol_gap_rel = tol_feas = tol``.

    Returns
    -------
    u : (N, m) numpy.ndarray
    z : (N + 1, n) numpy.ndarray
    info : dict
        ``status``, ``iterations``, ``solve_time`` (wall time of Clarabel's setup and
        solve, s).
    """
    clarabel = _solver("clarabel")

    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    P, q, A, lower, upper = sparse_qp(problem)
    start = time.perf_counter()
    rows = N * n
    A_box = A[rows:]
    A_cones = sp.vstack([A[:rows], A_box, -A_box], format="csc")
    b = np.concatenate([lower[:rows], upper[rows:], -lower[rows:]])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = 1
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tol
    solver = clarabel.DefaultSolver(P, q, A_cones, b, [clarabel.ZeroConeT(rows),
                                                       clarabel.NonnegativeConeT(2 * N * m)],
                                    settings)
    res = solver.solve()
    elapsed = time.perf_counter() - start
    u, z = _unpack(problem, np.asarray(res.x))
    info = {"status": str(res.status), "iterations": int(res.iterations), "solve_time": elapsed}
    return u, z, info
