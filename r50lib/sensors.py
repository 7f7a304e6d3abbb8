r"""The R-50's sensors as data: what is measured, how often, how well, and whether it suffices.

One concept: the sensor suite and its measurement model.

Every controller of the package feeds back the 17 states exactly. A real R-50 measures
some of them, at a rate, with noise: its inertial position and velocity (GPS), its body
rates (the gyros of an inertial measurement unit), its roll and pitch (an attitude and
heading reference, AHRS) and its heading (a magnetometer). The rotor flapping ``a, b``,
the stabilizer bar ``c, d`` and the yaw-damper state ``r_fb`` are not measured at all.

**The file** ``data/sensors.csv`` (like ``data/r50_parameters.csv``, every number with
its basis): one row per grade and channel, with the columns ``grade, channel, sensor,
rate_hz, noise, bias, unit, basis, note``. Two grades: ``"rtk"`` (a real-time kinematic
GPS, centimetres) and ``"gps"`` (a standard GPS, metres), with the same inertial sensors.
Every grade has every channel of :data:`CHANNELS`; the noise (1-sigma, white, at each
sample of the channel) and the bias (1-sigma of a constant offset drawn once per flight)
are given in the unit of the row (``m``, ``ft``, ``m/s``, ``deg``, ``deg/s``, ...;
:data:`UNITS`) and converted to ft, ft/s, rad, rad/s on reading. The numbers are typical
datasheet figures for each kind of sensor, none measured on the R-50: the file says so
row by row, and a user's own file (``path=``) replaces them.

**The measurement** of channel ``j`` on the truth model (:mod:`r50lib.nonlinear`):

.. math::

    y_j = h_j(x) + b_j + \sigma_j z, \qquad z \sim N(0, 1),

with ``h`` the position ``N, E, D``, the inertial velocity ``[V_N, V_E, V_D] = T' [u, v,
w]`` (``T`` of eq. 57, erratum 8: nonlinear in the attitude), the body rates ``p, q, r``
and the Euler angles ``phi, theta, psi`` (the heading wrapped to [-pi, pi), as a
magnetometer gives it). At hover (level, heading 0) ``h`` is linear, ``y = C x``:
:meth:`Suite.matrix`. Accelerometers are left out: they measure the specific force,
which needs the input as well as the state (``y = C x + D u``), and an AHRS already
turns them into the attitude that is a channel here.

**Rates.** A channel of rate ``f`` is sampled every ``1 / (f dt)`` controller samples
(:meth:`Suite.periods`: a whole number, at most the controller's rate) and held in
between (sample-and-hold); the filter of :mod:`r50lib.estimation` uses a channel only at
the samples where it is new.

**Observability.** The Popov-Belevitch-Hautus test of the design model through the
suite (:meth:`Suite.observability`: ``rank [A - lambda I; C] = 17`` at each eigenvalue of
the truth model's Jacobian at the hover trim); :func:`load` refuses a set of channels
that leaves a mode that is not asymptotically stable unobservable (no filter could
estimate it), naming the modes and the states they move.

**The noise** (:class:`Measurement`) is seeded: row ``i`` of a batch draws from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(first + i,)))``, its biases
first, then the noise of the samples its channels take, in blocks of whole periods of the
sampling pattern, so that a flight's noise is the same flown
alone or in a batch (of the Monte Carlo of :mod:`r50lib.robustness`, sample ``first + i``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from ._paths import DATA_DIR
from ._validation import as_choice, as_finite_float, as_instance, as_names, read_csv
from .frames import north_east_up, sines_cosines, wrap_angle
from .model import NINPUTS, STATE_INDEX
from .nonlinear import NL_STATE_NAMES, NSTATES, R50

__all__ = ["SENSOR_FILE", "GRADES", "CHANNELS", "UNITS", "COLUMNS", "ANGLE_CHANNELS", "Suite",
           "Measurement", "load", "measure"]

#: The sensor file of the repository.
SENSOR_FILE = DATA_DIR / "sensors.csv"
#: The grades of :data:`SENSOR_FILE`: RTK GPS (centimetres) and standard GPS (metres).
GRADES = ("rtk", "gps")
#: The channels every grade has: GPS position (ft, D down) and inertial velocity (ft/s),
#: gyro body rates (rad/s), AHRS roll and pitch and magnetic heading (rad).
CHANNELS = ("N", "E", "D", "V_N", "V_E", "V_D", "p", "q", "r", "phi", "theta", "psi")
#: The channels that are angles wrapped to [-pi, pi) (the innovation is wrapped too).
ANGLE_CHANNELS = ("psi",)
#: The columns of a sensor file.
COLUMNS = ("grade", "channel", "sensor", "rate_hz", "noise", "bias", "unit", "basis", "note")
_FOOT = 0.3048
#: The units a row may use, by the kind of its channel, and each one's factor to code units.
UNITS = {
    "length": {"ft": 1.0, "m": 1.0 / _FOOT, "cm": 0.01 / _FOOT},
    "speed": {"ft/s": 1.0, "m/s": 1.0 / _FOOT},
    "rate": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
}
_KIND = {"N": "length", "E": "length", "D": "length", "V_N": "speed", "V_E": "speed",
         "V_D": "speed", "p": "rate", "q": "rate", "r": "rate", "phi": "angle",
         "theta": "angle", "psi": "angle"}
#: The state each channel measures at hover (level, heading 0): the velocity channels
#: measure u, v, w there.
_STATE_OF = {"N": "N", "E": "E", "D": "D", "V_N": "u", "V_E": "v", "V_D": "w", "p": "p",
             "q": "q", "r": "r", "phi": "phi", "theta": "theta", "psi": "psi"}
_INDEX = {name: i for i, name in enumerate(NL_STATE_NAMES)}
_VELOCITY = ("V_N", "V_E", "V_D")
_IPHI, _ITHETA, _IPSI, _IW = (NL_STATE_NAMES.index(n) for n in ("phi", "theta", "psi", "w"))
#: Samples of noise a row draws at once (:class:`Measurement`).
_BLOCK = 256


def _period(rate: float, dt: float, name: str) -> int:
    steps = 1.0 / (rate * dt)
    whole = round(steps)
    if whole < 1 or abs(steps - whole) > 1e-9 * steps:
        limit = 1.0 / dt
        raise ValueError(f"rate_hz of channel {name!r} is {rate:g} Hz; at the controller's "
                         f"dt = {dt:g} s it must be at most {limit:g} Hz and divide it (a "
                         f"channel is sampled every whole number of controller samples), "
                         f"e.g. {limit:g}, {limit / 2:g}, {limit / 5:g} or {limit / 10:g} Hz")
    return int(whole)


@dataclass(frozen=True)
class Suite:
    """A set of sensor channels (module docstring); see :func:`load`.

    Attributes
    ----------
    grade : str
        The grade read (``"rtk"``, ``"gps"`` or one of a user's file).
    names : tuple of str
        The channels, in the order of :data:`CHANNELS`.
    noise : (p,) numpy.ndarray
        1-sigma white noise per sample, code units (ft, ft/s, rad/s, rad).
    bias : (p,) numpy.ndarray
        1-sigma of the constant offset of a flight, code units.
    rate_hz : (p,) numpy.ndarray
        Sample rate of each channel, Hz.
    sensors, basis, notes : tuple of str
        Per channel: the instrument, the basis of its numbers and what they rest on.
    path : pathlib.Path or None
        The file read (None for a suite read back from a controller's file).
    """

    grade: str
    names: tuple[str, ...]
    noise: np.ndarray
    bias: np.ndarray
    rate_hz: np.ndarray
    sensors: tuple[str, ...]
    basis: tuple[str, ...]
    notes: tuple[str, ...]
    path: Path | None = None

    def __repr__(self) -> str:
        return f"Suite({self.grade}, {len(self.names)} channels: {', '.join(self.names)})"

    @property
    def states(self) -> tuple[str, ...]:
        """The state each channel measures at hover (``V_N, V_E, V_D``: ``u, v, w``)."""
        return tuple(_STATE_OF[n] for n in self.names)

    def matrix(self) -> np.ndarray:
        """The measurement matrix ``C`` (p, 17) at hover: ``y = C x`` on the 17 states of
        :data:`r50lib.nonlinear.NL_STATE_NAMES` (level, heading 0, where ``T' = I``).

        Examples
        --------
        >>> C = load("rtk").matrix()
        >>> C.shape, float(C.sum()), int(C[3].argmax())     # V_N measures u at hover
        ((12, 17), 12.0, 0)
        """
        C = np.zeros((len(self.names), NSTATES))
        C[np.arange(len(self.names)), [_INDEX[s] for s in self.states]] = 1.0
        return C

    def covariance(self) -> np.ndarray:
        """The noise covariance ``diag(noise^2)`` (p, p), code units squared."""
        return np.diag(self.noise ** 2)

    def periods(self, dt) -> np.ndarray:
        """Controller samples between two samples of each channel at the sample period
        ``dt`` (s): ``1 / (rate_hz dt)``, a whole number >= 1 (p,) of int.

        Raises
        ------
        ValueError
            For a channel faster than the controller (``rate_hz > 1 / dt``) or whose rate
            does not divide the controller's.
        """
        dt = as_finite_float(dt, "dt", positive=True)
        return np.array([_period(f, dt, n) for f, n in zip(self.rate_hz, self.names, strict=True)])

    def fresh(self, dt) -> np.ndarray:
        """Which channels are sampled at each controller sample of one period of the
        pattern: (period, p) of bool, row ``k mod period`` for sample ``k`` (every channel
        at ``k = 0``); the period is the least common multiple of :meth:`periods`."""
        periods = self.periods(dt)
        period = math.lcm(*periods.tolist())
        return (np.arange(period)[:, None] % periods[None, :]) == 0

    def h(self, x) -> np.ndarray:
        """The noiseless measurement on the truth model (module docstring), ``(..., p)``
        for states ``(..., 17)``: exact, nonlinear in the attitude for the velocities."""
        y = self._h_unwrapped(np.asarray(x, float))
        if self._wrapped.size:
            y[..., self._wrapped] = wrap_angle(y[..., self._wrapped])
        return y

    def _h_unwrapped(self, x: np.ndarray) -> np.ndarray:
        y = x[..., self._columns]
        if self._velocity.size:
            trig = sines_cosines(x[..., _IPHI], x[..., _ITHETA], x[..., _IPSI])
            north, east, up = north_east_up((x[..., 0], x[..., 1], x[..., _IW]), trig)
            values = (north, east, -up)
            for j, c in zip(self._velocity, self._velocity_of, strict=True):
                y[..., j] = values[c]
        return y

    @cached_property
    def _columns(self) -> np.ndarray:
        return np.array([_INDEX[s] for s in self.states])

    @cached_property
    def _velocity(self) -> np.ndarray:
        return np.array([j for j, n in enumerate(self.names) if n in _VELOCITY], int)

    @cached_property
    def _velocity_of(self) -> list[int]:
        return [_VELOCITY.index(n) for n in self.names if n in _VELOCITY]

    @cached_property
    def _wrapped(self) -> np.ndarray:
        return np.flatnonzero(self.angle_mask)

    def jacobian(self, x) -> np.ndarray:
        """``dh/dx`` (..., p, 17) at states ``(..., 17)`` (complex step: exact to rounding);
        :meth:`matrix` at hover."""
        x = np.asarray(x, float)
        out = np.zeros(x.shape[:-1] + (len(self.names), NSTATES))
        step = 1e-20
        for i in range(NSTATES):
            xc = x.astype(complex)
            xc[..., i] += 1j * step
            out[..., :, i] = self._h_complex(xc).imag / step
        return out

    def _h_complex(self, x) -> np.ndarray:
        trig = sines_cosines(x[..., STATE_INDEX["phi"]], x[..., STATE_INDEX["theta"]],
                             x[..., STATE_INDEX["psi"]])
        north, east, up = north_east_up((x[..., 0], x[..., 1], x[..., STATE_INDEX["w"]]), trig)
        values = {"V_N": north, "V_E": east, "V_D": -up}
        return np.stack([values[n] if n in values else x[..., _INDEX[n]] for n in self.names],
                        axis=-1)

    @property
    def angle_mask(self) -> np.ndarray:
        """(p,) bool: the channels of :data:`ANGLE_CHANNELS` (wrapped)."""
        return np.array([n in ANGLE_CHANNELS for n in self.names])

    def observability(self, heli: R50 | None = None, *, tol: float = 1e-9) -> pd.DataFrame:
        """The PBH test of the design model through the suite, at every mode.

        ``rank [A - lambda I; C] = 17`` at each distinct eigenvalue ``lambda`` of ``A``,
        the truth model's Jacobian at the hover trim (the origin), with ``C``
        :meth:`matrix` (the dual of the test of :func:`r50lib.model.pbh_test`); the
        singular values of the pencil are compared with ``tol`` times its norm (at least
        1). Where the rank falls short, the null space of the pencil holds the directions
        of the state no measurement sees.

        Parameters
        ----------
        heli : R50, optional
            The nominal model; default ``R50()``.
        tol : float
            Relative tolerance of the rank decision, > 0.

        Returns
        -------
        pandas.DataFrame
            One row per distinct eigenvalue: ``eigenvalue`` (1/s), ``multiplicity``,
            ``distance`` (smallest singular value of the pencil), ``unobservable`` (the
            dimension of its null space), ``observable``, ``stable`` (``Re lambda < 0``) and
            ``states``: for an unobservable mode the states of its unseen directions, for
            an observable one the states its eigenvector moves most (components above half
            the largest).
        """
        heli = R50() if heli is None else as_instance(heli, "heli", R50, "an r50lib R50")
        tol = as_finite_float(tol, "tol", positive=True)
        A, _ = heli.jacobian(np.zeros(NSTATES), np.zeros(NINPUTS))
        C = self.matrix()
        values, vectors = np.linalg.eig(A)
        rows = []
        done = np.zeros(values.size, bool)
        for i, ev in enumerate(values):
            if done[i]:
                continue
            same = np.abs(values - ev) <= 1e-8 * max(1.0, abs(ev))
            done |= same
            _, s, vh = np.linalg.svd(np.vstack([A - ev * np.eye(NSTATES), C]))
            bound = tol * max(1.0, s[0])
            null = vh[np.flatnonzero(s <= bound)].conj().T if s.size else np.zeros((NSTATES, 0))
            size = (np.linalg.norm(null, axis=1) if null.shape[1]
                    else np.abs(vectors[:, same]).max(axis=1))
            rows.append({"eigenvalue": ev, "multiplicity": int(same.sum()), "distance": s[-1],
                         "unobservable": null.shape[1], "observable": null.shape[1] == 0,
                         "stable": bool(ev.real < 0),
                         "states": ", ".join(NL_STATE_NAMES[j]
                                             for j in np.flatnonzero(size > 0.5 * size.max()))})
        return pd.DataFrame(rows)

    def to_frame(self) -> pd.DataFrame:
        """The suite as a table, index ``channel``: ``sensor, rate_hz, state`` and the
        noise and bias in code units (``unit``), with the basis."""
        units = {"length": "ft", "speed": "ft/s", "rate": "rad/s", "angle": "rad"}
        return pd.DataFrame({"sensor": self.sensors, "rate_hz": self.rate_hz,
                             "state": self.states, "noise": self.noise, "bias": self.bias,
                             "unit": [units[_KIND[n]] for n in self.names], "basis": self.basis},
                            index=pd.Index(self.names, name="channel"))


def _read(path: Path) -> pd.DataFrame:
    what = f"a sensor file (CSV with columns {', '.join(COLUMNS)})"
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not an existing file; it must be {what}")
    table = read_csv(path, what, dtype=str, keep_default_na=False)
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"path {str(path)!r} lacks the column(s) {missing}; a sensor file has "
                         f"the columns {list(COLUMNS)}")
    return table


def load(grade: str = "rtk", path=None, channels=None, *, heli: R50 | None = None) -> Suite:
    """Read a grade of sensors from a sensor file (module docstring), checked.

    Parameters
    ----------
    grade : str
        A grade of the file: :data:`GRADES` for :data:`SENSOR_FILE`.
    path : str or path-like, optional
        A file of the same columns (:data:`COLUMNS`); default :data:`SENSOR_FILE`.
    channels : sequence of str, optional
        Keep only these channels (of :data:`CHANNELS`): a sensor set with fewer
        instruments. Default every channel.
    heli : R50, optional
        The nominal model of the observability check; default ``R50()``.

    Returns
    -------
    Suite

    Raises
    ------
    ValueError
        Before anything is returned: ``path`` for a file that is missing, not a table or
        lacks a column, a grade with a missing, misspelled or repeated channel, a noise
        that is not > 0, a bias < 0, a rate that is not > 0, a unit that is not one of
        :data:`UNITS` for the channel; ``grade`` for a grade the file lacks;
        ``channels`` for an unknown channel, or a set whose measurements leave a mode of
        the design model that is not asymptotically stable unobservable (naming the
        modes and the states they move).

    Examples
    --------
    >>> rtk = load("rtk")
    >>> rtk.names[:3], round(float(rtk.noise[0]), 4), float(rtk.rate_hz[0])  # 2 cm in ft
    (('N', 'E', 'D'), 0.0656, 10.0)
    >>> load("rtk", channels=["p", "q", "r", "phi", "theta", "psi"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: channels: the channels ['p', 'q', 'r', 'phi', 'theta', 'psi'] leave ...
    """
    path = SENSOR_FILE if path is None else Path(path)
    as_instance(grade, "grade", str, "a string")
    table = _read(path)
    where = f"path {str(path)!r}"
    grades = list(dict.fromkeys(table["grade"]))
    as_choice(grade, "grade", grades)
    rows = table[table["grade"] == grade]
    names = rows["channel"].tolist()
    unknown = [n for n in names if n not in CHANNELS]
    if unknown:
        raise ValueError(f"{where}: grade {grade!r} has unknown channel(s) {unknown} "
                         f"(misspelled?); the channels are {list(CHANNELS)}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{where}: grade {grade!r} defines the channel(s) {repeated} more "
                         f"than once")
    absent = [n for n in CHANNELS if n not in names]
    if absent:
        raise ValueError(f"{where}: grade {grade!r} lacks the channel(s) {absent}; every "
                         f"grade has the channels {list(CHANNELS)}")
    rows = rows.set_index("channel").loc[list(CHANNELS)]
    values = {}
    for column in ("rate_hz", "noise", "bias"):
        numbers_ = pd.to_numeric(rows[column], errors="coerce").to_numpy(float)
        bad = [n for n, v in zip(CHANNELS, numbers_, strict=True)
               if not math.isfinite(v) or v < 0 or (column != "bias" and v == 0)]
        if bad:
            rule = ">= 0" if column == "bias" else "> 0"
            raise ValueError(f"{where}: grade {grade!r} has a {column} that is not a finite "
                             f"number {rule} for the channel(s) {bad}")
        values[column] = numbers_
    factors = []
    for n, unit in zip(CHANNELS, rows["unit"], strict=True):
        allowed = UNITS[_KIND[n]]
        if unit not in allowed:
            raise ValueError(f"{where}: grade {grade!r} gives channel {n!r} in {unit!r}; its "
                             f"unit must be one of {list(allowed)}")
        factors.append(allowed[unit])
    factors = np.array(factors)
    keep = list(CHANNELS) if channels is None else list(as_names(channels, "channels", CHANNELS))
    if not keep:
        raise ValueError("channels must name at least one channel of " + str(list(CHANNELS)))
    if len(set(keep)) != len(keep):
        raise ValueError(f"channels must name each channel once, got {keep}")
    select = [i for i, n in enumerate(CHANNELS) if n in keep]
    suite = Suite(grade=grade, names=tuple(CHANNELS[i] for i in select),
                  noise=(values["noise"] * factors)[select], bias=(values["bias"] * factors)[select],
                  rate_hz=values["rate_hz"][select],
                  sensors=tuple(rows["sensor"].iloc[select]), basis=tuple(rows["basis"].iloc[select]),
                  notes=tuple(rows["note"].iloc[select]), path=path)
    table = suite.observability(heli)
    blind = table[~table["observable"] & ~table["stable"]]
    if len(blind):
        modes = "; ".join(f"lambda = {_show(ev)} 1/s (unseen: {s})"
                          for ev, s in zip(blind["eigenvalue"], blind["states"], strict=True))
        raise ValueError(f"channels: the channels {list(suite.names)} leave modes of the design "
                         f"model that are not asymptotically stable unobservable (PBH): {modes}; "
                         f"no filter can estimate them: add a channel that sees them")
    return suite


def _show(ev) -> str:
    ev = complex(ev)
    if abs(ev.imag) < 1e-12:
        return f"{ev.real:.3g}"
    return f"{ev.real:.3g} {'+' if ev.imag >= 0 else '-'} {abs(ev.imag):.3g}j"


class Measurement:
    """The suite's measurement of the truth model at a controller's samples (module docstring).

    Parameters
    ----------
    suite : Suite
    dt : float
        The controller's sample period, s (:meth:`Suite.periods` must accept it).
    seed : int
        >= 0: the noise and the biases.
    first : int
        The batch index of the first row (module docstring), >= 0.

    Notes
    -----
    ``m(k, x)`` at controller sample ``k`` (0 after :meth:`reset`, then 1, 2, ...)
    returns ``(y, fresh)``: ``y`` (..., p) the held measurement and ``fresh`` (p,) the
    channels sampled at ``k``.
    """

    def __init__(self, suite: Suite, dt, seed: int = 0, first: int = 0):
        self.suite = as_instance(suite, "suite", Suite, "a r50lib.sensors.Suite")
        self.dt = as_finite_float(dt, "dt", positive=True)
        self.pattern = suite.fresh(self.dt)
        # A block of whole periods of the pattern: the noise of the samples taken in it.
        period = self.pattern.shape[0]
        self._block_steps = period * max(1, -(-_BLOCK // period))
        self._taken = np.tile(self.pattern, (self._block_steps // period, 1))
        self.seed = _nonnegative(seed, "seed")
        self.first = _nonnegative(first, "first")
        self.reset()

    def reset(self, first: int | None = None) -> None:
        """Back before the first sample (the same noise again), optionally for the rows
        ``first, first + 1, ...`` of a batch."""
        if first is not None:
            self.first = _nonnegative(first, "first")
        self._rngs = None
        self._held = None
        self._block = None
        self._next = 0

    def _start(self, rows: int) -> None:
        p = len(self.suite.names)
        self._rngs = [np.random.default_rng(np.random.SeedSequence(self.seed,
                                                                    spawn_key=(self.first + i,)))
                      for i in range(rows)]
        self._bias = np.array([self.suite.bias * rng.standard_normal(p) for rng in self._rngs])

    def __call__(self, k: int, x) -> tuple[np.ndarray, np.ndarray]:
        if k != self._next:
            raise ValueError(f"k: the measurement expects sample {self._next}, got {k}; call "
                             f"reset() to start again")
        x = np.asarray(x, float)
        single = x.ndim == 1
        xs = x[None] if single else x
        if self._rngs is None:
            self._start(xs.shape[0])
        elif len(self._rngs) != xs.shape[0]:
            raise ValueError(f"x: the measurement was started with {len(self._rngs)} rows, got "
                             f"{xs.shape[0]}")
        j = k % self._block_steps
        if j == 0:     # each row draws the noise of the samples of the next block only
            count = int(self._taken.sum())
            self._block = np.zeros((len(self._rngs),) + self._taken.shape)
            self._block[:, self._taken] = [rng.standard_normal(count) for rng in self._rngs]
            self._block *= self.suite.noise
        fresh = self.pattern[k % self.pattern.shape[0]]
        new = self.suite._h_unwrapped(xs) + self._bias + self._block[:, j]
        wrapped = self.suite._wrapped
        if wrapped.size:
            new[:, wrapped] = wrap_angle(new[:, wrapped])
        self._held = new if self._held is None else np.where(fresh, new, self._held)
        self._next = k + 1
        y = self._held.copy()
        return (y[0] if single else y), fresh


def _nonnegative(value, name: str) -> int:
    as_instance(value, name, numbers.Integral, "an integer >= 0")
    if value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


def measure(suite: Suite, states, dt, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The measurements of a recorded flight: ``states`` (N + 1, 17) at the samples of
    period ``dt`` measured by :class:`Measurement` (seeded), ``(y (N + 1, p), fresh
    (N + 1, p))``."""
    states = np.asarray(states, float)
    if states.ndim != 2 or states.shape[1] != NSTATES:
        raise ValueError(f"states must have shape (N + 1, {NSTATES}), got {states.shape}")
    m = Measurement(suite, dt, seed)
    ys, fresh = zip(*(m(k, x) for k, x in enumerate(states)), strict=True)
    return np.array(ys), np.array(fresh)

