"""The truth model at a controller's sample period: one Runge-Kutta step, and its linearization.

A controller samples at ``dt`` and holds its input in between (zero-order hold). Over
one sample the quasi-nonlinear R-50 (:mod:`r50lib.nonlinear`) is then the map
``x_k+1 = F(x_k, u_k)``, here one classical fourth-order Runge-Kutta step
(:func:`rk4_step`; :func:`r50lib.flight.fly` takes several per sample,
:func:`rk4_sample`). The steps of an :class:`r50lib.nonlinear.R50` run in compiled
kernels (:mod:`r50lib._truth_kernel`, numba) when numba runs here; the NumPy steps on
:meth:`r50lib.nonlinear.R50.f_unchecked` are their reference (``compiled=False``, or the
environment variable ``R50LIB_NO_NUMBA`` for a whole process), equal to rounding. Near a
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

from . import _numba
from ._validation import as_finite_array, as_finite_float
from .discretize import zoh_stack
from .frames import UP
from .model import NINPUTS
from .nonlinear import NSTATES, POSITION_INDEX, R50
from .trajectories import Reference

__all__ = ["rk4_step", "rk4_sample", "runs_compiled", "linearize_along", "trim_targets", "trim_start"]


def rk4_step(heli, x, u, h, wind=(None, None, None), *, compiled: bool | None = None) -> np.ndarray:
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
    compiled : bool, optional
        For an :class:`R50`: step in the compiled kernels (:mod:`r50lib._truth_kernel`,
        numba) or in NumPy (:meth:`R50.f_unchecked <r50lib.nonlinear.R50.f_unchecked>`,
        the reference), which agree to rounding. Default: compiled when the kernels run
        here (otherwise a warning, once); True refuses to run without them.

    Returns
    -------
    (..., 17) numpy.ndarray
    """
    kernel = _KERNELS.module(compiled) if isinstance(heli, R50) else None
    if kernel is not None:
        rows = _rows(heli, x, u, wind)
        if rows is not None:
            X, U, winds, shape = rows
            return kernel.rk4_stages(*heli._sparse, X, U, float(h), *winds).reshape(shape)
    w0, wh, w1 = wind
    k1 = heli.f_unchecked(x, u, w0)
    k2 = heli.f_unchecked(x + (0.5 * h) * k1, u, wh)
    k3 = heli.f_unchecked(x + (0.5 * h) * k2, u, wh)
    k4 = heli.f_unchecked(x + h * k3, u, w1)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def rk4_sample(heli, x, u, h, substeps: int, wind=None, *, compiled: bool | None = None) -> np.ndarray:
    """``substeps`` steps of :func:`rk4_step` with ``u`` held: one sample period of a flight.

    The wind is linear in time over the sample (a record on the flight's grid,
    interpolated; a steady wind has no slope): at the time ``s`` (in steps) from its
    start, ``start + (s / substeps) slope``, so the stages of step j see it at
    ``s = j, j + 1/2, j + 1``. With the compiled kernels the whole sample is one call.

    Parameters
    ----------
    heli, x, u, h, compiled
        As for :func:`rk4_step` (``h`` is the step, ``dt / substeps``).
    substeps : int
        The steps, >= 1 (not checked).
    wind : pair of (..., 3) numpy.ndarray, optional
        ``(start, slope)``, N, E, D in ft/s; None: calm.

    Returns
    -------
    (..., 17) numpy.ndarray
    """
    kernel = _KERNELS.module(compiled) if isinstance(heli, R50) else None
    if kernel is not None:
        rows = _rows(heli, x, u, (None,) * 3 if wind is None else (wind[0], wind[0], wind[1]))
        if rows is not None:
            X, U, (start, _, slope), shape = rows
            return kernel.rk4_sample(*heli._sparse, X, U, float(h), substeps, start,
                                     slope).reshape(shape)
    for j in range(substeps):
        stages = ((None,) * 3 if wind is None else
                  tuple(wind[0] + (s / substeps) * wind[1] for s in (j, j + 0.5, j + 1)))
        x = rk4_step(heli, x, u, h, stages, compiled=False)
    return x


def runs_compiled(heli, compiled: bool | None = None) -> bool:
    """Whether the steps of ``heli`` run in the compiled kernels, for ``compiled`` as
    :func:`rk4_step` takes it (None: wherever the kernels run here, with a warning once
    where they do not). Only an :class:`R50`'s steps do.

    Raises
    ------
    ValueError
        ``compiled`` not True, False or None, or True without the kernels.
    """
    return _kernel(heli, compiled) is not None


def _kernel(heli, compiled: bool | None = None):
    """The kernel module (:mod:`r50lib._truth_kernel`) where the steps of ``heli`` run in
    it, for ``compiled`` as :func:`runs_compiled` takes it; else None."""
    kernel = _KERNELS.module(compiled)
    return kernel if isinstance(heli, R50) else None


def _load_kernel():
    from . import _truth_kernel
    return _truth_kernel


#: The compiled truth model (:mod:`r50lib._truth_kernel`), imported at the first step that
#: may run in it: ``import r50lib`` does not load numba.
_KERNELS = _numba.Kernels("r50lib's truth model", "install numba for the compiled RK4 step",
                          _load_kernel)
_CALM = np.zeros((0, 3))


def _row_major(a: np.ndarray, width: int) -> np.ndarray:
    """``a`` (..., width) as rows (n, width) of C-contiguous floats (a view when it is one)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=float)
    return a.reshape(-1, width)


def _rows(heli: R50, x, u, wind):
    """``(x, u, winds, shape)``: the arguments of a step as the kernels take them, rows of
    one batch axis (S, 17), (S, 4) and three winds (1 or S, 3), or (0, 3) for calm, and
    the shape of the result; None for arguments they do not take (batch shapes that
    broadcast, more than one batch axis, a wind at some stages only), which step on the
    reference path."""
    batch = x.shape[:-1]
    if (len(batch) > 1 or x.shape[-1:] != (NSTATES,) or u.shape != batch + (NINPUTS,)
            or heli.batch_shape not in ((), batch)):
        return None
    if wind[0] is None and wind[1] is None and wind[2] is None:
        winds = [_CALM] * 3
    elif any(w is None for w in wind):
        return None
    else:
        winds = [np.asarray(w) for w in wind]
        shape = winds[0].shape
        if shape not in ((3,), batch + (3,)) or any(w.shape != shape for w in winds[1:]):
            return None
        winds = [_row_major(w, 3) for w in winds]
    return _row_major(x, NSTATES), _row_major(u, NINPUTS), winds, x.shape


def _distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``rows`` (n, m), in the order they first appear, and the index
    of each row's among them (n,): ``points[index] == rows``, in O(n) (a run of equal
    rows, a leg flown at constant velocity, is one look-up; 0 and -0 are one value)."""
    new = np.ones(rows.shape[0], bool)
    new[1:] = (rows[1:] != rows[:-1]).any(axis=1)
    heads = np.flatnonzero(new)
    seen: dict[bytes, int] = {}
    code = np.array([seen.setdefault(row.tobytes(), len(seen)) for row in rows[heads] + 0.0],
                    dtype=np.intp)
    first = np.empty(len(seen), dtype=np.intp)
    first[code[::-1]] = heads[::-1]
    return rows[first], code[np.cumsum(new) - 1]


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
    points, index = _distinct_rows(np.hstack([x[:, :14], u]))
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
