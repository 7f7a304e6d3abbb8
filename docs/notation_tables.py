"""The generated parts of the notation page: state, input and parameter tables, frames diagram.

``write(folder)`` is called by ``conf.py`` before Sphinx reads the sources. The names, their
order, the input limits and the parameters come from the package (``r50lib.model``,
``r50lib.tracking``, ``r50lib.nonlinear``, ``r50lib.limits``, ``data/r50_parameters.csv``);
this file only adds the words. A state or input that the package adds, drops or renames
without a line here stops the build with a message saying which.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

# symbol (LaTeX), unit, meaning and sign
STATES = {
    "e_x": (r"e_x", r"ft, scaled by $\eta$", "tracking error along the body-integrated x (eq. 38)",
            r"$e = \eta\,(r - \text{position})$: positive while the reference is ahead"),
    "e_y": (r"e_y", r"ft, scaled by $\eta$", "tracking error along the body-integrated y (eq. 38)",
            "as $e_x$"),
    "e_z": (r"e_z", r"ft, scaled by $\eta$", "tracking error along the body-integrated z (eq. 38)",
            "as $e_x$; z is down"),
    "u": (r"u", "ft/s", "forward velocity, body x axis", "positive forward"),
    "v": (r"v", "ft/s", "lateral velocity, body y axis", "positive to the right"),
    "p": (r"p", "rad/s", "roll rate", "positive right wing down"),
    "q": (r"q", "rad/s", "pitch rate", "positive nose up"),
    "phi": (r"\phi", "rad", "roll angle", "positive right wing down"),
    "theta": (r"\theta", "rad", "pitch angle", "positive nose up"),
    "a": (r"a", "rad", "longitudinal flapping of the main rotor",
          "positive tilted back ($X_a = -g$ slows the helicopter)"),
    "b": (r"b", "rad", "lateral flapping of the main rotor",
          "positive tilted right ($Y_b = g$ pushes right)"),
    "w": (r"w", "ft/s", "vertical velocity, body z axis", "positive down"),
    "r": (r"r", "rad/s", "yaw rate", "positive nose right"),
    "r_fb": (r"r_{fb}", "rad/s", "yaw-rate feedback of the yaw damper (eq. 7)",
             r"$\dot r_{fb} = K_r r + K_{rfb} r_{fb}$ with $K_{rfb} < 0$ (erratum 5)"),
    "c": (r"c", "rad", "longitudinal flapping of the stabilizer bar (driven by $C_{lon}$)",
          "as $a$"),
    "d": (r"d", "rad", "lateral flapping of the stabilizer bar (driven by $D_{lat}$)", "as $b$"),
    "psi": (r"\psi", "rad", r"heading, added to the paper's 13 states ($\dot\psi = r$)",
            "positive clockwise from north, seen from above"),
    "N": (r"N", "ft", "inertial north position (truth model)", "positive north"),
    "E": (r"E", "ft", "inertial east position (truth model)", "positive east"),
    "D": (r"D", "ft", "inertial down position (truth model); altitude $A = -D$",
          "positive down"),
}

INPUTS = {
    "delta_lat": (r"\delta_{lat}", "lateral cyclic", "eq. (45)"),
    "delta_lon": (r"\delta_{lon}", "longitudinal cyclic", "eq. (46)"),
    "delta_ped": (r"\delta_{ped}", "pedal (tail-rotor collective)", "eq. (47)"),
    "delta_col": (r"\delta_{col}", "main-rotor collective", "eq. (48)"),
}


def _check(kind: str, names, described) -> None:
    missing = [n for n in names if n not in described]
    if missing:
        raise RuntimeError(f"docs/notation_tables.py describes no {kind} named {missing}: "
                           "add a line for each to its table")


def _table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _state_rows(names):
    for k, name in enumerate(names, start=1):
        symbol, unit, meaning, sign = STATES[name]
        yield k, f"`{name}`", f"${symbol}$", unit, meaning, sign


def tables() -> str:
    """The markdown of the tables (states, inputs, parameters)."""
    from r50lib import limits, model, nonlinear, tracking

    for names in (tracking.AUG_STATE_NAMES, nonlinear.NL_STATE_NAMES):
        _check("state", names, STATES)
    _check("input", model.INPUT_NAMES, INPUTS)
    head = ["#", "name", "symbol", "unit", "meaning", "sign"]
    out = io.StringIO()
    out.write("(notation-design-states)=\n### The 17 states of the tracking design\n\n"
              "`r50lib.tracking.AUG_STATE_NAMES`: the three error states of eq. (38) and the 14\n"
              "states of the linear model (`r50lib.model.STATE_NAMES`: the paper's 13 in its\n"
              "order, then the heading). These are the states that $Q = q I_{17}$ weighs.\n\n")
    out.write(_table(head, _state_rows(tracking.AUG_STATE_NAMES)))
    out.write("\n(notation-truth-states)=\n### The 17 states of the truth model\n\n"
              "`r50lib.nonlinear.NL_STATE_NAMES`: the same 14 states of the linear model, then the\n"
              "inertial position (north, east, down) instead of the error states.\n\n")
    out.write(_table(head, _state_rows(nonlinear.NL_STATE_NAMES)))
    out.write("\n(notation-inputs)=\n### The 4 inputs\n\n"
              "`r50lib.model.INPUT_NAMES`, in rad inside the package; the limits of eqs. (45)-(48)\n"
              "are given in degrees (`r50lib.limits.PAPER_LIMITS_DEG`) and are symmetric about\n"
              "the trim.\n\n")
    rows = []
    for k, name in enumerate(model.INPUT_NAMES, start=1):
        symbol, meaning, eq = INPUTS[name]
        rows.append((k, f"`{name}`", f"${symbol}$", "rad", meaning,
                     f"$\\pm{limits.PAPER_LIMITS_DEG[name]:g}°$, {eq}"))
    out.write(_table(["#", "name", "symbol", "unit", "input", "limit"], rows))
    out.write("\n(notation-parameters)=\n### The model parameters\n\n"
              "`data/r50_parameters.csv` as the package reads it (`r50lib.model.parameters`):\n"
              "each value with its unit and its basis. *paper Table 3* values are printed in the\n"
              "paper; *recalled* values are the stability derivatives of the CMU identification\n"
              "as recalled, not checked against the original; *theory* and *derived* follow\n"
              "from physics or from another entry.\n\n")
    path = Path(model.PARAMETER_FILE)
    with path.open(newline="", encoding="utf-8") as f:
        rows = [(f"`{r['name']}`", r["hover"], r["cruise"], r["unit"], r["basis"])
                for r in csv.DictReader(f)]
    out.write(_table(["name", "hover", "cruise", "unit", "basis"], rows))
    return out.getvalue()


def frames_figure(path: Path) -> None:
    """Draw the frames diagram: one toy flight seen in the three frames (SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    # A toy flight: 10 ft/s forward, the heading turning right at 3 deg/s, level.
    t = np.linspace(0.0, 30.0, 301)
    u, psi = 10.0, np.radians(3.0) * t
    body_x, body_y = u * t, 0.0 * t                   # integral of (u, v): the body-integrated path
    local_n = np.cos(psi) * body_x - np.sin(psi) * body_y   # eq. (58): the rotation of the
    local_e = np.sin(psi) * body_x + np.cos(psi) * body_y   # current attitude applied to it
    dt = t[1] - t[0]                                 # the inertial path: the local velocity integrated
    inert_n = np.concatenate([[0.0], np.cumsum(u * np.cos(psi[:-1]) * dt)])
    inert_e = np.concatenate([[0.0], np.cumsum(u * np.sin(psi[:-1]) * dt)])

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    ax.plot(body_y, body_x, color="tab:blue", lw=2, label="body-integrated: x = ∫u dt, y = ∫v dt")
    ax.plot(local_e, local_n, color="tab:orange", lw=2, ls="--",
            label="eq. (58) local: today's attitude applied to (x, y)")
    ax.plot(inert_e, inert_n, color="tab:green", lw=2, label="inertial: ∫ (body-to-local) [u, v] dt")
    k = 200
    for n0, e0, ang, col in ((inert_n[k], inert_e[k], psi[k], "k"),):
        L = 40.0
        ax.annotate("", xy=(e0 + L * np.sin(ang), n0 + L * np.cos(ang)), xytext=(e0, n0),
                    arrowprops=dict(arrowstyle="->", color=col, lw=1.5))
        ax.annotate("", xy=(e0 + L * np.cos(ang), n0 - L * np.sin(ang)), xytext=(e0, n0),
                    arrowprops=dict(arrowstyle="->", color=col, lw=1.5))
        ax.text(e0 + 1.15 * L * np.sin(ang), n0 + 1.15 * L * np.cos(ang), "body x", fontsize=9)
        ax.text(e0 + 1.1 * L * np.cos(ang), n0 - 1.25 * L * np.sin(ang), "body y", fontsize=9)
        ax.text(e0 - 95, n0 + 12, f"heading ψ = {np.degrees(ang):.0f}°", fontsize=9)
    ax.set_xlabel("east, ft (inertial E)")
    ax.set_ylabel("north, ft (inertial N)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.95)
    ax.set_title("One flight, three frames (u = 10 ft/s, heading turning at 3°/s)", fontsize=10)
    fig.tight_layout()
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    plt.close(fig)
    text = buf.getvalue()
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def write(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    md = folder / "notation_tables.md"
    text = tables()
    if not md.exists() or md.read_text(encoding="utf-8") != text:
        md.write_text(text, encoding="utf-8")
    frames_figure(folder / "frames.svg")
