"""Tests of r50lib.trajectories: polylines, circles, chains, CSV files, paper data."""

import numpy as np
import pandas as pd
import pytest

from r50lib import trajectories as tr

RECTANGLE = [(400, 0, 20), (400, 200, 20), (0, 200, 20), (0, 0, 20)]  # data/trajectories/README


def test_single_leg_then_hold():
    ref = tr.from_waypoints([(100, 0, 0)], speed=10, dt=0.5, hold=2)
    np.testing.assert_allclose(ref.t, 0.5 * np.arange(25))          # 10 s flying + 2 s hold
    np.testing.assert_allclose(ref.position[ref.t == 5.0], [[50, 0, 0]])
    moving = ref.t < 10
    np.testing.assert_array_equal(ref.velocity[moving], np.tile([10.0, 0, 0], (moving.sum(), 1)))
    np.testing.assert_array_equal(ref.velocity[~moving], 0.0)       # the hold starts at t = 10
    np.testing.assert_allclose(ref.position[-1], [100, 0, 0])


def test_climbing_leg_is_flown_at_ground_speed():
    ref = tr.from_waypoints([(400, 0, 20)], speed=10, dt=1, hold=0)
    assert ref.t[-1] == pytest.approx(40.0)                        # 400 ft at 10 ft/s
    np.testing.assert_allclose(ref.velocity[0], [10, 0, 0.5])     # climb 20 ft in 40 s
    np.testing.assert_allclose(ref.position[20], [200, 0, 10])


def test_vertical_leg_uses_speed_as_climb_rate():
    ref = tr.from_waypoints([(0, 0, 30)], speed=5, dt=1, hold=0)
    assert ref.t[-1] == pytest.approx(6.0)
    np.testing.assert_allclose(ref.velocity[0], [0, 0, 5])


def test_leg_end_is_a_sample_off_the_grid():
    ref = tr.from_waypoints([(10, 0, 0)], speed=3, dt=1, hold=0, start=(0, 0, 0))
    np.testing.assert_allclose(ref.t, [0, 1, 2, 3, 10 / 3])
    np.testing.assert_allclose(ref.position[-1], [10, 0, 0])


def test_start_point_and_corner_velocity():
    ref = tr.from_waypoints([(0, 10, 0), (10, 10, 0)], speed=1, dt=1, hold=0, start=(0, 0, 5))
    np.testing.assert_allclose(ref.position[0], [0, 0, 5])
    np.testing.assert_allclose(ref.position[5], [0, 5, 2.5])       # descending 5 ft in 10 s
    np.testing.assert_allclose(ref.velocity[0], [0, 1, -0.5])
    np.testing.assert_allclose(ref.velocity[10], [1, 0, 0])        # the leg that starts there


@pytest.mark.parametrize("kwargs, match", [
    ({"speed": 0}, "speed"), ({"speed": -1}, "speed"), ({"dt": 0}, "dt"),
    ({"hold": -1}, "hold"), ({"waypoints": [(0, 0, 0)]}, "zero length"),
    ({"waypoints": [(1, 2)]}, "waypoints"), ({"waypoints": [(1, 2, np.nan)]}, "waypoints"),
    ({"start": (0, 0)}, "start"),
])
def test_from_waypoints_rejects(kwargs, match):
    args = {"waypoints": [(10, 0, 0)], "speed": 1.0, "dt": 0.1, **kwargs}
    with pytest.raises(ValueError, match=match):
        tr.from_waypoints(**args)


@pytest.mark.parametrize("clockwise, center", [(True, (0, 50)), (False, (0, -50))])
def test_circle_geometry(clockwise, center):
    ref = tr.circle(50, 5, 0.1, hold=0, start=(0, 0, 7), heading=0.0, clockwise=clockwise)
    assert ref.t[-1] == pytest.approx(2 * np.pi * 50 / 5)
    np.testing.assert_allclose(np.hypot(*(ref.position[:, :2] - center).T), 50, atol=1e-9)
    np.testing.assert_allclose(np.hypot(ref.velocity[:, 0], ref.velocity[:, 1]), 5)
    np.testing.assert_allclose(ref.position[:, 2], 7)
    np.testing.assert_allclose(ref.velocity[0], [5, 0, 0], atol=1e-12)   # heading north
    radial = ref.position[:, :2] - center
    np.testing.assert_allclose(np.sum(radial * ref.velocity[:, :2], axis=1), 0, atol=1e-9)
    np.testing.assert_allclose(ref.position[-1], ref.position[0], atol=1e-9)
    # heading north, a quarter turn later the point is due north of the centre
    quarter = tr.circle(50, 5, 0.1, hold=0, start=(0, 0, 7), clockwise=clockwise, turns=0.25)
    np.testing.assert_allclose(quarter.position[-1], [50, center[1], 7], atol=1e-9)


