"""Sampled-data simulation of the tracking loop, paper Section 4.

The paper simulates its controller in Matlab without saying how. Here the loop is
what an onboard computer does: every ``dt`` seconds it reads the state, computes the
control of eq. (33) (optionally clipped to eqs. 45-48 by the logic of eq. 56) and holds
it until the next sample. The plant between samples is integrated exactly (zero-order
hold via the matrix exponential, :func:`r50lib.discretize.zoh`).

A moving reference breaks the paper's assumption ``x_ref_dot = 0`` of eq. (36), so
the error state is not integrated as ``-eta [u, v, w]``: the simulation integrates the
position (eqs. 38-39) and feeds ``e = eta (r(t) - position)`` to the gain (NOTES
section 4). With ``z = [position; x]`` (17 states, :func:`r50lib.tracking.
position_augmented`):

.. math::

    x_{aug,k} = M z_k + c_k, \\quad M = \\mathrm{blockdiag}(-\\eta I_3, I_{14}), \\quad
    c_k = [\\eta\\, r_k; 0],

    u_k = -K x_{aug,k} \\;(\\text{clipped when } \\texttt{bounds="saturate"}), \\qquad
    z_{k+1} = \\Phi z_k + \\Gamma u_k,

from ``z_0 = 0`` (hover at the origin). Results are reported in the local horizon
frame by eqs. (57)-(58) with erratum 8 (:mod:`r50lib.frames`); the rules that judge a
run (divergence, spectral radius, stability, the Table 2 MSE) are those of
:mod:`r50lib.metrics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import metrics
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance, check_memory
from .discretize import zoh
from .frames import LOCAL_NAMES
from .limits import to_bounds
from .model import INPUT_NAMES, STATE_NAMES
from .tracking import ERROR_NAMES, TrackingDesign, position_augmented
from .trajectories import Reference

__all__ = ["BOUNDS", "FLOATS_PER_SAMPLE", "Simulation", "closed_loop", "loop_matrices", "simulate",
           "spectral_radius"]

#: Accepted values of ``bounds`` in :func:`simulate`: no limit, or eq. (56) with p = K x.
BOUNDS = (None, "saturate")
#: float64 values a run of :func:`simulate` and the measures of its result hold per
#: sample at their peak: the resampled reference (7), the loop's offsets and
#: feed-forward (17 + 4), states and inputs (17 + 4), the result's error, local position
#: and velocity (9) and what the metrics derive from them (about 16); 74 measured with
#: tracemalloc at dt = 0.01 s. :func:`simulate` refuses a dt whose run would not fit in
#: memory (:func:`r50lib._validation.check_memory`).
FLOATS_PER_SAMPLE = 74

_POSITION_NAMES = ("x_pos", "y_pos", "z_pos")


def closed_loop(Phi, Gamma, K, M, offsets, *, z0=None, lower=None, upper=None):
    """Run the discrete loop ``u_k = -K (M z_k + c_k)``, ``z_{k+1} = Phi z_k + Gamma u_k``.

    This is the core of :func:`simulate`, written for any plant so that it can be
    checked on a system whose response is known in closed form.

    Parameters
    ----------
    Phi : (n, n) array_like
        Discrete state matrix.
    Gamma : (n, m) array_like
        Discrete input matrix.
    K : (m, p) array_like
        Feedback gain on the controller state ``M z + c``.
    M : (p, n) array_like
        Map from plant state to controller state.
    offsets : (N, p) array_like
        ``c_k`` for k = 0..N-1; N >= 1 is the number of steps.
    z0 : (n,) array_like, optional
        Initial state; zero by default.
    lower, upper : (m,) array_like, optional
        Clip each input to ``[lower, upper]`` (eq. 56). Give both or neither.

    Returns
    -------
    z : (N + 1, n) numpy.ndarray
        States at k = 0..N.
    u : (N, m) numpy.ndarray
        Inputs held over ``[k dt, (k+1) dt)``, k = 0..N-1.
    """
    Phi = as_finite_array(Phi, "Phi", ndim=2)
    n = Phi.shape[0]
    if Phi.shape != (n, n):
        raise ValueError(f"Phi must be square, got shape {Phi.shape}")
    Gamma = as_finite_array(Gamma, "Gamma", ndim=2, shape=(n, None))
    m = Gamma.shape[1]
    K = as_finite_array(K, "K", ndim=2, shape=(m, None))
    p = K.shape[1]
    M = as_finite_array(M, "M", shape=(p, n))
    offsets = as_finite_array(offsets, "offsets", shape=(None, p))
    steps = offsets.shape[0]
    if steps < 1:
        raise ValueError("offsets must have at least one row (one step)")
    z0 = np.zeros(n) if z0 is None else as_finite_array(z0, "z0", shape=(n,))
    if (lower is None) != (upper is None):
        raise ValueError("lower and upper must be given together")
    clip = lower is not None
    if clip:
        lower = as_finite_array(lower, "lower", shape=(m,))
        upper = as_finite_array(upper, "upper", shape=(m,))
        if np.any(lower > upper):
            raise ValueError("lower must be <= upper for every input")
    gain = K @ M
    feedforward = -(offsets @ K.T)
    z = np.empty((steps + 1, n))
    u = np.empty((steps, m))
    z[0] = z0
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run is a result
        for k in range(steps):
            uk = feedforward[k] - gain @ z[k]
            if clip:
                np.clip(uk, lower, upper, out=uk)
            u[k] = uk
            z[k + 1] = Phi @ z[k] + Gamma @ uk
    return z, u


def loop_matrices(design: TrackingDesign, dt) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gamma, M)`` of the sampled-data tracking loop of :func:`simulate`.

    Parameters
    ----------
    design : TrackingDesign
    dt : float
        Sample period in s, > 0.

    Returns
    -------
    Phi : (17, 17) numpy.ndarray
        ZOH state matrix of ``z = [position; x]`` (eqs. 38-39 with eq. 14).
    Gamma : (17, 4) numpy.ndarray
        ZOH input matrix.
    M : (17, 17) numpy.ndarray
        ``blockdiag(-eta I_3, I_14)``: ``x_aug = M z + [eta r; 0]``.
    """
    as_instance(design, "design", TrackingDesign, "a TrackingDesign (r50lib.tracking.design)")
    dt = as_finite_float(dt, "dt", positive=True)
    A_p, B_p = position_augmented(design.plant)
    Phi, Gamma = zoh(A_p, B_p, dt)
    M = np.eye(A_p.shape[0])
    M[:3, :3] *= -design.eta
    return Phi, Gamma, M


