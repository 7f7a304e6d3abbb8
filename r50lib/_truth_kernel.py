"""Compiled sample of a batch of flights on the truth model, with numba: its step and its law.

The quasi-nonlinear R-50 of :mod:`r50lib.nonlinear` (its module docstring gives the
equations) and the classical fourth-order Runge-Kutta step with the input held
(:func:`r50lib.sampled.rk4_step`) run here as plain loops over the rows of a batch,
compiled by numba, so that a step costs its arithmetic and no Python-level call. The
NumPy implementation (:meth:`r50lib.nonlinear.R50.f_unchecked`) stays the reference: the
tests require the two to agree to 1e-12 relative. The law that closes the loop of a
batch at each sample, the flight-worthy tracker's (:meth:`r50lib.tracker.Tracker.__call__`,
whose NumPy arithmetic stays its reference), runs here too (:func:`tracker_law`): with
the step, it is the whole per-sample arithmetic of a batch of tracker flights. A single
flight of the tracker or of the paper's law (:class:`r50lib.controller.PaperLaw`, eq. 33,
saturated by eq. 56) runs here whole, its samples in one compiled loop
(:func:`fly_tracker`, :func:`fly_paper_law`, called by :func:`r50lib.flight.integrate`
through the controller's ``_fly_compiled``): the law, the step and the divergence stop of
each sample, the controller's integrals carried from one to the next as its NumPy
samples carry them. A batch of tracker flights runs a block of samples in one call
(:func:`fly_tracker_rows`), its RK4 steps on the batch laid out by columns (state
outer, rows inner: :func:`_f_columns`), so that the compiler vectorizes the arithmetic
over the aircraft; each row's arithmetic is the row kernels', to rounding. The module
holds one concept, that sample compiled (alone or a flight of them), and the probe that
says whether it runs here.

The model comes in its sparse form (``R50._sparse``): the nonzero coefficients of the
aerodynamic and rotor matrix ``[A B]`` (the hover linear model with gravity and the
kinematic rows taken out), ``coef`` of shape (M, nnz) with M = 1 (one model, shared by
every row) or M = S (row s flies with model s), their rows and columns, and ``g`` (M,).
A state ``x`` is (S, 17), an input ``u`` (S, 4). A wind (N, E, D, ft/s) is (W, 3), W = 1
for a wind shared by every row or W = S, and (0, 3) for calm. Over a sample it is linear
in time, as :func:`r50lib.flight.integrate` interpolates a record on its grid: ``start +
(s / substeps) slope`` at the stage time ``s`` (in substeps) of the sample.

:mod:`r50lib.sampled` (for the step and the flights) and :mod:`r50lib.tracker` (for the
batched law) import this module at their first call that may run compiled, when numba loads
(:func:`r50lib._numba.load`), and use it when :func:`probe` passes; otherwise each says once
that it runs on its slower reference path.
"""

from __future__ import annotations

import math

import numpy as np

from . import _numba

__all__ = ["probe", "probe_batch", "derivative", "rk4_stages", "rk4_sample", "tracker_law",
           "fly_paper_law", "fly_tracker", "fly_tracker_rows"]

_NSTATES, _NINPUTS = 17, 4
_IU, _IV, _IP, _IQ, _IPHI, _ITHETA, _IW, _IR, _IPSI = 0, 1, 2, 3, 4, 5, 8, 9, 13

_jit = _numba.jit


