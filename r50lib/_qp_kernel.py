"""Compiled block recursion of the structured QP solver (:mod:`r50lib.qp`), with numba.

The square-root Riccati recursion over condensed blocks and its two sequential passes
(:class:`r50lib.qp.Factorization`) run here as plain loops compiled by numba, so a block
costs its arithmetic and no Python-level call. The NumPy implementation in :mod:`r50lib.qp`
stays the reference: the tests require the two to agree to 1e-12 relative. The module
holds one concept, that recursion compiled, and the probe that says whether it runs here.

Every kernel works on one group of equal-length blocks (``qp._Group``) with the
conventions of the reference: a block's Newton matrix ``W = C0 + T' P T + diag(Sigma, 0)``
is factored as ``W = F' F`` with ``F`` upper triangular (LAPACK's lower factor, read in
C order), ``F = [[F_UU, F_Us], [0, F_ss]]``; the cost-to-go Hessian at the block start
is ``P = F_ss' F_ss`` and ``F_ss`` is the root carried to the previous block
(``Y = F_ss T``). Each block is factored in one workspace, which stays in cache; what
the two passes need of it is kept: ``F_UU`` packed by rows and ``F_Us``. An input pinned
by an active-set step (a barrier diagonal of ``qp._PINNED``) is left out of its block:
the block is factored for its free inputs only, and the pinned input's step is zero
(what the pivot gives in double precision, which the reference keeps). The feedback
``K = W_UU^-1 W_Us = F_UU^-1 F_Us`` is never formed: the backward pass applies ``F_UU^-T``
by forward substitution, the forward pass ``F_UU^-1`` by back substitution (the inputs
``U = -F_UU^-1 (F_Us s + F_UU^-T q)``). A solve is three kernels:
:func:`terms` (the within-block part of the right-hand side that does not involve the
inputs), :func:`backward` and :func:`forward`; a second right-hand side that differs only
in its input part (the interior point's corrector) reuses the first one's terms.
:func:`active_set` (the active-set steps of one attempt) and :func:`interior_step` (one
interior-point iteration) run the solver's steps on those kernels in one call each, over
a problem's one or two groups of blocks; a block whose cost-to-go Hessian is only
semi-definite they leave to :mod:`r50lib.qp`.

:mod:`r50lib.qp` imports this module at its first solve that may run compiled, when numba
loads (:func:`r50lib._numba.load`), and uses it when :func:`probe` passes; otherwise the
solver says once that it runs on the slower reference path. Compiled code is cached on
disk as :func:`r50lib._numba.jit` says.
"""

from __future__ import annotations

import numpy as np

from . import _numba

__all__ = ["probe", "factor", "terms", "terms_shared", "backward", "forward", "forward_shared",
           "residuals", "gains", "active_set", "interior_step"]


def _load():
    numba, reason = _numba.load()
    if numba is None:
        return None, None, None, None, None, reason
    try:
        from llvmlite import binding
        from numba.core import types
        from numba.core.extending import get_cython_function_address
        from numba.np.linalg import _BLAS, _LAPACK

        # BLAS and LAPACK as numba's own np.dot and np.linalg.cholesky call them (scipy's
        # libraries), without their copies and exceptions.
        gemm = _BLAS().numba_xxgemm(numba.float64)
        potrf = _LAPACK().numba_xxpotrf(numba.float64)
        # The symmetric rank-k update of the same BLAS, which numba does not wrap: scipy's
        # Fortran-convention entry point (every argument by pointer), linked by a symbol
        # name so that the compiled code can be cached.
        char, int_, real = (types.CPointer(t) for t in (types.int8, types.int32, types.float64))
        binding.add_symbol("r50lib_dsyrk", get_cython_function_address("scipy.linalg.cython_blas",
                                                                       "dsyrk"))
        syrk = types.ExternalFunction("r50lib_dsyrk", types.void(char, char, int_, int_, real, real,
                                                                 int_, real, real, int_))
        # The triangular matrix product likewise (half the products of a general one).
        binding.add_symbol("r50lib_dtrmm", get_cython_function_address("scipy.linalg.cython_blas",
                                                                       "dtrmm"))
        trmm = types.ExternalFunction("r50lib_dtrmm", types.void(char, char, char, char, int_, int_,
                                                                 real, real, int_, real, int_))
        # And LAPACK's unblocked Cholesky factorization.
        binding.add_symbol("r50lib_dpotf2", get_cython_function_address("scipy.linalg.cython_lapack",
                                                                        "dpotf2"))
        potf2 = types.ExternalFunction("r50lib_dpotf2", types.void(char, int_, real, int_, int_))
    except Exception as exc:            # a numba whose BLAS and LAPACK wrappers moved
        return None, None, None, None, None, f"numba's BLAS and LAPACK cannot be loaded ({exc})"
    return gemm, potrf, potf2, syrk, trmm, ""


_gemm, _potrf, _potf2, _syrk, _trmm, _reason = _load()
#: The largest block order factored by the unblocked dpotf2 rather than the blocked dpotrf:
#: with OpenBLAS's Haswell kernels, dpotf2 took 6 % less time at order 57 (blocks of ten
#: stages of 4 inputs and 17 states) and 14 % more at 64.
_UNBLOCKED = 60
_KIND = ord("d")
_N, _T, _LOWER = ord("n"), ord("t"), ord("L")


