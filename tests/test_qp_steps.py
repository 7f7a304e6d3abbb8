"""The solver's compiled steps (r50lib._qp_kernel.active_set, interior_step) against the
NumPy reference of r50lib.qp.

The active-set steps and an interior-point iteration, each one compiled call, must take
the reference's decisions (steps, active sets, convergence) and reach its point to 1e-12
relative, on time-invariant and time-varying problems with one group of blocks and with
a shorter last one, with a terminal cost or none; a block whose cost-to-go Hessian is
only semi-definite is left to the reference; and a receding-horizon flight of windows
warm-started from each other takes the same iterations on both paths.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_qp import random_ltv_problem, random_problem

from r50lib import _qp_kernel, qp

pytestmark = pytest.mark.skipif(not qp._KERNELS.usable(),
                                reason=f"the compiled kernels are not available: {qp._KERNELS.reason}")


def _relative(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _problem(kind, N):
    if kind.startswith("lti"):
        problem = random_problem(21, n=6, m=3, N=N, terminal="terminal" in kind)
    else:
        problem = random_ltv_problem(22, n=6, m=3, N=N, terminal="no terminal" not in kind)
    if "zero Hz" in kind:                               # every cost-to-go singular
        problem = qp.BoxLQ(**{**problem.__dict__, "Hz": np.zeros_like(problem.Hz)})
    return problem


def _setup(problem):
    groups = qp.Condenser.for_problem(problem)._groups(problem.steps)
    HN = qp._terminal_hessian(problem)
    root = None if HN is None else qp._terminal_root(HN)
    return groups, HN, root, qp._kernel_setup(problem, groups, root)


def _interior_point(problem, iterations):
    """An interior-point iterate of the reference after ``iterations`` iterations."""
    sol = qp.solve(problem, tol=1e-14, max_iter=iterations, warn=False, compiled=False)
    width = problem.upper - problem.lower
    u = np.clip(sol.u, problem.lower + 1e-3 * width, problem.upper - 1e-3 * width)
    return u, sol.z, sol.lam, sol.w_lower + 1e-3, sol.w_upper + 1e-3


@pytest.mark.parametrize("N", [60, 63])                  # one group; a shorter last block too
@pytest.mark.parametrize("kind", ["lti", "lti terminal", "ltv", "ltv no terminal"])
@pytest.mark.parametrize("start", [2, 5, 30])
@pytest.mark.parametrize("cautious", [True, False])
def test_the_compiled_active_set_steps_take_the_reference_s_path(kind, N, start, cautious):
    # From the active set predicted by an interior-point iterate: early (several steps,
    # often no convergence), later (a few), near the optimum (one).
    problem = _problem(kind, N)
    groups, _, root, kernel = _setup(problem)
    u, z, lam, wl, wu = _interior_point(problem, start)
    low, up = qp._classify(problem, u, wl, wu)
    runs = [qp._active_set_steps(problem, groups, low, up, u, z, lam, 1e-9, 5, cautious=cautious,
                                 compiled=compiled, root=root, kernel=kernel if compiled else None)
            for compiled in (True, False)]
    (fast, steps_fast), (reference, steps_reference) = runs
    assert steps_fast == steps_reference
    assert (fast is None) == (reference is None)
    if reference is not None:
        for a, b, name in zip(fast[:5], reference[:5], ("u", "z", "lam", "w_lower", "w_upper"),
                              strict=True):
            assert _relative(a, b) <= 1e-12, name
        assert fast[5] <= 1e-9 and reference[5] <= 1e-9


def test_the_compiled_active_set_steps_converge_and_leave_their_start_alone():
    problem = _problem("ltv", 60)
    groups, _, root, kernel = _setup(problem)
    sol = qp.solve(problem, tol=1e-10, compiled=False)
    low, up = qp._classify(problem, sol.u, sol.w_lower, sol.w_upper)
    start = [a.copy() for a in (sol.u, sol.z, sol.lam)]
    code, steps, res, u, z, lam, wl, wu = _qp_kernel.active_set(
        *kernel[0], *kernel[1:3], kernel[3], qp._PINNED, low, up, sol.u, sol.z, sol.lam, 1e-9, 5, True)
    assert (code, steps) == (1, 1) and res <= 1e-9
    assert (u >= problem.lower).all() and (u <= problem.upper).all()
    assert _relative(u, sol.u) <= 1e-8
    assert np.array_equal(wl > 0, low & (wl > 0)) and np.array_equal(wu > 0, up & (wu > 0))
    for a, b in zip(start, (sol.u, sol.z, sol.lam), strict=True):
        np.testing.assert_array_equal(a, b)
    # No steps allowed: nothing is solved.
    assert _qp_kernel.active_set(*kernel[0], *kernel[1:3], kernel[3], qp._PINNED, low, up, sol.u,
                                 sol.z, sol.lam, 1e-9, 0, True)[:2] == (0, 0)


def test_a_semi_definite_cost_to_go_is_left_to_the_reference():
    problem = _problem("lti zero Hz", 40)
    groups, _, root, kernel = _setup(problem)
    sol = qp.solve(problem, tol=1e-10, compiled=False)
    low, up = qp._classify(problem, sol.u, sol.w_lower, sol.w_upper)
    code = _qp_kernel.active_set(*kernel[0], *kernel[1:3], kernel[3], qp._PINNED, low, up, sol.u,
                                 sol.z, sol.lam, 1e-9, 5, True)[0]
    assert code == -1
    found, steps = qp._active_set_steps(problem, groups, low, up, sol.u, sol.z, sol.lam, 1e-9, 5,
                                        cautious=True, compiled=True, root=root, kernel=kernel)
    reference, _ = qp._active_set_steps(problem, groups, low, up, sol.u, sol.z, sol.lam, 1e-9, 5,
                                        cautious=True, root=root)
    assert found is not None and _relative(found[0], reference[0]) <= 1e-12
    warm = qp.solve(problem, tol=1e-10, warm=sol, compiled=True)
    assert warm.converged and warm.iterations == steps


@pytest.mark.parametrize("N", [60, 63])
@pytest.mark.parametrize("kind", ["lti", "lti terminal", "ltv", "ltv no terminal", "lti zero Hz"])
@pytest.mark.parametrize("iterations", [0, 3, 8])
def test_the_compiled_interior_point_iteration_takes_the_reference_s_step(kind, N, iterations):
    problem = _problem(kind, N)
    groups, HN, root, kernel = _setup(problem)
    u, z, lam, wl, wu = _interior_point(problem, iterations)
    residuals, _ = qp._optimality(problem, u, z, lam, wl, wu, True)
    points = []
    for compiled in (True, False):
        point = tuple(a.copy() for a in (u, u - problem.lower, problem.upper - u, wl, wu, z, lam))
        qp._interior_step(groups, HN, root, residuals, point, compiled, kernel if compiled else None)
        points.append(point)
    for a, b, name in zip(*points, ("u", "s_l", "s_u", "w_l", "w_u", "z", "lam"), strict=True):
        assert _relative(a, b) <= 1e-12, name
    assert not np.array_equal(points[1][0], u)                  # a step was taken
    assert min(float(np.min(a)) for a in points[0][1:5]) > 0.0
    if "zero Hz" in kind:           # the kernel declines; the reference factors it
        assert _qp_kernel.interior_step(*kernel[1:], *residuals[:3], *(a.copy() for a in points[1]),
                                        qp._PINNED, 0.995, 0.1) != -1


@pytest.mark.parametrize("kind", ["lti terminal", "ltv"])
def test_a_receding_horizon_flight_takes_the_same_iterations_on_both_paths(kind):
    # Windows of one problem, each warm-started from the last one's solution moved on a
    # stage (the tracker's loop, shrinking at the end): the same iterations per window and
    # the same first inputs.
    problem = _problem(kind, 90)
    horizon = qp.RecedingHorizon(problem, 40, None)
    runs = {}
    for compiled in (True, False):
        sol, firsts, its = None, [], []
        for k in range(problem.steps):
            z0 = problem.z0 + 0.2 * np.sin(k + np.arange(problem.z0.size))
            window = horizon.window(k, z0)
            warm = None if sol is None else qp.shift(sol, window)
            sol = qp.solve(window, 1e-8, warm=warm, compiled=compiled, warn=False)
            assert sol.converged
            firsts.append(sol.u[0])
            its.append(sol.iterations)
        runs[compiled] = np.array(firsts), its
    assert runs[True][1] == runs[False][1]
    np.testing.assert_allclose(runs[True][0], runs[False][0], rtol=0, atol=1e-8)
