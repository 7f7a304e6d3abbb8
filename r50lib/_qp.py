"""A structure-exploiting interior-point solver for box-constrained LQ problems.

Private engine of :mod:`r50lib.bounded`. The problem is

.. math::

    \\min_{u, z} \\; f = \\sum_{k=1}^{N} \\left(\\tfrac12 z_k^T H_z z_k + h_k^T z_k\\right)
        + \\sum_{k=0}^{N-1} \\tfrac12 u_k^T H_u u_k
        + \\tfrac12 z_N^T H_N z_N + h_N^T z_N

    \\text{s.t.} \\quad z_{k+1} = \\Phi z_k + \\Gamma u_k, \\quad z_0 \\text{ given}, \\qquad
    l \\le u_k \\le h,

with ``H_z`` and the optional terminal weight ``H_N`` positive semi-definite and ``H_u``
positive definite: the discrete form of the bounded problem of eqs. (44)-(48). It is
solved by a primal-dual interior point method (Mehrotra's predictor-corrector) on the
box constraints. Every Newton step is a time-varying unconstrained LQ problem (the
barrier adds the diagonal ``Sigma_k = w_l/s_l + w_u/s_u`` to ``H_u``), solved by a
backward Riccati recursion and a forward pass, so one step costs O(N) and never forms
the (N (n + m))-sized KKT matrix.

Speed in Python comes from *partial condensing*: the stages are grouped into blocks
of ``L`` steps, each block is condensed once into a single stage with ``m L`` inputs
(time-invariant matrices, precomputed), and the Riccati recursion runs over the
N / L blocks. Within-block work is batched over all blocks with numpy. The recursion
itself is the numerically stable way to handle an open-loop unstable plant over a long
horizon: the states and costates are always propagated in closed loop, never by
simulating the optimal input open loop (which grows the plant's unstable mode by
``exp(0.36 t)`` and loses every digit after a minute of flight).

The costate ``lam[k]`` (k = 0..N) is the multiplier of the dynamics, i.e. the
gradient of the optimal cost-to-go ``f`` with respect to ``z_k``; ``lam[0] = Phi' lam[1]``.
At the optimum ``u_k = clamp(-H_u^-1 Gamma' lam[k+1])`` for diagonal ``H_u`` (eq. 56).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, lapack

__all__ = ["BoxLQ", "BoxLQSolution", "Condenser", "solve", "sparse_qp", "solve_osqp",
           "projected_residual"]


@dataclass(frozen=True)
class BoxLQ:
    """Data of a box-constrained LQ problem (see the module docstring).

    Attributes
    ----------
    Phi : (n, n) numpy.ndarray
    Gamma : (n, m) numpy.ndarray
    z0 : (n,) numpy.ndarray
    Hz : (n, n) numpy.ndarray
        Symmetric positive semi-definite state weight (time-invariant).
    hz : (N, n) numpy.ndarray
        Linear state cost for z_1..z_N.
    Hu : (m, m) numpy.ndarray
        Symmetric positive definite input weight.
    lower, upper : (m,) numpy.ndarray
        Bounds, ``lower < upper``.
    terminal : (HN, hN), optional
        Extra terminal cost ``1/2 z_N' HN z_N + hN' z_N`` (HN symmetric PSD); none by
        default.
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

    @property
    def steps(self) -> int:
        """Number of stages N."""
        return self.hz.shape[0]

    def objective(self, z, u) -> float:
        """``f`` of the module docstring for states ``z`` (N + 1, n) and inputs ``u``."""
        zk = z[1:]
        f = (0.5 * np.einsum("ki,ij,kj->", zk, self.Hz, zk) + np.sum(self.hz * zk)
             + 0.5 * np.einsum("ki,ij,kj->", u, self.Hu, u))
        if self.terminal is not None:
            HN, hN = self.terminal
            f += 0.5 * z[-1] @ HN @ z[-1] + hN @ z[-1]
        return float(f)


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


