"""Exact zero-order-hold discretization.

An onboard computer holds each control value over one sample period. For
``x_dot = A x + B u`` with ``u`` constant on ``[k dt, (k+1) dt)`` the exact discrete
model is ``x_{k+1} = Phi x_k + Gamma u_k`` with

    [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] dt)

(Van Loan's block exponential), computed once per (A, B, dt).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ._validation import as_finite_float, as_system

__all__ = ["zoh"]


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
