"""Compiled batch of the weight sweep's engine, with numba: D tracking loops stepped together,
their metrics accumulated in the same pass.

The loops of :func:`r50lib._engine.simulate_batch` (its docstring gives the semantics)
run here as one compiled loop over the time steps, so that a step costs its arithmetic
and no Python-level call and no sample is written to memory and read back: at step k,
for every design d (the last, contiguous axis of every array),

    metrics of z_k:  the squared local-frame errors (eqs. 57-58, erratum 8) of the
                     velocity and the position against the reference at sample k,
    u_k = gain [z_k; r_k],  clipped to [lower, upper] with ``saturate``,
    metrics of u_k:  u_k' u_k, max |u_k|, whether an input is on a bound,
    z_k+1 = Phi z_k + Gamma u_k,
    divergence:      a state of z_k+1 beyond the threshold (or not finite) records
                     k + 1 and freezes the design at zero,

and the metrics of z_N after the last step. The products (:func:`law`, :func:`step`,
inlined) and the metrics are plain loops over the designs, which the compiler
vectorizes; the rotation is that of :func:`r50lib.frames.north_east_up` and the bound
test that of :func:`r50lib.metrics.saturation_mask`. The NumPy engine stays the reference: the tests
require the two to agree to 1e-12 relative. The module holds one concept, that batch
compiled, and the probe that says whether it runs here.

:mod:`r50lib._engine` imports this module at its first batch that may run compiled, when
numba loads (:func:`r50lib._numba.load`), and uses it when :func:`probe` passes; otherwise
the sweep says once that it runs on the slower reference path.
"""

from __future__ import annotations

import math

import numpy as np

from . import _numba

__all__ = ["probe", "simulate"]

_jit = _numba.jit


@_jit(inline=True)
def _state_errors(z, k, vel, angles, position, velocity, trig, sq):
    """Add to ``sq`` (6, D) the squared local-frame errors of every design's ``z`` (nz, D)
    against sample k of ``velocity`` and ``position``: ``sq[0:3]`` of the velocity rows
    ``vel``, ``sq[3:6]`` of the position rows 0..2, rotated at the Euler angles of the rows
    ``angles`` (phi, theta, psi). ``trig`` (6, D) is scratch for their cosines and sines,
    found first so that the rotation's arithmetic runs over the designs at once."""
    n_designs = z.shape[1]
    for a in range(3):
        row = angles[a]
        for d in range(n_designs):
            trig[2 * a, d] = math.cos(z[row, d])
            trig[2 * a + 1, d] = math.sin(z[row, d])
    for part in range(2):
        if part == 0:
            r0, r1, r2, target = vel[0], vel[1], vel[2], velocity
        else:
            r0, r1, r2, target = 0, 1, 2, position
        tn, te, tu = target[k, 0], target[k, 1], target[k, 2]
        for d in range(n_designs):
            cf, sf, ct, st, cp, sp = (trig[0, d], trig[1, d], trig[2, d], trig[3, d],
                                      trig[4, d], trig[5, d])
            x, y, w = z[r0, d], z[r1, d], z[r2, d]
            h = sf * y + cf * w
            g = cf * y - sf * w
            f = ct * x + st * h
            north = cp * f - sp * g - tn
            east = sp * f + cp * g - te
            up = st * x - ct * h - tu
            sq[3 * part, d] += north * north
            sq[3 * part + 1, d] += east * east
            sq[3 * part + 2, d] += up * up


@_jit(inline=True)
def law(gain, z, xyz, k, u):
    """``u = gain [z; r_k]`` for every design, before the clip: ``gain`` (nu, nz + nr, D),
    ``z`` (nz, D), ``xyz`` (N + 1, nr) the reference, ``u`` (nu, D) written."""
    nu, nzr, n_designs = gain.shape
    nz = z.shape[0]
    for i in range(nu):
        for d in range(n_designs):
            u[i, d] = 0.0
        for j in range(nz):
            for d in range(n_designs):
                u[i, d] += gain[i, j, d] * z[j, d]
        for j in range(nzr - nz):
            r = xyz[k, j]
            for d in range(n_designs):
                u[i, d] += gain[i, nz + j, d] * r


@_jit(inline=True)
def step(Phi, Gamma, z, u, nxt):
    """``nxt = Phi z + Gamma u`` for every design: ``Phi`` (nz, nz), ``Gamma`` (nz, nu),
    ``z`` (nz, D), ``u`` (nu, D), ``nxt`` (nz, D) written."""
    nz, nu = Gamma.shape
    n_designs = z.shape[1]
    for i in range(nz):
        for d in range(n_designs):
            nxt[i, d] = 0.0
        for j in range(nz):
            c = Phi[i, j]
            for d in range(n_designs):
                nxt[i, d] += c * z[j, d]
        for j in range(nu):
            c = Gamma[i, j]
            for d in range(n_designs):
                nxt[i, d] += c * u[j, d]


