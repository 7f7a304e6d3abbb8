"""Tests of the structured interior-point engine r50lib.qp on random small problems."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from qp_reference import riccati_lq, simulate

from r50lib import _numba, qp
from r50lib.generic_qp import solve_clarabel, solve_osqp, sparse_qp


def _no_kernels():
    raise ImportError("the reference path is asked for")


@pytest.fixture(autouse=True, params=["compiled", "reference"])
def path(request, monkeypatch):
    """Every test runs on the compiled kernels and on the NumPy reference path."""
    if request.param == "reference":
        monkeypatch.setattr(qp, "_KERNELS", _numba.Kernels("r50lib.qp", "", _no_kernels))
        monkeypatch.setattr(_numba, "_warned", {"r50lib.qp"})  # the slow-path notice, once
    elif not qp._KERNELS.usable():
        pytest.skip(f"the compiled kernels are not available: {qp._KERNELS.reason}")
    return request.param


def random_problem(seed, n=5, m=2, N=23, singular_hz=True, terminal=False):
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(n, n))
    Phi *= 1.05 / np.max(np.abs(np.linalg.eigvals(Phi)))   # slightly unstable
    Gamma = rng.normal(size=(n, m))
    F = rng.normal(size=(n - 1 if singular_hz else n, n))
    Hz = F.T @ F                                             # PSD, singular if asked
    Gu = rng.normal(size=(m, m))
    Hu = Gu @ Gu.T + 0.5 * np.eye(m)                          # full, PD
    hz = rng.normal(size=(N, n)) * 3.0
    z0 = rng.normal(size=n)
    lower = -rng.uniform(0.2, 0.6, size=m)
    upper = rng.uniform(0.1, 0.6, size=m)
    extra = None
    if terminal:
        T = rng.normal(size=(n, n))
        extra = (T @ T.T, rng.normal(size=n))
    return qp.BoxLQ(Phi=Phi, Gamma=Gamma, z0=z0, Hz=Hz, hz=hz, Hu=Hu, lower=lower, upper=upper,
                     terminal=extra)


def dense_newton(problem, sigma, rz, ru, rp):
    """The Newton LQ of Factorization.solve as one dense KKT system."""
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    P, _, A, _, _ = sparse_qp(problem)
    H = (P + sp.triu(P, k=1).T).toarray()
    H[np.arange(N * m), np.arange(N * m)] += sigma.ravel()
    Aeq = A[:N * n].toarray()                    # rows: z_{k+1} - Phi z_k - Gamma u_k
    q = np.concatenate([ru.ravel(), rz.ravel()])
    kkt = np.block([[H, Aeq.T], [Aeq, np.zeros((N * n, N * n))]])
    sol = np.linalg.solve(kkt, np.concatenate([-q, rp.ravel()]))
    du = sol[:N * m].reshape(N, m)
    dz = sol[N * m:N * (m + n)].reshape(N, n)
    y = sol[N * (m + n):].reshape(N, n)
    return du, dz, -y                            # lambda_{k+1} = -y_k for these rows


@pytest.mark.parametrize("terminal", [False, True])
@pytest.mark.parametrize("block", [1, 4, 13, 40])
def test_newton_step_equals_dense_kkt(block, terminal):
    problem = random_problem(0, terminal=terminal)
    N, (n, m) = problem.steps, problem.Gamma.shape
    rng = np.random.default_rng(1)
    sigma = rng.uniform(0, 5, size=(N, m))
    rz, ru, rp = rng.normal(size=(N, n)), rng.normal(size=(N, m)), rng.normal(size=(N, n))
    cond = qp.Condenser(problem.Phi, problem.Gamma, problem.Hz, problem.Hu, block)
    HN = problem.terminal[0] if terminal else None
    dz, du, dlam = cond.factor(sigma, HN).solve(rz, ru, rp)
    du_ref, dz_ref, lam_ref = dense_newton(problem, sigma, rz, ru, rp)
    np.testing.assert_allclose(du, du_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dz[1:], dz_ref, rtol=0, atol=1e-9)
    assert np.all(dz[0] == 0)
    np.testing.assert_allclose(dlam[1:], lam_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dlam[0], problem.Phi.T @ dlam[1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed, terminal", [(2, False), (3, False), (4, True)])
def test_solution_matches_osqp_and_is_block_independent(seed, terminal):
    problem = random_problem(seed, terminal=terminal)
    ref_u, ref_z, info = solve_osqp(problem, tol=1e-10)
    assert info["status"] == "solved"
    f_ref = problem.objective(ref_z, ref_u)
    answers = []
    for block in (1, 5, 13):
        sol = qp.solve(problem, tol=1e-10, block=block)
        assert sol.converged
        assert np.all(sol.u >= problem.lower) and np.all(sol.u <= problem.upper)
        assert qp.projected_residual(problem, sol.u, sol.lam) <= 1e-10
        assert abs(problem.objective(sol.z, sol.u) - f_ref) <= 1e-7 * max(1.0, abs(f_ref))
        answers.append(sol.u)
    np.testing.assert_allclose(answers[0], answers[1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(answers[0], answers[2], rtol=0, atol=1e-8)
    np.testing.assert_allclose(answers[0], ref_u, rtol=0, atol=1e-5)


def test_costate_is_the_cost_gradient():
    # lam[0] = d f* / d z0: compare with a central finite difference of the optimal cost.
    problem = random_problem(5)
    sol = qp.solve(problem, tol=1e-11)
    direction = np.random.default_rng(6).normal(size=problem.z0.size)
    eps = 1e-5

    def f_star(z0):
        moved = qp.BoxLQ(**{**problem.__dict__, "z0": z0})
        s = qp.solve(moved, tol=1e-11)
        return moved.objective(s.z, s.u)

    fd = (f_star(problem.z0 + eps * direction) - f_star(problem.z0 - eps * direction)) / (2 * eps)
    assert fd == pytest.approx(sol.lam[0] @ direction, rel=1e-5, abs=1e-6)


def test_projected_residual_detects_a_non_optimal_point():
    problem = random_problem(7)
    sol = qp.solve(problem, tol=1e-10)
    assert qp.projected_residual(problem, sol.u, sol.lam) <= 1e-10
    shifted = np.clip(sol.u + 0.05, problem.lower, problem.upper)
    assert qp.projected_residual(problem, shifted, sol.lam) > 1e-3


def test_warm_start_reaches_the_same_answer_faster():
    problem = random_problem(8, N=40)
    cold = qp.solve(problem, tol=1e-9)
    warm = qp.solve(problem, tol=1e-9, warm=cold)
    assert warm.converged
    np.testing.assert_allclose(warm.u, cold.u, rtol=0, atol=1e-7)
    assert warm.iterations < cold.iterations


def test_iteration_limit_is_reported():
    problem = random_problem(9)
    with pytest.warns(qp.ConvergenceWarning):
        sol = qp.solve(problem, tol=1e-12, max_iter=2)
    assert sol.iterations == 2 and not sol.converged and sol.residual > 1e-12


# --- time-varying stages ---------------------------------------------------------------

def random_ltv_problem(seed, n=5, m=2, N=23, terminal=True, wide=False):
    """Every stage different: models, weights, offsets and bounds."""
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(n, n))
    Phi *= 1.05 / np.max(np.abs(np.linalg.eigvals(Phi)))
    Phi = Phi + 0.1 * rng.normal(size=(N, n, n))
    Gamma = rng.normal(size=(N, n, m))
    F = rng.normal(size=(N, n - 1, n))
    Hz = np.swapaxes(F, 1, 2) @ F                            # PSD, singular, per stage
    Gu = rng.normal(size=(N, m, m))
    Hu = Gu @ np.swapaxes(Gu, 1, 2) + 0.5 * np.eye(m)
    scale = 1e3 if wide else 1.0
    lower = -scale * rng.uniform(0.2, 0.6, size=(N, m))
    upper = scale * rng.uniform(0.1, 0.6, size=(N, m))
    extra = None
    if terminal:
        T = rng.normal(size=(n, n))
        extra = (T @ T.T, rng.normal(size=n))
    return qp.BoxLQ(Phi=Phi, Gamma=Gamma, z0=rng.normal(size=n), Hz=Hz,
                     hz=3.0 * rng.normal(size=(N, n)), Hu=Hu, lower=lower, upper=upper,
                     terminal=extra, offset=rng.normal(size=(N, n)))


@pytest.mark.parametrize("block", [1, 4, 13, 40])
def test_time_varying_newton_step_equals_dense_kkt(block):
    problem = random_ltv_problem(10)
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    rng = np.random.default_rng(11)
    sigma = rng.uniform(0, 5, size=(N, m))
    rz, ru, rp = rng.normal(size=(N, n)), rng.normal(size=(N, m)), rng.normal(size=(N, n))
    cond = qp.Condenser.for_problem(problem, block)
    dz, du, dlam = cond.factor(sigma, problem.terminal[0]).solve(rz, ru, rp)
    du_ref, dz_ref, lam_ref = dense_newton(problem, sigma, rz, ru, rp)
    np.testing.assert_allclose(du, du_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dz[1:], dz_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dlam[1:], lam_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dlam[0], problem.Phi[0].T @ dlam[1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [12, 13])
def test_time_varying_solution_matches_clarabel(seed):
    problem = random_ltv_problem(seed)
    ref_u, ref_z, info = solve_clarabel(problem, tol=1e-10)
    assert info["status"] == "Solved"
    f_ref = problem.objective(ref_z, ref_u)
    for block in (1, 5, 23):
        sol = qp.solve(problem, tol=1e-9, block=block)
        assert sol.converged
        assert np.all(sol.u >= problem.lower) and np.all(sol.u <= problem.upper)
        assert np.any(np.isclose(sol.u, problem.lower)) and np.any(np.isclose(sol.u, problem.upper))
        assert abs(problem.objective(sol.z, sol.u) - f_ref) <= 1e-6 * abs(f_ref)
        np.testing.assert_allclose(sol.z, simulate(problem, sol.u), rtol=0, atol=1e-9)


def test_time_varying_wide_limits_equal_the_riccati_recursion():
    problem = random_ltv_problem(14, wide=True)
    z, u = riccati_lq(problem)
    assert np.all(u > problem.lower) and np.all(u < problem.upper)   # no bound active
    sol = qp.solve(problem, tol=1e-11)
    assert sol.converged
    np.testing.assert_allclose(sol.u, u, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sol.z, z, rtol=0, atol=1e-8)


def test_identical_stages_equal_the_time_invariant_problem():
    lti = random_problem(15, terminal=True)
    N = lti.steps
    stacked = qp.BoxLQ(**{**lti.__dict__, "Phi": np.tile(lti.Phi, (N, 1, 1)),
                           "Hu": np.tile(lti.Hu, (N, 1, 1)), "lower": np.tile(lti.lower, (N, 1))})
    assert stacked.time_varying and not lti.time_varying
    a, b = qp.solve(lti, tol=1e-10), qp.solve(stacked, tol=1e-10)
    assert a.converged and b.converged
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.lam, b.lam, rtol=0, atol=1e-7)


def test_singular_cost_to_go_is_factored():
    # No state weight at all: every cost-to-go Hessian is singular (zero), which the
    # square-root recursion handles by its semi-definite branch.
    problem = random_problem(16)
    problem = qp.BoxLQ(**{**problem.__dict__, "Hz": np.zeros_like(problem.Hz)})
    ref_u, ref_z, info = solve_osqp(problem, tol=1e-10)
    sol = qp.solve(problem, tol=1e-10, block=4)
    assert sol.converged
    assert abs(problem.objective(sol.z, sol.u) - problem.objective(ref_z, ref_u)) <= 1e-7


def test_active_set_from_the_optimum_takes_one_step():
    problem = random_ltv_problem(17)
    sol = qp.solve(problem, tol=1e-10)
    again = qp.solve(problem, tol=1e-10, warm=sol)
    assert again.converged and again.iterations == 1
    np.testing.assert_allclose(again.u, sol.u, rtol=0, atol=1e-9)


def test_receding_horizon_windows_with_shift():
    # Windows of a longer time-varying problem, each warm-started from the previous
    # one moved on by shift(): same answers as cold starts, far fewer iterations.
    full = random_ltv_problem(18, N=40, terminal=False)
    sol, z0, warm_iters, cold_iters = None, full.z0, 0, 0
    for k in range(10):
        window = full.window(k, k + 20, z0)
        warm = None if sol is None else qp.shift(sol, window)
        if warm is not None:
            assert warm.u.shape == (20, 2)
            np.testing.assert_allclose(warm.u[:-1], sol.u[1:])
        sol = qp.solve(window, tol=1e-9, warm=warm)
        cold = qp.solve(window, tol=1e-9)
        assert sol.converged and cold.converged
        np.testing.assert_allclose(sol.u, cold.u, rtol=0, atol=1e-7)
        if k:
            warm_iters += sol.iterations
            cold_iters += cold.iterations
        z0 = sol.z[1]
    assert warm_iters < 0.6 * cold_iters                      # measured: 46 against 90
    shrunk = qp.shift(sol, full.window(10, 29, sol.z[1]))
    assert shrunk.u.shape == (19, 2)


def _terminal_costs(seed, N, n):
    """N + 1 random terminal costs: PSD Hessians (rank n - 1) and linear terms."""
    rng = np.random.default_rng(seed)
    F = rng.normal(size=(N + 1, n - 1, n))
    return np.swapaxes(F, 1, 2) @ F, rng.normal(size=(N + 1, n))


def test_receding_horizon_windows_are_the_problem_s_windows():
    # Known answer: a window of RecedingHorizon is BoxLQ.window with the terminal cost of
    # its last stage, checked there once for all; the window shrinks at the end.
    full = random_ltv_problem(30, N=30, terminal=False)
    HN, hN = _terminal_costs(31, 30, 5)
    horizon = qp.RecedingHorizon(full, 12, (HN, hN))
    for k in (0, 7, 18, 25, 29):
        last = min(k + 12, 30)
        z0 = np.full(5, 0.1 * k)
        got, expected = horizon.window(k, z0), full.window(k, last, z0, (HN[last], hN[last]))
        assert got.steps == last - k
        for name in ("Phi", "Gamma", "Hz", "hz", "Hu", "lower", "upper", "offset", "z0"):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))
        for a, b in zip(got.terminal, expected.terminal, strict=True):
            np.testing.assert_array_equal(a, b)
        sol, ref = qp.solve(got, tol=1e-10), qp.solve(expected, tol=1e-10)
        assert sol.converged and sol.iterations == ref.iterations
        np.testing.assert_array_equal(sol.u, ref.u)
    assert qp.RecedingHorizon(full, 30).window(3, full.z0).terminal is None


def test_receding_horizon_checks_its_arguments_once():
    full = random_ltv_problem(32, N=20, terminal=False)
    HN, hN = _terminal_costs(33, 20, 5)
    with pytest.raises(ValueError, match=r"steps must be an integer in \[1, 20\]"):
        qp.RecedingHorizon(full, 21)
    with pytest.raises(ValueError, match="steps"):
        qp.RecedingHorizon(full, 0)
    with pytest.raises(ValueError, match="problem must be a BoxLQ"):
        qp.RecedingHorizon(full.__dict__, 5)
    with pytest.raises(ValueError, match="terminal HN"):
        qp.RecedingHorizon(full, 5, (HN[:-1], hN[:-1]))
    bad = HN.copy()
    bad[7] = -np.eye(5)                                    # negative definite
    with pytest.raises(ValueError, match="terminal HN"):
        qp.RecedingHorizon(full, 5, (bad, hN))
    bad = HN.copy()
    bad[3, 0, 1] += 1e-3                                   # not symmetric
    with pytest.raises(ValueError, match="terminal HN"):
        qp.RecedingHorizon(full, 5, (bad, hN))
    with pytest.raises(ValueError, match="terminal hN"):
        qp.RecedingHorizon(full, 5, (HN, np.full((21, 5), np.nan)))
    horizon = qp.RecedingHorizon(full, 5, (HN, hN))
    with pytest.raises(ValueError, match=r"k must be a stage in \[0, 20\)"):
        horizon.window(20, full.z0)
    with pytest.raises(ValueError, match="z0"):
        horizon.window(0, np.full(5, np.inf))
    with pytest.raises(ValueError, match="z0"):
        horizon.window(0, np.zeros(4))


# --- bad input ---------------------------------------------------------------------

def _fields(problem, **changes):
    return {**problem.__dict__, **changes}


@pytest.mark.parametrize("change, name", [
    ({"hz": np.zeros((0, 5))}, "hz"),
    ({"Phi": np.zeros((22, 5, 5))}, "Phi"),
    ({"Phi": np.zeros((5, 4))}, "Phi"),
    ({"Gamma": np.zeros((23, 4, 2))}, "Gamma"),
    ({"Gamma": np.zeros((22, 5, 2))}, "Gamma"),
    ({"Hz": np.zeros((22, 5, 5))}, "Hz"),
    ({"Hu": np.zeros((23, 2, 2))}, "Hu"),
    ({"Hu": np.ones((2, 2)) * [[1.0], [2.0]]}, "Hu"),
    ({"z0": np.zeros(4)}, "z0"),
    ({"z0": np.full(5, np.nan)}, "z0"),
    ({"hz": np.full((23, 5), np.inf)}, "hz"),
    ({"lower": np.zeros((22, 2))}, "lower"),
    ({"upper": np.full(2, -1.0)}, "lower must be < upper"),
    ({"offset": np.zeros((22, 5))}, "offset"),
    ({"terminal": (np.eye(4), np.zeros(4))}, "terminal"),
    ({"terminal": np.eye(5)}, "terminal"),
])
def test_bad_problem(change, name):
    problem = random_ltv_problem(19)
    with pytest.raises(ValueError, match=name):
        qp.BoxLQ(**_fields(problem, **change))


def test_bad_solver_arguments():
    problem = random_ltv_problem(20)
    lti = random_problem(20)
    with pytest.raises(ValueError, match="tol"):
        qp.solve(problem, tol=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        qp.solve(problem, max_iter=-1)
    with pytest.raises(ValueError, match="block"):
        qp.solve(problem, block=0)
    with pytest.raises(ValueError, match="condenser"):
        qp.solve(problem, condenser=qp.Condenser.for_problem(lti))
    with pytest.raises(ValueError, match="condenser"):
        qp.solve(problem.window(0, 10, problem.z0), condenser=qp.Condenser.for_problem(problem))
    sol = qp.solve(problem)
    with pytest.raises(ValueError, match="warm"):
        qp.solve(problem.window(0, 10, problem.z0), warm=sol)
    with pytest.raises(ValueError, match="window"):
        problem.window(5, 5, problem.z0)
    with pytest.raises(ValueError, match="window"):
        problem.window(0, 24, problem.z0)
    with pytest.raises(ValueError, match="stages"):
        qp.shift(sol, problem.window(0, 10, problem.z0))


def test_non_convergence_warns():
    problem = random_ltv_problem(21)
    with pytest.warns(qp.ConvergenceWarning, match="not the optimum"):
        sol = qp.solve(problem, tol=1e-12, max_iter=3)
    assert not sol.converged and sol.residual > 1e-12


def test_a_missing_generic_solver_says_how_to_install_it(monkeypatch):
    from r50lib import generic_qp

    monkeypatch.setitem(sys.modules, "osqp", None)       # import osqp now raises ImportError
    problem = qp.BoxLQ(Phi=np.eye(1), Gamma=np.eye(1), z0=np.ones(1), Hz=np.eye(1),
                       hz=np.zeros((2, 1)), Hu=np.eye(1), lower=-np.ones(1), upper=np.ones(1))
    with pytest.raises(ImportError, match=r'osqp is not installed: pip install "r50lib\[bench\]"'):
        generic_qp.solve_osqp(problem)


def test_reprs_are_the_sizes_and_how_the_solve_ended():
    problem = qp.BoxLQ(Phi=np.eye(2), Gamma=np.eye(2)[:, :1], z0=np.ones(2), Hz=np.eye(2),
                       hz=np.zeros((3, 2)), Hu=np.eye(1), lower=-np.ones(1), upper=np.ones(1))
    assert repr(problem) == "BoxLQ(3 stages, 2 states, 1 inputs, time-invariant)"
    window = problem.window(1, 3, np.zeros(2), (np.eye(2), np.zeros(2)))
    assert repr(window) == "BoxLQ(2 stages, 2 states, 1 inputs, time-invariant, terminal cost)"
    sol = qp.solve(problem, tol=1e-10)
    assert re.fullmatch(rf"BoxLQSolution\(3 stages, converged in {sol.iterations} iterations, "
                        r"residual < 1e-\d+, [0-9.e-]+ s\)", repr(sol))
