"""Riccati equations of the linear regulator, paper eqs. (15)-(33) (one concept: every
Riccati solver of the package and the one check of their answers).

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
eigenvectors of the Hamiltonian matrices and reports each solution's residual. The
sampled-data trackers use the discrete ARE of the zero-order-hold model, :func:`dare`,
and its optimal gain, :func:`dlqr` (every discrete LQR design of the package).

Every solver checks what it returns, the same way (:data:`MARGIN`,
:data:`MAX_RESIDUAL`): before solving, that no mode on or beyond the stability
boundary is uncontrollable or unseen by ``Q`` (the PBH test: a deterministic refusal of
a problem without a stabilizing solution, whatever the solver underneath would do with
it); after, that the closed loop is stable by a margin above rounding and that the
solution satisfies its equation to a small relative residual. A solution that fails is
refused with a ``ValueError`` saying which check failed (:func:`care_eig` marks it NaN
instead).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ._validation import (
    as_choice,
    as_finite_array,
    as_finite_float,
    as_system,
    as_weight,
    as_weight_stack,
)

__all__ = ["care", "care_schur", "care_eig", "dare", "dlqr", "residual", "riccati_ode", "RiccatiSolution",
           "METHODS", "MARGIN", "MAX_RESIDUAL"]

#: ARE solvers accepted by :func:`care`.
METHODS = ("scipy", "schur")
#: Relative size below which a computed quantity is rounding (about 450 machine
#: epsilons). A closed-loop pole whose real part is within ``MARGIN`` times the largest
#: closed-loop pole modulus of the imaginary axis (a discrete pole within ``MARGIN`` of
#: the unit circle) is on it, and a mode of ``A`` whose PBH distance (smallest over
#: largest singular value of ``[A - lambda I, B]``, ``B`` scaled to the Frobenius norm of
#: ``A``) is below ``MARGIN`` is uncontrollable. Both are scale-free. Measured on the R-50
#: tracking problem: an uncontrollable mode on the axis (the misprinted eq. 42, NOTES
#: erratum 1) leaves its pole at 4e-17 of the largest pole modulus and has a PBH distance
#: of 1e-17; the slowest legitimate designs of :data:`r50lib.tracking.WEIGHT_RANGE` keep
#: their slowest pole at 1.6e-11 of it (eta = 1e8) and a PBH distance of 5e-11 (eta = 1e-8).
#: So ``1e-13`` leaves two decades on either side; a margin such as sqrt(eps) = 1.5e-8
#: would refuse designs that are stable and accurate.
MARGIN = 1e-13
#: Largest relative residual (:func:`residual`) of a returned solution: it then solves
#: the equation of data perturbed by at most this relative amount. The most distant
#: weights :func:`r50lib.tracking.design` accepts reach 4e-8 (eta = 1e-8); a solution
#: that is not the stabilizing one, or no solution at all, misses by far more (the
#: misprinted eq. 42: 0.13).
MAX_RESIDUAL = 1e-6


def _check_system(A, B, Q, R):
    A, B = as_system(A, B)
    n, m = B.shape
    Q = as_weight(Q, n, "Q", definite=False)
    R = as_weight(R, m, "R", definite=True)
    return A, B, Q, R


def residual(A, B, Q, R, P, *, discrete: bool = False) -> float:
    """Relative Frobenius-norm residual of the ARE, eq. (32), or of the discrete ARE.

    ``||Q + P A + A' P - P B R^-1 B' P||_F / (||Q||_F + 2 ||P A||_F + ||P B R^-1 B' P||_F)``,
    or with ``discrete=True`` (the equation of :func:`dare`, ``G = A' P B (R + B' P B)^-1 B' P A``)
    ``||Q + A' P A - G - P||_F / (||Q||_F + ||A' P A||_F + ||G||_F + ||P||_F)``.

    The denominator is the size of the terms that cancel, so the result is about the
    number of correct digits lost, independent of the scaling of the problem.
    """
    A, B, Q, R = _check_system(A, B, Q, R)
    P = as_finite_array(P, "P", shape=A.shape)
    if discrete:
        return float(_relative_residual_discrete(A, B, Q, R, P))
    return float(_relative_residual(A, B, Q, R, P))


def _norm(X) -> np.ndarray:
    return np.linalg.norm(X, axis=(-2, -1))


def _ratio(size, scale) -> np.ndarray:
    return np.where(scale > 0, size / np.where(scale > 0, scale, 1.0), size)


def _relative_residual(A, B, Q, R, P) -> np.ndarray:
    """:func:`residual` of stacked problems (leading axes broadcast), unchecked."""
    PA = P @ A
    PBRBP = P @ B @ np.linalg.solve(R, np.swapaxes(B, -1, -2) @ P)
    res = Q + PA + np.swapaxes(PA, -1, -2) - PBRBP
    return _ratio(_norm(res), _norm(Q) + 2 * _norm(PA) + _norm(PBRBP))


def _discrete_gain(A, B, R, P) -> np.ndarray:
    """``(R + B' P B)^-1 B' P A`` (stacked)."""
    BP = np.swapaxes(B, -1, -2) @ P
    return np.linalg.solve(R + BP @ B, BP @ A)


def _relative_residual_discrete(A, B, Q, R, P) -> np.ndarray:
    """:func:`residual` with ``discrete=True`` of stacked problems, unchecked."""
    APA = np.swapaxes(A, -1, -2) @ P @ A
    G = np.swapaxes(A, -1, -2) @ P @ B @ _discrete_gain(A, B, R, P)
    return _ratio(_norm(Q + APA - G - P), _norm(Q) + _norm(APA) + _norm(G) + _norm(P))


def _pbh_distances(A, B, eigenvalues) -> np.ndarray:
    """Smallest over largest singular value of ``[A - ev I, B ||A|| / ||B||]`` (Frobenius
    norms) for each ``ev``: 0 when the mode at ``ev`` is uncontrollable, independent of
    the scale of ``B``."""
    nA, nB = np.linalg.norm(A), np.linalg.norm(B)
    scaled = B * (nA / nB) if nA > 0 and nB > 0 else B
    eye = np.eye(A.shape[0])
    pencils = np.stack([np.hstack([A - ev * eye, scaled]) for ev in eigenvalues])
    s = np.linalg.svd(pencils, compute_uv=False)
    return np.where(s[:, 0] > 0, s[:, -1] / np.where(s[:, 0] > 0, s[:, 0], 1.0), 0.0)


def _show(value, tiny: float) -> str:
    """A pole or eigenvalue to 3 significant digits, parts below ``tiny`` shown as 0 (they
    are rounding, and their digits differ from machine to machine)."""
    re = 0.0 if abs(value.real) <= tiny else value.real
    im = 0.0 if abs(value.imag) <= tiny else value.imag
    return f"{re:.3g}" if im == 0 else f"{re:.3g}{im:+.3g}j"


def _unstabilizable(A, B, Q, names, *, discrete: bool) -> str:
    """Why ``(A, B)`` is not stabilizable or ``(Q, A)`` not detectable, or "".

    The PBH test (:data:`MARGIN`) at every eigenvalue of ``A`` on or beyond the
    stability boundary: such a mode must be moved by ``B`` and seen by ``Q^1/2``.
    """
    lam = np.linalg.eigvals(A)
    if discrete:
        tiny, critical = MARGIN, np.abs(lam) >= 1.0 - MARGIN
        where = np.where(np.abs(lam) > 1.0 + MARGIN, "outside the unit circle",
                         "on the unit circle")
    else:
        tiny = MARGIN * np.abs(lam).max(initial=0.0)
        critical = lam.real >= -tiny
        where = np.where(lam.real > tiny, "in the right half-plane", "on the imaginary axis")
    if not critical.any():
        return ""
    a, b, q = names
    tests = [(A, B, f"({a}, {b}, {q}) is not stabilizable", f"cannot be moved by {b}",
              f"[{a} - lambda I, {b}]")]
    w, V = np.linalg.eigh(Q)
    if not w.min() > MARGIN * w.max():      # a positive definite Q sees every mode
        Qhalf = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
        tests.append((A.T, Qhalf, f"({a}, {b}, {q}) is not detectable", f"is not seen by {q}",
                      f"[{a}' - lambda I, {q}^1/2]"))
    for M, N, what, why, pencil in tests:
        distance = _pbh_distances(M, N, lam[critical])
        if np.any(distance <= MARGIN):
            i = np.argmax(distance <= MARGIN)
            return (f"{what}: the mode at the eigenvalue {_show(lam[critical][i], tiny)} of {a}, "
                    f"{where[critical][i]}, {why} (PBH test: the smallest singular value of "
                    f"{pencil} is below {MARGIN:g} times the largest)")
    return ""


def _verify(A, B, Q, R, P, names=("A", "B", "Q"), *, discrete: bool = False):
    """Check stacked solutions ``P`` (k, n, n) of the ARE (or, ``discrete``, of the DARE).

    Returns the closed-loop poles (k, n), the relative residuals (k,) and for each
    problem "" or why its ``P`` is refused: a closed-loop pole beyond the stability
    boundary or within :data:`MARGIN` of it, or a residual above :data:`MAX_RESIDUAL`.
    The one check of every solver in this module.
    """
    a, b, q = names
    if discrete:
        K = _discrete_gain(A, B, R, P)
        res = _relative_residual_discrete(A, B, Q, R, P)
        equation = "the discrete ARE"
    else:
        K = np.linalg.solve(R, np.swapaxes(B, -1, -2) @ P)
        res = _relative_residual(A, B, Q, R, P)
        equation = "eq. (32)"
    poles = np.linalg.eigvals(A - B @ K)
    reasons = []
    for ev, r in zip(poles, res, strict=True):
        if discrete:
            worst = ev[np.argmax(np.abs(ev))]
            radius = abs(worst)
            tiny = MARGIN
            unstable = radius > 1.0 + MARGIN
            marginal = radius >= 1.0 - MARGIN
            boundary = (f"on the unit circle (|pole| = 1 - {1.0 - radius:.2g}, not below "
                        f"1 - {MARGIN:g})")
            outside = "outside the unit circle"
        else:
            worst = ev[np.argmax(ev.real)]
            scale = np.abs(ev).max()
            tiny = MARGIN * scale
            unstable = worst.real > tiny
            marginal = worst.real >= -tiny
            boundary = (f"on the imaginary axis (real part {worst.real:.2g}, not below "
                        f"-{tiny:.2g} = -{MARGIN:g} times the largest pole modulus "
                        f"{scale:.3g})")
            outside = "in the right half-plane"
        if unstable:
            reasons.append(f"({a}, {b}, {q}) is not stabilizable/detectable: the solution "
                           f"leaves the closed-loop pole {_show(worst, tiny)} {outside}")
        elif marginal:
            reasons.append(f"({a}, {b}, {q}) has no computable stabilizing solution: the "
                           f"closed-loop pole {_show(worst, tiny)} is {boundary}")
        elif not r <= MAX_RESIDUAL:
            reasons.append(f"({a}, {b}, {q}): the solution misses {equation} by a relative "
                           f"residual of {r:.2g} > {MAX_RESIDUAL:g}")
        else:
            reasons.append("")
    return poles, res, reasons


def _solve_checked(A, B, Q, R, solve, names=("A", "B", "Q"), *, discrete: bool = False):
    """``solve()`` between the checks of :func:`_unstabilizable` and :func:`_verify`."""
    why = _unstabilizable(A, B, Q, names, discrete=discrete)
    if why:
        raise ValueError(why)
    P = solve()
    P = 0.5 * (P + P.T)
    if not np.isfinite(P).all():
        raise ValueError(f"({', '.join(names)}): the solver returned a non-finite solution")
    why = _verify(A[None], B[None], Q[None], R[None], P[None], names, discrete=discrete)[2][0]
    if why:
        raise ValueError(why)
    return P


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
        The symmetric stabilizing solution ``P``, checked as by :func:`care`.

    Raises
    ------
    ValueError
        As :func:`care`; also when the Hamiltonian's eigenvalues do not split ``n`` /
        ``n`` about the imaginary axis or ``U11`` is singular.
    """
    A, B, Q, R = _check_system(A, B, Q, R)
    n = A.shape[0]

    def solve():
        G = B @ np.linalg.solve(R, B.T)
        Z = np.block([[A, -G], [-Q, -A.T]])
        T, U, sdim = sla.schur(Z, output="real", sort="lhp")
        if sdim != n:
            raise ValueError(f"(A, B, Q) is not stabilizable/detectable: {sdim} of the {2 * n} "
                             f"eigenvalues of the Hamiltonian matrix are in the open left "
                             f"half-plane, not {n}")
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

    return _solve_checked(A, B, Q, R, solve)


def care_eig(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stabilizing ARE solutions (eq. 32) of a stack of problems, from eigenvectors.

    Each problem's Hamiltonian matrix ``Z = [[A, -B R^-1 B'], [-Q, -A']]`` (as in
    :func:`care_schur`) is diagonalized, all problems in one vectorized call. When
    ``Z`` has ``n`` eigenvalues clearly left of the imaginary axis and ``n`` clearly
    right of it (by more than ``1e-12`` times its largest eigenvalue modulus), the
    eigenvectors ``[X1; X2]`` of the left ones span the stable invariant subspace and
    ``P = Re(X2 X1^-1)``. Each ``P`` is then checked as :func:`care` checks its answer
    (the closed loop ``A - B R^-1 B' P`` stable by :data:`MARGIN`, the residual at most
    :data:`MAX_RESIDUAL`) and set to NaN if it fails: an uncontrollable mode on the
    imaginary axis can leave a finite ``P`` whose Hamiltonian eigenvalues look split
    (by about sqrt(eps)) while its closed-loop pole sits on the axis. For many small
    problems this is several times cheaper than a Schur method per problem, but an
    eigenvector basis is ill-conditioned near repeated eigenvalues, so a finite ``P``
    is only as good as its residual: accept it by the returned residual (for a
    tighter bound than :data:`MAX_RESIDUAL`) or solve that problem again with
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
        where its eigenvalues do not split n / n, where ``X1`` is singular
        (condition number >= 1e14), or where the solution fails the check of
        :func:`care`.
    poles : (k, n) numpy.ndarray
        The closed-loop poles, eigenvalues of ``A - B R^-1 B' P`` (complex); NaN where
        ``P`` is.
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
    Pk = 0.5 * (Pk + np.swapaxes(Pk, -1, -2))
    good = np.isfinite(Pk).all(axis=(1, 2))
    rows, Pk = rows[good], Pk[good]
    if rows.size == 0:
        return P, poles, res
    cl, rk, why = _verify(A[rows], B[rows], Q[rows], R[rows], Pk)
    keep = np.array([not reason for reason in why])
    rows = rows[keep]
    P[rows], poles[rows], res[rows] = Pk[keep], cl[keep], rk[keep]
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
        Symmetric, such that ``A - B R^-1 B' P`` is Hurwitz: every closed-loop pole has
        a real part below ``-MARGIN`` times the largest pole modulus (:data:`MARGIN`),
        and the relative residual (:func:`residual`) is at most :data:`MAX_RESIDUAL`.

    Raises
    ------
    ValueError
        For invalid arguments; when ``(A, B)`` is not stabilizable or ``(Q, A)`` not
        detectable (a mode on or right of the imaginary axis fails the PBH test, named
        with its eigenvalue, checked before solving); when the solver finds no
        solution; when a closed-loop pole of the solution is right of the axis or
        within the margin of it (named, with the margin); or when the residual is
        above :data:`MAX_RESIDUAL` (given).

    Examples
    --------
    The double integrator with ``Q = I``, ``R = 1``; an uncontrollable mode at the
    origin is refused:

    >>> np.round(care([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1), 6).tolist()
    [[1.732051, 1.0], [1.0, 1.732051]]
    >>> try:
    ...     care([[0, 0], [0, -1]], [[0], [1]], np.eye(2), 1)
    ... except ValueError as exc:
    ...     message = str(exc)
    >>> message.split(":")[0], "the eigenvalue 0 of A, on the imaginary axis" in message
    ('(A, B, Q) is not stabilizable', True)
    """
    as_choice(method, "method", METHODS)
    A, B, Q, R = _check_system(A, B, Q, R)
    if method == "schur":
        return care_schur(A, B, Q, R)

    def solve():
        try:
            return sla.solve_continuous_are(A, B, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"(A, B, Q) is not stabilizable/detectable: {exc}") from None

    return _solve_checked(A, B, Q, R, solve)


def dare(Phi, Gamma, Q, R) -> np.ndarray:
    """Stabilizing solution of the discrete algebraic Riccati equation.

    For the sampled model ``x_{k+1} = Phi x_k + Gamma u_k`` (the zero-order hold of
    eq. 15, :func:`r50lib.discretize.zoh`) and the cost
    ``sum_k x_k' Q x_k + u_k' R u_k``, the discrete counterpart of eq. (32) is

        P = Q + Phi' P Phi - Phi' P Gamma (R + Gamma' P Gamma)^-1 Gamma' P Phi,

    and ``u_k = -(R + Gamma' P Gamma)^-1 Gamma' P Phi x_k`` is the optimal control (the
    discrete eq. 33). Solved by :func:`scipy.linalg.solve_discrete_are` and checked
    as :func:`care` checks its answer, with the unit circle for the imaginary axis.

    Parameters
    ----------
    Phi : (n, n) array_like
    Gamma : (n, m) array_like
    Q : scalar, (n,) or (n, n) array_like
        State weight, positive semi-definite (a scalar means ``Q I``).
    R : scalar, (m,) or (m, m) array_like
        Input weight, positive definite.

    Returns
    -------
    P : (n, n) numpy.ndarray
        Symmetric, such that every pole of ``Phi - Gamma K`` with the gain above has a
        modulus below ``1 - MARGIN`` (:data:`MARGIN`: the unit circle has radius 1, so
        the margin is absolute), with a relative residual
        (:func:`residual` with ``discrete=True``) of at most :data:`MAX_RESIDUAL`.

    Raises
    ------
    ValueError
        As :func:`care`: for invalid arguments; when ``(Phi, Gamma)`` is not
        stabilizable or ``(Q, Phi)`` not detectable (a mode on or outside the unit
        circle fails the PBH test); when the solver finds no solution; when a
        closed-loop pole is outside the unit circle or within the margin of it; or
        when the residual is above :data:`MAX_RESIDUAL`.

    Examples
    --------
    ``x_{k+1} = 2 x_k + u_k`` with ``Q = R = 1``: ``P = 2 + sqrt(5)``, and the
    closed-loop pole ``2 / (1 + P)``:

    >>> P = dare([[2.0]], [[1.0]], 1.0, 1.0)
    >>> bool(abs(P[0, 0] - (2 + 5 ** 0.5)) < 1e-12), round(float(2 / (1 + P[0, 0])), 6)
    (True, 0.381966)
    """
    Phi, Gamma = as_system(Phi, Gamma, ("Phi", "Gamma"))
    n = Phi.shape[0]
    Q = as_weight(Q, n, "Q", definite=False)
    R = as_weight(R, Gamma.shape[1], "R", definite=True)

    def solve():
        try:
            return sla.solve_discrete_are(Phi, Gamma, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"(Phi, Gamma, Q) is not stabilizable/detectable: {exc}") from None

    return _solve_checked(Phi, Gamma, Q, R, solve, ("Phi", "Gamma", "Q"), discrete=True)


def dlqr(Phi, Gamma, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """The discrete linear-quadratic regulator: the gain of the discrete eq. (33) and its ARE.

    For ``x_{k+1} = Phi x_k + Gamma u_k`` and the cost ``sum_k x_k' Q x_k + u_k' R u_k``
    the optimal control is ``u_k = -K x_k`` with

        K = (R + Gamma' P Gamma)^-1 Gamma' P Phi,

    ``P`` the stabilizing solution of the discrete ARE (:func:`dare`, checked there).
    The same pair as ``control.dlqr`` returns (without the poles).

    Parameters
    ----------
    Phi, Gamma, Q, R
        As for :func:`dare`.

    Returns
    -------
    K : (m, n) numpy.ndarray
        The gain; every pole of ``Phi - Gamma K`` has a modulus below ``1 - MARGIN``.
    P : (n, n) numpy.ndarray
        The solution of :func:`dare`.

    Raises
    ------
    ValueError
        As :func:`dare`, naming the argument (``Phi``, ``Gamma``, ``Q``, ``R``).

    Examples
    --------
    ``x_{k+1} = 2 x_k + u_k`` with ``Q = R = 1``: ``P = 2 + sqrt(5)``,
    ``K = 2 P / (1 + P)``:

    >>> K, P = dlqr([[2.0]], [[1.0]], 1.0, 1.0)
    >>> round(float(K[0, 0]), 6), round(float(2 - K[0, 0]), 6)
    (1.618034, 0.381966)
    """
    Phi, Gamma = as_system(Phi, Gamma, ("Phi", "Gamma"))
    Q = as_weight(Q, Phi.shape[0], "Q", definite=False)
    R = as_weight(R, Gamma.shape[1], "R", definite=True)
    P = dare(Phi, Gamma, Q, R)
    return _discrete_gain(Phi, Gamma, R, P), P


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

    from scipy.integrate import solve_ivp  # at first use: it loads scipy.optimize too, ~1 s

    s_eval = (t_f - t_eval)[::-1]
    sol = solve_ivp(rhs, (0.0, t_f), H.ravel(), method="LSODA", t_eval=s_eval,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"Riccati ODE integration failed: {sol.message}")
    K = sol.y.T.reshape(-1, n, n)[::-1]
    return RiccatiSolution(t=t_eval.copy(), K=K)