@_jit
def simulate(gain, Phi, Gamma, xyz, position, velocity, vel, angles, lower, upper, low_edge,
             high_edge, saturate, threshold, sq, energy, peak, n_saturated, diverged):
    """The batch (module docstring) from ``z_0 = 0`` over the ``N = xyz.shape[0] - 1`` steps.

    ``gain`` (nu, nz + nr, D): ``u_k = gain [z_k; r_k]`` (set to zero for a design that
    diverges); ``Phi`` (nz, nz), ``Gamma`` (nz, nu); ``xyz`` (N + 1, nr) the reference
    fed to the law, ``position`` and ``velocity`` (N + 1, 3) that of the errors; ``vel``
    the rows of the body velocity in z, ``angles`` those of phi, theta, psi; ``lower``,
    ``upper`` (nu,) the clip of ``saturate``, ``low_edge``, ``high_edge`` (nu,) the
    bounds an input is on at or beyond; ``threshold`` of the divergence. Accumulated in
    place from zero: ``sq`` (6, D) the squared errors over k = 0..N, ``energy`` (D)
    ``sum u_k' u_k``, ``peak`` (nu, D) ``max |u_k|``, ``n_saturated`` (D) the steps with
    an input on a bound, over k = 0..N-1; ``diverged`` (D) the first diverged sample,
    -1 for none.
    """
    nu, nzr, n_designs = gain.shape
    nz = Phi.shape[0]
    n_steps = xyz.shape[0] - 1
    quarter = 0.25 * threshold * threshold
    z, nxt = np.zeros((nz, n_designs)), np.empty((nz, n_designs))
    u, ssq = np.empty((nu, n_designs)), np.empty(n_designs)
    trig, e, on = np.empty((6, n_designs)), np.empty(n_designs), np.empty(n_designs, np.bool_)
    for d in range(n_designs):
        diverged[d] = -1
    for k in range(n_steps):
        _state_errors(z, k, vel, angles, position, velocity, trig, sq)
        law(gain, z, xyz, k, u)
        if saturate:
            for i in range(nu):
                lo, hi = lower[i], upper[i]
                for d in range(n_designs):
                    u[i, d] = min(max(u[i, d], lo), hi)
        for d in range(n_designs):
            e[d], on[d] = 0.0, False
        for i in range(nu):
            lo, hi = low_edge[i], high_edge[i]
            for d in range(n_designs):
                v = u[i, d]
                e[d] += v * v
                a = abs(v)
                if a > peak[i, d]:
                    peak[i, d] = a
                on[d] = on[d] or v <= lo or v >= hi
        for d in range(n_designs):
            energy[d] += e[d]
            if on[d]:
                n_saturated[d] += 1.0
        step(Phi, Gamma, z, u, nxt)
        for d in range(n_designs):
            ssq[d] = 0.0
        for i in range(nz):
            for d in range(n_designs):
                z[i, d] = nxt[i, d]
                ssq[d] += nxt[i, d] * nxt[i, d]
        for d in range(n_designs):
            if not ssq[d] <= quarter:       # also for a NaN: then look state by state
                beyond = False
                for i in range(nz):
                    beyond = beyond or not abs(z[i, d]) <= threshold
                if beyond:
                    diverged[d] = k + 1
                    for i in range(nz):
                        z[i, d] = 0.0
                    for i in range(nu):
                        for j in range(nzr):
                            gain[i, j, d] = 0.0
    _state_errors(z, n_steps, vel, angles, position, velocity, trig, sq)


def probe() -> None:
    """Two steps of two one-input designs on a 6-state plant ``z_k+1 = z_k / 2 + u_k`` on
    every row, with the law ``u_k = r_k`` (reference 1, 2, 3 on the first row) of design 0
    and ``u_k = -2 z_k,0`` of design 1; zero angles, so the local errors are ``(x, y, -z)``
    minus the targets (zero). By hand: design 0 flies ``u = 1, 2``, ``z_1 = 1``,
    ``z_2 = 2.5`` on every row; design 1 stays at rest."""
    nz, n = 6, 2
    gain = np.zeros((1, nz + 1, 2))
    gain[0, nz, 0] = 1.0
    gain[0, 0, 1] = -2.0
    xyz = np.zeros((n + 1, 1))
    xyz[:, 0] = [1.0, 2.0, 3.0]
    zeros = np.zeros((n + 1, 3))
    sq, energy, peak = np.zeros((6, 2)), np.zeros(2), np.zeros((1, 2))
    n_saturated, diverged = np.zeros(2), np.zeros(2, dtype=np.int64)
    simulate(gain, 0.5 * np.eye(nz), np.ones((nz, 1)), xyz, zeros, zeros,
             np.array([3, 4, 5]), np.array([3, 4, 5]), np.array([-9.0]), np.array([9.0]),
             np.array([-1.5]), np.array([1.5]), False, 1e9, sq, energy, peak, n_saturated,
             diverged)
    # design 0: z = 0, 1, 2.5 (angles too: rows 3..5 hold the same values)
    expected = np.zeros((6, 2))
    trig = [(math.cos(a), math.sin(a)) for a in (1.0, 2.5)]
    for value, ((cf, sf), (ct, st), (cp, sp)) in zip((1.0, 2.5), [(t, t, t) for t in trig],
                                                      strict=True):
        h, g = sf * value + cf * value, cf * value - sf * value
        f = ct * value + st * h
        local = (cp * f - sp * g, sp * f + cp * g, st * value - ct * h)
        for part in range(2):
            for c in range(3):
                expected[3 * part + c, 0] += local[c] ** 2
    got = [sq, energy, peak, n_saturated, diverged]
    want = [expected, [5.0, 0.0], [[2.0, 0.0]], [1.0, 0.0], [-1, -1]]
    if not all(np.allclose(a, b, rtol=1e-12, atol=0.0) for a, b in zip(got, want, strict=True)):
        raise RuntimeError("the probe's two steps are wrong")