def _radius(Phi, Gamma, K, M) -> float:
    return float(metrics.spectral_radius(Phi - Gamma @ K @ M))


def spectral_radius(design: TrackingDesign, dt) -> float:
    """Spectral radius of the sampled-data closed loop ``Phi - Gamma K M`` at step ``dt``
    (:func:`r50lib.metrics.spectral_radius`).

    Below 1 the loop of :func:`simulate` (unbounded) is stable at this sample period;
    an aggressive continuous design can be unstable once sampled.
    """
    Phi, Gamma, M = loop_matrices(design, dt)
    return _radius(Phi, Gamma, design.K, M)


@dataclass(frozen=True, kw_only=True, repr=False)
class Simulation(metrics.Run):
    """One simulated flight of the sampled linear loop along a reference (Section 4).

    A :class:`r50lib.metrics.Run`: its fields ``t``, ``u``, ``reference``, ``design``,
    ``bounds``, ``lower``, ``upper``, ``spectral_radius`` and its views of the flight
    (``error``, ``local_position``, ``local_velocity``, ``inertial_position``,
    ``body_position``, ``body_velocity``, ``x_aug``) and verdicts (``divergence_time``,
    ``diverged``, ``stable``, ``mse``, Table 2 in the local frame by default) are the
    run record's. Sample k is at ``t[k]``, k = 0..N; the input ``u[k]`` is held from
    ``t[k]`` to ``t[k+1]``.

    Attributes
    ----------
    x : (N + 1, 14) numpy.ndarray
        Model states (:data:`r50lib.model.STATE_NAMES`), ft/s, rad/s, rad.
    position : (N + 1, 3) numpy.ndarray
        Integral of (u, v, w), eqs. (38)-(39), in ft (z down).
    design : TrackingDesign
        The design whose weights define the cost (eq. 44).
    bounds : {None, "saturate"} or str
        How the inputs were bounded; other methods (e.g. a bounded optimum) name
        themselves.
    spectral_radius : float
        Spectral radius of the discrete closed loop ``Phi - Gamma K M`` (< 1: the
        sampled-data linear loop is stable); NaN when the run is not a fixed
        linear feedback.
    """

    x: np.ndarray
    position: np.ndarray

    @classmethod
    def from_states(cls, design: TrackingDesign, reference: Reference, z, u, *,
                    bounds: str | None = None, limits=None,
                    spectral_radius: float = float("nan")) -> Simulation:
        """Assemble a result from the position-augmented states and inputs.

        For any method that produces ``z = [position; x]`` and ``u`` on the grid of
        ``reference`` (the bounded optimum, MPC, ...), so that metrics and plots
        treat every method alike.

        Parameters
        ----------
        design : TrackingDesign
        reference : Reference
            On the simulation grid: N + 1 samples.
        z : (N + 1, 17) array_like
            ``[position (ft, z down); x]`` at each sample.
        u : (N, 4) array_like
            Inputs in rad.
        bounds : str or None
            Label of how the inputs were bounded.
        limits : optional
            Input limits in degrees, as accepted by :func:`r50lib.limits.to_bounds`.
        spectral_radius : float, optional
            See the class attributes.

        Non-finite values are kept: a diverged run is a result, not an error.
        """
        as_instance(design, "design", TrackingDesign, "a TrackingDesign")
        as_instance(reference, "reference", Reference, "a Reference")
        n = reference.t.size
        nx, nu = len(STATE_NAMES), len(INPUT_NAMES)
        z = np.asarray(z, dtype=float)
        u = np.asarray(u, dtype=float)
        for name, arr, shape in (("z", z, (n, 3 + nx)), ("u", u, (n - 1, nu))):
            if arr.shape != shape:
                raise ValueError(f"{name} must have shape {shape} (the reference has {n} "
                                 f"samples), got {arr.shape}")
        lower, upper = to_bounds(limits)
        return cls(t=reference.t, x=z[:, 3:], u=u, position=z[:, :3], reference=reference,
                   design=design, bounds=bounds, lower=lower, upper=upper,
                   spectral_radius=float(spectral_radius))

    def _integrated_states(self) -> np.ndarray:
        """``z = [position; x]``, the 17 states the loop integrated."""
        return np.hstack([self.position, self.x])

    def _signals(self) -> list[tuple[tuple[str, ...], np.ndarray]]:
        """Columns of :meth:`to_frame`: the error states, the 14 states, the
        body-integrated position, the inputs in rad, N, E, A, V_N, V_E, V_A and the
        reference as ``<name>_ref``."""
        return [(ERROR_NAMES, self.error), (STATE_NAMES, self.x), (_POSITION_NAMES, self.position),
                self._held_inputs(), (LOCAL_NAMES[:3], self.local_position),
                (LOCAL_NAMES[3:], self.local_velocity), self._reference_signals()]