def test_circle_hold_and_errors():
    ref = tr.circle(10, 1, 0.5, hold=2, turns=0.5)
    flying = 10 * np.pi
    np.testing.assert_array_equal(ref.velocity[ref.t >= flying], 0.0)
    np.testing.assert_allclose(ref.position[-1], [0, 20, 0], atol=1e-9)   # half a right turn
    for kwargs, match in (({"radius": 0}, "radius"), ({"turns": 0}, "turns"),
                          ({"heading": np.inf}, "heading")):
        with pytest.raises(ValueError, match=match):
            tr.circle(**{"radius": 10, "speed": 1, "dt": 0.5, **kwargs})


def test_chain_shifts_time_and_keeps_the_later_velocity():
    a = tr.from_waypoints([(10, 0, 0)], 1, 1, hold=0)
    b = tr.from_waypoints([(10, 5, 0)], 1, 1, hold=0, start=(10, 0, 0))
    c = tr.chain(a, b)
    np.testing.assert_allclose(c.t, np.arange(16))
    np.testing.assert_allclose(c.velocity[10], [0, 1, 0])
    np.testing.assert_allclose(c.position[-1], [10, 5, 0])
    np.testing.assert_array_equal(tr.chain(a).position, a.position)


def test_chain_rejects_a_gap_and_non_references():
    a = tr.from_waypoints([(10, 0, 0)], 1, 1, hold=0)
    with pytest.raises(ValueError, match=r"pieces\[1\] starts 10 ft away"):
        tr.chain(a, a)
    with pytest.raises(ValueError, match="at least one"):
        tr.chain()
    with pytest.raises(ValueError, match=r"pieces\[1\] must be a Reference"):
        tr.chain(a, "b")


# --- the Reference dataclass: resampling and validation


def make_reference(n=5):
    t = np.linspace(0.0, 4.0, n)
    pos = np.column_stack([t, 2 * t, -t])
    vel = np.tile([1.0, 2.0, -1.0], (n, 1))
    return tr.Reference(t, pos, vel)


def test_reference_resample_linear():
    ref = make_reference()
    fine = ref.resample(0.25)
    assert fine.t.size == 17 and fine.t[-1] == pytest.approx(4.0)
    np.testing.assert_allclose(fine.position[:, 1], 2 * fine.t)
    assert ref.resample(1.0) is ref
    np.testing.assert_allclose(ref.xyz[:, 2], -ref.position[:, 2])
    frame = ref.to_frame()
    assert list(frame.columns) == ["t", "N", "E", "A", "V_N", "V_E", "V_A", "A_N", "A_E", "A_A"]


def test_reference_resample_drops_partial_step():
    fine = make_reference().resample(1.5)
    np.testing.assert_allclose(fine.t, [0.0, 1.5, 3.0])


@pytest.mark.parametrize("kwargs,match", [
    ({"t": [0.0]}, "at least two"),
    ({"t": [0.0, 0.0, 1.0]}, "strictly increasing"),
    ({"position": np.full((3, 3), np.nan)}, "finite"),
    ({"velocity": np.zeros((3, 2))}, "velocity must have shape"),
])
def test_reference_validation(kwargs, match):
    args = {"t": [0.0, 1.0, 2.0], "position": np.zeros((3, 3)), "velocity": np.zeros((3, 3))}
    args.update(kwargs)
    if "t" in kwargs and len(kwargs["t"]) != 3:
        args["position"] = np.zeros((len(kwargs["t"]), 3))
        args["velocity"] = np.zeros((len(kwargs["t"]), 3))
    with pytest.raises(ValueError, match=match):
        tr.Reference(**args)


