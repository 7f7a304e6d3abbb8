"""The compiled Riccati recursion (r50lib._lq_kernel) against the NumPy reference of r50lib.lq.

The preview LQ solution must agree with the reference loop of :func:`r50lib.lq.preview_lq`
to 1e-12 relative on random time-varying problems, stable and unstable, of several sizes;
a tracker designed with either flies the same flights to 1e-9 ft; without numba the
package must solve on the reference path, saying so once, and ``import r50lib`` must not
load the kernel.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from r50lib import controller, flight, lq, tracker
from r50lib import trajectories as tr
from r50lib.nonlinear import NSTATES, R50

pytestmark = pytest.mark.skipif(not lq._KERNELS.usable(),
                                reason=f"the compiled kernel is not available: {lq._KERNELS.reason}")


def random_problem(seed, nx, nu, n, radius):
    """Stages ``Phi_k`` of spectral radius about ``radius`` (below 1: stable, above:
    unstable), drifting from stage to stage; random ``Gamma_k``, ``w_k``; ``Q``
    semidefinite with a zero row and column when nx > 1 (an unweighted state, as the
    trackers' flapping states), ``R`` a full positive definite matrix."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(nx, nx))
    drift = rng.normal(size=(nx, nx))
    t = np.linspace(0.0, 1.0, n + 1)[:, None, None]
    Phi = base + 0.3 * np.sin(7.0 * t) * drift + 0.05 * rng.normal(size=(n + 1, nx, nx))
    Phi *= radius / np.abs(np.linalg.eigvals(Phi)).max(axis=1)[:, None, None]
    Gamma = rng.normal(size=(n + 1, nx, nu))
    w = rng.normal(scale=0.1, size=(n, nx))
    L = rng.normal(size=(nx, nx))
    Q = L @ L.T / nx
    Q = 0.5 * (Q + Q.T)
    if nx > 1:
        Q[0, :] = Q[:, 0] = 0.0
    Q += np.diag(rng.uniform(0.0, 2.0, size=nx)) * (np.arange(nx) > 0)
    L = rng.normal(size=(nu, nu))
    R = L @ L.T / nu + np.eye(nu)
    R = 0.5 * (R + R.T)
    return Phi, Gamma, w, Q, R


def _relative(got, want) -> float:
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("nx, nu", [(17, 4), (6, 3), (5, 1), (1, 1)])
@pytest.mark.parametrize("radius", [0.9, 1.05], ids=["stable", "unstable"])
def test_the_recursion_is_the_reference(nx, nu, radius, seed):
    # Measured: at most 3.3e-15 relative here (six seeds), 2.4e-14 on the truth model's
    # linearization along rectangle_circle at dt = 0.01 s.
    problem = random_problem(seed, nx, nu, 200, radius)
    fast = lq.preview_lq(*problem, compiled=True)
    reference = lq.preview_lq(*problem, compiled=False)
    for a, b, name in zip(fast, reference, lq.PreviewLQ._fields, strict=True):
        assert a.shape == b.shape, name
        assert np.isfinite(a).all(), name
        assert _relative(a, b) <= 1e-12, name
    np.testing.assert_array_equal(fast.K_end, reference.K_end)
    np.testing.assert_array_equal(fast.P[-1], reference.P[-1])
    assert np.all(fast.s[-1] == 0.0)
    np.testing.assert_array_equal(fast.P, np.swapaxes(fast.P, 1, 2))    # symmetric


def test_the_gains_are_the_lqr_of_each_stage_cost_to_go():
    # K_k = (R + G' P_k+1 G)^-1 G' P_k+1 F and u_ff_k = -(R + G' P_k+1 G)^-1 G' m_k,
    # m_k = P_k+1 w_k + s_k+1: a stage's normal equations solved afresh.
    Phi, Gamma, w, Q, R = random_problem(5, 6, 3, 40, 1.05)
    sol = lq.preview_lq(Phi, Gamma, w, Q, R, compiled=True)
    for k in (0, 17, 39):
        F, G, P = Phi[k], Gamma[k], sol.P[k + 1]
        H = R + G.T @ P @ G
        np.testing.assert_allclose(H @ sol.K[k], G.T @ P @ F, rtol=1e-12,
                                   atol=1e-12 * np.abs(G.T @ P @ F).max())
        m = P @ w[k] + sol.s[k + 1]
        np.testing.assert_allclose(H @ sol.u_ff[k], -G.T @ m, rtol=1e-12,
                                   atol=1e-12 * np.abs(G.T @ m).max())


def test_non_contiguous_arguments_give_the_same_solution():
    Phi, Gamma, w, Q, R = random_problem(6, 5, 2, 30, 0.9)
    want = lq.preview_lq(Phi, Gamma, w, Q, R, compiled=True)
    big = np.zeros((8, 8))
    big[:5, :5] = Q
    got = lq.preview_lq(np.swapaxes(np.swapaxes(Phi, 1, 2).copy(), 1, 2), Gamma,
                        np.asfortranarray(w), big[:5, :5], R.T.copy().T, compiled=True)
    for a, b, name in zip(got, want, lq.PreviewLQ._fields, strict=True):
        assert _relative(a, b) <= 1e-12, name


def _targets(rng, n, nx, nu):
    return rng.normal(size=(n + 1, nx)), rng.normal(size=(n + 1, nu)), rng.normal(size=nx)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("nx, nu", [(17, 4), (5, 1), (1, 1)])
@pytest.mark.parametrize("radius", [0.9, 1.05], ids=["stable", "unstable"])
def test_the_rollout_is_the_reference_and_its_own_recursion(nx, nu, radius, seed):
    """The compiled rollout against the NumPy loop to 1e-12 relative, and each stage of it
    the recursion it states: ``u_k = u_target_k + u_ff_k - K_k dx_k``, ``dx_k+1 = Phi_k dx_k
    + Gamma_k (u_k - u_target_k) + w_k``, ``u_n = u_target_n - K_end dx_n``."""
    problem = random_problem(seed, nx, nu, 200, radius)
    Phi, Gamma, w = problem[:3]
    solution = lq.preview_lq(*problem)
    targets = _targets(np.random.default_rng(seed), 200, nx, nu)
    fast = solution.rollout(Phi, Gamma, w, *targets, compiled=True)
    reference = solution.rollout(Phi, Gamma, w, *targets, compiled=False)
    for a, b in zip(fast, reference, strict=True):
        assert np.isfinite(a).all() and _relative(a, b) <= 1e-12
    x, u = fast
    x_target, u_target, x0 = targets
    dx, du = x - x_target, u - u_target
    np.testing.assert_allclose(x[0], x0, rtol=1e-12, atol=1e-12)
    scale = np.abs(dx).max(axis=1, keepdims=True)[1:]
    step = np.einsum("kij,kj->ki", Phi[:-1], dx[:-1]) + np.einsum("kij,kj->ki", Gamma[:-1],
                                                                  du[:-1]) + w
    assert np.all(np.abs(dx[1:] - step) <= 1e-12 * scale)
    law = solution.u_ff - np.einsum("kij,kj->ki", solution.K, dx[:-1])
    np.testing.assert_allclose(du[:-1], law, rtol=1e-10, atol=1e-12 * np.abs(u).max())
    np.testing.assert_allclose(du[-1], -solution.K_end @ dx[-1], rtol=1e-12, atol=1e-14)


def test_the_rollout_takes_non_contiguous_arguments_and_refuses_bad_ones():
    problem = random_problem(7, 5, 2, 30, 0.9)
    Phi, Gamma, w = problem[:3]
    solution = lq.preview_lq(*problem)
    x_target, u_target, x0 = _targets(np.random.default_rng(7), 30, 5, 2)
    want = solution.rollout(Phi, Gamma, w, x_target, u_target, x0, compiled=True)
    got = solution.rollout(np.swapaxes(np.swapaxes(Phi, 1, 2).copy(), 1, 2), Gamma,
                           np.asfortranarray(w), np.asfortranarray(x_target), u_target,
                           np.repeat(x0, 2)[::2], compiled=True)
    for a, b in zip(got, want, strict=True):
        assert _relative(a, b) <= 1e-12
    for bad, match in (({"x0": np.zeros(4)}, "x0 must have shape"),
                       ({"x_target": x_target[:-1]}, "x_target must have shape"),
                       ({"u_target": np.full((31, 2), np.nan)}, "u_target"),
                       ({"compiled": "yes"}, "compiled must be True, False or None")):
        args = {"x_target": x_target, "u_target": u_target, "x0": x0, **bad}
        with pytest.raises(ValueError, match=match):
            solution.rollout(Phi, Gamma, w, **args)


HOP = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, 0.01, hold=1.0, max_accel=1.0)


