r"""Output feedback: a controller of the truth model driven by the Kalman filter's estimate (LQG).

One concept: the estimator in the loop.

:func:`lqg` wraps a full-state controller of :mod:`r50lib.controller` -- the flight-worthy
tracker (:func:`r50lib.tracker.tracker`) or the paper's law
(:func:`r50lib.controller.paper_law`) -- with the sensors of :mod:`r50lib.sensors` and the
Kalman filter of :mod:`r50lib.estimation`. At each sample ``t_k`` the controller

1. measures the truth model's state ``x_k`` through the suite
   (:class:`r50lib.sensors.Measurement`: seeded noise and biases, each channel held
   between its own samples): ``y_k``; it never reads ``x_k`` otherwise;
2. updates the filter, ``xhat_k = xhat_k^- + M_j (y_k - h(xhat_k^-))`` (phase ``j`` of the
   sampling pattern; ``xhat_0^-`` hover at the reference's start);
3. asks the wrapped controller for ``u_k`` at ``xhat_k`` instead of ``x_k``: the
   tracker's regulator (and its integral of the position error) or the paper's law (and
   its integral of ``u, v, w``) is fed the estimate;
4. predicts ``xhat_k+1^- = Phi xhat_k + Gamma u_k`` with the input it applied (the
   position by the exact kinematics, :class:`r50lib.estimation.KalmanFilter`).

It keeps the interface of every controller (``reset``, ``ctl(t, x)``, ``export``;
:func:`r50lib.flight.fly` flies it, :func:`r50lib.robustness.monte_carlo` flies it on
drawn aircraft, one noise record per aircraft), and its file holds the wrapped
controller's file, the filter's gains and the sensors, so :func:`r50lib.controller.load`
reads it back with identical outputs (the same seed gives the same noise).

The separation principle says that, on the linear design model without bounds, the
loop's poles are the regulator's and the filter's: :meth:`LQG.sampled_loop` builds that
loop (plant, filter, the controller's integrators) on the linearization of any model,
so that its spectral radius (:meth:`LQG.loop_radius`) checks it, and checks what the
principle does not promise: the loop on an aircraft other than the filter's model.
"""

from __future__ import annotations

import copy
import importlib

import numpy as np

from . import metrics
from ._validation import as_choice, as_finite_array, as_instance
from .controller import KINDS, Controller, PaperLaw
from .discretize import zoh_stack
from .estimation import GUST_AIRSPEED, KINEMATICS, NFILTER, KalmanFilter, kalman
from .frames import UP
from .model import NINPUTS, STATE_INDEX, VELOCITY_INDEX
from .nonlinear import NSTATES, POSITION_INDEX, R50
from .sensors import CHANNELS, Measurement, Suite
from .tracker import Tracker

__all__ = ["LQG", "lqg"]

_SUITE_KEYS = ("grade", "names", "noise", "bias", "rate_hz", "sensors", "basis", "notes")
_FILTER_KEYS = ("Phi", "Gamma", "C", "Q", "R", "gains", "pattern", "x_trim", "u_trim",
                "kinematics")


