"""Exact zero-order-hold discretization.

An onboard computer holds each control value over one sample period. For
``x_dot = A x + B u`` with ``u`` constant on ``[k dt, (k+1) dt)`` the exact discrete
model is ``x_{k+1} = Phi x_k + Gamma u_k`` with

    [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] dt)

(Van Loan's block exponential), computed once per (A, B, dt).

:func:`zoh_stack` does the same for a stack of systems (one linearization per sample
of a reference), where a loop over :func:`scipy.linalg.expm` would dominate the run
time: the series ``Phi = sum (A dt)^j / j!``, ``Gamma = sum (A dt)^j / (j+1)! B dt``
on a step scaled down by ``2^s`` (so that ``||A dt|| / 2^s <= 1/4``, where 12 terms
reach rounding level) and doubled back ``s`` times by ``Phi(2h) = Phi(h)^2``,
``Gamma(2h) = (I + Phi(h)) Gamma(h)``. The stack goes through in chunks of
:data:`_CHUNK` systems, each through the whole series and doubling into buffers that stay
in the processor's cache: each system's products are those it had in a pass over the
whole stack at once, so the result is the same to the last bit, with fewer passes over
memory.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ._validation import as_finite_array, as_finite_float, as_system

__all__ = ["zoh", "zoh_stack"]

#: Terms of the series of :func:`zoh_stack` (its scaled step has norm <= 1/4).
_SERIES_TERMS = 12
#: Systems per chunk of :func:`zoh_stack`: with 17 states its three n x n buffers take
#: some 0.45 MB.
_CHUNK = 64


def zoh(A, B, dt) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization ``(Phi, Gamma)`` of ``(A, B)`` at step ``dt``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    Phi : (n, n) numpy.ndarray
        ``expm(A dt)``.
    Gamma : (n, m) numpy.ndarray
        ``int_0^dt expm(A s) ds B``.
    """
    A, B = as_system(A, B)
    dt = as_finite_float(dt, "dt", positive=True)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = sla.expm(block * dt)
    return E[:n, :n], E[:n, n:]


def zoh_stack(A, B, dt) -> tuple[np.ndarray, np.ndarray]:
    """:func:`zoh` of every system of a stack, vectorized (see the module docstring).

    Parameters
    ----------
    A : (k, n, n) array_like
    B : (k, n, m) array_like
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    Phi : (k, n, n) numpy.ndarray
    Gamma : (k, n, m) numpy.ndarray
        Equal to :func:`zoh` of each ``(A[i], B[i])`` to rounding.
    """
    A = as_finite_array(A, "A", ndim=3)
    k, n = A.shape[:2]
    if A.shape != (k, n, n):
        raise ValueError(f"A must be a stack of square matrices (k, n, n), got shape {A.shape}")
    B = as_finite_array(B, "B", ndim=3, shape=(k, n, None))
    dt = as_finite_float(dt, "dt", positive=True)
    norm = float(np.abs(A).sum(axis=1).max(initial=0.0)) * dt
    doublings = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    h = dt / 2 ** doublings
    Phi, Gamma = np.empty((k, n, n)), np.empty(B.shape)
    size = min(k, _CHUNK)
    X, Psi, XPsi = np.empty((size, n, n)), np.empty((size, n, n)), np.empty((size, n, n))
    Bh, PhiGamma = np.empty((size,) + B.shape[1:]), np.empty((size,) + B.shape[1:])
    for start in range(0, k, _CHUNK):
        rows = slice(start, min(start + _CHUNK, k))
        c = rows.stop - start
        _series(A[rows], B[rows], h, doublings, Phi[rows], Gamma[rows],
                X[:c], Psi[:c], XPsi[:c], Bh[:c], PhiGamma[:c])
    return Phi, Gamma


def _series(A, B, h, doublings, Phi, Gamma, X, Psi, XPsi, Bh, PhiGamma) -> None:
    """The series and doublings of :func:`zoh_stack` on a chunk of systems (module
    docstring): ``Phi``, ``Gamma`` filled in place; the others are scratch of their shapes."""
    eye = np.eye(A.shape[-1])
    np.multiply(A, h, out=X)
    # Horner: Psi = sum_j X^j / (j+1)!, then Phi = I + X Psi and Gamma = Psi B h.
    np.divide(X, _SERIES_TERMS + 1, out=Psi)
    Psi += eye
    for j in range(_SERIES_TERMS, 1, -1):
        np.matmul(X, Psi, out=XPsi)
        XPsi /= j
        np.add(eye, XPsi, out=Psi)
    np.matmul(X, Psi, out=XPsi)
    np.add(eye, XPsi, out=Phi)
    np.multiply(B, h, out=Bh)
    np.matmul(Psi, Bh, out=Gamma)
    for _ in range(doublings):
        np.matmul(Phi, Gamma, out=PhiGamma)
        Gamma += PhiGamma
        np.matmul(Phi, Phi, out=XPsi)
        Phi[...] = XPsi
