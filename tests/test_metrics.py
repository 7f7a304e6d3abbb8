"""Tests of r50lib.metrics on hand-built runs and stacks with known answers."""

import warnings
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from r50lib import metrics, model, trajectories
from r50lib.simulation import Simulation


@pytest.fixture(scope="module")
def design(case3):
    return case3


def _run(design, z, u, limits=None, reference=None):
    n = z.shape[0]
    if reference is None:
        reference = trajectories.Reference(t=0.5 * np.arange(n), position=np.zeros((n, 3)),
                                           velocity=np.zeros((n, 3)))
    return Simulation.from_states(design, reference, z, u, limits=limits)


def test_mse_by_hand(design):
    z = np.zeros((5, 17))
    z[:, 0] = 2.0                    # 2 ft north of the (zero) reference all along
    z[:, 2] = [0, 0, 0, 0, -4.0]     # climbs 4 ft at the last sample (z down)
    z[1:3, 3] = 3.0                  # u = 3 ft/s at two of five samples
    sim = _run(design, z, np.zeros((4, 4)))
    mse = metrics.tracking_mse(sim)
    assert list(mse.index) == ["Vx", "Vy", "Vz", "N", "E", "A"]
    np.testing.assert_allclose(mse.to_numpy(), [2 * 9 / 5, 0, 0, 4, 0, 16 / 5])
    np.testing.assert_allclose(sim.mse(frame="body").to_numpy(), mse.to_numpy())


def test_mse_against_a_moving_reference(design):
    t = np.arange(4.0)
    ref = trajectories.Reference(t=t, position=np.column_stack([10 * t, 0 * t, 0 * t]),
                                 velocity=np.tile([10.0, 0, 0], (4, 1)))
    z = np.zeros((4, 17))            # the helicopter stays at the origin
    sim = _run(design, z, np.zeros((3, 4)), reference=ref)
    np.testing.assert_allclose(sim.mse().to_numpy(), [100, 0, 0, (0 + 100 + 400 + 900) / 4, 0, 0])


def test_local_and_body_frames_differ_when_yawed(design):
    z = np.zeros((3, 17))
    z[:, 0] = 1.0                    # 1 ft along body x ...
    z[:, 3 + model.STATE_NAMES.index("psi")] = np.pi / 2   # ... with the nose east
    sim = _run(design, z, np.zeros((2, 4)))
    np.testing.assert_allclose(sim.mse("local")[["N", "E"]], [0, 1], atol=1e-15)  # eq. 58
    np.testing.assert_allclose(sim.mse("body")[["N", "E"]], [1, 0])
    np.testing.assert_allclose(sim.body_position, np.tile([1.0, 0, 0], (3, 1)))
    with pytest.raises(ValueError, match="frame"):
        sim.mse("wind")


def test_inputs_energy_peak_and_saturation_by_hand(design):
    z = np.zeros((5, 17))
    deg = np.deg2rad
    u = np.array([[deg(1), 0, 0, 0],
                  [deg(5), 0, 0, 0],          # on the +5 deg lateral limit
                  [0, deg(-6), 0, 0],         # beyond the -5 deg longitudinal limit
                  [0, 0, deg(21.9), deg(2)]])
    sim = _run(design, z, u)
    np.testing.assert_allclose(metrics.peak_input_deg(sim).to_numpy(), [5, 6, 21.9, 2])
    energy = metrics.control_energy(sim)
    np.testing.assert_allclose(energy["delta_lat"], (deg(1) ** 2 + deg(5) ** 2) * 0.5)
    assert energy.sum() == pytest.approx(np.sum(u ** 2) * 0.5)
    assert metrics.saturated_fraction(sim) == pytest.approx(0.5)
    # with wider limits only the 21.9 deg pedal (limit 20 deg) is at or beyond a bound
    wide = _run(design, z, u, limits=[10, 10, 20, 10])
    assert metrics.saturated_fraction(wide) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="rtol"):
        metrics.saturated_fraction(sim, rtol=-1)


def test_cost_by_hand(design):
    z = np.zeros((3, 17))
    z[:, 1] = -1.0                   # 1 ft west of the reference: e_y = eta * 1 = 5
    z[:, 3 + model.STATE_NAMES.index("w")] = 2.0
    u = np.full((2, 4), 0.1)
    sim = _run(design, z, u)
    # Q = I17, R = I4: after each step x'Qx = 5^2 + 2^2, u'Ru = 4 * 0.01; two steps of 0.5 s
    assert metrics.cost(sim) == pytest.approx(2 * (25 + 4 + 0.04) * 0.5)


def test_summary_keys(design):
    sim = _run(design, np.zeros((3, 17)), np.zeros((2, 4)))
    out = metrics.summary(sim)
    assert list(out) == ["mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a",
                         "max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg",
                         "max_abs_col_deg", "saturated_fraction", "cost", "stable"]
    assert out["stable"] is True      # not a linear feedback (NaN radius) and no divergence
    assert tuple(out) == metrics.SUMMARY_COLUMNS


