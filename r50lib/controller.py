"""The controllers of the truth model: their interface, JSON files, and the paper's law.

Every controller is flown on the quasi-nonlinear R-50 (:mod:`r50lib.nonlinear`) by
:func:`r50lib.flight.fly` and judged in the inertial frame; its design model is a
different, linear one.

**The controller interface.** A controller is any object with

- ``dt`` (s): its sample period; :func:`r50lib.flight.fly` refuses a different one.
- ``t0`` (s) and ``steps``: it is planned for the samples ``t0 + k dt``, ``k < steps``.
- ``heading`` ((steps,) rad): its heading reference (for the heading error).
- ``lower``, ``upper`` ((4,) rad): the bounds it keeps its inputs within (eqs. 45-48),
  used by the metrics; ``label``: a name for tables and figures.
- ``reference_position`` ((steps, 3) ft, optional): the reference it is planned for,
  N, E, A at its samples; :func:`r50lib.flight.fly` refuses to fly it along another
  (without it, only the time span is compared).
- ``reset()``: forget the flight so far (integrators, sample counter).
- ``__call__(t, x) -> u``: ``x`` of shape (17,) or (S, 17) (:data:`r50lib.nonlinear.
  NL_STATE_NAMES`; S flights at once, one integrator per row), ``t`` the next sample
  time (k = 0 after ``reset()``, then 1, 2, ...); returns (4,) or (S, 4) in rad.
- ``export(path, overwrite=False)``: everything it uses, as JSON that :func:`load`
  (or another program) reads back into a controller with identical outputs.

:class:`Controller` is the base the controllers of r50lib share (the sample clock,
the bounds, the JSON file). Each subclass has a ``kind``, written in its file, by which
:func:`load` finds the class again: the classes of :mod:`r50lib.tracker` and
:mod:`r50lib.mpc_tracker` are known to :func:`load` once their module is imported
(:mod:`r50lib.flight` imports them all).

**The paper's law** (:func:`paper_law`), a :class:`r50lib.tracking.TrackingDesign`
adapted to the 17-state: ``u = -K [eta (r - position); x]`` (eq. 33) with ``position``
the integral of the body velocities ``u, v, w`` (eqs. 38-39), which the controller
integrates itself (trapezoidal rule over its samples, from the measured N, E, D at the
first sample): that is what the paper's law compares with the reference, not where
the helicopter is. Unbounded for Cases 1-2, clamped to eqs. (45)-(48) by eq. (56)
with ``p = K x`` for Cases 3-4. The paper's bounded optimum is an open-loop plan on
the design model (:func:`r50lib.bounded.optimal`), not a feedback law: it is not
flown here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import metrics
from ._validation import as_choice, as_finite_float
from .discretize import zoh_stack
from .limits import to_bounds
from .model import INPUT_NAMES, STATE_NAMES
from .nonlinear import NL_STATE_NAMES, R50
from .tracking import AUG_STATE_NAMES, TrackingDesign
from .trajectories import Reference

__all__ = ["Controller", "PaperLaw", "hover_start", "paper_law", "load"]

_NX, _NU = len(NL_STATE_NAMES), len(INPUT_NAMES)
_VEL = [STATE_NAMES.index(s) for s in ("u", "v", "w")]
_IPSI = STATE_NAMES.index("psi")
_POS = slice(14, 17)
_UP = np.array([1.0, 1.0, -1.0])
_FORMAT = "r50lib.flight/1"
_UNITS = {"t": "s", "dt": "s", "states": "ft, ft/s, rad, rad/s (N, E, D in ft, D down)",
          "inputs": "rad", "integrals": "ft s", "gain": "rad per state unit"}
#: The controller classes by ``kind`` (filled by :meth:`Controller.__init_subclass__`).
_KINDS: dict[str, type] = {}


def hover_start(reference: Reference, heading=0.0) -> np.ndarray:
    """The default initial state: hovering at the reference's first point (17,)."""
    x0 = np.zeros(_NX)
    x0[_POS] = reference.position[0] * _UP
    x0[_IPSI] = as_finite_float(heading, "heading")
    return x0


class Controller:
    """What the controllers share: the sample clock, bounds, export (module docstring).

    A subclass sets ``kind`` (the name :func:`load` reads back, registered here) and
    implements ``__call__``, ``_to_dict`` and the classmethod ``_from_dict``.
    """

    kind = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.kind:
            _KINDS[cls.kind] = cls

    def __init__(self, dt, t0, heading, lower, upper, label, reference_position):
        self.reference_position = np.asarray(reference_position, float)
        self.dt = float(dt)
        self.t0 = float(t0)
        self.steps = self.reference_position.shape[0]
        self.heading = np.asarray(heading, float)
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.label = str(label)
        self._next = 0

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self._next = 0

    def _sample(self, t) -> int:
        k = int(round((float(t) - self.t0) / self.dt))
        if k != self._next or abs(self.t0 + k * self.dt - float(t)) > 1e-6 * self.dt:
            raise ValueError(f"t: the controller expects its next sample t = "
                             f"{self.t0 + self._next * self.dt:.6g} s (k = {self._next}), got "
                             f"{float(t):.6g} s; call reset() to start again")
        if k >= self.steps:
            raise ValueError(f"t: the controller is planned for {self.steps} samples only")
        self._next = k + 1
        return k

    def _common(self) -> dict:
        return {"format": _FORMAT, "kind": self.kind, "label": self.label, "dt": self.dt,
                "t0": self.t0, "steps": self.steps, "units": _UNITS,
                "state_names": list(NL_STATE_NAMES), "input_names": list(INPUT_NAMES),
                "lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "heading": self.heading.tolist()}

    def export(self, path, overwrite: bool = False) -> Path:
        """Write the controller as JSON (read back by :func:`load`).

        Parameters
        ----------
        path : str or path-like
            Destination; its folder must exist.
        overwrite : bool
            Replace an existing file (refused otherwise).

        Returns
        -------
        pathlib.Path
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise ValueError(f"path: folder {str(path.parent)!r} does not exist")
        if path.exists() and not overwrite:
            raise ValueError(f"path: {str(path)!r} exists; pass overwrite=True to replace it")
        path.write_text(json.dumps(self._to_dict()))
        return path


class PaperLaw(Controller):
    """The paper's LQR law (eq. 33) on the 17-state (module docstring); see :func:`paper_law`.

    Attributes
    ----------
    K : (4, 17) numpy.ndarray
        The gain on ``x_aug = [e; x]`` (eq. 41).
    eta : float
    xyz : (steps, 3) numpy.ndarray
        The reference as (N, E, -A) at each sample (eqs. 38-39).
    bounds : {None, "saturate"}
    design : TrackingDesign or None
        The design (None when loaded from a file).
    """

    kind = "paper_law"

    def __init__(self, K, eta, xyz, dt, t0, bounds, lower, upper, label, design=None):
        xyz = np.asarray(xyz, float)
        super().__init__(dt, t0, np.zeros(xyz.shape[0]), lower, upper, label, xyz * _UP)
        self.K = np.asarray(K, float)
        self.eta = float(eta)
        self.xyz = xyz
        self.bounds = bounds
        self.design = design
        self._ke = self.K[:, :3] * self.eta
        self._kx = self.K[:, 3:]
        self._position = None
        self._velocity = None

    def reset(self) -> None:
        super().reset()
        self._position = None
        self._velocity = None

    def __call__(self, t, x):
        k = self._sample(t)
        velocity = x[..., _VEL]
        if k == 0:
            self._position = np.array(x[..., _POS], float)
        else:
            self._position = self._position + (0.5 * self.dt) * (self._velocity + velocity)
        self._velocity = velocity
        u = -(self.xyz[k] - self._position) @ self._ke.T - x[..., :14] @ self._kx.T
        if self.bounds == "saturate":
            u = np.clip(u, self.lower, self.upper)
        return u

    def sampled_loop(self, heli: R50) -> np.ndarray:
        """This law's sampled linear loop on ``heli`` about hover, unclamped.

        The loop as flown, linearized: the truth model's Jacobian at the hover trim
        (the origin, an equilibrium of every scaled model) restricted to the 14 states,
        sampled by ZOH at ``dt``, ``x_k+1 = Phi x_k + Gamma u_k``; the law's own position
        ``p`` (the trapezoidal integral of ``u, v, w``, module docstring) as three more
        states, ``p_k+1 = p_k + dt/2 S (x_k + x_k+1)``; and ``u_k = eta K_e p_k - K_x x_k``
        (eq. 33 with the reference at the origin; the clamp of eq. 56 is left out: it is
        not linear).

        Parameters
        ----------
        heli : R50
            One model, or S scaled ones (:meth:`r50lib.nonlinear.R50.scaled`).

        Returns
        -------
        numpy.ndarray
            ``heli.batch_shape + (17, 17)``: ``[x_k+1; p_k+1] = M [x_k; p_k]``.
        """
        A, B = heli.jacobian(np.zeros(_NX), np.zeros(_NU))
        Phi, Gamma = zoh_stack(A[..., :14, :14].reshape(-1, 14, 14),
                               B[..., :14, :].reshape(-1, 14, _NU), self.dt)
        select = np.zeros((3, 14))
        select[range(3), _VEL] = 1.0
        half = 0.5 * self.dt * select
        closed = np.zeros((Phi.shape[0], 17, 17))
        closed[:, :14, :14] = Phi
        closed[:, 14:, :14] = half @ (np.eye(14) + Phi)
        closed[:, 14:, 14:] = np.eye(3)
        closed += np.concatenate([Gamma, half @ Gamma], axis=1) @ np.hstack([-self._kx, self._ke])
        return closed.reshape(A.shape[:-2] + (17, 17))

    def loop_radius(self, heli: R50) -> np.ndarray:
        """Spectral radius of :meth:`sampled_loop` (below 1: the unclamped loop is stable
        at ``dt``), of shape ``heli.batch_shape``."""
        return metrics.spectral_radius(self.sampled_loop(heli))

    def _to_dict(self) -> dict:
        return {**self._common(), "K": self.K.tolist(), "eta": self.eta,
                "x_aug_names": list(AUG_STATE_NAMES), "xyz": self.xyz.tolist(),
                "bounds": self.bounds,
                "law": "u = -K [eta (xyz_k - p_k); x[:14]], p = trapezoidal integral of (u, v, w) "
                       "from N, E, D at k = 0; clipped to [lower, upper] if bounds == 'saturate'"}

    @classmethod
    def _from_dict(cls, d) -> PaperLaw:
        return cls(d["K"], d["eta"], d["xyz"], d["dt"], d["t0"], d["bounds"], d["lower"],
                   d["upper"], d["label"])


_PAPER_BOUNDS = (None, "saturate")


def paper_law(design: TrackingDesign, reference: Reference, dt=0.01, bounds=None,
              limits=None, label: str | None = None) -> PaperLaw:
    """The paper's law of a design, as a controller of the 17-state (module docstring).

    Parameters
    ----------
    design : TrackingDesign
        E.g. ``case.design()`` (on the cruise model, as published) or a design on
        ``model.r50("hover")``.
    reference : Reference
        Resampled to ``dt``.
    dt : float
        Sample period in s, ``0 < dt <= reference.duration``.
    bounds : {None, "saturate"}
        Unbounded (Cases 1-2) or clamped by eq. (56) with ``p = K x`` (Cases 3-4).
    limits : optional
        Degrees, :func:`r50lib.limits.to_bounds`; default eqs. (45)-(48).
    label : str, optional

    Returns
    -------
    PaperLaw
    """
    if not isinstance(design, TrackingDesign):
        raise ValueError(f"design must be a TrackingDesign, got {type(design).__name__}")
    if not isinstance(reference, Reference):
        raise ValueError(f"reference must be a Reference, got {type(reference).__name__}")
    as_choice(bounds, "bounds", _PAPER_BOUNDS)
    lower, upper = to_bounds(limits)
    ref = reference.resample(dt)
    name = label or (f"paper's law ({'clamped, eq. 56' if bounds else 'unbounded, eq. 33'}; "
                     f"{design.plant.name})")
    return PaperLaw(design.K, design.eta, ref.xyz, float(dt), ref.t[0], bounds, lower, upper,
                    name, design=design)


def load(path):
    """A controller written by ``export``, e.g. a :class:`PaperLaw` or a
    :class:`r50lib.tracker.Tracker` (of any kind registered, module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: no such file {str(path)!r}")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"path: {str(path)!r} is not JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != _FORMAT:
        raise ValueError(f"path: {str(path)!r} is not a controller exported by r50lib.flight")
    kind = data.get("kind")
    if kind not in _KINDS:
        raise ValueError(f"kind: {str(path)!r} holds a controller of kind {kind!r}; the kinds known "
                         f"are {sorted(_KINDS)} (a controller's module registers its kind when it "
                         f"is imported; r50lib.flight imports them all)")
    return _KINDS[kind]._from_dict(data)
