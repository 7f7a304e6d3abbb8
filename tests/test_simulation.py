"""Tests of r50lib.simulation: the sampled-data tracking loop."""

import warnings

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from r50lib import _validation, model, simulation, trajectories
from r50lib.simulation import closed_loop, simulate


@pytest.fixture(scope="module")
def designs(case1, case3):
    return {"low": case1, "high": case3}


def test_scalar_plant_matches_closed_form():
    a, b, k, r, dt, x0 = -0.5, 2.0, 0.8, 3.0, 0.1, 1.0
    phi = np.exp(a * dt)
    gamma = (np.exp(a * dt) - 1) / a * b                    # ZOH of x' = a x + b u
    steps = 60
    z, u = closed_loop([[phi]], [[gamma]], [[k]], [[1.0]], np.full((steps, 1), -r), z0=[x0])
    lam = phi - gamma * k                                    # u = -k (x - r)
    x_ss = gamma * k * r / (1 - lam)
    expected = x_ss + (x0 - x_ss) * lam ** np.arange(steps + 1)
    np.testing.assert_allclose(z[:, 0], expected, rtol=1e-13)
    np.testing.assert_allclose(u[:, 0], -k * (expected[:-1] - r), rtol=1e-12)


def test_double_integrator_deadbeat_reaches_the_target_in_two_steps():
    dt = 0.2
    Phi = [[1, dt], [0, 1]]
    Gamma = [[dt ** 2 / 2], [dt]]
    K = [[1 / dt ** 2, 1.5 / dt]]                            # Phi - Gamma K is nilpotent
    offsets = np.tile([-4.0, 0.0], (6, 1))                   # controller state z - [4, 0]
    z, u = closed_loop(Phi, Gamma, K, np.eye(2), offsets, z0=[1.0, -2.0])
    np.testing.assert_allclose(z[2:], np.tile([4.0, 0.0], (5, 1)), atol=1e-12)
    assert u[0, 0] == pytest.approx(-(1 / dt ** 2 * (1 - 4) + 1.5 / dt * (-2)))
    np.testing.assert_allclose(u[2:], 0.0, atol=1e-10)


def test_saturated_scalar_closed_form():
    phi, gamma, U = 0.9, 0.1, 0.5
    steps = 20
    z, u = closed_loop([[phi]], [[gamma]], [[100.0]], [[1.0]], np.full((steps, 1), -10.0),
                       lower=[-U], upper=[U])
    # far from the target the input sits on the upper bound: x_k = (1 - phi^k) gamma U / (1 - phi)
    expected = (1 - phi ** np.arange(steps + 1)) * gamma * U / (1 - phi)
    np.testing.assert_allclose(z[:, 0], expected, rtol=1e-13)
    np.testing.assert_array_equal(u, U)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.floats(0.01, 5.0), st.floats(0.01, 5.0))
def test_clipping_never_exceeds_a_bound_on_random_systems(seed, lo, hi):
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(4, 4))
    Gamma = rng.normal(size=(4, 2))
    K = 10 * rng.normal(size=(2, 3))
    M = rng.normal(size=(3, 4))
    lower, upper = np.array([-lo, -hi]), np.array([hi, lo])
    _, u = closed_loop(Phi, Gamma, K, M, rng.normal(size=(30, 3)), z0=rng.normal(size=4),
                       lower=lower, upper=upper)
    assert np.all(u >= lower) and np.all(u <= upper)


@settings(max_examples=15, deadline=None)
@given(st.tuples(*[st.floats(0.2, 30.0)] * 4))
def test_saturate_respects_the_limits_on_the_r50(designs, short_ref, limits):
    sim = simulate(designs["high"], short_ref, 0.01, bounds="saturate", limits=limits)
    peak = np.rad2deg(np.max(np.abs(sim.u), axis=0))
    assert np.all(peak <= np.asarray(limits) * (1 + 1e-12))


def test_zero_reference_gives_zero_motion(designs):
    ref = trajectories.Reference(t=[0.0, 2.0], position=np.zeros((2, 3)),
                                 velocity=np.zeros((2, 3)))
    for bounds in (None, "saturate"):
        sim = simulate(designs["high"], ref, 0.01, bounds=bounds)
        assert sim.t.size == 201
        for name in ("x", "u", "position", "error", "local_position", "local_velocity"):
            np.testing.assert_array_equal(getattr(sim, name), 0.0)
        np.testing.assert_array_equal(sim.mse(), 0.0)