def test_reference_resample_bad_dt():
    ref = make_reference()
    with pytest.raises(ValueError, match="dt"):
        ref.resample(10.0)
    with pytest.raises(ValueError, match="dt"):
        ref.resample(-1.0)


def test_csv_round_trip(tmp_path):
    ref = tr.chain(tr.from_waypoints([(30, 0, 5)], 3, 0.25, hold=0),
                   tr.circle(20, 3, 0.25, start=(30, 0, 5), heading=0.0))
    path = tr.to_csv(ref, tmp_path / "r.csv")
    back = tr.from_csv(path)
    for name in ("t", "position", "velocity"):
        np.testing.assert_allclose(getattr(back, name), getattr(ref, name), rtol=1e-11, atol=1e-9)
    assert list(pd.read_csv(path).columns) == ["t", "N", "E", "A", "V_N", "V_E", "V_A"]


def test_csv_without_velocity_differentiates_position(tmp_path):
    t = np.linspace(0, 4, 9)
    pd.DataFrame({"t": t, "N": 2 * t, "E": -t, "A": 0.5 * t + 3}).to_csv(tmp_path / "p.csv",
                                                                          index=False)
    ref = tr.from_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(ref.velocity, np.tile([2, -1, 0.5], (9, 1)))


@pytest.mark.parametrize("text, match", [
    ("t,N,E\n0,0,0\n1,1,1\n", r"missing column\(s\) \['A'\]"),
    ("t,N,E,A,V_N\n0,0,0,0,0\n1,1,1,1,1\n", "all of"),
    ("t,N,E,A\n0,0,0,0\n", "at least two rows"),
    ("t,N,E,A\n0,0,0,0\n1,,1,1\n", "column 'N', data row 2"),
    ("t,N,E,A\n0,0,0,0\n1,x,1,1\n", "not a finite number"),
    ("t,N,E,A\n0,0,0,0\n1,1,1,1\n1,2,2,2\n", "strictly increasing; data row 3"),
    ("", "the file is empty"),
    ('t,N,E,A\n0,0,0,0\n"1,1\n', r"not a readable CSV table \(.*\); it must be a trajectory"),
    ("t,N,E,A\n0,0,0,0\n1,1,1,1,7,8,9\n", r"bad.csv' is not a readable CSV table"),
])
def test_from_csv_errors(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        tr.from_csv(path)


def test_from_csv_refuses_a_binary_file(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match="bad.csv' is not a readable CSV table"):
        tr.from_csv(path)


@pytest.mark.parametrize("build", [
    lambda dt: tr.from_waypoints([(100.0, 0.0, 0.0)], 10.0, dt, hold=5.0),
    lambda dt: tr.from_waypoints([(100.0, 0.0, 0.0)], 10.0, dt, hold=5.0, max_accel=1.0),
    lambda dt: tr.circle(100.0, 10.0, dt, hold=5.0),
])
def test_a_dt_too_small_for_any_reference_is_refused_before_allocating(build):
    # 1e-12 s over 15 s would be 1.5e13 samples (a MemoryError); the range is named.
    with pytest.raises(ValueError, match=r"dt must be at least [0-9.e-]+ s \(at most "
                                         r"10000000 samples over the [0-9.]+ s of the "
                                         r"reference\), got 1e-12"):
        build(1e-12)
    assert build(1e-4).t.size > 1e5            # a fine grid is still built
    with pytest.raises(ValueError, match="dt must be at least"):
        build(0.1).resample(1e-12)


def test_from_csv_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        tr.from_csv(tmp_path / "nope.csv")


def test_paper_files_are_the_documented_construction():
    rect = tr.from_waypoints(RECTANGLE, 10.0, 0.1, hold=5.0)
    rect_circle = tr.chain(tr.from_waypoints(RECTANGLE, 10.0, 0.1, hold=0.0),
                           tr.circle(100.0, 10.0, 0.1, hold=5.0, start=(0, 0, 20),
                                     heading=1.5 * np.pi))
    for name, built in (("rectangle", rect), ("rectangle_circle", rect_circle)):
        stored = tr.paper_trajectory(name)
        for attr in ("t", "position", "velocity"):
            np.testing.assert_allclose(getattr(stored, attr), getattr(built, attr),
                                       rtol=1e-10, atol=1e-9)


def test_paper_rectangle_shape():
    ref = tr.paper_trajectory("rectangle")
    np.testing.assert_allclose(ref.position[0], 0)
    assert ref.duration == pytest.approx(125.0)
    np.testing.assert_allclose(ref.position.max(axis=0), [400, 200, 20])
    moving = ref.t < 120
    np.testing.assert_allclose(np.hypot(*ref.velocity[moving, :2].T), 10.0)
    np.testing.assert_allclose(ref.position[ref.t >= 120], np.tile([0, 0, 20], (51, 1)), atol=1e-9)
    with pytest.raises(ValueError, match="name"):
        tr.paper_trajectory("figure eight")


# ---------------------------------------------------------------------------------------------
# Feasible references: trapezoidal speed profiles, accelerations.
# ---------------------------------------------------------------------------------------------

def test_trapezoidal_leg_peak_acceleration_rest_and_distance():
    # 100 ft at 10 ft/s, 2 ft/s^2: 5 s up to speed (25 ft), 5 s cruise (50 ft), 5 s braking.
    ref = tr.from_waypoints([(100, 0, 0)], speed=10, dt=0.01, hold=1.0, max_accel=2.0)
    assert ref.duration == pytest.approx(16.0)
    np.testing.assert_allclose(np.abs(ref.acceleration).max(), 2.0)
    np.testing.assert_allclose(ref.velocity[:, 0].max(), 10.0)
    k5, k10, k15 = (int(round(s / 0.01)) for s in (5, 10, 15))
    np.testing.assert_allclose(ref.position[[k5, k10, k15], 0], [25, 75, 100], atol=1e-9)
    np.testing.assert_array_equal(ref.velocity[0], 0.0)
    np.testing.assert_array_equal(ref.velocity[ref.t >= 15], 0.0)          # at rest, then holding
    np.testing.assert_array_equal(ref.acceleration[ref.t > 15], 0.0)
    np.testing.assert_allclose(ref.acceleration[ref.t < 5, 0], 2.0)
    np.testing.assert_allclose(ref.acceleration[(ref.t > 5) & (ref.t < 10), 0], 0.0)
    np.testing.assert_allclose(ref.acceleration[(ref.t > 10) & (ref.t < 15), 0], -2.0)


def test_short_leg_has_a_triangular_profile():
    # 4 ft at 1 ft/s^2 never reaches 10 ft/s: peak sqrt(4) = 2 ft/s at 2 s, at rest at 4 s.
    ref = tr.from_waypoints([(0, 4, 0)], speed=10, dt=0.5, hold=0, max_accel=1.0)
    np.testing.assert_allclose(ref.t[-1], 4.0)
    np.testing.assert_allclose(ref.velocity[ref.t == 2.0], [[0, 2, 0]])
    np.testing.assert_allclose(ref.position[-1], [0, 4, 0], atol=1e-12)


def test_feasible_rectangle_rests_at_every_corner_and_keeps_its_length():
    ref = tr.from_waypoints(RECTANGLE, 10.0, 0.01, hold=5.0, max_accel=1.0)
    corners = np.cumsum([0, 50, 30, 50, 30])                  # each leg: L / 10 + 10 s
    assert ref.duration == pytest.approx(165.0)
    for t_corner, point in zip(corners, [(0, 0, 0), *RECTANGLE], strict=True):
        k = int(np.argmin(np.abs(ref.t - t_corner)))
        np.testing.assert_allclose(ref.position[k], point, atol=1e-9)
        np.testing.assert_allclose(ref.velocity[k], 0.0, atol=1e-12)
    steps = np.linalg.norm(np.diff(ref.position[:, :2], axis=0), axis=1)
    assert steps.sum() == pytest.approx(1200.0, rel=1e-9)      # ground track 400+200+400+200 ft
    horizontal = np.linalg.norm(ref.acceleration[:, :2], axis=1)
    np.testing.assert_allclose(horizontal.max(), 1.0)
    np.testing.assert_allclose(ref.acceleration[ref.t < 10, 2], 20 / 400)   # climbing first leg
    # the documented home of the feasible paper trajectories builds the same thing
    built = tr.feasible_trajectory("rectangle")
    for attr in ("t", "position", "velocity", "acceleration"):
        np.testing.assert_array_equal(getattr(built, attr), getattr(ref, attr))
    np.testing.assert_array_equal(tr.RECTANGLE_WAYPOINTS, RECTANGLE)


def test_feasible_circle_starts_and_ends_at_rest_within_its_accelerations():
    ref = tr.circle(100.0, 10.0, 0.01, hold=2.0, start=(0, 0, 20), heading=1.5 * np.pi,
                    max_accel=1.0)
    arc = 2 * np.pi * 100
    assert ref.duration == pytest.approx(arc / 10 + 10 + 2)
    center = np.array([100.0, 0.0])                            # heading west, turning right
    np.testing.assert_allclose(np.hypot(*(ref.position[:, :2] - center).T), 100.0, atol=1e-9)
    np.testing.assert_allclose(ref.position[[0, -1]], [[0, 0, 20], [0, 0, 20]], atol=1e-9)
    speed = np.linalg.norm(ref.velocity, axis=1)
    assert speed[0] == 0.0 and speed[-1] == 0.0 and speed.max() == pytest.approx(10.0)
    radial = (ref.position[:, :2] - center) / 100.0
    centripetal = -np.sum(ref.acceleration[:, :2] * radial, axis=1)
    np.testing.assert_allclose(centripetal, speed ** 2 / 100.0, atol=1e-12)
    tangential = np.sum(ref.acceleration[:, :2] * ref.velocity[:, :2], axis=1) / np.maximum(speed, 1e-12)
    assert centripetal.max() <= 1.0 + 1e-12 and np.abs(tangential).max() <= 1.0 + 1e-12
    full = tr.feasible_trajectory("rectangle_circle")
    assert full.duration == pytest.approx(160.0 + arc / 10 + 10 + 5)


def test_circle_at_constant_speed_carries_its_centripetal_acceleration():
    ref = tr.circle(50, 5, 0.1, hold=1.0, start=(0, 0, 7), heading=0.0)
    flying = ref.t < 2 * np.pi * 10
    np.testing.assert_allclose(np.linalg.norm(ref.acceleration[flying], axis=1), 0.5)
    np.testing.assert_array_equal(ref.acceleration[~flying], 0.0)


def test_acceleration_defaults_to_the_derivative_of_the_velocity():
    t = np.linspace(0, 2, 5)
    velocity = np.column_stack([t ** 2, 0 * t, -t])
    ref = tr.Reference(t=t, position=np.zeros((5, 3)), velocity=velocity)
    np.testing.assert_allclose(ref.acceleration, np.gradient(velocity, t, axis=0))
    half = ref.resample(0.25)
    np.testing.assert_allclose(half.acceleration[1], 0.5 * (ref.acceleration[0] + ref.acceleration[1]))
    with pytest.raises(ValueError, match="acceleration must have shape"):
        tr.Reference(t=t, position=np.zeros((5, 3)), velocity=velocity, acceleration=np.zeros((4, 3)))


def test_csv_round_trip_with_acceleration(tmp_path):
    ref = tr.from_waypoints([(30, 0, 5)], 3, 0.25, hold=1, max_accel=0.5)
    path = tr.to_csv(ref, tmp_path / "r.csv", acceleration=True)
    back = tr.from_csv(path)
    np.testing.assert_allclose(back.acceleration, ref.acceleration, atol=1e-11)
    assert list(pd.read_csv(path).columns)[-3:] == ["A_N", "A_E", "A_A"]
    pd.read_csv(path).drop(columns=["A_E"]).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError, match="all of"):
        tr.from_csv(tmp_path / "bad.csv")