def test_a_diverged_run_has_no_measures(design):
    # a saturated or unstable loop whose states pass 1e9: its MSE would be ~1e57 or inf;
    # the measures are NaN (empty CSV cells) and stable is False, as in a sweep table
    z = np.zeros((4, 17))
    z[2:, 3] = [1e10, 1e200]
    u = np.full((3, 4), 0.01)
    sim = _run(design, z, u)
    assert sim.diverged
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = metrics.summary(sim)
        mse = {f: metrics.tracking_mse(sim, f) for f in metrics.FRAMES}
    assert out.pop("stable") is False
    assert np.isnan(list(out.values())).all()
    for frame, values in mse.items():
        assert values.isna().all(), frame
    # the flown path itself is kept (it is what the figures draw)
    np.testing.assert_array_equal(metrics.flown_path(sim, "body")[1][:, 0], z[:, 3])


@pytest.mark.parametrize("function", [metrics.summary, metrics.tracking_mse, metrics.cost,
                                      metrics.peak_input_deg, metrics.saturated_fraction,
                                      metrics.control_energy, metrics.flown_path])
@pytest.mark.parametrize("wrong", [None, pd.DataFrame({"t": [0.0], "u": [1.0]}), "sim"])
def test_functions_of_one_run_refuse_what_is_not_a_run(function, wrong):
    with pytest.raises(TypeError, match=r"^sim must be a Run \(.* got "):
        function(wrong)


def test_a_run_is_an_instance_of_the_record_not_a_lookalike(design):
    sim = _run(design, np.zeros((3, 17)), np.zeros((2, 4)))
    assert isinstance(sim, metrics.Run) and metrics.as_run(sim) is sim
    lookalike = SimpleNamespace(**{name: getattr(sim, name) for name in (
        "t", "x", "u", "reference", "design", "lower", "upper", "position", "local_position",
        "local_velocity", "diverged", "dt")})
    with pytest.raises(TypeError, match=r"^run must be a Run \(r50lib.metrics.Run: .* got "
                                        r"SimpleNamespace$"):
        metrics.as_run(lookalike, "run")
    with pytest.raises(TypeError, match="abstract"):
        metrics.Run(t=sim.t, u=sim.u, reference=sim.reference, design=design, bounds=None,
                    lower=sim.lower, upper=sim.upper)


def test_the_record_derives_each_view_once(design):
    z = np.zeros((4, 17))
    z[:, 0] = [0.0, 1.0, 2.0, 3.0]          # x_pos
    z[:, 3] = 2.0                           # u = 2 ft/s
    z[:, 3 + model.STATE_NAMES.index("psi")] = np.pi / 2     # heading east
    sim = _run(design, z, np.zeros((3, 4)))
    np.testing.assert_allclose(sim.body_position[:, 0], z[:, 0], atol=1e-12)
    np.testing.assert_allclose(sim.local_velocity, np.tile([0.0, 2.0, 0.0], (4, 1)), atol=1e-12)
    np.testing.assert_allclose(sim.local_position[:, 1], z[:, 0], atol=1e-12)
    np.testing.assert_allclose(sim.inertial_position[:, 1], [0.0, 1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(sim.error, design.eta * (sim.reference.xyz - z[:, :3]), atol=1e-12)
    assert sim.dt == pytest.approx(0.5) and not sim.diverged and np.isnan(sim.divergence_time)


def test_descriptions_cover_every_measure():
    assert list(metrics.DESCRIPTIONS) == list(metrics.MEASURES)
    assert "(ft/s)^2" in metrics.DESCRIPTIONS["mse_vx"] and "ft^2" in metrics.DESCRIPTIONS["mse_a"]
    assert "limit 22 deg" in metrics.DESCRIPTIONS["max_abs_ped_deg"]


def test_the_result_columns_derive_from_one_list():
    assert metrics.MSE_COLUMNS == ("mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a")
    assert metrics.PEAK_COLUMNS == ("max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg",
                                    "max_abs_col_deg")
    assert metrics.MEASURES == (*metrics.MSE_COLUMNS, "energy", *metrics.PEAK_COLUMNS,
                                "saturated_fraction", "cost", "stable")
    assert set(metrics.SUMMARY_COLUMNS) == set(metrics.MEASURES) - {"energy"}


# ------------------------------------------------------------------- array kernels
# Each kernel on a stack of runs equals the kernel on each run, and a hand-computed value.


def test_mse_and_energy_of_a_stack():
    flown = np.zeros((2, 3, 2))
    flown[0, :, 0] = [1.0, 2.0, 3.0]
    flown[1, 2, 1] = 3.0
    ref = np.zeros((3, 2))
    np.testing.assert_allclose(metrics.mse(flown, ref), [[14 / 3, 0.0], [0.0, 3.0]])
    u = np.zeros((2, 2, 4))
    u[0, :, 1] = [1.0, -2.0]
    u[1, 1, 3] = 3.0
    np.testing.assert_allclose(metrics.energy(u, 0.5), [[0, 2.5, 0, 0], [0, 0, 0, 4.5]])
    np.testing.assert_allclose(metrics.peak_abs(u), [[0, 2, 0, 0], [0, 0, 0, 3]])
    for i in range(2):
        np.testing.assert_array_equal(metrics.mse(flown[i], ref), metrics.mse(flown, ref)[i])
        np.testing.assert_array_equal(metrics.energy(u[i], 0.5), metrics.energy(u, 0.5)[i])
    with pytest.raises(ValueError, match="^dt"):
        metrics.energy(u, 0.0)
    with pytest.raises(ValueError, match="^u must have at least 2 axes"):
        metrics.peak_abs([1.0, 2.0])


def test_saturation_mask_by_hand():
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 3.0])
    u = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, -2.5], [1 - 1e-10, 0.0]],
                  [[0.0, 2.9], [0.0, 3.0], [-0.99, 0.0], [0.0, 0.0]]])
    expected = [[False, True, True, True], [False, True, False, False]]  # 1e-10 < 2e-9 margin
    np.testing.assert_array_equal(metrics.saturation_mask(u, lower, upper), expected)
    np.testing.assert_array_equal(metrics.saturation_mask(u[1], lower, upper), expected[1])
    np.testing.assert_array_equal(metrics.saturation_mask(u, lower, upper, rtol=0.0)[0],
                                  [False, True, True, False])
    with pytest.raises(ValueError, match="rtol"):
        metrics.saturation_mask(u, lower, upper, rtol=-1.0)


