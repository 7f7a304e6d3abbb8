"""Performance measures of a simulated flight: Table 2 and the control expenditure.

Every function takes a :class:`r50lib.simulation.Simulation` (or any object with the
same attributes) and works on its sampled signals: sample k at ``t_k = t_0 + k dt``,
k = 0..N, input ``u_k`` held over ``[t_k, t_{k+1})``, k = 0..N-1.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ._validation import as_choice, as_finite_float
from .model import INPUT_NAMES

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = [
    "TABLE2_COLUMNS",
    "FRAMES",
    "SATURATION_RTOL",
    "tracking_mse",
    "control_energy",
    "peak_input_deg",
    "saturated_fraction",
    "cost",
    "summary",
]

#: Table 2's columns: velocity MSE in (ft/s)^2, then position MSE in ft^2.
TABLE2_COLUMNS = ("Vx", "Vy", "Vz", "N", "E", "A")
#: An input within this fraction of its range from a bound counts as on it.
SATURATION_RTOL = 1e-9
#: Frames in which :func:`tracking_mse` measures the flown path.
FRAMES = ("local", "body", "inertial")


def tracking_mse(sim: Simulation, frame: str = "local") -> pd.Series:
    """Mean square tracking errors per axis, as in the paper's Table 2.

    .. math::

        \\mathrm{MSE}_N = \\frac{1}{N+1} \\sum_{k=0}^{N} (N_k - N_{ref,k})^2

    and likewise for E, A (ft^2) and for the velocities V_N, V_E, V_A against the
    reference's own velocity ((ft/s)^2).

    Parameters
    ----------
    sim : Simulation
    frame : {"local", "body", "inertial"}, optional
        ``"local"`` (Table 2, the default): the flown position and velocity mapped to
        the local horizon frame by eq. (58) (erratum 8). ``"body"``: the
        body-integrated position (x, y, -z) and velocity (u, v, -w) that the
        controller itself compares with the reference (eqs. 38-39). ``"inertial"``:
        the physical flight path, the local velocity of eq. (58) integrated in time
        (:attr:`Simulation.inertial_position`), with the local velocity. The three
        agree while the attitude, above all the heading, stays small.

    Returns
    -------
    pandas.Series
        Indexed by :data:`TABLE2_COLUMNS` (``Vx = V_N``, ``Vy = V_E``,
        ``Vz = V_A`` the climb rate).
    """
    as_choice(frame, "frame", FRAMES)
    if frame == "local":
        position, velocity = sim.local_position, sim.local_velocity
    elif frame == "inertial":
        position, velocity = sim.inertial_position, sim.local_velocity
    else:
        position, velocity = sim.body_position, sim.body_velocity
    vel = np.mean((velocity - sim.reference.velocity) ** 2, axis=0)
    pos = np.mean((position - sim.reference.position) ** 2, axis=0)
    return pd.Series(np.concatenate([vel, pos]), index=list(TABLE2_COLUMNS), name="mse")


def control_energy(sim: Simulation) -> pd.Series:
    """Control energy per input, :math:`\\sum_k u_{i,k}^2\\, dt` in rad^2 s.

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`; ``.sum()`` is
        :math:`\\int u^T u\\, dt` on the grid.
    """
    return pd.Series(np.sum(sim.u ** 2, axis=0) * sim.dt, index=list(INPUT_NAMES),
                     name="energy")


def peak_input_deg(sim: Simulation) -> pd.Series:
    """Largest :math:`|u_i|` over the run, in degrees (compare eqs. 45-48).

    Returns
    -------
    pandas.Series
        Indexed by :data:`r50lib.model.INPUT_NAMES`.
    """
    return pd.Series(np.rad2deg(np.max(np.abs(sim.u), axis=0)), index=list(INPUT_NAMES),
                     name="peak_deg")


def saturated_fraction(sim: Simulation, rtol=SATURATION_RTOL) -> float:
    """Fraction of the steps at which at least one input is at or beyond its bound.

    For a bounded run this is the time spent on a limit; for an unbounded run it is
    the time the limits of eqs. (45)-(48) would have been violated.

    Parameters
    ----------
    sim : Simulation
    rtol : float, optional
        An input within ``rtol * (upper - lower)`` of a bound counts as on it, >= 0.

    Returns
    -------
    float
        In [0, 1].
    """
    rtol = as_finite_float(rtol, "rtol", nonnegative=True)
    margin = rtol * (sim.upper - sim.lower)
    hit = (sim.u <= sim.lower + margin) | (sim.u >= sim.upper - margin)
    return float(np.mean(np.any(hit, axis=1)))


def cost(sim: Simulation) -> float:
    """The cost J of eq. (44) on the zero-order-hold grid (single integral, erratum 4).

    .. math::

        J = \\sum_{k=0}^{N-1} dt \\left(x_{aug,k+1}^T Q\\, x_{aug,k+1}
            + u_k^T R\\, u_k\\right)

    with the design's Q and R and ``x_aug = [eta (r - position); x]`` (eq. 41): the
    state *after* each held input, and no factor 1/2 (which does not change the
    minimizer). This is exactly the cost that :func:`r50lib.bounded.optimal`
    minimizes, so every run on the same grid can be ranked against the bounded
    optimum.

    Returns
    -------
    float
        ``inf`` when the run diverged to non-finite states.
    """
    x = sim.x_aug[1:]
    total = (np.einsum("ki,ij,kj->", x, sim.design.Q, x)
             + np.einsum("ki,ij,kj->", sim.u, sim.design.R, sim.u)) * sim.dt
    return float(total) if np.isfinite(total) else float("inf")


def summary(sim: Simulation) -> dict[str, float | bool]:
    """Every measure of one run, keyed as the columns of ``cases.csv``.

    Returns
    -------
    dict
        ``mse_vx, mse_vy, mse_vz, mse_n, mse_e, mse_a`` (:func:`tracking_mse`),
        ``max_abs_lat_deg, max_abs_lon_deg, max_abs_ped_deg, max_abs_col_deg``
        (:func:`peak_input_deg`), ``saturated_fraction``, ``cost`` (eq. 44) and
        ``stable`` (``sim.stable``: no divergence and a stable sampled-data loop).
    """
    mse = tracking_mse(sim)
    peak = peak_input_deg(sim)
    out: dict[str, float | bool] = {f"mse_{c.lower()}": float(mse[c]) for c in TABLE2_COLUMNS}
    out.update({f"max_abs_{name.removeprefix('delta_')}_deg": float(peak[name])
                for name in INPUT_NAMES})
    out["saturated_fraction"] = saturated_fraction(sim)
    out["cost"] = cost(sim)
    out["stable"] = sim.stable
    return out
