"""Figures, one function per kind (one concept: every figure of the package is here).

The paper's kinds (Figs. 2-13):

- :func:`trajectory`: trajectory tracking, 3-D and plan view with the reference
  (Figs. 2, 5, 8, 11).
- :func:`velocity`: velocity tracking V_N, V_E, V_A against the reference's velocity
  (Figs. 3, 6, 9, 12).
- :func:`controls`: control inputs in degrees with the limits of eqs. (45)-(48)
  (Figs. 4, 7, 10, 13).

The notebook chapters' kinds: :func:`system_matrices` (A and B as a picture),
:func:`pole_map`, :func:`riccati_convergence` (eq. 31 approaching eq. 32),
:func:`responses` (time histories of several runs); and the weight sweep's:
:func:`pareto` (tracking against control energy) and :func:`sweep_heatmaps`.

Each function builds a :class:`matplotlib.figure.Figure` without pyplot, so it works
with any backend (Agg in scripts and tests, inline in notebooks), and returns it:
``fig.savefig(path)`` writes it, a notebook displays it. Degrees appear only here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ._validation import as_instance
from .frames import wrap_angle
from .limits import to_bounds
from .metrics import as_run
from .model import INPUT_NAMES, STATE_INDEX
from .nonlinear import NL_STATE_NAMES
from .riccati import RiccatiSolution
from .tradeoff import column_sum, pareto_front

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["trajectory", "velocity", "controls"]

#: The curve to compare with the paper's figures: what the controller tracks.
_TRACKED = {"color": "C0", "lw": 1.6,
            "label": "tracked position, body-integrated (what the controller sees)"}
_TRACKED_VELOCITY = {**_TRACKED, "label": "tracked velocity, body axes (what the controller sees)"}
_PHYSICAL = {"color": "C2", "lw": 1.2, "ls": "-.",
             "label": "physical flight path (local velocity integrated)"}
_PHYSICAL_VELOCITY = {**_PHYSICAL, "label": "physical velocity (eq. 58)"}
_LOCAL = {"color": "C1", "lw": 1.0, "ls": ":", "label": "eq. (58) applied to the position"}
_REFERENCE = {"color": "k", "lw": 1.0, "ls": "--", "label": "reference"}
#: The flown signal is drawn while it stays within the reference's range widened on
#: every side by this many times the reference's largest span (a diverging run would
#: otherwise flatten the reference to a line, or break the axis scaling with inf).
_VIEW_SPANS = 5.0
#: The paths are said to differ when they part by more than this fraction of the
#: reference's largest span.
_APART = 0.02
#: A flight more than this far (ft, 3-D, inertial) from its reference point is lost: from
#: then on where it goes is decided by the last bits of its numbers (another CPU or BLAS
#: kernel draws other loops), so its path, altitude and heading are drawn up to there.
_LOST = 100.0


def _broken_at_wraps(t: np.ndarray, degrees: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``t`` and a wrapped angle with a NaN between the samples where it jumps by more than
    180 degrees, so that a wrap is not drawn as a vertical line across the panel. (A flight
    that spins near +/-180 degrees wraps back and forth at times that the last bits of its
    numbers decide: joined, each wrap would be a line; broken, it is a point on the edge.)"""
    jumps = np.flatnonzero(np.abs(np.diff(degrees)) > 180.0) + 1
    return np.insert(np.asarray(t, float), jumps, np.nan), np.insert(degrees, jumps, np.nan)


def _in_view(sim: Simulation, flown: np.ndarray, ref: np.ndarray,
             where: str = "plot") -> tuple[int, str]:
    """Samples of ``flown`` (n x d) to draw, and a note when the rest leaves the view: the
    range of ``ref`` (k x d) widened by :data:`_VIEW_SPANS` spans (NaN and inf leave it).
    ``where`` names the view in the note ("leaves the plot at t = ...")."""
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    pad = _VIEW_SPANS * max(float(np.max(hi - lo)), 1.0)
    inside = np.all((flown >= lo - pad) & (flown <= hi + pad), axis=1)
    if inside.all():
        return flown.shape[0], ""
    cut = int(np.argmin(inside))
    note = f"leaves the {where} at t = {sim.t[cut]:.1f} s"
    return cut, note + (" (the run diverges)" if sim.diverged else "")


def _legend_below(fig: Figure, ax, ncols: int = 2, note: str = "") -> None:
    """The legend of ``ax`` under the axes of ``fig``, where it covers no curve, with
    ``note`` (red) above its entries."""
    handles, labels = ax.get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize=8,
                        frameon=False, title=note or None, title_fontsize=9)
    legend.get_title().set_color("C3")


def _why_apart(sim: Simulation, tracked: np.ndarray, physical: np.ndarray, ref: np.ndarray) -> str:
    """A one-line note when the tracked and the physical path part: the heading (not for
    a diverging run, whose own note says why it leaves)."""
    if sim.diverged:
        return ""
    span = max(float(np.max(ref.max(axis=0) - ref.min(axis=0))), 1.0)
    with np.errstate(invalid="ignore", over="ignore"):
        gap = np.linalg.norm(tracked - physical, axis=1)
    if not np.nanmax(gap, initial=0.0) > _APART * span:
        return ""
    psi = np.rad2deg(np.nanmax(np.abs(sim.x[:, STATE_INDEX["psi"]])))
    return (f"The physical path leaves the tracked one because the heading swings up to "
            f"{psi:.0f} deg: the model integrates the body velocity as if the heading stayed 0 "
            f"(eqs. 38-39).")


