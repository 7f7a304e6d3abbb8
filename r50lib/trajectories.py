"""Reference trajectories in the local horizon frame (N, E, A).

The paper's reference trajectories (Figs. 2, 5, 8, 11) are lost; ours are defined in
``data/trajectories/`` (see its README). A reference is a point moving in the local
frame; positions are north, east and altitude ``A = -z`` in ft, velocities the time
derivatives of those (ft/s; ``V_A`` is the climb rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._validation import as_finite_array, as_finite_float

__all__ = ["Reference"]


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
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray

    def __post_init__(self):
        t = as_finite_array(self.t, "t", ndim=1)
        if t.size < 2:
            raise ValueError(f"t must have at least two samples, got {t.size}")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        position = as_finite_array(self.position, "position", shape=(t.size, 3))
        velocity = as_finite_array(self.velocity, "velocity", shape=(t.size, 3))
        for name, arr in (("t", t), ("position", position), ("velocity", velocity)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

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
        return self.position * np.array([1.0, 1.0, -1.0])

    def resample(self, dt) -> Reference:
        """The reference linearly interpolated onto ``t_0 + k dt``, ``k = 0..floor(T/dt)``.

        Parameters
        ----------
        dt : float
            Sample period in s, with ``0 < dt <= duration``.
        """
        dt = as_finite_float(dt, "dt", positive=True)
        if dt > self.duration:
            raise ValueError(f"dt must be <= the reference duration {self.duration:g} s, "
                             f"got {dt:g}")
        steps = int(np.floor(self.duration / dt + 1e-9))
        t = self.t[0] + dt * np.arange(steps + 1)
        if t.size == self.t.size and np.allclose(t, self.t, rtol=0, atol=1e-12):
            return self

        def interp(arr):
            return np.column_stack([np.interp(t, self.t, arr[:, k]) for k in range(3)])

        return Reference(t=t, position=interp(self.position), velocity=interp(self.velocity))

    def to_frame(self) -> pd.DataFrame:
        """Columns ``t, N, E, A, V_N, V_E, V_A``."""
        return pd.DataFrame({
            "t": self.t,
            "N": self.position[:, 0], "E": self.position[:, 1], "A": self.position[:, 2],
            "V_N": self.velocity[:, 0], "V_E": self.velocity[:, 1], "V_A": self.velocity[:, 2],
        })