@_jit
def _f_row(coef, rows, cols, g, x, u, windy, wn, we, wd, xu, out):
    """The derivative of one row (module docstring; :meth:`r50lib.nonlinear.R50.f_unchecked`)
    into ``out`` (17,), with ``xu`` (18,) as scratch: ``[x_air[:14], u]``."""
    ub, vb, p, q = x[_IU], x[_IV], x[_IP], x[_IQ]
    phi, theta, wb, r, psi = x[_IPHI], x[_ITHETA], x[_IW], x[_IR], x[_IPSI]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    for i in range(14):
        xu[i] = x[i]
    for i in range(_NINPUTS):
        xu[14 + i] = u[i]
    if windy:
        # frames.body_from_local: yaw, pitch, roll in turn.
        f = cp * wn + sp * we
        gl = cp * we - sp * wn
        h = st * f + ct * wd
        xu[_IU] = ub - (ct * f - st * wd)
        xu[_IV] = vb - (cf * gl + sf * h)
        xu[_IW] = wb - (cf * h - sf * gl)
    for i in range(_NSTATES):
        out[i] = 0.0
    for i in range(coef.size):
        out[rows[i]] += coef[i] * xu[cols[i]]
    # nonlinear._exact_terms with the ground velocity.
    turn = q * sf + r * cf
    out[_IU] += r * vb - q * wb - g * st
    out[_IV] += p * wb - r * ub + g * sf * ct
    out[_IW] += q * ub - p * vb + g * (cf * ct - 1.0)
    out[_IPHI] += p + turn * st / ct
    out[_ITHETA] += q * cf - r * sf
    out[_IPSI] += turn / ct
    # frames.north_east_up of (u, v, w); D = -up.
    h = sf * vb + cf * wb
    gl = cf * vb - sf * wb
    f = ct * ub + st * h
    out[14] += cp * f - sp * gl
    out[15] += sp * f + cp * gl
    out[16] += -(st * ub - ct * h)


@_jit
def derivative(coef, rows, cols, g, x, u, wind):
    """``f(x, u, wind)`` of every row: (S, 17). ``wind`` is (W, 3) with W = 1 or S, or
    (0, 3) for calm."""
    S = x.shape[0]
    out = np.empty((S, _NSTATES))
    xu = np.empty(_NSTATES + 1)
    M, W = coef.shape[0], wind.shape[0]
    for s in range(S):
        m = s if M > 1 else 0
        w = s if W > 1 else 0
        if W:
            _f_row(coef[m], rows, cols, g[m], x[s], u[s], True, wind[w, 0], wind[w, 1],
                   wind[w, 2], xu, out[s])
        else:
            _f_row(coef[m], rows, cols, g[m], x[s], u[s], False, 0.0, 0.0, 0.0, xu, out[s])
    return out


