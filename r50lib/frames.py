"""Body axes and the local horizon frame, paper eqs. (57)-(58).

The paper presents its results in the local horizon frame (North, East, Altitude).
Eq. (57) prints the direction cosine matrix

.. math::

    T_l^b = \\begin{bmatrix}
        c\\theta c\\psi & c\\theta s\\psi & -s\\theta \\\\
        s\\phi s\\theta c\\psi - c\\phi s\\psi & s\\phi s\\theta s\\psi + c\\phi c\\psi
            & s\\phi c\\theta \\\\
        c\\phi s\\theta c\\psi + s\\phi s\\psi & c\\phi s\\theta s\\psi - s\\phi c\\psi
            & c\\phi c\\theta
    \\end{bmatrix},

which maps a vector's local (N, E, Down) components to its body (x, y, z) components.
Eq. (58) applies it to body vectors to get local ones, which needs the inverse map:
**erratum 8** of ``NOTES.md``. Because :math:`T_l^b` is a rotation its inverse is its
transpose, so here

.. math::

    [N, E, D]^T = (T_l^b)^T [x, y, z]^T, \\qquad
    [V_N, V_E, V_D]^T = (T_l^b)^T [u, v, w]^T,

and the altitude and climb rate are :math:`A = -D`, :math:`V_A = -V_D` (z points down).
"""

from __future__ import annotations

import numpy as np

from ._validation import as_finite_array

__all__ = ["UP", "LOCAL_NAMES", "local_to_body", "body_to_local", "to_local", "sines_cosines",
           "north_east_up", "body_from_local", "wrap_angle"]

#: The sign that turns a triple with its third axis down into one with it up, and back:
#: ``(N, E, D) * UP`` is ``(N, E, A)``, ``(u, v, w) * UP`` is ``(u, v, -w)`` (read-only).
UP = np.array([1.0, 1.0, -1.0])
UP.flags.writeable = False
#: The local position (eq. 58, altitude up, ft) and velocity (ft/s) by name.
LOCAL_NAMES = ("N", "E", "A", "V_N", "V_E", "V_A")


def _angles(phi, theta, psi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arrays = [as_finite_array(v, n) for v, n in ((phi, "phi"), (theta, "theta"), (psi, "psi"))]
    try:
        return tuple(np.broadcast_arrays(*arrays))
    except ValueError:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ValueError(f"phi, theta and psi must have broadcastable shapes, got {shapes}") from None


def local_to_body(phi, theta, psi) -> np.ndarray:
    """Direction cosine matrix :math:`T_l^b` of eq. (57), as printed.

    Parameters
    ----------
    phi, theta, psi : float or array_like
        Roll, pitch and yaw Euler angles in rad (3-2-1 sequence). Arrays broadcast
        against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``T[..., i, j]``: body component i of the local unit vector j, so that
        ``[x, y, z] = T @ [N, E, D]``.

    See Also
    --------
    body_to_local : the transpose, used by eq. (58) (erratum 8).
    """
    return _dcm(*_angles(phi, theta, psi))


def _dcm(phi, theta, psi) -> np.ndarray:
    cf, sf, ct, st, cp, sp = sines_cosines(phi, theta, psi)
    T = np.empty(np.shape(phi) + (3, 3))
    T[..., 0, 0] = ct * cp
    T[..., 0, 1] = ct * sp
    T[..., 0, 2] = -st
    T[..., 1, 0] = sf * st * cp - cf * sp
    T[..., 1, 1] = sf * st * sp + cf * cp
    T[..., 1, 2] = sf * ct
    T[..., 2, 0] = cf * st * cp + sf * sp
    T[..., 2, 1] = cf * st * sp - sf * cp
    T[..., 2, 2] = cf * ct
    return T


def body_to_local(phi, theta, psi) -> np.ndarray:
    """Rotation from body to local horizon axes: the transpose of eq. (57) (erratum 8).

    Parameters
    ----------
    phi, theta, psi : float or array_like
        Roll, pitch and yaw in rad; arrays broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``[N, E, D] = T @ [x, y, z]``.
    """
    return np.swapaxes(local_to_body(phi, theta, psi), -1, -2)


def to_local(vectors, phi, theta, psi) -> np.ndarray:
    """Body-axis vectors in the local horizon frame as (N, E, A), eq. (58).

    Parameters
    ----------
    vectors : array_like, shape (n, 3)
        Body components (x, y, z) of a vector at each of n samples: the
        body-integrated position in ft or the velocity (u, v, w) in ft/s.
    phi, theta, psi : array_like, shape (n,)
        Euler angles in rad at the same samples.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        North, East and **up** components: the third column is altitude
        :math:`A = -D` for a position, climb rate :math:`V_A = -V_D` for a velocity.
    """
    vec = as_finite_array(vectors, "vectors", shape=(None, 3), finite=False)
    n = vec.shape[0]
    angles = [as_finite_array(v, name, shape=(n,), finite=False)
              for v, name in ((phi, "phi"), (theta, "theta"), (psi, "psi"))]
    with np.errstate(invalid="ignore", over="ignore"):  # a diverged run holds inf
        return np.stack(north_east_up(vec.T, sines_cosines(*angles)), axis=-1)


def sines_cosines(phi, theta, psi) -> tuple[np.ndarray, ...]:
    """``(cos phi, sin phi, cos theta, sin theta, cos psi, sin psi)`` of the Euler angles.

    Unchecked: ``phi, theta, psi`` are arrays (rad) of one broadcastable shape. Computed
    once, they serve every vector rotated at the same attitude (:func:`north_east_up`).
    """
    return np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)


