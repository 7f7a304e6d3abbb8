"""Reference trajectories in the local horizon frame (N, E, A).

The module holds one concept: the reference: its type, its builders and its files.

The paper's reference trajectories (Figs. 2, 5, 8, 11) are lost; ours are defined in
``data/trajectories/`` (see its README). A reference is a point moving in the local
frame; positions are north, east and altitude ``A = -z`` in ft, velocities the time
derivatives of those (ft/s; ``V_A`` is the climb rate).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ._paths import DATA_DIR
from ._validation import as_choice, as_finite_array, as_finite_float, read_csv
from .digits import number
from .frames import UP

__all__ = [
    "Reference",
    "PAPER_TRAJECTORIES",
    "from_waypoints",
    "circle",
    "chain",
    "from_csv",
    "to_csv",
    "paper_trajectory",
    "RECTANGLE_WAYPOINTS",
    "PAPER_SPEED",
    "PAPER_RADIUS",
    "feasible_trajectory",
    "MAX_SAMPLES",
]


@dataclass(frozen=True)
class Reference:
    """A reference trajectory sampled at times ``t``.

    Attributes
    ----------
    t : (n,) numpy.ndarray
        Strictly increasing times in s, n >= 2.
    position : (n, 3) numpy.ndarray
        North, east, altitude in ft.
    velocity : (n, 3) numpy.ndarray
        North, east and climb velocity in ft/s.
    acceleration : (n, 3) numpy.ndarray, optional
        North, east and vertical (up) acceleration in ft/s^2. When not given it is the
        derivative of the sampled velocity (second-order differences,
        :func:`numpy.gradient`), so a jump of the velocity (a sharp corner) shows as a
        spike of width two samples. The feasible references of :func:`from_waypoints`
        and :func:`circle` (``max_accel``) carry their exact acceleration.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray | None = None

    def __post_init__(self):
        t = as_finite_array(self.t, "t", ndim=1)
        if t.size < 2:
            raise ValueError(f"t must have at least two samples, got {t.size}")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        position = as_finite_array(self.position, "position", shape=(t.size, 3))
        velocity = as_finite_array(self.velocity, "velocity", shape=(t.size, 3))
        acceleration = (np.gradient(velocity, t, axis=0) if self.acceleration is None
                        else as_finite_array(self.acceleration, "acceleration", shape=(t.size, 3)))
        for name, arr in (("t", t), ("position", position), ("velocity", velocity),
                          ("acceleration", acceleration)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __repr__(self) -> str:
        """One line: the time span, the sampling (the shortest and longest steps when they
        differ), the path length and the top speed.

        Examples
        --------
        >>> Reference(t=[0.0, 1.0, 2.0], position=[[0, 0, 0], [3, 4, 0], [6, 8, 0]],
        ...           velocity=[[3, 4, 0]] * 3)
        Reference(0 to 2 s, 3 samples at dt 1 s, 10 ft long, max speed 5 ft/s)
        """
        steps = np.diff(self.t)
        spacing = (f"at dt {number(steps[0])} s" if np.allclose(steps, steps[0], rtol=1e-9, atol=0)
                   else f"at dt {number(steps.min())} to {number(steps.max())} s")
        length = np.linalg.norm(np.diff(self.position, axis=0), axis=1).sum()
        speed = np.linalg.norm(self.velocity, axis=1).max()
        return (f"Reference({number(self.t[0])} to {number(self.t[-1])} s, {self.t.size} samples "
                f"{spacing}, {number(length)} ft long, max speed {number(speed)} ft/s)")

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` in s."""
        return float(self.t[-1] - self.t[0])

    @property
    def xyz(self) -> np.ndarray:
        """The reference in the position frame of eqs. (38)-(39): ``(N, E, -A)``, ft.

        The tracking error is ``e = eta (xyz - position)``, with position the integral
        of the body velocities (u, v, w), z positive down.
        """
        return self.position * UP

    def samples(self, dt) -> float:
        """How many samples :meth:`resample` would return for ``dt`` (a float: ``inf``
        for a ``dt`` so small that the count overflows), without building them.

        Examples
        --------
        >>> Reference(t=[0.0, 1.0], position=[[0, 0, 0]] * 2, velocity=[[0, 0, 0]] * 2).samples(0.1)
        11.0
        """
        dt = as_finite_float(dt, "dt", positive=True)
        return float(np.floor(self.duration / dt + 1e-9)) + 1.0

    def resample(self, dt) -> Reference:
        """The reference linearly interpolated onto ``t_0 + k dt``, ``k = 0..floor(T/dt)``.

        The acceleration is interpolated as well (not differentiated anew).

        Parameters
        ----------
        dt : float
            Sample period in s, with ``0 < dt <= duration`` and at most
            :data:`MAX_SAMPLES` samples.
        """
        dt = as_finite_float(dt, "dt", positive=True)
        if dt > self.duration:
            raise ValueError(f"dt must be <= the reference duration {self.duration:g} s, "
                             f"got {dt:g}")
        _check_samples(self.duration, dt)
        steps = int(np.floor(self.duration / dt + 1e-9))
        t = self.t[0] + dt * np.arange(steps + 1)
        if t.size == self.t.size and np.allclose(t, self.t, rtol=0, atol=1e-12):
            return self

        def interp(arr):
            return np.column_stack([np.interp(t, self.t, arr[:, k]) for k in range(3)])

        return Reference(t=t, position=interp(self.position), velocity=interp(self.velocity),
                         acceleration=interp(self.acceleration))

    def window(self, t0=None, t1=None) -> Reference:
        """The reference restricted to its samples with ``t0 <= t <= t1``.

        The samples are kept as they are, times included (not shifted to start at 0):
        a flight along the window starts at ``t0`` of the whole reference's clock, and
        its figures share the time axis of the whole. The acceleration is the window of
        the reference's own (not differentiated anew), so a window of a window is a window.
        A sample within rounding of a bound (``1e-9`` times the larger of 1 s and the
        duration) counts as on it.

        Parameters
        ----------
        t0 : float, optional
            Start in s, default the reference's start ``t[0]``.
        t1 : float, optional
            End in s, default the reference's end ``t[-1]``. Both finite, with
            ``t[0] <= t0 < t1 <= t[-1]``, and the window must hold at least two samples.

        Returns
        -------
        Reference
            The samples with ``t0 <= t <= t1``, on the reference's own clock.

        Raises
        ------
        ValueError
            For a ``t0`` or ``t1`` that is not finite, outside the reference, not in
            order, or a window with fewer than two samples, naming the argument and the
            valid range.

        Examples
        --------
        >>> ref = Reference(t=[0.0, 1.0, 2.0, 3.0], position=[[0, 0, 0], [1, 0, 0], [2, 0, 0],
        ...                 [3, 0, 0]], velocity=[[1, 0, 0]] * 4)
        >>> part = ref.window(1.0, 3.0)
        >>> part.t.tolist(), part.position[:, 0].tolist()
        ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
        >>> ref.window(t1=1.5).t.tolist()
        [0.0, 1.0]
        """
        start, end = float(self.t[0]), float(self.t[-1])
        t0 = start if t0 is None else as_finite_float(t0, "t0")
        t1 = end if t1 is None else as_finite_float(t1, "t1")
        tol = 1e-9 * max(1.0, self.duration)
        for name, value in (("t0", t0), ("t1", t1)):
            if not start - tol <= value <= end + tol:
                raise ValueError(f"{name} must be within the reference, in [{start:g}, {end:g}] s, "
                                 f"got {value:g}")
        if not t0 < t1:
            raise ValueError(f"t0 must be before t1 (t0 < t1), got t0 = {t0:g} s and "
                             f"t1 = {t1:g} s")
        keep = (self.t >= t0 - tol) & (self.t <= t1 + tol)
        if keep.sum() < 2:
            raise ValueError(f"t0 and t1 must hold at least two samples of the reference between "
                             f"them, [{t0:g}, {t1:g}] s holds {int(keep.sum())}")
        return Reference(t=self.t[keep], position=self.position[keep],
                         velocity=self.velocity[keep], acceleration=self.acceleration[keep])

    def to_frame(self) -> pd.DataFrame:
        """Columns ``t, N, E, A, V_N, V_E, V_A, A_N, A_E, A_A``."""
        return pd.DataFrame({
            "t": self.t,
            "N": self.position[:, 0], "E": self.position[:, 1], "A": self.position[:, 2],
            "V_N": self.velocity[:, 0], "V_E": self.velocity[:, 1], "V_A": self.velocity[:, 2],
            "A_N": self.acceleration[:, 0], "A_E": self.acceleration[:, 1],
            "A_A": self.acceleration[:, 2],
        })


# ---------------------------------------------------------------------------
# Building references: polylines, circles, chains, CSV files.
# ---------------------------------------------------------------------------

#: Names of the trajectory files in ``data/trajectories/`` (see its README.md).
PAPER_TRAJECTORIES = ("rectangle", "rectangle_circle")

_CSV_POSITION = ("t", "N", "E", "A")
_CSV_VELOCITY = ("V_N", "V_E", "V_A")
_CSV_ACCELERATION = ("A_N", "A_E", "A_A")


#: The most samples a built reference may have (10^7: 28 hours at 0.01 s, 800 MB of
#: arrays); a finer ``dt`` is refused before anything is allocated.
MAX_SAMPLES = 10_000_000


def _check_samples(duration: float, dt: float) -> None:
    """Refuse a ``dt`` that samples ``duration`` more than :data:`MAX_SAMPLES` times."""
    if duration / dt + 2.0 > MAX_SAMPLES:
        raise ValueError(f"dt must be at least {duration / (MAX_SAMPLES - 2):.3g} s (at most "
                         f"{MAX_SAMPLES} samples over the {duration:g} s of the reference), "
                         f"got {dt:g}")


def _time_grid(duration: float, dt: float) -> np.ndarray:
    """``0, dt, 2 dt, ...`` up to ``duration``, with ``duration`` itself as the last sample.

    Raises ValueError naming ``dt`` and its range when the grid would have more than
    :data:`MAX_SAMPLES` samples.
    """
    _check_samples(duration, dt)
    n = int(np.floor(duration / dt + 1e-9))
    t = dt * np.arange(n + 1)
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def _point(value, name: str) -> np.ndarray:
    return as_finite_array(value, name, shape=(3,))


def _trapezoid(length, speed, max_accel, tau):
    """Distance, speed and acceleration along a path flown from rest to rest.

    Accelerate at ``max_accel`` to ``speed`` (or, on a path shorter than
    ``speed^2 / max_accel``, to the peak speed ``sqrt(max_accel length)``), cruise,
    and brake at ``max_accel`` to stop at ``length``; ``tau`` is the time since the
    start (arrays broadcast). The duration is ``length / peak + peak / max_accel``.
    """
    peak = np.minimum(speed, np.sqrt(max_accel * length))
    ramp = peak / max_accel
    total = length / peak + ramp
    braking = total - tau
    s = np.where(tau < ramp, 0.5 * max_accel * tau ** 2,
                 np.where(braking > ramp, 0.5 * max_accel * ramp ** 2 + peak * (tau - ramp),
                          length - 0.5 * max_accel * braking ** 2))
    s_dot = np.where(tau < ramp, max_accel * tau, np.where(braking > ramp, peak, max_accel * braking))
    s_ddot = np.where(tau < ramp, max_accel, np.where(braking > ramp, 0.0, -max_accel))
    return s, s_dot, s_ddot


def _trapezoid_duration(length, speed, max_accel):
    """Duration of :func:`_trapezoid` over ``length``."""
    peak = np.minimum(speed, np.sqrt(max_accel * length))
    return length / peak + peak / max_accel


def from_waypoints(waypoints, speed, dt, hold=5.0, *, start=(0.0, 0.0, 0.0),
                   max_accel=None) -> Reference:
    """A reference point flying a polyline at constant ground speed, then hovering.

    The point starts at ``start``, moves in straight lines through each waypoint in
    turn and then holds the last waypoint for ``hold`` seconds. Each leg is flown at
    the horizontal (ground) speed ``speed``; the altitude changes linearly along the
    leg, so a climbing leg has climb rate ``speed * dA / (horizontal length)``. A
    purely vertical leg is flown at the vertical speed ``speed``. This is how the
    trajectories of the paper's Figs. 2, 5, 8 and 11 are rebuilt (their data are lost;
    see ``data/trajectories/README.md``).

    Without ``max_accel`` the velocity jumps at every corner, which no helicopter can
    follow: a 90 deg corner at 10 ft/s is a 14 ft/s change of velocity in no time. The
    acceleration a helicopter can make comes from tilting its rotor, about ``g`` times
    the tilt (1 ft/s^2 for 1.8 deg), and the tilt itself is set up by the cyclic,
    which eqs. (45)-(48) limit to 5 deg; through the flapping and the stabilizer bar
    (eqs. 8-13) that limits the roll and pitch *rates*, so the tilt, and with it the
    acceleration, takes a while to build. With ``max_accel`` each leg has a trapezoidal
    speed profile that starts and ends at rest: accelerate at ``max_accel`` to
    ``speed``, cruise, brake at ``max_accel`` (a leg too short to reach ``speed``
    peaks at ``sqrt(max_accel L)``). The reference then has a finite acceleration
    everywhere; it still jumps between 0 and ``+/- max_accel``, which the tracker's
    preview absorbs (:mod:`r50lib.flight`). Notebook 08 measures what the limits allow.

    Parameters
    ----------
    waypoints : array_like, shape (m, 3)
        Waypoints (N, E, A) in ft, A = altitude (up), m >= 1.
    speed : float
        Ground speed in ft/s, > 0.
    dt : float
        Sample interval in s, > 0, with at most :data:`MAX_SAMPLES` samples. The last
        leg's end and the end of the hold are always samples, so the grid may end with
        one shorter interval.
    hold : float, optional
        Time in s spent hovering at the last waypoint, >= 0 (default 5).
    start : array_like, shape (3,), optional
        Starting point (N, E, A) in ft; default the origin.
    max_accel : float, optional
        Largest acceleration along each leg in ft/s^2, > 0 (measured like ``speed``:
        horizontally, or vertically on a vertical leg). ``None`` (default): constant
        speed with sharp corners.

    Returns
    -------
    Reference
        Without ``max_accel``: position piecewise linear in time, velocity piecewise
        constant (at a corner the velocity of the leg that starts there, zero while
        holding), acceleration the derivative of the sampled velocity. With it: the
        exact position, velocity and acceleration of the speed profile, at rest at
        every waypoint (a sample at a corner carries the acceleration of the leg that
        starts there).

    Raises
    ------
    ValueError
        If an argument is out of range or two consecutive points coincide.

    Examples
    --------
    >>> ref = from_waypoints([(100.0, 0.0, 0.0)], speed=10.0, dt=0.5, hold=0.0, max_accel=1.0)
    >>> ref.duration, float(ref.velocity[:, 0].max()), float(ref.acceleration[0, 0])
    (20.0, 10.0, 1.0)
    """
    wp = as_finite_array(waypoints, "waypoints")
    if wp.ndim == 1 and wp.shape == (3,):
        wp = wp[None, :]
    if wp.ndim != 2 or wp.shape[1] != 3 or wp.shape[0] < 1:
        raise ValueError(f"waypoints must have shape (m, 3) with m >= 1 rows (N, E, A in ft), "
                         f"got {wp.shape}")
    speed = as_finite_float(speed, "speed", positive=True)
    dt = as_finite_float(dt, "dt", positive=True)
    hold = as_finite_float(hold, "hold", nonnegative=True)
    if max_accel is not None:
        max_accel = as_finite_float(max_accel, "max_accel", positive=True)
    points = np.vstack([_point(start, "start"), wp])
    legs = np.diff(points, axis=0)
    ground = np.hypot(legs[:, 0], legs[:, 1])
    length = np.where(ground > 0.0, ground, np.abs(legs[:, 2]))
    if np.any(length == 0.0):
        k = int(np.flatnonzero(length == 0.0)[0])
        raise ValueError(f"waypoints: leg {k} has zero length (point {k} repeats the point before "
                         f"it, counting start as point 0)")
    if max_accel is not None:
        return _profiled_legs(points, legs, length, speed, max_accel, dt, hold)
    durations = length / speed
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    leg_velocity = legs / durations[:, None]
    if hold > 0.0:
        knots = np.append(knots, knots[-1] + hold)
        points = np.vstack([points, points[-1]])
        leg_velocity = np.vstack([leg_velocity, np.zeros(3)])
    t = _time_grid(knots[-1], dt)
    position = np.column_stack([np.interp(t, knots, points[:, j]) for j in range(3)])
    leg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(leg_velocity) - 1)
    return Reference(t=t, position=position, velocity=leg_velocity[leg])


def _profiled_legs(points, legs, length, speed, max_accel, dt, hold) -> Reference:
    """The legs of :func:`from_waypoints` flown from rest to rest (``max_accel``)."""
    knots = np.concatenate([[0.0], np.cumsum(_trapezoid_duration(length, speed, max_accel))])
    t = _time_grid(knots[-1] + hold, dt)
    leg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(legs) - 1)
    s, s_dot, s_ddot = _trapezoid(length[leg], speed, max_accel, t - knots[leg])
    direction = legs[leg] / length[leg][:, None]
    holding = (t >= knots[-1])[:, None] & (hold > 0.0)
    return Reference(t=t,
                     position=np.where(holding, points[-1], points[leg] + s[:, None] * direction),
                     velocity=np.where(holding, 0.0, s_dot[:, None] * direction),
                     acceleration=np.where(holding, 0.0, s_ddot[:, None] * direction))


def circle(radius, speed, dt, hold=5.0, *, start=(0.0, 0.0, 0.0), heading=0.0,
           clockwise=True, turns=1.0, max_accel=None) -> Reference:
    """A reference point flying a level circle at constant ground speed, then hovering.

    The circle starts at ``start`` tangent to ``heading`` and turns right
    (``clockwise`` seen from above, North up) or left; after ``turns`` revolutions
    the point holds its position for ``hold`` seconds.

    With ``max_accel`` the point starts and ends at rest, with the trapezoidal speed
    profile of :func:`from_waypoints` along the arc (tangential acceleration
    ``+/- max_accel``), and the centripetal acceleration ``v^2 / radius`` must not exceed
    ``max_accel`` either: 10 ft/s on a 100 ft radius needs exactly 1 ft/s^2. Each of the
    two is bounded by ``max_accel``; while the point speeds up or slows down near full
    speed both act, and the magnitude reaches up to ``sqrt(2) max_accel``.

    Parameters
    ----------
    radius : float
        Radius in ft, > 0.
    speed : float
        Ground speed in ft/s, > 0 (angular rate ``speed / radius``).
    dt : float
        Sample interval in s, > 0, with at most :data:`MAX_SAMPLES` samples; the end of
        the circle and of the hold are samples.
    hold : float, optional
        Hover time in s at the end, >= 0 (default 5).
    start : array_like, shape (3,), optional
        Starting point (N, E, A) in ft; default the origin. The altitude is kept.
    heading : float, optional
        Initial direction of travel in rad, clockwise from North (0 = North,
        pi/2 = East).
    clockwise : bool, optional
        Turn right (default) or left.
    turns : float, optional
        Number of revolutions, > 0 (default 1).
    max_accel : float, optional
        Largest tangential and centripetal acceleration in ft/s^2, > 0; ``None``
        (default): constant speed from the first sample to the last.

    Returns
    -------
    Reference
        With the exact acceleration (centripetal, plus tangential with ``max_accel``;
        zero while holding).

    Raises
    ------
    ValueError
        For an argument out of range, or (``max_accel``) a speed whose centripetal
        acceleration exceeds ``max_accel``.
    """
    radius = as_finite_float(radius, "radius", positive=True)
    speed = as_finite_float(speed, "speed", positive=True)
    dt = as_finite_float(dt, "dt", positive=True)
    hold = as_finite_float(hold, "hold", nonnegative=True)
    heading = as_finite_float(heading, "heading")
    turns = as_finite_float(turns, "turns", positive=True)
    p0 = _point(start, "start")
    sense = 1.0 if clockwise else -1.0
    center = p0[:2] + radius * np.array([np.cos(heading + sense * np.pi / 2),
                                         np.sin(heading + sense * np.pi / 2)])
    bearing0 = heading - sense * np.pi / 2
    if max_accel is None:
        rate = speed / radius
        moving = 2.0 * np.pi * turns / rate
        t = _time_grid(moving + hold, dt)
        bearing = bearing0 + sense * rate * np.minimum(t, moving)
        flying = (t < moving) | ((t == t[-1]) & (hold == 0.0))
        along, along_dot = speed * flying, np.zeros(t.shape)
    else:
        max_accel = as_finite_float(max_accel, "max_accel", positive=True)
        arc = 2.0 * np.pi * radius * turns
        peak = min(speed, float(np.sqrt(max_accel * arc)))
        if peak ** 2 / radius > max_accel * (1.0 + 1e-12):
            raise ValueError(f"max_accel: a circle of radius {radius:g} ft flown at {peak:g} ft/s "
                             f"needs {peak ** 2 / radius:.4g} ft/s^2 of centripetal acceleration, "
                             f"more than max_accel = {max_accel:g} ft/s^2; fly at most "
                             f"{np.sqrt(max_accel * radius):.4g} ft/s")
        moving = float(_trapezoid_duration(arc, speed, max_accel))
        t = _time_grid(moving + hold, dt)
        distance, along, along_dot = _trapezoid(arc, speed, max_accel, np.minimum(t, moving))
        bearing = bearing0 + sense * distance / radius
        flying = (t < moving) | ((t == t[-1]) & (hold == 0.0))
        along, along_dot = along * flying, along_dot * flying
    position = np.column_stack([center[0] + radius * np.cos(bearing),
                                center[1] + radius * np.sin(bearing),
                                np.full(t.shape, p0[2])])
    tangent = np.column_stack([-sense * np.sin(bearing), sense * np.cos(bearing), np.zeros(t.shape)])
    inward = -np.column_stack([np.cos(bearing), np.sin(bearing), np.zeros(t.shape)])
    return Reference(t=t, position=position, velocity=along[:, None] * tangent,
                     acceleration=along_dot[:, None] * tangent
                     + (along ** 2 / radius)[:, None] * inward)


def chain(*pieces: Reference, tol: float = 1e-6) -> Reference:
    """Fly references one after the other.

    Each piece is shifted in time to start where the previous one ends. The last
    sample of a piece and the first of the next are at the same time; the later one
    is kept, so a corner takes the velocity (and acceleration) of the piece that starts
    there.

    Parameters
    ----------
    *pieces : Reference
        At least one; each must start (within ``tol``) where the previous one ends.
    tol : float, optional
        Allowed position jump between pieces in ft, >= 0.

    Returns
    -------
    Reference
    """
    if not pieces:
        raise ValueError("pieces: chain needs at least one Reference")
    for i, piece in enumerate(pieces):
        if not isinstance(piece, Reference):
            raise ValueError(f"pieces[{i}] must be a Reference, got {type(piece).__name__}")
    tol = as_finite_float(tol, "tol", nonnegative=True)
    for i in range(1, len(pieces)):
        gap = float(np.linalg.norm(pieces[i].position[0] - pieces[i - 1].position[-1]))
        if gap > tol:
            raise ValueError(f"pieces[{i}] starts {gap:.6g} ft away from where pieces[{i - 1}] "
                             f"ends (tol = {tol:g} ft)")
    t, position, velocity, acceleration = [], [], [], []
    offset = 0.0
    for i, piece in enumerate(pieces):
        keep = slice(None) if i == len(pieces) - 1 else slice(None, -1)
        t.append(piece.t[keep] - piece.t[0] + offset)
        position.append(piece.position[keep])
        velocity.append(piece.velocity[keep])
        acceleration.append(piece.acceleration[keep])
        offset += piece.t[-1] - piece.t[0]
    return Reference(t=np.concatenate(t), position=np.vstack(position),
                     velocity=np.vstack(velocity), acceleration=np.vstack(acceleration))


def from_csv(path) -> Reference:
    """Read a reference trajectory from a CSV file.

    Parameters
    ----------
    path : str or path-like
        A CSV file with a header and the columns ``t`` (s), ``N``, ``E``, ``A`` (ft,
        A = altitude) and optionally all three of ``V_N``, ``V_E``, ``V_A`` (ft/s) and
        all three of ``A_N``, ``A_E``, ``A_A`` (ft/s^2). Other columns are ignored.
        Without velocity columns the velocity is the derivative of the position, without
        acceleration columns the acceleration that of the velocity (second-order
        differences, :func:`numpy.gradient`).

    Returns
    -------
    Reference

    Raises
    ------
    ValueError
        If the file is missing, empty or not a CSV table, a required column is missing,
        only some velocity or acceleration columns are given, a value is empty or not a
        finite number, ``t`` is not strictly increasing, or there are fewer than two rows.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: no such file {str(path)!r}")
    frame = read_csv(path, f"a trajectory: a CSV table with a header, the columns "
                           f"{list(_CSV_POSITION)} and at least two rows")
    missing = [c for c in _CSV_POSITION if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}; a trajectory needs "
                         f"{list(_CSV_POSITION)} (velocity columns {list(_CSV_VELOCITY)} "
                         f"are optional)")
    given = [c for c in _CSV_VELOCITY if c in frame.columns]
    if given and len(given) != len(_CSV_VELOCITY):
        raise ValueError(f"{path}: give all of {list(_CSV_VELOCITY)} or none, got only {given}")
    accel = [c for c in _CSV_ACCELERATION if c in frame.columns]
    if accel and len(accel) != len(_CSV_ACCELERATION):
        raise ValueError(f"{path}: give all of {list(_CSV_ACCELERATION)} or none, got only "
                         f"{accel}")
    columns = list(_CSV_POSITION) + given + accel
    if len(frame) < 2:
        raise ValueError(f"{path}: a trajectory needs at least two rows, got {len(frame)}")
    values = frame[columns].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise ValueError(f"{path}: column {columns[col]!r}, data row {row + 1}: "
                         f"{frame[columns[col]].iloc[row]!r} is not a finite number")
    t = values[:, 0]
    step = np.diff(t)
    if np.any(step <= 0):
        row = int(np.flatnonzero(step <= 0)[0]) + 1
        raise ValueError(f"{path}: column 't' must be strictly increasing; data row {row + 1} "
                         f"(t = {t[row]:g}) does not come after t = {t[row - 1]:g}")
    position = values[:, 1:4]
    velocity = values[:, 4:7] if given else np.gradient(position, t, axis=0)
    acceleration = values[:, 4 + len(given):] if accel else None
    return Reference(t=t, position=position, velocity=velocity, acceleration=acceleration)


def to_csv(reference: Reference, path, *, acceleration: bool = False) -> Path:
    """Write a reference to CSV with columns ``t, N, E, A, V_N, V_E, V_A``.

    Parameters
    ----------
    reference : Reference
    path : str or path-like
        Destination file; its folder must exist.
    acceleration : bool, optional
        Also write ``A_N, A_E, A_A`` (ft/s^2), e.g. for a feasible reference whose
        acceleration is exact.

    Returns
    -------
    pathlib.Path
        The file written; :func:`from_csv` reads it back.
    """
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a Reference, got {type(reference).__name__}")
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"path: folder {str(path.parent)!r} does not exist")
    data = [reference.t, reference.position, reference.velocity]
    columns = list(_CSV_POSITION + _CSV_VELOCITY)
    if acceleration:
        data.append(reference.acceleration)
        columns += list(_CSV_ACCELERATION)
    frame = pd.DataFrame(np.column_stack(data), columns=columns)
    frame.to_csv(path, index=False, float_format="%.12g")
    return path


def paper_trajectory(name: str) -> Reference:
    """One of our rebuilt versions of the paper's reference trajectories.

    Parameters
    ----------
    name : {"rectangle", "rectangle_circle"}
        ``"rectangle"`` for Cases 1 and 3 (Figs. 2, 8), ``"rectangle_circle"`` for
        Cases 2 and 4 (Figs. 5, 11). The files are ``data/trajectories/<name>.csv``;
        their README.md says how and why they were built.

    Returns
    -------
    Reference
    """
    as_choice(name, "name", PAPER_TRAJECTORIES)
    return from_csv(DATA_DIR / "trajectories" / f"{name}.csv")


#: The rectangle of ``data/trajectories/README.md`` (N, E, A in ft), flown from the origin.
RECTANGLE_WAYPOINTS = ((400.0, 0.0, 20.0), (400.0, 200.0, 20.0), (0.0, 200.0, 20.0), (0.0, 0.0, 20.0))
#: Ground speed (ft/s) and circle radius (ft) of the paper trajectories (README).
PAPER_SPEED = 10.0
PAPER_RADIUS = 100.0


def feasible_trajectory(name: str, max_accel=1.0, dt=0.01) -> Reference:
    """The flyable version of one of the paper trajectories: rest at every corner.

    The same construction as ``data/trajectories/<name>.csv`` (see its README.md):
    :data:`RECTANGLE_WAYPOINTS` at :data:`PAPER_SPEED`, then for
    ``"rectangle_circle"`` the clockwise circle of radius :data:`PAPER_RADIUS` ft,
    with each leg and the circle flown from rest to rest at ``max_accel``
    (:func:`from_waypoints`, :func:`circle`) and 5 s of hover at the end. The rectangle
    takes 165 s at 1 ft/s^2 (each leg 10 s longer than at constant speed); the circle
    needs ``max_accel >= 1`` ft/s^2 (10 ft/s on 100 ft).

    Parameters
    ----------
    name : {"rectangle", "rectangle_circle"}
    max_accel : float, optional
        ft/s^2, > 0 (default 1, the value the flight-worthy tracker is designed for).
    dt : float, optional
        Sample interval in s, > 0; default 0.01, the flights' step, so that no
        interpolation is needed.

    Returns
    -------
    Reference

    Examples
    --------
    >>> feasible_trajectory("rectangle").duration
    165.0
    """
    as_choice(name, "name", PAPER_TRAJECTORIES)
    rectangle = from_waypoints(RECTANGLE_WAYPOINTS, PAPER_SPEED, dt,
                               hold=5.0 if name == "rectangle" else 0.0, max_accel=max_accel)
    if name == "rectangle":
        return rectangle
    return chain(rectangle, circle(PAPER_RADIUS, PAPER_SPEED, dt, hold=5.0,
                                   start=RECTANGLE_WAYPOINTS[-1], heading=1.5 * np.pi,
                                   max_accel=max_accel))
