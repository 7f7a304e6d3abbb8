"""The truth model at a controller's sample period: one Runge-Kutta step, and its linearization.

A controller samples at ``dt`` and holds its input in between (zero-order hold). Over
one sample the quasi-nonlinear R-50 (:mod:`r50lib.nonlinear`) is then the map
``x_k+1 = F(x_k, u_k)``, here one classical fourth-order Runge-Kutta step
(:func:`rk4_step`; :func:`r50lib.flight.fly` takes several per sample). Near a
sequence of states and inputs ``(x_k, u_k)`` -- the trims along a reference, a plan --
it is to first order

.. math::

    dx_{k+1} = \\Phi_k dx_k + \\Gamma_k du_k + w_k, \\qquad
    w_k = F(x_k, u_k) - x_{k+1},

with ``dx = x - x_seq``, ``(Phi_k, Gamma_k)`` the zero-order hold of the Jacobian at
``(x_k, u_k)`` (:func:`r50lib.discretize.zoh_stack`) and ``w_k`` the sequence's own
one-step mismatch (zero for a trajectory of F): :func:`linearize_along`, the design
model of the trackers (:mod:`r50lib.tracker`, :mod:`r50lib.mpc_tracker`). The sequence
they linearize along is :func:`trim_targets`: the straight-flight trim at each
reference velocity and heading (:meth:`r50lib.nonlinear.R50.trim`), at the reference
position. At a sharp corner the reference velocity jumps, and so does the target, but
each trim is well defined; the jump shows in ``w_k``.
"""

from __future__ import annotations

import numpy as np

from ._validation import as_finite_array, as_finite_float
from .discretize import zoh_stack
from .frames import UP
from .model import NINPUTS
from .nonlinear import NSTATES, POSITION_INDEX, R50
from .trajectories import Reference

__all__ = ["rk4_step", "linearize_along", "trim_targets", "trim_start"]


def rk4_step(heli, x, u, h, wind=(None, None, None)) -> np.ndarray:
    """One classical Runge-Kutta step of ``x_dot = f(x, u, wind)`` with ``u`` held.

    Parameters
    ----------
    heli : R50
        Or any object with the unchecked state derivative ``f_unchecked(x, u, wind)``
        (:meth:`r50lib.nonlinear.R50.f_unchecked`).
    x : (..., 17) numpy.ndarray
    u : (..., 4) numpy.ndarray
    h : float
        Step in s.
    wind : triple of (..., 3) numpy.ndarray or None
        The wind at the start, the middle and the end of the step.

    Returns
    -------
    (..., 17) numpy.ndarray
    """
    w0, wh, w1 = wind
    k1 = heli.f_unchecked(x, u, w0)
    k2 = heli.f_unchecked(x + (0.5 * h) * k1, u, wh)
    k3 = heli.f_unchecked(x + (0.5 * h) * k2, u, wh)
    k4 = heli.f_unchecked(x + h * k3, u, w1)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def linearize_along(heli: R50, x, u, dt) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The truth model linearized and sampled along a sequence of states and inputs.

    ``x_k+1 = F(x_k, u_k)`` (F: one RK4 step of ``dt``, the sampled truth model) near the
    sequence is ``dx_k+1 = Phi_k dx_k + Gamma_k du_k + w_k`` (module docstring).

    Parameters
    ----------
    heli : R50
    x : (n + 1, 17) array_like
    u : (n + 1, 4) array_like
    dt : float

    Returns
    -------
    Phi : (n + 1, 17, 17) numpy.ndarray
    Gamma : (n + 1, 17, 4) numpy.ndarray
    w : (n, 17) numpy.ndarray
    """
    x = as_finite_array(x, "x", shape=(None, NSTATES))
    u = as_finite_array(u, "u", shape=(x.shape[0], NINPUTS))
    dt = as_finite_float(dt, "dt", positive=True)
    # The Jacobian does not depend on N, E, D: discretize each distinct (x[:14], u) once
    # (a path flown at constant velocity repeats them for whole legs).
    points, index = np.unique(np.hstack([x[:, :14], u]), axis=0, return_inverse=True)
    A, B = heli.jacobian(np.hstack([points[:, :14], np.zeros((points.shape[0], 3))]),
                         points[:, 14:])
    Phi, Gamma = zoh_stack(A, B, dt)
    return Phi[index], Gamma[index], rk4_step(heli, x[:-1], u[:-1], dt) - x[1:]


def trim_targets(heli: R50, reference: Reference, heading, limits=None) -> tuple[np.ndarray, np.ndarray]:
    """The trackers' target: the straight-flight trim at each sample of a reference.

    Parameters
    ----------
    heli : R50
    reference : Reference
        Its samples, as given (resample it first).
    heading : (n,) array_like
        psi in rad at each sample.
    limits : optional
        Input limits in degrees (:func:`r50lib.limits.to_bounds`); a trim beyond them is
        refused. Default eqs. (45)-(48).

    Returns
    -------
    x : (n, 17) numpy.ndarray
        The trim at the reference velocity (N, E, climb) and ``heading``, at the
        reference position (N, E, D).
    u : (n, 4) numpy.ndarray

    Raises
    ------
    ValueError
        ``reference`` when a velocity has no trim within the limits.
    """
    velocity = reference.velocity * UP
    points, index = np.unique(np.column_stack([velocity, heading]), axis=0, return_inverse=True)
    try:
        targets = heli.trim(points[:, :3], points[:, 3], limits=limits)
    except ValueError as exc:
        raise ValueError(f"reference: {exc}") from None
    x, u = targets.x[index], targets.u[index]
    x[:, POSITION_INDEX] = reference.position * UP
    return x, u


def trim_start(heli: R50, reference: Reference, heading=0.0) -> np.ndarray:
    """A flying start: straight flight at the reference's first velocity, at its first point.

    The state of :func:`trim_targets` at the first sample (17,), for a flight that joins
    a reference already on it (the alternative to :func:`r50lib.controller.hover_start`).

    Parameters
    ----------
    heli : R50
    reference : Reference
    heading : float
        psi in rad.
    """
    first = Reference(t=reference.t[:2], position=reference.position[:2],
                      velocity=reference.velocity[:2])
    heading = as_finite_float(heading, "heading")
    return trim_targets(heli, first, np.full(2, heading))[0][0]
