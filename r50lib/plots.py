"""Figures of the paper's kinds (Figs. 2-13), one function per kind.

- :func:`trajectory`: trajectory tracking, 3-D and plan view with the reference
  (Figs. 2, 5, 8, 11).
- :func:`velocity`: velocity tracking V_N, V_E, V_A against the reference's velocity
  (Figs. 3, 6, 9, 12).
- :func:`controls`: control inputs in degrees with the limits of eqs. (45)-(48)
  (Figs. 4, 7, 10, 13).

Each function builds a :class:`matplotlib.figure.Figure` without pyplot, so it works
with any backend (Agg in scripts and tests, inline in notebooks), and returns it:
``fig.savefig(path)`` writes it, a notebook displays it. Degrees appear only here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from .model import INPUT_NAMES

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["trajectory", "velocity", "controls"]

_FLOWN = {"color": "C0", "lw": 1.4, "label": "flown"}
_REFERENCE = {"color": "k", "lw": 1.0, "ls": "--", "label": "reference"}
#: The flown signal is drawn while it stays within the reference's range widened on
#: every side by this many times the reference's largest span (a diverging run would
#: otherwise flatten the reference to a line).
_VIEW_SPANS = 5.0


def _in_view(sim: Simulation, flown: np.ndarray, ref: np.ndarray) -> tuple[int, str]:
    """Samples of ``flown`` (n x d) to draw, and a note when the rest leaves the view."""
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    pad = _VIEW_SPANS * max(float(np.max(hi - lo)), 1.0)
    inside = np.all((flown >= lo - pad) & (flown <= hi + pad), axis=1)
    if inside.all():
        return flown.shape[0], ""
    cut = int(np.argmin(inside))
    note = f"flown signal leaves the plot at t = {sim.t[cut]:.1f} s"
    return cut, note + (" (the run diverges)" if sim.diverged else "")


def trajectory(sim: Simulation, *, title: str | None = None) -> Figure:
    """Trajectory tracking: the flown path and the reference in 3-D and in plan view.

    Parameters
    ----------
    sim : Simulation
        Positions in the local horizon frame (eq. 58) are plotted, in ft.
    title : str, optional
        Figure title (e.g. the paper's caption).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    ref = sim.reference.position
    cut, note = _in_view(sim, sim.local_position, ref)
    flown = sim.local_position[:cut]
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.plot(ref[:, 1], ref[:, 0], ref[:, 2], **_REFERENCE)
    ax3.plot(flown[:, 1], flown[:, 0], flown[:, 2], **_FLOWN)
    ax3.set_xlabel("E (ft)")
    ax3.set_ylabel("N (ft)")
    ax3.set_zlabel("A (ft)")
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(ref[:, 1], ref[:, 0], **_REFERENCE)
    ax.plot(flown[:, 1], flown[:, 0], **_FLOWN)
    ax.plot(ref[0, 1], ref[0, 0], "ko", ms=4)
    ax.set_xlabel("E (ft)")
    ax.set_ylabel("N (ft)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("plan view", fontsize=10)
    if note:
        fig.text(0.01, 0.01, note, color="C3", fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


def velocity(sim: Simulation, *, title: str | None = None) -> Figure:
    """Velocity tracking: V_N, V_E and climb rate V_A against the reference, ft/s.

    Parameters
    ----------
    sim : Simulation
        Velocities in the local horizon frame (eq. 58).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    cut, note = _in_view(sim, sim.local_velocity, sim.reference.velocity)
    for k, (ax, name) in enumerate(zip(axes, ("V_N", "V_E", "V_A"), strict=True)):
        ax.plot(sim.t, sim.reference.velocity[:, k], **_REFERENCE)
        ax.plot(sim.t[:cut], sim.local_velocity[:cut, k], **_FLOWN)
        ax.set_ylabel(f"{name} (ft/s)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    if note:
        axes[0].set_title(note, color="C3", fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


def controls(sim: Simulation, *, title: str | None = None) -> Figure:
    """Control inputs in degrees, held over each sample, with the limits drawn.

    Parameters
    ----------
    sim : Simulation
        Inputs (rad) and limits ``sim.lower``, ``sim.upper`` (eqs. 45-48).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9, 7.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    u = np.rad2deg(sim.u)
    lower, upper = np.rad2deg(sim.lower), np.rad2deg(sim.upper)
    for k, (ax, name) in enumerate(zip(axes, INPUT_NAMES, strict=True)):
        ax.step(sim.t[:-1], u[:, k], where="post", color="C0", lw=1.2, label="input")
        for bound in (lower[k], upper[k]):
            ax.axhline(bound, color="C3", ls=":", lw=1.0)
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
    axes[0].plot([], [], color="C3", ls=":", label="limit (eqs. 45-48)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    return fig
