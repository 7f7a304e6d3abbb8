"""Riccati equations of the linear regulator, paper eqs. (15)-(33).

The paper minimizes (eq. 16, a single integral: NOTES erratum 4)

    J = 1/2 x(t_f)' H x(t_f) + 1/2 int_{t_0}^{t_f} (x' Q x + u' R u) dt

subject to x_dot = A x + B u (eq. 15). With the quadratic value function
J* = 1/2 x' K(t) x (eq. 25, printed with H: erratum 2) the HJB equation (23) gives the
Riccati differential equation (eq. 31)

    -K_dot = Q + K A + A' K - K B R^-1 B' K,    K(t_f) = H,

and, for t_f -> infinity, the algebraic Riccati equation (ARE, eq. 32)

    0 = Q + K A + A' K - K B R^-1 B' K

with the optimal control u* = -R^-1 B' K x (eq. 33). In this module the Riccati
matrix is called ``P`` when it solves the ARE (the name python-control and SciPy use)
and ``K(t)`` for the time-varying solution, as in the paper.

Two ARE solvers are provided: SciPy's generalized-Schur solver (the default) and an
independent implementation of the Hamiltonian-matrix Schur method of Laub (1979)
followed by Newton-Kleinman refinement, used to cross-check it. For many small
problems at once (a weight sweep) :func:`care_eig` solves a whole stack from the
eigenvectors of the Hamiltonian matrices and reports each solution's residual.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from ._validation import (
    as_choice,
    as_finite_array,
    as_finite_float,
    as_system,
    as_weight,
    as_weight_stack,
)

__all__ = ["care", "care_schur", "care_eig", "residual", "riccati_ode", "RiccatiSolution", "METHODS"]

#: ARE solvers accepted by :func:`care`.
METHODS = ("scipy", "schur")


def _check_system(A, B, Q, R):
    A, B = as_system(A, B)
    n, m = B.shape
    Q = as_weight(Q, n, "Q", definite=False)
    R = as_weight(R, m, "R", definite=True)
    return A, B, Q, R


def residual(A, B, Q, R, P) -> float:
    """Relative Frobenius-norm residual of the ARE, eq. (32).

    ``||Q + P A + A' P - P B R^-1 B' P||_F / (||Q||_F + 2 ||P A||_F + ||P B R^-1 B' P||_F)``

    The denominator is the size of the terms that cancel, so the result is about the
    number of correct digits lost, independent of the scaling of the problem.
    """
    A, B, Q, R = _check_system(A, B, Q, R)
    P = as_finite_array(P, "P", shape=A.shape)
    return float(_relative_residual(A, B, Q, R, P))


def _relative_residual(A, B, Q, R, P) -> np.ndarray:
    """:func:`residual` of stacked problems (leading axes broadcast), unchecked."""
    PA = P @ A
    PBRBP = P @ B @ np.linalg.solve(R, np.swapaxes(B, -1, -2) @ P)
    res = Q + PA + np.swapaxes(PA, -1, -2) - PBRBP
    size = [np.linalg.norm(X, axis=(-2, -1)) for X in (res, Q, PA, PBRBP)]
    scale = size[1] + 2 * size[2] + size[3]
    return np.where(scale > 0, size[0] / np.where(scale > 0, scale, 1.0), size[0])


def care_schur(A, B, Q, R, *, newton_steps: int = 2) -> np.ndarray:
    """Stabilizing ARE solution by the Hamiltonian Schur method (Laub 1979).

    The Hamiltonian matrix ``Z = [[A, -B R^-1 B'], [-Q, -A']]`` has the closed-loop
    poles as its stable eigenvalues. With the ordered real Schur form
    ``Z U = U T`` whose leading ``n`` columns span the stable invariant subspace,
    ``P = U21 U11^-1``. ``newton_steps`` Newton-Kleinman iterations
    (``(A - B K)' P + P (A - B K) = -(Q + K' R K)``) then polish the solution.

    Parameters
    ----------
    A, B, Q, R : array_like
        System and weights; ``Q`` positive semi-definite, ``R`` positive definite.
    newton_steps : int, optional
        Refinement steps, default 2.

    Returns
    -------
    numpy.ndarray
        The symmetric stabilizing solution ``P``.

    Raises
    ------
    ValueError
        If the Hamiltonian has eigenvalues on the imaginary axis (the problem is not
        stabilizable/detectable) or ``U11`` is singular.
    """
    A, B, Q, R = _check_system(A, B, Q, R)
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    Z = np.block([[A, -G], [-Q, -A.T]])
    T, U, sdim = sla.schur(Z, output="real", sort="lhp")
    if sdim != n:
        raise ValueError("(A, B, Q) is not stabilizable/detectable: the Hamiltonian matrix has "
                         f"{2 * n - 2 * sdim} eigenvalue(s) on the imaginary axis")
    U11, U21 = U[:n, :n], U[n:, :n]
    if np.linalg.cond(U11) > 1e14:
        raise ValueError("(A, B, Q) is not stabilizable/detectable: U11 is singular")
    P = np.linalg.solve(U11.T, U21.T).T
    P = 0.5 * (P + P.T)
    for _ in range(newton_steps):
        K = np.linalg.solve(R, B.T @ P)
        Acl = A - B @ K
        P = sla.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ R @ K))
        P = 0.5 * (P + P.T)
    return P


def care_eig(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stabilizing ARE solutions (eq. 32) of a stack of problems, from eigenvectors.

    Each problem's Hamiltonian matrix ``Z = [[A, -B R^-1 B'], [-Q, -A']]`` (as in
    :func:`care_schur`) is diagonalized, all problems in one vectorized call. When
    ``Z`` has ``n`` eigenvalues clearly left of the imaginary axis and ``n`` clearly
    right of it (by more than ``1e-12`` times its largest eigenvalue modulus), the
    eigenvectors ``[X1; X2]`` of the left ones span the stable invariant subspace and
    ``P = Re(X2 X1^-1)``; those eigenvalues are the closed-loop poles of
    ``A - B R^-1 B' P``. For many small problems this is several times cheaper than a
    Schur method per problem, but an eigenvector basis is ill-conditioned near
    repeated eigenvalues, so a finite ``P`` is only as good as its residual: accept
    it by the returned residual (:func:`residual`) or solve that problem again with
    :func:`care`.

    Parameters
    ----------
    A : (k, n, n) array_like
    B : (n, m) or (k, n, m) array_like
    Q : (k, n, n) array_like
        Symmetric positive semi-definite state weights.
    R : (k, m, m) array_like
        Symmetric positive definite input weights.

    Returns
    -------
    P : (k, n, n) numpy.ndarray
        Symmetric solutions. NaN where ``Z`` is not finite (``B R^-1 B'`` overflows),
        where its eigenvalues do not split n / n, or where ``X1`` is singular
        (condition number >= 1e14).
    poles : (k, n) numpy.ndarray
        The stable eigenvalues of each ``Z`` (complex); NaN where ``P`` is.
    residual : (k,) numpy.ndarray
        :func:`residual` of each ``P``; NaN where ``P`` is.

    Raises
    ------
    ValueError
        For a wrong shape, a non-finite entry, or a weight that is not symmetric or
        not (semi-)definite (checked as by :func:`care`), naming the argument and the
        index of the problem.

    Examples
    --------
    The double integrator with ``Q = I``, ``R = 1`` (``P = [[sqrt 3, 1], [1, sqrt 3]]``):

    >>> P, poles, res = care_eig([[[0, 1], [0, 0]]], [[0], [1]], [np.eye(2)], [[[1]]])
    >>> np.round(P[0], 6).tolist(), bool(res[0] < 1e-14)
    ([[1.732051, 1.0], [1.0, 1.732051]], True)
    """
    A = as_finite_array(A, "A", ndim=3)
    k, n = A.shape[:2]
    if A.shape != (k, n, n):
        raise ValueError(f"A must have shape k x n x n, got {A.shape}")
    B = as_finite_array(B, "B")
    if B.ndim == 2:
        B = np.broadcast_to(B, (k,) + B.shape)
    if B.ndim != 3 or B.shape[:2] != (k, n):
        raise ValueError(f"B must have shape {n} x m or {k} x {n} x m, got {B.shape}")
    m = B.shape[2]
    Q = as_weight_stack(Q, k, n, "Q", definite=False)
    R = as_weight_stack(R, k, m, "R", definite=True)
    P = np.full((k, n, n), np.nan)
    poles = np.full((k, n), np.nan, dtype=complex)
    res = np.full(k, np.nan)
    Z = np.empty((k, 2 * n, 2 * n))
    Z[:, :n, :n] = A
    with np.errstate(over="ignore", invalid="ignore"):
        Z[:, :n, n:] = -B @ np.linalg.solve(R, np.swapaxes(B, -1, -2))
    Z[:, n:, :n] = -Q
    Z[:, n:, n:] = -np.swapaxes(A, -1, -2)
    finite = np.flatnonzero(np.isfinite(Z).all(axis=(1, 2)))
    if finite.size == 0:
        return P, poles, res
    w, V = np.linalg.eig(Z[finite])
    margin = 1e-12 * np.abs(w).max(axis=1, keepdims=True)
    split = (((w.real < -margin).sum(axis=1) == n) & ((w.real > margin).sum(axis=1) == n))
    order = np.argsort(w.real, axis=1)[:, :n]
    X = np.take_along_axis(V, order[:, None, :], axis=2)
    X1t, X2t = np.swapaxes(X[:, :n], -1, -2), np.swapaxes(X[:, n:], -1, -2)
    with np.errstate(all="ignore"):
        ok = split & (np.linalg.cond(X1t) < 1e14)
    if not ok.any():
        return P, poles, res
    rows = finite[ok]
    Pk = np.swapaxes(np.linalg.solve(X1t[ok], X2t[ok]), -1, -2).real
    P[rows] = 0.5 * (Pk + np.swapaxes(Pk, -1, -2))
    poles[rows] = np.take_along_axis(w[ok], order[ok], axis=1)
    res[rows] = _relative_residual(A[rows], B[rows], Q[rows], R[rows], P[rows])
    return P, poles, res