def simulate(design: TrackingDesign, reference: Reference, dt=0.01, bounds=None,
             limits=None) -> Simulation:
    """Fly the LQR tracking law of eq. (33) along a reference.

    Parameters
    ----------
    design : TrackingDesign
        From :func:`r50lib.tracking.design`.
    reference : Reference
        Resampled to ``t_0 + k dt``, k = 0..N (linear interpolation).
    dt : float, optional
        Controller sample period in s, ``0 < dt <= reference.duration``; default
        0.01 (100 Hz).
    bounds : {None, "saturate"}, optional
        ``None``: the unbounded law. ``"saturate"``: each input clipped to its limit,
        i.e. eq. (56) with the costate replaced by ``p = P x_aug`` (the unbounded
        solution clipped, which the paper warns is not the bounded optimum; NOTES
        erratum 10).
    limits : optional
        Limits in degrees for :func:`r50lib.limits.to_bounds`; default eqs. (45)-(48).
        Used to clip when ``bounds="saturate"`` and by the metrics in any case.

    Returns
    -------
    Simulation
        With the spectral radius of ``Phi - Gamma K M``: an aggressive continuous
        design can be unstable once sampled.

    Raises
    ------
    TypeError
        For a design or reference of the wrong type.
    ValueError
        For an argument out of range, or a ``dt`` so small that the run would not fit
        in memory (estimated from :data:`FLOATS_PER_SAMPLE`, before anything is
        allocated).
    """
    as_instance(reference, "reference", Reference, "a Reference")
    as_choice(bounds, "bounds", BOUNDS)
    lower, upper = to_bounds(limits)
    Phi, Gamma, M = loop_matrices(design, dt)
    check_memory(8.0 * FLOATS_PER_SAMPLE * reference.samples(dt), "dt", float(dt))
    ref = reference.resample(dt)
    offsets = np.zeros((ref.t.size - 1, M.shape[0]))
    offsets[:, :3] = design.eta * ref.xyz[:-1]
    clip = {"lower": lower, "upper": upper} if bounds == "saturate" else {}
    z, u = closed_loop(Phi, Gamma, design.K, M, offsets, **clip)
    return Simulation.from_states(design, ref, z, u, bounds=bounds, limits=limits,
                                  spectral_radius=_radius(Phi, Gamma, design.K, M))
