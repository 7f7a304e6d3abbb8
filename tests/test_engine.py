"""Tests of r50lib._engine, the batched loops of the sweep: against the single loop and design()."""

import numpy as np
import pytest

from r50lib import _engine, metrics, simulation, sweep, tracking, trajectories
from r50lib.limits import to_bounds

DT = 0.01


def _problem(plant, reference, saturate=False, compiled=None):
    A_p, B_p = tracking.position_augmented(plant)
    Phi, Gamma, _ = simulation.loop_matrices(tracking.design(plant, 1.0, 1.0, 1.0), DT)
    ref = reference.resample(DT)
    lower, upper = to_bounds()
    return _engine.Problem(A=np.asarray(plant.A), B=np.asarray(plant.B), Phi=Phi, Gamma=Gamma,
                           t0=float(ref.t[0]), dt=DT, xyz=ref.xyz, position=ref.position,
                           velocity=ref.velocity, lower=lower, upper=upper, saturate=saturate,
                           compiled=compiled)


def test_columns_come_from_the_one_list_of_measures():
    assert sweep.COLUMNS == _engine.COLUMNS
    assert _engine.COLUMNS == ("eta", "q", "r", *metrics.MSE_COLUMNS, "energy",
                               *metrics.PEAK_COLUMNS, "saturated_fraction", "stable", "error")


@pytest.mark.parametrize("compiled", [False, None])
@pytest.mark.parametrize("saturate", [False, True])
def test_batch_equals_the_single_closed_loop_across_blocks(plant, saturate, compiled):
    # 4 s at dt = 0.01: 400 steps, more than three blocks of BLOCK = 128
    reference = trajectories.from_waypoints([(30.0, 10.0, 3.0)], speed=10.0, dt=0.1, hold=0.8)
    problem = _problem(plant, reference, saturate, compiled)
    designs = [tracking.design(plant, eta, 1.0, r) for eta, r in ((0.5, 0.1), (5.0, 1.0))]
    K = np.stack([d.K for d in designs])
    eta = np.array([d.eta for d in designs])
    Kz = K.copy()
    Kz[:, :, :3] *= -eta[:, None, None]
    acc = _engine.simulate_batch(problem, Kz, eta[:, None, None] * K[:, :, :3])
    for j, d in enumerate(designs):
        sim = simulation.simulate(d, reference, DT, bounds="saturate" if saturate else None)
        n = sim.t.size
        assert acc["sq"][:, j] / n == pytest.approx(sim.mse().to_numpy(), rel=1e-9, abs=1e-12)
        assert acc["energy"][j] == pytest.approx(metrics.control_energy(sim).sum(), rel=1e-9)
        np.testing.assert_allclose(np.rad2deg(acc["peak"][:, j]), metrics.peak_input_deg(sim),
                                   rtol=1e-9)
        assert acc["n_saturated"][j] / (n - 1) == pytest.approx(metrics.saturated_fraction(sim))
        assert np.isnan(acc["diverged_at"][j])


@pytest.mark.parametrize("compiled", [False, None])
def test_a_diverging_loop_is_stopped_where_the_single_run_diverges(plant, short_ref, compiled):
    # q / r = 100 at dt = 0.01 s: the sampled loop is unstable and overflows
    problem = _problem(plant, short_ref, compiled=compiled)
    d = tracking.design(plant, 1.0, 1.0, 0.01)
    Kz = d.K[None].copy()
    Kz[:, :, :3] *= -d.eta
    acc = _engine.simulate_batch(problem, Kz, d.eta * d.K[None, :, :3])
    with np.errstate(over="ignore", invalid="ignore"):
        sim = simulation.simulate(d, short_ref, DT)
    assert sim.diverged
    assert acc["diverged_at"][0] == pytest.approx(sim.divergence_time, abs=1e-9)