def test_hover_at_a_point_converges_there(designs):
    target = (10.0, -5.0, 3.0)
    ref = trajectories.Reference(t=[0.0, 60.0], position=[target, target],
                                 velocity=np.zeros((2, 3)))
    sim = simulate(designs["high"], ref, 0.01)
    np.testing.assert_allclose(sim.local_position[-1], target, atol=1e-6)
    np.testing.assert_allclose(sim.x[-1], 0.0, atol=1e-6)    # x_aug = 0 is the equilibrium
    np.testing.assert_allclose(sim.error[-1], 0.0, atol=1e-6)


def test_matches_python_control_forced_response(designs, short_ref):
    d, dt = designs["low"], 0.01
    sim = simulate(d, short_ref, dt)
    Phi, Gamma, M = simulation.loop_matrices(d, dt)
    # the same loop, written as a discrete system driven by the reference r_k:
    # z+ = (Phi - Gamma K M) z - Gamma K_e eta r
    n = Phi.shape[0]
    sys = control.ss(Phi - Gamma @ d.K @ M, -Gamma @ d.K[:, :3] * d.eta, np.eye(n),
                     np.zeros((n, 3)), dt)
    resp = control.forced_response(sys, sim.t - sim.t[0], sim.reference.xyz.T)
    z = np.hstack([sim.position, sim.x])
    np.testing.assert_allclose(z, resp.states.T, rtol=1e-9, atol=1e-9)


def test_spectral_radius_is_exp_of_the_slowest_pole_for_small_dt(designs):
    ref = trajectories.Reference(t=[0.0, 0.5], position=np.zeros((2, 3)),
                                 velocity=np.zeros((2, 3)))
    for d in designs.values():
        sim = simulate(d, ref, 0.001)
        expected = np.exp(0.001 * d.closed_loop_poles.real.max())
        assert sim.spectral_radius == pytest.approx(expected, rel=1e-6)
        assert simulation.spectral_radius(d, 0.001) == sim.spectral_radius
        assert sim.stable and not sim.diverged


def test_coarse_sampling_destabilizes_the_loop(designs, short_ref):
    # the fastest closed-loop pole (about -60 1/s) makes 0.05 s (20 Hz) too slow; the
    # diverging run is a result (no overflow warning, no error)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sim = simulate(designs["high"], trajectories.paper_trajectory("rectangle"), 0.05)
    assert sim.spectral_radius > 1 and not sim.stable and sim.diverged


@pytest.mark.parametrize("dt", [1e-12, 1e-300, 5e-324])
def test_a_dt_too_small_for_memory_is_refused_before_allocating(designs, short_ref, dt):
    # 3 s at 1e-12 s would be 3e12 samples of 74 floats: about 1.8e15 bytes
    with pytest.raises(ValueError, match=r"^dt = .* s is too small: its arrays would"):
        simulate(designs["high"], short_ref, dt)


def test_the_memory_estimate_scales_with_the_samples(designs, short_ref, monkeypatch):
    # refused exactly when 8 * FLOATS_PER_SAMPLE * samples exceeds what is available
    need = 8.0 * simulation.FLOATS_PER_SAMPLE * short_ref.samples(0.1)
    monkeypatch.setattr(_validation, "available_memory", lambda: need)
    assert simulate(designs["high"], short_ref, 0.1).t.size == short_ref.samples(0.1) == 31
    monkeypatch.setattr(_validation, "available_memory", lambda: need - 1.0)
    with pytest.raises(ValueError, match=r"dt must be at least 0.1 s"):
        simulate(designs["high"], short_ref, 0.1)


def test_result_frame_and_shapes(designs, short_ref):
    sim = simulate(designs["low"], short_ref, 0.02)
    n = sim.t.size
    assert sim.x.shape == (n, 14) and sim.u.shape == (n - 1, 4)
    assert sim.x_aug.shape == (n, 17) and sim.dt == pytest.approx(0.02)
    np.testing.assert_allclose(sim.error, 0.01 * (sim.reference.xyz - sim.position))
    frame = sim.to_frame()
    assert frame.shape == (n, 3 + 14 + 3 + 4 + 6 + 6)
    assert frame.index.name == "t"
    assert frame["delta_col"].isna().sum() == 1 and np.isnan(frame["delta_col"].iloc[-1])
    np.testing.assert_array_equal(frame["A"], sim.local_position[:, 2])
    np.testing.assert_array_equal(frame["V_E_ref"], sim.reference.velocity[:, 1])