class LQG(Controller):
    """A full-state controller fed the Kalman filter's estimate (module docstring); see
    :func:`lqg`.

    Attributes
    ----------
    inner : r50lib.tracker.Tracker or r50lib.controller.PaperLaw
        The wrapped controller (its own clock runs with this one's).
    filter : r50lib.estimation.KalmanFilter
    suite : r50lib.sensors.Suite
    seed : int
        Of the sensor noise and biases (:class:`r50lib.sensors.Measurement`).
    x0 : (17,) numpy.ndarray
        The filter's prior at the first sample.
    estimate : numpy.ndarray or None
        The filter's estimate of the last sample, ``[xhat_k; What_k]`` (..., 20): the 17
        states and the gust (:data:`r50lib.estimation.GUST_NAMES`).
    """

    kind = "lqg"
    keys = ("inner", "sensors", "filter", "seed", "x0", "law", "reference_position")

    def __init__(self, inner, filt: KalmanFilter, seed: int, x0, label: str):
        super().__init__(inner.dt, inner.t0, inner.heading, inner.lower, inner.upper, label,
                         inner.reference_position)
        self.inner = inner
        self.filter = filt
        self.suite = filt.suite
        self.seed = int(seed)
        self.x0 = np.asarray(x0, float)
        self.gains = filt.gains
        self.measurement = Measurement(self.suite, self.dt, self.seed)
        self.estimate = None
        self._prior = None

    @property
    def design(self):
        """The wrapped paper's law's design (None for the tracker or a loaded file)."""
        return getattr(self.inner, "design", None)

    @property
    def bounds(self):
        """The wrapped controller's bounds (``"saturate"`` for the saturated paper's law)."""
        return getattr(self.inner, "bounds", None)

    def _details(self) -> list[str]:
        """The wrapped controller's kind, the sensor grade and the seed."""
        return [type(self.inner).__name__, f"{self.suite.grade} sensors",
                f"period {self.filter.period}", f"seed {self.seed}"]

    def __copy__(self):
        twin = LQG(copy.copy(self.inner), self.filter, self.seed, self.x0, self.label)
        twin.measurement.first = self.measurement.first
        return twin

    def reset(self, first: int | None = None) -> None:
        """Back before the first sample; ``first``: the batch index of the first row of the
        flights to come (its noise, :class:`r50lib.sensors.Measurement`)."""
        super().reset()
        self.inner.reset()
        self.measurement.reset(first)
        self.estimate = None
        self._prior = None

    def __call__(self, t, x):
        k = self._sample(t)
        y, _ = self.measurement(k, x)
        if k == 0:
            prior = self.filter.start(np.broadcast_to(self.x0, np.shape(x)))
        else:
            prior = self._prior
        zhat = self.filter.update(k, prior, y)
        u = self.inner(t, zhat[..., :NSTATES])
        self._prior = self.filter.predict(zhat, u)
        self.estimate = zhat
        return u

    # ----------------------------------------------------------------- the linear loop

    def _points(self, heli: R50):
        """The operating points of the loop: the tracker's schedule points (trims of
        ``heli``) or hover, with the gains there."""
        if isinstance(self.inner, Tracker):
            i, j = self.inner._used_points()
            expand = (i.size,) + (1,) * len(heli.batch_shape)
            velocity = np.stack([self.inner.grid_forward[i], self.inner.grid_right[j],
                                 np.zeros(i.size)], axis=-1).reshape(expand + (3,))
            trims = heli.trim(velocity, 0.0)
            return trims.x, trims.u, self.inner.gains[i, j].reshape(expand + (NINPUTS, NSTATES + 3))
        return (np.zeros(heli.batch_shape + (NSTATES,))[None], np.zeros(heli.batch_shape + (NINPUTS,))[None],
                None)

    def sampled_loop(self, heli: R50) -> np.ndarray:
        """The loop with the filter over one period of the sampling pattern, linearized.

        At each operating point (the tracker's :attr:`~r50lib.tracker.Tracker.schedule_points`,
        as :meth:`r50lib.tracker.Tracker.sampled_loops`, or hover for the paper's law):
        the plant is ``heli``'s Jacobian at its trim there sampled at ``dt``, measured
        through the suite's Jacobian at the trim (:meth:`r50lib.sensors.Suite.jacobian`,
        noise-free); the filter is this controller's (its nominal model, its gains); the
        controller's law is the wrapped one's, unsaturated and without the tracker's error
        limit; the filter's prediction is its linear one (``Phi``: the exact kinematics of
        the position rows, linearized, differ from it by the ``u theta`` terms only). The
        loop's state is ``[x; xi; zhat^-]`` (tracker: 17 + 3 + 20, the filter's prior with
        the gust) or ``[x; zhat^-; p; v^-]`` (the paper's law: its position integral and
        the last velocity estimate, 17 + 20 + 3 + 3), and the map is the product of the
        period's steps. The paper's law never reads the inertial position: a shift of the
        aircraft and of the filter's position together is no motion of the loop, so its
        loop is returned in the coordinates ``[x; zhat^- - x; p; v^-]`` without the
        plant's N, E, D (which decouple there with three eigenvalues 1), 40 states.

        Parameters
        ----------
        heli : R50
            One model or a batch (:meth:`r50lib.nonlinear.R50.scaled`).

        Returns
        -------
        numpy.ndarray
            ``(G,) + heli.batch_shape + (n, n)``: the state after a period from the state
            before it, about the trim.
        """
        xs, us, gains = self._points(heli)
        A, B = heli.jacobian(xs, us)
        shape = A.shape[:-2]
        Phi, Gamma = zoh_stack(A.reshape(-1, NSTATES, NSTATES), B.reshape(-1, NSTATES, NINPUTS),
                               self.dt)
        Phi, Gamma = Phi.reshape(A.shape), Gamma.reshape(B.shape)
        H = self.suite.jacobian(xs)                         # (..., p, 17)
        f = self.filter
        tracker = isinstance(self.inner, Tracker)
        n = NSTATES + (3 + NFILTER if tracker else NFILTER + 6)
        loop = np.broadcast_to(np.eye(n), shape + (n, n)).copy()
        prior = slice(n - NFILTER, n) if tracker else slice(NSTATES, NSTATES + NFILTER)
        plant = np.eye(NSTATES, n)
        for j in range(f.period):
            M = f.gains[j]
            step = np.zeros(shape + (n, n))
            # The estimate [xhat; What] = (I - M C) prior + M H x, as rows over the loop state.
            zhat = np.zeros(shape + (NFILTER, n))
            zhat[..., :NSTATES] = M @ H
            zhat[..., prior] = np.eye(NFILTER) - M @ f.C
            xhat = zhat[..., :NSTATES, :]
            if tracker:
                K = gains                                    # (..., 4, 20)
                u = -(K[..., :NSTATES] @ xhat)
                u[..., NSTATES:NSTATES + 3] -= K[..., NSTATES:]
                xi = np.zeros(shape + (3, n))
                xi[..., :, NSTATES:NSTATES + 3] = np.eye(3)
                step[..., NSTATES:NSTATES + 3, :] = xi + self.dt * xhat[..., POSITION_INDEX, :]
            else:
                p_old = slice(NSTATES + NFILTER, NSTATES + NFILTER + 3)
                v_old = slice(NSTATES + NFILTER + 3, n)
                v = xhat[..., list(VELOCITY_INDEX), :]
                p = 0.5 * self.dt * v
                p[..., :, p_old] += np.eye(3)
                p[..., :, v_old] += 0.5 * self.dt * np.eye(3)
                u = self.inner._ke @ p - self.inner._kx @ xhat[..., :14, :]
                step[..., p_old, :] = p
                step[..., v_old, :] = v
            step[..., :NSTATES, :] = Phi @ plant + Gamma @ u
            step[..., prior, :] = f.Phi @ zhat + f.Gamma @ u
            loop = step @ loop
        if tracker:
            return loop
        # The paper's law never reads N, E, D: shifting the aircraft and the filter's
        # position by a constant leaves the loop as it was. In the coordinates
        # [x; zhat^- - x; p; v^-] the plant's N, E, D decouple (three eigenvalues 1); drop them.
        T = np.eye(n)
        T[prior, :NSTATES] = -np.eye(NFILTER, NSTATES)
        Tinv = np.eye(n)
        Tinv[prior, :NSTATES] = np.eye(NFILTER, NSTATES)
        moved = T @ loop @ Tinv
        keep = [i for i in range(n) if i not in range(14, NSTATES)]
        return moved[..., keep, :][..., :, keep]

    def loop_radius(self, heli: R50) -> np.ndarray:
        """The spectral radius per sample of :meth:`sampled_loop` (the radius over a period
        to the power ``1 / period``), largest over the operating points, of shape
        ``heli.batch_shape`` (below 1: the loop with the filter is stable at ``dt``)."""
        radius = metrics.spectral_radius(self.sampled_loop(heli)) ** (1.0 / self.filter.period)
        return radius.max(axis=0)

    # ----------------------------------------------------------------- the file

    def _to_dict(self) -> dict:
        s, f = self.suite, self.filter
        return {**self._common(), "inner": self.inner._to_dict(),
                "sensors": {"grade": s.grade, "names": list(s.names), "noise": s.noise.tolist(),
                            "bias": s.bias.tolist(), "rate_hz": s.rate_hz.tolist(),
                            "sensors": list(s.sensors), "basis": list(s.basis),
                            "notes": list(s.notes)},
                "filter": {"kinematics": f.kinematics,
                           **{k: (getattr(f, k).astype(int) if k == "pattern" else getattr(f, k)).tolist()
                              for k in _FILTER_KEYS if k != "kinematics"}},
                "seed": self.seed, "x0": self.x0.tolist(),
                "law": "y_k = sensors(x_k) (noise seeded by seed, each channel held between its "
                       "samples); xhat_k = prior_k + gains[k mod period] (y_k - h(prior_k)), the "
                       "heading innovation wrapped; u_k = inner(t_k, xhat_k); prior_k+1 = x_trim + "
                       "Phi (xhat_k - x_trim) + Gamma (u_k - u_trim); prior_0 = x0",
                "reference_position": self.reference_position.tolist()}

    @classmethod
    def _from_dict(cls, d) -> LQG:
        c = cls._checked_common(d)
        inner_d = d["inner"]
        if not isinstance(inner_d, dict) or inner_d.get("kind") not in ("tracker", "paper_law"):
            raise ValueError("inner must be the file of a tracker or a paper_law controller")
        module, name = KINDS[inner_d["kind"]].split(":")
        inner_cls = getattr(importlib.import_module(module), name)
        keys = Controller.COMMON_KEYS + inner_cls.keys
        if sorted(inner_d) != sorted(keys):
            raise ValueError(f"inner must have the keys {list(keys)}")
        inner = inner_cls._from_dict(inner_d)
        if inner.steps != c["steps"] or inner.dt != c["dt"]:
            raise ValueError("inner must have this controller's steps and dt")
        sd = cls._mapping(d, "sensors", _SUITE_KEYS)
        names = sd["names"]
        if (not isinstance(names, list) or not names or any(n not in CHANNELS for n in names)
                or len(set(names)) != len(names)):
            raise ValueError(f"sensors['names'] must be distinct channels of {list(CHANNELS)}")
        p = len(names)
        noise = as_finite_array(sd["noise"], "sensors['noise']", shape=(p,))
        bias = as_finite_array(sd["bias"], "sensors['bias']", shape=(p,))
        rate = as_finite_array(sd["rate_hz"], "sensors['rate_hz']", shape=(p,))
        if np.any(noise <= 0) or np.any(bias < 0) or np.any(rate <= 0):
            raise ValueError("sensors: noise and rate_hz must be > 0 and bias >= 0")
        text = {k: sd[k] for k in ("sensors", "basis", "notes")}
        for k, v in text.items():
            if not isinstance(v, list) or len(v) != p or not all(isinstance(s, str) for s in v):
                raise ValueError(f"sensors[{k!r}] must be {p} strings")
        suite = Suite(grade=as_instance(sd["grade"], "sensors['grade']", str, "a string"),
                      names=tuple(names), noise=noise, bias=bias, rate_hz=rate,
                      sensors=tuple(text["sensors"]), basis=tuple(text["basis"]),
                      notes=tuple(text["notes"]), path=None)
        pattern = suite.fresh(c["dt"])
        fd = cls._mapping(d, "filter", _FILTER_KEYS)
        period = pattern.shape[0]
        nf = NFILTER
        shapes = {"Phi": (nf, nf), "Gamma": (nf, NINPUTS), "C": (p, nf), "Q": (nf, nf),
                  "R": (p, p), "gains": (period, nf, p), "pattern": (period, p),
                  "x_trim": (nf,), "u_trim": (NINPUTS,)}
        arrays = {k: as_finite_array(fd[k], f"filter[{k!r}]", shape=shapes[k]) for k in shapes}
        if not np.array_equal(arrays["pattern"].astype(bool), pattern):
            raise ValueError("filter['pattern'] must be the sensors' sampling pattern at dt")
        if not np.array_equal(arrays["C"][:, :NSTATES], suite.matrix()) or arrays["C"][:, NSTATES:].any():
            raise ValueError("filter['C'] must be the sensors' measurement matrix at hover")
        unknown = np.full((period, nf, nf), np.nan)     # not in the file
        filt = KalmanFilter(Phi=arrays["Phi"], Gamma=arrays["Gamma"], C=arrays["C"],
                            Q=arrays["Q"], R=arrays["R"], gains=arrays["gains"], prior=unknown,
                            posterior=unknown.copy(), pattern=pattern, dt=c["dt"], suite=suite,
                            x_trim=arrays["x_trim"], u_trim=arrays["u_trim"],
                            kinematics=as_choice(fd["kinematics"], "filter['kinematics']", KINEMATICS))
        seed = as_instance(d["seed"], "seed", int, "an integer >= 0")
        if seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed}")
        as_instance(d["law"], "law", str, "a string")
        ref = as_finite_array(d["reference_position"], "reference_position", shape=(c["steps"], 3))
        if not np.array_equal(ref, inner.reference_position):
            raise ValueError("reference_position must be the inner controller's")
        return cls(inner, filt, seed, as_finite_array(d["x0"], "x0", shape=(NSTATES,)), c["label"])


