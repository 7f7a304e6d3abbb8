"""One concept: the augmented LQR tracking design, paper eqs. (34)-(44).

The position error obeys (eqs. 37-39) ``e_dot = -eta [u, v, w]'`` for a constant
reference, since ``x_dot = u``, ``y_dot = v``, ``z_dot = w``. Augmenting the 14-state
R-50 model with it (eqs. 40-43) gives the 17-state system

    x_aug = [e_x, e_y, e_z, u, v, p, q, phi, theta, a, b, w, r, r_fb, c, d, psi]

    A_aug = [[0_3x3, -eta S], [0_14x3, A]],   B_aug = [[0_3x4], [B]],

where ``S`` (3x14) selects u, v and w, states 1, 2 and 9 of x. Eq. (42) as printed
puts ``-eta I_3`` on u, v, p (NOTES erratum 1); :func:`design` uses the selection the
text derives. The cost is eq. (44) without terminal weight (a single integral,
erratum 4); its infinite-horizon minimizer is ``u = -K x_aug`` with
``K = R^-1 B_aug' P`` (eq. 33) and ``P`` the ARE solution of eq. (32).

The weights of eq. (44) are the designer's choice; besides the paper's ``q I_17``,
``r I_4``, :func:`bryson` gives Bryson's rule ``Q_ii = 1 / x_i,max^2``,
``R_jj = 1 / u_j,max^2``. :func:`check_weights` says which weights :func:`design`
accepts (:data:`WEIGHT_RANGE`).

Beyond the paper, :func:`design` also gives a prescribed degree of stability ``alpha``
(Anderson and Moore, *Optimal Control: Linear Quadratic Methods*, 1990, Section 3.5):
the ARE of the shifted pair ``(A_aug + alpha I, B_aug)`` with the same ``Q`` and ``R``
gives the gain that minimizes ``1/2 int e^{2 alpha t} (x_aug' Q x_aug + u' R u) dt``,
and since ``A_aug + alpha I - B_aug K`` is stable, every pole of ``A_aug - B_aug K``
lies left of ``-alpha``. ``alpha = 0`` is the paper's design.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from . import riccati
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance, as_weight
from .digits import number
from .limits import to_radians
from .model import INPUT_NAMES, STATE_NAMES, VELOCITY_INDEX, uncontrollable_modes

if TYPE_CHECKING:
    import control

__all__ = [
    "AUG_STATE_NAMES",
    "ERROR_NAMES",
    "WEIGHT_RANGE",
    "ALPHA_RANGE",
    "MAX_RESIDUAL",
    "TrackingDesign",
    "check_weights",
    "check_alpha",
    "design",
    "augment",
    "position_augmented",
    "bryson",
    "acceptable_maxima",
]

#: The tracking error states of eq. (38).
ERROR_NAMES = ("e_x", "e_y", "e_z")
#: The 17 augmented states of eq. (41).
AUG_STATE_NAMES = ERROR_NAMES + STATE_NAMES
#: Range of eta and of the largest entry of Q (unless Q = 0) and of R that
#: :func:`design` accepts. Each weight alone, the others at the paper's values, solves
#: eq. (32) for the R-50 to a relative residual below 1e-6 across this range; far
#: outside it (1e300, 1e-300) the augmented matrices or the ARE's Hamiltonian overflow
#: or lose every digit, and the failure would surface as a misleading stabilizability
#: or detectability error.
WEIGHT_RANGE = (1e-8, 1e8)
#: Largest relative residual of eq. (32) (:func:`r50lib.riccati.residual`) of a design
#: that :func:`design` returns (the bound :func:`r50lib.riccati.care` checks);
#: combinations of weights at opposite ends of :data:`WEIGHT_RANGE` can exceed it, and
#: are refused naming the weights.
MAX_RESIDUAL = riccati.MAX_RESIDUAL
#: Range of the prescribed degree of stability ``alpha`` (1/s) that :func:`design`
#: accepts. 0 is the paper's design; the upper end is ALPHA_MAX_TEXT.
ALPHA_RANGE = (0.0, 10.0)


def _plant_matrices(plant) -> tuple[np.ndarray, np.ndarray]:
    import control  # at first use: python-control takes seconds to import
    as_instance(plant, "plant", control.StateSpace, "a control.StateSpace (see r50lib.model.r50)")
    if plant.nstates != len(STATE_NAMES) or plant.ninputs != len(INPUT_NAMES):
        raise ValueError(f"plant must have {len(STATE_NAMES)} states and {len(INPUT_NAMES)} "
                         f"inputs, got {plant.nstates} and {plant.ninputs}")
    return np.asarray(plant.A, float), np.asarray(plant.B, float)


def _selector() -> np.ndarray:
    S = np.zeros((3, len(STATE_NAMES)))
    S[range(3), VELOCITY_INDEX] = 1.0
    return S


def augment(plant, eta) -> tuple[np.ndarray, np.ndarray]:
    """The augmented matrices ``(A_aug, B_aug)`` of eqs. (40)-(43), erratum 1 applied.

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model of :func:`r50lib.model.r50`.
    eta : float
        Tracking weight of eq. (37), finite and > 0.
    """
    eta = as_finite_float(eta, "eta", positive=True)
    A, B = _plant_matrices(plant)
    n, m = A.shape[0], B.shape[1]
    A_aug = np.zeros((n + 3, n + 3))
    A_aug[range(3), [3 + k for k in VELOCITY_INDEX]] = -eta
    A_aug[3:, 3:] = A
    B_aug = np.vstack([np.zeros((3, m)), B])
    return A_aug, B_aug


def position_augmented(plant) -> tuple[np.ndarray, np.ndarray]:
    """The plant with its position: ``z = [x_pos, y_pos, z_pos, x]``, eqs. (38)-(39).

    ``d/dt [x_pos, y_pos, z_pos] = [u, v, w]``. This is what a simulation integrates
    when the reference moves; the design's error state is then
    ``e = eta (r - position)``, i.e. ``x_aug = M z + c`` with
    ``M = blockdiag(-eta I_3, I_14)`` and ``c = [eta r, 0]``.
    """
    A, B = _plant_matrices(plant)
    n, m = A.shape[0], B.shape[1]
    A_p = np.zeros((n + 3, n + 3))
    A_p[:3, 3:] = _selector()
    A_p[3:, 3:] = A
    return A_p, np.vstack([np.zeros((3, m)), B])


@dataclass(frozen=True)
class TrackingDesign:
    """An infinite-horizon LQR tracking design (eqs. 40-44 with eq. 32-33).

    Attributes
    ----------
    plant : control.StateSpace
        The 14-state model the design is for.
    eta : float
        Tracking weight of eq. (37).
    Q : (17, 17) numpy.ndarray
        State weight of eq. (44).
    R : (4, 4) numpy.ndarray
        Input weight of eq. (44).
    A, B : numpy.ndarray
        ``A_aug`` (17x17) and ``B_aug`` (17x4) of eqs. (42)-(43).
    K : (4, 17) numpy.ndarray
        The gain ``R^-1 B_aug' P``; the control is ``u = -K x_aug`` (eq. 33).
    P : (17, 17) numpy.ndarray
        The stabilizing ARE solution (the paper's K of eq. 32).
    closed_loop_poles : (17,) numpy.ndarray
        Eigenvalues of ``A - B K``, sorted by real part (slowest first).
    riccati_residual : float
        :func:`r50lib.riccati.residual` of ``P`` (for the shifted pair
        ``(A + alpha I, B)`` when ``alpha > 0``).
    alpha : float
        The prescribed degree of stability (1/s): every closed-loop pole has a real
        part below ``-alpha``; 0 for the paper's design.
    """

    plant: control.StateSpace
    eta: float
    Q: np.ndarray
    R: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    P: np.ndarray
    closed_loop_poles: np.ndarray
    riccati_residual: float
    alpha: float = 0.0

    def __repr__(self) -> str:
        """One line: the plant, the weights of eq. (44) and the slowest closed-loop pole.

        A weight ``q I`` shows as ``I`` or ``q I``, a diagonal one by the range of its
        diagonal, any other as ``full``; a prescribed degree of stability shows when it
        is not 0.

        Examples
        --------
        >>> from r50lib.model import r50
        >>> design(r50("cruise"), eta=0.01, Q=1, R=2)
        TrackingDesign(R-50 cruise, eta=0.01, Q=I, R=2 I; max Re(pole) = -0.009999)
        >>> design(r50("cruise"), eta=0.01, Q=1, R=2, alpha=0.5)
        TrackingDesign(R-50 cruise, eta=0.01, Q=I, R=2 I, alpha=0.5; max Re(pole) = -1)
        """
        shift = f", alpha={self.alpha:g}" if self.alpha else ""
        return (f"TrackingDesign({self.plant.name}, eta={self.eta:g}, Q={_weight_text(self.Q)}, "
                f"R={_weight_text(self.R)}{shift}; max Re(pole) = "
                f"{number(self.closed_loop_poles.real.max())})")

    def __reduce__(self):
        """Pickle the plant as its matrices and signal names: a ``control.StateSpace``
        keeps local functions, which pickle cannot send (to a worker process, say); it is
        rebuilt equal, names and all."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        plant = values.pop("plant")
        return _unpickle_design, ((np.asarray(plant.A), np.asarray(plant.B), np.asarray(plant.C),
                                   np.asarray(plant.D), plant.dt, plant.state_labels,
                                   plant.input_labels, plant.output_labels, plant.name), values)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the 17 augmented states."""
        return AUG_STATE_NAMES

    @property
    def system(self) -> control.StateSpace:
        """The open-loop augmented system of eqs. (40)-(43), with named signals."""
        import control  # at first use: python-control takes seconds to import
        n = self.A.shape[0]
        return control.ss(self.A, self.B, np.eye(n), np.zeros((n, self.B.shape[1])),
                          states=list(AUG_STATE_NAMES), inputs=list(INPUT_NAMES),
                          outputs=list(AUG_STATE_NAMES), name="R-50 tracking")

    @property
    def closed_loop(self) -> control.StateSpace:
        """The closed loop ``x_aug_dot = (A - B K) x_aug`` with outputs x_aug and u."""
        import control  # at first use: python-control takes seconds to import
        n = self.A.shape[0]
        C = np.vstack([np.eye(n), -self.K])
        return control.ss(self.A - self.B @ self.K, np.zeros((n, 1)), C,
                          np.zeros((C.shape[0], 1)), states=list(AUG_STATE_NAMES),
                          outputs=list(AUG_STATE_NAMES) + list(INPUT_NAMES),
                          name="R-50 tracking closed loop")

    @property
    def is_stable(self) -> bool:
        """True when every closed-loop pole has a negative real part."""
        return bool(np.all(self.closed_loop_poles.real < 0))


def _unpickle_design(plant: tuple, values: dict) -> TrackingDesign:
    """A :class:`TrackingDesign` from what its ``__reduce__`` keeps."""
    import control  # at first use: python-control takes seconds to import
    A, B, C, D, dt, states, inputs, outputs, name = plant
    return TrackingDesign(plant=control.ss(A, B, C, D, dt, states=states, inputs=inputs,
                                           outputs=outputs, name=name), **values)


def _weight_text(W: np.ndarray) -> str:
    """A weight matrix in a few characters: ``I``, ``q I``, ``diag a to b`` or ``full``."""
    diagonal = np.diag(W)
    if np.any(W != np.diag(diagonal)):
        return "full"
    if np.all(diagonal == diagonal[0]):
        return "I" if diagonal[0] == 1 else f"{diagonal[0]:g} I"
    return f"diag {number(diagonal.min())} to {number(diagonal.max())}"


def check_weights(eta, Q, R) -> tuple[float, np.ndarray, np.ndarray]:
    """The weights of eq. (44) as :func:`design` uses them, or ValueError naming the weight.

    Parameters
    ----------
    eta : float
        Tracking weight of eq. (37), in :data:`WEIGHT_RANGE`.
    Q : scalar, (17,) or (17, 17) array_like
        Symmetric positive semi-definite; its largest entry in :data:`WEIGHT_RANGE`
        (or Q = 0, which :func:`design` then refuses as not detectable).
    R : scalar, (4,) or (4, 4) array_like
        Symmetric positive definite; its largest entry in :data:`WEIGHT_RANGE`.

    Returns
    -------
    (eta, Q, R) : float, (17, 17) and (4, 4) numpy.ndarray

    Examples
    --------
    >>> eta, Q, R = check_weights(5, 1, [1, 1, 1, 2])
    >>> eta, Q.shape, float(R[3, 3])
    (5.0, (17, 17), 2.0)
    >>> check_weights(1e300, 1, 1)
    Traceback (most recent call last):
    ...
    ValueError: eta must be in [1e-08, 1e+08], got 1e+300
    """
    low, high = WEIGHT_RANGE
    eta = as_finite_float(eta, "eta", positive=True)
    if not low <= eta <= high:
        raise ValueError(f"eta must be in [{low:g}, {high:g}], got {eta:g}")
    for name, value, zero_ok in (("Q", Q, True), ("R", R, False)):
        # the scale first: R = 1e-300 I is out of range, not "not definite"
        big = float(np.abs(as_finite_array(value, name)).max(initial=0.0))
        if not (low <= big <= high or (zero_ok and big == 0.0)):
            raise ValueError(f"{name} must have its largest entry in [{low:g}, {high:g}], "
                             f"got {big:g}")
    Qm = as_weight(Q, len(AUG_STATE_NAMES), "Q", definite=False)
    Rm = as_weight(R, len(INPUT_NAMES), "R", definite=True)
    return eta, Qm, Rm


def design(plant, eta, Q, R, method: str = "scipy", alpha=0.0) -> TrackingDesign:
    """Design the augmented LQR tracking controller of eqs. (40)-(44).

    Minimizes ``J = 1/2 int (x_aug' Q x_aug + u' R u) dt`` (eq. 44, infinite horizon)
    for the augmented system of :func:`augment`. With ``alpha > 0`` it minimizes
    ``1/2 int e^{2 alpha t} (x_aug' Q x_aug + u' R u) dt`` instead, whose gain
    ``K = R^-1 B_aug' P`` comes from the ARE of ``(A_aug + alpha I, B_aug, Q, R)``
    (the prescribed degree of stability of Anderson and Moore, 1990, Section 3.5):
    every closed-loop pole of ``A_aug - B_aug K`` then has a real part below
    ``-alpha``.

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model, :func:`r50lib.model.r50`.
    eta : float
        Tracking weight of eq. (37), in :data:`WEIGHT_RANGE`. The paper uses 0.01
        (Cases 1-2) and 5 (Cases 3-4).
    Q : scalar, (17,) or (17, 17) array_like
        State weight, symmetric positive semi-definite; a scalar ``q`` means ``q I_17``.
        Largest entry in :data:`WEIGHT_RANGE`.
    R : scalar, (4,) or (4, 4) array_like
        Input weight, symmetric positive definite; a scalar ``r`` means ``r I_4``.
        Largest entry in :data:`WEIGHT_RANGE`.
    method : {"scipy", "schur"}
        ARE solver, see :func:`r50lib.riccati.care`.
    alpha : float, optional
        Prescribed degree of stability in 1/s, in :data:`ALPHA_RANGE`; default 0 (the
        paper's design, unchanged). Every mode of the augmented system with a real
        part at or above ``-alpha`` must be controllable (and seen by ``Q``).

    Returns
    -------
    TrackingDesign

    Raises
    ------
    TypeError
        For a plant that is not a control.StateSpace.
    ValueError
        For invalid weights (:func:`check_weights`), an ``alpha`` outside
        :data:`ALPHA_RANGE`, when the augmented system is not stabilizable or the
        weighted system not detectable (no stabilizing solution exists; with
        ``alpha > 0``: a mode at or right of ``-alpha`` that the inputs cannot move or
        ``Q`` does not see), or when the weights together are too far apart for eq. (32) to be
        solved to :data:`MAX_RESIDUAL` with a stable closed loop (the message names
        the weights).

    Examples
    --------
    >>> from r50lib.model import r50
    >>> d = design(r50("cruise"), eta=5, Q=1, R=1)
    >>> d.K.shape, d.is_stable
    ((4, 17), True)
    >>> bool(design(r50("cruise"), eta=5, Q=1, R=1, alpha=1).closed_loop_poles.real.max() < -1)
    True
    """
    _plant_matrices(plant)
    eta, Qm, Rm = check_weights(eta, Q, R)
    alpha = check_alpha(alpha)
    A, B = augment(plant, eta)
    as_choice(method, "method", riccati.METHODS)
    # Stabilizability does not depend on eta > 0 (e = -eta position + const is a change
    # of coordinates), so test the eta-free position-augmented pair: for a tiny eta the
    # -eta entries would otherwise fall below the PBH tolerance. With alpha > 0 the
    # shifted pair must be stabilizable: every mode with Re >= -alpha controllable.
    bad = uncontrollable_modes(*position_augmented(plant), margin=alpha)
    if bad.size:
        if alpha:
            shown = [float(v.real) if v.imag == 0 else complex(v) for v in np.round(bad, 6)]
            raise ValueError(f"alpha = {alpha:g} is beyond what the augmented system allows: "
                             f"eigenvalue(s) {shown}, at or right of "
                             f"-alpha, cannot be moved by the inputs; alpha must be below "
                             f"{-float(np.max(bad.real)):g}")
        raise ValueError(f"the augmented system is not stabilizable: eigenvalue(s) "
                         f"{np.round(bad, 6).tolist()} cannot be moved by the inputs")
    # Detectability of (Q^1/2, A): the unstable/marginal modes must be seen by Q. A
    # positive definite Q sees every mode; otherwise the PBH test on the dual pair,
    # with Q^1/2 scaled to norm 1 (detectability depends on Q's null space, not on its
    # size, which would otherwise decide the test through its tolerance).
    w, V = np.linalg.eigh(Qm)
    if not w.min() > 1e-12 * max(1.0, w.max()):
        Qhalf = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
        bad = uncontrollable_modes(A.T, Qhalf.T / max(np.linalg.norm(Qhalf, 2), 1e-300),
                                   margin=alpha)
        if bad.size:
            which = (f"every mode at or right of -alpha = {-alpha:g}" if alpha
                     else "every unstable or marginal mode")
            raise ValueError(f"Q must weight {which} (detectability): "
                             f"eigenvalue(s) {np.round(bad, 6).tolist()} are not seen by Q")
    weights = (f"eta = {eta:g}, Q (largest entry {np.abs(Qm).max():g}) and R (largest entry "
               f"{np.abs(Rm).max():g})" + (f" with alpha = {alpha:g}" if alpha else ""))
    As = A + alpha * np.eye(A.shape[0])
    # care checks its answer: closed loop stable by riccati.MARGIN, residual at most
    # MAX_RESIDUAL; stabilizability and detectability were tested above, so a refusal
    # here is the weights' doing
    try:
        P = riccati.care(As, B, Qm, Rm, method=method)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"the weights {weights} are too far apart: eq. (32) has no computable "
                         f"stabilizing solution for them ({exc}); bring them closer"
                         + (" or lower alpha" if alpha else "")) from None
    K = np.linalg.solve(Rm, B.T @ P)
    poles = np.linalg.eigvals(A - B @ K)
    poles = poles[np.lexsort((poles.imag, -poles.real))]
    res = riccati.residual(As, B, Qm, Rm, P)
    return TrackingDesign(plant=plant, eta=eta, Q=Qm, R=Rm, A=A, B=B, K=K, P=P,
                          closed_loop_poles=poles, riccati_residual=res, alpha=alpha)


def check_alpha(alpha) -> float:
    """The prescribed degree of stability as :func:`design` uses it, or ValueError.

    Parameters
    ----------
    alpha : float
        In 1/s, finite and in :data:`ALPHA_RANGE` (0 is the paper's design).

    Returns
    -------
    float

    Examples
    --------
    >>> check_alpha(0.5)
    0.5
    >>> check_alpha(-0.1)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in [0, 10] 1/s (0: the paper's design), got -0.1
    """
    low, high = ALPHA_RANGE
    value = as_finite_float(alpha, "alpha")
    if not low <= value <= high:
        raise ValueError(f"alpha must be in [{low:g}, {high:g}] 1/s (0: the paper's design), "
                         f"got {value:g}")
    return value + 0.0      # -0.0 is 0


def acceptable_maxima(value, names: tuple[str, ...], name: str) -> np.ndarray:
    """Positive maxima for ``names`` from a mapping (missing: inf) or a sequence: the
    largest acceptable values of Bryson's rule (inf: no weight), checked, in the order of
    ``names``."""
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ValueError(f"{name} has unknown names {unknown}; valid names are {list(names)}")
        value = [value.get(k, np.inf) for k in names]
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a mapping or a sequence of numbers") from None
    arr = np.broadcast_to(arr, (len(names),)) if arr.ndim == 0 else arr
    if arr.shape != (len(names),):
        raise ValueError(f"{name} must have {len(names)} values, got shape {arr.shape}")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 (inf for no weight), got {arr.tolist()}")
    return arr


def bryson(eta, max_position_error, max_state, max_input=None) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's-rule weights for eq. (44): one over the square of the largest acceptable value.

    The paper sets every weight equal (``Q = q I_17``, ``R = r I_4``) and notes that the
    states are then "not treated evenly" (Section 5). Bryson's rule scales each
    weight by what is acceptable: ``Q_ii = 1 / x_i,max^2``, ``R_jj = 1 / u_j,max^2``,
    so each term of the cost is 1 when its signal is at its limit.

    Parameters
    ----------
    eta : float
        Tracking weight of eq. (37), > 0. The error state is ``e = eta (r - position)``,
        so an acceptable position error ``d`` ft is an error state of ``eta d``.
    max_position_error : float or sequence of 3 floats
        Acceptable position error along x, y, z in ft, > 0.
    max_state : mapping or sequence of 14 floats
        Acceptable magnitude of each plant state in its unit (ft/s, rad/s, rad; order
        and names :data:`r50lib.model.STATE_NAMES`). A state missing from a mapping,
        or given as inf, gets no weight. Weight ``psi`` (a marginal mode) or the
        design has no stabilizing solution.
    max_input : None, mapping or sequence of 4 floats
        Acceptable inputs in **degrees**, as accepted by :func:`r50lib.limits.to_radians`;
        default the limits of eqs. (45)-(48).

    Returns
    -------
    Q : (17, 17) numpy.ndarray
        Diagonal state weight for ``x_aug = [e, x]``, to pass to :func:`design`.
    R : (4, 4) numpy.ndarray
        Diagonal input weight, 1/rad^2.

    Examples
    --------
    >>> Q, R = bryson(1.0, 10.0, {"u": 5, "v": 5, "w": 2, "psi": 0.5})
    >>> float(Q[0, 0]), float(Q[3, 3]), float(Q[4, 4])
    (0.01, 0.04, 0.04)
    """
    eta = as_finite_float(eta, "eta", positive=True)
    error = acceptable_maxima(max_position_error, ("x", "y", "z"), "max_position_error")
    if np.any(np.isinf(error)):
        raise ValueError("max_position_error must be finite: the error states carry the "
                         "tracking")
    states = acceptable_maxima(max_state, STATE_NAMES, "max_state")
    try:
        inputs = to_radians(max_input)
    except ValueError as exc:
        raise ValueError(f"max_input: {exc}") from None
    Q = np.diag(1.0 / np.concatenate([eta * error, states]) ** 2)
    R = np.diag(1.0 / inputs**2)
    return Q, R