@pytest.mark.parametrize("max_accel", [0.0, -1.0, np.nan, np.inf, "fast"])
def test_max_accel_must_be_positive_and_finite(max_accel):
    with pytest.raises(ValueError, match="max_accel"):
        tr.from_waypoints([(10, 0, 0)], 1.0, 0.1, max_accel=max_accel)
    with pytest.raises(ValueError, match="max_accel"):
        tr.circle(10, 1.0, 0.1, max_accel=max_accel)


def test_circle_too_fast_for_max_accel():
    with pytest.raises(ValueError, match=r"max_accel: a circle of radius 100 ft flown at 10 ft/s "
                                         r"needs 1 ft/s\^2.*fly at most 7.071"):
        tr.circle(100.0, 10.0, 0.1, max_accel=0.5)
    with pytest.raises(ValueError, match="max_accel"):
        tr.feasible_trajectory("rectangle_circle", max_accel=0.9)
    with pytest.raises(ValueError, match="name"):
        tr.feasible_trajectory("eight")


# ------------------------------------------------------------------------------ windows

def _ramp():
    """0..4 s at 1 ft/s north, climbing at 0.5 ft/s, with an acceleration given."""
    t = np.arange(5.0)
    return tr.Reference(t=t, position=np.column_stack([t, 0 * t, 0.5 * t]),
                        velocity=np.tile([1.0, 0.0, 0.5], (5, 1)),
                        acceleration=np.column_stack([t, -t, 2 * t]))