@_jit
def _rk4_row(coef, rows, cols, g, x, u, h, windy, w0, wh, w1, xu, k1, k2, k3, k4, xs):
    """One RK4 step of one row in place (``x`` (17,)): stages at the winds w0, wh, w1 (3,)."""
    half = 0.5 * h
    _f_row(coef, rows, cols, g, x, u, windy, w0[0], w0[1], w0[2], xu, k1)
    for i in range(_NSTATES):
        xs[i] = x[i] + half * k1[i]
    _f_row(coef, rows, cols, g, xs, u, windy, wh[0], wh[1], wh[2], xu, k2)
    for i in range(_NSTATES):
        xs[i] = x[i] + half * k2[i]
    _f_row(coef, rows, cols, g, xs, u, windy, wh[0], wh[1], wh[2], xu, k3)
    for i in range(_NSTATES):
        xs[i] = x[i] + h * k3[i]
    _f_row(coef, rows, cols, g, xs, u, windy, w1[0], w1[1], w1[2], xu, k4)
    sixth = h / 6.0
    for i in range(_NSTATES):
        x[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@_jit
def rk4_stages(coef, rows, cols, g, x, u, h, w0, wh, w1):
    """One RK4 step of ``h`` of every row with the winds at its start, middle and end
    given, each (W, 3) with W = 1 or S, or (0, 3) for calm (all three alike). Returns the
    new state (S, 17)."""
    S = x.shape[0]
    out = x.copy()
    xu = np.empty(_NSTATES + 1)
    k1, k2, k3 = np.empty(_NSTATES), np.empty(_NSTATES), np.empty(_NSTATES)
    k4, xs = np.empty(_NSTATES), np.empty(_NSTATES)
    M, W = coef.shape[0], w0.shape[0]
    calm = np.zeros(3)
    for s in range(S):
        m = s if M > 1 else 0
        if W:
            w = s if W > 1 else 0
            _rk4_row(coef[m], rows, cols, g[m], out[s], u[s], h, True, w0[w], wh[w], w1[w],
                     xu, k1, k2, k3, k4, xs)
        else:
            _rk4_row(coef[m], rows, cols, g[m], out[s], u[s], h, False, calm, calm, calm,
                     xu, k1, k2, k3, k4, xs)
    return out


@_jit(inline=True)
def _stage_winds(start, slope, w, j, substeps, w0, wh, w1):
    """The wind ``start[w] + (s / substeps) slope[w]`` at the three stage times ``s`` of
    substep ``j`` into ``w0, wh, w1`` (3,)."""
    a, b, c = j / substeps, (j + 0.5) / substeps, (j + 1) / substeps
    for i in range(3):
        w0[i] = start[w, i] + a * slope[w, i]
        wh[i] = start[w, i] + b * slope[w, i]
        w1[i] = start[w, i] + c * slope[w, i]


@_jit(inline=True)
def _sample_row(coef, rows, cols, g, x, u, h, substeps, start, slope, w, w0, wh, w1, xu,
                k1, k2, k3, k4, xs):
    """``substeps`` RK4 steps of one row in place (``x`` (17,)), ``u`` held, the wind
    ``start[w] + (s / substeps) slope[w]`` at stage time ``s`` (``start``, ``slope``
    (W, 3); calm when W = 0); ``w0, wh, w1`` (3,) are scratch."""
    windy = start.shape[0] > 0
    for j in range(substeps):
        if windy:
            _stage_winds(start, slope, w, j, substeps, w0, wh, w1)
        _rk4_row(coef, rows, cols, g, x, u, h, windy, w0, wh, w1, xu, k1, k2, k3, k4, xs)


@_jit
def rk4_sample(coef, rows, cols, g, x, u, h, substeps, start, slope):
    """``substeps`` RK4 steps of ``h`` of every row, ``u`` held: one sample period.

    The wind at stage time ``s`` (in substeps, s = j, j + 1/2, j + 1 for substep j) is
    ``start + (s / substeps) slope`` (module docstring), both (W, 3) with W = 1 or S, or
    (0, 3) for calm. Returns the new state (S, 17).
    """
    S = x.shape[0]
    out = x.copy()
    xu = np.empty(_NSTATES + 1)
    k1, k2, k3 = np.empty(_NSTATES), np.empty(_NSTATES), np.empty(_NSTATES)
    k4, xs = np.empty(_NSTATES), np.empty(_NSTATES)
    w0, wh, w1 = np.zeros(3), np.zeros(3), np.zeros(3)
    M, W = coef.shape[0], start.shape[0]
    for s in range(S):
        m = s if M > 1 else 0
        w = s if W > 1 else 0
        for j in range(substeps):      # _sample_row written out: a batch's rows run faster
            if W:
                _stage_winds(start, slope, w, j, substeps, w0, wh, w1)
            _rk4_row(coef[m], rows, cols, g[m], out[s], u[s], h, W > 0, w0, wh, w1,
                     xu, k1, k2, k3, k4, xs)
    return out


@_jit(inline=True)
def _tracker_row(x, plan_x, plan_u, gains_t, xi, first, limit, climb, lower, upper, dt, u,
                 xi_next, seen, product):
    """The tracker's law (:func:`tracker_law`) for one row: ``u`` (4,) and ``xi_next`` (3,)
    from ``x`` (17,) and ``xi`` (3,, not read when ``first``); ``seen`` (20,) and
    ``product`` (4,) are scratch."""
    for i in range(_NSTATES):
        seen[i] = x[i] - plan_x[i]
    for i in range(3):
        seen[_NSTATES + i] = 0.0 if first else xi[i]
    n, e, d = seen[14], seen[15], seen[16]
    norm = math.sqrt(n * n + e * e)
    if norm != norm:
        scale = norm
    else:
        scale = min(1.0, limit / max(norm, 1e-300))
    seen[14], seen[15] = n * scale, e * scale
    if d == d:
        seen[16] = min(max(d, -climb), climb)
    for j in range(_NINPUTS):
        product[j] = 0.0
    for i in range(_NSTATES + 3):
        for j in range(_NINPUTS):
            product[j] += seen[i] * gains_t[i, j]
    free = True
    for j in range(_NINPUTS):
        wanted = plan_u[j] - product[j]
        clipped = min(max(wanted, lower[j]), upper[j]) if wanted == wanted else wanted
        u[j] = clipped
        free = free and clipped == wanted
    gate = 1.0 if free else 0.0
    for i in range(3):
        xi_next[i] = seen[_NSTATES + i] + gate * (dt * seen[14 + i])


@_jit
def tracker_law(x, plan_x, plan_u, gains_t, xi, first, limit, climb, lower, upper, dt):
    """The flight-worthy tracker's law at sample k for every row (:mod:`r50lib.tracker`).

    ``u = clip(u*_k - [e; xi] K_k^T)`` with ``e = x - x*_k`` whose horizontal position
    error is scaled to a norm of at most ``limit`` and whose vertical one is clipped to
    ``+/- climb`` (ft); the integral then moves by ``dt`` times the limited position
    error unless an input was clipped. A row with a NaN keeps it (as NumPy's minimum and
    maximum do), and counts as clipped.

    Parameters: ``x`` (S, 17); ``plan_x`` (17,), ``plan_u`` (4,) and ``gains_t`` (20, 4)
    of sample k; ``xi`` (S, 3) the integral before it (not read when ``first``, k = 0:
    then zero); ``lower``, ``upper`` (4,) rad. Returns ``u`` (S, 4) and the next integral
    (S, 3).
    """
    S = x.shape[0]
    u = np.empty((S, _NINPUTS))
    xi_next = np.empty((S, 3))
    seen, product = np.empty(_NSTATES + 3), np.empty(_NINPUTS)
    none = np.zeros(3)
    for s in range(S):
        _tracker_row(x[s], plan_x, plan_u, gains_t, none if first else xi[s], first, limit,
                     climb, lower, upper, dt, u[s], xi_next[s], seen, product)
    return u, xi_next


@_jit
def _scratch():
    """The work rows of one flight's samples: ``xu`` (18,), ``k1 .. k4``, ``xs`` (17,),
    ``w0, wh, w1`` (3,)."""
    return (np.empty(_NSTATES + 1), np.empty(_NSTATES), np.empty(_NSTATES), np.empty(_NSTATES),
            np.empty(_NSTATES), np.empty(_NSTATES), np.zeros(3), np.zeros(3), np.zeros(3))


@_jit
def _fly_sample(coef, rows, cols, g, x, u, h, substeps, start, slope, k, threshold, work):
    """Sample ``k`` of a flight in place (``x`` (17,), ``u`` (4,) held), with the wind of
    :func:`fly_paper_law`; whether every state is still within ``threshold`` (False for a
    NaN)."""
    xu, k1, k2, k3, k4, xs, w0, wh, w1 = work
    _sample_row(coef[0], rows, cols, g[0], x, u, h, substeps, start, slope,
                k if start.shape[0] > 1 else 0, w0, wh, w1, xu, k1, k2, k3, k4, xs)
    for i in range(_NSTATES):
        if not abs(x[i]) <= threshold:
            return False
    return True


@_jit
def fly_paper_law(coef, rows, cols, g, x0, h, substeps, start, slope, threshold, k0, xyz, keT,
                  kxT, saturate, lower, upper, dt, position, velocity, states, inputs):
    """One flight of the paper's law (:class:`r50lib.controller.PaperLaw`) on one model.

    At sample k (the law's sample ``k0 + k``) the law integrates the body velocities
    ``u, v, w`` into its position by the trapezoidal rule (from the measured N, E, D at
    its sample 0), ``u_k = -(xyz_k - position) keT - x[:14] kxT`` (eq. 33, ``keT`` =
    ``(eta K_e)^T`` (3, 4), ``kxT`` = ``K_x^T`` (14, 4)), clipped to ``lower, upper``
    when ``saturate`` (eq. 56; a NaN stays); then :func:`_fly_sample`. The wind of
    sample k is row k of ``start`` and ``slope`` ((W, 3): W = 0 calm, 1 constant, or one
    per sample). ``states`` (N + 1, 17) and ``inputs`` (N, 4) are filled from the start
    (NaN in, left so after a divergence: a state beyond ``threshold`` or NaN stops the
    flight after its sample). ``position``, ``velocity`` (3,) are the law's before the
    flight (not read when ``k0`` = 0).

    Returns the samples flown, the last state (17,), and the law's position and velocity
    after its last sample.
    """
    work = _scratch()
    x = x0.copy()
    states[0] = x
    pos, vel = position.copy(), velocity.copy()
    flown = 0
    for k in range(inputs.shape[0]):
        n = k0 + k
        for i in range(3):
            v = x[_IU] if i == 0 else (x[_IV] if i == 1 else x[_IW])
            if n == 0:
                pos[i] = x[14 + i]
            else:
                pos[i] = pos[i] + (0.5 * dt) * (vel[i] + v)
            vel[i] = v
        u = inputs[k]
        for j in range(_NINPUTS):
            total = 0.0
            for i in range(3):
                total += -(xyz[n, i] - pos[i]) * keT[i, j]
            feedback = 0.0
            for i in range(14):
                feedback += x[i] * kxT[i, j]
            value = total - feedback
            if saturate and value == value:
                value = min(max(value, lower[j]), upper[j])
            u[j] = value
        flown = k + 1
        if not _fly_sample(coef, rows, cols, g, x, u, h, substeps, start, slope, k, threshold,
                           work):
            break
        states[k + 1] = x
    return flown, x, pos, vel


@_jit
def fly_tracker(coef, rows, cols, g, x0, h, substeps, start, slope, threshold, k0, plan_x,
                plan_u, gains_t, xi, limit, climb, lower, upper, dt, states, inputs):
    """One flight of the flight-worthy tracker (:class:`r50lib.tracker.Tracker`) on one model.

    At sample k (the tracker's sample ``k0 + k``) the law of :func:`tracker_law` (its
    plan and gain of that sample, ``plan_x`` (steps, 17), ``plan_u`` (steps, 4),
    ``gains_t`` (steps, 20, 4)), then :func:`_fly_sample`; the wind, ``states``,
    ``inputs`` and the divergence stop as for :func:`fly_paper_law`. ``xi`` (3,) is the
    integral before the flight (not read when ``k0`` = 0).

    Returns the samples flown, the last state (17,) and the integral after the last sample.
    """
    work = _scratch()
    seen, product = np.empty(_NSTATES + 3), np.empty(_NINPUTS)
    x = x0.copy()
    states[0] = x
    now, after = xi.copy(), np.empty(3)
    flown = 0
    for k in range(inputs.shape[0]):
        n = k0 + k
        u = inputs[k]
        _tracker_row(x, plan_x[n], plan_u[n], gains_t[n], now, n == 0, limit, climb, lower,
                     upper, dt, u, after, seen, product)
        now, after = after, now
        flown = k + 1
        if not _fly_sample(coef, rows, cols, g, x, u, h, substeps, start, slope, k, threshold,
                           work):
            break
        states[k + 1] = x
    return flown, x, now


@_jit
def _f_columns(coef, rows, cols, g, x, u, windy, wind, xu, trig, out):
    """The derivative of every row of a batch laid out by columns (:func:`_f_row`'s
    arithmetic, row by row): ``x`` (17, S), ``u`` (4, S), ``wind`` (3, S) (N, E, D; read
    when ``windy``), ``coef`` (nnz, S) and ``g`` (S,) each row's model; into ``out``
    (17, S), with ``xu`` (18, S) and ``trig`` (6, S) as scratch. The rows' sines and
    cosines come first, then each term for all the rows at once: loops over the rows,
    which the compiler vectorizes."""
    S = x.shape[1]
    for s in range(S):
        trig[0, s], trig[1, s] = math.cos(x[_IPHI, s]), math.sin(x[_IPHI, s])
        trig[2, s], trig[3, s] = math.cos(x[_ITHETA, s]), math.sin(x[_ITHETA, s])
        trig[4, s], trig[5, s] = math.cos(x[_IPSI, s]), math.sin(x[_IPSI, s])
    for i in range(14):
        for s in range(S):
            xu[i, s] = x[i, s]
    for i in range(_NINPUTS):
        for s in range(S):
            xu[14 + i, s] = u[i, s]
    if windy:
        for s in range(S):
            cf, sf, ct, st, cp, sp = (trig[0, s], trig[1, s], trig[2, s], trig[3, s],
                                      trig[4, s], trig[5, s])
            wn, we, wd = wind[0, s], wind[1, s], wind[2, s]
            f = cp * wn + sp * we
            gl = cp * we - sp * wn
            h = st * f + ct * wd
            xu[_IU, s] = x[_IU, s] - (ct * f - st * wd)
            xu[_IV, s] = x[_IV, s] - (cf * gl + sf * h)
            xu[_IW, s] = x[_IW, s] - (cf * h - sf * gl)
    for i in range(_NSTATES):
        for s in range(S):
            out[i, s] = 0.0
    for i in range(coef.shape[0]):
        r, c = rows[i], cols[i]
        for s in range(S):
            out[r, s] += coef[i, s] * xu[c, s]
    for s in range(S):
        ub, vb, p, q = x[_IU, s], x[_IV, s], x[_IP, s], x[_IQ, s]
        wb, r = x[_IW, s], x[_IR, s]
        cf, sf, ct, st, cp, sp = (trig[0, s], trig[1, s], trig[2, s], trig[3, s], trig[4, s],
                                  trig[5, s])
        turn = q * sf + r * cf
        out[_IU, s] += r * vb - q * wb - g[s] * st
        out[_IV, s] += p * wb - r * ub + g[s] * sf * ct
        out[_IW, s] += q * ub - p * vb + g[s] * (cf * ct - 1.0)
        out[_IPHI, s] += p + turn * st / ct
        out[_ITHETA, s] += q * cf - r * sf
        out[_IPSI, s] += turn / ct
        h = sf * vb + cf * wb
        gl = cf * vb - sf * wb
        f = ct * ub + st * h
        out[14, s] += cp * f - sp * gl
        out[15, s] += sp * f + cp * gl
        out[16, s] += -(st * ub - ct * h)


@_jit
def _rk4_columns(coef, rows, cols, g, x, u, h, windy, w0, wh, w1, xu, trig, k1, k2, k3, k4,
                 xs):
    """One RK4 step of every row in place (:func:`_rk4_row`), laid out by columns as
    :func:`_f_columns`: ``x`` (17, S), the winds ``w0, wh, w1`` (3, S)."""
    S = x.shape[1]
    half = 0.5 * h
    _f_columns(coef, rows, cols, g, x, u, windy, w0, xu, trig, k1)
    for i in range(_NSTATES):
        for s in range(S):
            xs[i, s] = x[i, s] + half * k1[i, s]
    _f_columns(coef, rows, cols, g, xs, u, windy, wh, xu, trig, k2)
    for i in range(_NSTATES):
        for s in range(S):
            xs[i, s] = x[i, s] + half * k2[i, s]
    _f_columns(coef, rows, cols, g, xs, u, windy, wh, xu, trig, k3)
    for i in range(_NSTATES):
        for s in range(S):
            xs[i, s] = x[i, s] + h * k3[i, s]
    _f_columns(coef, rows, cols, g, xs, u, windy, w1, xu, trig, k4)
    sixth = h / 6.0
    for i in range(_NSTATES):
        for s in range(S):
            x[i, s] = x[i, s] + sixth * (k1[i, s] + 2.0 * (k2[i, s] + k3[i, s]) + k4[i, s])


@_jit
def fly_tracker_rows(coef, rows, cols, g, x, h, substeps, start, slope, threshold, k0, plan_x,
                     plan_u, gains_t, xi, limit, climb, lower, upper, dt, states, inputs):
    """:func:`fly_tracker` of every row of a batch over ``m = inputs.shape[0]`` samples
    (the tracker's samples ``k0 .. k0 + m - 1``): one compiled call for a block of a batch.

    ``x`` (S, 17) and ``xi`` (S, 3) (not read when ``k0`` = 0) are the rows' states and
    integrals before the block, replaced by those after it. Row s flies model ``s`` when
    ``coef`` has S rows, else the one. The wind is ``start``, ``slope`` (T, R, 3): T = 0
    calm, 1 constant, or m (one per sample of the block); R = 1 (every row's) or S (one
    per row). ``states`` (m + 1, S, 17) and ``inputs`` (m, S, 4), full of NaN, are filled
    with each row's flight as :func:`fly_tracker` fills a flight's, and a row that
    diverges is NaN from then on (in ``x`` too): the samples of
    :func:`r50lib.flight.integrate`'s batch. The law runs row by row
    (:func:`tracker_law`'s), the RK4 steps on the batch laid out by columns
    (:func:`_rk4_columns`: each row's arithmetic :func:`rk4_sample`'s, to rounding).
    """
    S, m = x.shape[0], inputs.shape[0]
    M, T, R = coef.shape[0], start.shape[0], start.shape[1]
    coef_t, g_rows = np.empty((coef.shape[1], S)), np.empty(S)
    X = np.empty((_NSTATES, S))
    for s in range(S):
        c = s if M > 1 else 0
        coef_t[:, s] = coef[c]
        g_rows[s] = g[c]
        X[:, s] = x[s]
    U, xu, trig = np.empty((_NINPUTS, S)), np.empty((_NSTATES + 1, S)), np.empty((6, S))
    k1, k2, k3 = np.empty((_NSTATES, S)), np.empty((_NSTATES, S)), np.empty((_NSTATES, S))
    k4, xs = np.empty((_NSTATES, S)), np.empty((_NSTATES, S))
    w0, wh, w1 = np.zeros((3, S)), np.zeros((3, S)), np.zeros((3, S))
    row, seen, product = np.empty(_NSTATES), np.empty(_NSTATES + 3), np.empty(_NINPUTS)
    after = np.empty(3)
    states[0] = x
    for k in range(m):
        n = k0 + k
        for s in range(S):
            row[:] = X[:, s]
            _tracker_row(row, plan_x[n], plan_u[n], gains_t[n], xi[s], n == 0, limit, climb,
                         lower, upper, dt, inputs[k, s], after, seen, product)
            xi[s] = after
            U[:, s] = inputs[k, s]
        w = k if T > 1 else 0
        for j in range(substeps):      # rk4_sample's loop
            if T:
                a, b, c = j / substeps, (j + 0.5) / substeps, (j + 1) / substeps
                for s in range(S):
                    r = s if R > 1 else 0
                    for i in range(3):
                        w0[i, s] = start[w, r, i] + a * slope[w, r, i]
                        wh[i, s] = start[w, r, i] + b * slope[w, r, i]
                        w1[i, s] = start[w, r, i] + c * slope[w, r, i]
            _rk4_columns(coef_t, rows, cols, g_rows, X, U, h, T > 0, w0, wh, w1, xu, trig,
                         k1, k2, k3, k4, xs)
        for s in range(S):
            finite = True
            for i in range(_NSTATES):
                if not abs(X[i, s]) <= threshold:
                    finite = False
            if finite:
                states[k + 1, s] = X[:, s]
            else:
                X[:, s] = np.nan
    for s in range(S):
        x[s] = X[:, s]


def _falling():
    """The probes' model and start: one row of a model with one zero coefficient, ``g = 1``,
    pitched nose up (theta = 90 deg) at rest, where the helicopter falls along its body x
    axis, ``D = g t^2 / 2`` (exact for RK4); a step ``h`` = 0.5 s."""
    coef, rows, cols, g = np.zeros((1, 1)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.ones(1)
    x = np.zeros((1, _NSTATES))
    x[0, _ITHETA] = 0.5 * math.pi
    return (coef, rows, cols, g), x, 0.5


def probe() -> None:
    """Every kernel but the batch of flights (:func:`probe_batch`) on the fall of
    :func:`_falling`, calm and in a zero wind; and the tracker's law on a unit gain, where
    the error limit acts; and two samples of that fall flown by each law with a zero gain."""
    (coef, rows, cols, g), x, h = _falling()
    u = np.zeros((1, _NINPUTS))
    calm, wind = np.zeros((0, 3)), np.zeros((1, 3))
    ends = [rk4_stages(coef, rows, cols, g, x, u, h, w, w, w) for w in (calm, wind)]
    ends += [rk4_sample(coef, rows, cols, g, x, u, h, 2, w, w) for w in (calm, wind)]
    slope = derivative(coef, rows, cols, g, x, u, calm)
    fall = np.array([e[0, 16] for e in ends])       # D after one step of h, and two
    if not (abs(slope[0, _IU] + 1.0) < 1e-12
            and np.allclose(fall, [0.5 * h * h] * 2 + [2.0 * h * h] * 2, rtol=1e-12, atol=0.0)):
        raise RuntimeError("the probe's free fall is wrong")
    # The law with a unit gain on N: 3 ft north of the plan is seen as 1 ft (the limit),
    # u = 0.5 - 1 = -0.5 within the bounds, and the integral moves by dt times 1 ft.
    gains_t = np.zeros((_NSTATES + 3, _NINPUTS))
    gains_t[14, 0] = 1.0
    x[0, 14] = 3.0
    law, xi = tracker_law(x, np.zeros(_NSTATES), np.full(_NINPUTS, 0.5), gains_t,
                          np.zeros((1, 3)), True, 1.0, 0.5, np.full(_NINPUTS, -1.0),
                          np.ones(_NINPUTS), h)
    if not (law[0, 0] == -0.5 and law[0, 1] == 0.5 and xi[0, 0] == h and xi[0, 1] == 0.0):
        raise RuntimeError("the probe's tracker law is wrong")
    # Whole flights of two samples of the free fall, each law with a zero gain (u = 0):
    # the paper's law integrates u = 0, then -g h, into its position (trapezoidal rule),
    # and the tracker integrates the 3 ft north of its plan, less the g t^2 / 2 the hover
    # thrust (along the body's z axis, now pointing south) carries it south.
    x[0, 14] = 0.0
    states, inputs = np.full((3, _NSTATES), np.nan), np.full((2, _NINPUTS), np.nan)
    flown, _, position, _ = fly_paper_law(coef, rows, cols, g, x[0], h, 1, calm, calm, 1e9, 0,
                                          np.zeros((2, 3)), np.zeros((3, _NINPUTS)),
                                          np.zeros((14, _NINPUTS)), True, -np.ones(_NINPUTS),
                                          np.ones(_NINPUTS), h, np.zeros(3), np.zeros(3),
                                          states, inputs)
    plan_x = np.zeros((2, _NSTATES))
    plan_x[:, 14] = -3.0
    later = np.full((3, _NSTATES), np.nan), np.full((2, _NINPUTS), np.nan)
    done, _, xi = fly_tracker(coef, rows, cols, g, x[0], h, 1, wind, wind, 1e9, 0, plan_x,
                              np.zeros((2, _NINPUTS)), np.zeros((2, _NSTATES + 3, _NINPUTS)),
                              np.zeros(3), 10.0, 0.5, -np.ones(_NINPUTS), np.ones(_NINPUTS), h,
                              *later)
    if not (flown == done == 2 and np.all(inputs == 0.0) and position[0] == -0.5 * h * h
            and np.allclose(states[1:, 16], [0.5 * h * h, 2.0 * h * h], rtol=1e-12, atol=0.0)
            and np.allclose(later[0][1:, 16], states[1:, 16], rtol=1e-12, atol=0.0)
            and abs(xi[0] - h * (6.0 - 0.5 * h * h)) < 1e-12):
        raise RuntimeError("the probe's flights are wrong")


def probe_batch() -> None:
    """The batch of tracker flights (:func:`fly_tracker_rows`) on the fall of
    :func:`_falling` in a zero wind, two rows, the second NaN (lost at once): the first
    flies two samples with a zero gain as :func:`probe`'s tracker flight does, 3 ft north
    of its plan, and falls ``g t^2 / 2``."""
    model, x, h = _falling()
    wind = np.zeros((1, 1, 3))
    plan_x = np.zeros((2, _NSTATES))
    plan_x[:, 14] = -3.0
    fleet, integrals = np.tile(x[0], (2, 1)), np.zeros((2, 3))
    fleet[1] = np.nan
    states, inputs = np.full((3, 2, _NSTATES), np.nan), np.full((2, 2, _NINPUTS), np.nan)
    fly_tracker_rows(*model, fleet, h, 1, wind, wind, 1e9, 0, plan_x, np.zeros((2, _NINPUTS)),
                     np.zeros((2, _NSTATES + 3, _NINPUTS)), integrals, 10.0, 0.5,
                     -np.ones(_NINPUTS), np.ones(_NINPUTS), h, states, inputs)
    if not (np.all(states[0, 0] == x[0]) and np.all(inputs[:, 0] == 0.0)
            and np.allclose(states[1:, 0, 16], [0.5 * h * h, 2.0 * h * h], rtol=1e-12, atol=0.0)
            and abs(integrals[0, 0] - h * (6.0 - 0.5 * h * h)) < 1e-12
            and np.isnan(states[1:, 1]).all() and np.isnan(fleet[1]).all()):
        raise RuntimeError("the probe's batch of flights is wrong")

