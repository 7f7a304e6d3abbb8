"""Dryden turbulence at low altitude (MIL-F-8785C, MIL-HDBK-1797): gusts for a flight.

The module holds one concept: Dryden turbulence.

The paper leaves wind to future work. This module gives the standard's continuous
random turbulence in its Dryden form, for altitudes below 1000 ft, as gust velocities
(NED, ft/s) sampled on a flight's time grid.

**Scale lengths and intensities** (low altitude, h in ft, ``W20`` the mean wind speed at
20 ft: light 15 kt, moderate 30 kt, severe 45 kt):

.. math::

    L_w = h, \\quad L_u = L_v = \\frac{h}{(0.177 + 0.000823 h)^{1.2}}, \\qquad
    \\sigma_w = 0.1\\, W_{20}, \\quad
    \\sigma_u = \\sigma_v = \\frac{\\sigma_w}{(0.177 + 0.000823 h)^{0.4}}.

At h = 1000 ft both ratios are 1: the field is isotropic there, as the standard's
medium-altitude model is. Source: the standard's text was not available here; these are
the formulas that JSBSim's ``FGWinds.cpp`` implements and attributes to MIL-F-8785C
Figs. 10 and 11, and that other open implementations give identically (e.g. the Modelica
Standard Library's Dryden example: ``L_w = h``, ``sigma_w = 0.1 W20``).

**Spectra** (spatial frequency :math:`\\Omega` in rad/ft, one-sided: they integrate to
:math:`\\sigma^2` over :math:`0 \\le \\Omega < \\infty`), in MIL-F-8785C's convention:

.. math::

    \\Phi_u(\\Omega) = \\sigma_u^2 \\frac{2 L_u}{\\pi} \\frac{1}{1 + (L_u \\Omega)^2}, \\qquad
    \\Phi_{v,w}(\\Omega) = \\sigma^2 \\frac{L}{\\pi}
        \\frac{1 + 3 (L \\Omega)^2}{(1 + (L \\Omega)^2)^2}.

MIL-HDBK-1797 writes the lateral and vertical spectra with ``2L`` in place of ``L``
(:math:`\\sigma^2 \\frac{2L}{\\pi} \\frac{1 + 12 (L\\Omega)^2}{(1 + 4 (L\\Omega)^2)^2}`)
and halves those scale lengths (``L_u = 2 L_v``, ``2 L_w = h``): the same spectra (as
the MathWorks Aerospace Blockset documents its Dryden blocks; the handbook's text was not
available here either, and the tests check the algebra). The scale lengths here, and in
:class:`DrydenParameters`, are **8785C's** (``L_v = L_u``, ``L_w = h``).

**Frozen turbulence.** Taylor's hypothesis turns the spatial field into a time signal
seen by an aircraft moving through it at speed ``V``: :math:`\\omega = V \\Omega`. With
``T = L / V`` the autocovariances at lag :math:`\\tau` and the one-sided spectra per Hz
(:func:`dryden_psd`, the convention of ``scipy.signal.welch``'s default density) are

.. math::

    R_u = \\sigma_u^2 e^{-|\\tau|/T_u}, \\quad
    R_{v,w} = \\sigma^2 e^{-|\\tau|/T} \\left(1 - \\frac{|\\tau|}{2T}\\right), \\qquad
    G_u(f) = \\frac{4 \\sigma_u^2 T_u}{1 + (2\\pi f T_u)^2}, \\quad
    G_{v,w}(f) = 2 \\sigma^2 T \\frac{1 + 3 (2\\pi f T)^2}{(1 + (2\\pi f T)^2)^2}.

``V -> 0`` (hover, the paper's operating point) degenerates: the field would not move.
:func:`transport_speed` documents the speed used instead.

**Realization.** Each component is white noise through its shaping filter, the
longitudinal one :math:`\\sigma_u \\sqrt{2 T_u} / (1 + T_u s)` and the others
:math:`\\sigma \\sqrt{T} (1 + \\sqrt{3}\\, T s) / (1 + T s)^2` (unit-intensity noise).
The filters are **discretized exactly** at the sample period ``dt``:
``x_{k+1} = Phi x_k + w_k`` with ``Phi = expm(A dt)`` and ``w_k ~ N(0, Q)``,
``Q = P - Phi P Phi'``, where ``P`` is the stationary covariance
(``A P + P A' + B B' = 0``). This ``Q`` is the integral
:math:`\\int_0^{dt} e^{As} B B^T e^{A^T s} ds` of Van Loan's method (the two agree for a
stable filter; the tests check it), and it makes ``P`` exactly stationary for the discrete
recursion. The first state is drawn from ``N(0, P)``, so there is no start-up transient,
and the samples have exactly the continuous process's autocovariance at every lag of
whole samples, for any ``dt``. (An Euler-discretized filter, common in flight
simulators, is only right for ``dt << T``.)

**Axes.** The longitudinal component ``u`` points along ``heading`` (rad, azimuth from
north), ``v`` to its right, ``w`` down; the standard aligns ``u`` at low altitude with
the horizontal mean wind relative to the aircraft. The result is NED, ft/s: the velocity
of the air mass, which a flight model subtracts (rotated to body axes) from the body
velocity to get the air-relative one (the ``wind`` of a flight).

Left out: the gust angular rates ``p_g, q_g, r_g`` of the standard (a flight model whose
wind is a velocity has no input for them), the medium/high-altitude model, and the
standard's logarithmic mean-wind profile (``mean_wind`` is one steady vector that the
caller chooses).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from . import frames
from ._validation import as_choice, as_finite_array, as_finite_float

__all__ = ["KNOT", "INTENSITIES", "MIN_ALTITUDE", "MAX_ALTITUDE", "DrydenParameters", "GustFilter",
           "dryden_parameters", "transport_speed", "dryden_psd", "dryden_autocovariance",
           "gust_filter", "dryden"]

#: One knot in ft/s (1852 m per hour, by definition).
KNOT = 1852.0 / (0.3048 * 3600.0)
#: Mean wind speed at 20 ft (knots) of the standard's named turbulence intensities.
INTENSITIES = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Altitudes (ft) below this use the values at this altitude: the standard's curves start
#: at 10 ft (the same clip as JSBSim's), and L_w = h -> 0 has no physical meaning.
MIN_ALTITUDE = 10.0
#: Upper end (ft) of the low-altitude model; the medium/high-altitude model (probability
#: of exceedance tables) is not implemented.
MAX_ALTITUDE = 1000.0

#: Mask of the longitudinal component (the first-order filter) in (u, v, w).
_LONGITUDINAL = np.array([True, False, False])
#: State slices of (u, v, w) in the 5-state filter.
_STATES = (slice(0, 1), slice(1, 3), slice(3, 5))
#: Normal deviates held at once while realizing (bounds the memory of large batches).
_CHUNK = 2_000_000
#: Relative tolerance on the step of a uniform grid ``t``.
_GRID_RTOL = 1e-6


@dataclass(frozen=True)
class DrydenParameters:
    """Scale lengths and intensities of the three gust components (MIL-F-8785C convention).

    Attributes
    ----------
    altitude : float
        Altitude in ft the formulas were evaluated at (``max(h, MIN_ALTITUDE)``).
    scale_lengths : (3,) numpy.ndarray
        ``L_u, L_v, L_w`` in ft, each > 0 (8785C's: ``L_v = L_u``, ``L_w = h``).
    sigmas : (3,) numpy.ndarray
        ``sigma_u, sigma_v, sigma_w`` in ft/s, each >= 0.
    wind_20ft : float or None
        The wind speed at 20 ft (ft/s) behind named intensities; None for given sigmas.
    """

    altitude: float
    scale_lengths: np.ndarray
    sigmas: np.ndarray
    wind_20ft: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "altitude", as_finite_float(self.altitude, "altitude", positive=True))
        lengths = as_finite_array(self.scale_lengths, "scale_lengths", shape=(3,))
        if not np.all(lengths > 0):
            raise ValueError(f"scale_lengths must be > 0 ft, got {lengths.tolist()}")
        sigmas = _as_sigmas(self.sigmas, "sigmas")
        for name, arr in (("scale_lengths", lengths), ("sigmas", sigmas)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.wind_20ft is not None:
            object.__setattr__(self, "wind_20ft",
                               as_finite_float(self.wind_20ft, "wind_20ft", nonnegative=True))


@dataclass(frozen=True)
class GustFilter:
    """The three shaping filters and their exact discretization at one sample period.

    States: ``[u]``, ``[v_1, v_2]``, ``[w_1, w_2]`` (5, dimensionless, unit-scale).
    Continuous: ``x' = A x + B n`` with ``n`` unit-intensity white noise (3 channels,
    ``E[n(t) n(s)'] = I delta(t - s)``), gusts ``C x`` (ft/s, body-like axes u, v, w).
    Discrete: ``x_{k+1} = Phi x_k + w_k``, ``w_k ~ N(0, Q)``, stationary ``x ~ N(0, P)``.

    Attributes
    ----------
    dt : float
        Sample period in s.
    speed : float
        Transport speed ``V`` in ft/s (:func:`transport_speed`).
    A, B, C : numpy.ndarray
        Continuous filters, shapes (5, 5), (5, 3), (3, 5).
    Phi, Q, P : (5, 5) numpy.ndarray
        ``expm(A dt)`` (upper triangular), the discrete noise covariance and the
        stationary covariance (``P = Phi P Phi' + Q`` exactly by construction).
    """

    dt: float
    speed: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Phi: np.ndarray
    Q: np.ndarray
    P: np.ndarray


def dryden_parameters(altitude, intensity="light") -> DrydenParameters:
    """Scale lengths and intensities of the low-altitude Dryden model.

    Parameters
    ----------
    altitude : float
        Height above ground in ft, ``0 < altitude <= MAX_ALTITUDE`` (1000 ft). Below
        ``MIN_ALTITUDE`` (10 ft) the 10 ft values are used (documented clamp, as JSBSim
        does): the standard's curves start there and ``L_w = h`` would vanish.
    intensity : {"light", "moderate", "severe"} or (3,) array_like
        A named intensity (wind at 20 ft of 15, 30 or 45 kt; ``sigma_w = 0.1 W20``) or
        the three intensities ``sigma_u, sigma_v, sigma_w`` in ft/s (>= 0) to use with
        this altitude's scale lengths.

    Returns
    -------
    DrydenParameters

    Examples
    --------
    At 1000 ft the low-altitude model is isotropic (both ratios are 1):

    >>> p = dryden_parameters(1000.0, "moderate")
    >>> p.scale_lengths.tolist(), np.round(p.sigmas, 4).tolist()
    ([1000.0, 1000.0, 1000.0], [5.0634, 5.0634, 5.0634])
    >>> np.round(dryden_parameters(100.0).scale_lengths, 1).tolist()
    [505.2, 505.2, 100.0]
    """
    h = as_finite_float(altitude, "altitude", positive=True)
    if h > MAX_ALTITUDE:
        raise ValueError(f"altitude must be <= {MAX_ALTITUDE:g} ft (the low-altitude Dryden model; "
                         f"the medium/high-altitude model is not implemented), got {altitude!r}")
    w20, sigmas = _intensity(intensity)
    h = max(h, MIN_ALTITUDE)
    k = 0.177 + 0.000823 * h
    L_u = h / k ** 1.2
    if sigmas is None:
        sigma_w = 0.1 * w20
        sigma_u = sigma_w / k ** 0.4
        sigmas = np.array([sigma_u, sigma_u, sigma_w])
    return DrydenParameters(h, np.array([L_u, L_u, h]), sigmas, w20)


def transport_speed(airspeed, params, *, mean_wind=None, min_speed=None) -> float:
    """The speed ``V`` (ft/s) at which the frozen field passes the aircraft.

    ``V = max(airspeed, |mean_wind|, min_speed)``, with ``min_speed`` defaulting to the
    largest of the three intensities (``sigma_u`` for a named intensity).

    Why: Taylor's hypothesis needs the speed of the air relative to the aircraft. In
    forward flight in calm air that is the airspeed; at hover, the paper's operating
    point, it is the mean wind that carries the field past the aircraft, so the larger of
    the two is used. It is one number because the Dryden process is stationary, while the
    true relative speed ``|V_ground - W|`` changes along a trajectory: the larger of the
    two is exact in both limits (hover in a wind, flight in calm air) and otherwise an
    approximation (a caller who knows the relative speed passes it as ``airspeed`` and
    adds the steady wind to the gusts itself). With neither, the field is not frozen at
    all: it decorrelates on its own large-eddy time ``L / sigma``, the time a speed of
    ``sigma`` gives (the energetic eddies sweep the small ones past a fixed point at about
    their rms speed). That floor is a modelling assumption, not part of the standard;
    pass ``min_speed`` to choose another.

    Parameters
    ----------
    airspeed : float
        Speed of the aircraft through the air mass, ft/s, >= 0.
    params : DrydenParameters
    mean_wind : (3,) array_like, optional
        Steady wind (NED, ft/s); its magnitude carries the field.
    min_speed : float, optional
        Floor in ft/s, > 0. Default: ``max(params.sigmas)``.

    Returns
    -------
    float
        ``V`` in ft/s; 0 only if every sigma is zero and nothing moves.
    """
    airspeed = as_finite_float(airspeed, "airspeed", nonnegative=True)
    params = _as_parameters(params)
    wind = _as_mean_wind(mean_wind)
    if min_speed is None:
        floor = float(params.sigmas.max())
    else:
        floor = as_finite_float(min_speed, "min_speed", positive=True)
    carried = 0.0 if wind is None else float(np.linalg.norm(wind))
    return max(airspeed, carried, floor)


def dryden_psd(f, speed, params) -> np.ndarray:
    """Analytic Dryden spectra: **one-sided, per Hz**, of the three components.

    ``G(f) = (2 pi / V) Phi(2 pi f / V)`` with the spatial spectra of the module
    docstring, so that ``integral_0^inf G df = sigma^2``: the density
    ``scipy.signal.welch(x, fs=1/dt)`` estimates by default, to overlay directly.

    Parameters
    ----------
    f : array_like
        Frequencies in Hz, >= 0.
    speed : float
        Transport speed ``V`` in ft/s, > 0 (:func:`transport_speed`).
    params : DrydenParameters

    Returns
    -------
    numpy.ndarray, shape f.shape + (3,)
        ``G_u, G_v, G_w`` in (ft/s)^2/Hz.

    Examples
    --------
    At f = 0 the longitudinal density is ``4 sigma^2 T``:

    >>> p = DrydenParameters(100.0, [500.0, 500.0, 100.0], [4.0, 4.0, 2.0])
    >>> dryden_psd([0.0], 50.0, p)[0].tolist()  # 4*16*10, 2*16*10, 2*4*2
    [640.0, 320.0, 16.0]
    """
    f = as_finite_array(f, "f")
    if np.any(f < 0):
        raise ValueError("f must be >= 0 Hz (one-sided spectra)")
    T = _time_scales(speed, params)
    sigma2 = params.sigmas ** 2
    x2 = (2.0 * np.pi * f[..., None] * T) ** 2
    longitudinal = 4.0 * sigma2 * T / (1.0 + x2)
    transverse = 2.0 * sigma2 * T * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    return np.where(_LONGITUDINAL, longitudinal, transverse)


def dryden_autocovariance(lag, speed, params) -> np.ndarray:
    """Analytic autocovariance ``R(lag)`` of the three components (module docstring).

    Parameters
    ----------
    lag : array_like
        Time lags in s (the sign does not matter).
    speed : float
        Transport speed ``V`` in ft/s, > 0.
    params : DrydenParameters

    Returns
    -------
    numpy.ndarray, shape lag.shape + (3,)
        ``R_u, R_v, R_w`` in (ft/s)^2; ``R(0) = sigma^2``.
    """
    lag = as_finite_array(lag, "lag")
    T = _time_scales(speed, params)
    s = np.abs(lag)[..., None] / T
    decay = params.sigmas ** 2 * np.exp(-s)
    return np.where(_LONGITUDINAL, decay, decay * (1.0 - 0.5 * s))


def gust_filter(dt, speed, params) -> GustFilter:
    """The shaping filters of the three components, exactly discretized at ``dt``.

    With ``a = V / L`` per component, the longitudinal filter is the scalar
    ``x' = -a x + sqrt(2 a) n``, gust ``sigma_u x``; the lateral and vertical filters are
    the cascade ``x_2' = -a x_2 + sqrt(a) n``, ``x_1' = -a x_1 + a x_2``, gust
    ``sigma ((1 - sqrt 3) x_1 + sqrt 3 x_2)``: the transfer functions of the module
    docstring with states scaled to unit size, whose stationary covariances are
    ``1`` and ``[[1/4, 1/4], [1/4, 1/2]]``. With ``s = a dt``, ``Phi`` is ``exp(-s)``
    and ``exp(-s) [[1, s], [0, 1]]``; ``Q = P - Phi P Phi'`` (module docstring).

    Parameters
    ----------
    dt : float
        Sample period in s, > 0.
    speed : float
        Transport speed ``V`` in ft/s, > 0.
    params : DrydenParameters

    Returns
    -------
    GustFilter
    """
    dt = as_finite_float(dt, "dt", positive=True)
    a = 1.0 / _time_scales(speed, params)
    A, B, C, Phi, P = (np.zeros(shape) for shape in ((5, 5), (5, 3), (3, 5), (5, 5), (5, 5)))
    for i, (rows, sigma) in enumerate(zip(_STATES, params.sigmas, strict=True)):
        decay = np.exp(-a[i] * dt)
        if _LONGITUDINAL[i]:
            A[rows, rows] = -a[i]
            B[rows, i] = np.sqrt(2.0 * a[i])
            C[i, rows] = sigma
            Phi[rows, rows] = decay
            P[rows, rows] = 1.0
        else:
            A[rows, rows] = [[-a[i], a[i]], [0.0, -a[i]]]
            B[rows, i] = [0.0, np.sqrt(a[i])]
            C[i, rows] = [sigma * (1.0 - np.sqrt(3.0)), sigma * np.sqrt(3.0)]
            Phi[rows, rows] = [[decay, a[i] * dt * decay], [0.0, decay]]
            P[rows, rows] = [[0.25, 0.25], [0.25, 0.5]]
    Q = P - Phi @ P @ Phi.T
    return GustFilter(dt, float(speed), A, B, C, Phi, 0.5 * (Q + Q.T), P)


def dryden(t, airspeed, altitude, intensity="light", seed=None, *, heading=0.0, mean_wind=None,
           samples=None, min_speed=None) -> np.ndarray:
    """Dryden gust velocities (NED, ft/s) sampled on a uniform time grid.

    The three components are independent stationary Gaussian processes with the Dryden
    spectra of :func:`dryden_parameters` at this altitude, transported at
    :func:`transport_speed` ``V``, realized by :func:`gust_filter` (exact at the grid's
    step, started in the stationary distribution), rotated from (u along ``heading``, v
    to its right, w down) to NED, plus ``mean_wind`` when given. The result is the
    ``wind`` array of a flight flown on the same grid.

    Parameters
    ----------
    t : (n,) array_like
        Uniformly spaced, increasing times in s, n >= 2 (a constant step to 1e-6
        relative). A non-uniform grid is refused: the exact discretization is per step
        size, and a flight's grid is uniform.
    airspeed : float
        Speed through the air mass in ft/s, >= 0 (:func:`transport_speed`).
    altitude : float
        Height above ground in ft, ``0 < altitude <= 1000`` (clamped below 10 ft,
        :func:`dryden_parameters`).
    intensity : {"light", "moderate", "severe"} or (3,) array_like
        Named intensity or ``sigma_u, sigma_v, sigma_w`` in ft/s.
    seed : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Passed to ``numpy.random.default_rng``: the same seed gives the same gusts.
    heading : float, default 0
        Azimuth (rad, from north, positive east) of the longitudinal component; the
        standard aligns it with the horizontal mean wind relative to the aircraft.
    mean_wind : (3,) array_like, optional
        Steady wind (NED, ft/s) added to the gusts; it also carries the field
        (:func:`transport_speed`).
    samples : int, optional
        Number of independent realizations (>= 1). Realization ``i`` is the same for
        every ``samples > i`` with one seed, so a Monte-Carlo run can grow; successive
        calls with one ``Generator`` as ``seed`` continue the same sequence, so a batch
        can also be drawn in pieces.
    min_speed : float, optional
        Floor of the transport speed, ft/s (:func:`transport_speed`).

    Returns
    -------
    numpy.ndarray
        Shape (n, 3), or (samples, n, 3) when ``samples`` is given: N, E, D in ft/s.

    Examples
    --------
    >>> t = np.arange(0.0, 165.0, 0.01)
    >>> gusts = dryden(t, airspeed=10.0, altitude=100.0, intensity="moderate", seed=1)
    >>> gusts.shape, dryden(t, 10.0, 100.0, "moderate", seed=1, samples=4).shape
    ((16500, 3), (4, 16500, 3))
    >>> bool(np.array_equal(gusts, dryden(t, 10.0, 100.0, "moderate", seed=1)))
    True
    """
    t, dt = _uniform_grid(t)
    params = dryden_parameters(altitude, intensity)
    heading = as_finite_float(heading, "heading")
    wind = _as_mean_wind(mean_wind)
    count = 1 if samples is None else _as_samples(samples)
    speed = transport_speed(airspeed, params, mean_wind=wind, min_speed=min_speed)
    rng = _as_rng(seed)
    if speed == 0.0:  # every sigma is zero: no turbulence
        gusts = np.zeros((count, t.size, 3))
    else:
        gusts = _realize(gust_filter(dt, speed, params), t.size, count, rng,
                         frames.body_to_local(0.0, 0.0, heading))
    if wind is not None:
        gusts += wind
    return gusts[0] if samples is None else gusts


def _realize(filt: GustFilter, n: int, count: int, rng: np.random.Generator,
             axes: np.ndarray) -> np.ndarray:
    """``count`` stationary realizations of ``n`` samples of ``axes @ C x``, shape (count, n, 3).

    The deviates are drawn per realization in order, in chunks, and every operation acts
    on one realization at a time in a fixed order (elementwise sums, ``lfilter`` along
    time), so realization i is bitwise the same whatever ``count`` and the chunking. The
    recursion runs state by state from the last (``Phi`` is upper triangular), each a
    first-order filter driven by its noise and the states below it.
    """
    from scipy.signal import lfilter  # at first use: scipy.signal takes a second to import
    noise_factor, start_factor = _block_factor(filt.Q), _block_factor(filt.P)
    out = np.empty((count, n, 3))
    per_chunk = max(1, _CHUNK // (5 * n))
    for first in range(0, count, per_chunk):
        e = rng.standard_normal((min(per_chunk, count - first), 5, n))
        x = np.empty_like(e)
        x[:, :, 0] = _mix(start_factor, e[:, :, 0])
        w = _mix(noise_factor, e[:, :, 1:])
        for i in reversed(range(5)):
            drive = w[:, i]  # scratch: w[:, i] is not used again
            for j in np.flatnonzero(filt.Phi[i, i + 1:]) + i + 1:
                drive += filt.Phi[i, j] * x[:, j, :-1]
            x[:, i, 1:] = lfilter([1.0], [1.0, -filt.Phi[i, i]], drive, axis=1,
                                  zi=filt.Phi[i, i] * x[:, i, :1])[0]
        out[first:first + e.shape[0]] = np.swapaxes(_mix(axes @ filt.C, x), 1, 2)
    return out


def _mix(F: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``F`` applied along axis 1 of ``z``, by elementwise sums over F's nonzero entries."""
    out = np.zeros((z.shape[0], F.shape[0]) + z.shape[2:])
    for i, j in zip(*np.nonzero(F), strict=True):
        out[:, i] += F[i, j] * z[:, j]
    return out


def _block_factor(M: np.ndarray) -> np.ndarray:
    """``F`` with ``F F' = M`` for the block-diagonal covariances of the three filters.

    Per block, by eigenvalues clipped at zero: the discrete noise covariance of a
    lateral/vertical filter is nearly singular when ``dt << T`` (its small eigenvalue is
    of order ``(dt/T)^3``), where a Cholesky factorization can fail on rounding.
    """
    F = np.zeros_like(M)
    for rows in _STATES:
        values, vectors = np.linalg.eigh(M[rows, rows])
        F[rows, rows] = vectors * np.sqrt(np.clip(values, 0.0, None))
    return F


def _time_scales(speed, params) -> np.ndarray:
    """``T = L / V`` (s) of the three components, after checking ``speed`` and ``params``."""
    speed = as_finite_float(speed, "speed", positive=True)
    return _as_parameters(params).scale_lengths / speed


def _intensity(intensity) -> tuple[float | None, np.ndarray | None]:
    """``(W20 in ft/s, None)`` for a named intensity, ``(None, sigmas)`` for three sigmas."""
    if isinstance(intensity, str):
        return INTENSITIES[as_choice(intensity, "intensity", tuple(INTENSITIES))] * KNOT, None
    return None, _as_sigmas(intensity, "intensity")


def _as_sigmas(value, name: str) -> np.ndarray:
    sigmas = as_finite_array(value, name, shape=(3,))
    if np.any(sigmas < 0):
        raise ValueError(f"{name} (sigma_u, sigma_v, sigma_w) must be >= 0 ft/s, got {sigmas.tolist()}")
    return sigmas


def _as_parameters(params) -> DrydenParameters:
    if not isinstance(params, DrydenParameters):
        raise TypeError(f"params must be a DrydenParameters (see dryden_parameters), "
                        f"got {type(params).__name__}")
    return params


def _as_mean_wind(mean_wind) -> np.ndarray | None:
    return None if mean_wind is None else as_finite_array(mean_wind, "mean_wind", shape=(3,))


def _as_samples(samples) -> int:
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral):
        raise TypeError(f"samples must be an int >= 1 or None, got {samples!r}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    return int(samples)


def _as_rng(seed) -> np.random.Generator:
    try:
        return np.random.default_rng(seed)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"seed must be None, an int >= 0, a SeedSequence or a Generator: {exc}") from None


def _uniform_grid(t) -> tuple[np.ndarray, float]:
    """``(t, dt)`` for a uniformly spaced increasing grid, else ValueError naming ``t``."""
    t = as_finite_array(t, "t", ndim=1)
    if t.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {t.size}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    if not dt > 0 or np.max(np.abs(steps - dt)) > _GRID_RTOL * dt:
        raise ValueError(f"t must be increasing and uniformly spaced (one step to {_GRID_RTOL:g} "
                         f"relative), got steps from {steps.min():.6g} to {steps.max():.6g} s")
    return t, float(dt)