def test_inertial_path_at_a_right_angle_heading(designs):
    # Flying forward at u = 10 ft/s with the heading held at 90 degrees (east): the
    # body-integrated position runs north, eq. (58) rotates it east, but only the
    # integrated local velocity is the path actually flown (10 ft/s east from the start).
    t = np.linspace(0.0, 4.0, 41)
    ref = trajectories.Reference(t, np.zeros((41, 3)), np.zeros((41, 3)))
    z = np.zeros((41, 17))
    z[:, 3 + model.STATE_NAMES.index("u")] = 10.0
    z[:, 3 + model.STATE_NAMES.index("psi")] = np.pi / 2
    z[:, 0] = 10.0 * t
    z[20:, 3 + model.STATE_NAMES.index("psi")] = 0.0      # turn north at t = 2 s
    sim = simulation.Simulation.from_states(designs["high"], ref, z, np.zeros((40, 4)))
    np.testing.assert_allclose(sim.body_position[:, 0], 10.0 * t)
    # trapezoidal rule: the turn is between samples 19 and 20
    expected_e = np.minimum(10.0 * t, 10.0 * 1.9 + 0.5)
    expected_n = np.maximum(0.0, 10.0 * (t - 1.9) - 0.5)
    np.testing.assert_allclose(sim.inertial_position[:, 1], expected_e, atol=1e-12)
    np.testing.assert_allclose(sim.inertial_position[:, 0], expected_n, atol=1e-12)
    np.testing.assert_allclose(sim.local_position[19], [0.0, 19.0, 0.0], atol=1e-12)
    mse = sim.mse("inertial")
    assert mse["E"] == pytest.approx(np.mean(expected_e ** 2))
    assert mse["Vx"] == pytest.approx(np.mean(np.r_[np.zeros(20), np.full(21, 100.0)]))


def test_from_states_keeps_a_diverged_run(designs, short_ref):
    ref = short_ref.resample(0.1)
    z = np.zeros((ref.t.size, 17))
    z[-1, 0] = np.inf
    sim = simulation.Simulation.from_states(designs["low"], ref, z, np.zeros((ref.t.size - 1, 4)))
    assert sim.diverged and not sim.stable and np.isnan(sim.spectral_radius)
    assert sim.divergence_time == ref.t[-1]
    calm = simulation.Simulation.from_states(designs["low"], ref, np.zeros_like(z),
                                             np.zeros((ref.t.size - 1, 4)))
    assert not calm.diverged and np.isnan(calm.divergence_time)
    with pytest.raises(ValueError, match="z must have shape"):
        simulation.Simulation.from_states(designs["low"], ref, z[:-1], np.zeros((1, 4)))


@pytest.mark.parametrize("kwargs, error, match", [
    ({"bounds": "clip"}, ValueError, "bounds"), ({"dt": 0}, ValueError, "dt"),
    ({"dt": 100.0}, ValueError, "dt"), ({"limits": [5, 5, 22]}, ValueError, "limits"),
    ({"limits": [5, 5, 22, -1]}, ValueError, "limits"),
    ({"design": "lqr"}, TypeError, "^design must be a TrackingDesign"),
    ({"reference": np.zeros((3, 3))}, TypeError, "^reference must be a Reference"),
])
def test_simulate_rejects(designs, short_ref, kwargs, error, match):
    args = {"design": designs["low"], "reference": short_ref, **kwargs}
    with pytest.raises(error, match=match):
        simulate(**args)


def test_closed_loop_rejects():
    with pytest.raises(ValueError, match="Phi must be square"):
        closed_loop(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)), np.eye(2), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="together"):
        closed_loop(np.eye(1), np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)), lower=[0])
    with pytest.raises(ValueError, match="offsets"):
        closed_loop(np.eye(1), np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="lower must be <= upper"):
        closed_loop(np.eye(1), np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)),
                    lower=[1], upper=[0])


def test_repr_is_what_flew_the_grid_and_the_verdicts(case1, case3, short_ref):
    # At dt = 0.1 s the sampled loop of Cases 3-4 is unstable (spectral radius > 1) and
    # diverges within the 3 s; the saturated Case 1 law does not diverge in that time.
    assert repr(simulate(case3, short_ref, dt=0.1)) == (
        "Simulation(R-50 cruise, eta=5, unbounded, 0 to 3 s at dt 0.1 s; diverged at 1.4 s, "
        "spectral radius 6.478)")
    text = repr(simulate(case1, short_ref, dt=0.1, bounds="saturate"))
    assert text == ("Simulation(R-50 cruise, eta=0.01, saturate, 0 to 3 s at dt 0.1 s; unstable, "
                    "spectral radius 4.928)")
    assert len(text) <= 120