def care(A, B, Q, R, method: str = "scipy") -> np.ndarray:
    """Stabilizing solution of the algebraic Riccati equation, eq. (32).

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    Q : scalar, (n,) or (n, n) array_like
        State weight, positive semi-definite (a scalar means ``Q I``).
    R : scalar, (m,) or (m, m) array_like
        Input weight, positive definite.
    method : {"scipy", "schur"}
        ``"scipy"``: :func:`scipy.linalg.solve_continuous_are`; ``"schur"``:
        :func:`care_schur`, the independent implementation in this module.

    Returns
    -------
    P : (n, n) numpy.ndarray
        Symmetric, such that ``A - B R^-1 B' P`` is Hurwitz.
    """
    as_choice(method, "method", METHODS)
    A, B, Q, R = _check_system(A, B, Q, R)
    if method == "schur":
        return care_schur(A, B, Q, R)
    try:
        P = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"(A, B, Q) is not stabilizable/detectable: {exc}") from None
    return 0.5 * (P + P.T)


@dataclass(frozen=True)
class RiccatiSolution:
    """Solution K(t) of the Riccati differential equation (31).

    Attributes
    ----------
    t : (k,) numpy.ndarray
        Increasing times from ``t_0 = 0`` to ``t_f``.
    K : (k, n, n) numpy.ndarray
        ``K[i]`` is K(t[i]); ``K[-1]`` equals the terminal weight ``H``.
    """

    t: np.ndarray
    K: np.ndarray

    def gain(self, B, R) -> np.ndarray:
        """Time-varying gains ``R^-1 B' K(t)`` of eq. (21), shape (k, m, n)."""
        B = np.asarray(B, float)
        R = as_weight(R, B.shape[1], "R", definite=True)
        return np.linalg.solve(R, np.einsum("ji,tjk->tik", B, self.K))