def test_batched_gains_equal_tracking_design_across_a_wide_grid(plant):
    # the AREs of the grid are solved in one stack (riccati.care_eig); every one of
    # them must be accepted and equal design()'s gain and poles
    triples = sweep.grid(np.logspace(-2, 1, 4), np.logspace(-3, 3, 5), [1.0])
    gains = _engine.grid_gains(plant, triples)
    assert all(g is not None for g in gains)
    for (eta, q, r), gain in zip(triples, gains, strict=True):
        design = tracking.design(plant, eta, q, r)
        assert np.linalg.norm(gain.K - design.K) <= 1e-9 * np.linalg.norm(design.K)
        assert gain.max_real_pole == pytest.approx(design.closed_loop_poles.real.max(),
                                                   rel=1e-8)
        assert (gain.eta, gain.q, gain.r) == (eta, q, r)


def test_distinct_loops_share_eta_and_q_over_r(case3):
    gain = _engine.Gain.of(case3)
    items = [(1.0, 0.1, 0.1), (1.0, 1.0, 1.0), (2.0, 1.0, 1.0), (1.0, 1.0, 1e-12),
             (1.0, 1e-12, 1e-12), gain, gain]
    loops, inverse = _engine.distinct(items)
    # same eta and q / r: one loop; refused weights (r <= 4e-12) and explicit designs
    # are each their own
    assert inverse.tolist() == [0, 0, 1, 2, 3, 4, 5]
    assert loops == [(1.0, 0.1, 0.1), (2.0, 1.0, 1.0), (1.0, 1.0, 1e-12), (1.0, 1e-12, 1e-12),
                     gain, gain]
    assert _engine.designable(items[:5]).tolist() == [True, True, True, False, False]
    assert (gain.eta, gain.q, gain.r) == (5.0, 1.0, 1.0)


def test_designable_is_the_check_of_design_on_every_triple():
    # values refused on each axis alone (eta and the scales out of WEIGHT_RANGE, R not
    # definite at 1e-12) and accepted ones, in every combination
    low, high = tracking.WEIGHT_RANGE
    axis = [low / 10, low, 1e-12, 0.5, high, high * 10]
    triples = sweep.grid(axis, axis, axis)

    def accepted(triple):
        try:
            tracking.check_weights(*triple)
        except ValueError:
            return False
        return True

    expected = [accepted(t) for t in triples]
    assert _engine.designable(triples).tolist() == expected
    assert 0 < sum(expected) < len(triples)


def test_peaks_and_saturated_steps_of_a_block_are_those_of_every_step():
    # a block of 50 steps of 6 designs: design 1 touches the upper bound of one input
    # at one step, design 4 sits below the lower bound of another for 3 steps, design 5
    # is just inside the bound's margin (counted as on it); the others stay inside
    lower, upper = to_bounds()
    rng = np.random.default_rng(3)
    u = rng.uniform(0.5, 0.9, (50, 4, 6)) * rng.choice([-1.0, 1.0], (50, 4, 6)) * upper[:, None]
    u[17, 2, 1] = upper[2]
    u[30:33, 0, 4] = 1.2 * lower[0]
    u[44, 3, 5] = upper[3] - 0.5 * metrics.SATURATION_RTOL * (upper[3] - lower[3])
    problem = type("P", (), {"dt": 0.01, "lower": lower, "upper": upper})()
    acc = {"energy": np.zeros(6), "peak": np.zeros((4, 6)), "n_saturated": np.zeros(6)}
    for block in (u, np.clip(u, 0.5 * lower[:, None], 0.5 * upper[:, None])):
        _engine._accumulate_inputs(block, problem, acc)
    steps = np.moveaxis(u, -1, 0)
    assert acc["n_saturated"].tolist() == metrics.saturation_mask(steps, lower, upper).sum(
        axis=-1).tolist() == [0, 1, 0, 0, 3, 1]
    np.testing.assert_array_equal(acc["peak"], metrics.peak_abs(steps).T)
