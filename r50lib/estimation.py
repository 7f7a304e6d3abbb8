r"""Estimation: a discrete Kalman filter of the 17 states from the sensors of :mod:`r50lib.sensors`.

One concept: the state estimate of the truth model from its measurements.

**The design model** is the truth model (:mod:`r50lib.nonlinear`) linearized at its hover
trim (the origin: level, at rest, inputs zero), with the gust as three more states (below),
and sampled at the controller's ``dt`` by zero-order hold, ``z_k+1 = Phi z_k + Gamma u_k +
w_k`` (:func:`design_model`), measured through the suite, ``y_k = C x_k + v_k``
(:meth:`r50lib.sensors.Suite.matrix`), ``v_k ~ N(0, R)`` with ``R = diag(noise^2)`` of the
sensor file.

**The gust is a state of the filter.** The wind enters the aerodynamic terms as the
air-relative velocity (``[u, v, w] - T W``), so the gust moves the state through
``G_w = df/dW`` at the trim (17 x 3, from the truth model: :func:`gust_input`). Each
component of the Dryden gust (MIL-F-8785C, :mod:`r50lib.disturbance`) is modelled by the
first-order Markov process with its variance ``sigma^2`` and its time constant ``T = L /
V`` (``V`` the transport speed of :func:`r50lib.disturbance.transport_speed`),
``W_dot = -W / T + n``, ``n`` white of intensity ``2 sigma^2 / T``: the longitudinal
component's spectrum exactly, the others' to first order (their Dryden spectra fall as
``1/Omega^2`` as this one's does, with a bump the Markov model leaves out). The filter's
state is then ``[x; W]``, 17 + 3 (:data:`GUST_NAMES`), and the filter estimates the gust
from what it does to the aircraft. A gust taken as white noise instead (its spectral
density at zero frequency, the simplest choice) tells the filter that the velocities
jump by feet per second within a sample: it then follows every GPS velocity sample and
its noise, which the regulator turns into collective chatter.

**What the linear hover model leaves out** (the flight is at 10 ft/s and manoeuvres;
the aircraft's derivatives are recalled, not identified) is a diagonal of white-noise
intensities on each state derivative, :data:`TUNED_INTENSITY`, chosen by hand (not
derived, tried on flights of the rectangle): small on the rotor and attitude states,
larger on the rates and velocities. The velocities' share is small because the gust
states already carry the wind: ten times more (0.01 (ft/s^2)^2 s) made the estimate
follow the GPS velocity noise, and in the hardest light-turbulence record of chapter 09
the tracker with that filter lost its path where the full-state tracker recovers. It
also excites the heading, which the gusts of this model do not touch (``N_v = N_w =
0``): without it the heading's estimator pole would sit on the unit circle.

The continuous intensities ``Q_c = diag(tuned, 2 sigma^2 / T)`` are sampled exactly by
Van Loan's method, ``Q_d = int_0^dt e^{F s} Q_c e^{F' s} ds`` with ``F`` the augmented
model (:func:`process_noise`).

**The filter** (:class:`KalmanFilter`) is the current-estimate form:

.. math::

    \hat x_k = \hat x_k^- + M_k \big(y_k - h(\hat x_k^-)\big), \qquad
    \hat x_{k+1}^- = \Phi \hat x_k + \Gamma u_k,

with the innovation of an angle channel (the heading) wrapped to [-pi, pi) and only
the channels new at sample ``k`` used (the gain's other columns are zero). One
nonlinearity is kept in the prediction (``kinematics="exact"``, the default): the
position rows are the truth model's exact kinematics ``[N, E, D]_dot = T' [u, v, w]``
(trapezoidal rule over the sample) instead of the hover model's ``[u, v, w]``. At
10 ft/s the R-50 flies pitched 1.3 deg nose down with ``w = -0.22`` ft/s in body axes
and no climb; the hover model reads that ``w`` as a climb of 0.22 ft/s, which biases
the altitude estimate against the GPS (the missing ``u theta`` term of chapter 08);
``kinematics="linear"`` keeps the hover model's rows, to show it. With every
channel at the controller's rate ``M`` is the steady-state gain ``M = P C' (C P C' +
R)^{-1}``, ``P`` the prior covariance solving the filter's discrete algebraic Riccati
equation, the dual of the regulator's: :func:`r50lib.riccati.dare` of ``(Phi', C', Q_d,
R)`` (:func:`steady_gain`; ``control.dlqe`` returns ``Phi M``). With slower channels
(GPS at 5 or 10 Hz, the AHRS at 50 Hz) the filter is periodic: the Riccati recursion
over one period of the sampling pattern is iterated to its fixed point, one gain per
phase (:func:`periodic_gains`), which the steady gain is for a period of one.

**Along the tracker's plan** (:func:`along_plan`): the time-varying filter, on the
linearization of the truth model along the plan (:func:`r50lib.sampled.linearize_along`,
the tracker's own design model) with the measurement linearized at each planned state
(:meth:`r50lib.sensors.Suite.jacobian`), its covariance propagated sample by sample from
the periodic steady state at hover.

**The error** of an estimate is reported per state (:func:`error_table`): RMS and
largest error against the truth, and the filter's own prediction of it (the square root
of the diagonal of its posterior covariance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg as sla

from . import disturbance, riccati
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance, as_weight
from .discretize import zoh
from .frames import north_east_up, sines_cosines, wrap_angle
from .model import NINPUTS, STATE_INDEX
from .nonlinear import NL_STATE_NAMES, NSTATES, POSITION_INDEX, R50
from .sampled import linearize_along
from .sensors import Suite

__all__ = ["TUNED_INTENSITY", "GUST_NAMES", "NFILTER", "KINEMATICS", "GUST_AIRSPEED",
           "PERIODIC_TOLERANCE", "ground_velocity", "gust_input", "gust_time_constants",
           "design_model", "process_noise", "steady_gain", "periodic_gains", "KalmanFilter",
           "kalman", "PlanFilter", "along_plan", "run", "error_table"]

#: White-noise intensities on each state derivative that the hover model leaves out
#: (module docstring): chosen by hand, in (state unit / s)^2 s.
TUNED_INTENSITY = {"u": 1e-3, "v": 1e-3, "p": 1e-4, "q": 1e-4, "phi": 1e-6, "theta": 1e-6,
                   "a": 1e-6, "b": 1e-6, "w": 1e-3, "r": 1e-4, "r_fb": 1e-6, "c": 1e-6,
                   "d": 1e-6, "psi": 1e-5, "N": 1e-3, "E": 1e-3, "D": 1e-3}
#: The gust states of the filter: the wind N, E, D in ft/s.
GUST_NAMES = ("W_N", "W_E", "W_D")
#: The size of the filter's state: the 17 states and the gust.
NFILTER = NSTATES + len(GUST_NAMES)
#: The position prediction of :class:`KalmanFilter` (module docstring).
KINEMATICS = ("exact", "linear")
#: Airspeed (ft/s) that carries the gusts of the filter's model by default: the paths' 10 ft/s.
GUST_AIRSPEED = 10.0
#: Relative change of the prior covariance over one period at which
#: :func:`periodic_gains` stops.
PERIODIC_TOLERANCE = 1e-12
_MAX_PERIODS = 20000
_GUST = slice(NSTATES, NFILTER)


def _hover(heli: R50) -> tuple[np.ndarray, np.ndarray]:
    return heli.jacobian(np.zeros(NSTATES), np.zeros(NINPUTS))


def _model(heli):
    return R50() if heli is None else as_instance(heli, "heli", R50, "an r50lib R50")


def gust_input(heli: R50 | None = None) -> np.ndarray:
    """``G_w = df/dW`` (17, 3) at the hover trim: how a gust (N, E, D ft/s) moves the state
    derivative (exact: ``f`` is linear in the wind at the trim's attitude).

    Examples
    --------
    >>> G = gust_input()
    >>> round(float(G[0, 0]), 4), float(G[14, 0])     # -X_u: a tailwind pushes; N_dot is ground speed
    (0.0505, 0.0)
    """
    heli = _model(heli)
    x, u = np.zeros(NSTATES), np.zeros(NINPUTS)
    return np.column_stack([(heli.f(x, u, e) - heli.f(x, u, -e)) / 2.0 for e in np.eye(3)])


def gust_time_constants(intensity="light", airspeed=GUST_AIRSPEED, altitude=20.0):
    """``(T, sigma)``: the time constants ``L / V`` (s) and intensities (ft/s) of the three
    gust components of the filter's Markov model (module docstring), (3,) each."""
    params = disturbance.dryden_parameters(altitude, intensity)
    speed = disturbance.transport_speed(airspeed, params)
    return params.scale_lengths / speed, params.sigmas.copy()


def _continuous(heli, intensity, airspeed, altitude, tuned):
    """The augmented ``(F, B_aug, Q_c)`` of the module docstring."""
    intensities = dict(TUNED_INTENSITY)
    for name, value in (tuned or {}).items():
        if name not in intensities:
            raise ValueError(f"tuned: unknown state {name!r}; the states are {list(NL_STATE_NAMES)}")
        intensities[name] = as_finite_float(value, f"tuned[{name!r}]", nonnegative=True)
    A, B = _hover(heli)
    F = np.zeros((NFILTER, NFILTER))
    F[:NSTATES, :NSTATES] = A
    F[:NSTATES, _GUST] = gust_input(heli)
    gust = np.zeros(3)
    if intensity is None:
        T = np.full(3, 10.0)        # no gust expected: stable states without noise
    else:
        T, sigma = gust_time_constants(intensity, airspeed, altitude)
        gust = 2.0 * sigma ** 2 / T
    F[_GUST, _GUST] = -np.diag(1.0 / T)
    B_aug = np.zeros((NFILTER, NINPUTS))
    B_aug[:NSTATES] = B
    Qc = np.diag(np.concatenate([[intensities[n] for n in NL_STATE_NAMES], gust]))
    return F, B_aug, Qc


def design_model(dt, intensity="light", *, heli: R50 | None = None, airspeed=GUST_AIRSPEED,
                 altitude=20.0) -> tuple[np.ndarray, np.ndarray]:
    """The filter's design model sampled at ``dt`` (ZOH): ``Phi`` (20, 20), ``Gamma`` (20, 4)
    on ``[x; W]`` (module docstring; the gust's time constants are the intensity's)."""
    dt = as_finite_float(dt, "dt", positive=True)
    F, B, _ = _continuous(_model(heli), intensity, airspeed, altitude, None)
    return zoh(F, B, dt)


def process_noise(dt, intensity="light", *, heli: R50 | None = None, airspeed=GUST_AIRSPEED,
                  altitude=20.0, tuned=None) -> np.ndarray:
    """The discrete process-noise covariance ``Q_d`` (20, 20) of the module docstring.

    Parameters
    ----------
    dt : float
        Sample period, s, > 0.
    intensity : {"light", "moderate", "severe"} or None
        The Dryden intensity the filter expects (:data:`r50lib.disturbance.INTENSITIES`);
        None: no gust (the gust states keep no noise).
    heli : R50, optional
        The nominal model; default ``R50()``.
    airspeed : float
        ft/s, >= 0 (:func:`r50lib.disturbance.transport_speed`).
    altitude : float
        ft, of the gusts (:func:`r50lib.disturbance.dryden_parameters`).
    tuned : mapping of state name to float, optional
        Replaces entries of :data:`TUNED_INTENSITY` (each >= 0).

    Returns
    -------
    numpy.ndarray
        Symmetric positive semi-definite, on ``[x; W]``.
    """
    dt = as_finite_float(dt, "dt", positive=True)
    F, _, Qc = _continuous(_model(heli), intensity, airspeed, altitude, tuned)
    n = NFILTER
    block = np.zeros((2 * n, 2 * n))                 # Van Loan
    block[:n, :n] = -F
    block[:n, n:] = Qc
    block[n:, n:] = F.T
    E = sla.expm(block * dt)
    Qd = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


def steady_gain(Phi, C, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """The steady-state Kalman gain of ``x_k+1 = Phi x_k + w_k``, ``y_k = C x_k + v_k``.

    The prior covariance ``P`` solves the filter's discrete Riccati equation
    ``P = Phi P Phi' - Phi P C' (C P C' + R)^-1 C P Phi' + Q``, the regulator's
    equation (:func:`r50lib.riccati.dare`) of the dual pair ``(Phi', C')``; the gain
    of the current estimate is ``M = P C' (C P C' + R)^-1``.

    Parameters
    ----------
    Phi : (n, n) array_like
    C : (p, n) array_like
    Q : (n, n) array_like
        Process-noise covariance, positive semi-definite.
    R : (p, p) array_like
        Measurement-noise covariance, positive definite.

    Returns
    -------
    M : (n, p) numpy.ndarray
    P : (n, n) numpy.ndarray
        The prior covariance; the posterior is ``(I - M C) P``.

    Examples
    --------
    A random walk measured directly, ``Q = R = 1``: ``P = (1 + sqrt 5) / 2``.

    >>> M, P = steady_gain([[1.0]], [[1.0]], 1.0, 1.0)
    >>> round(float(P[0, 0]), 6), round(float(M[0, 0]), 6)
    (1.618034, 0.618034)
    """
    Phi = as_finite_array(Phi, "Phi", ndim=2)
    C = as_finite_array(C, "C", ndim=2, shape=(None, Phi.shape[0]))
    try:
        P = riccati.dare(Phi.T, C.T, Q, R)
    except ValueError as exc:
        raise ValueError(f"(Phi, C, Q) admit no stable steady-state filter: {exc}") from None
    R = as_weight(R, C.shape[0], "R", definite=True)
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    return M, P


def _update_covariance(P, C, R):
    """The gain and the Joseph-form posterior of one measurement update."""
    M = np.linalg.solve(C @ P @ C.T + R, C @ P).T
    IKC = np.eye(P.shape[0]) - M @ C
    return M, IKC @ P @ IKC.T + M @ R @ M.T


def periodic_gains(Phi, C, Q, R, pattern, *, P0=None,
                   tol=PERIODIC_TOLERANCE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The periodic steady-state Kalman filter of a multi-rate sensor set.

    At phase ``j`` of the pattern the channels ``pattern[j]`` are measured; the Riccati
    recursion (gain ``M_j = P_j C_j' (C_j P_j C_j' + R_j)^-1`` on those channels, Joseph
    update of the covariance, ``P_j+1 = Phi P_j^+ Phi' + Q``) is iterated over whole
    periods until the prior covariance at phase 0 changes by less than ``tol``
    (relative): its periodic fixed point.

    Parameters
    ----------
    Phi, C, Q, R
        As :func:`steady_gain`.
    pattern : (period, p) array_like of bool
        :meth:`r50lib.sensors.Suite.fresh`; every row must measure something.
    P0 : (n, n) array_like, optional
        Start of the iteration; default the steady prior with every channel measured.
    tol : float
        > 0.

    Returns
    -------
    gains : (period, n, p) numpy.ndarray
        ``M_j``, zero in the columns not measured at phase ``j``.
    prior, posterior : (period, n, n) numpy.ndarray
        The covariances before and after the update at each phase.

    Raises
    ------
    ValueError
        When the recursion does not settle.
    """
    Phi = as_finite_array(Phi, "Phi", ndim=2)
    n = Phi.shape[0]
    C = as_finite_array(C, "C", ndim=2, shape=(None, n))
    Q = as_finite_array(Q, "Q", shape=(n, n))
    R = as_finite_array(R, "R", shape=(C.shape[0], C.shape[0]))
    pattern = np.asarray(pattern, bool)
    if pattern.ndim != 2 or pattern.shape[1] != C.shape[0] or not pattern.any(axis=1).all():
        raise ValueError(f"pattern must be (period, {C.shape[0]}) of bool with a channel in every "
                         f"row, got shape {pattern.shape}")
    tol = as_finite_float(tol, "tol", positive=True)
    P = steady_gain(Phi, C, Q, R)[1] if P0 is None else as_finite_array(P0, "P0", shape=(n, n))
    period = pattern.shape[0]
    gains = np.zeros((period, n, C.shape[0]))
    prior, posterior = np.empty((period, n, n)), np.empty((period, n, n))
    for _ in range(_MAX_PERIODS):
        start = P
        for j, fresh in enumerate(pattern):
            prior[j] = P
            Mj, P = _update_covariance(P, C[fresh], R[np.ix_(fresh, fresh)])
            posterior[j] = P
            gains[j] = 0.0
            gains[j][:, fresh] = Mj
            P = Phi @ P @ Phi.T + Q
            P = 0.5 * (P + P.T)
        if np.abs(P - start).max() <= tol * np.abs(start).max():
            return gains, prior, posterior
    raise ValueError(f"the periodic Riccati recursion did not settle in {_MAX_PERIODS} periods")


def ground_velocity(x) -> np.ndarray:
    """``[N, E, D]_dot = T' [u, v, w]`` (..., 3) of states (..., 17 or more): the truth
    model's exact position kinematics (eq. 58 with erratum 8)."""
    trig = sines_cosines(x[..., STATE_INDEX["phi"]], x[..., STATE_INDEX["theta"]],
                         x[..., STATE_INDEX["psi"]])
    north, east, up = north_east_up((x[..., 0], x[..., 1], x[..., STATE_INDEX["w"]]), trig)
    return np.stack([north, east, -up], axis=-1)


@dataclass
class KalmanFilter:
    """The steady (periodic) Kalman filter of the module docstring; see :func:`kalman`.

    Its state is ``[x; W]`` (:data:`NFILTER`): the 17 states of
    :data:`r50lib.nonlinear.NL_STATE_NAMES` and the gust :data:`GUST_NAMES`.

    Attributes
    ----------
    Phi, Gamma : numpy.ndarray
        The design model at the hover trim sampled at ``dt`` (20, 20), (20, 4).
    C : (p, 20) numpy.ndarray
        The suite's measurement matrix (the gust is not measured).
    Q, R : numpy.ndarray
        Process (20, 20) and measurement (p, p) noise covariances.
    gains : (period, 20, p) numpy.ndarray
        The gain at each phase of the sampling pattern.
    prior, posterior : (period, 20, 20) numpy.ndarray
        The covariances at each phase.
    pattern : (period, p) numpy.ndarray of bool
    dt : float
    suite : Suite
    x_trim, u_trim : numpy.ndarray
        The operating point (the truth model's hover trim: zeros, (20,) and (4,)).
    kinematics : {"exact", "linear"}
        The position prediction (module docstring).
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    gains: np.ndarray
    prior: np.ndarray
    posterior: np.ndarray
    pattern: np.ndarray
    dt: float
    suite: Suite
    x_trim: np.ndarray
    u_trim: np.ndarray
    kinematics: str = "exact"

    def __post_init__(self):
        # Transposed once: the flights multiply a batch of row vectors by them every sample.
        self._PhiT = np.ascontiguousarray(self.Phi.T)
        self._GammaT = np.ascontiguousarray(self.Gamma.T)
        self._gainsT = np.ascontiguousarray(np.swapaxes(self.gains, -1, -2))

    def __repr__(self) -> str:
        return (f"KalmanFilter({self.suite.grade}, {len(self.suite.names)} channels, dt "
                f"{self.dt:g} s, period {self.period})")

    @property
    def period(self) -> int:
        """Samples of one period of the sampling pattern."""
        return self.pattern.shape[0]

    def innovation(self, y, zhat) -> np.ndarray:
        """``y - h(xhat)`` (..., p), the angle channels wrapped."""
        nu = np.asarray(y, float) - self.suite.h(zhat[..., :NSTATES])
        wrapped = self.suite._wrapped
        if wrapped.size:
            nu[..., wrapped] = wrap_angle(nu[..., wrapped])
        return nu

    def update(self, k: int, prior, y) -> np.ndarray:
        """The estimate (..., 20) at sample ``k`` from its prior and the measurement (..., p)."""
        return prior + self.innovation(y, prior) @ self._gainsT[k % self.period]

    def predict(self, zhat, u) -> np.ndarray:
        """The prior of the next sample: ``x_trim + Phi (zhat - x_trim) + Gamma (u - u_trim)``,
        its position rows replaced by the exact kinematics for ``kinematics="exact"``
        (module docstring)."""
        zhat = np.asarray(zhat)
        prior = (self.x_trim + (zhat - self.x_trim) @ self._PhiT
                 + (np.asarray(u) - self.u_trim) @ self._GammaT)
        if self.kinematics == "exact":
            prior[..., POSITION_INDEX] = zhat[..., POSITION_INDEX] + (0.5 * self.dt) * (
                ground_velocity(zhat) + ground_velocity(prior))
        return prior

    def start(self, x0) -> np.ndarray:
        """The filter's prior (..., 20) for states (..., 17): no gust."""
        x0 = np.asarray(x0, float)
        return np.concatenate([x0, np.zeros(x0.shape[:-1] + (NFILTER - NSTATES,))], axis=-1)

    def closed_loop(self) -> np.ndarray:
        """The estimator error's map over one period, ``e_k+period = E e_k`` (20, 20): its
        spectral radius below 1 is the filter's stability."""
        E = np.eye(NFILTER)
        for j in range(self.period):
            E = self.Phi @ (np.eye(NFILTER) - self.gains[j] @ self.C) @ E
        return E


def kalman(suite: Suite, dt=0.01, *, heli: R50 | None = None, intensity="light",
           airspeed=GUST_AIRSPEED, tuned=None, Q=None, kinematics="exact") -> KalmanFilter:
    """The Kalman filter of the module docstring for a sensor suite at a sample period.

    Parameters
    ----------
    suite : Suite
        :func:`r50lib.sensors.load`.
    dt : float
        The controller's sample period, s (every channel's rate must divide ``1/dt``).
    heli : R50, optional
        The nominal model; default ``R50()``.
    intensity, airspeed, tuned
        The gust the filter expects and the tuned process noise (:func:`process_noise`).
    Q : (20, 20) array_like, optional
        A process-noise covariance instead.
    kinematics : {"exact", "linear"}
        Predict the position with the exact kinematics (default) or with the hover
        model's ``[N, E, D]_dot = [u, v, w]`` (module docstring).

    Returns
    -------
    KalmanFilter
    """
    as_instance(suite, "suite", Suite, "a r50lib.sensors.Suite")
    dt = as_finite_float(dt, "dt", positive=True)
    as_choice(kinematics, "kinematics", KINEMATICS)
    pattern = suite.fresh(dt)
    heli = _model(heli)
    Phi, Gamma = design_model(dt, intensity, heli=heli, airspeed=airspeed)
    if Q is None:
        Q = process_noise(dt, intensity, heli=heli, airspeed=airspeed, tuned=tuned)
    else:
        Q = as_finite_array(Q, "Q", shape=(NFILTER, NFILTER))
    C = np.hstack([suite.matrix(), np.zeros((len(suite.names), NFILTER - NSTATES))])
    R = suite.covariance()
    gains, prior, posterior = periodic_gains(Phi, C, Q, R, pattern)
    return KalmanFilter(Phi=Phi, Gamma=Gamma, C=C, Q=Q, R=R, gains=gains, prior=prior,
                        posterior=posterior, pattern=pattern, dt=dt, suite=suite,
                        x_trim=np.zeros(NFILTER), u_trim=np.zeros(NINPUTS), kinematics=kinematics)


@dataclass
class PlanFilter:
    """The time-varying Kalman filter along a plan (module docstring); see :func:`along_plan`.

    Attributes
    ----------
    plan_x, plan_u : numpy.ndarray
        The plan (n + 1, 17), (n + 1, 4) it is linearized along.
    Phi, Gamma : numpy.ndarray
        The augmented model along the plan (n + 1, 20, 20), (n + 1, 20, 4).
    w : (n, 17) numpy.ndarray
        The plan's one-step mismatch (:func:`r50lib.sampled.linearize_along`).
    gains : (n + 1, 20, p) numpy.ndarray
    posterior : (n + 1, 20, 20) numpy.ndarray
    pattern : (period, p) numpy.ndarray of bool
    suite : Suite
    dt : float
    """

    plan_x: np.ndarray
    plan_u: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    w: np.ndarray
    gains: np.ndarray
    posterior: np.ndarray
    pattern: np.ndarray
    suite: Suite
    dt: float

    def __repr__(self) -> str:
        return f"PlanFilter({self.suite.grade}, {self.plan_x.shape[0]} samples, dt {self.dt:g} s)"

    innovation = KalmanFilter.innovation
    start = KalmanFilter.start

    def update(self, k: int, prior, y) -> np.ndarray:
        """The estimate at sample ``k`` from its prior and the measurement."""
        return prior + self.innovation(y, prior) @ self.gains[k].T

    def predict_at(self, k: int, zhat, u) -> np.ndarray:
        """The prior of sample ``k + 1`` on the linearization along the plan."""
        out = zhat @ self.Phi[k].T + (u - self.plan_u[k]) @ self.Gamma[k].T
        dx = zhat[..., :NSTATES] - self.plan_x[k]
        out[..., :NSTATES] = (self.plan_x[k + 1] + dx @ self.Phi[k][:NSTATES, :NSTATES].T
                              + zhat[..., _GUST] @ self.Phi[k][:NSTATES, _GUST].T
                              + (u - self.plan_u[k]) @ self.Gamma[k][:NSTATES].T + self.w[k])
        return out


def along_plan(suite: Suite, plan_x, plan_u, dt, *, heli: R50 | None = None, intensity="light",
               airspeed=GUST_AIRSPEED, tuned=None) -> PlanFilter:
    """The time-varying Kalman filter along a plan, e.g. a tracker's ``plan_x, plan_u``.

    The truth model linearized along the plan (:func:`r50lib.sampled.linearize_along`)
    with the gust states of the hover model (their input ``G_w`` and their sampled
    coupling are the hover trim's), measured through the suite's Jacobian at each planned
    state; the covariance propagated sample by sample.

    Parameters
    ----------
    suite : Suite
    plan_x : (n + 1, 17) array_like
    plan_u : (n + 1, 4) array_like
    dt : float
        Sample period of the plan, s.
    heli : R50, optional
    intensity, airspeed, tuned
        The process noise (:func:`process_noise`), the same at every sample.

    Returns
    -------
    PlanFilter
        Its covariance starts from the periodic steady state at hover (:func:`kalman`).
    """
    as_instance(suite, "suite", Suite, "a r50lib.sensors.Suite")
    heli = _model(heli)
    dt = as_finite_float(dt, "dt", positive=True)
    plan_x = as_finite_array(plan_x, "plan_x", shape=(None, NSTATES))
    plan_u = as_finite_array(plan_u, "plan_u", shape=(plan_x.shape[0], NINPUTS))
    hover = kalman(suite, dt, heli=heli, intensity=intensity, airspeed=airspeed, tuned=tuned)
    Phi17, Gamma17, w = linearize_along(heli, plan_x, plan_u, dt)
    n = plan_x.shape[0]
    Phi = np.broadcast_to(hover.Phi, (n, NFILTER, NFILTER)).copy()
    Phi[:, :NSTATES, :NSTATES] = Phi17
    Gamma = np.zeros((n, NFILTER, NINPUTS))
    Gamma[:, :NSTATES] = Gamma17
    C = np.concatenate([suite.jacobian(plan_x), np.zeros((n, len(suite.names), 3))], axis=-1)
    R, Q, pattern = hover.R, hover.Q, hover.pattern
    gains = np.zeros((n, NFILTER, R.shape[0]))
    posterior = np.empty((n, NFILTER, NFILTER))
    P = hover.prior[0]
    for k in range(n):
        fresh = pattern[k % pattern.shape[0]]
        Mk, P = _update_covariance(P, C[k][fresh], R[np.ix_(fresh, fresh)])
        posterior[k] = P
        gains[k][:, fresh] = Mk
        P = Phi[k] @ P @ Phi[k].T + Q
        P = 0.5 * (P + P.T)
    return PlanFilter(plan_x=plan_x, plan_u=plan_u, Phi=Phi, Gamma=Gamma, w=w, gains=gains,
                      posterior=posterior, pattern=pattern, suite=suite, dt=dt)


def run(filt, y, inputs, x0) -> np.ndarray:
    """A filter run offline over a record: the estimates (N + 1, 20) of a flight.

    Parameters
    ----------
    filt : KalmanFilter or PlanFilter
    y : (N + 1, p) array_like
        The measurements at the samples (:func:`r50lib.sensors.measure`: held between a
        channel's samples; only the new ones are used).
    inputs : (N, 4) array_like
        The inputs applied, rad (a flight's ``u``).
    x0 : (17,) array_like
        The state of the prior of the first sample (no gust).

    Returns
    -------
    numpy.ndarray
        ``[xhat; What]`` at each sample.
    """
    y = np.asarray(y, float)
    inputs = np.asarray(inputs, float)
    prior = filt.start(as_finite_array(x0, "x0", shape=(NSTATES,)))
    out = np.empty((y.shape[0], NFILTER))
    for k in range(y.shape[0]):
        out[k] = filt.update(k, prior, y[k])
        if k < inputs.shape[0]:
            prior = (filt.predict(out[k], inputs[k]) if isinstance(filt, KalmanFilter)
                     else filt.predict_at(k, out[k], inputs[k]))
    return out


def error_table(states, estimates, posterior=None, *, skip: int = 0) -> pd.DataFrame:
    """The error of an estimate, per state.

    Parameters
    ----------
    states : (N + 1, 17) array_like
        The truth.
    estimates : (N + 1, 17 or 20) array_like
        Its estimate (the gust columns, if any, are left out); heading errors wrapped.
    posterior : (period or N + 1, 20, 20) array_like, optional
        The filter's posterior covariance (per phase, or per sample): its predicted
        standard deviation is averaged (RMS) beside the measured error.
    skip : int
        Leave out the first ``skip`` samples (the filter settling from its prior).

    Returns
    -------
    pandas.DataFrame
        Index the 17 states; ``rms`` and ``max_abs`` (state units) and, given the
        covariance, ``predicted`` (the filter's RMS standard deviation).
    """
    error = np.asarray(estimates, float)[:, :NSTATES] - np.asarray(states, float)
    psi = NL_STATE_NAMES.index("psi")
    error[:, psi] = wrap_angle(error[:, psi])
    error = error[skip:]
    table = pd.DataFrame({"rms": np.sqrt(np.mean(error ** 2, axis=0)),
                          "max_abs": np.abs(error).max(axis=0)},
                         index=pd.Index(NL_STATE_NAMES, name="state"))
    if posterior is not None:
        P = np.asarray(posterior, float)[..., :NSTATES, :NSTATES]
        table["predicted"] = np.sqrt(np.mean(np.diagonal(P, axis1=-2, axis2=-1), axis=0))
    return table