def test_a_tracker_designed_either_way_flies_the_same_flight(monkeypatch):
    heli = R50()
    fast = tracker.tracker(heli, HOP)
    monkeypatch.setattr(tracker, "preview_lq", functools.partial(lq.preview_lq, compiled=False))
    monkeypatch.setattr(lq.PreviewLQ, "rollout",
                        functools.partialmethod(lq.PreviewLQ.rollout, compiled=False))
    reference = tracker.tracker(heli, HOP)
    np.testing.assert_allclose(fast.plan_x, reference.plan_x, rtol=0, atol=1e-9)
    x0 = controller.hover_start(HOP)
    for kw in ({}, {"wind": [0.0, 6.0, -1.0]}):
        flights = []
        for ctl in (fast, reference):
            ctl.reset()
            flights.append(flight.integrate(heli, ctl, HOP.t, x0, **kw))
        (got, u_got), (want, u_want) = flights
        assert got.shape == (HOP.t.size, NSTATES) and np.isfinite(got).all()
        np.testing.assert_allclose(got[:, 14:], want[:, 14:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(u_got, u_want, rtol=0, atol=1e-10)


def test_bad_compiled_is_refused_before_any_work():
    Phi, Gamma, w, Q, R = random_problem(7, 2, 1, 3, 0.9)
    for bad in ("yes", 1, 0.0):
        with pytest.raises(ValueError, match="compiled must be True, False or None"):
            lq.preview_lq(Phi, Gamma, w, Q, R, compiled=bad)


_WITHOUT = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import r50lib
    print(json.dumps(["r50lib._lq_kernel" in sys.modules, "numba" in sys.modules]))
    from r50lib import lq
    problem = [np.array(a) for a in json.loads(sys.stdin.read())]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = lq.preview_lq(*problem)
        second = lq.preview_lq(*problem)
    notes = [str(w.message) for w in caught if "reference path" in str(w.message)]
    try:
        lq.preview_lq(*problem, compiled=True)
        refused = "no"
    except ValueError as exc:
        refused = str(exc)
    print(json.dumps({"first": [a.tolist() for a in first], "same": all(
        np.array_equal(a, b) for a, b in zip(first, second)), "notes": notes,
        "refused": refused, "loaded": "r50lib._lq_kernel" in sys.modules}))
""")


@pytest.mark.slow
@pytest.mark.parametrize("variable", ["1", ""])
def test_without_numba_the_reference_path_solves_the_same_and_says_so_once(variable):
    problem = random_problem(8, 6, 3, 50, 1.05)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "R50LIB_NO_NUMBA": variable}
    lines = subprocess.run([sys.executable, "-c", _WITHOUT], env=env, capture_output=True,
                           input=json.dumps([a.tolist() for a in problem]), text=True,
                           timeout=600, check=True).stdout.splitlines()
    assert json.loads(lines[0]) == [False, False]   # import r50lib loads neither
    out = json.loads(lines[1])
    assert out["loaded"] is not bool(variable) and out["same"]   # imported only where numba runs
    mine = lq.preview_lq(*problem, compiled=not variable)
    for there, here in zip(out["first"], mine, strict=True):
        if variable:                            # the reference loop, as here
            np.testing.assert_array_equal(np.array(there), here)
        else:
            assert _relative(np.array(there), here) <= 1e-12
    if variable:
        assert len(out["notes"]) == 1 and "R50LIB_NO_NUMBA" in out["notes"][0]
        assert "preview LQ" in out["notes"][0]
        assert "compiled=True needs the compiled kernel" in out["refused"]
    else:
        assert out["notes"] == [] and out["refused"] == "no"