def trajectory(sim: Simulation, *, title: str | None = None, local: bool = True,
               inertial: bool = True) -> Figure:
    """Trajectory tracking: the flown path and the reference in 3-D and in plan view.

    The solid curve is the one to compare with the paper's figures: the
    body-integrated position (x, y, -z) the controller tracks (eqs. 38-39).

    Parameters
    ----------
    sim : Simulation
        Positions in ft.
    title : str, optional
        Figure title (e.g. the paper's caption).
    local : bool, optional
        Also draw (dotted) eq. (58) applied to the position, as the paper prints it:
        the body-integrated position rotated by the current attitude.
    inertial : bool, optional
        Also draw (dash-dotted) the physical flight path, the local velocity integrated
        (:attr:`r50lib.simulation.Simulation.inertial_position`): where the helicopter
        actually flies. When it parts from the tracked path, a note at the bottom says
        why (the heading).

    Returns
    -------
    matplotlib.figure.Figure
    """
    as_run(sim)
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    ref = sim.reference.position
    paths = ([(sim.body_position, _TRACKED)]
             + ([(sim.inertial_position, _PHYSICAL)] if inertial else [])
             + ([(sim.local_position, _LOCAL)] if local else []))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax = fig.add_subplot(1, 2, 2)
    ax3.plot(ref[:, 1], ref[:, 0], ref[:, 2], **_REFERENCE)
    ax.plot(ref[:, 1], ref[:, 0], **_REFERENCE, zorder=3)   # on top: visible where tracked
    notes = []
    for path, style in paths:
        cut, note = _in_view(sim, path, ref)
        ax3.plot(path[:cut, 1], path[:cut, 0], path[:cut, 2], **style)
        ax.plot(path[:cut, 1], path[:cut, 0], **style)
        notes += [f"{style['label']}: {note}"] if note else []
    ax3.set_xlabel("E (ft)")
    ax3.set_ylabel("N (ft)")
    ax3.set_zlabel("A (ft)")
    ax.plot(ref[0, 1], ref[0, 0], "ko", ms=4)
    ax.set_xlabel("E (ft)")
    ax.set_ylabel("N (ft)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_title("plan view", fontsize=10)
    if inertial:
        notes.insert(0, _why_apart(sim, sim.body_position, sim.inertial_position, ref))
    _legend_below(fig, ax, note="\n".join(n for n in notes if n))
    if title:
        fig.suptitle(title)
    return fig


def velocity(sim: Simulation, *, title: str | None = None, local: bool = True) -> Figure:
    """Velocity tracking: V_N, V_E and climb rate V_A against the reference, ft/s.

    The solid curve is the body velocity (u, v, -w) the controller tracks (eqs. 38-39),
    the one to compare with the paper's figures.

    Parameters
    ----------
    sim : Simulation
    title : str, optional
    local : bool, optional
        Also draw (dash-dotted) the physical velocity in the local horizon frame,
        eq. (58).

    Returns
    -------
    matplotlib.figure.Figure
    """
    as_run(sim)
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    ref = sim.reference.velocity
    paths = ([(sim.body_velocity, _TRACKED_VELOCITY)]
             + ([(sim.local_velocity, _PHYSICAL_VELOCITY)] if local else []))
    for k, (ax, name) in enumerate(zip(axes, ("V_N", "V_E", "V_A"), strict=True)):
        ax.plot(sim.t, ref[:, k], **_REFERENCE, zorder=3)
        ax.set_ylabel(f"{name} (ft/s)")
        ax.grid(True, alpha=0.3)
    notes = []
    for path, style in paths:
        cut, note = _in_view(sim, path, ref)
        for k, ax in enumerate(axes):
            ax.plot(sim.t[:cut], path[:cut, k], **style)
        notes += [f"{style['label']}: {note}"] if note else []
    axes[-1].set_xlabel("t (s)")
    _legend_below(fig, axes[0], ncols=3)
    if notes:
        axes[0].set_title("; ".join(notes), color="C3", fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


def controls(sim: Simulation, *, title: str | None = None) -> Figure:
    """Control inputs in degrees, held over each sample, with the limits drawn.

    Inputs of a diverging run are drawn until they leave the view (a few times the
    limits), with a note.

    Parameters
    ----------
    sim : Simulation
        Inputs (rad) and limits ``sim.lower``, ``sim.upper`` (eqs. 45-48).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    as_run(sim)
    fig = Figure(figsize=(9, 7.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    with np.errstate(over="ignore"):
        u = np.rad2deg(sim.u)
    lower, upper = np.rad2deg(sim.lower), np.rad2deg(sim.upper)
    cut, note = _in_view(sim, u, np.vstack([lower, upper]))
    for k, (ax, name) in enumerate(zip(axes, INPUT_NAMES, strict=True)):
        ax.step(sim.t[:cut], u[:cut, k], where="post", color="C0", lw=1.2, label="input")
        for bound in (lower[k], upper[k]):
            ax.axhline(bound, color="C3", ls=":", lw=1.0)
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
    axes[0].plot([], [], color="C3", ls=":", label="limit (eqs. 45-48)")
    axes[-1].set_xlabel("t (s)")
    axes[-1].set_xlim(sim.t[0], sim.t[-1])
    _legend_below(fig, axes[0])
    if note:
        axes[0].set_title(f"the inputs: {note}", color="C3", fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


__all__ += ["table2"]

#: Table 2's columns as the bar chart labels them, and their units.
_TABLE2_LABELS = {"mse_vx": "V_N", "mse_vy": "V_E", "mse_vz": "V_A", "mse_n": "N", "mse_e": "E",
                  "mse_a": "A"}


def table2(table, *, frames=None, title: str | None = None) -> Figure:
    """Table 2 as bars on a log scale: per case, the paper's MSE and ours in each frame.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`r50lib.claims.table2` (columns ``case, source, frame`` and the MSE of
        :data:`r50lib.metrics.MSE_COLUMNS`); one panel per case that has a paper row.
    frames : mapping of str to str, optional
        Legend label of each frame key, in the order to draw; default the keys found.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Velocity MSE in (ft/s)^2 and position MSE in ft^2 share the log axis (each bar
        is labelled by its column). Missing values (a diverged run) leave a gap.
    """
    as_instance(table, "table", pd.DataFrame, "the DataFrame of r50lib.claims.table2")
    columns = list(_TABLE2_LABELS)
    missing = [c for c in ("case", "source", "frame", *columns) if c not in table.columns]
    if missing:
        raise ValueError(f"table must have the columns of r50lib.claims.table2, missing {missing}")
    ours = table[table["source"] != "paper"]
    order = list(frames) if frames is not None else list(dict.fromkeys(ours["frame"]))
    labels = dict(frames) if frames is not None else {f: f for f in order}
    numbers = sorted(set(table.loc[table["source"] == "paper", "case"]))
    if not numbers:
        raise ValueError("table has no paper row to compare with")
    fig = Figure(figsize=(5.2 * len(numbers), 4.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(numbers), sharey=True, squeeze=False)).ravel()
    bars = ["paper"] + order
    width = 0.8 / len(bars)
    x = np.arange(len(columns))
    for ax, number in zip(axes, numbers, strict=True):
        rows = table[table["case"] == number]
        for k, key in enumerate(bars):
            pick = rows[rows["source"] == "paper"] if key == "paper" else \
                rows[(rows["source"] != "paper") & (rows["frame"] == key)]
            if pick.empty:
                continue
            values = pick.iloc[0][columns].to_numpy(float)
            ax.bar(x + (k - (len(bars) - 1) / 2) * width, np.where(values > 0, values, np.nan),
                   width, color="k" if key == "paper" else f"C{k - 1}",
                   label="paper (Table 2)" if key == "paper" else f"ours, {labels[key]}")
        ax.axvline(2.5, color="0.5", lw=0.8)       # velocities | positions
        ax.set_yscale("log")
        ax.set_xticks(x, [_TABLE2_LABELS[c] for c in columns])
        ax.set_title(f"Case {number}", fontsize=10)
        ax.grid(True, axis="y", which="both", alpha=0.3)
        ax.set_xlabel("velocity MSE, (ft/s)^2       position MSE, ft^2")
    axes[0].set_ylabel("mean square error (log scale)")
    _legend_below(fig, axes[0], ncols=2)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Figures for the notebook chapters 01-04 (model, Riccati solution, tracking design).
# ---------------------------------------------------------------------------------

__all__ += ["system_matrices", "pole_map", "riccati_convergence", "responses", "sweep_heatmaps"]


def _matrix_panel(ax, M: np.ndarray, rows, cols, title: str) -> None:
    """Signed log-magnitude picture of a matrix; zeros left blank, entries annotated."""
    M = np.asarray(M, float)
    mag = np.full(M.shape, np.nan)
    nz = M != 0
    mag[nz] = np.sign(M[nz]) * (np.log10(np.abs(M[nz])) + 3.0).clip(min=0.2)
    vmax = np.nanmax(np.abs(mag)) if nz.any() else 1.0
    ax.imshow(mag, cmap="RdBu_r", vmin=-vmax, vmax=vmax, aspect="auto")
    for i, j in zip(*np.nonzero(nz), strict=True):
        dark = abs(mag[i, j]) > 0.6 * vmax
        ax.text(j, i, f"{M[i, j]:.3g}", ha="center", va="center", fontsize=6,
                color="w" if dark else "k")
    ax.set_xticks(range(M.shape[1]), cols, rotation=90, fontsize=8)
    ax.set_yticks(range(M.shape[0]), rows, fontsize=8)
    ax.set_xticks(np.arange(M.shape[1] + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(M.shape[0] + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="0.85", lw=0.5)
    ax.tick_params(which="minor", length=0)
    ax.set_title(title, fontsize=10)


def system_matrices(A, B, state_names, input_names, *, row_names=None,
                    title: str | None = None, labels=("A", "B")) -> Figure:
    """A readable picture of ``(A, B)``: sign by colour, magnitude by shade, values written.

    Colour is ``sign(m) * log10(|m|)`` (red positive, blue negative, zero blank), so
    entries from 0.01 to 10^3 are all visible; every nonzero entry is annotated.

    Parameters
    ----------
    A : (n, k) array_like
        State matrix (or any block of it with rows ``row_names``).
    B : (n, m) array_like or None
        Input matrix; None draws A alone.
    state_names : sequence of str
        Column names of A (and row names unless ``row_names`` is given).
    input_names : sequence of str
        Column names of B.
    row_names : sequence of str, optional
    title : str, optional
    labels : pair of str
        Panel titles, default ``("A", "B")``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    A = np.asarray(A, float)
    rows = list(state_names if row_names is None else row_names)
    height = 1.6 + 0.33 * A.shape[0]
    if B is None:
        fig = Figure(figsize=(1.6 + 0.45 * A.shape[1], height), layout="constrained")
        _matrix_panel(fig.add_subplot(1, 1, 1), A, rows, list(state_names), labels[0])
    else:
        B = np.asarray(B, float)
        fig = Figure(figsize=(2.0 + 0.45 * (A.shape[1] + B.shape[1]), height), layout="constrained")
        axA, axB = fig.subplots(1, 2, width_ratios=[A.shape[1], B.shape[1] + 1.5])
        _matrix_panel(axA, A, rows, list(state_names), labels[0])
        _matrix_panel(axB, B, rows, list(input_names), labels[1])
    if title:
        fig.suptitle(title)
    return fig


def _scatter_poles(ax, poles: Mapping, *, size: float, zorder: float | None = None) -> None:
    """One marker and colour per entry of ``poles`` (label to complex poles), hollow where the
    marker has an inside."""
    markers = ("x", "+", "o", "s", "^", "v", "D")
    for k, (label, p) in enumerate(poles.items()):
        p = np.asarray(p, complex)
        style = {"facecolors": "none", "edgecolors": f"C{k}"} if markers[k % 7] in "osD^v" \
            else {"color": f"C{k}"}
        if zorder is not None:
            style["zorder"] = zorder
        ax.scatter(p.real, p.imag, marker=markers[k % 7], s=size, label=label, **style)


def _pole_plane(fig: Figure, ax, linthresh: float, title: str | None) -> Figure:
    """The axes of a pole map: both axes drawn, the real axis symmetric-logarithmic."""
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xscale("symlog", linthresh=linthresh)
    ax.set_xlabel("real part (1/s), symlog scale")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def pole_map(poles, *, title: str | None = None, linthresh: float = 1.0) -> Figure:
    """Eigenvalues in the complex plane, several sets overlaid.

    Parameters
    ----------
    poles : mapping of label -> array_like of complex
        E.g. ``{"hover": ..., "cruise": ...}``.
    title : str, optional
    linthresh : float
        The real axis is symmetric-logarithmic beyond ``+/- linthresh`` (1/s), so
        the slow modes near the origin and the fast rotor modes are both visible.

    Returns
    -------
    matplotlib.figure.Figure
    """
    as_instance(poles, "poles", Mapping, "a mapping of label to eigenvalues")
    fig = Figure(figsize=(9, 4.2), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    _scatter_poles(ax, poles, size=40)
    return _pole_plane(fig, ax, linthresh, title)


def riccati_convergence(solution, P, entries, names, *, title: str | None = None) -> Figure:
    """The Riccati ODE solution K(t) (eq. 31) approaching the ARE solution (eq. 32).

    Parameters
    ----------
    solution : r50lib.riccati.RiccatiSolution
        K(t) on ``solution.t``, integrated backward from ``K(t_f) = H``.
    P : (n, n) array_like
        The ARE solution.
    entries : sequence of (i, j)
        Entries of K to draw in the left panel.
    names : sequence of str
        State names, for the legend.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Left: the chosen ``K_ij(t)`` (solid) and ``P_ij`` (dotted); right: the
        relative distance ``||K(t) - P||_F / ||P||_F`` on a log scale.
    """
    as_instance(solution, "solution", RiccatiSolution, "a RiccatiSolution (riccati.riccati_ode)")
    P = np.asarray(P, float)
    t, K = solution.t, solution.K
    fig = Figure(figsize=(11, 4), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    for k, (i, j) in enumerate(entries):
        ax.plot(t, K[:, i, j], color=f"C{k}", lw=1.4, label=f"K[{names[i]}, {names[j]}]")
        ax.axhline(P[i, j], color=f"C{k}", ls=":", lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("K(t) entry")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("entries of K(t); dotted: ARE solution", fontsize=10)
    dist = np.maximum(np.linalg.norm(K - P, axis=(1, 2)) / np.linalg.norm(P), 1e-17)
    ax2.semilogy(t, dist, color="C0")
    # Whole decades around the curve: autoscaling would follow its smallest value, the
    # ODE solver's last digits, which differ from machine to machine.
    ax2.set_ylim(10.0 ** np.floor(np.log10(dist.min())), 10.0 ** (np.floor(np.log10(dist.max())) + 1))
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("||K(t) - P|| / ||P||")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.set_title("distance to the ARE solution", fontsize=10)
    if title:
        fig.suptitle(title)
    return fig


def responses(t, curves, names, *, units: str = "", title: str | None = None,
              sharey: bool = False, panel_size=(3.8, 2.8), legend_below: bool = False) -> Figure:
    """Time histories of several signals, one panel per signal, several runs overlaid.

    Parameters
    ----------
    t : (k,) array_like
        Times in s.
    curves : mapping of label -> (k, p) array_like
        One array per run, one column per panel.
    names : sequence of str
        The ``p`` panel names (y labels).
    units : str
        Appended to every y label, e.g. ``"ft"``.
    title : str, optional
    sharey : bool
        Share the y axis between panels.
    panel_size : pair of float
        Width and height of each panel in inches.
    legend_below : bool
        One legend below the panels (for many or long labels) instead of one in the
        first panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, float)
    names = list(names)
    ncol = min(len(names), 3)
    nrow = -(-len(names) // ncol)
    width, height = panel_size
    fig = Figure(figsize=(width * ncol, height * nrow + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, sharex=True, sharey=sharey, squeeze=False)).ravel()
    for k, (label, y) in enumerate(curves.items()):
        y = np.asarray(y, float).reshape(t.size, -1)
        for p, ax in enumerate(axes[: len(names)]):
            ax.plot(t, y[:, p], color=f"C{k}", lw=1.3, label=label)
    for p, ax in enumerate(axes):
        if p >= len(names):
            ax.set_visible(False)
            continue
        ax.set_ylabel(f"{names[p]} ({units})" if units else names[p])
        ax.grid(True, alpha=0.3)
    for col in range(ncol):
        # The lowest visible panel of each column carries the time axis.
        ax = axes[max(p for p in range(len(names)) if p % ncol == col)]
        ax.set_xlabel("t (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    if legend_below:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8)
    else:
        axes[0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# The weight sweep (Section 5's trade-off): tracking error against control energy.
# ---------------------------------------------------------------------------------

__all__ += ["pareto"]

#: The paper's two weightings (Section 4), marked on the sweep figure when swept, with
#: the law the paper flies them with.
_PAPER_WEIGHTS = {"Cases 1-2": ((0.01, 0.01, 0.01), "unbounded LQR"),
                  "Cases 3-4": ((5.0, 1.0, 1.0), "bounded optimum")}
#: Axis labels of the sweep's cost columns, with units; the MSE are in the local frame.
_COST_NAMES = {"energy": ("control energy sum u'u dt", "rad$^2$ s"),
               **{c: (f"MSE {_TABLE2_LABELS[c]}", "(ft/s)$^2$") for c in ("mse_vx", "mse_vy", "mse_vz")},
               **{c: (f"MSE {_TABLE2_LABELS[c]}", "ft$^2$") for c in ("mse_n", "mse_e", "mse_a")}}


def _cost_label(columns: list[str]) -> str:
    """``"position MSE N + E + A (ft^2), local frame (eq. 58)"`` and the like."""
    names = [_COST_NAMES.get(c, (c, ""))[0] for c in columns]
    units = {_COST_NAMES.get(c, ("", ""))[1] for c in columns}
    label = " + ".join(names)
    if columns == ["mse_n", "mse_e", "mse_a"]:
        label = "position MSE N + E + A"
    unit = f" ({units.pop()})" if len(units) == 1 and "" not in units else ""
    frame = ", local frame (eq. 58)" if any(c.startswith("mse_") for c in columns) else ""
    return label + unit + frame


def pareto(table, *, x: str = "energy", y=("mse_n", "mse_e", "mse_a"),
           law: str = "unbounded LQR", title: str | None = None) -> Figure:
    """The weight trade-off of Section 5: every stable design and the Pareto front.

    Each stable row of a :func:`r50lib.sweep.run` table is a point (log-log axes),
    coloured by its tracking weight eta; the non-dominated designs of
    :func:`r50lib.tradeoff.pareto_front` are joined by a line, and the paper's weights
    (Cases 1-2: eta = 0.01, Q = 0.01 I, R = 0.01 I; Cases 3-4: eta = 5, Q = I, R = I)
    are marked when the table has a design of the same eta and q / r (the same loop).

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep table (columns of :data:`r50lib.sweep.COLUMNS`).
    x, y : str or sequence of str
        Costs to plot, as in :func:`r50lib.tradeoff.pareto_front` (several columns are
        summed); default control energy (rad^2 s) against the position MSE
        N + E + A (ft^2) of Table 2, in the local frame of eq. (58) as the sweep
        measures it.
    law : str, optional
        The control law the table's designs were flown with (``"unbounded LQR"``, the
        default, or e.g. ``"saturated LQR"``), named in the legend of the paper's weights
        with the paper's own law when it differs: the paper flies Cases 1-2 by
        unbounded LQR and Cases 3-4 by the bounded optimum, which no sweep flies.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a column is missing or no row is stable with positive costs.
    """
    front = pareto_front(table, x=x, y=y)
    cols_x = [x] if isinstance(x, str) else list(x)
    cols_y = [y] if isinstance(y, str) else list(y)
    cost_x, cost_y = column_sum(table, x, "x"), column_sum(table, y, "y")
    shown = table["stable"].to_numpy(bool) & (cost_x > 0) & (cost_y > 0)
    if not shown.any():
        raise ValueError("table has no stable design with positive costs to plot")
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.subplots()
    points = ax.scatter(cost_x[shown], cost_y[shown], c=np.log10(table["eta"][shown]), s=14,
                        cmap="viridis", alpha=0.8, label="stable designs")
    fig.colorbar(points, ax=ax, label="log10 eta")
    fx, fy = column_sum(front, x), column_sum(front, y)
    keep = (fx > 0) & (fy > 0)
    ax.plot(fx[keep], fy[keep], "-o", color="C3", ms=4, lw=1.4, label="Pareto front")
    # the loop depends on q and r only through q / r (r50lib._engine.distinct)
    eta, ratio = table["eta"].to_numpy(float), (table["q"] / table["r"]).to_numpy(float)
    for k, (cases, (w, paper_law)) in enumerate(_PAPER_WEIGHTS.items()):
        same = np.isclose(eta, w[0], rtol=1e-9) & np.isclose(ratio, w[1] / w[2], rtol=1e-9)
        rows = np.flatnonzero(same & shown)
        if rows.size:
            note = "" if law == paper_law else f" (the paper: {paper_law})"
            ax.plot(cost_x[rows], cost_y[rows], marker="*", ls="none", ms=14,
                    color=f"C{k + 1}", mec="k", label=f"paper's {cases} weights, {law}{note}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(_cost_label(cols_x))
    ax.set_ylabel(_cost_label(cols_y))
    ax.grid(True, which="both", alpha=0.3)
    unstable = int((~table["stable"].to_numpy(bool)).sum())
    ax.set_title(f"{int(shown.sum())} stable designs plotted, {unstable} unstable or failed",
                 fontsize=10)
    _legend_below(fig, ax, ncols=1)
    if title:
        fig.suptitle(title)
    return fig


def sweep_heatmaps(table, values, *, x: str = "eta", y: str = "q", title: str | None = None,
                   log: bool = True) -> Figure:
    """Heatmaps of sweep results over two weight axes, one panel per quantity.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`r50lib.sweep.run` table whose ``x`` and ``y`` columns form a grid
        (one row per grid point; other weight columns held fixed).
    values : mapping of label -> column name or (len(table),) array_like
        The quantities to draw, e.g. ``{"position MSE N+E+A (ft^2)": sums, "energy":
        "energy"}``. Non-finite values (unstable or failed designs) are drawn grey.
    x, y : str
        Columns for the horizontal and vertical axes (log-spaced axes are labelled
        with their values).
    title : str, optional
    log : bool
        Colour by ``log10`` of the value (for positive quantities spanning decades).

    Returns
    -------
    matplotlib.figure.Figure
    """
    xs = np.unique(table[x].to_numpy(float))
    ys = np.unique(table[y].to_numpy(float))
    ix = np.searchsorted(xs, table[x].to_numpy(float))
    iy = np.searchsorted(ys, table[y].to_numpy(float))
    n = len(values)
    fig = Figure(figsize=(4.6 * n, 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, n, squeeze=False)).ravel()
    for ax, (label, value) in zip(axes, values.items(), strict=True):
        v = table[value].to_numpy(float) if isinstance(value, str) else np.asarray(value, float)
        grid = np.full((ys.size, xs.size), np.nan)
        grid[iy, ix] = v
        shown = np.where(grid > 0, np.log10(np.where(grid > 0, grid, 1.0)), np.nan) if log else grid
        ax.set_facecolor("0.8")
        img = ax.imshow(np.ma.masked_invalid(shown), origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(img, ax=ax, label=f"log10 {label}" if log else label, shrink=0.9)
        step_x = max(1, xs.size // 6)
        step_y = max(1, ys.size // 6)
        ax.set_xticks(range(0, xs.size, step_x), [f"{v:.3g}" for v in xs[::step_x]], fontsize=8)
        ax.set_yticks(range(0, ys.size, step_y), [f"{v:.3g}" for v in ys[::step_y]], fontsize=8)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
    fig.text(0.01, 0.01, "grey: unstable or failed design", fontsize=8, color="0.4")
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Flights on the quasi-nonlinear model: inertial frame.
# ---------------------------------------------------------------------------------

__all__ += ["flight_comparison", "speed_profiles"]


def flight_comparison(flights, *, title: str | None = None, plan_limits=None) -> Figure:
    """Several flights of one reference: plan view, altitude, heading and error, inertial.

    Parameters
    ----------
    flights : mapping of label -> r50lib.flight.Flight
        Flown along the same reference (the first one's is drawn).
    title : str, optional
    plan_limits : (E_min, E_max, N_min, N_max), optional
        ft: the plan view shows this box only (e.g. one corner, at equal scales); the
        other panels show the whole flights. Default: the whole plan.

    Returns
    -------
    matplotlib.figure.Figure
        Plan view (E, N in ft, reference dashed), altitude A (ft) against t, the heading
        error ``psi - psi_ref`` (deg, wrapped to +/-180, symmetric-log scale so that
        hundredths of a degree and full turns both show; the curve is broken where it wraps,
        not joined by a vertical line) against t, and the 3-D inertial
        position error (ft, log scale) against t. A flight that leaves the reference's
        neighbourhood (in plan or in altitude) is drawn up to where it leaves, and a flight
        that is lost (more than 100 ft from its reference point) up to where it is lost,
        noted under the plan view's title; its heading error up to the first of these.
        Beyond, where a lost aircraft goes is decided by the last bits of its numbers,
        which differ from machine to machine. The error panel shows every flight whole.
        One legend, below the panels.
    """
    if plan_limits is not None:
        plan_limits = np.asarray(plan_limits, dtype=float)
        if (plan_limits.shape != (4,) or not np.isfinite(plan_limits).all()
                or not (plan_limits[0] < plan_limits[1] and plan_limits[2] < plan_limits[3])):
            raise ValueError(f"plan_limits must be four finite numbers (E_min, E_max, N_min, N_max) "
                             f"in ft with E_min < E_max and N_min < N_max, got {plan_limits.tolist()}")
    fig = Figure(figsize=(11, 8), layout="constrained")
    (plan, alt), (head, err) = fig.subplots(2, 2)
    ref = next(iter(flights.values())).reference
    plan.plot(ref.position[:, 1], ref.position[:, 0], **_REFERENCE)
    alt.plot(ref.t, ref.position[:, 2], **_REFERENCE)
    notes = []
    for k, (label, fl) in enumerate(flights.items()):
        color = f"C{k}"
        pos = fl.inertial_position
        error = np.linalg.norm(fl.inertial_error, axis=1)
        off = ~(error <= _LOST)                     # NaN (a diverged run) is off too
        lost = int(np.argmax(off)) if off.any() else error.size
        cut, note = _in_view(fl, pos[:, :2], ref.position[:, :2], "plan view")
        cut_alt, note_alt = _in_view(fl, pos[:, 2:], ref.position[:, 2:], "altitude panel")
        shown = [note if cut < lost else "", note_alt if cut_alt < lost else ""]
        if lost < max(cut, cut_alt):
            shown.append(f"lost (more than {_LOST:g} ft off) at t = {fl.t[lost]:.1f} s"
                         + (" (the run diverges)" if fl.diverged else ""))
        notes += [f"{label}: {n}" for n in dict.fromkeys(shown) if n]
        cut, cut_alt = min(cut, lost), min(cut_alt, lost)
        plan.plot(pos[:cut, 1], pos[:cut, 0], color=color, lw=1.3, label=label)
        alt.plot(fl.t[:cut_alt], pos[:cut_alt, 2], color=color, lw=1.3)
        near = min(cut, cut_alt)
        head.plot(*_broken_at_wraps(fl.t[:near], np.rad2deg(fl.heading_error[:near])), color=color,
                  lw=1.1)
        err.semilogy(fl.t, np.maximum(error, 1e-6), color=color, lw=1.1)
    plan.plot(ref.position[0, 1], ref.position[0, 0], "ko", ms=4)
    plan.set_xlabel("E (ft)")
    plan.set_ylabel("N (ft)")
    if plan_limits is None:
        plan.set_aspect("equal", adjustable="datalim")
    else:
        plan.set_xlim(*plan_limits[:2])
        plan.set_ylim(*plan_limits[2:])
        plan.set_aspect("equal", adjustable="box")
        notes.insert(0, "zoomed in")
    plan.set_title("\n".join(["plan view, inertial (N, E states)"] + notes), fontsize=9)
    alt.set_ylabel("A (ft)")
    alt.set_title("altitude A = -D", fontsize=10)
    head.set_yscale("symlog", linthresh=0.1)
    worst = max((float(np.nanmax(np.abs(line.get_ydata()), initial=0.0)) for line in head.get_lines()),
                default=0.0)
    head.set_ylim(-max(1.0, 1.5 * worst), max(1.0, 1.5 * worst))
    head.set_ylabel("psi - psi_ref (deg)")
    head.set_title("heading error against the controller's heading reference", fontsize=10)
    err.set_ylabel("|position error| (ft)")
    err.set_title("3-D inertial position error", fontsize=10)
    for ax in (alt, head, err):
        ax.set_xlabel("t (s)")
    for ax in (plan, alt, head, err):
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = plan.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3), fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


def speed_profiles(references, *, t_max: float | None = None, title: str | None = None) -> Figure:
    """Ground speed and horizontal acceleration of several references, against time.

    Parameters
    ----------
    references : mapping of label -> r50lib.trajectories.Reference
    t_max : float, optional
        Draw up to this time (s).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Speed ``|(V_N, V_E)|`` in ft/s and acceleration ``|(A_N, A_E)|`` in ft/s^2 (of the
        reference's own acceleration: exact for a feasible reference, the derivative of
        the sampled velocity otherwise).
    """
    fig = Figure(figsize=(10, 5.5), layout="constrained")
    speed, accel = fig.subplots(2, 1, sharex=True)
    for k, (label, ref) in enumerate(references.items()):
        keep = slice(None) if t_max is None else ref.t <= t_max
        speed.plot(ref.t[keep], np.hypot(*ref.velocity[keep, :2].T), color=f"C{k}", lw=1.3,
                   label=label)
        accel.plot(ref.t[keep], np.hypot(*ref.acceleration[keep, :2].T), color=f"C{k}", lw=1.1)
    speed.set_ylabel("ground speed (ft/s)")
    accel.set_ylabel("horizontal acceleration (ft/s$^2$)")
    accel.set_yscale("symlog", linthresh=1.0)
    accel.set_xlabel("t (s)")
    for ax in (speed, accel):
        ax.grid(True, which="both", alpha=0.3)
    speed.legend(loc="lower right", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Turbulence and the Monte Carlo over the model's uncertainty.
# ---------------------------------------------------------------------------------

__all__ += ["spectra", "robustness_histograms", "robustness_vs_sigma", "sensitivity_ranking"]


def spectra(f, estimated, analytic=None, names=("u", "v", "w"), *,
            units: str = "(ft/s)$^2$/Hz", title: str | None = None) -> Figure:
    """Power spectral densities, one panel per component, estimates against a model.

    Parameters
    ----------
    f : (k,) array_like
        Frequencies in Hz (those <= 0 are left out: log axes).
    estimated : mapping of label -> (k, p) array_like
        E.g. Welch estimates of gust records (``scipy.signal.welch``), one column per
        component, drawn solid.
    analytic : (k, p) array_like, optional
        The model's density on ``f`` (e.g. :func:`r50lib.disturbance.dryden_psd`), drawn
        dashed black.
    names : sequence of str
        The ``p`` component names.
    units : str
        Of the density, for the y label.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    f = np.asarray(f, float)
    keep = f > 0
    names = list(names)
    fig = Figure(figsize=(3.8 * len(names), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names), sharey=True))
    for k, (label, psd) in enumerate(estimated.items()):
        psd = np.asarray(psd, float).reshape(f.size, -1)
        for p, ax in enumerate(axes):
            ax.loglog(f[keep], psd[keep, p], color=f"C{k}", lw=1.1, label=label)
    if analytic is not None:
        model = np.asarray(analytic, float).reshape(f.size, -1)
        for p, ax in enumerate(axes):
            ax.loglog(f[keep], model[keep, p], color="k", ls="--", lw=1.2, label="model")
    for ax, name in zip(axes, names, strict=True):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("f (Hz)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel(f"PSD {units}")
    axes[0].legend(loc="lower left", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def _histogram(ax, values: np.ndarray, color: str, count: int = 30) -> None:
    """A histogram of the positive ``values``: log-spaced bins on a log axis when they span
    more than a decade, linear ones otherwise."""
    if not values.size:
        return
    lo, hi = float(values.min()), float(values.max())
    if hi > 10.0 * lo:
        ax.hist(values, bins=np.geomspace(lo, hi, count + 1), color=color, alpha=0.8)
        ax.set_xscale("log")
    else:
        ax.hist(values, bins=count, color=color, alpha=0.8)


def robustness_histograms(table, *, nominal: float | None = None, track_bound: float | None = None,
                          title: str | None = None) -> Figure:
    """A Monte-Carlo study (:func:`r50lib.robustness.monte_carlo`) at a glance, four panels.

    The 3-D RMS error ``rms`` (histogram; the nominal flight's marked), the
    largest error ``max_error`` (empirical distribution, the fraction of samples at or
    below each value; the ``tracks`` bound marked), the stability margin ``1 - radius`` of
    the sampled linear loop (histogram; the samples with a radius of 1 or more,
    and those without the trims the loop needs, counted in the title) and the fraction
    of steps with an input on a limit (histogram, percent). Diverged flights (NaN
    measures) are counted in the titles, not drawn. A histogram spanning more than a
    decade has log-spaced bins on a log axis.

    Parameters
    ----------
    table : pandas.DataFrame
        A Monte-Carlo table.
    nominal : float, optional
        The nominal flight's ``rms`` (ft).
    track_bound : float, optional
        The bound of ``tracks`` (ft).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    (rms_ax, err_ax), (rad_ax, sat_ax) = fig.subplots(2, 2)
    n = len(table)
    rms = table["rms"].to_numpy(float)
    finite = rms[np.isfinite(rms) & (rms > 0)]
    gone = n - int(np.isfinite(rms).sum())
    _histogram(rms_ax, finite, "C0")
    if nominal is not None:
        rms_ax.axvline(nominal, color="k", ls="--", lw=1.2, label=f"nominal model: {nominal:.3g} ft")
        rms_ax.legend(loc="upper right", fontsize=8)
    rms_ax.set_xlabel("RMS 3-D inertial error (ft)")
    rms_ax.set_ylabel("samples")
    rms_ax.set_title(f"{n} samples; {gone} diverged (not drawn)", fontsize=10)
    worst = np.sort(table["max_error"].to_numpy(float))
    shown = np.isfinite(worst) & (worst > 0)
    err_ax.step(worst[shown], (np.flatnonzero(shown) + 1) / n, where="post", color="C0")
    if track_bound is not None:
        share = float(table["tracks"].mean())
        err_ax.axvline(track_bound, color="C3", ls=":", lw=1.2,
                       label=f"track bound {track_bound:g} ft: {100 * share:.1f} % track")
        err_ax.legend(loc="lower right", fontsize=8)
    err_ax.set_xscale("log")
    err_ax.set_ylim(0.0, 1.02)
    err_ax.set_xlabel("largest 3-D inertial error (ft)")
    err_ax.set_ylabel("fraction of samples at or below")
    radius = table["spectral_radius"].to_numpy(float)
    _histogram(rad_ax, 1.0 - radius[radius < 1.0], "C1")
    rad_ax.set_xlabel("1 - spectral radius of the sampled linear loop (> 0: stable)")
    rad_ax.set_ylabel("samples")
    rad_ax.set_title(f"{100 * float(table['stable'].mean()):.1f} % stable (radius < 1, flight "
                     f"finite); radius >= 1: {int((radius >= 1).sum())} (no trim: "
                     f"{int(np.isinf(radius).sum())})", fontsize=10)
    saturated = 100 * table["saturated_fraction"].to_numpy(float)
    sat_ax.hist(saturated[np.isfinite(saturated)], bins=30, color="C2", alpha=0.8)
    sat_ax.set_xlabel("steps with an input on a limit (%)")
    sat_ax.set_ylabel("samples")
    for ax in (rms_ax, err_ax, rad_ax, sat_ax):
        ax.grid(True, which="both", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def robustness_vs_sigma(summaries, *, measure: str = "rms", nominal: float | None = None,
                        title: str | None = None) -> Figure:
    """Monte-Carlo studies against the spread of the factors: error quantiles and the
    fractions stable and tracking.

    Parameters
    ----------
    summaries : mapping of float -> r50lib.robustness.Summary
        Keyed by sigma (the spread of the log factors); each with the quantiles ``q50``,
        ``q95`` and ``max`` of ``measure`` (:func:`r50lib.robustness.summary`).
    measure : str
        The measure of the left panel (ft), default ``rms``.
    nominal : float, optional
        The nominal flight's value of ``measure``, drawn as a line.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Left: the median, 95th percentile and largest value of ``measure`` (log scale;
        an infinite quantile, from diverged flights, is left out). Right: the percentage of
        samples stable and tracking.
    """
    sigmas = np.array(sorted(summaries), float)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    err_ax, share_ax = fig.subplots(1, 2)
    for k, (level, label) in enumerate((("q50", "median"), ("q95", "95th percentile"),
                                        ("max", "largest"))):
        values = np.array([summaries[s].quantiles.loc[level, measure] for s in sigmas], float)
        keep = np.isfinite(values)
        err_ax.semilogy(100 * sigmas[keep], values[keep], "-o", color=f"C{k}", ms=4, label=label)
    if nominal is not None:
        err_ax.axhline(nominal, color="k", ls="--", lw=1.0, label="nominal model")
    err_ax.set_xlabel("sigma, spread of the factors (%)")
    err_ax.set_ylabel(f"{measure} (ft)")
    err_ax.legend(loc="upper left", fontsize=8)
    for k, name in enumerate(("stable", "tracks")):
        share_ax.plot(100 * sigmas, [100 * getattr(summaries[s], name) for s in sigmas], "-o",
                      color=f"C{k + 3}", ms=4, label=name)
    share_ax.set_ylim(-2, 102)
    share_ax.set_xlabel("sigma, spread of the factors (%)")
    share_ax.set_ylabel("samples (%)")
    share_ax.legend(loc="lower left", fontsize=8)
    for ax in (err_ax, share_ax):
        ax.grid(True, which="both", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def sensitivity_ranking(ranking, *, measure: str = "the RMS error", title: str | None = None) -> Figure:
    """Which parameters matter: the rank correlations of :func:`r50lib.robustness.sensitivity`.

    Parameters
    ----------
    ranking : pandas.DataFrame
        Index the parameters (largest first), columns ``rho`` and ``significant``.
    measure : str
        What the factors were correlated with, for the axis label.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One horizontal bar per parameter, the first at the top, coloured when the
        correlation is significant (beyond its 95 % band for an independent factor), grey
        otherwise.
    """
    names = list(ranking.index)
    rho = ranking["rho"].to_numpy(float)
    colours = ["C3" if s else "0.7" for s in ranking["significant"].to_numpy(bool)]
    fig = Figure(figsize=(6.5, 0.8 + 0.28 * len(names)), layout="constrained")
    ax = fig.subplots()
    rows = np.arange(len(names))[::-1]
    ax.barh(rows, np.nan_to_num(rho), color=colours)
    ax.set_yticks(rows, names, fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(-1.0, 1.0)
    ax.set_xlabel(f"Spearman rank correlation of the factor with {measure}")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title("red: significant at 95 %; grey: within the band of chance", fontsize=9)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Stability margins at the plant input (r50lib.margins): LQR, sampled, LQG, recovery.
# ---------------------------------------------------------------------------------

__all__ += ["return_difference_curves", "nyquist_margins", "margins_sweep"]

#: The columns of a margins table (r50lib.margins.COLUMNS) as the sweep's panels show them.
_MARGIN_PANELS = (("gm_up_db", "gain margin up (dB)"), ("gm_down_db", "gain margin down (dB)"),
                  ("pm_deg", "phase margin (deg)"), ("disk_gm_db", "disk margin, +/- gain (dB)"))


def return_difference_curves(omega, curves, *, title: str | None = None) -> Figure:
    """The return-difference inequality against frequency, one curve per loop.

    Parameters
    ----------
    omega : (k,) array_like
        Frequencies, rad/s (log axis).
    curves : mapping of label -> (k,) array_like
        The margin of the inequality at each frequency
        (:func:`r50lib.margins.return_difference_curve`): >= 0 where it holds.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        ``1 + margin`` (the smallest eigenvalue of ``R^-1/2 (I + L)^H R (I + L) R^-1/2``)
        on a log scale, with the inequality's bound 1 drawn; a curve below it breaks
        the inequality.
    """
    omega = np.asarray(omega, float)
    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    for k, (label, curve) in enumerate(curves.items()):
        value = 1.0 + np.asarray(curve, float)
        ax.loglog(omega, np.where(value > 0, value, np.nan), color=f"C{k}", lw=1.3, label=label)
    ax.axhline(1.0, color="k", ls="--", lw=1.0, label="bound of the inequality (1)")
    ax.set_xlabel(r"$\omega$ (rad/s)")
    ax.set_ylabel(r"$\lambda_{min}\,(R^{-1/2}(I+L)^H R\,(I+L)\,R^{-1/2})$")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def nyquist_margins(loops, omega, *, title: str | None = None, radius: float = 3.0) -> Figure:
    """Nyquist curves of scalar loops near -1, with the LQR's forbidden disk.

    Parameters
    ----------
    loops : mapping of label -> r50lib.margins.Loop
        Scalar loops (one input broken, the others closed: :meth:`r50lib.margins.Loop.
        channel`).
    omega : (k,) array_like
        Frequencies, rad/s (positive; the mirror image for negative ones is drawn thin);
        a sampled loop's up to its Nyquist frequency ``pi/dt``.
    title : str, optional
    radius : float
        Half width of the view around the origin.

    Returns
    -------
    matplotlib.figure.Figure
        The curves, the critical point -1, and the disk of radius 1 about -1 that a
        continuous LQR loop never enters (``|1 + L| >= 1``).
    """
    fig = Figure(figsize=(6.2, 6.2), layout="constrained")
    ax = fig.subplots()
    theta = np.linspace(0.0, 2 * np.pi, 361)
    ax.fill(-1 + np.cos(theta), np.sin(theta), color="0.9", zorder=0,
            label="|1 + L| < 1 (no LQR loop enters)")
    omega = np.asarray(omega, float)
    for k, (label, loop) in enumerate(loops.items()):
        # a sampled loop up to its Nyquist frequency (beyond it the curve repeats)
        w = omega if loop.dt is None else omega[omega <= np.pi / loop.dt]
        L = loop.response(w)[:, 0, 0]
        ax.plot(L.real, L.imag, color=f"C{k}", lw=1.4, label=label)
        ax.plot(L.real, -L.imag, color=f"C{k}", lw=0.6, alpha=0.6)
    ax.plot([-1.0], [0.0], "k+", ms=12, mew=2, label="-1")
    ax.set_xlim(-radius, radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def margins_sweep(x, tables, *, xlabel: str, reference=None, logx: bool = False,
                  caps=(40.0, 120.0), title: str | None = None) -> Figure:
    """Margins at the plant input against a parameter (a sample period, a recovery gain).

    Parameters
    ----------
    x : (k,) array_like
        The parameter's values.
    tables : sequence of pandas.DataFrame
        One margins table per value (:func:`r50lib.margins.at_input`,
        :func:`r50lib.margins.table`): rows the inputs, columns
        :data:`r50lib.margins.COLUMNS`. NaN (an unstable loop) leaves a gap.
    xlabel : str
    reference : pandas.DataFrame, optional
        A table drawn as dashed levels (e.g. the continuous LQR's).
    logx : bool
        A log axis for the parameter (values <= 0 are drawn at the left edge).
    caps : pair of float
        The largest gain (dB) and phase (degrees) drawn: a panel with a value at or
        beyond it (inf included) ends there and draws those values on its top edge.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: gain margin up and down, phase margin, disk margin; one line per
        input; the LQR's guarantees (6.02 dB, 60 deg) as dotted lines.
    """
    x = np.asarray(x, float)
    names = list(tables[0].index)
    fig = Figure(figsize=(11, 6.8), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, (column, label) in zip(axes, _MARGIN_PANELS, strict=True):
        cap = caps[1] if column == "pm_deg" else caps[0]
        values = np.array([[t.loc[n, column] for n in names] for t in tables], float)
        levels = (np.full(len(names), np.nan) if reference is None
                  else np.array([reference.loc[n, column] for n in names], float))
        every = np.concatenate([values.ravel(), levels])
        every = every[~np.isnan(every)]
        finite = every[np.isfinite(every)]
        top = cap if np.any(every >= cap) else 1.15 * max(float(finite.max(initial=1.0)), 1.0)
        for k, name in enumerate(names):
            ax.plot(x, np.minimum(values[:, k], top), "-o", color=f"C{k}", ms=3, lw=1.3,
                    label=name)
            if not np.isnan(levels[k]):
                ax.axhline(min(levels[k], top), color=f"C{k}", ls="--", lw=0.8)
        if column != "gm_up_db":
            ax.axhline(60.0 if column == "pm_deg" else 20 * np.log10(2.0), color="k", ls=":",
                       lw=1.0)
        ax.set_ylim(0.0, top * 1.02)
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        if logx:
            ax.set_xscale("symlog", linthresh=float(np.min(x[x > 0], initial=1.0)))
    for ax in axes[2:]:
        ax.set_xlabel(xlabel)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center",
               ncols=len(names), fontsize=8,
               title=f"input (dashed: reference; dotted: the LQR's guarantee; top edge: "
                     f"{caps[0]:g} dB, {caps[1]:g} deg or more, inf included)", title_fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# The concluding remarks' design criteria: minimum time, minimum effort, terminal control.
# ---------------------------------------------------------------------------------

__all__ += ["minimum_time", "effort_tradeoff", "terminal_miss"]

_AXES_NEA = ("north (ft)", "east (ft)", "altitude (ft)")


def minimum_time(solution, flights=None, *, title: str | None = None) -> Figure:
    """The minimum-time flight (:func:`r50lib.bounded.minimum_time`): path and inputs.

    Left, north, east and altitude against time; right, the four inputs in degrees with
    the limits of eqs. (45)-(48). The linear optimum (body-integrated position, which
    near hover with zero heading is the local frame to first order) is drawn with each
    flight on the truth model (inertial N, E, altitude) that followed it.

    Parameters
    ----------
    solution : MinimumTime
        A feasible solution on an R-50 plant (:func:`r50lib.waypoint.with_position`).
    flights : mapping of str to Flight, optional
        Flights on the truth model (:func:`r50lib.flight.fly`), by label.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if solution.t is None:
        raise ValueError("solution must be feasible (an infeasible search has no trajectory)")
    flights = dict(flights or {})
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(4, 2, sharex=True)
    up = np.array([1.0, 1.0, -1.0])
    optimum = solution.x[:, :3] * up
    tp = solution.problem
    lower, upper = np.rad2deg(tp.lower), np.rad2deg(tp.upper)
    for k in range(3):
        ax = axes[k, 0]
        ax.plot(solution.t, optimum[:, k], color="k", lw=1.4, label="minimum-time optimum (linear model)")
        for j, (label, flown) in enumerate(flights.items()):
            ax.plot(flown.t, flown.states[:, 14 + k] * up[k], color=f"C{j}", lw=1.0, ls="--",
                    label=f"{label} (truth model, inertial)")
        ax.axvline(solution.t_min, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel(_AXES_NEA[k])
        ax.grid(True, alpha=0.3)
    axes[3, 0].axis("off")
    for k, name in enumerate(INPUT_NAMES):
        ax = axes[k, 1]
        ax.step(solution.t[:-1], np.rad2deg(solution.u[:, k]), where="post", color="k", lw=1.2)
        for j, flown in enumerate(flights.values()):
            held = min(flown.u.shape[0], flown.t.size - 1)
            ax.step(flown.t[:held], np.rad2deg(flown.u[:held, k]), where="post", color=f"C{j}",
                    lw=0.8, ls="--")
        for bound in (lower[k], upper[k]):
            ax.axhline(bound, color="C3", ls=":", lw=1.0)
        ax.axvline(solution.t_min, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
    axes[3, 1].set_xlabel("t (s)")
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 0].xaxis.set_tick_params(labelbottom=True)
    axes[0, 1].plot([], [], color="C3", ls=":", label="limit (eqs. 45-48)")
    axes[0, 1].plot([], [], color="0.5", ls=":", label=f"t_min = {solution.t_min:.4g} s")
    handles, labels = [], []
    for ax in (axes[0, 0], axes[0, 1]):
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    axes[3, 0].legend(handles, labels, loc="center", fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def effort_tradeoff(curve, *, t_min: float | None = None, others=None,
                    title: str | None = None) -> Figure:
    """The least effort against the time allowed (:func:`r50lib.waypoint.effort_curve`).

    Parameters
    ----------
    curve : pandas.DataFrame
        Indexed by ``t_f`` (s), with ``effort`` and ``feasible``.
    t_min : float, optional
        The minimum time (s), drawn as the curve's left end.
    others : mapping of str to (float, float), optional
        Other designs' (arrival time s, effort) points, e.g. the paper's Case 3.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.subplots()
    ok = curve[curve["feasible"]]
    ax.plot(ok.index, ok["effort"], "o-", color="C0", lw=1.4, ms=4,
            label="least effort meeting the terminal condition")
    if t_min is not None:
        ax.axvline(t_min, color="C3", ls=":", lw=1.0, label=f"minimum time {t_min:.4g} s")
    for j, (label, (t_arrive, effort)) in enumerate(dict(others or {}).items()):
        ax.plot([t_arrive], [effort], marker="s^dv"[j % 4], ls="none", color=f"C{j + 1}", ms=7,
                label=label)
    ax.set_yscale("log")
    ax.set_xlabel("time allowed t_f (s)")
    ax.set_ylabel("input energy sum u'u dt (rad$^2$ s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def terminal_miss(tables, *, column: str = "bounded_scaled", floors=None, tolerance: float | None = None,
                  unit: str = "tolerances", title: str | None = None) -> Figure:
    """The final miss against the terminal weight (:func:`r50lib.waypoint.terminal_sweep`).

    Parameters
    ----------
    tables : mapping of str to pandas.DataFrame
        Sweeps by label (e.g. by final time), each indexed by ``h`` (a zero weight is left
        out of the logarithmic axis).
    column : str
        The miss drawn, e.g. ``"bounded_scaled"`` or ``"riccati_miss"``.
    floors : mapping of str to float, optional
        Horizontal lines by label, e.g. the best miss any input reaches in that time
        (:func:`r50lib.waypoint.reach`).
    tolerance : float, optional
        Drawn as a horizontal line (the terminal condition of the other criteria).
    unit : str
        Of the miss.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.subplots()
    for j, (label, table) in enumerate(dict(tables).items()):
        shown = table[table.index > 0]
        ax.plot(shown.index, shown[column], "os^v"[j % 4] + "-", color=f"C{j}", lw=1.3, ms=4, label=label)
    for label, value in dict(floors or {}).items():
        ax.axhline(value, color="0.3", ls="--", lw=0.9, label=label)
    if tolerance is not None:
        ax.axhline(tolerance, color="C3", ls=":", lw=1.0, label=f"tolerance ({tolerance:g} {unit})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("terminal weight h (H = h I)")
    ax.set_ylabel(f"final miss ({unit})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Weights from poles: a prescribed degree of stability, assigned poles, placement.
# ---------------------------------------------------------------------------------

__all__ += ["target_poles", "design_comparison"]


def target_poles(poles, targets=None, *, alpha: float | None = None, title: str | None = None,
                 linthresh: float = 1.0) -> Figure:
    """Closed-loop poles of several designs against target poles and a degree of stability.

    Parameters
    ----------
    poles : mapping of label -> array_like of complex
        Each design's closed-loop poles (1/s).
    targets : array_like of complex, optional
        Target poles, drawn as black stars.
    alpha : float, optional
        A prescribed degree of stability (1/s): the half-plane right of ``-alpha`` is
        shaded, and every pole of a design with that ``alpha`` lies left of it.
    title : str, optional
    linthresh : float
        The real axis is symmetric-logarithmic beyond ``+/- linthresh`` (1/s).

    Returns
    -------
    matplotlib.figure.Figure
    """
    as_instance(poles, "poles", Mapping, "a mapping of label to poles")
    fig = Figure(figsize=(9, 4.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    _scatter_poles(ax, poles, size=44, zorder=3)
    if targets is not None:
        t = np.asarray(targets, complex)
        ax.scatter(t.real, t.imag, marker="*", s=70, color="k", label="targets", zorder=2)
    if alpha is not None:
        ax.axvspan(-float(alpha), 0.0, color="C3", alpha=0.12, lw=0,
                   label=f"right of -alpha = {-float(alpha):g} 1/s")
        ax.axvline(-float(alpha), color="C3", lw=1.0, ls="--")
    return _pole_plane(fig, ax, linthresh, title)


def design_comparison(table, *, limits_deg=(5.0, 5.0, 22.0, 10.0), title: str | None = None) -> Figure:
    """Designs side by side: the inputs they ask for and how well they track.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per design with the columns of :func:`r50lib.pole_weights.compare`
        (``linear_peak_*_deg``, ``linear_rms_error_ft``, ``truth_rms_error_ft``,
        ``truth_saturated_fraction``).
    limits_deg : four floats
        The input limits of eqs. (45)-(48) in degrees (lat, lon, ped, col), drawn on the
        peaks.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Left: the peak of each input on the linear model, unbounded, against its limit;
        middle: the 3-D RMS position error (ft, inertial frame, log scale) on the linear
        model and on the truth model (saturated by eq. 56; a lost truth flight, with a
        ``truth_lost_at_s``, is marked by when it was lost); right: the fraction of
        samples of the truth flight with an input on its limit.
    """
    as_instance(table, "table", pd.DataFrame, "a DataFrame (r50lib.pole_weights.compare)")
    inputs = [n.removeprefix("delta_") for n in INPUT_NAMES]
    labels = list(table.index)
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax_peak, ax_err, ax_sat = fig.subplots(1, 3, width_ratios=(2.2, 1.4, 1.0))
    x = np.arange(len(inputs))
    width = 0.8 / max(len(labels), 1)
    for k, label in enumerate(labels):
        peaks = [float(table.loc[label, f"linear_peak_{n}_deg"]) for n in inputs]
        ax_peak.bar(x + (k - (len(labels) - 1) / 2) * width, peaks, width, color=f"C{k}",
                    label=label)
    for j, limit in enumerate(limits_deg):
        ax_peak.hlines(limit, j - 0.45, j + 0.45, color="k", lw=1.2,
                       label="limit, eqs. (45)-(48)" if j == 0 else None)
    ax_peak.set_xticks(x, inputs)
    ax_peak.set_ylabel("peak |input| on the linear model, unbounded (deg)")
    ax_peak.legend(loc="upper left", fontsize=8)
    rows = np.arange(len(labels))
    for k, (column, name) in enumerate((("linear_rms_error_ft", "linear model"),
                                        ("truth_rms_error_ft", "truth model, saturated"))):
        values = table[column].to_numpy(float)
        ax_err.barh(rows + (k - 0.5) * 0.38, values, 0.38, color=("0.35", "C1")[k], label=name)
    ax_err.set_xscale("log")
    errors = table[["linear_rms_error_ft", "truth_rms_error_ft"]].to_numpy(float)
    positive = errors[np.isfinite(errors) & (errors > 0)]
    if positive.size:
        ax_err.set_xlim(10.0 ** np.floor(np.log10(positive.min())), 3.0 * positive.max())
    ax_err.tick_params(axis="x", which="minor", labelbottom=False)
    lost = (table["truth_lost_at_s"].to_numpy(float) if "truth_lost_at_s" in table
            else np.full(len(labels), np.nan))
    for row, when in zip(rows, lost, strict=True):
        if np.isfinite(when):
            ax_err.annotate(f"truth model: lost after {when:.0f} s", (0.02, row + 0.19),
                            xycoords=("axes fraction", "data"), va="center", fontsize=7,
                            color="C1")
            ax_sat.annotate("lost", (0.02, row), xycoords=("axes fraction", "data"),
                            va="center", fontsize=7, color="C1")
    ax_err.set_yticks(rows, labels, fontsize=8)
    ax_err.set_ylim(len(labels) - 0.5, -0.5)
    ax_err.set_xlabel("3-D RMS position error (ft, inertial)")
    ax_err.legend(loc="upper right", fontsize=7)
    ax_sat.barh(rows, table["truth_saturated_fraction"].to_numpy(float),
                color=[f"C{k}" for k in range(len(labels))])
    ax_sat.set_yticks(rows, [""] * len(labels))
    ax_sat.set_ylim(len(labels) - 0.5, -0.5)
    ax_sat.set_xlim(0.0, 1.0)
    ax_sat.set_xlabel("fraction of samples on a limit\n(truth model)")
    for ax in (ax_peak, ax_err, ax_sat):
        ax.grid(True, axis="y" if ax is ax_peak else "x", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------
# Output feedback: the Kalman filter's error and the cyclic authority in turbulence.
# ---------------------------------------------------------------------------------

__all__ += ["estimation_errors", "estimation_error_bars", "authority_search"]


#: The states :func:`estimation_errors` draws by default, and the angles among them (drawn in deg).
_ESTIMATED = ("N", "E", "D", "u", "v", "w", "phi", "theta", "psi")
_ANGLES = ("phi", "theta", "psi", "a", "b", "c", "d")
_RATES = ("p", "q", "r", "r_fb")


def _state_unit(name: str) -> tuple[float, str]:
    """The factor to the unit a person reads, and the unit, of a state of the 17."""
    if name in _ANGLES:
        return float(np.rad2deg(1.0)), "deg"
    if name in _RATES:
        return float(np.rad2deg(1.0)), "deg/s"
    return 1.0, "ft" if name in ("N", "E", "D") else "ft/s"


def estimation_errors(t, states, estimates, posterior=None, *, names=_ESTIMATED,
                      title: str | None = None) -> Figure:
    """The Kalman filter's error against time, one panel per state, with its predicted band.

    Parameters
    ----------
    t : (N + 1,) array_like
        s.
    states : (N + 1, 17) array_like
        The truth (:attr:`r50lib.flight.Flight.states`).
    estimates : (N + 1, 17 or 20) array_like
        The estimate (:func:`r50lib.estimation.run`); heading errors are wrapped.
    posterior : (period, 20, 20) or (N + 1, 20, 20) array_like, optional
        The filter's posterior covariance per phase of its sampling pattern (sample ``k``
        at phase ``k mod period``) or per sample: the band is +/- one predicted standard
        deviation.
    names : sequence of str
        States of :data:`r50lib.nonlinear.NL_STATE_NAMES` to draw (angles in degrees).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, float)
    states = np.asarray(states, float)
    est = np.asarray(estimates, float)[:, :states.shape[1]]
    error = est - states
    psi = NL_STATE_NAMES.index("psi")
    error[:, psi] = wrap_angle(error[:, psi])
    sd = None
    if posterior is not None:
        P = np.asarray(posterior, float)
        var = np.diagonal(P, axis1=-2, axis2=-1)[:, :states.shape[1]]
        sd = np.sqrt(var[np.arange(t.size) % var.shape[0]] if var.shape[0] != t.size else var)
    cols = 3
    rows = int(np.ceil(len(names) / cols))
    fig = Figure(figsize=(11, 2.3 * rows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True)).ravel()
    for ax, name in zip(axes, names, strict=False):
        i = NL_STATE_NAMES.index(name)
        scale, unit = _state_unit(name)
        if sd is not None:
            ax.fill_between(t, -scale * sd[:, i], scale * sd[:, i], color="C1", alpha=0.3, lw=0,
                            label="filter's 1-sigma")
        ax.plot(t, scale * error[:, i], color="C0", lw=0.7, label="estimate - truth")
        ax.set_title(f"{name} ({unit})", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    for ax in axes[-cols:]:
        ax.set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def estimation_error_bars(tables, *, names=_ESTIMATED, title: str | None = None) -> Figure:
    """RMS estimation errors per state of several filters (or sensor grades), log scale.

    Parameters
    ----------
    tables : mapping of label -> pandas.DataFrame
        :func:`r50lib.estimation.error_table` of each; its ``predicted`` column, when
        present, is drawn as a marker beside the bar.
    names : sequence of str
        The states (angles in degrees).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One panel per unit (ft, ft/s, deg), a bar per state and table.
    """
    as_instance(tables, "tables", Mapping, "a mapping of label to error tables")
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(_state_unit(name)[1], []).append(name)
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(groups)))
    width = 0.8 / max(len(tables), 1)
    for ax, (unit, members) in zip(axes, groups.items(), strict=True):
        x = np.arange(len(members))
        for k, (label, table) in enumerate(tables.items()):
            scale = np.array([_state_unit(n)[0] for n in members])
            rms = scale * table.loc[members, "rms"].to_numpy(float)
            at = x + (k - (len(tables) - 1) / 2) * width
            ax.bar(at, rms, width, color=f"C{k}", label=label)
            if "predicted" in table.columns:
                ax.plot(at, scale * table.loc[members, "predicted"].to_numpy(float), "k_", ms=10,
                        label="filter's prediction" if k == 0 else None)
        ax.set_xticks(x, members)
        ax.set_yscale("log")
        ax.set_ylabel(f"RMS error ({unit})")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def authority_search(result, *, title: str | None = None) -> Figure:
    """The search of :func:`r50lib.authority.cyclic_authority`: the fraction of flights that
    track and their 95th-percentile largest error against the cyclic limit tried.

    Parameters
    ----------
    result : r50lib.authority.Authority
        Its ``trials``, ``required``, ``samples`` and ``limit``.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Left: the fraction tracking at each limit tried (in order of the limit), the
        required fraction and the paper's 5 deg; the limit found marked. Right: the 95th
        percentile of the largest 3-D error (log; an infinite one, more than 5 % of the
        flights diverged, drawn at the top edge).
    """
    paper = float(np.rad2deg(to_bounds()[1][0]))        # eq. (45)
    trials = result.trials.sort_values("cyclic_deg")
    limit = trials["cyclic_deg"].to_numpy(float)
    fig = Figure(figsize=(11, 4.0), layout="constrained")
    share_ax, err_ax = fig.subplots(1, 2)
    share_ax.plot(limit, 100 * trials["tracks"].to_numpy(float), "-o", color="C0", ms=5)
    share_ax.axhline(100 * result.required, color="k", ls="--", lw=1.0,
                     label=f"required {100 * result.required:.0f} %")
    q95 = trials["q95_max_error"].to_numpy(float)
    finite = np.isfinite(q95)
    top = 10 * np.nanmax(q95[finite]) if finite.any() else 1.0
    err_ax.semilogy(limit, np.where(finite, q95, top), "-o", color="C1", ms=5)
    for ax in (share_ax, err_ax):
        ax.axvline(paper, color="C3", ls=":", lw=1.2, label=f"the paper's {paper:g} deg")
        if np.isfinite(result.limit):
            ax.axvline(result.limit, color="C2", lw=1.2, label=f"found: {result.limit:.3g} deg")
        ax.set_xlabel("symmetric cyclic limit (deg)")
        ax.grid(True, which="both", alpha=0.3)
    share_ax.set_ylim(-2, 102)
    share_ax.set_ylabel(f"flights that track (%, of {result.samples})")
    share_ax.legend(loc="lower right", fontsize=8)
    err_ax.set_ylabel("95th percentile of the largest error (ft)")
    err_ax.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
