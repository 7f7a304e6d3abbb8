"""The Yamaha R-50 linear model: paper eqs. (1)-(14) and the appendix matrix.

The state vector is the paper's 13 states in its order plus the heading ``psi``
(``psi_dot = r``), which the coordinate transformation of eq. (57) needs and which
makes the augmented tracking state 3 + 14 = 17, matching ``Q = q I_17``:

    x = [u, v, p, q, phi, theta, a, b, w, r, r_fb, c, d, psi]
    u = [delta_lat, delta_lon, delta_ped, delta_col]

Units are ft, s and rad. The matrices follow the appendix as printed, with these
interpretations (NOTES section 3; every one is also listed in ``ERRATA``):

* erratum 5 -- the r_fb row carries ``+K_rfb`` with ``K_rfb < 0``:
  ``r_fb_dot = K_r r + K_rfb r_fb`` (eq. 7 prints ``-K_rfb``).
* erratum 6 -- rows 7, 8, 12, 13 of the appendix are ``tau_f a_dot``,
  ``tau_f b_dot``, ``tau_s c_dot``, ``tau_s d_dot``: those rows of A and B are
  divided by the time constant (eqs. 8, 9, 12, 13).
* erratum 7 -- the appendix leaves out the trim-velocity terms of eqs. (1), (2)
  and (5) (``u0 r``, ``u0 q``, ...); we follow the appendix, also for cruise.
* eq. (2) prints ``-g phi``; the appendix (and the physics of a right roll producing
  a rightward acceleration) has ``+g phi``. We follow the appendix.
* ``tau_p`` and ``h_cg`` of Table 3 appear nowhere in the model (erratum 9).
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ._paths import DATA_DIR
from ._validation import as_choice, as_system, is_state_space, read_csv

if TYPE_CHECKING:
    import control

__all__ = [
    "STATE_INDEX",
    "VELOCITY_INDEX",
    "NINPUTS",
    "STATE_NAMES",
    "INPUT_NAMES",
    "CONDITIONS",
    "ERRATA",
    "PARAMETER_FILE",
    "TIME_CONSTANT_RANGE",
    "PHYSICAL_SIGNS",
    "parameters",
    "matrices",
    "assemble",
    "r50",
    "modes",
    "pbh_test",
    "uncontrollable_modes",
    "is_stabilizable",
]

#: The 13 states of eq. (14) in the paper's order, plus psi.
STATE_NAMES = ("u", "v", "p", "q", "phi", "theta", "a", "b", "w", "r", "r_fb", "c", "d", "psi")
#: The row of each state of :data:`STATE_NAMES` (``STATE_INDEX["psi"] == 13``).
STATE_INDEX = MappingProxyType({name: i for i, name in enumerate(STATE_NAMES)})
#: The rows of the body velocities u, v, w, the ones eqs. (38)-(39) integrate.
VELOCITY_INDEX = (STATE_INDEX["u"], STATE_INDEX["v"], STATE_INDEX["w"])
#: The inputs of eq. (14), in rad.
INPUT_NAMES = ("delta_lat", "delta_lon", "delta_ped", "delta_col")
#: The number of inputs, 4.
NINPUTS = len(INPUT_NAMES)
#: Flight conditions of Table 3.
CONDITIONS = ("hover", "cruise")
#: The parameter file shipped with the repository.
PARAMETER_FILE = DATA_DIR / "r50_parameters.csv"

#: Interpretations applied to the printed model (see the module docstring).
ERRATA = {
    "5": "r_fb row uses +K_rfb with K_rfb < 0 (eq. 7 prints -K_rfb)",
    "6": "rotor and stabilizer-bar rows divided by tau_f, tau_s (appendix rows 7, 8, 12, 13)",
    "7": "trim-velocity terms of eqs. 1, 2, 5 left out, as in the appendix",
    "eq2": "v row has +g phi as in the appendix (eq. 2 prints -g phi)",
    "9": "tau_p and h_cg are not used by the model",
}

_COLUMNS = ("name", "hover", "cruise", "unit", "basis", "note")
#: Every parameter the appendix matrix needs.
_REQUIRED = (
    "g", "X_u", "X_a", "Y_v", "Y_b", "L_u", "L_v", "L_b", "L_w", "M_u", "M_v", "M_a", "M_w",
    "A_b", "A_c", "B_a", "B_d", "Z_a", "Z_b", "Z_w", "Z_r", "N_v", "N_p", "N_w", "N_r", "N_rfb",
    "K_r", "K_rfb", "B_lat", "B_lon", "A_lat", "A_lon", "Z_col", "M_col", "N_col", "N_ped",
    "D_lat", "C_lon", "Y_ped", "tau_f", "tau_s",
)
#: Parameters of Table 3 that the model does not use (erratum 9), allowed in the file.
_UNUSED = ("tau_p", "h_cg")
#: Accepted range of the time constants in s. Eqs. (8)-(13) divide rows of A and B by
#: them: zero is undefined, a negative one makes the rotor or stabilizer bar unstable,
#: and the R-50's are 0.03-0.35 s (Table 3). Below 1 ms a mode is too fast for any
#: sampled controller here (dt >= 1 ms); above 10 s a rotor would not follow the
#: swashplate within a flight.
TIME_CONSTANT_RANGE = (1e-3, 10.0)
_TIME_CONSTANTS = ("tau_f", "tau_s", "tau_p")
#: Parameters whose sign physics fixes (+1: > 0, -1: < 0), and why. The flapping angles
#: a, b tilt the thrust (of magnitude g in trim) back and to the right; more collective
#: is more thrust, up (z down); eq. (7)'s yaw-rate feedback filter has its pole at
#: K_rfb (erratum 5).
PHYSICAL_SIGNS = {
    "g": (1, "gravity"),
    "X_a": (-1, "a rotor tilted back pulls back: X_a = -g"),
    "Y_b": (1, "a rotor tilted right pulls right: Y_b = g"),
    "Z_col": (-1, "collective lifts, z is down"),
    "K_rfb": (-1, "the yaw-rate feedback filter of eq. 7 is stable, erratum 5"),
}


def _read_table(path) -> pd.DataFrame:
    path = PARAMETER_FILE if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not an existing parameter file (CSV with columns "
                         f"{', '.join(_COLUMNS)})")
    table = read_csv(path, f"a parameter file (CSV with columns {', '.join(_COLUMNS)})",
                     dtype=str, keep_default_na=False)
    missing = [c for c in _COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"path {str(path)!r} lacks the column(s) {missing}; "
                         f"required columns are {list(_COLUMNS)}")
    absent = [n for n in _REQUIRED if n not in set(table["name"])]
    if absent:
        raise ValueError(f"path {str(path)!r} lacks the parameter(s) {absent}")
    unknown = [n for n in table["name"] if n not in _REQUIRED + _UNUSED]
    if unknown:
        raise ValueError(f"path {str(path)!r} has unknown parameter(s) {unknown} (misspelled?); "
                         f"the parameters are {list(_REQUIRED + _UNUSED)}")
    dup = table["name"][table["name"].duplicated()].tolist()
    if dup:
        raise ValueError(f"path {str(path)!r} defines parameter(s) {dup} more than once")
    for col in CONDITIONS:
        values = pd.to_numeric(table[col], errors="coerce")
        bad = table["name"][~np.isfinite(values.to_numpy(dtype=float))].tolist()
        if bad:
            raise ValueError(f"path {str(path)!r}: column {col!r} has non-numeric values "
                             f"for {bad}")
        table[col] = values
    table = table.set_index("name")
    low, high = TIME_CONSTANT_RANGE
    for col in CONDITIONS:
        for name in (n for n in _TIME_CONSTANTS if n in table.index):
            tau = table.loc[name, col]
            if not low <= tau <= high:
                raise ValueError(f"path {str(path)!r}: column {col!r} has {name} = {tau:g} s; "
                                 f"time constants must be in [{low:g}, {high:g}] s")
        for name, (sign, why) in PHYSICAL_SIGNS.items():
            value = table.loc[name, col]
            if not sign * value > 0:
                raise ValueError(f"path {str(path)!r}: column {col!r} has {name} = {value:g}; "
                                 f"{name} must be {'>' if sign > 0 else '<'} 0 ({why})")
        n_ped, n_rfb = table.loc["N_ped", col], table.loc["N_rfb", col]
        if abs(n_rfb + n_ped) > 1e-12 * max(1.0, abs(n_ped)):
            raise ValueError(f"path {str(path)!r}: column {col!r} has N_rfb = {n_rfb:g} but "
                             f"eq. (6) requires N_rfb = -N_ped = {-n_ped:g}")
    return table


def parameters(condition: str = "cruise", path=None) -> pd.DataFrame:
    """Model parameters of one flight condition, with the source of every number.

    Parameters
    ----------
    condition : {"cruise", "hover"}
        Column of Table 3. The paper simulates cruise only (Section 4).
    path : path-like, optional
        A CSV of the same shape as ``data/r50_parameters.csv`` (columns ``name, hover,
        cruise, unit, basis, note``), e.g. with the verified values of Mettler et al.

    Returns
    -------
    pandas.DataFrame
        Index: parameter name; columns ``value``, ``unit``, ``basis``, ``note``.
        ``basis`` is one of "paper Table 3", "recalled", "theory", "derived",
        "assumption". For cruise, a "recalled" hover stability derivative is an
        assumption (the paper gives no cruise stability derivatives), and is reported
        with basis "assumption".

    Raises
    ------
    ValueError
        For a file that is missing, empty or not a CSV table, lacks a column or a
        parameter, has an unknown or repeated one, a non-numeric value, a time constant
        outside :data:`TIME_CONSTANT_RANGE`, a sign other than :data:`PHYSICAL_SIGNS`
        says, or ``N_rfb != -N_ped`` (eq. 6).
    """
    as_choice(condition, "condition", CONDITIONS)
    table = _read_table(path)
    out = pd.DataFrame({
        "value": table[condition].astype(float),
        "unit": table["unit"],
        "basis": table["basis"],
        "note": table["note"],
    })
    if condition == "cruise":
        out.loc[out["basis"] == "recalled", "basis"] = "assumption"
    out.index.name = "name"
    return out


def matrices(condition: str = "cruise", path=None) -> tuple[np.ndarray, np.ndarray]:
    """The appendix matrices A (14x14) and B (14x4) of eq. (14), plus the psi row.

    See the module docstring for the errata applied. Parameters as in
    :func:`parameters`; the assembly is :func:`assemble`.
    """
    return assemble(parameters(condition, path)["value"].to_dict())


def assemble(values) -> tuple[np.ndarray, np.ndarray]:
    """A and B of eq. (14) from a mapping of parameter values, scalars or arrays.

    This is the assembly behind :func:`matrices` (errata 5 and 6 and the sign of
    ``g phi`` applied as described in the module docstring), written for parameter
    values that may carry a batch axis: a value of shape ``(S,)`` (e.g. one draw per
    Monte-Carlo sample) gives matrices of shape ``(S, 14, 14)`` and ``(S, 14, 4)``.

    Parameters
    ----------
    values : mapping of str to float or array_like
        Every name the appendix matrix needs (those of ``data/r50_parameters.csv`` except
        ``tau_p`` and ``h_cg``), in the units of that file. Array values must broadcast
        against each other; extra names are ignored.

    Returns
    -------
    A : (..., 14, 14) numpy.ndarray
    B : (..., 14, 4) numpy.ndarray
        The leading shape is the broadcast shape of the values (empty for scalars).

    Examples
    --------
    >>> P = parameters("hover")["value"].to_dict()
    >>> P["X_u"] = np.array([-0.05, -0.06])
    >>> A, B = assemble(P)
    >>> A.shape, B.shape, float(A[1, 0, 0])
    ((2, 14, 14), (2, 14, 4), -0.06)
    """
    absent = [n for n in _REQUIRED if n not in values]
    if absent:
        raise ValueError(f"values lacks the parameter(s) {absent}")
    P = {n: np.asarray(values[n], dtype=float) for n in _REQUIRED}
    try:
        batch = np.broadcast_shapes(*(v.shape for v in P.values()))
    except ValueError:
        shapes = {n: v.shape for n, v in P.items() if v.shape}
        raise ValueError(f"values must have broadcastable shapes, got {shapes}") from None
    i = {name: k for k, name in enumerate(STATE_NAMES)}
    j = {name: k for k, name in enumerate(INPUT_NAMES)}
    A = np.zeros(batch + (len(STATE_NAMES), len(STATE_NAMES)))
    B = np.zeros(batch + (len(STATE_NAMES), len(INPUT_NAMES)))
    g, tau_f, tau_s = P["g"], P["tau_f"], P["tau_s"]

    def row(state, divisor=1.0, **entries):
        for col, val in entries.items():
            if col in j:
                B[..., i[state], j[col]] = val / divisor
            else:
                A[..., i[state], i[col]] = val / divisor

    # Fuselage, eqs. (1)-(4) (appendix rows 1-4).
    row("u", u=P["X_u"], theta=-g, a=P["X_a"])
    row("v", v=P["Y_v"], phi=g, b=P["Y_b"], delta_ped=P["Y_ped"])
    row("p", u=P["L_u"], v=P["L_v"], b=P["L_b"], w=P["L_w"])
    row("q", u=P["M_u"], v=P["M_v"], a=P["M_a"], w=P["M_w"], delta_col=P["M_col"])
    row("phi", p=1.0)
    row("theta", q=1.0)
    # Rotor flapping, eqs. (8)-(11): appendix rows 7-8 are tau_f a_dot, tau_f b_dot.
    row("a", tau_f, q=-tau_f, a=-1.0, b=P["A_b"], c=P["A_c"],
        delta_lat=P["A_lat"], delta_lon=P["A_lon"])
    row("b", tau_f, p=-tau_f, a=P["B_a"], b=-1.0, d=P["B_d"],
        delta_lat=P["B_lat"], delta_lon=P["B_lon"])
    # Heave, eq. (5).
    row("w", a=P["Z_a"], b=P["Z_b"], w=P["Z_w"], r=P["Z_r"], delta_col=P["Z_col"])
    # Yaw with rate feedback, eqs. (6)-(7) (erratum 5).
    row("r", v=P["N_v"], p=P["N_p"], w=P["N_w"], r=P["N_r"], r_fb=P["N_rfb"],
        delta_ped=P["N_ped"], delta_col=P["N_col"])
    row("r_fb", r=P["K_r"], r_fb=P["K_rfb"])
    # Stabilizer bar, eqs. (12)-(13): appendix rows 12-13 are tau_s c_dot, tau_s d_dot.
    row("c", tau_s, q=-tau_s, c=-1.0, delta_lon=P["C_lon"])
    row("d", tau_s, p=-tau_s, d=-1.0, delta_lat=P["D_lat"])
    # Heading, needed by eq. (57).
    row("psi", r=1.0)
    return A, B


def r50(condition: str = "cruise", path=None) -> control.StateSpace:
    """The R-50 linear model of eq. (14) as a named ``control.StateSpace``.

    Parameters
    ----------
    condition : {"cruise", "hover"}
        Flight condition (Table 3 column).
    path : path-like, optional
        Alternative parameter file, see :func:`parameters`.

    Returns
    -------
    control.StateSpace
        14 states named as :data:`STATE_NAMES`, 4 inputs named as
        :data:`INPUT_NAMES`, outputs equal to the states (C = I, D = 0).

    Examples
    --------
    >>> sys = r50("hover")
    >>> sys.nstates, sys.ninputs
    (14, 4)
    """
    import control  # at first use: python-control takes seconds to import
    A, B = matrices(condition, path)
    n = len(STATE_NAMES)
    return control.ss(A, B, np.eye(n), np.zeros((n, len(INPUT_NAMES))),
                      states=list(STATE_NAMES), inputs=list(INPUT_NAMES),
                      outputs=list(STATE_NAMES), name=f"R-50 {condition}")


def _system_matrices(sys, name="sys") -> tuple[np.ndarray, np.ndarray, list[str]]:
    if not is_state_space(sys):
        raise ValueError(f"{name} must be a control.StateSpace, got {type(sys).__name__}")
    states = [sys.state_labels[k] for k in range(sys.nstates)]
    return np.asarray(sys.A, float), np.asarray(sys.B, float), states


def modes(sys) -> pd.DataFrame:
    """Eigenvalues of ``sys.A`` with frequency, damping, time constant and dominant states.

    Parameters
    ----------
    sys : control.StateSpace

    Returns
    -------
    pandas.DataFrame
        One row per eigenvalue (complex pairs listed once, with the positive imaginary
        part), sorted from the slowest to the fastest: ``real``, ``imag``, ``wn``
        (rad/s), ``zeta``, ``tau`` (s, ``-1/real``; ``inf`` for a pure integrator, negative
        when unstable), ``stable`` (Re < 0; the heading integrator is marginal, not stable) and
        ``dominant``: up to three states with the largest eigenvector entries (at least
        10 % of the largest). Entries are in the model's units (ft/s, rad, rad/s), so
        dominance is a reading aid, not a unit-free measure.
    """
    A, _, states = _system_matrices(sys)
    lam, vec = np.linalg.eig(A)
    rows = []
    for k in range(len(lam)):
        ev = lam[k]
        if ev.imag < -1e-12:
            continue
        wn = abs(ev)
        zeta = -ev.real / wn if wn > 1e-12 else np.nan
        tau = -1.0 / ev.real if abs(ev.real) > 1e-12 else np.inf
        mag = np.abs(vec[:, k])
        mag = mag / mag.max()
        order = np.argsort(-mag)
        dominant = ", ".join(states[m] for m in order[:3] if mag[m] >= 0.1)
        rows.append({"real": ev.real, "imag": abs(ev.imag), "wn": wn, "zeta": zeta,
                     "tau": tau, "stable": bool(ev.real < 0), "dominant": dominant})
    out = pd.DataFrame(rows).sort_values(["wn", "real"], kind="stable").reset_index(drop=True)
    out.index.name = "mode"
    return out


def pbh_test(A, B, *, margin: float = 0.0, tol: float = 1e-9) -> pd.DataFrame:
    """The Popov-Belevitch-Hautus test at every eigenvalue of A with ``Re >= -margin``.

    The plain controllability-matrix rank is unreliable for this badly scaled
    system (entries from 0.01 to 10^3, powers up to 13). The PBH test checks
    ``rank [A - lambda I, B] = n`` for each unstable or marginal eigenvalue only, with
    the singular values of the pencil compared with ``tol`` times its norm (at least 1).

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    margin : float
        Also test the stable eigenvalues with ``Re >= -margin`` (1/s).
    tol : float
        Relative tolerance of the rank decision.

    Returns
    -------
    pandas.DataFrame
        One row per tested eigenvalue, in the order of :func:`numpy.linalg.eigvals`:
        ``eigenvalue`` (1/s; complex when A has complex eigenvalues), ``distance``
        (the smallest singular value of ``[A - lambda I, B]``: how far the pencil is
        from losing rank), ``bound`` (the
        tolerance it is compared with, ``tol max(1, largest singular value)``),
        ``rank_deficit`` (``n`` minus the rank of the pencil: singular values at or
        below ``bound``) and ``controllable`` (``distance > bound``).

    Examples
    --------
    >>> table = pbh_test(np.diag([1.0, -2.0]), [[0.0], [1.0]])
    >>> table["eigenvalue"].tolist(), table["rank_deficit"].tolist(), table["controllable"].tolist()
    ([1.0], [1], [False])
    """
    A, B = as_system(A, B)
    n = A.shape[0]
    rows = []
    for ev in np.linalg.eigvals(A):
        if ev.real < -margin:
            continue
        s = np.linalg.svd(np.hstack([A - ev * np.eye(n), B]), compute_uv=False)
        bound = tol * max(1.0, s[0])
        rows.append({"eigenvalue": ev, "distance": s[-1], "bound": bound,
                     "rank_deficit": int(np.count_nonzero(s <= bound)),
                     "controllable": bool(s[-1] > bound)})
    return pd.DataFrame(rows, columns=["eigenvalue", "distance", "bound", "rank_deficit",
                                       "controllable"])


def uncontrollable_modes(A, B, *, margin: float = 0.0, tol: float = 1e-9) -> np.ndarray:
    """Eigenvalues with ``Re >= -margin`` that (A, B) cannot move (:func:`pbh_test`).

    Returns
    -------
    numpy.ndarray
        The eigenvalues that fail the test (empty when stabilizable).
    """
    table = pbh_test(A, B, margin=margin, tol=tol)
    return np.array(table.loc[~table["controllable"].astype(bool), "eigenvalue"].tolist())


def is_stabilizable(A, B, *, tol: float = 1e-9) -> bool:
    """True when every eigenvalue with Re >= 0 is controllable (PBH test)."""
    return uncontrollable_modes(A, B, tol=tol).size == 0