def test_divergence_index_by_hand():
    x = np.zeros((4, 5, 2))
    x[0, 3, 1] = -2e9            # beyond the threshold at sample 3
    x[1, 2, 0] = np.inf          # non-finite at 2 ...
    x[1, 4, 0] = np.nan          # ... and later
    x[2, 4, 1] = 1e9             # on the threshold: not diverged
    x[3, 1, 0] = np.nan
    np.testing.assert_array_equal(metrics.divergence_index(x), [3, 2, -1, 1])
    assert int(metrics.divergence_index(x[0])) == 3
    np.testing.assert_array_equal(metrics.divergence_index(x, threshold=0.5), [3, 2, 4, 1])
    with pytest.raises(ValueError, match="threshold"):
        metrics.divergence_index(x, threshold=0.0)
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(metrics.divergence_time(t, x), [0.3, 0.2, np.nan, 0.1])
    assert np.isnan(metrics.divergence_time(t, x[2]))
    with pytest.raises(ValueError, match="^t must have one time per sample"):
        metrics.divergence_time(t[:4], x)


def test_spectral_radius_and_loop_stability():
    theta = 0.3
    rot = 0.9 * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    stack = np.stack([rot, np.diag([0.5, -1.5]), np.eye(2)])
    np.testing.assert_allclose(metrics.spectral_radius(stack), [0.9, 1.5, 1.0])
    assert float(metrics.spectral_radius(rot)) == pytest.approx(0.9)
    with pytest.raises(ValueError, match="square"):
        metrics.spectral_radius(np.zeros((2, 3)))
    stable = metrics.loop_stable([False, False, False, True, False],
                                 [0.9, 1.0, 0.9, 0.9, np.nan], [-1.0, -1.0, 0.0, -1.0, np.nan])
    # radius 1 and a pole on the axis are unstable; NaN radius (no fixed feedback): only
    # divergence counts
    np.testing.assert_array_equal(stable, [True, False, False, False, True])


def test_peak_over_limit_and_quadratic_cost_by_hand():
    np.testing.assert_allclose(metrics.peak_over_limit([[1.0, 6.0], [2.0, 0.0]], [2.0, 3.0]),
                               [2.0, 1.0])
    with pytest.raises(ValueError, match="^limit"):
        metrics.peak_over_limit([[1.0, 6.0]], [2.0, 0.0])
    x = np.array([[[1.0, 0.0], [0.0, 2.0]], [[np.inf, 0.0], [0.0, 0.0]]])
    u = np.array([[[1.0], [1.0]], [[0.0], [0.0]]])
    Q, R = np.diag([1.0, 3.0]), [[2.0]]
    # (1 + 12) + (2 + 2) = 17, times dt = 0.1; the second run is non-finite: inf
    np.testing.assert_allclose(metrics.quadratic_cost(x, u, Q, R, 0.1), [1.7, np.inf])
    assert float(metrics.quadratic_cost(x[0], u[0], Q, R, 0.1)) == pytest.approx(1.7)