def test_window_keeps_the_samples_and_their_times():
    ref = _ramp()
    part = ref.window(1.0, 3.0)
    np.testing.assert_array_equal(part.t, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(part.position, ref.position[1:4])
    np.testing.assert_array_equal(part.velocity, ref.velocity[1:4])
    np.testing.assert_array_equal(part.acceleration, ref.acceleration[1:4])   # not recomputed
    assert part.duration == pytest.approx(2.0, abs=1e-15)


def test_window_bounds_between_samples_and_defaults():
    ref = _ramp()
    np.testing.assert_array_equal(ref.window(0.5, 2.5).t, [1.0, 2.0])
    np.testing.assert_array_equal(ref.window(t1=1.0).t, [0.0, 1.0])
    np.testing.assert_array_equal(ref.window(3.0).t, [3.0, 4.0])
    np.testing.assert_array_equal(ref.window().t, ref.t)
    # a bound within rounding of a sample keeps it
    np.testing.assert_array_equal(ref.window(1.0 + 1e-12, 3.0 - 1e-12).t, [1.0, 2.0, 3.0])
    # a window of a window is a window
    np.testing.assert_array_equal(ref.window(1.0, 4.0).window(2.0, 3.0).t,
                                  ref.window(2.0, 3.0).t)


def test_window_of_a_resampled_paper_trajectory():
    ref = tr.paper_trajectory("rectangle").resample(0.01)
    part = ref.window(115.0)
    assert part.t[0] == pytest.approx(115.0, abs=1e-9) and part.t[-1] == ref.t[-1]
    assert part.t.size == round((ref.t[-1] - 115.0) / 0.01) + 1
    np.testing.assert_array_equal(part.position, ref.position[ref.t >= 115.0 - 1e-7])


@pytest.mark.parametrize("t0, t1, match", [
    (-1.0, 2.0, r"^t0 must be within the reference, in \[0, 4\] s, got -1$"),
    (1.0, 4.5, r"^t1 must be within the reference, in \[0, 4\] s, got 4.5$"),
    (3.0, 1.0, r"^t0 must be before t1 \(t0 < t1\), got t0 = 3 s and t1 = 1 s$"),
    (2.0, 2.0, r"^t0 must be before t1"),
    (1.2, 1.8, r"^t0 and t1 must hold at least two samples of the reference between them, "
               r"\[1.2, 1.8\] s holds 0$"),
    (1.0, 1.5, r"holds 1$"),
    (np.nan, 2.0, r"^t0"),
    (0.0, np.inf, r"^t1"),
])
def test_window_bad_bounds(t0, t1, match):
    with pytest.raises(ValueError, match=match):
        _ramp().window(t0, t1)


def test_repr_is_one_line_with_span_sampling_length_and_speed(short_ref):
    uneven = tr.Reference(t=[0.0, 1.0, 1.5], position=[[0, 0, 0], [3, 4, 0], [3, 4, 12]],
                          velocity=[[3, 4, 0], [0, 0, 24], [0, 0, 0]])
    assert repr(short_ref) == (
        "Reference(0 to 3 s, 31 samples at dt 0.1 s, 20.1 ft long, max speed 10.05 ft/s)")
    assert repr(uneven) == "Reference(0 to 1.5 s, 3 samples at dt 0.5 to 1 s, 17 ft long, max speed 24 ft/s)"
    assert repr(tr.paper_trajectory("rectangle")) == (
        "Reference(0 to 125 s, 1251 samples at dt 0.1 s, 1,200 ft long, max speed 10.01 ft/s)")