class Condenser:
    """Time-invariant condensed blocks and the Riccati factorization of a Newton step.

    Parameters
    ----------
    Phi, Gamma, Hz, Hu : numpy.ndarray
        As in :class:`BoxLQ`.
    block : int
        Stages per condensed block, >= 1.

    Notes
    -----
    A block of ``l`` stages starting at ``s = z_{k0}`` with stacked inputs
    ``U = [u_{k0}; ...; u_{k0+l-1}]`` has ``z_{k0+j} = Phi^j s + G_j U + rho_j``
    (``rho`` the propagated primal residuals) and the block cost is a quadratic in
    ``(U, s)`` whose Hessian ``C0`` is time-invariant. With ``T = [G_l, Phi^l]`` the
    Riccati step over a block is ``W = T' P T + C0 + diag(Sigma, 0)``,
    ``P <- W_ss - W_sU W_UU^-1 W_Us`` (one Cholesky of size ``m l``).
    """

    def __init__(self, Phi, Gamma, Hz, Hu, block: int):
        self.Phi = np.asarray(Phi, float)
        self.Gamma = np.asarray(Gamma, float)
        self.Hz = np.asarray(Hz, float)
        self.Hu = np.asarray(Hu, float)
        self.block = int(block)
        self._cache: dict[int, dict[str, np.ndarray]] = {}

    def matrices(self, length: int) -> dict[str, np.ndarray]:
        """Condensed matrices of a block of ``length`` stages (cached)."""
        if length in self._cache:
            return self._cache[length]
        Phi, Gamma, Hz = self.Phi, self.Gamma, self.Hz
        n, m = Gamma.shape
        powers = [np.eye(n)]
        for _ in range(length):
            powers.append(Phi @ powers[-1])
        A = np.stack(powers[1:])                      # (l, n, n): Phi^j, j = 1..l
        G = np.zeros((length, n, m * length))          # z_{k0+j} = ... + G[j-1] U
        for j in range(1, length + 1):
            for i in range(j):
                G[j - 1, :, i * m:(i + 1) * m] = powers[j - 1 - i] @ Gamma
        A_flat = A.reshape(length * n, n)
        G_flat = G.reshape(length * n, m * length)
        HzA = np.einsum("ab,jbc->jac", Hz, A).reshape(length * n, n)
        HzG = np.einsum("ab,jbc->jac", Hz, G).reshape(length * n, m * length)
        mu = m * length
        C0 = np.empty((mu + n, mu + n))
        C0[:mu, :mu] = G_flat.T @ HzG + np.kron(np.eye(length), self.Hu)
        C0[:mu, mu:] = HzG.T @ A_flat
        C0[mu:, :mu] = C0[:mu, mu:].T
        C0[mu:, mu:] = A_flat.T @ HzA
        T = np.hstack([G[-1], A[-1]])
        # Within-block propagation as single products on row-stacked blocks:
        # rho_j = sum_{i <= j} Phi^(j-i) r_i (primal residuals), and the adjoint
        # lam_j = sum_{i >= j} (Phi')^(i-j) g_i + (Phi')^(l-1-j) lam_next.
        Rt = np.zeros((length * n, length * n))
        for i in range(length):
            for j in range(i, length):
                Rt[i * n:(i + 1) * n, j * n:(j + 1) * n] = powers[j - i].T
        Nop = np.hstack([powers[length - 1 - j] for j in range(length)])
        out = {"A": A, "G": G, "A_flat": A_flat, "G_flat": G_flat, "C0": C0, "T": T,
               "GL": G[-1], "AL": A[-1], "Rt": Rt, "Lop": Rt.T.copy(), "Nop": Nop}
        self._cache[length] = out
        return out

    def groups(self, steps: int) -> list[tuple[int, int, int]]:
        """``(start, length, count)`` of the runs of equal-length blocks covering ``steps``."""
        full, rest = divmod(steps, self.block)
        out = []
        if full:
            out.append((0, self.block, full))
        if rest:
            out.append((full * self.block, rest, 1))
        return out

    def factor(self, sigma: np.ndarray, terminal: np.ndarray | None = None) -> Factorization:
        """Riccati factorization for the barrier diagonal ``sigma`` (N, m).

        ``terminal`` is the extra terminal Hessian ``H_N`` (the cost-to-go after z_N).
        """
        return Factorization(self, sigma, terminal)


