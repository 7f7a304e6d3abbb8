"""Tests of r50lib.bounded: known answers on small problems (eqs. 45-56)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from r50lib import bounded, metrics, qp
from r50lib.generic_qp import solve_osqp
from r50lib.limits import to_bounds
from r50lib.model import r50
from r50lib.simulation import Simulation, loop_matrices, simulate
from r50lib.tracking import design
from r50lib.trajectories import Reference, from_waypoints

WIDE = 5000.0  # degrees: limits that never bind on these references


@pytest.fixture(scope="module")
def plant():
    return r50("cruise")


@pytest.fixture(scope="module")
def case3(plant):
    return design(plant, eta=5, Q=1, R=1)


@pytest.fixture(scope="module")
def short_ref():
    """A 2 s climbing leg and 1 s of hover, sampled at 0.1 s: 30 steps at dt = 0.1."""
    return from_waypoints([(20.0, 0.0, 2.0)], speed=10.0, dt=0.1, hold=1.0)


def tracking_qp(d, ref, dt, lower=None, upper=None, z0=None):
    """The bounded problem written out independently of r50lib.bounded.

    J = sum_k dt (x_aug,k+1' Q x_aug,k+1 + u_k' R u_k) on z with x_aug = M z + c:
    Hz = 2 dt M'QM, h_k = 2 dt M'Q c_k, Hu = 2 dt R (J minus a constant).
    """
    ref = ref.resample(dt)
    Phi, G, M = loop_matrices(d, dt)
    c = np.zeros((ref.t.size, 17))
    c[:, :3] = d.eta * ref.xyz
    lower = np.full(4, -1e3) if lower is None else lower
    upper = np.full(4, 1e3) if upper is None else upper
    return qp.BoxLQ(Phi=Phi, Gamma=G, z0=np.zeros(17) if z0 is None else z0,
                     Hz=2 * dt * M.T @ d.Q @ M, hz=(2 * dt * (c @ d.Q) @ M)[1:],
                     Hu=2 * dt * d.R, lower=lower, upper=upper), ref


def unconstrained_lq(d, ref, dt):
    """Finite-horizon tracking LQ by the discrete Riccati recursion (no bounds).

    P_N = Hz, p_N = h_N; S = Hu + G'PG, K = S^-1 G'P Phi, k = S^-1 G'p;
    P <- Phi'P(Phi - G K) (+ Hz), p <- (Phi - G K)'p (+ h_k); u = -K z - k.
    """
    problem, _ = tracking_qp(d, ref, dt)
    Phi, G, Hz, Hu, h = problem.Phi, problem.Gamma, problem.Hz, problem.Hu, problem.hz
    N = h.shape[0]
    P, p = Hz.copy(), h[N - 1].copy()
    gains = [None] * N
    for k in range(N - 1, -1, -1):
        S = Hu + G.T @ P @ G
        K = np.linalg.solve(S, G.T @ P @ Phi)
        kff = np.linalg.solve(S, G.T @ p)
        gains[k] = (K, kff)
        Acl = Phi - G @ K
        P, p = Phi.T @ P @ Acl, Acl.T @ p
        if k >= 1:
            P, p = P + Hz, p + h[k - 1]
        P = 0.5 * (P + P.T)
    z = np.zeros((N + 1, 17))
    u = np.zeros((N, 4))
    for k in range(N):
        K, kff = gains[k]
        u[k] = -K @ z[k] - kff
        z[k + 1] = Phi @ z[k] + G @ u[k]
    return z, u


def osqp_reference(d, ref, dt, limits, z0=None, tol=1e-9):
    """The same problem solved as one generic sparse QP by OSQP; returns (J, u)."""
    lower, upper = to_bounds(limits)
    problem, grid = tracking_qp(d, ref, dt, lower, upper, z0)
    u, z, info = solve_osqp(problem, tol=tol)
    assert info["status"] == "solved"
    sim = Simulation.from_states(d, grid, z, u, bounds="osqp", limits=limits)
    return metrics.cost(sim), u


# --- known answers ----------------------------------------------------------------

def test_wide_limits_equal_unconstrained_riccati(case3, short_ref):
    dt = 0.1
    sol = bounded.optimal(case3, short_ref, dt=dt, limits=[WIDE] * 4, tol=1e-11)
    z, u = unconstrained_lq(case3, short_ref, dt)
    assert sol.converged
    assert np.max(np.abs(u)) > np.deg2rad(5)          # the paper's limits would bind
    np.testing.assert_allclose(sol.u, u, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sol.position, z[:, :3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(sol.x, z[:, 3:], rtol=0, atol=1e-8)


def test_matches_generic_sparse_qp(case3, short_ref):
    dt = 0.1
    sol = bounded.optimal(case3, short_ref, dt=dt, tol=1e-9)
    assert metrics.saturated_fraction(sol) > 0.2      # the bounds are active
    cost, u = osqp_reference(case3, short_ref, dt, limits=None)
    assert abs(sol.cost - cost) <= 1e-6 * abs(cost)
    np.testing.assert_allclose(sol.u, u, rtol=0, atol=1e-5)


def test_discrete_cost_known_answer(case3):
    # Hover at the origin with zero inputs while the reference sits at a fixed offset r:
    # J = sum_{k=1}^{N} dt eta^2 |r|^2 (Q = I).
    t = np.linspace(0.0, 1.0, 11)
    r = np.array([3.0, -4.0, 12.0])                   # N, E, A; |r| = 13 ft
    ref = Reference(t=t, position=np.tile(r, (11, 1)), velocity=np.zeros((11, 3)))
    sim = Simulation.from_states(case3, ref, np.zeros((11, 17)), np.zeros((10, 4)))
    assert metrics.cost(sim) == pytest.approx(10 * 0.1 * 25.0 * 169.0, rel=1e-12)


def _pmp_bound(sol, d, dt, tol) -> float:
    """The largest ``pmp_residual`` a solve converged at ``tol`` may report.

    The solver stops when its projected residual, in its own scaling, is <= tol.
    ``pmp_residual`` evaluates eq. (56) again in the paper's scaling, from the gradient
    ``u R + p' B`` (``B = Gamma_aug / dt``): where its terms cancel, rounding leaves up
    to about eps sum_j |p_j B_ji| / r_i, beyond tol when the costates are large.
    """
    _, Gamma, M = loop_matrices(d, dt)
    terms = np.abs(sol.costate[1:]) @ np.abs(M @ Gamma / dt)
    return tol + np.finfo(float).eps * terms.max() / np.diag(d.R).min()


def test_pmp_condition_with_the_bounded_costate(case3, short_ref):
    dt = 0.1
    sol = bounded.optimal(case3, short_ref, dt=dt, tol=1e-9)
    assert sol.pmp_residual < 1e-6
    # Eq. (56) recomputed from the returned costate: u_k = clip(-R^-1 (Gamma_aug/dt)' p_{k+1}).
    Phi, Gamma, M = loop_matrices(case3, dt)
    B = M @ Gamma / dt
    u_tilde = -np.linalg.solve(case3.R, (sol.costate[1:] @ B).T).T
    clipped = np.clip(u_tilde, sol.lower, sol.upper)
    assert np.max(np.abs(sol.u - clipped)) < 1e-6
    assert np.any(np.abs(u_tilde) > 1.5 * sol.upper)  # u~ really exceeds the limits
    # The costate of the continuous-time LQR, p = P x_aug, does not satisfy it.
    u_lqr = -(sol.x_aug[:-1] @ case3.K.T)
    assert np.max(np.abs(sol.u - np.clip(u_lqr, sol.lower, sol.upper))) > 1e-3


def test_optimal_beats_the_saturated_lqr(case3, short_ref):
    dt = 0.1
    sol = bounded.optimal(case3, short_ref, dt=dt)
    sat = bounded.saturated(case3, short_ref, dt=dt)
    assert sat.bounds == "saturate"
    assert np.all(sat.u >= sat.lower) and np.all(sat.u <= sat.upper)
    assert sol.cost < metrics.cost(sat)


def test_mpc_full_horizon_equals_optimal(case3, short_ref):
    dt = 0.1
    sol = bounded.optimal(case3, short_ref, dt=dt, tol=1e-10)
    run = bounded.mpc(case3, short_ref, dt=dt, horizon=10.0, tol=1e-10)
    assert run.bounds == "mpc" and run.converged
    assert run.solve_times.shape == (run.u.shape[0],)
    np.testing.assert_allclose(run.u, sol.u, rtol=0, atol=1e-6)
    assert run.cost == pytest.approx(sol.cost, rel=1e-8)
    np.testing.assert_allclose(run.costate, sol.costate, rtol=1e-5, atol=1e-6)


def test_mpc_short_horizon_respects_bounds_and_tracks(case3, short_ref):
    run = bounded.mpc(case3, short_ref, dt=0.1, horizon=1.0)
    assert run.converged and run.stable
    assert np.all(run.u >= run.lower) and np.all(run.u <= run.upper)
    assert run.pmp_residual < 1e-5


def test_mpc_reports_every_window(case3, short_ref):
    calls = []
    run = bounded.mpc(case3, short_ref, dt=0.1, horizon=1.0,
                      progress=lambda done, total: calls.append((done, total)))
    steps = run.u.shape[0]
    assert calls == [(k, steps) for k in range(1, steps + 1)]
    with pytest.raises(TypeError, match="^progress must be a callable"):
        bounded.mpc(case3, short_ref, dt=0.1, horizon=1.0, progress="bar")


def test_reference_is_resampled(case3, short_ref):
    sol = bounded.optimal(case3, short_ref, dt=0.05)
    np.testing.assert_allclose(np.diff(sol.t), 0.05, rtol=0, atol=1e-12)
    assert sol.u.shape == (60, 4)
    # Linear interpolation: a new sample halfway between two old ones is their mean.
    np.testing.assert_allclose(sol.reference.position[1],
                               0.5 * (short_ref.position[0] + short_ref.position[1]))
    same = bounded.optimal(case3, short_ref.resample(0.05), dt=0.05)
    np.testing.assert_allclose(sol.u, same.u, rtol=0, atol=1e-12)


def test_result_shapes_frame_and_metrics(case3, short_ref):
    sol = bounded.optimal(case3, short_ref, dt=0.1)
    N = 30
    assert isinstance(sol, Simulation)
    assert sol.u.shape == (N, 4) and sol.x.shape == (N + 1, 14)
    assert sol.position.shape == (N + 1, 3) and sol.costate.shape == (N + 1, 17)
    assert sol.iterations > 0 and sol.solve_time > 0 and sol.solve_times.shape == (1,)
    frame = sol.to_frame()
    assert "p_e_x" in frame and "p_psi" in frame and len(frame) == N + 1
    summary = metrics.summary(sol)
    assert summary["stable"] is True
    assert summary["max_abs_lat_deg"] <= 5.0


def test_initial_state(case3, short_ref):
    z0 = np.zeros(17)
    z0[3] = 5.0                                        # start with u = 5 ft/s
    sol = bounded.optimal(case3, short_ref, dt=0.1, initial=z0, tol=1e-9)
    assert sol.x[0, 0] == 5.0 and sol.converged
    cost, _ = osqp_reference(case3, short_ref, 0.1, limits=None, z0=z0)
    assert abs(sol.cost - cost) <= 1e-6 * abs(cost)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    north=st.floats(-40, 40), east=st.floats(-40, 40), climb=st.floats(-10, 10),
    eta=st.floats(0.1, 10), q=st.floats(0.01, 10), r=st.floats(0.01, 10),
    lat=st.floats(1, 10), ped=st.floats(5, 30), col=st.floats(2, 15),
)
def test_bounds_never_violated(plant, north, east, climb, eta, q, r, lat, ped, col):
    if abs(north) + abs(east) < 1.0:
        north = 10.0
    ref = from_waypoints([(north, east, climb)], speed=10.0, dt=0.1, hold=0.5)
    d = design(plant, eta=eta, Q=q, R=r)
    limits = [lat, lat, ped, col]
    sol = bounded.optimal(d, ref, dt=0.1, limits=limits, tol=1e-8)
    half = np.deg2rad(limits)
    assert sol.converged
    assert np.all(sol.u >= -half) and np.all(sol.u <= half)
    assert sol.pmp_residual <= _pmp_bound(sol, d, 0.1, 1e-8)


def test_asymmetric_limits(case3, short_ref):
    limits = ([-2.0, -5.0, -22.0, -3.0], [5.0, 1.0, 22.0, 10.0])
    sol = bounded.optimal(case3, short_ref, dt=0.1, limits=limits, tol=1e-9)
    assert sol.converged and sol.pmp_residual < 1e-8
    assert np.all(sol.u >= np.deg2rad(limits[0])) and np.all(sol.u <= np.deg2rad(limits[1]))
    cost, _ = osqp_reference(case3, short_ref, 0.1, limits=limits)
    assert abs(sol.cost - cost) <= 1e-6 * abs(cost)


def test_saturated_is_the_simulation_with_bounds_saturate(case3, short_ref):
    sat = bounded.saturated(case3, short_ref, dt=0.02)
    sim = simulate(case3, short_ref, dt=0.02, bounds="saturate")
    np.testing.assert_array_equal(sat.u, sim.u)


# --- bad input ---------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, name", [
    ({"limits": [0, 5, 22, 10]}, "limits"),
    ({"limits": [-1, 5, 22, 10]}, "limits"),
    ({"limits": ([5, 5, 22, 10], [-5, -5, -22, -10])}, "limits"),
    ({"dt": 0.0}, "dt"),
    ({"dt": -0.1}, "dt"),
    ({"dt": 10.0}, "dt"),
    ({"tol": 0.0}, "tol"),
    ({"tol": 0.5}, "tol"),
    ({"initial": np.zeros(14)}, "initial"),
    ({"initial": np.full(17, np.nan)}, "initial"),
    ({"limits": ([1, -5, -22, -10], [5, 5, 22, 10])}, "contain zero"),
    ({"limits": ([-5, -5, -22, -10], [5, -1, 22, 10])}, "contain zero"),
])
@pytest.mark.parametrize("method", [bounded.optimal, bounded.mpc])
def test_bad_input(case3, short_ref, method, kwargs, name):
    with pytest.raises(ValueError, match=name):
        method(case3, short_ref, **kwargs)


@pytest.mark.parametrize("horizon", [0.1, 0.0, -1.0, float("nan")])
def test_bad_horizon(case3, short_ref, horizon):
    with pytest.raises(ValueError, match="horizon"):
        bounded.mpc(case3, short_ref, dt=0.1, horizon=horizon)


@pytest.mark.parametrize("method", [bounded.optimal, bounded.mpc, bounded.saturated])
def test_bad_objects(case3, short_ref, method):
    with pytest.raises(ValueError, match="design"):
        method("not a design", short_ref)
    with pytest.raises(ValueError, match="reference"):
        method(case3, np.zeros((5, 3)))


def test_reference_needs_two_samples():
    with pytest.raises(ValueError, match="two samples"):
        Reference(t=[0.0], position=np.zeros((1, 3)), velocity=np.zeros((1, 3)))


def test_mpc_terminal_cost_is_the_discrete_lqr_value(case3):
    # Fixed reference, limits that never bind: the receding horizon with the LQR
    # cost-to-go as terminal cost is the discrete LQR law u = -K_d x_aug at every step
    # (dynamic programming), whatever the horizon.
    from scipy.linalg import solve_discrete_are

    dt, steps = 0.1, 20
    t = dt * np.arange(steps + 1)
    ref = Reference(t=t, position=np.tile([10.0, -5.0, 3.0], (steps + 1, 1)),
                    velocity=np.zeros((steps + 1, 3)))
    run = bounded.mpc(case3, ref, dt=dt, horizon=0.5, limits=[WIDE] * 4, tol=1e-11)
    Phi, G, M = loop_matrices(case3, dt)
    A_d, B_d = M @ Phi @ np.linalg.inv(M), M @ G
    P = solve_discrete_are(A_d, B_d, dt * case3.Q, dt * case3.R)
    K_d = np.linalg.solve(dt * case3.R + B_d.T @ P @ B_d, B_d.T @ P @ A_d)
    u_lqr = -run.x_aug[:-1] @ K_d.T
    # The last windows reach the end of the reference (no terminal cost there).
    np.testing.assert_allclose(run.u[:steps - 5], u_lqr[:steps - 5], rtol=0, atol=1e-8)
    assert np.max(np.abs(run.u[-1] - u_lqr[-1])) > 1e-4
    plain = bounded.mpc(case3, ref, dt=dt, horizon=0.5, limits=[WIDE] * 4, terminal=None)
    assert np.max(np.abs(plain.u[0] - u_lqr[0])) > 1e-3


def test_bad_terminal(case3, short_ref):
    with pytest.raises(ValueError, match="terminal"):
        bounded.mpc(case3, short_ref, dt=0.1, terminal="dare")


def test_compare_tabulates_the_three_methods(case3, short_ref):
    table = bounded.compare(case3, short_ref, dt=0.1, horizon=3.0)
    assert list(table.index) == ["saturated", "optimal", "mpc"]
    assert table.loc["optimal", "cost"] <= table.loc["saturated", "cost"]
    # A horizon covering the reference: MPC is the optimum.
    assert table.loc["mpc", "cost"] == pytest.approx(table.loc["optimal", "cost"], rel=1e-6)
    assert np.all(table["max_abs_lat_deg"] <= 5.0 + 1e-9)
    assert {"mse_n", "mse_n_body", "saturated_fraction", "stable"} <= set(table.columns)
    with pytest.raises(ValueError, match="dt"):
        bounded.compare(case3, short_ref, dt=-1.0)


def test_compare_checks_the_horizon_before_any_work(case3, short_ref, monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(bounded, "saturated", fail)
    with pytest.raises(ValueError, match="horizon"):
        bounded.compare(case3, short_ref, dt=0.1, horizon=0.1)


@pytest.mark.slow
def test_tight_asymmetric_limits_and_a_random_initial_state_converge_or_warn(case3):
    # The adversarial case: limits of a few degrees, not symmetric, and a random initial
    # state. Before, 4 of these 24 runs stopped at the iteration limit with pmp_residual
    # ~0.1 rad and no warning (an interior start off the dynamics that the tight box
    # blocked). Each run now converges, or says that it did not.
    ref = from_waypoints([(100.0, 0.0, 5.0), (100.0, 100.0, 5.0)], speed=10.0, dt=0.05, hold=1.0)
    converged = 0
    for seed in range(24):
        rng = np.random.default_rng(seed)
        limits = (-rng.uniform(1, 4, 4), rng.uniform(1, 4, 4))
        z0 = 0.2 * rng.normal(size=17)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sol = bounded.optimal(case3, ref, dt=0.1, limits=limits, initial=z0)
        warned = any(issubclass(w.category, qp.ConvergenceWarning) for w in caught)
        assert warned != sol.converged
        if sol.converged:
            # a random start makes the costates huge (|p' B| up to ~3e11 here): measured
            # pmp_residual up to 2.4e-6 where the solver's own residual is 6.4e-7. A stop
            # far from the optimum (the old failure: ~0.1 rad) is still caught.
            assert sol.pmp_residual <= _pmp_bound(sol, case3, 0.1, 1e-6)
            converged += 1
        assert np.all(sol.u >= sol.lower) and np.all(sol.u <= sol.upper)
    assert converged >= 22                             # measured: 23 of 24


def test_repr_adds_the_cost_and_the_solver_to_the_run(short_ref):
    sol = bounded.optimal(design(r50("cruise"), eta=5, Q=1, R=1), short_ref, dt=0.1)
    text = repr(sol)
    assert text == ("BoundedSolution(R-50 cruise, eta=5, optimal, 0 to 3 s at dt 0.1 s; stable, "
                    f"cost 7,373, converged in {sol.iterations} iterations)")
    assert len(text) <= 120