def probe() -> None:
    """Every kernel on a problem of 2 states, 1 input, 2 blocks of 2 stages; raises if any
    fails (:class:`r50lib._numba.Kernels`)."""
    if _reason:
        raise RuntimeError(_reason)
    n, m, length, count = 2, 1, 2, 2
    mu, M, N = m * length, m * length + n, length * count
    T = np.ones((1, n, M))
    C0 = np.eye(M)[None]
    W, FU = np.empty((M, M)), np.empty((count, mu * (mu + 1) // 2))
    Fs, P = np.empty((count, mu, n)), np.zeros((count + 1, n, n))
    free = np.empty((count, mu + 1), np.int64)
    sigma = np.array([[1.0, 1e100], [1.0, 1.0]])          # one pinned input
    if factor(T, C0, False, sigma, 1e100, np.zeros((n, n)), count - 1, W, FU, Fs, free, P[:count]) != -1:
        raise RuntimeError("the probe's factorization failed")
    rz, ru, rp = np.ones((N, n)), np.ones((N, m)), np.ones((N, n))
    qU, qs, ends = np.empty((count, mu)), np.empty((count, n)), np.empty((count, n))
    Y, p, sall = np.empty((count, mu)), np.zeros((count + 1, n)), np.zeros((count + 1, n))
    dz, du, dlam = np.zeros((N + 1, n)), np.empty((N, m)), np.zeros((N + 1, n))
    Phi, Gamma, Hz = np.eye(n), np.ones((n, m)), np.eye(n)
    terms_shared(Phi, Gamma, Hz, 0, length, rz, rp, qU, qs, ends)
    backward(T, False, FU, Fs, free, 0, ru, P, p, 0, qU, qs, ends, Y)
    forward_shared(Phi, Gamma, Hz, T, FU, Fs, free, 0, length, rz, rp, P, p, 0, Y, ends, sall, dz, du,
                   dlam)
    stages = (Phi[None, None], Gamma[None, None], Hz[None, None], (False, False, False))
    terms(*stages, 0, length, rz, rp, qU, qs, ends)
    forward(*stages, T, False, FU, Fs, free, 0, length, rz, rp, P, p, 0, Y, ends, sall, dz, du, dlam)
    if du[1, 0] != 0.0:
        raise RuntimeError("the probe's pinned input moved")
    K = np.empty((count, mu, n))
    gains(FU, Fs, free, K)
    if K[0, 1].any() or not np.isfinite(K).all():
        raise RuntimeError("the probe's feedback gains are wrong")
    if not (np.isfinite(dz).all() and np.isfinite(dlam).all()):
        raise RuntimeError("the probe's Newton step is not finite")
    out = [np.empty((N, k)) for k in (m, n, n, m, n)]
    res = residuals(Phi[None], Gamma[None], Hz[None], np.eye(m)[None], rz, Hz, rp[0], rp[:1],
                    -np.ones((1, m)), np.ones((1, m)), du, dz, dlam, rz[:1, :m], rz[:1, :m], *out)
    if not np.isfinite(res):
        raise RuntimeError("the probe's residuals are not finite")
    # Active-set steps on the same stages, condensed (T = [G_2, A_2], C0 from the states
    # z_1 = G_1 U + s and z_2 = T [U; s]), with an offset that drives both inputs onto their
    # lower bound: one step from that active set is the optimum, with positive multipliers.
    Z1 = np.array([[1.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 1.0]])
    Z2 = np.array([[1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 0.0, 1.0]])
    C0 = (Z1.T @ Z1 + Z2.T @ Z2 + np.diag(np.array([1.0, 1.0, 0.0, 0.0])))[None]
    group = (*stages[:3], stages[3], Z2[None], C0, False, 0, length, count)
    low = np.ones((N, m), np.bool_)
    lower, upper = np.full((1, m), -0.1), np.full((1, m), 10.0)
    code, steps, res, u, _, _, w, _ = active_set(
        Phi[None], Gamma[None], Hz[None], np.eye(m)[None], np.zeros((N, n)), Hz, np.zeros(n),
        np.ones((1, n)), lower, upper, group, (*group[:-1], 0), np.eye(n), 1e100, low, ~low,
        np.zeros((N, m)), np.zeros((N + 1, n)), np.zeros((N + 1, n)), 1e-9, 5, True)
    if code != 1 or steps != 1 or (u != -0.1).any() or not (w > 0.0).all():
        raise RuntimeError("the probe's active-set steps failed")
    # An interior-point step from the middle of that box keeps the slacks and multipliers
    # positive and moves the inputs down, towards that optimum.
    u = np.full((N, m), 0.5)
    sl, su, wl, wu = u + 0.1, 10.0 - u, np.ones((N, m)), np.ones((N, m))
    z, lam = np.zeros((N + 1, n)), np.zeros((N + 1, n))
    out = [np.empty((N, k)) for k in (m, n, n, m, n)]
    residuals(Phi[None], Gamma[None], Hz[None], np.eye(m)[None], np.zeros((N, n)), Hz, np.zeros(n),
              np.ones((1, n)), lower, upper, u, z, lam, wl, wu, *out)
    if interior_step(group, (*group[:-1], 0), np.eye(n), *out[:3], u, sl, su, wl, wu, z, lam, 1e100,
                     0.995, 0.1) != -1 or not (u < 0.5).all():
        raise RuntimeError("the probe's interior-point step failed")
    if not (min(sl.min(), su.min(), wl.min(), wu.min()) > 0.0 and np.isfinite(z).all()):
        raise RuntimeError("the probe's interior-point step left the interior")


_jit = _numba.jit


@_jit
def factor(T, C0, tv, sigma, pinned, root, first, W, FU, Fs, free, P):
    """Backward square-root Riccati recursion over the blocks ``first, first-1, ..., 0``.

    Parameters
    ----------
    T : (cT, n, mu + n) numpy.ndarray
        ``[G_l, A_l]`` of every block (``cT`` = count when ``tv``, else 1).
    C0 : (cT, mu + n, mu + n) numpy.ndarray
        Block Hessians.
    tv : bool
        True when ``T`` and ``C0`` have one entry per block.
    sigma : (count, mu) numpy.ndarray
        Barrier diagonal of the block inputs.
    pinned : float
        A barrier diagonal this large pins its input: its row and column are left out of
        the block's Newton matrix (in double precision such a pivot decouples it exactly)
        and its step is zero.
    root : (n, n) numpy.ndarray
        On entry ``R`` with ``R' R`` the cost-to-go Hessian after block ``first`` (any
        square root; all zero for none); on exit the root at block 0's start (upper
        triangular).
    first : int
        The block to start from.
    W : (mu + n, mu + n) numpy.ndarray
        Workspace: each block's Newton matrix of its ``f`` free inputs and the state,
        ``(f + n)`` square in the first entries, factored in place (the upper triangle of
        ``F``; on a breakdown, that block's).
    FU : (count, mu (mu + 1) / 2) numpy.ndarray
        Out: the upper-triangular ``F_UU`` of the free inputs of every block, packed by
        rows (:func:`_row`, order ``f``).
    Fs : (count, mu, n) numpy.ndarray
        Out: ``F_Us`` of every block, its first ``f`` rows (the feedback gains of the free
        inputs are ``K = F_UU^-1 F_Us``, those of the pinned ones zero).
    free : (count, mu + 1) numpy.ndarray of int
        Out: per block ``f`` and then the free inputs' indices, increasing.
    P : (count, n, n) numpy.ndarray
        Out: the cost-to-go Hessians at the block starts.

    Returns
    -------
    int
        -1 when every block was factored; ``i >= 0`` when the trailing part of block
        ``i``'s factorization broke down (its ``P`` is only semi-definite: the caller
        refactors it and resumes at ``i - 1``); ``-2 - i`` when its input part is not
        positive definite.
    """
    n = T.shape[1]
    M = T.shape[2]
    mu = M - n
    Wf = W.reshape(M * M)
    Tf = np.empty(n * M)
    Y = np.empty(n * M)
    one = np.ones(1)
    zero = np.zeros(1)
    idx = np.empty(M, np.int64)
    # The by-pointer arguments of dsyrk, dtrmm and dpotf2: "L", "N", "R", the orders, n
    # and dpotf2's info.
    flags = np.array([ord("L"), ord("N"), ord("R")], np.int8)
    dims = np.array([M, n, 0], np.int32)
    lower, plain, right = flags[0:].ctypes, flags[1:].ctypes, flags[2:].ctypes
    rows, cols, status = dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes
    # The entering root may be any square root; every root factored here is triangular.
    triangular = True
    for a in range(n):
        for c in range(a):
            if root[a, c] != 0.0:
                triangular = False
    for i in range(first, -1, -1):
        ti = i if tv else 0
        f = 0
        for c in range(mu):
            if not sigma[i, c] >= pinned:           # (a NaN stays in, as in the reference)
                free[i, 1 + f] = c
                idx[f] = c
                f += 1
        free[i, 0] = f
        for a in range(n):
            idx[f + a] = mu + a
        Mf = f + n
        dims[0] = Mf
        # C0 (free inputs and state; dsyrk and dpotrf read and write its upper triangle)
        # and the columns of T they need: C-ordered, leading dimension Mf (every input
        # free, as in every interior-point step: the arrays as they are, one copy).
        if f == mu:
            Wf[:] = C0[ti].reshape(M * M)
            Ts = T[ti].reshape(n * M)
        else:
            for r in range(Mf):
                for c in range(r, Mf):
                    Wf[r * Mf + c] = C0[ti, idx[r], idx[c]]
            for a in range(n):
                for c in range(Mf):
                    Tf[a * Mf + c] = T[ti, a, idx[c]]
            Ts = Tf
        # Y = R T, then W += Y' Y. In LAPACK's column-major view a C-ordered array is
        # its transpose: Y^T = T^T R^T and W^T += Y^T Y, in the lower triangle that dpotrf
        # reads (a symmetric rank-n update, half the products of a general one). A
        # triangular R is a lower-triangular R^T there: Y^T = T^T R^T in place on a copy
        # of T^T (dtrmm, half the products of the general one).
        if triangular:
            Y[:n * Mf] = Ts[:n * Mf]
            _trmm(right, lower, plain, plain, rows, cols, one.ctypes, root.ctypes, cols, Y.ctypes,
                  rows)
        else:
            _gemm(_KIND, _N, _N, Mf, n, n, one.ctypes, Ts.ctypes, Mf, root.ctypes, n, zero.ctypes,
                  Y.ctypes, Mf)
            triangular = True
        _syrk(lower, plain, rows, cols, one.ctypes, Y.ctypes, rows, one.ctypes, Wf.ctypes, rows)
        for r in range(f):
            Wf[r * Mf + r] += sigma[i, idx[r]]
        # W = F' F: LAPACK's lower factor of W^T is F^T, i.e. F in the upper triangle.
        if Mf <= _UNBLOCKED:
            _potf2(lower, rows, Wf.ctypes, rows, status)
            info = dims[2]
        else:
            info = _potrf(_KIND, _LOWER, Mf, Wf.ctypes, Mf)
        if info != 0:
            return i if info > f else -2 - i
        # F_UU packed, and F_Us.
        for r in range(f):
            at = _row(r, f)
            for c in range(r, f):
                FU[i, at + c] = Wf[r * Mf + c]
            for a in range(n):
                Fs[i, r, a] = Wf[r * Mf + f + a]
        # F_ss is the next root, and P = F_ss' F_ss (both triangles, exactly symmetric:
        # whole rows of the triangular root, the zeros adding nothing).
        for a in range(n):
            for c in range(n):
                root[a, c] = Wf[(f + a) * Mf + f + c] if c >= a else 0.0
        Pi = P[i]
        Pi[:, :] = 0.0
        for b in range(n):
            for a in range(b, n):
                x = root[b, a]
                for c in range(n):
                    Pi[a, c] += x * root[b, c]
    return -1


@_jit
def _row(r, mu):
    """Where row ``r`` of a packed upper triangle of order ``mu`` would hold column 0: its
    entry ``(r, c)``, ``c >= r``, is at ``_row(r, mu) + c``."""
    return r * mu - (r * (r + 1)) // 2


@_jit
def terms(Phi, Gamma, Hz, tvs, start, length, rz, rp, qU, qs, rho_end):
    """The block terms of a right-hand side ``(rz, rp)`` over one group (no input part).

    Per block, with ``rho`` the primal residuals propagated from a zero block start
    (``rho_0 = r_0``, ``rho_j = Phi_j rho_{j-1} + r_j``) and ``a`` the adjoint recursion
    inside the block (``a_j = Hz_j rho_j + rz_j + Phi_{j+1}' a_{j+1}``): ``rho_end`` (the
    last ``rho``), ``qs = Phi_0' a_0`` and ``qU = [Gamma_j' a_j]`` (count, mu), the block
    gradient without ``ru``. ``Phi, Gamma, Hz`` are (c, l, ...) stage arrays, per block and
    stage where ``tvs[0..2]``, else (1, 1, ...).
    """
    count = qU.shape[0]
    n = Phi.shape[2]
    m = Gamma.shape[3]
    rho = np.empty((length, n))
    adj = np.empty((length, n))
    g = np.empty(n)
    for i in range(count):
        k0 = start + i * length
        for a in range(n):
            rho[0, a] = rp[k0, a]
        for j in range(1, length):
            Pj = Phi[i if tvs[0] else 0, j if tvs[0] else 0]
            for a in range(n):
                acc = rp[k0 + j, a]
                for c in range(n):
                    acc += Pj[a, c] * rho[j - 1, c]
                rho[j, a] = acc
        for j in range(length - 1, -1, -1):
            Hj = Hz[i if tvs[2] else 0, j if tvs[2] else 0]
            for a in range(n):
                acc = rz[k0 + j, a]
                for c in range(n):
                    acc += Hj[a, c] * rho[j, c]
                g[a] = acc
            if j < length - 1:
                Pn = Phi[i if tvs[0] else 0, j + 1 if tvs[0] else 0]
                for c in range(n):
                    x = adj[j + 1, c]
                    for a in range(n):
                        g[a] += Pn[c, a] * x
            for a in range(n):
                adj[j, a] = g[a]
        P0 = Phi[i if tvs[0] else 0, 0]
        for a in range(n):
            qs[i, a] = 0.0
            rho_end[i, a] = rho[length - 1, a]
        for c in range(n):
            x = adj[0, c]
            for a in range(n):
                qs[i, a] += P0[c, a] * x
        for j in range(length):
            Gj = Gamma[i if tvs[1] else 0, j if tvs[1] else 0]
            for q in range(m):
                qU[i, j * m + q] = 0.0
            for c in range(n):
                x = adj[j, c]
                for q in range(m):
                    qU[i, j * m + q] += Gj[c, q] * x


@_jit
def terms_shared(Phi, Gamma, Hz, start, length, rz, rp, qU, qs, rho_end):
    """:func:`terms` for stage matrices shared by every stage (2-D ``Phi, Gamma, Hz``):
    the recursions run for all blocks of the group at once, one matrix product per stage
    of a block (BLAS)."""
    count = qU.shape[0]
    n = Phi.shape[0]
    m = Gamma.shape[1]
    cl = count * length
    ld = length * n
    one = np.ones(1)
    zero = np.zeros(1)
    # Rows i * length + j are stage j of block i (column-major: n x count, leading dim ld).
    rho = rp[start:start + cl].copy()
    for j in range(1, length):
        _gemm(_KIND, _T, _N, n, count, n, one.ctypes, Phi.ctypes, n, rho[j - 1:].ctypes, ld,
              one.ctypes, rho[j:].ctypes, ld)
    adj = rz[start:start + cl].copy()
    _gemm(_KIND, _T, _N, n, cl, n, one.ctypes, Hz.ctypes, n, rho.ctypes, n, one.ctypes,
          adj.ctypes, n)
    for j in range(length - 2, -1, -1):
        _gemm(_KIND, _N, _N, n, count, n, one.ctypes, Phi.ctypes, n, adj[j + 1:].ctypes, ld,
              one.ctypes, adj[j:].ctypes, ld)
    _gemm(_KIND, _N, _N, n, count, n, one.ctypes, Phi.ctypes, n, adj.ctypes, ld, zero.ctypes,
          qs.ctypes, n)
    _gemm(_KIND, _N, _N, m, cl, n, one.ctypes, Gamma.ctypes, m, adj.ctypes, n, zero.ctypes,
          qU.ctypes, m)
    for i in range(count):
        for a in range(n):
            rho_end[i, a] = rho[i * length + length - 1, a]


@_jit
def backward(T, tvT, FU, Fs, free, start, ru, Pall, pall, b0, qU, qs, rho_end, Yk):
    """Backward pass of :meth:`r50lib.qp.Factorization.solve` over one group, from the
    block terms of :func:`terms` and the input part ``ru`` of the right-hand side.

    Per block (last first): ``v = P_{b+1} rho_end + p_{b+1}``, the block gradient
    ``q = qU + [ru_j] + G_l' v``, ``y = F_UU^-T q_f`` of its free entries (stored in ``Yk``;
    ``FU``, ``Fs`` and ``free`` of :func:`factor`) and the cost-to-go gradient
    ``p_b = A_l' v + qs - K' q = A_l' v + qs - F_Us' y``; ``pall[b0 + count]`` is given on
    entry. The feedforward ``k = W_UU^-1 q = F_UU^-1 y`` is left to :func:`forward`.
    """
    count, mu = qU.shape[0], qU.shape[1]
    n = qs.shape[1]
    m = ru.shape[1]
    length = mu // m
    rhs = np.empty(mu)
    v = np.empty(n)
    for i in range(count - 1, -1, -1):
        b = b0 + i
        k0 = start + i * length
        ti = i if tvT else 0
        for a in range(n):
            acc = pall[b + 1, a]
            for c in range(n):
                acc += Pall[b + 1, a, c] * rho_end[i, c]
            v[a] = acc
        for j in range(length):
            for q in range(m):
                rhs[j * m + q] = qU[i, j * m + q] + ru[k0 + j, q]
        for c in range(n):
            x = v[c]
            for q in range(mu):
                rhs[q] += T[ti, c, q] * x
        for a in range(n):
            pall[b, a] = qs[i, a]
        for c in range(n):
            x = v[c]
            for a in range(n):
                pall[b, a] += T[ti, c, mu + a] * x
        # the free entries, in place (free[i, 1 + r] >= r), then y: forward substitution by
        # the columns of F_UU^T (the packed rows of F_UU)
        f = free[i, 0]
        for r in range(f):
            rhs[r] = rhs[free[i, 1 + r]]
        Fi = FU[i]
        y = Yk[i]
        for c in range(f):
            at = _row(c, f)
            x = rhs[c] / Fi[at + c]
            y[c] = x
            for r in range(c + 1, f):
                rhs[r] -= Fi[at + r] * x
            for a in range(n):
                pall[b, a] -= Fs[i, c, a] * x


@_jit
def _inputs(Fi, Fsi, free, y, s, U):
    """``U = -(K s + k) = -F_UU^-1 (F_Us s + y)`` of one block: back substitution by the
    packed rows ``Fi`` of ``F_UU`` (:func:`factor`; ``y`` of :func:`backward`) for the free
    inputs, zero for the pinned ones."""
    f = free[0]
    n = s.shape[0]
    for r in range(f - 1, -1, -1):
        at = _row(r, f)
        acc = y[r]
        for a in range(n):
            acc += Fsi[r, a] * s[a]
        for c in range(r + 1, f):
            acc += Fi[at + c] * U[c]
        U[r] = -acc / Fi[at + r]
    # scattered to the free inputs' places, last first (free[1 + r] >= r), pinned ones zero
    nxt = U.shape[0]
    for r in range(f - 1, -1, -1):
        c = free[1 + r]
        x = U[r]
        for q in range(c + 1, nxt):
            U[q] = 0.0
        U[c] = x
        nxt = c
    for q in range(nxt):
        U[q] = 0.0


@_jit
def forward(Phi, Gamma, Hz, tvs, T, tvT, FU, Fs, free, start, length, rz, rp, Pall, pall, b0, Yk,
            rho_end, sall, dz, du, dlam):
    """Forward pass of :meth:`r50lib.qp.Factorization.solve` over one group.

    Per block, from its start ``s = sall[b]``: the inputs ``U = -(K s + k)``
    (:func:`_inputs`, from ``FU``, ``Fs`` and ``free`` of :func:`factor` and ``y`` of
    :func:`backward` in ``Yk``),
    the states inside the block, the next start ``s_{b+1} = A_l s + G_l U + rho_end`` and
    the costates (adjoint recursion from ``P_{b+1} s_{b+1} + p_{b+1}``). Writes the
    stages ``start .. start + count * length`` of ``dz``, ``du`` and ``dlam`` (whose row
    ``k + 1`` is stage ``k``'s next state and costate).
    """
    count, mu = Fs.shape[0], Fs.shape[1]
    n = Phi.shape[2]
    m = Gamma.shape[3]
    U = np.empty(mu)
    x = np.empty(n)
    nxt = np.empty(n)
    g = np.empty(n)
    for i in range(count):
        b = b0 + i
        k0 = start + i * length
        ti = i if tvT else 0
        _inputs(FU[i], Fs[i], free[i], Yk[i], sall[b], U)
        for j in range(length):
            for q in range(m):
                du[k0 + j, q] = U[j * m + q]
        # states inside the block
        for a in range(n):
            x[a] = sall[b, a]
        for j in range(length):
            Pj = Phi[i if tvs[0] else 0, j if tvs[0] else 0]
            Gj = Gamma[i if tvs[1] else 0, j if tvs[1] else 0]
            for a in range(n):
                acc = rp[k0 + j, a]
                for c in range(n):
                    acc += Pj[a, c] * x[c]
                for q in range(m):
                    acc += Gj[a, q] * U[j * m + q]
                dz[k0 + j + 1, a] = acc
            for a in range(n):
                x[a] = dz[k0 + j + 1, a]
        # s_{b+1} = A_l s + G_l U + rho_end
        for a in range(n):
            acc = rho_end[i, a]
            for c in range(mu):
                acc += T[ti, a, c] * U[c]
            for c in range(n):
                acc += T[ti, a, mu + c] * sall[b, c]
            sall[b + 1, a] = acc
        # costates: lam_{l-1} = g_{l-1} + P_{b+1} s_{b+1} + p_{b+1}; lam_j = g_j + Phi_{j+1}' lam_{j+1}
        for a in range(n):
            acc = pall[b + 1, a]
            for c in range(n):
                acc += Pall[b + 1, a, c] * sall[b + 1, c]
            nxt[a] = acc
        for j in range(length - 1, -1, -1):
            Hj = Hz[i if tvs[2] else 0, j if tvs[2] else 0]
            for a in range(n):
                acc = rz[k0 + j, a]
                for c in range(n):
                    acc += Hj[a, c] * dz[k0 + j + 1, c]
                g[a] = acc
            if j == length - 1:
                for a in range(n):
                    g[a] += nxt[a]
            else:
                Pn = Phi[i if tvs[0] else 0, j + 1 if tvs[0] else 0]
                for c in range(n):
                    y = dlam[k0 + j + 2, c]
                    for a in range(n):
                        g[a] += Pn[c, a] * y
            for a in range(n):
                dlam[k0 + j + 1, a] = g[a]


@_jit
def forward_shared(Phi, Gamma, Hz, T, FU, Fs, free, start, length, rz, rp, Pall, pall, b0, Yk,
                   rho_end, sall, dz, du, dlam):
    """:func:`forward` for stage matrices shared by every stage (2-D ``Phi, Gamma, Hz``).

    The block starts and inputs are a loop over the blocks; the states and costates
    inside the blocks then run for all blocks at once (one matrix product per stage).
    """
    count, mu = Fs.shape[0], Fs.shape[1]
    n = Phi.shape[0]
    m = Gamma.shape[1]
    cl = count * length
    ld = length * n
    one = np.ones(1)
    # The inputs, states and costates are formed in place in their rows of du, dz, dlam.
    U = du[start:start + cl]
    Us = U.reshape((count, mu))
    nxt = np.empty((count, n))
    for i in range(count):
        b = b0 + i
        _inputs(FU[i], Fs[i], free[i], Yk[i], sall[b], Us[i])
        for a in range(n):
            acc = rho_end[i, a]
            for c in range(mu):
                acc += T[0, a, c] * Us[i, c]
            for c in range(n):
                acc += T[0, a, mu + c] * sall[b, c]
            sall[b + 1, a] = acc
        for a in range(n):
            acc = pall[b + 1, a]
            for c in range(n):
                acc += Pall[b + 1, a, c] * sall[b + 1, c]
            nxt[i, a] = acc
    Z = dz[start + 1:start + 1 + cl]
    Z[:] = rp[start:start + cl]
    _gemm(_KIND, _T, _N, n, cl, m, one.ctypes, Gamma.ctypes, m, U.ctypes, m, one.ctypes,
          Z.ctypes, n)
    _gemm(_KIND, _T, _N, n, count, n, one.ctypes, Phi.ctypes, n, sall[b0:].ctypes, n,
          one.ctypes, Z.ctypes, ld)
    for j in range(1, length):
        _gemm(_KIND, _T, _N, n, count, n, one.ctypes, Phi.ctypes, n, Z[j - 1:].ctypes, ld,
              one.ctypes, Z[j:].ctypes, ld)
    lam = dlam[start + 1:start + 1 + cl]
    lam[:] = rz[start:start + cl]
    _gemm(_KIND, _T, _N, n, cl, n, one.ctypes, Hz.ctypes, n, Z.ctypes, n, one.ctypes,
          lam.ctypes, n)
    for i in range(count):
        for a in range(n):
            lam[i * length + length - 1, a] += nxt[i, a]
    for j in range(length - 2, -1, -1):
        _gemm(_KIND, _N, _N, n, count, n, one.ctypes, Phi.ctypes, n, lam[j + 1:].ctypes, ld,
              one.ctypes, lam[j:].ctypes, ld)


@_jit
def residuals(Phi, Gamma, Hz, Hu, hz, HN, hN, offset, lower, upper, u, z, lam, wl, wu,
              r_u, r_z, r_p, g_u, g_z):
    """The residuals of the optimality conditions and the convergence measure
    (:func:`r50lib.qp._residuals` and :func:`r50lib.qp._kkt_residual`, the reference).

    Every stage array has one entry per stage or one shared entry (first axis of length
    1): ``Phi, Gamma, Hz, Hu`` (., n, n) ... (., m, m); ``offset`` (., n) (zero for
    none), ``lower, upper, wl, wu`` (., m) (zero multipliers for an active-set step).
    ``HN, hN`` is the terminal cost (zero for none). Writes ``r_u, r_z, r_p, g_u, g_z``
    (N, .) and returns ``max(max|r_p| / (1 + max|z|), max|r_z| / (1 + max|g_z|),
    projected)`` with the projected residual ``max|u - clip(u - g_u / diag(H_u), l, h)|``,
    or NaN when a residual is NaN. Shared stage matrices take one matrix product per
    term over all stages (BLAS), stage matrices that vary a loop over the stages; a
    second pass then forms ``r_u`` and the measure.
    """
    N, m = u.shape
    n = z.shape[1]
    if Phi.shape[0] == 1 and Gamma.shape[0] == 1 and Hz.shape[0] == 1 and Hu.shape[0] == 1:
        _products_shared(Phi[0], Gamma[0], Hz[0], Hu[0], hz, offset, u, z, lam, r_z, r_p, g_u,
                         g_z)
    else:
        _products(Phi, Gamma, Hz, Hu, hz, offset, u, z, lam, r_z, r_p, g_u, g_z)
    for a in range(n):
        acc = hN[a]
        for c in range(n):
            acc += HN[a, c] * z[N, c]
        r_z[N - 1, a] += acc
    sHu = 1 if Hu.shape[0] > 1 else 0
    sL = 1 if lower.shape[0] > 1 else 0
    sU = 1 if upper.shape[0] > 1 else 0
    sWl = 1 if wl.shape[0] > 1 else 0
    sWu = 1 if wu.shape[0] > 1 else 0
    zmax = 0.0
    for k in range(N + 1):
        for a in range(n):
            x = abs(z[k, a])
            if x > zmax:
                zmax = x
    pmax = dmax = gmax = proj = 0.0
    check = zmax                # the sum of every measured magnitude: NaN when one is NaN
    for k in range(N):
        Huk = Hu[k * sHu]
        for q in range(m):
            x = g_u[k, q]
            r_u[k, q] = x - wl[k * sWl, q] + wu[k * sWu, q]
            trial = u[k, q] - x / Huk[q, q]
            lo, hi = lower[k * sL, q], upper[k * sU, q]
            if trial < lo:
                trial = lo
            elif trial > hi:
                trial = hi
            x = abs(u[k, q] - trial)
            check += x
            if x > proj:
                proj = x
        for a in range(n):
            x = abs(r_p[k, a])
            if x > pmax:
                pmax = x
            y = abs(g_z[k, a])
            if y > gmax:
                gmax = y
            w = abs(r_z[k, a])
            if w > dmax:
                dmax = w
            check += x + y + w
    if check != check:
        return np.nan
    return max(pmax / (1.0 + zmax), dmax / (1.0 + gmax), proj)


@_jit(inline=True)
def _input_gradient(Hu_k, Gamma_k, u_k, lam_next, out):
    """``out = H_u,k u_k + Gamma_k' lam_k+1``: the gradient of a stage's Hamiltonian in its
    inputs (m,)."""
    m, n = u_k.shape[0], lam_next.shape[0]
    for q in range(m):
        acc = 0.0
        for c in range(m):
            acc += Hu_k[q, c] * u_k[c]
        for c in range(n):
            acc += Gamma_k[c, q] * lam_next[c]
        out[q] = acc


@_jit
def _products(Phi, Gamma, Hz, Hu, hz, offset, u, z, lam, r_z, r_p, g_u, g_z):
    """The stage products of :func:`residuals` stage by stage: ``g_u = H_u u + Gamma' lam``,
    ``r_p = Phi z + Gamma u + e - z_+``, ``g_z = H_z z_+ + h`` and ``r_z = g_z - lam_+ +
    Phi_+' lam_++`` (without the terminal cost)."""
    N, m = u.shape
    n = z.shape[1]
    sP = 1 if Phi.shape[0] > 1 else 0
    sG = 1 if Gamma.shape[0] > 1 else 0
    sHz = 1 if Hz.shape[0] > 1 else 0
    sHu = 1 if Hu.shape[0] > 1 else 0
    sE = 1 if offset.shape[0] > 1 else 0
    for k in range(N):
        Pk, Gk, Hzk, Huk = Phi[k * sP], Gamma[k * sG], Hz[k * sHz], Hu[k * sHu]
        _input_gradient(Huk, Gk, u[k], lam[k + 1], g_u[k])
        for a in range(n):
            acc = offset[k * sE, a] - z[k + 1, a]
            for c in range(n):
                acc += Pk[a, c] * z[k, c]
            for q in range(m):
                acc += Gk[a, q] * u[k, q]
            r_p[k, a] = acc
            acc = hz[k, a]
            for c in range(n):
                acc += Hzk[a, c] * z[k + 1, c]
            g_z[k, a] = acc
            r_z[k, a] = acc - lam[k + 1, a]
        if k < N - 1:
            Pn = Phi[(k + 1) * sP]
            for c in range(n):
                x = lam[k + 2, c]
                for a in range(n):
                    r_z[k, a] += Pn[c, a] * x


@_jit
def _products_shared(Phi, Gamma, Hz, Hu, hz, offset, u, z, lam, r_z, r_p, g_u, g_z):
    """:func:`_products` for stage matrices shared by every stage (2-D): each term one
    matrix product over all stages (BLAS; the stage rows are C-ordered, i.e. the columns
    of LAPACK's view)."""
    N, m = u.shape
    n = z.shape[1]
    sE = 1 if offset.shape[0] > 1 else 0
    one = np.ones(1)
    zero = np.zeros(1)
    _gemm(_KIND, _T, _N, m, N, m, one.ctypes, Hu.ctypes, m, u.ctypes, m, zero.ctypes,
          g_u.ctypes, m)
    _gemm(_KIND, _N, _N, m, N, n, one.ctypes, Gamma.ctypes, m, lam[1:].ctypes, n, one.ctypes,
          g_u.ctypes, m)
    for k in range(N):
        for a in range(n):
            r_p[k, a] = offset[k * sE, a] - z[k + 1, a]
            g_z[k, a] = hz[k, a]
    _gemm(_KIND, _T, _N, n, N, n, one.ctypes, Phi.ctypes, n, z.ctypes, n, one.ctypes,
          r_p.ctypes, n)
    _gemm(_KIND, _T, _N, n, N, m, one.ctypes, Gamma.ctypes, m, u.ctypes, m, one.ctypes,
          r_p.ctypes, n)
    _gemm(_KIND, _T, _N, n, N, n, one.ctypes, Hz.ctypes, n, z[1:].ctypes, n, one.ctypes,
          g_z.ctypes, n)
    for k in range(N):
        for a in range(n):
            r_z[k, a] = g_z[k, a] - lam[k + 1, a]
    if N > 1:
        _gemm(_KIND, _N, _N, n, N - 1, n, one.ctypes, Phi.ctypes, n, lam[2:].ctypes, n,
              one.ctypes, r_z.ctypes, n)


@_jit
def gains(FU, Fs, free, K):
    """The feedback gains ``K = F_UU^-1 F_Us`` of every block of a group (:func:`factor`'s
    ``FU``, ``Fs``, ``free``), back substitution by rows of all columns at once:
    (count, mu, n), zero rows for the pinned inputs."""
    count, mu, n = K.shape
    X = np.empty((mu, n))
    for i in range(count):
        f = free[i, 0]
        Fi = FU[i]
        for r in range(f - 1, -1, -1):
            at = _row(r, f)
            for a in range(n):
                X[r, a] = Fs[i, r, a]
            for c in range(r + 1, f):
                w = Fi[at + c]
                for a in range(n):
                    X[r, a] -= w * X[c, a]
            d = Fi[at + r]
            for a in range(n):
                X[r, a] /= d
        for q in range(mu):
            for a in range(n):
                K[i, q, a] = 0.0
        for r in range(f):
            for a in range(n):
                K[i, free[i, 1 + r], a] = X[r, a]


@_jit
def _newton_group(group, sigma, pinned, root, P, end, r_z, r_p, work):
    """The factorization of one group for the barrier diagonal ``sigma`` (N, m) (:func:`factor`
    from the root after it, writing ``P[end - count:end]``) and the block terms of
    ``(r_z, r_p)`` (:func:`terms`): what :func:`_solve_groups` needs of it. ``group`` is
    ``qp._Group.kernel_data()`` and ``(start, length, count)``; ``work`` its arrays
    ``(W, FU, Fs, free, qU, qs, ends, Y)``. Returns :func:`factor`'s code."""
    Phi, Gamma, Hz, tvs, T, C0, tvT, start, length, count = group
    W, FU, Fs, free, qU, qs, ends, _ = work
    if count == 0:
        return -1
    mu = qU.shape[1]
    m = mu // length
    sig = np.empty((count, mu))
    for i in range(count):
        for j in range(length):
            for q in range(m):
                sig[i, j * m + q] = sigma[start + i * length + j, q]
    out = factor(T, C0, tvT, sig, pinned, root, count - 1, W, FU, Fs, free, P[end - count:end])
    if out != -1:
        return out
    if tvs[0] or tvs[1] or tvs[2]:
        terms(Phi, Gamma, Hz, tvs, start, length, r_z, r_p, qU, qs, ends)
    else:
        terms_shared(Phi[0, 0], Gamma[0, 0], Hz[0, 0], start, length, r_z, r_p, qU, qs, ends)
    return -1


@_jit
def _forward_group(group, r_z, r_p, P, p, b0, work, s, dz, du, dlam):
    """:func:`forward` (or :func:`forward_shared`) of one group (:func:`_newton_group`)."""
    Phi, Gamma, Hz, tvs, T, C0, tvT, start, length, _ = group
    _, FU, Fs, free, _, _, ends, Y = work
    if tvs[0] or tvs[1] or tvs[2] or tvT:
        forward(Phi, Gamma, Hz, tvs, T, tvT, FU, Fs, free, start, length, r_z, r_p, P, p, b0, Y,
                ends, s, dz, du, dlam)
    else:
        forward_shared(Phi[0, 0], Gamma[0, 0], Hz[0, 0], T, FU, Fs, free, start, length, r_z, r_p,
                       P, p, b0, Y, ends, s, dz, du, dlam)


@_jit
def _group_work(group, n, m):
    """The arrays of one group for :func:`_newton_group`."""
    length, count = group[8], group[9]
    mu = m * length
    return (np.empty((mu + n, mu + n)), np.empty((count, mu * (mu + 1) // 2)),
            np.empty((count, mu, n)), np.empty((count, mu + 1), np.int64), np.empty((count, mu)),
            np.empty((count, n)), np.empty((count, n)), np.empty((count, mu)))


@_jit
def _factor_groups(first, second, sigma, pinned, root0, r_z, r_p, works, P):
    """The factorization of :class:`r50lib.qp.Factorization` for the barrier diagonal
    ``sigma`` (N, m) over the one or two groups of a problem (``second`` with no blocks
    when there is one; :func:`_newton_group`), with the block terms of ``(r_z, r_p)``.
    ``root0`` is the root of the terminal Hessian (zero for none). Writes ``P`` and the
    groups' ``works``; returns :func:`factor`'s code (-1 when every block was factored)."""
    n = root0.shape[0]
    nb = P.shape[0] - 1
    root = root0.copy()
    for a in range(n):
        for c in range(n):
            acc = 0.0
            for b in range(n):
                acc += root0[b, a] * root0[b, c]
            P[nb, a, c] = acc
    out = _newton_group(second, sigma, pinned, root, P, nb, r_z, r_p, works[1])
    if out != -1:
        return out
    return _newton_group(first, sigma, pinned, root, P, works[0][1].shape[0], r_z, r_p, works[0])


@_jit
def _solve_groups(first, second, r_z, r_u, r_p, works, P, dz, du, dlam):
    """:meth:`r50lib.qp.Factorization.solve` after :func:`_factor_groups` (whose block terms
    of ``(r_z, r_p)`` it uses) for the input part ``r_u``: writes ``dz, du, dlam``."""
    n = dz.shape[1]
    nb = P.shape[0] - 1
    c1, c2 = works[0][1].shape[0], works[1][1].shape[0]
    p = np.zeros((nb + 1, n))
    if c2 > 0:
        w = works[1]
        backward(second[4], second[6], w[1], w[2], w[3], second[7], r_u, P, p, c1, w[4], w[5],
                 w[6], w[7])
    w = works[0]
    backward(first[4], first[6], w[1], w[2], w[3], first[7], r_u, P, p, 0, w[4], w[5], w[6], w[7])
    s = np.zeros((nb + 1, n))
    for a in range(n):
        dz[0, a] = 0.0
    _forward_group(first, r_z, r_p, P, p, 0, works[0], s, dz, du, dlam)
    if c2 > 0:
        _forward_group(second, r_z, r_p, P, p, c1, works[1], s, dz, du, dlam)
    for a in range(n):
        dlam[0, a] = p[0, a]


@_jit
def active_set(Phi, Gamma, Hz, Hu, hz, HN, hN, offset, lower, upper, first, second, root, pinned,
               low, up, u, z, lam, tol, budget, cautious):
    """The active-set steps of :func:`r50lib.qp._active_set_steps` (the reference) in one call.

    Each step pins the inputs of the active set ``(low, up)`` (N, m) at their bounds and
    solves the remaining equality-constrained LQ problem exactly (:func:`_factor_groups`
    with the barrier diagonal ``pinned`` on the pinned inputs, zero elsewhere, and
    :func:`_solve_groups`; :func:`residuals` for its right-hand side), then re-classifies
    the inputs: ``cautious``, a pinned input stays pinned while its multiplier has the
    right sign and a free one is pinned at a bound it violates; else by
    ``clip(u - g_u / diag(H_u))``. The problem's arrays are those of :func:`residuals`,
    ``first`` and ``second`` its groups (:func:`_factor_groups`), ``root`` the terminal
    Hessian's root (zero for none); ``u, z, lam`` the starting point (not changed).

    Returns
    -------
    (code, steps, residual, u, z, lam, w_lower, w_upper)
        ``code`` 1 when the KKT residual reached ``tol`` (the point and its multipliers
        follow, ``u`` inside the box), 0 when the steps ran out or an active set repeated,
        -1 when a block's cost-to-go Hessian is only semi-definite and -2 when its input
        part is not positive definite (the reference handles both), after ``steps`` steps.
    """
    N, m = u.shape
    n = z.shape[1]
    sL = 1 if lower.shape[0] > 1 else 0
    sU = 1 if upper.shape[0] > 1 else 0
    sHu = 1 if Hu.shape[0] > 1 else 0
    sG = 1 if Gamma.shape[0] > 1 else 0
    u, z, lam = u.copy(), z.copy(), lam.copy()
    low, up = low.copy(), up.copy()
    pin, inside, sigma, grad = np.empty((N, m)), np.empty((N, m)), np.empty((N, m)), np.empty((N, m))
    r_u, r_z, r_p = np.empty((N, m)), np.empty((N, n)), np.empty((N, n))
    g_u, g_z = np.empty((N, m)), np.empty((N, n))
    no_duals = np.zeros((1, m))
    works = (_group_work(first, n, m), _group_work(second, n, m))
    P = np.empty((first[9] + second[9] + 1, n, n))
    dz, du, dlam = np.empty((N + 1, n)), np.empty((N, m)), np.empty((N + 1, n))
    wl, wu = np.zeros((N, m)), np.zeros((N, m))
    seen = np.empty((budget, 2, N, m), np.bool_)
    new_low, new_up = np.empty((N, m), np.bool_), np.empty((N, m), np.bool_)
    res = np.inf
    have = False                  # residuals hold those at inside (the last step's point)
    for step in range(1, budget + 1):
        same = have
        for k in range(N):
            for q in range(m):
                x = lower[k * sL, q] if low[k, q] else upper[k * sU, q] if up[k, q] else u[k, q]
                pin[k, q] = x
                if x != inside[k, q]:
                    same = False
        if not same:
            residuals(Phi, Gamma, Hz, Hu, hz, HN, hN, offset, lower, upper, pin, z, lam, no_duals,
                      no_duals, r_u, r_z, r_p, g_u, g_z)
        for k in range(N):
            for q in range(m):
                if low[k, q] or up[k, q]:
                    r_u[k, q] = 0.0
                    sigma[k, q] = pinned
                else:
                    sigma[k, q] = 0.0
        code = _factor_groups(first, second, sigma, pinned, root, r_z, r_p, works, P)
        if code != -1:
            return -2 if code < -1 else -1, step, res, u, z, lam, wl, wu
        _solve_groups(first, second, r_z, r_u, r_p, works, P, dz, du, dlam)
        clipped = False
        for k in range(N):
            for q in range(m):
                x = pin[k, q] if low[k, q] or up[k, q] else pin[k, q] + du[k, q]
                u[k, q] = x
                y = min(max(x, lower[k * sL, q]), upper[k * sU, q])
                inside[k, q] = y
                if y != x:
                    clipped = True
        for k in range(N + 1):
            for a in range(n):
                z[k, a] += dz[k, a]
                lam[k, a] += dlam[k, a]
        res = residuals(Phi, Gamma, Hz, Hu, hz, HN, hN, offset, lower, upper, inside, z, lam,
                        no_duals, no_duals, r_u, r_z, r_p, g_u, g_z)
        have = True
        for k in range(N):
            if not clipped:
                for q in range(m):
                    grad[k, q] = g_u[k, q]
                continue
            _input_gradient(Hu[k * sHu], Gamma[k * sG], u[k], lam[k + 1], grad[k])
        if res <= tol:
            for k in range(N):
                for q in range(m):
                    wl[k, q] = max(grad[k, q], 0.0) if low[k, q] else 0.0
                    wu[k, q] = max(-grad[k, q], 0.0) if up[k, q] else 0.0
            return 1, step, res, inside, z, lam, wl, wu
        unchanged = True
        for k in range(N):
            Huk = Hu[k * sHu]
            for q in range(m):
                fixed = low[k, q] or up[k, q]
                lo, hi = lower[k * sL, q], upper[k * sU, q]
                if cautious:
                    a = grad[k, q] >= 0.0 if low[k, q] else not fixed and u[k, q] < lo
                    b = grad[k, q] <= 0.0 if up[k, q] else not fixed and u[k, q] > hi
                else:
                    trial = u[k, q] - (grad[k, q] if fixed else 0.0) / Huk[q, q]
                    a, b = trial < lo, trial > hi
                new_low[k, q], new_up[k, q] = a, b
                if a != low[k, q] or b != up[k, q]:
                    unchanged = False
        if unchanged:
            return 0, step, res, u, z, lam, wl, wu
        for e in range(step - 1):
            repeated = True
            for k in range(N):
                for q in range(m):
                    if seen[e, 0, k, q] != new_low[k, q] or seen[e, 1, k, q] != new_up[k, q]:
                        repeated = False
            if repeated:
                return 0, step, res, u, z, lam, wl, wu
        seen[step - 1, 0] = new_low
        seen[step - 1, 1] = new_up
        low[...] = new_low
        up[...] = new_up
    return 0, budget, res, u, z, lam, wl, wu


@_jit
def _direction(first, second, r_z, r_u, r_p, works, P, sl, su, wl, wu, c_l, c_u, ru, dz, du, dlam,
               dwl, dwu):
    """The Newton direction of :func:`r50lib.qp._direction` for the complementarity targets
    ``c_l, c_u`` after :func:`_factor_groups`: ``ru = r_u + c_l / s_l - c_u / s_u``, the step
    (:func:`_solve_groups`) and ``dw = -(c + w du) / s``. Returns the largest step ``<= 1``
    that keeps the slacks and multipliers positive (:func:`r50lib.qp._step_length`)."""
    N, m = ru.shape
    for k in range(N):
        for q in range(m):
            ru[k, q] = r_u[k, q] + c_l[k, q] / sl[k, q] - c_u[k, q] / su[k, q]
    _solve_groups(first, second, r_z, ru, r_p, works, P, dz, du, dlam)
    worst = 0.0
    for k in range(N):
        for q in range(m):
            d = du[k, q]
            dwl[k, q] = -(c_l[k, q] + wl[k, q] * d) / sl[k, q]
            dwu[k, q] = -(c_u[k, q] - wu[k, q] * d) / su[k, q]
            worst = max(worst, -d / sl[k, q], d / su[k, q], -dwl[k, q] / wl[k, q],
                        -dwu[k, q] / wu[k, q])
    return 1.0 / max(1.0, worst)


@_jit
def interior_step(first, second, root, r_u, r_z, r_p, u, sl, su, wl, wu, z, lam, pinned, to_boundary,
                  second_order_min):
    """One iteration of the interior point of :func:`r50lib.qp.solve` (the reference): from
    the residuals ``r_u, r_z, r_p`` at the point ``(u, z, lam)`` with slacks ``sl, su`` and
    multipliers ``wl, wu`` (N, m), the factorization for the barrier diagonal
    ``w_l / s_l + w_u / s_u`` (:func:`_factor_groups`; ``first``, ``second`` and ``root``
    as in :func:`active_set`), Mehrotra's predictor and corrector (:func:`_direction`; the
    second-order term only after a predictor step of at least ``second_order_min``) and the
    step, ``to_boundary`` of the way to the boundary, taken in place.

    Returns
    -------
    int
        -1 when the step was taken, else :func:`factor`'s code (nothing changed).
    """
    N, m = u.shape
    n = z.shape[1]
    n_c = 2 * N * m
    works = (_group_work(first, n, m), _group_work(second, n, m))
    P = np.empty((first[9] + second[9] + 1, n, n))
    sigma, c_l, c_u, ru = np.empty((N, m)), np.empty((N, m)), np.empty((N, m)), np.empty((N, m))
    dz, du, dlam = np.empty((N + 1, n)), np.empty((N, m)), np.empty((N + 1, n))
    dwl, dwu = np.empty((N, m)), np.empty((N, m))
    mu = 0.0
    for k in range(N):
        for q in range(m):
            sigma[k, q] = wl[k, q] / sl[k, q] + wu[k, q] / su[k, q]
            c_l[k, q] = sl[k, q] * wl[k, q]
            c_u[k, q] = su[k, q] * wu[k, q]
            mu += c_l[k, q] + c_u[k, q]
    mu /= n_c
    code = _factor_groups(first, second, sigma, pinned, root, r_z, r_p, works, P)
    if code != -1:
        return code
    # Predictor (affine scaling) ...
    a = _direction(first, second, r_z, r_u, r_p, works, P, sl, su, wl, wu, c_l, c_u, ru, dz, du,
                   dlam, dwl, dwu)
    mu_aff = 0.0
    for k in range(N):
        for q in range(m):
            d = du[k, q]
            mu_aff += ((sl[k, q] + a * d) * (wl[k, q] + a * dwl[k, q])
                       + (su[k, q] - a * d) * (wu[k, q] + a * dwu[k, q]))
    mu_aff /= n_c
    target = (mu_aff / mu) ** 3 * mu
    # ... then the corrector, with centring and the second-order term.
    second_order = 1.0 if a >= second_order_min else 0.0
    for k in range(N):
        for q in range(m):
            d = second_order * du[k, q]
            c_l[k, q] = sl[k, q] * wl[k, q] + d * dwl[k, q] - target
            c_u[k, q] = su[k, q] * wu[k, q] - d * dwu[k, q] - target
    a = min(1.0, to_boundary * _direction(first, second, r_z, r_u, r_p, works, P, sl, su, wl, wu,
                                          c_l, c_u, ru, dz, du, dlam, dwl, dwu))
    for k in range(N):
        for q in range(m):
            d = a * du[k, q]
            u[k, q] += d
            sl[k, q] += d
            su[k, q] -= d
            wl[k, q] += a * dwl[k, q]
            wu[k, q] += a * dwu[k, q]
    for k in range(N + 1):
        for a_ in range(n):
            z[k, a_] += a * dz[k, a_]
            lam[k, a_] += a * dlam[k, a_]
    return -1