def lqg(controller, suite: Suite, *, seed: int = 0, heli: R50 | None = None, intensity="light",
        airspeed=GUST_AIRSPEED, tuned=None, kinematics="exact", x0=None,
        label: str | None = None) -> LQG:
    """A controller of the truth model fed the Kalman filter's estimate (module docstring).

    Parameters
    ----------
    controller : r50lib.tracker.Tracker or r50lib.controller.PaperLaw
        Designed on the full state (:func:`r50lib.tracker.tracker`,
        :func:`r50lib.controller.paper_law`).
    suite : r50lib.sensors.Suite
        :func:`r50lib.sensors.load`; every channel's rate must divide the controller's.
    seed : int
        >= 0, of the sensor noise and biases.
    heli : R50, optional
        The nominal model of the filter; default ``R50()``.
    intensity, airspeed, tuned
        The filter's process noise (:func:`r50lib.estimation.process_noise`).
    kinematics : {"exact", "linear"}
        The filter's position prediction (:func:`r50lib.estimation.kalman`).
    x0 : (17,) array_like, optional
        The filter's prior at the first sample; default hover at the reference's start
        with the controller's first heading (:func:`r50lib.controller.hover_start`, as
        :func:`r50lib.flight.fly` starts).
    label : str, optional

    Returns
    -------
    LQG

    Raises
    ------
    ValueError
        Before any work: a controller of another kind, a suite whose rates the
        controller's ``dt`` does not accept, a bad seed or ``x0``.
    """
    as_instance(controller, "controller", (Tracker, PaperLaw),
                "an r50lib.tracker.Tracker or r50lib.controller.PaperLaw")
    as_instance(suite, "suite", Suite, "a r50lib.sensors.Suite")
    as_instance(seed, "seed", int, "an integer >= 0")
    if seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed}")
    suite.periods(controller.dt)
    if x0 is None:
        x0 = np.zeros(NSTATES)
        x0[POSITION_INDEX] = controller.reference_position[0] * UP
        x0[STATE_INDEX["psi"]] = controller.heading[0]
    else:
        x0 = as_finite_array(x0, "x0", shape=(NSTATES,))
    inner = copy.copy(controller)
    filt = kalman(suite, controller.dt, heli=heli, intensity=intensity, airspeed=airspeed,
                  tuned=tuned, kinematics=kinematics)
    name = label or f"LQG: {controller.label} on {suite.grade} sensors"
    return LQG(inner, filt, seed, x0, name)