def north_east_up(xyz, trig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(N, E, A)`` of eq. (58) (erratum 8), component-wise: ``[N, E, D] =
    (T_l^b)' [x, y, z]`` and ``A = -D``.

    The unchecked kernel of :func:`to_local`, for any array shape (the batched sweep
    rotates a block of samples of many designs at once). ``xyz`` is a sequence of the
    three body components and ``trig`` the output of :func:`sines_cosines`, all arrays
    of one (broadcastable) shape. The product with the matrix of eq. (57) is factored
    into the three elementary rotations (roll, pitch, yaw), which shares the work
    between the rows.

    Examples
    --------
    Nose east (psi = 90 deg), level: body x points east, body z down.

    >>> trig = sines_cosines(np.array(0.0), np.array(0.0), np.array(np.pi / 2))
    >>> [round(float(c), 12) for c in north_east_up((1.0, 0.0, 2.0), trig)]
    [0.0, 1.0, -2.0]
    """
    x, y, z = xyz
    cf, sf, ct, st, cp, sp = trig
    h = sf * y + cf * z          # roll: the body z component in the pitch plane
    g = cf * y - sf * z          # roll: the lateral component
    f = ct * x + st * h          # pitch: the horizontal forward component
    return cp * f - sp * g, sp * f + cp * g, st * x - ct * h


def body_from_local(ned, trig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x, y, z) = T_l^b [N, E, D]`` of eq. (57) as printed, component-wise.

    The inverse of :func:`north_east_up` (which returns the up component): the three
    elementary rotations yaw, pitch, roll applied in turn. ``ned`` is a sequence of the
    three local components (D positive down) and ``trig`` the output of
    :func:`sines_cosines`.
    """
    n, e, d = ned
    cf, sf, ct, st, cp, sp = trig
    f = cp * n + sp * e          # yaw: the horizontal component along the heading
    g = cp * e - sp * n          # yaw: the horizontal component to the right
    h = st * f + ct * d          # pitch: the component along body z before the roll
    return ct * f - st * d, cf * g + sf * h, cf * h - sf * g


def wrap_angle(angle) -> np.ndarray:
    """An angle (rad, any array shape) wrapped to ``[-pi, pi)``, e.g. a heading error.

    Examples
    --------
    >>> [round(float(a), 6) for a in wrap_angle(np.deg2rad([190.0, -180.0, 45.0]))]
    [-2.96706, -3.141593, 0.785398]
    """
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi
