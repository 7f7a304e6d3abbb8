"""The controllers of the truth model: their interface, JSON files, and the paper's law.

The module holds one concept, the controller of the truth model: its interface, its
file, and the paper's law as one. Every controller is flown on the quasi-nonlinear
R-50 (:mod:`r50lib.nonlinear`) by :func:`r50lib.flight.fly` and judged in the inertial
frame; its design model is a different, linear one.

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
  (or another program) reads back into a controller with identical outputs. The file
  names its ``format`` and :data:`FORMAT_VERSION`; :func:`load` checks every key of it
  as it would an argument (its presence, shape, finiteness, sign, ordering and
  choices), so that a controller it returns flies within its own bounds.

:class:`Controller` is the base the controllers of r50lib share (the sample clock,
the bounds, the JSON file, and a whole flight in one compiled call where the law is
compiled, :meth:`Controller._fly_compiled`: the paper's law and the flight-worthy
tracker; :func:`r50lib.flight.integrate` calls any other controller sample by sample).
Each subclass has a ``kind``, written in its file, by which :func:`load` finds the class
again in :data:`KINDS`, the table of every kind (the paper's law here,
:class:`r50lib.tracker.Tracker`, :class:`r50lib.mpc_tracker.MPCTracker`);
:func:`load` imports the class's module when it reads a file of that kind, so a file of
any kind loads in a fresh interpreter.

**The paper's law** (:func:`paper_law`), a :class:`r50lib.tracking.TrackingDesign`
adapted to the 17-state: ``u = -K [eta (r - position); x]`` (eq. 33) with ``position``
the integral of the body velocities ``u, v, w`` (eqs. 38-39), which the controller
integrates itself (trapezoidal rule over its samples, from the measured N, E, D at the
first sample): that is what the paper's law compares with the reference, not where
the helicopter is. Unbounded for Cases 1-2, saturated at eqs. (45)-(48) by eq. (56)
with ``p = K x`` for Cases 3-4. The paper's bounded optimum is an open-loop plan on
the design model (:func:`r50lib.bounded.optimal`), not a feedback law: it is not
flown here.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np

from . import metrics
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance
from .digits import number
from .discretize import zoh_stack
from .frames import UP
from .limits import to_bounds
from .model import INPUT_NAMES, NINPUTS, STATE_INDEX, VELOCITY_INDEX
from .nonlinear import NL_STATE_NAMES, NSTATES, POSITION_INDEX, R50
from .tracking import AUG_STATE_NAMES, TrackingDesign
from .trajectories import Reference

__all__ = ["FORMAT_VERSION", "KINDS", "Controller", "PaperLaw", "hover_start", "paper_law", "load"]

_FORMAT = "r50lib.flight"
#: The version of the controller files :meth:`Controller.export` writes and :func:`load`
#: reads (version 1, ``"format": "r50lib.flight/1"``, had no ``reference_position`` and no
#: ``format_version``).
FORMAT_VERSION = 2
_UNITS = {"t": "s", "dt": "s", "states": "ft, ft/s, rad, rad/s (N, E, D in ft, D down)",
          "inputs": "rad", "integrals": "ft s", "gain": "rad per state unit"}
#: The columns of u, v, w in a state, as an index array (faster than a list per sample).
_VELOCITY = np.array(VELOCITY_INDEX)
#: The controller class of each ``kind`` a file may hold, as ``"module:class"``
#: (imported by :func:`load` when it reads a file of that kind).
KINDS = {
    "paper_law": "r50lib.controller:PaperLaw",
    "tracker": "r50lib.tracker:Tracker",
    "mpc_tracker": "r50lib.mpc_tracker:MPCTracker",
    "lqg": "r50lib.lqg:LQG",
}


def hover_start(reference: Reference, heading=0.0) -> np.ndarray:
    """The default initial state: hovering at the reference's first point (17,)."""
    x0 = np.zeros(NSTATES)
    x0[POSITION_INDEX] = reference.position[0] * UP
    x0[STATE_INDEX["psi"]] = as_finite_float(heading, "heading")
    return x0


class Controller:
    """What the controllers share: the sample clock, bounds, export (module docstring).

    A subclass sets ``kind`` (the name :func:`load` reads back, an entry of :data:`KINDS`) and
    ``keys`` (those of its file beyond :data:`COMMON_KEYS`), and implements
    ``__call__``, ``_to_dict`` and the classmethod ``_from_dict`` (which checks the
    values of those keys as arguments, after :meth:`_checked_common`).

    ``reference_position`` ((steps, 3) ft): the reference the controller is planned
    for, N, E, A at its samples ``t0 + k dt``.
    """

    #: The keys of every controller file.
    COMMON_KEYS = ("format", "format_version", "kind", "label", "dt", "t0", "steps", "units",
                   "state_names", "input_names", "lower", "upper", "heading")

    kind = ""
    keys: tuple[str, ...] = ()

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

    def __repr__(self) -> str:
        """One line: the class, the sample period, what the subclass is
        (:meth:`_details`) and the span it is planned for."""
        plan = f"{number((self.steps - 1) * self.dt)} s plan"
        if self.t0 != 0:
            plan += f" from t = {number(self.t0)} s"
        return f"{type(self).__name__}({', '.join([f'dt {number(self.dt)} s', *self._details(), plan])})"

    def _details(self) -> list[str]:
        """What :meth:`__repr__` says of the controller between its sample period and its
        plan: the subclass's choices (none here)."""
        return []

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self._next = 0

    @staticmethod
    def _number(value, name: str, **sign) -> float:
        """A number of a file (not a string or a flag), finite, with the ``sign`` keywords
        of :func:`r50lib._validation.as_finite_float`."""
        as_instance(value, name, (int, float), "a number")
        return as_finite_float(value, name, **sign)

    @staticmethod
    def _expect(d: dict, key: str, expected) -> None:
        """Refuse a value of the file other than the one r50lib writes (names, units)."""
        if d[key] != expected:
            raise ValueError(f"{key} must be {expected!r}, got {d[key]!r}")

    @staticmethod
    def _mapping(d: dict, key: str, keys: tuple[str, ...]) -> dict:
        """``d[key]``, a mapping with exactly the keys ``keys``."""
        value = d[key]
        if not isinstance(value, dict) or sorted(value) != sorted(keys):
            got = sorted(value) if isinstance(value, dict) else type(value).__name__
            raise ValueError(f"{key} must be a mapping with the keys {list(keys)}, got {got}")
        return value

    @classmethod
    def _checked_common(cls, d: dict) -> dict:
        """The values of :data:`COMMON_KEYS` of the file ``d``, checked as arguments: names
        and units as r50lib writes them, ``dt > 0``, ``t0`` finite, ``steps >= 2``, finite
        bounds (4,) with ``lower < upper``, a finite heading (steps,)."""
        cls._expect(d, "units", _UNITS)
        cls._expect(d, "state_names", list(NL_STATE_NAMES))
        cls._expect(d, "input_names", list(INPUT_NAMES))
        steps = as_instance(d["steps"], "steps", int, "an integer >= 2")
        if steps < 2:
            raise ValueError(f"steps must be an integer >= 2, got {steps}")
        lower = as_finite_array(d["lower"], "lower", shape=(NINPUTS,))
        upper = as_finite_array(d["upper"], "upper", shape=(NINPUTS,))
        if np.any(lower >= upper):
            raise ValueError(f"lower and upper must have lower < upper for every input (rad), "
                             f"got lower = {lower.tolist()}, upper = {upper.tolist()}")
        return {"label": as_instance(d["label"], "label", str, "a string"),
                "dt": cls._number(d["dt"], "dt", positive=True), "t0": cls._number(d["t0"], "t0"),
                "steps": steps, "lower": lower, "upper": upper,
                "heading": as_finite_array(d["heading"], "heading", shape=(steps,))}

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

    def _next_samples(self, t: np.ndarray) -> int | None:
        """The sample ``k`` of ``t[0]`` when the times ``t[:-1]`` are this controller's next
        samples in order, each as :meth:`_sample` accepts it (so that a flight may run
        them in one compiled call); None otherwise (a flight then calls the controller
        sample by sample, which refuses the first wrong time)."""
        times = t[:-1]
        k0 = self._next
        if times.size == 0 or k0 + times.size > self.steps:
            return None
        k = np.arange(k0, k0 + times.size)
        if not (np.array_equal(np.rint((times - self.t0) / self.dt), k)
                and np.all(np.abs(self.t0 + k * self.dt - times) <= 1e-6 * self.dt)):
            return None
        return k0

    def _fly_compiled(self, kernels, model, t, x0, h, substeps, start, slope, threshold,
                      states, inputs) -> tuple[int, np.ndarray] | None:
        """The samples ``t[:-1]`` of :func:`r50lib.flight.integrate` in one compiled call
        (:mod:`r50lib._truth_kernel`), for a controller whose law is compiled there.

        ``model`` is ``R50._sparse``; ``x0`` (17,), or (S, 17) for a batch (of a
        controller whose batched law is compiled); ``h`` and ``substeps`` the RK4 steps
        of a sample; ``start``, ``slope`` the wind, (W, 3) for one flight (W = 0 calm, 1
        constant, or one per sample), (T, R, 3) for a batch (T as W; R = 1 for every
        row, or S); ``threshold`` the divergence stop; ``states`` (N + 1, ..., 17) and
        ``inputs`` (N, ..., 4), full of NaN, are filled as the flight goes (a single
        flight stops at a divergence, a batch's row is NaN from then on). The
        controller's state afterwards is the one the samples called one by one leave.

        Returns
        -------
        (int, (..., 17) numpy.ndarray) or None
            The samples flown and the last state; None when this controller has no
            compiled law or cannot fly ``t`` in one call (nothing is done).
        """
        return None

    def _common(self) -> dict:
        return {"format": _FORMAT, "format_version": FORMAT_VERSION, "kind": self.kind,
                "label": self.label, "dt": self.dt,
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
    keys = ("K", "eta", "x_aug_names", "xyz", "bounds", "law")

    def __init__(self, K, eta, xyz, dt, t0, bounds, lower, upper, label, design=None):
        xyz = np.asarray(xyz, float)
        super().__init__(dt, t0, np.zeros(xyz.shape[0]), lower, upper, label, xyz * UP)
        self.K = np.asarray(K, float)
        self.eta = float(eta)
        self.xyz = xyz
        self.bounds = bounds
        self.design = design
        self._ke = self.K[:, :3] * self.eta
        self._kx = self.K[:, 3:]
        self._keT, self._kxT = self._ke.T, self._kx.T
        self._kernel_gains = (np.ascontiguousarray(self._keT), np.ascontiguousarray(self._kxT))
        self._position = None
        self._velocity = None

    def _details(self) -> list[str]:
        """The design's plant (when known), eta and the bounds (eq. 33 or eq. 56)."""
        plant = [] if self.design is None else [self.design.plant.name]
        return [*plant, f"eta={self.eta:g}", "saturated (eq. 56)" if self.bounds else "unbounded"]

    def reset(self) -> None:
        super().reset()
        self._position = None
        self._velocity = None

    def __call__(self, t, x):
        k = self._sample(t)
        velocity = x[..., _VELOCITY]
        if k == 0:
            self._position = np.array(x[..., POSITION_INDEX], float)
        else:
            self._position = self._position + (0.5 * self.dt) * (self._velocity + velocity)
        self._velocity = velocity
        u = -(self.xyz[k] - self._position) @ self._keT - x[..., :14] @ self._kxT
        if self.bounds == "saturate":
            u = np.minimum(np.maximum(u, self.lower), self.upper)
        return u

    def _fly_compiled(self, kernels, model, t, x0, h, substeps, start, slope, threshold,
                      states, inputs):
        """:meth:`Controller._fly_compiled`: the law of :meth:`__call__` flown in
        :func:`r50lib._truth_kernel.fly_paper_law`."""
        k0 = self._next_samples(t)
        if k0 is None or x0.ndim > 1 or (k0 and np.shape(self._position) != (3,)):
            return None
        before = (np.zeros(3), np.zeros(3)) if k0 == 0 else (
            np.array(self._position, float), np.array(self._velocity, float))
        flown, x, self._position, self._velocity = kernels.fly_paper_law(
            *model, x0, h, substeps, start, slope, threshold, k0,
            np.ascontiguousarray(self.xyz), *self._kernel_gains, self.bounds == "saturate",
            self.lower, self.upper, self.dt, *before, states, inputs)
        self._next = k0 + flown
        return flown, x

    def sampled_model(self, heli: R50) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pieces of :meth:`sampled_loop` before it is closed.

        ``Phi``, ``Gamma`` of ``[x; p]_k+1 = Phi [x; p]_k + Gamma u_k`` and the gain
        ``K = [K_x, -eta K_e]`` of ``u_k = -K [x; p]_k`` (for the margins at the plant
        input, :func:`r50lib.margins.sampled_loop`).

        Parameters
        ----------
        heli : R50
            As for :meth:`sampled_loop`.

        Returns
        -------
        Phi : numpy.ndarray
            ``heli.batch_shape + (17, 17)``.
        Gamma : numpy.ndarray
            ``heli.batch_shape + (17, 4)``.
        K : (4, 17) numpy.ndarray
        """
        A, B = heli.jacobian(np.zeros(NSTATES), np.zeros(NINPUTS))
        Phi, Gamma = zoh_stack(A[..., :14, :14].reshape(-1, 14, 14),
                               B[..., :14, :].reshape(-1, 14, NINPUTS), self.dt)
        select = np.zeros((3, 14))
        select[range(3), list(VELOCITY_INDEX)] = 1.0
        half = 0.5 * self.dt * select
        model = np.zeros((Phi.shape[0], 17, 17))
        model[:, :14, :14] = Phi
        model[:, 14:, :14] = half @ (np.eye(14) + Phi)
        model[:, 14:, 14:] = np.eye(3)
        inputs = np.concatenate([Gamma, half @ Gamma], axis=1)
        return (model.reshape(A.shape[:-2] + (17, 17)), inputs.reshape(A.shape[:-2] + (17, NINPUTS)),
                np.hstack([self._kx, -self._ke]))

    def sampled_loop(self, heli: R50) -> np.ndarray:
        """This law's sampled linear loop on ``heli`` about hover, unsaturated.

        The loop as flown, linearized: the truth model's Jacobian at the hover trim
        (the origin, an equilibrium of every scaled model) restricted to the 14 states,
        sampled by ZOH at ``dt``, ``x_k+1 = Phi x_k + Gamma u_k``; the law's own position
        ``p`` (the trapezoidal integral of ``u, v, w``, module docstring) as three more
        states, ``p_k+1 = p_k + dt/2 S (x_k + x_k+1)``; and ``u_k = eta K_e p_k - K_x x_k``
        (eq. 33 with the reference at the origin; the saturation of eq. 56 is left out: it is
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
        Phi, Gamma, K = self.sampled_model(heli)
        return Phi - Gamma @ K

    def loop_radius(self, heli: R50) -> np.ndarray:
        """Spectral radius of :meth:`sampled_loop` (below 1: the unsaturated loop is stable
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
        c = cls._checked_common(d)
        if np.any(c["heading"] != 0.0):
            raise ValueError("heading must be 0 at every sample (the paper's law regulates "
                             "psi to 0: its heading reference is 0)")
        cls._expect(d, "x_aug_names", list(AUG_STATE_NAMES))
        as_instance(d["law"], "law", str, "a string")
        return cls(as_finite_array(d["K"], "K", shape=(NINPUTS, len(AUG_STATE_NAMES))),
                   cls._number(d["eta"], "eta", positive=True),
                   as_finite_array(d["xyz"], "xyz", shape=(c["steps"], 3)), c["dt"], c["t0"],
                   as_choice(d["bounds"], "bounds", _PAPER_BOUNDS), c["lower"], c["upper"],
                   c["label"])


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
        Unbounded (Cases 1-2) or saturated by eq. (56) with ``p = K x`` (Cases 3-4).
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
    name = label or (f"paper's law ({'saturated, eq. 56' if bounds else 'unbounded, eq. 33'}; "
                     f"{design.plant.name})")
    return PaperLaw(design.K, design.eta, ref.xyz, float(dt), ref.t[0], bounds, lower, upper,
                    name, design=design)


def _format_version(data, where: str) -> None:
    """Refuse a file of another format, or of a version other than :data:`FORMAT_VERSION`."""
    fmt = data.get("format") if isinstance(data, dict) else None
    if not isinstance(fmt, str) or not (fmt == _FORMAT or fmt.startswith(_FORMAT + "/")):
        raise ValueError(f"path: {where} is not a controller exported by r50lib.flight")
    if fmt != _FORMAT:          # version 1 wrote its version into the format
        version = fmt.removeprefix(_FORMAT + "/")
        version = int(version) if version.isascii() and version.isdigit() else version
    elif "format_version" not in data:
        raise ValueError(f"format_version: {where} has none; r50lib writes and reads controller "
                         f"files of format_version {FORMAT_VERSION}")
    else:
        version = data["format_version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise ValueError(f"format_version: {where} has format_version {version!r}; it must be "
                         f"the integer {FORMAT_VERSION}")
    if version > FORMAT_VERSION:
        raise ValueError(f"format_version: {where} was written by a newer r50lib (format_version "
                         f"{version}); this one reads format_version {FORMAT_VERSION}: update "
                         f"r50lib to load it")
    if version < FORMAT_VERSION:
        raise ValueError(f"format_version: {where} was written by an older r50lib (format_version "
                         f"{version}); this one reads format_version {FORMAT_VERSION}: design the "
                         f"controller again and export it")


def load(path):
    """A controller written by ``export``, e.g. a :class:`PaperLaw` or a
    :class:`r50lib.tracker.Tracker` (of any kind of :data:`KINDS`).

    The file is checked as arguments are, before a controller is built: its format and
    :data:`FORMAT_VERSION`, its kind, that it has every key of its kind and no other,
    and every value (shape, finiteness, sign, ordering such as ``lower < upper``, the
    choices such as ``bounds``), so that the controller returned flies within its own
    bounds.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    Controller
        Of the class :data:`KINDS` names for the file's ``kind``.

    Raises
    ------
    ValueError
        Naming the file and the key, and saying what is valid.
    """
    path = Path(path)
    where = repr(str(path))
    if not path.is_file():
        raise ValueError(f"path: no such file {where}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"path: {where} is not JSON ({exc})") from None
    _format_version(data, where)
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise ValueError(f"kind: {where} holds a controller of kind {kind!r}; the kinds known "
                         f"are {sorted(KINDS)}")
    module, name = KINDS[kind].split(":")
    cls = getattr(importlib.import_module(module), name)
    keys = Controller.COMMON_KEYS + cls.keys
    missing = [k for k in keys if k not in data]
    unknown = [k for k in data if k not in keys]
    if missing or unknown:
        wrong = (f"lacks the key(s) {missing}" if missing else "") + (" and " if missing and unknown
                                                                      else "")
        wrong += f"has unknown key(s) {unknown}" if unknown else ""
        raise ValueError(f"path: {where} {wrong}; a {kind} controller file has the keys "
                         f"{list(keys)}")
    try:
        return cls._from_dict(data)
    except ValueError as exc:
        raise ValueError(f"path: {where}: {exc}") from None