class Factorization:
    """Backward Riccati recursion over condensed blocks for one barrier diagonal.

    Per block ``b``: the Cholesky factor of ``W_UU``, the feedback
    ``U = -K_b s - k_b`` (``K_b = W_UU^-1 W_Us``) and the closed-loop block transition
    ``Acl_b = Phi^l - G_l K_b``; ``P[b]`` is the cost-to-go Hessian at the block start.
    """

    def __init__(self, condenser: Condenser, sigma: np.ndarray, terminal=None):
        self.c = condenser
        steps, m = sigma.shape
        n = condenser.Phi.shape[0]
        self.steps, self.n, self.m = steps, n, m
        self.groups = condenser.groups(steps)
        self.blocks = [(start + b * length, length)
                       for start, length, count in self.groups for b in range(count)]
        nb = len(self.blocks)
        self.chol: list[np.ndarray] = [None] * nb       # type: ignore[list-item]
        gains: list[np.ndarray] = [None] * nb            # type: ignore[list-item]
        self.P = np.zeros((nb + 1, n, n))               # P[b]: cost-to-go at block start
        if terminal is not None:
            self.P[nb] = terminal
        for b in range(nb - 1, -1, -1):
            k0, length = self.blocks[b]
            mats = condenser.matrices(length)
            T = mats["T"]
            mu = m * length
            W = T.T @ self.P[b + 1] @ T
            W += mats["C0"]
            W.flat[0:mu * (mu + n + 1):mu + n + 1] += sigma[k0:k0 + length].ravel()
            L, info = lapack.dpotrf(W[:mu, :mu], lower=1, clean=1)
            if info != 0:
                raise np.linalg.LinAlgError("the condensed Newton matrix is not positive definite")
            X = blas.dtrsm(1.0, L, W[:mu, mu:], lower=1)
            self.chol[b] = L
            gains[b] = blas.dtrsm(1.0, L, X, lower=1, trans_a=1)
            P = W[mu:, mu:] - X.T @ X
            # Keep P exactly symmetric: the skew part would grow with the unstable modes.
            np.add(P, P.T, out=self.P[b])
            self.P[b] *= 0.5
        self.K: list[np.ndarray] = []                    # per group, (count, m l, n)
        self.Acl = np.empty((nb, n, n))
        bi = 0
        for _, length, count in self.groups:
            mats = condenser.matrices(length)
            K = np.stack(gains[bi:bi + count])
            self.K.append(K)
            self.Acl[bi:bi + count] = mats["AL"] - mats["GL"] @ K
            bi += count

    def solve(self, rz: np.ndarray, ru: np.ndarray, rp: np.ndarray):
        """Solve the Newton LQ problem.

        ``min sum_k 1/2 dz_k' Hz dz_k + rz_k' dz_k + 1/2 du_k' (Hu + Sigma_k) du_k + ru_k' du_k``
        (plus ``1/2 dz_N' H_N dz_N`` with the factorization's terminal Hessian) subject to
        ``dz_{k+1} = Phi dz_k + Gamma du_k + rp_k``, ``dz_0 = 0``.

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
        c, n, m = self.c, self.n, self.m
        Hz = c.Hz
        steps, nb = self.steps, len(self.blocks)
        # Batched over blocks: propagated residuals rho, the block's linear terms and
        # the affine part e_b of the cost-to-go gradient recursion.
        rho, qU0 = [], []
        e = np.empty((nb, n))
        rho_end = np.empty((nb, n))
        bi = 0
        for (start, length, count), K in zip(self.groups, self.K, strict=True):
            mats = c.matrices(length)
            sl = slice(start, start + length * count)
            rho_g = rp[sl].reshape(count, length * n) @ mats["Rt"]
            g = (rho_g.reshape(count, length, n) @ Hz).reshape(count, -1)
            g += rz[sl].reshape(count, length * n)
            qU = g @ mats["G_flat"] + ru[sl].reshape(count, length * m)
            e[bi:bi + count] = g @ mats["A_flat"] - np.einsum("cun,cu->cn", K, qU)
            rho_end[bi:bi + count] = rho_g[:, -n:]
            rho.append(rho_g)
            qU0.append(qU)
            bi += count
        pr = np.einsum("bij,bj->bi", self.P[1:], rho_end)
        # Backward: p_b = Acl_b' (P_{b+1} rho_b + p_{b+1}) + e_b.
        p = np.zeros((nb + 1, n))
        Acl = self.Acl
        for b in range(nb - 1, -1, -1):
            p[b] = (pr[b] + p[b + 1]) @ Acl[b] + e[b]
        v = pr + p[1:]                                   # gradient of the next cost-to-go
        # Feedforward k_b = W_UU^-1 (qU0_b + G_l' v_b) and the forward pass.
        ks = []
        offset = np.empty((nb, n))
        bi = 0
        for (_, length, count), qU in zip(self.groups, qU0, strict=True):
            mats = c.matrices(length)
            rhs = qU + v[bi:bi + count] @ mats["GL"]
            k = np.stack([lapack.dpotrs(self.chol[bi + i], rhs[i], lower=1)[0]
                          for i in range(count)])
            offset[bi:bi + count] = rho_end[bi:bi + count] - k @ mats["GL"].T
            ks.append(k)
            bi += count
        s = np.zeros((nb + 1, n))
        for b in range(nb):
            s[b + 1] = Acl[b] @ s[b] + offset[b]
        du = np.empty((steps, m))
        dz = np.zeros((steps + 1, n))
        dlam = np.zeros((steps + 1, n))
        bi = 0
        for (start, length, count), K, k, rho_g in zip(self.groups, self.K, ks, rho, strict=True):
            mats = c.matrices(length)
            sl = slice(start, start + length * count)
            sb = s[bi:bi + count]
            Ug = -(np.einsum("cun,cn->cu", K, sb) + k)
            du[sl] = Ug.reshape(-1, m)
            zg = (sb @ mats["A_flat"].T + Ug @ mats["G_flat"].T + rho_g)
            dz[start + 1:start + 1 + length * count] = zg.reshape(-1, n)
            # Costate: the next block's cost-to-go gradient at the block end, the
            # adjoint recursion inside the block (short, so stable).
            nxt = np.einsum("cab,cb->ca", self.P[bi + 1:bi + 1 + count], s[bi + 1:bi + 1 + count])
            nxt += p[bi + 1:bi + 1 + count]
            g = (zg.reshape(count, length, n) @ Hz).reshape(count, -1)
            g += rz[sl].reshape(count, length * n)
            lam = g @ mats["Lop"] + nxt @ mats["Nop"]
            dlam[start + 1:start + 1 + length * count] = lam.reshape(-1, n)
            bi += count
        dlam[0] = p[0]
        return dz, du, dlam


def projected_residual(problem: BoxLQ, u: np.ndarray, lam: np.ndarray) -> float:
    """``max_k |u_k - clamp(u_k - D^-1 (H_u u_k + Gamma' lam_{k+1}))|``, ``D = diag(H_u)``.

    For diagonal ``H_u`` this is ``max_k |u_k - clamp(-H_u^-1 Gamma' lam_{k+1})|``, the
    violation of eq. (56). For any ``H_u`` it is zero exactly at the optimum (a projected
    gradient step with a positive diagonal scaling is a valid optimality measure; a full
    ``H_u^-1`` scaling is not).
    """
    grad = u @ problem.Hu + lam[1:] @ problem.Gamma
    return box_residual(u, grad, np.diag(problem.Hu), problem.lower, problem.upper)


def box_residual(u: np.ndarray, grad: np.ndarray, scale: np.ndarray, lower, upper) -> float:
    """``max |u - clamp(u - grad / scale, lower, upper)|``: zero exactly at a box optimum."""
    return float(np.max(np.abs(u - np.clip(u - grad / scale, lower, upper)), initial=0.0))


#: Cold start: the initial inputs keep this fraction of the box width from each bound.
_MARGIN = 0.05
#: Warm start: the same for a shifted previous solution, and the floor of its duals
#: relative to their largest value.
_WARM_MARGIN = 0.01
#: Fraction of the step to the boundary of the positive orthant that is taken.
_TO_BOUNDARY = 0.995
#: Mehrotra's second-order correction is used only after an affine step this long.
_SECOND_ORDER_MIN_STEP = 0.1


def _terminal_hessian(problem: BoxLQ) -> np.ndarray | None:
    return None if problem.terminal is None else problem.terminal[0]


def _residuals(problem: BoxLQ, u, z, lam, wl, wu):
    Phi, Gamma = problem.Phi, problem.Gamma
    r_u = u @ problem.Hu + lam[1:] @ Gamma - wl + wu
    r_z = z[1:] @ problem.Hz + problem.hz - lam[1:]
    r_z[:-1] += lam[2:] @ Phi
    if problem.terminal is not None:
        HN, hN = problem.terminal
        r_z[-1] += HN @ z[-1] + hN
    r_p = z[:-1] @ Phi.T + u @ Gamma.T - z[1:]
    return r_u, r_z, r_p


def _direction(fac, residuals, point, targets):
    """Newton direction; ``targets`` are the complementarity residuals ``s w - sigma mu``."""
    r_u, r_z, r_p = residuals
    sl, su, wl, wu = point
    c_l, c_u = targets
    dz, du, dlam = fac.solve(r_z, r_u + c_l / sl - c_u / su, r_p)
    dwl = -(c_l + wl * du) / sl
    dwu = -(c_u - wu * du) / su
    return dz, du, dlam, dwl, dwu


def _step_length(pairs) -> float:
    """Largest ``a <= 1`` keeping every ``v + a dv > 0`` (``v > 0``): ``1 / max(1, -dv/v)``."""
    worst = max(float(np.max(-dv / v, initial=0.0)) for v, dv in pairs)
    return 1.0 / max(1.0, worst)


def _starting_point(problem: BoxLQ, condenser: Condenser):
    """Cold start: the unconstrained optimum scaled into the box, and balanced duals.

    With ``z_0 = 0`` a scaled unconstrained solution ``(theta u, theta z)`` still obeys the
    dynamics, so the interior point method starts primal feasible. The bound
    multipliers start at the level that makes the initial complementarity gap equal the
    cost gap between that point and the unconstrained optimum (a lower bound).
    """
    N, (n, m) = problem.steps, problem.Gamma.shape
    lo, hi = problem.lower, problem.upper
    margin = _MARGIN * (hi - lo)
    u = np.zeros((N, m))
    z = np.tile(problem.z0, (N + 1, 1))
    lam = np.zeros((N + 1, n))
    r_u, r_z, r_p = _residuals(problem, u, z, lam, 0.0, 0.0)
    dz, du, dlam = condenser.factor(np.zeros((N, m)), _terminal_hessian(problem)).solve(
        r_z, r_u, r_p)
    f_unc = problem.objective(z + dz, du)
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(du > 0, (hi - margin) / du, np.where(du < 0, (lo + margin) / du, np.inf))
    theta = float(np.clip(np.min(room, initial=np.inf), 0.0, 1.0))
    u = np.clip(theta * du, lo + margin, hi - margin)
    z = z + theta * dz
    lam = lam + dlam
    gap = max(problem.objective(z, u) - f_unc, 0.0) / (2 * N * m)
    w0 = max(1.0, 2.0 * gap / float(np.mean(hi - lo)))
    return u, z, lam, np.full((N, m), w0), np.full((N, m), w0)


def solve(problem: BoxLQ, tol: float = 1e-6, max_iter: int = 100, *, block: int = 10,
          warm: BoxLQSolution | None = None, condenser: Condenser | None = None) -> BoxLQSolution:
    """Solve a :class:`BoxLQ` by Mehrotra's predictor-corrector interior point method.

    Parameters
    ----------
    problem : BoxLQ
    tol : float
        Stop when the projected residual (:func:`projected_residual`, in the units of
        u) and the primal and dual residuals of the dynamics, scaled by
        ``1 + max|z|`` and ``1 + max|H_z z + h|``, are all <= tol.
    max_iter : int
        Newton iterations allowed (each one factorization and two solves).
    block : int
        Stages per condensed block (speed only; the answer does not depend on it).
    warm : BoxLQSolution, optional
        A solution of a problem with the same N (e.g. a shifted MPC solution), used as
        the starting point after being pushed inside the box.
    condenser : Condenser, optional
        The precomputed blocks of an earlier call with the same ``Phi, Gamma, Hz, Hu``.

    Returns
    -------
    BoxLQSolution
        ``converged`` is False when ``max_iter`` was reached first.
    """
    start = time.perf_counter()
    N, m = problem.steps, problem.Gamma.shape[1]
    lo, hi = problem.lower, problem.upper
    width = hi - lo
    if condenser is None:
        condenser = Condenser(problem.Phi, problem.Gamma, problem.Hz, problem.Hu, block)
    if warm is None:
        u, z, lam, wl, wu = _starting_point(problem, condenser)
    else:
        u = np.clip(warm.u, lo + _WARM_MARGIN * width, hi - _WARM_MARGIN * width)
        z, lam = warm.z.copy(), warm.lam.copy()
        z[0] = problem.z0
        wl, wu = warm.w_lower.copy(), warm.w_upper.copy()
        floor = _WARM_MARGIN * max(1.0, float(np.max(wl)), float(np.max(wu)))
        np.maximum(wl, floor, out=wl)
        np.maximum(wu, floor, out=wu)
    n_c = 2 * N * m
    # The slacks are carried (not recomputed from u): near a bound u - lower loses
    # every digit, while the updates below keep them strictly positive.
    sl, su = u - lo, hi - u
    converged, res, it = False, np.inf, 0
    while True:
        r_u, r_z, r_p = _residuals(problem, u, z, lam, wl, wu)
        scale_p = 1.0 + float(np.max(np.abs(z)))
        scale_d = 1.0 + float(np.max(np.abs(z[1:] @ problem.Hz + problem.hz)))
        res = max(float(np.max(np.abs(r_p))) / scale_p,
                  float(np.max(np.abs(r_z))) / scale_d,
                  projected_residual(problem, u, lam))
        if res <= tol:
            converged = True
            break
        if it == max_iter:
            break
        it += 1
        mu = (np.sum(sl * wl) + np.sum(su * wu)) / n_c
        fac = condenser.factor(wl / sl + wu / su, _terminal_hessian(problem))
        residuals, point = (r_u, r_z, r_p), (sl, su, wl, wu)
        # Predictor (affine scaling) ...
        _, du, _, dwl, dwu = _direction(fac, residuals, point, (sl * wl, su * wu))
        a = _step_length(((sl, du), (su, -du), (wl, dwl), (wu, dwu)))
        mu_aff = (np.sum((sl + a * du) * (wl + a * dwl))
                  + np.sum((su - a * du) * (wu + a * dwu))) / n_c
        sigma = (mu_aff / mu) ** 3
        # ... then the corrector, with centring and the second-order term. After a
        # poor predictor (short affine step) the second-order term is unreliable and
        # can make the iterates swing an input from bound to bound: drop it then.
        second = 1.0 if a >= _SECOND_ORDER_MIN_STEP else 0.0
        dz, du, dlam, dwl, dwu = _direction(fac, residuals, point,
                                            (sl * wl + second * du * dwl - sigma * mu,
                                             su * wu - second * du * dwu - sigma * mu))
        a = min(1.0, _TO_BOUNDARY * _step_length(((sl, du), (su, -du), (wl, dwl), (wu, dwu))))
        u += a * du
        sl += a * du
        su -= a * du
        z += a * dz
        lam += a * dlam
        wl += a * dwl
        wu += a * dwu
    # The iterates stay strictly inside the box up to rounding (u and its slacks are
    # updated separately); remove any last-digit excursion.
    np.clip(u, lo, hi, out=u)
    return BoxLQSolution(u=u, z=z, lam=lam, w_lower=wl, w_upper=wu, iterations=it,
                         converged=converged, residual=res,
                         solve_time=time.perf_counter() - start)


def sparse_qp(problem: BoxLQ):
    """The same problem as one generic sparse QP, in OSQP's form.

    ``min 1/2 x' P x + q' x`` subject to ``l <= A x <= h`` with
    ``x = [u_0, ..., u_{N-1}, z_1, ..., z_N]``: the dynamics as equality rows
    ``z_{k+1} - Phi z_k - Gamma u_k = 0`` (``Phi z_0`` on the right for k = 0) and the
    box as identity rows. This is the reference formulation used in the tests and
    benchmarks, not the method.

    Returns
    -------
    P : scipy.sparse.csc_matrix
        Upper triangle of the Hessian.
    q, A, lower, upper
    """
    import scipy.sparse as sp

    N, (n, m) = problem.steps, problem.Gamma.shape
    eye_N = sp.identity(N, format="csc")
    P = sp.block_diag([sp.kron(eye_N, problem.Hu), sp.kron(eye_N, problem.Hz)], format="lil")
    q = np.concatenate([np.zeros(N * m), problem.hz.ravel()])
    if problem.terminal is not None:
        HN, hN = problem.terminal
        P[-n:, -n:] = P[-n:, -n:].toarray() + HN
        q[-n:] += hN
    shift = sp.eye(N, N, k=-1, format="csc")              # z_k feeds row k (k >= 1)
    A_dyn = sp.hstack([sp.kron(eye_N, -problem.Gamma),
                       sp.kron(eye_N, np.eye(n)) - sp.kron(shift, problem.Phi)])
    A_box = sp.hstack([sp.identity(N * m), sp.csc_matrix((N * m, N * n))])
    A = sp.vstack([A_dyn, A_box], format="csc")
    rhs = np.zeros(N * n)
    rhs[:n] = problem.Phi @ problem.z0
    lower = np.concatenate([rhs, np.tile(problem.lower, N)])
    upper = np.concatenate([rhs, np.tile(problem.upper, N)])
    return sp.triu(P.tocsc(), format="csc"), q, A, lower, upper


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
    import osqp

    N, (n, m) = problem.steps, problem.Gamma.shape
    P, q, A, lower, upper = sparse_qp(problem)
    start = time.perf_counter()
    solver = osqp.OSQP()
    solver.setup(P, q, A, lower, upper, eps_abs=tol, eps_rel=tol, polishing=True,
                 max_iter=max_iter, verbose=False)
    res = solver.solve(raise_error=False)
    elapsed = time.perf_counter() - start
    u = res.x[:N * m].reshape(N, m)
    z = np.vstack([problem.z0, res.x[N * m:].reshape(N, n)])
    info = {"status": res.info.status, "iterations": int(res.info.iter),
            "polished": res.info.status_polish == 1, "solve_time": elapsed}
    return u, z, info
