r"""Stability margins at the plant input: LQR, sampled LQR, LQG and loop transfer recovery.

One concept: how far the loop broken at the plant input is from instability.

Break the loop at the plant input: cut the wires from the controller to the four
actuators, inject a signal ``v`` at the plant's side and read what comes back at the
controller's side, ``-L v``. For a state feedback ``u = -K x`` on ``x_dot = A x + B u``
(the paper's eqs. 33 and 40-43: ``A_aug``, ``B_aug`` of :func:`r50lib.tracking.augment`)

    L(s) = K (sI - A)^-1 B,

for the same gain held over samples of ``dt`` (zero-order hold, :func:`r50lib.
discretize.zoh`) ``L(z) = K (zI - Phi)^-1 Gamma``, and for an observer-based
compensator (LQG) the compensator times the plant, :func:`observer_loop`. A
:class:`Loop` holds any of them as ``C (sI - A)^-1 B`` (or in ``z``), 4 x 4.

What is measured (:func:`at_input`, one row per input):

- **Loop at a time** (:func:`channel_margins`): break input ``i`` only, the other
  three loops closed; the scalar loop ``L_i`` stays stable for every gain ``k`` in
  ``(10^(-gm_down_db/20), 10^(gm_up_db/20))`` (``inf``: no limit that way) and for
  every phase lag or lead below ``pm_deg``. The gains are the exact critical gains
  ``-1/L_i`` at the frequencies where ``L_i`` is real (a closed-loop pole can only
  cross the stability boundary there), the phase margin the angle to -1 where
  ``|L_i| = 1``; both sets of frequencies are found as the imaginary-axis zeros of
  ``L_i(s) - L_i(-s)`` and of ``1 - L_i(-s) L_i(s)`` (the Hamiltonian test of the
  H-infinity norm), for a discrete loop after the bilinear map ``z = (1 + s)/(1 - s)``
  of the unit circle onto the imaginary axis, and checked by a root search on the
  frequency grid.
- **Disk margin** (:func:`disk_margins`; Seiler, Packard and Gahinet, "An introduction
  to disk margins", IEEE Control Systems 40(5), 2020): the largest ``alpha`` such that
  the loop stays stable for every simultaneous gain and phase change
  ``(1 + alpha delta/2)/(1 - alpha delta/2)``, ``|delta| <= 1`` (the symmetric disk,
  skew 0). For one loop ``alpha = min_w 2 |1 + L_i| / |1 - L_i|``; it guarantees the
  gain range ``+/- disk_gm_db = 20 log10((2 + alpha)/(2 - alpha))`` and the phase
  ``disk_pm_deg = 2 atan(alpha/2)`` at once. For the four loops perturbed together
  (:func:`multiloop_disk_margin`) ``1/alpha`` is the structured singular value of
  ``S - I/2`` for a diagonal complex perturbation, bounded above by the optimal
  diagonal scaling (what ``control.disk_margins`` computes with SLICOT's AB13MD).

The classic results these reproduce, and where they stop holding:

- **LQR** (Kalman 1964; Safonov and Athans 1977): with ``K = R^-1 B' P`` and ``R``
  diagonal, the return difference obeys ``(I + L(jw))^H R (I + L(jw)) >= R`` at every
  frequency (:func:`return_difference`: its smallest eigenvalue margin over a grid), so
  every loop, alone or together, keeps a gain margin of ``(1/2, inf)`` (at least
  6.02 dB down, none up) and at least 60 degrees of phase margin, and the symmetric
  disk margin is at least ``alpha = 2/3`` (6.02 dB, 36.87 degrees).
- **Sampled LQR**: the same gain held over ``dt`` has no such guarantee; the margins
  shrink as ``dt`` grows, and the loop goes unstable (:func:`sampled_loop`).
- **LQG** (Doyle 1978, "Guaranteed margins for LQG regulators"): a Kalman filter in the
  loop (:func:`kalman_gain`, :func:`lqg_loop`) can take the margins at the plant input
  away entirely; none is guaranteed.
- **Loop transfer recovery** (Doyle and Stein 1979): designing the filter for the
  process noise ``W + q^2 B B'`` (fictitious noise at the plant input) makes the LQG
  loop at the plant input approach the LQR loop as ``q`` grows, when the plant
  ``C (sI - A)^-1 B`` has at least as many outputs as inputs and no transmission zero
  in the right half plane (:func:`transmission_zeros`); with such a zero the recovery is
  partial.

Frequencies are rad/s, gains dB, phases degrees (the boundary where a person reads);
everything else in code units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import scipy.linalg as sla
from scipy.optimize import brentq, minimize, minimize_scalar

from . import riccati
from ._validation import (
    as_choice,
    as_finite_array,
    as_finite_float,
    as_instance,
    as_system,
    as_weight,
)
from .discretize import zoh
from .model import INPUT_NAMES
from .nonlinear import NL_STATE_NAMES, POSITION_INDEX
from .tracking import TrackingDesign

if TYPE_CHECKING:
    import control

__all__ = [
    "INPUTS",
    "COLUMNS",
    "GAINS",
    "LQR_GAIN_MARGIN_DB",
    "LQR_PHASE_MARGIN_DEG",
    "LQR_DISK_ALPHA",
    "Loop",
    "ChannelMargins",
    "state_feedback_loop",
    "sampled_loop",
    "design_loop",
    "kalman_gain",
    "observer_loop",
    "lqg_loop",
    "measurement_on_augmented",
    "transmission_zeros",
    "frequency_grid",
    "channel_margins",
    "disk_alpha",
    "disk_gain_db",
    "disk_phase_deg",
    "disk_margins",
    "multiloop_disk_margin",
    "return_difference",
    "return_difference_curve",
    "table",
    "at_input",
]

#: Short names of the four inputs (:data:`r50lib.model.INPUT_NAMES`, same order): the rows
#: of :func:`at_input`.
INPUTS = tuple(name.removeprefix("delta_") for name in INPUT_NAMES)
#: The columns of :func:`at_input` (module docstring).
COLUMNS = ("gm_down_db", "gm_up_db", "pm_deg", "disk_gm_db", "disk_pm_deg")
#: The gains of a sampled loop (:func:`sampled_loop`): the paper's continuous gain held
#: over each sample (what the paper flies), or the discrete LQR of the sampled model.
GAINS = ("continuous", "discrete")
#: The gain reduction every loop of a continuous LQR with diagonal R tolerates, dB:
#: ``20 log10 2`` (the gain may halve).
LQR_GAIN_MARGIN_DB = float(20 * np.log10(2.0))
#: The phase margin every loop of a continuous LQR with diagonal R keeps at least, degrees.
LQR_PHASE_MARGIN_DEG = 60.0
#: The symmetric disk margin ``alpha`` of a continuous LQR with diagonal R, at least:
#: ``|1 + L| >= 1`` puts ``|S - 1/2| <= 3/2``.
LQR_DISK_ALPHA = 2.0 / 3.0

#: Relative distance from the imaginary axis within which a zero of the crossing tests
#: counts as on it (before the root search on the loop itself confirms it).
_AXIS_TOLERANCE = 1e-6
#: Relative distance of an eigenvalue from s = 0 (z = 1, z = -1) within which the loop
#: has a pole there.
_POLE_TOLERANCE = 1e-9
#: A frequency is a crossing when ``|Im L| <= this |L|`` (phase) or ``||L| - 1|`` below it.
_CROSSING_TOLERANCE = 1e-7


def _grid(omega, name: str = "omega", dt: float | None = None) -> np.ndarray:
    """A frequency grid (rad/s): finite, 1-D, non-empty, every entry > 0 (and at most the
    Nyquist frequency ``pi/dt`` of a discrete loop); sorted."""
    arr = as_finite_array(omega, name, ndim=1)
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one frequency (rad/s), got none")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must hold frequencies > 0 rad/s, got {arr.min():g}")
    if dt is not None and arr.max() > np.pi / dt * (1 + 1e-12):
        raise ValueError(f"{name} must stay at or below the Nyquist frequency pi/dt = "
                         f"{np.pi / dt:g} rad/s of the sampled loop, got {arr.max():g}")
    return np.sort(arr)


def _dt(dt) -> float | None:
    """None (continuous) or a sample period, finite and > 0."""
    if dt is None:
        return None
    return as_finite_float(dt, "dt", positive=True)


def frequency_grid(dt=None, points: int = 2000) -> np.ndarray:
    """The default frequency grid (rad/s) of the margins: ``points`` log-spaced values.

    From 1e-3 rad/s to 1e3 rad/s for a continuous loop (the R-50's fastest mode, the
    flapping, is near 40 rad/s), to the Nyquist frequency ``pi/dt`` for a sampled one.

    Parameters
    ----------
    dt : float, optional
        Sample period in s, > 0; None for a continuous loop.
    points : int
        Number of frequencies, at least 2.
    """
    dt = _dt(dt)
    as_instance(points, "points", int, "an int")
    if points < 2:
        raise ValueError(f"points must be at least 2, got {points}")
    top = 1e3 if dt is None else np.pi / dt
    grid = np.logspace(-3.0, np.log10(top), points)
    grid[-1] = top
    return grid


@dataclass(frozen=True)
class Loop:
    """A loop broken at the plant input: ``L = C (sI - A)^-1 B`` (or ``(zI - A)``), square.

    Negative feedback closes it: the closed loop is ``A - B C`` (every pole left of the
    imaginary axis, or inside the unit circle, when it is stable). Build one with
    :func:`state_feedback_loop`, :func:`sampled_loop`, :func:`design_loop` or
    :func:`observer_loop`.

    Attributes
    ----------
    A : (n, n) numpy.ndarray
    B : (n, m) numpy.ndarray
    C : (m, n) numpy.ndarray
    dt : float or None
        Sample period in s; None for a continuous loop.
    names : tuple of str
        The ``m`` inputs, default :data:`INPUTS` for four.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt: float | None = None
    names: tuple[str, ...] = INPUTS

    def __post_init__(self):
        A, B = np.asarray(self.A, float), np.asarray(self.B, float)
        C = np.asarray(self.C, float)
        n, m = B.shape
        if A.shape != (n, n) or C.shape != (m, n):
            raise ValueError(f"a loop needs A (n x n), B (n x m) and C (m x n), got shapes "
                             f"{A.shape}, {B.shape} and {C.shape}")
        if len(self.names) != m:
            raise ValueError(f"names must name the {m} inputs, got {list(self.names)}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def ninputs(self) -> int:
        """The number of inputs (and outputs) ``m``."""
        return self.B.shape[1]

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of ``A - B C``, the loop closed."""
        return np.linalg.eigvals(self.A - self.B @ self.C)

    @property
    def is_stable(self) -> bool:
        """True when the closed loop is stable (poles left of the axis, inside the circle)."""
        poles = self.closed_loop_poles
        return bool(np.all(poles.real < 0) if self.dt is None else np.all(np.abs(poles) < 1))

    @property
    def system(self) -> control.StateSpace:
        """The loop as a ``control.StateSpace`` (discrete with ``dt`` when sampled)."""
        import control  # at first use: python-control takes seconds to import
        m = self.ninputs
        return control.ss(self.A, self.B, self.C, np.zeros((m, m)),
                          0 if self.dt is None else self.dt, inputs=list(self.names),
                          outputs=list(self.names))

    def _points(self, omega) -> np.ndarray:
        w = np.asarray(omega, float)
        return 1j * w if self.dt is None else np.exp(1j * w * self.dt)

    def response(self, omega) -> np.ndarray:
        """``L`` at the frequencies ``omega`` (rad/s), shape ``(len(omega), m, m)``.

        Parameters
        ----------
        omega : (k,) array_like
            Frequencies in rad/s.
        """
        s = self._points(np.atleast_1d(np.asarray(omega, float)))
        n = self.A.shape[0]
        out = np.empty((s.size, self.ninputs, self.ninputs), complex)
        # batched LU solves, not an eigendecomposition: the augmented plant's integrators
        # make A defective
        for start in range(0, s.size, 256):
            chunk = s[start:start + 256]
            M = chunk[:, None, None] * np.eye(n) - self.A
            out[start:start + 256] = self.C @ np.linalg.solve(M, np.broadcast_to(
                self.B, (chunk.size,) + self.B.shape))
        return out

    def _response_exact(self, omega: float) -> np.ndarray:
        """``L`` at one frequency by a linear solve (no eigenvectors: the root searches)."""
        s = self._points(omega)
        n = self.A.shape[0]
        return self.C @ np.linalg.solve(s * np.eye(n) - self.A, self.B)

    def channel(self, i: int) -> Loop:
        """The scalar loop of input ``i`` broken alone, the other loops closed.

        ``L_i = C_i (sI - A + sum_{j != i} B_j C_j)^-1 B_i``.

        Parameters
        ----------
        i : int
            Index of the input, ``0 <= i < m``.
        """
        as_instance(i, "i", (int, np.integer), "an int")
        if not 0 <= i < self.ninputs:
            raise ValueError(f"i must be in [0, {self.ninputs - 1}], got {i}")
        others = [j for j in range(self.ninputs) if j != i]
        A = self.A - self.B[:, others] @ self.C[others, :]
        return Loop(A, self.B[:, [i]], self.C[[i], :], self.dt, (self.names[i],))


def state_feedback_loop(A, B, K) -> Loop:
    """The continuous loop of ``u = -K x`` on ``x_dot = A x + B u``: ``L = K (sI - A)^-1 B``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    K : (m, n) array_like
        The state-feedback gain (eq. 33: ``R^-1 B' P``).

    Returns
    -------
    Loop
    """
    A, B = as_system(A, B)
    K = as_finite_array(K, "K", shape=(B.shape[1], A.shape[0]))
    return Loop(A, B, K, None, _names(B.shape[1]))


def _names(m: int) -> tuple[str, ...]:
    return INPUTS if m == len(INPUTS) else tuple(f"u{j + 1}" for j in range(m))


def sampled_loop(Phi, Gamma, K, dt) -> Loop:
    """The sampled loop of ``u_k = -K x_k`` on ``x_k+1 = Phi x_k + Gamma u_k``:
    ``L(z) = K (zI - Phi)^-1 Gamma``.

    The core of every discrete margin here: the paper's gain held over ``dt``
    (:func:`design_loop`), a discrete LQR, or the flight-worthy tracker's regulator.

    Parameters
    ----------
    Phi : (n, n) array_like
    Gamma : (n, m) array_like
    K : (m, n) array_like
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    Loop
    """
    dt = as_finite_float(dt, "dt", positive=True)
    Phi, Gamma = as_system(Phi, Gamma, ("Phi", "Gamma"))
    K = as_finite_array(K, "K", shape=(Gamma.shape[1], Phi.shape[0]))
    return Loop(Phi, Gamma, K, dt, _names(Gamma.shape[1]))


def design_loop(design: TrackingDesign, dt=None, gain: str = "continuous") -> Loop:
    """The loop at the plant input of a tracking design (eqs. 40-44), continuous or sampled.

    Parameters
    ----------
    design : r50lib.tracking.TrackingDesign
        Any design on the augmented state (the paper's LQR, or a gain placed otherwise).
    dt : float, optional
        None: the continuous loop ``K (sI - A_aug)^-1 B_aug``. A sample period (s, > 0):
        the zero-order hold of the augmented plant at ``dt`` closed by ``gain``.
    gain : {"continuous", "discrete"}
        For a sampled loop: the design's gain held over each sample (what the paper
        flies), or the discrete LQR of the sampled model with the design's ``Q`` and
        ``R`` (:func:`r50lib.riccati.dlqr`).

    Returns
    -------
    Loop
    """
    as_instance(design, "design", TrackingDesign, "a r50lib.tracking.TrackingDesign")
    dt = _dt(dt)
    as_choice(gain, "gain", GAINS)
    if dt is None:
        return Loop(design.A, design.B, design.K)
    Phi, Gamma = zoh(design.A, design.B, dt)
    K = design.K if gain == "continuous" else riccati.dlqr(Phi, Gamma, design.Q, design.R)[0]
    return Loop(Phi, Gamma, K, dt)


def measurement_on_augmented(C, eta) -> np.ndarray:
    """A measurement matrix on the truth model's 17 states, moved onto the augmented state.

    The sensors measure ``y = C [x; N, E, D]`` (:data:`r50lib.nonlinear.NL_STATE_NAMES`,
    at hover with heading 0, where body and local axes agree). The design's state is
    ``x_aug = [e; x]`` with ``e = eta (r - position)`` (eqs. 37-39), so a position
    column of ``C`` acts on ``e`` as ``-1/eta`` (the reference's part is known and
    subtracted by the compensator).

    Parameters
    ----------
    C : (p, 17) array_like
        On ``[x (14); N, E, D]``.
    eta : float
        The design's tracking weight, > 0.

    Returns
    -------
    (p, 17) numpy.ndarray
        On :data:`r50lib.tracking.AUG_STATE_NAMES`.
    """
    C = as_finite_array(C, "C", ndim=2, shape=(None, len(NL_STATE_NAMES)))
    eta = as_finite_float(eta, "eta", positive=True)
    return np.hstack([-C[:, POSITION_INDEX] / eta, C[:, :POSITION_INDEX.start]])


def kalman_gain(A, C, W, V) -> np.ndarray:
    """The continuous Kalman filter gain ``L = P C' V^-1`` (the dual of eqs. 32-33).

    For ``x_dot = A x + B u + w``, ``y = C x + v`` with white noises of intensities
    ``W`` and ``V``, ``P`` solves ``0 = A P + P A' + W - P C' V^-1 C P``: the ARE of
    eq. (32) for the dual pair ``(A', C')`` (:func:`r50lib.riccati.care`).

    Parameters
    ----------
    A : (n, n) array_like
    C : (p, n) array_like
    W : scalar, (n,) or (n, n) array_like
        Process noise intensity, positive semi-definite.
    V : scalar, (p,) or (p, p) array_like
        Measurement noise intensity, positive definite.

    Returns
    -------
    (n, p) numpy.ndarray
        Every eigenvalue of ``A - L C`` is left of the imaginary axis.

    Raises
    ------
    ValueError
        For invalid arguments, or when ``(A, C)`` is not detectable or ``(A, W)`` not
        stabilizable (as :func:`r50lib.riccati.care` says).
    """
    At, Ct = as_system(np.asarray(A, float).T if np.ndim(A) == 2 else A,
                       np.asarray(C, float).T if np.ndim(C) == 2 else C, ("A'", "C'"))
    W = as_weight(W, At.shape[0], "W", definite=False)
    V = as_weight(V, Ct.shape[1], "V", definite=True)
    # the Hamiltonian-Schur solver with Newton refinement: with the large fictitious noise of
    # loop transfer recovery SciPy's generalized-Schur reordering can fail where it converges
    P = riccati.care(At, Ct, W, V, method="schur")
    return np.linalg.solve(V, Ct.T @ P).T


def observer_loop(A, B, C, K, L) -> Loop:
    """The loop at the plant input of an observer-based compensator (LQG).

    The observer ``xh_dot = A xh + B u + L (y - C xh)`` with ``u = -K xh`` is the
    compensator; broken at the plant input, the loop is the compensator
    ``K (sI - A + B K + L C)^-1 L`` times the plant ``C (sI - A)^-1 B``, realized on
    ``[x; xh]``. Closed, its poles are those of ``A - B K`` and ``A - L C``
    (separation).

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    C : (p, n) array_like
        The measurement matrix.
    K : (m, n) array_like
        The state-feedback gain.
    L : (n, p) array_like
        The observer gain (:func:`kalman_gain`).

    Returns
    -------
    Loop
    """
    A, B = as_system(A, B)
    n, m = B.shape
    C = as_finite_array(C, "C", shape=(None, n))
    K = as_finite_array(K, "K", shape=(m, n))
    L = as_finite_array(L, "L", shape=(n, C.shape[0]))
    AL = np.block([[A, np.zeros((n, n))], [L @ C, A - B @ K - L @ C]])
    BL = np.vstack([B, np.zeros((n, m))])
    CL = np.hstack([np.zeros((m, n)), K])
    return Loop(AL, BL, CL, None, _names(m))


def lqg_loop(design: TrackingDesign, C, W, V, q=0.0) -> Loop:
    """The LQG loop at the plant input of a tracking design, with loop transfer recovery.

    The design's gain on the Kalman filter's estimate (:func:`kalman_gain` for the
    augmented plant, the process noise ``W + q^2 B_aug B_aug'``: Doyle and Stein's
    fictitious noise at the plant input; ``q = 0`` is the plain LQG).

    Parameters
    ----------
    design : r50lib.tracking.TrackingDesign
    C : (p, 17) array_like
        The measurement matrix on :data:`r50lib.tracking.AUG_STATE_NAMES` (for one on the
        truth model's states use :func:`measurement_on_augmented`).
    W : scalar, (17,) or (17, 17) array_like
        Process noise intensity, positive semi-definite.
    V : scalar, (p,) or (p, p) array_like
        Measurement noise intensity, positive definite.
    q : float
        The recovery parameter, >= 0.

    Returns
    -------
    Loop
    """
    as_instance(design, "design", TrackingDesign, "a r50lib.tracking.TrackingDesign")
    q = as_finite_float(q, "q", nonnegative=True)
    n = design.A.shape[0]
    C = as_finite_array(C, "C", ndim=2, shape=(None, n))
    W = as_weight(W, n, "W", definite=False) + q ** 2 * design.B @ design.B.T
    L = kalman_gain(design.A, C, W, V)
    return observer_loop(design.A, design.B, C, design.K, L)


def transmission_zeros(A, B, C) -> np.ndarray:
    """The transmission zeros of ``C (sI - A)^-1 B`` with as many outputs as inputs.

    The finite generalized eigenvalues of the pencil ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]``
    (Emami-Naeini and Van Dooren 1982 for the general case). Loop transfer recovery at
    the plant input is complete when none lies in the closed right half plane.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    C : (m, n) array_like
        Square: as many outputs as inputs (a plant with more outputs generically has no
        transmission zero at all).

    Returns
    -------
    numpy.ndarray
        The zeros, complex, sorted by real part (largest first).
    """
    A, B = as_system(A, B)
    n, m = B.shape
    C = as_finite_array(C, "C", shape=(m, n))
    pencil = np.block([[A, B], [C, np.zeros((m, m))]])
    E = np.zeros_like(pencil)
    E[:n, :n] = np.eye(n)
    z = sla.eigvals(pencil, E)
    z = z[np.isfinite(z)]
    return z[np.argsort(-z.real)]


def _continuous_form(loop: Loop) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` with the loop's frequency response on the imaginary axis: the loop
    itself, or a sampled loop after ``z = (1 + s)/(1 - s)`` (``s = j tan(w dt/2)``)."""
    m = loop.ninputs
    if loop.dt is None:
        return loop.A, loop.B, loop.C, np.zeros((m, m))
    n = loop.A.shape[0]
    M = np.eye(n) + loop.A
    Aw = np.linalg.solve(M, loop.A - np.eye(n))
    Bw = np.linalg.solve(M, loop.B)
    return Aw, Bw, -loop.C @ (Aw - np.eye(n)), -loop.C @ Bw


def _to_omega(nu: np.ndarray, dt: float | None) -> np.ndarray:
    return nu if dt is None else 2.0 * np.arctan(nu) / dt


def _axis_zeros(A, B, C, D, dt) -> np.ndarray:
    """Frequencies (rad/s, >= 0) of the zeros of ``C (sI - A)^-1 B + D`` (scalar) near the
    imaginary axis, mapped back from the w-plane for a sampled loop."""
    n = A.shape[0]
    pencil = np.block([[A, B], [C, D]])
    E = np.zeros_like(pencil)
    E[:n, :n] = np.eye(n)
    with np.errstate(all="ignore"):
        z = sla.eigvals(pencil, E)
    z = z[np.isfinite(z)]
    near = np.abs(z.real) <= _AXIS_TOLERANCE * np.maximum(1.0, np.abs(z))
    return _to_omega(np.unique(np.abs(z[near].imag)), dt)


def _crossings(loop: Loop, omega: np.ndarray, kind: str) -> np.ndarray:
    """Frequencies where the scalar loop is real (``kind="phase"``) or of modulus 1
    (``"gain"``): the axis zeros of the crossing tests, joined with the sign changes on
    the grid, each polished by a root search on the loop and kept when it holds."""
    A, B, C, D = _continuous_form(loop)
    n = A.shape[0]
    if kind == "phase":    # L(s) - L(-s) = C (sI - A)^-1 B + C (sI + A)^-1 B
        test = (sla.block_diag(A, -A), np.vstack([B, B]), np.hstack([C, C]), np.zeros((1, 1)))

        def f(w):
            return loop._response_exact(w)[0, 0].imag
    else:                  # 1 - L(-s) L(s)
        A_H = np.block([[A, np.zeros((n, n))], [B @ C, -A]])
        test = (A_H, np.vstack([B, B @ D]), -np.hstack([D @ C, -C]), 1.0 - D @ D)

        def f(w):
            return abs(loop._response_exact(w)[0, 0]) - 1.0
    candidates = list(_axis_zeros(*test, loop.dt))
    values = loop.response(omega)[:, 0, 0]
    g = values.imag if kind == "phase" else np.abs(values) - 1.0
    change = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
    top = np.inf if loop.dt is None else np.pi / loop.dt
    found = []
    for k in change:
        lo, hi = omega[k], omega[k + 1]
        if np.sign(f(lo)) * np.sign(f(hi)) < 0:
            found.append(brentq(f, lo, hi, xtol=1e-15, rtol=1e-14))
    for w in candidates:
        if not 0 < w < top:
            continue
        lo, hi = w * (1 - 1e-6), min(w * (1 + 1e-6), top)
        flo, fhi = f(lo), f(hi)
        if np.sign(flo) * np.sign(fhi) < 0:
            w = brentq(f, lo, hi, xtol=1e-15, rtol=1e-14)
        found.append(w)
    kept = []
    for w in sorted(found):
        value = loop._response_exact(w)[0, 0]
        err = abs(value.imag) / abs(value) if kind == "phase" else abs(abs(value) - 1.0)
        if err <= _CROSSING_TOLERANCE and not (kept and abs(w - kept[-1]) <= 1e-8 * w):
            kept.append(w)
    return np.array(kept)


def _real_ends(loop: Loop) -> list[tuple[float, float]]:
    """``(L, w)`` where the scalar loop is real whatever it is: ``w = 0`` and, for a sampled
    loop, the Nyquist frequency (finite values only)."""
    points = [0.0] if loop.dt is None else [0.0, np.pi / loop.dt]
    poles = np.linalg.eigvals(loop.A)
    scale = max(1.0, float(np.abs(poles).max(initial=0.0)))
    out = []
    for w in points:
        # a pole there (an integrator the loop leaves open): L is infinite, the critical
        # gain 0, which limits nothing
        if np.min(np.abs(poles - loop._points(w)), initial=np.inf) <= _POLE_TOLERANCE * scale:
            continue
        try:
            with np.errstate(all="ignore"):
                value = loop._response_exact(w)[0, 0]
        except np.linalg.LinAlgError:
            continue
        if np.isfinite(value):
            out.append((float(value.real), float(w)))
    return out


@dataclass(frozen=True)
class ChannelMargins:
    """Gain and phase margins of one loop broken alone (:func:`channel_margins`).

    Attributes
    ----------
    gm_down_db, gm_up_db : float
        The gain may fall by ``gm_down_db`` or rise by ``gm_up_db`` (dB, >= 0) before the
        loop goes unstable; inf when it may fall to zero or rise without limit. NaN
        when the loop closed is already unstable.
    pm_deg : float
        The smallest phase change (degrees) that destabilizes the loop; inf when
        ``|L| = 1`` nowhere.
    w_down, w_up, w_phase : float
        The frequencies (rad/s) where each margin is reached (NaN when there is none).
    """

    gm_down_db: float
    gm_up_db: float
    pm_deg: float
    w_down: float
    w_up: float
    w_phase: float


def channel_margins(loop: Loop, omega=None) -> ChannelMargins:
    """Gain and phase margins of a scalar loop (one input broken, :meth:`Loop.channel`).

    The critical gains are ``-1/L`` where ``L`` is real and negative (a closed-loop
    pole can only cross the stability boundary there); the margins are the nearest
    ones on either side of 1. The phase margin is the angle between ``L`` and -1 where
    ``|L| = 1``. Module docstring for how the frequencies are found.

    Parameters
    ----------
    loop : Loop
        A scalar loop (one input).
    omega : (k,) array_like, optional
        The grid on which the root searches look for sign changes (rad/s, > 0); default
        :func:`frequency_grid`.

    Returns
    -------
    ChannelMargins
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    if loop.ninputs != 1:
        raise ValueError(f"loop must be scalar (one input; see Loop.channel), got "
                         f"{loop.ninputs} inputs")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    nan = float("nan")
    if not loop.is_stable:
        return ChannelMargins(nan, nan, nan, nan, nan, nan)
    phase = _crossings(loop, omega, "phase")
    gains = [(-1.0 / v, w) for v, w in _real_ends(loop) if v < 0]
    for w in phase:
        value = loop._response_exact(w)[0, 0].real
        if value < 0:
            gains.append((float(-1.0 / value), float(w)))
    up = [(k, w) for k, w in gains if k > 1]
    down = [(k, w) for k, w in gains if k < 1]
    k_up, w_up = min(up) if up else (np.inf, nan)
    k_down, w_down = max(down) if down else (0.0, nan)
    cross = _crossings(loop, omega, "gain")
    if cross.size:
        values = np.array([loop._response_exact(w)[0, 0] for w in cross])
        angles = np.degrees(np.arccos(np.clip(-values.real / np.abs(values), -1.0, 1.0)))
        j = int(np.argmin(angles))
        pm, w_phase = float(angles[j]), float(cross[j])
    else:
        pm, w_phase = np.inf, nan
    with np.errstate(divide="ignore"):
        return ChannelMargins(float(-20 * np.log10(k_down)), float(20 * np.log10(k_up)), pm,
                              w_down, w_up, w_phase)


def disk_gain_db(alpha) -> np.ndarray | float:
    """The gain range ``+/-`` dB a symmetric disk margin ``alpha`` guarantees:
    ``20 log10((2 + alpha)/(2 - alpha))``, inf for ``alpha >= 2``.

    Parameters
    ----------
    alpha : float or array_like
        Disk margin, >= 0.
    """
    a = np.asarray(alpha, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(a < 2, 20 * np.log10((2 + a) / np.where(a < 2, 2 - a, 1.0)), np.inf)
    out = np.where(np.isnan(a), np.nan, out)
    return float(out) if out.ndim == 0 else out


def disk_phase_deg(alpha) -> np.ndarray | float:
    """The phase margin (degrees) a symmetric disk margin ``alpha`` guarantees:
    ``2 atan(alpha/2)``.

    Parameters
    ----------
    alpha : float or array_like
        Disk margin, >= 0.
    """
    out = np.degrees(2 * np.arctan(np.asarray(alpha, float) / 2))
    return float(out) if np.ndim(out) == 0 else out


def _refine(fun, omega: np.ndarray, k: int, top: float) -> tuple[float, float]:
    """The minimum of ``fun`` near the grid point ``k``: a bounded search in log w between
    the neighbours; never above the grid's value."""
    lo = np.log(omega[max(k - 1, 0)])
    hi = np.log(min(omega[min(k + 1, omega.size - 1)], top))
    best = (fun(omega[k]), omega[k])
    if hi > lo:
        res = minimize_scalar(lambda x: fun(np.exp(x)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-10})
        if res.fun < best[0]:
            best = (float(res.fun), float(np.exp(res.x)))
    return best


def disk_alpha(loop: Loop, omega=None, *, refine: bool = True) -> tuple[float, float]:
    """The symmetric disk margin ``alpha`` of a scalar loop and where it is reached.

    ``alpha = min_w 2 |1 + L(jw)| / |1 - L(jw)|`` (``1/alpha = |S - 1/2|``, S the
    sensitivity; module docstring).

    Parameters
    ----------
    loop : Loop
        A scalar loop.
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0); default :func:`frequency_grid`.
    refine : bool
        Polish the grid's minimum by a bounded search between its neighbours (default);
        False: the minimum over the grid, as ``control.disk_margins`` reports it.

    Returns
    -------
    alpha : float
        NaN when the closed loop is unstable.
    w : float
        Frequency of the minimum, rad/s.
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    if loop.ninputs != 1:
        raise ValueError(f"loop must be scalar (one input; see Loop.channel), got "
                         f"{loop.ninputs} inputs")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    if not loop.is_stable:
        return float("nan"), float("nan")
    L = loop.response(omega)[:, 0, 0]
    with np.errstate(divide="ignore"):
        alpha = 2 * np.abs(1 + L) / np.abs(1 - L)
    k = int(np.argmin(alpha))
    if not refine:
        return float(alpha[k]), float(omega[k])

    def fun(w):
        v = loop._response_exact(w)[0, 0]
        return 2 * abs(1 + v) / abs(1 - v) if v != 1 else np.inf
    top = np.inf if loop.dt is None else np.pi / loop.dt
    return _refine(fun, omega, k, top)


def disk_margins(loop: Loop, omega=None, *, refine: bool = True) -> pd.DataFrame:
    """The symmetric disk margin of each loop broken alone, the others closed.

    Parameters
    ----------
    loop : Loop
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0); default :func:`frequency_grid`.
    refine : bool
        As :func:`disk_alpha`.

    Returns
    -------
    pandas.DataFrame
        Index :attr:`Loop.names`; columns ``alpha``, ``disk_gm_db``, ``disk_pm_deg``,
        ``w`` (rad/s).
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    rows = [disk_alpha(loop.channel(i), omega, refine=refine) for i in range(loop.ninputs)]
    alpha = np.array([a for a, _ in rows])
    return pd.DataFrame({"alpha": alpha, "disk_gm_db": disk_gain_db(alpha),
                         "disk_pm_deg": disk_phase_deg(alpha), "w": [w for _, w in rows]},
                        index=pd.Index(loop.names, name="input"))


def _perron_scaling(M: np.ndarray) -> np.ndarray:
    """Log scalings ``x`` (..., m - 1) from the Perron vectors of ``|M|`` and ``|M|'``:
    ``D = diag(exp([0, x]))`` makes ``sigma_max(D M D^-1)`` a close upper bound of mu (Safonov)."""
    absM = np.abs(M) + 1e-300
    w, V = np.linalg.eig(absM)
    right = np.abs(np.take_along_axis(V, np.argmax(w.real, axis=-1)[..., None, None], -1))[..., 0]
    w, V = np.linalg.eig(np.swapaxes(absM, -1, -2))
    left = np.abs(np.take_along_axis(V, np.argmax(w.real, axis=-1)[..., None, None], -1))[..., 0]
    x = 0.5 * (np.log(left + 1e-300) - np.log(right + 1e-300))
    return x[..., 1:] - x[..., :1]


def _scaled_norm(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``sigma_max(D M D^-1)`` with ``D = diag(exp([0, x]))`` (batched)."""
    d = np.exp(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1))
    return np.linalg.norm(d[..., :, None] * M / d[..., None, :], 2, axis=(-2, -1))


def _mu_upper(M: np.ndarray, x0: np.ndarray | None = None) -> float:
    """The D-scaling upper bound of the structured singular value of ``M`` for a diagonal
    complex perturbation: ``min_D sigma_max(D M D^-1)``, D positive diagonal (convex in
    log D); a direct search from the Perron scaling of ``|M|``."""
    m = M.shape[0]
    if m == 1:
        return float(abs(M[0, 0]))
    x0 = _perron_scaling(M) if x0 is None else x0

    def fun(x):
        return float(_scaled_norm(M, x))
    res = minimize(fun, x0, method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
    return float(min(res.fun, fun(x0), fun(np.zeros(m - 1))))


def multiloop_disk_margin(loop: Loop, omega=None, *, refine: bool = True) -> tuple[float, float]:
    """The symmetric disk margin of all inputs perturbed at once, independently.

    ``1/alpha = max_w mu(S(jw) - I/2)`` for a diagonal complex perturbation, ``mu``
    bounded above by the optimal diagonal scaling (the bound ``control.disk_margins``
    takes from SLICOT's AB13MD), so ``alpha`` is a guaranteed (lower) value. Only the
    frequencies whose unscaled bound could exceed the largest scaled one are scaled.

    Parameters
    ----------
    loop : Loop
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0); default :func:`frequency_grid`.
    refine : bool
        Polish the worst frequency between its grid neighbours (default).

    Returns
    -------
    alpha : float
        NaN when the closed loop is unstable.
    w : float
        Frequency of the worst case, rad/s.
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    if not loop.is_stable:
        return float("nan"), float("nan")
    eye = np.eye(loop.ninputs)

    def balanced(L):
        return np.linalg.inv(eye + L) - 0.5 * eye
    M = balanced(loop.response(omega))
    # prune the frequencies: mu is at least the spectral radius of M and at most its norm
    # with the Perron scaling, so only frequencies whose Perron bound exceeds both the
    # largest spectral radius and the best bound found so far need the search
    x0 = _perron_scaling(M)
    upper = np.minimum(_scaled_norm(M, x0), np.linalg.norm(M, 2, axis=(1, 2)))
    lower = float(np.abs(np.linalg.eigvals(M)).max())
    best, k_best = -np.inf, int(np.argmax(upper))
    for k in np.argsort(-upper):
        if upper[k] <= max(best, lower):
            break
        mu = _mu_upper(M[k], x0[k])
        if mu > best:
            best, k_best = mu, int(k)
    if not refine:
        return float(1.0 / best), float(omega[k_best])
    top = np.inf if loop.dt is None else np.pi / loop.dt
    inv_mu, w = _refine(lambda w: 1.0 / _mu_upper(balanced(loop._response_exact(w))), omega,
                        k_best, top)
    return float(inv_mu), float(w)


def return_difference_curve(loop: Loop, R, omega=None, *, weight=None) -> np.ndarray:
    """The margin of the return-difference inequality at each frequency of a grid.

    The smallest eigenvalue of ``R^-1/2 (I + L)^H W (I + L) R^-1/2 - I`` (``W = R`` by
    default); :func:`return_difference` gives its smallest value.

    Parameters
    ----------
    loop, R, omega, weight
        As for :func:`return_difference`.

    Returns
    -------
    (k,) numpy.ndarray
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    R = as_weight(R, loop.ninputs, "R", definite=True)
    W = R if weight is None else as_weight(weight, loop.ninputs, "weight", definite=True)
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    F = np.eye(loop.ninputs) + loop.response(omega)
    lam, V = np.linalg.eigh(R)
    G = F @ ((V / np.sqrt(lam)) @ V.T)         # (I + L) R^-1/2
    M = np.conj(np.swapaxes(G, -1, -2)) @ W @ G
    return np.linalg.eigvalsh(0.5 * (M + np.conj(np.swapaxes(M, -1, -2))))[:, 0] - 1.0


def return_difference(loop: Loop, R, omega=None, *, weight=None) -> tuple[float, float]:
    """The smallest margin of the return-difference inequality over a frequency grid.

    Kalman's inequality for the LQR, ``(I + L(jw))^H R (I + L(jw)) >= R``: the smallest
    eigenvalue of ``R^-1/2 (I + L)^H W (I + L) R^-1/2 - I`` over the grid (``W = R``),
    >= 0 (to rounding) where it holds, negative where it fails. A discrete LQR obeys it
    with ``W = R + Gamma' P Gamma`` on the left (the discrete identity
    ``(I + L)^H (R + Gamma' P Gamma) (I + L) = R + H^H Q H``, ``H = (zI - Phi)^-1 Gamma``),
    not with ``W = R``.

    Parameters
    ----------
    loop : Loop
    R : scalar, (m,) or (m, m) array_like
        The input weight, positive definite (eq. 44).
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0); default :func:`frequency_grid`.
    weight : (m, m) array_like, optional
        ``W``, positive definite; default ``R``.

    Returns
    -------
    margin : float
    w : float
        The frequency of the smallest margin, rad/s.
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    curve = return_difference_curve(loop, R, omega, weight=weight)
    k = int(np.argmin(curve))
    return float(curve[k]), float(omega[k])


def table(loop: Loop, omega=None) -> pd.DataFrame:
    """The margins at the plant input of any loop: one row per input (module docstring).

    Parameters
    ----------
    loop : Loop
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0; at most ``pi/dt`` for a sampled loop); default
        :func:`frequency_grid`.

    Returns
    -------
    pandas.DataFrame
        Index :attr:`Loop.names` (``input``), columns :data:`COLUMNS`: ``gm_down_db``,
        ``gm_up_db``, ``pm_deg`` loop at a time (the other loops closed; inf: no
        limit), ``disk_gm_db``, ``disk_pm_deg`` the symmetric disk margin of the same
        loop. NaN throughout when the closed loop is unstable.
    """
    as_instance(loop, "loop", Loop, "a r50lib.margins.Loop")
    omega = frequency_grid(loop.dt) if omega is None else _grid(omega, "omega", loop.dt)
    rows = []
    for i in range(loop.ninputs):
        single = loop.channel(i)
        c = channel_margins(single, omega)
        alpha, _ = disk_alpha(single, omega)
        rows.append([c.gm_down_db, c.gm_up_db, c.pm_deg, disk_gain_db(alpha),
                     disk_phase_deg(alpha)])
    return pd.DataFrame(rows, columns=list(COLUMNS), index=pd.Index(loop.names, name="input"))


def at_input(design: TrackingDesign, dt=None, *, gain: str = "continuous",
             omega=None) -> pd.DataFrame:
    """Stability margins at the plant input of a tracking design (the module docstring).

    Parameters
    ----------
    design : r50lib.tracking.TrackingDesign
        Any design on the augmented state of eqs. (40)-(43): the paper's LQR
        (:func:`r50lib.tracking.design`) or a gain placed otherwise.
    dt : float, optional
        None (default): the continuous loop ``K (sI - A_aug)^-1 B_aug``. A sample period
        (s, finite, > 0): the sampled loop, zero-order hold (:func:`design_loop`).
    gain : {"continuous", "discrete"}
        Of a sampled loop: the design's gain held (the paper's law), or the discrete
        LQR of the sampled model.
    omega : (k,) array_like, optional
        Frequencies (rad/s, > 0); default :func:`frequency_grid`.

    Returns
    -------
    pandas.DataFrame
        As :func:`table`: rows ``lat``, ``lon``, ``ped``, ``col``; columns
        ``gm_down_db``, ``gm_up_db``, ``pm_deg``, ``disk_gm_db``, ``disk_pm_deg``.

    Raises
    ------
    ValueError
        Before any work: for a dt that is negative, zero or not finite, an unknown
        ``gain``, or a frequency grid that is empty or holds a frequency <= 0.
    InputTypeError
        For a design that is not a TrackingDesign.

    Examples
    --------
    >>> from r50lib.model import r50
    >>> from r50lib.tracking import design
    >>> m = at_input(design(r50("hover"), eta=5, Q=1, R=1))
    >>> bool((m.gm_down_db >= LQR_GAIN_MARGIN_DB).all()), bool((m.pm_deg >= 60).all())
    (True, True)
    """
    as_instance(design, "design", TrackingDesign, "a r50lib.tracking.TrackingDesign")
    dt = _dt(dt)
    as_choice(gain, "gain", GAINS)
    omega = frequency_grid(dt) if omega is None else _grid(omega, "omega", dt)
    return table(design_loop(design, dt, gain), omega)