def riccati_ode(A, B, Q, R, H, t_f, t_eval=None, *, rtol: float = 1e-9,
                atol: float = 1e-12) -> RiccatiSolution:
    """Integrate the Riccati differential equation (31) backward from ``K(t_f) = H``.

    In reversed time ``s = t_f - t`` the equation reads
    ``dK/ds = Q + K A + A' K - K B R^-1 B' K`` with ``K(s=0) = H``, integrated with a
    stiff solver (the fast rotor modes make it stiff). As ``t_f`` grows, ``K(0)``
    converges to the stabilizing ARE solution (eq. 32).

    Parameters
    ----------
    A, B, Q, R : array_like
        As in :func:`care`.
    H : scalar, (n,) or (n, n) array_like
        Terminal weight of eq. (16), symmetric positive semi-definite (eq. 17).
    t_f : float
        Final time, > 0 (``t_0 = 0``).
    t_eval : array_like, optional
        Times in ``[0, t_f]`` at which to return K(t); default 201 equally spaced.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    RiccatiSolution
    """
    A, B, Q, R = _check_system(A, B, Q, R)
    n = A.shape[0]
    H = as_weight(H, n, "H", definite=False)
    t_f = as_finite_float(t_f, "t_f", positive=True)
    if t_eval is None:
        t_eval = np.linspace(0.0, t_f, 201)
    t_eval = as_finite_array(t_eval, "t_eval", ndim=1)
    if t_eval.size == 0 or t_eval.min() < 0 or t_eval.max() > t_f or np.any(np.diff(t_eval) <= 0):
        raise ValueError("t_eval must be non-empty, strictly increasing and inside [0, t_f]")
    G = B @ np.linalg.solve(R, B.T)

    def rhs(_s, k):
        K = k.reshape(n, n)
        KA = K @ A
        dK = Q + KA + KA.T - K @ G @ K
        return (0.5 * (dK + dK.T)).ravel()

    s_eval = (t_f - t_eval)[::-1]
    sol = solve_ivp(rhs, (0.0, t_f), H.ravel(), method="LSODA", t_eval=s_eval,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"Riccati ODE integration failed: {sol.message}")
    K = sol.y.T.reshape(-1, n, n)[::-1]
    return RiccatiSolution(t=t_eval.copy(), K=K)
