"""The sensor suite: the file, the measurement matrix, observability and the seeded measurement."""

import math

import numpy as np
import pandas as pd
import pytest

from r50lib import frames, sensors
from r50lib.nonlinear import NL_STATE_NAMES, NSTATES

FOOT = 0.3048


@pytest.fixture(scope="module")
def rtk():
    return sensors.load("rtk")


def _write(tmp_path, edit):
    table = pd.read_csv(sensors.SENSOR_FILE, dtype=str, keep_default_na=False)
    table = edit(table)
    path = tmp_path / "sensors.csv"
    table.to_csv(path, index=False)
    return path


def test_every_grade_has_every_channel_with_its_basis():
    table = pd.read_csv(sensors.SENSOR_FILE)
    assert set(table["grade"]) == set(sensors.GRADES)
    for grade in sensors.GRADES:
        rows = table[table["grade"] == grade]
        assert tuple(rows["channel"]) == sensors.CHANNELS
        assert (rows["basis"].str.len() > 0).all() and (rows["note"].str.len() > 0).all()
        suite = sensors.load(grade)
        assert suite.names == sensors.CHANNELS


def test_units_are_converted_to_code_units(rtk):
    gps = sensors.load("gps")
    noise = dict(zip(rtk.names, rtk.noise, strict=True))
    assert noise["N"] == pytest.approx(0.02 / FOOT, rel=1e-12)          # 2 cm
    assert noise["V_N"] == pytest.approx(0.05 / FOOT, rel=1e-12)        # 0.05 m/s
    assert noise["p"] == pytest.approx(math.radians(0.1), rel=1e-12)    # 0.1 deg/s
    assert noise["psi"] == pytest.approx(math.radians(1.5), rel=1e-12)
    bias = dict(zip(gps.names, gps.bias, strict=True))
    assert bias["D"] == pytest.approx(3.0 / FOOT, rel=1e-12)
    # Standard GPS is coarser than RTK on every GPS channel, and the same elsewhere.
    gps_noise = dict(zip(gps.names, gps.noise, strict=True))
    for name in ("N", "E", "D", "V_N", "V_E", "V_D"):
        assert gps_noise[name] > noise[name]
    for name in ("p", "q", "r", "phi", "theta", "psi"):
        assert gps_noise[name] == noise[name]


def test_matrix_selects_the_measured_states(rtk):
    C = rtk.matrix()
    assert C.shape == (12, NSTATES)
    expected = ["N", "E", "D", "u", "v", "w", "p", "q", "r", "phi", "theta", "psi"]
    assert [NL_STATE_NAMES[j] for j in C.argmax(axis=1)] == expected
    assert np.array_equal(C.sum(axis=1), np.ones(12))
    unmeasured = [NL_STATE_NAMES.index(n) for n in ("a", "b", "c", "d", "r_fb")]
    assert not C[:, unmeasured].any()
    assert np.array_equal(rtk.jacobian(np.zeros(NSTATES)), C)


def test_velocity_is_the_inertial_velocity_of_eq_58(rtk):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5, NSTATES))
    y = rtk.h(x)
    local = frames.to_local(x[:, [0, 1, 8]], x[:, 4], x[:, 5], x[:, 13])   # N, E, A
    assert np.allclose(y[:, 3:6], local * frames.UP, atol=1e-12)
    assert np.allclose(y[:, :3], x[:, 14:17]) and np.allclose(y[:, 6:11], x[:, [2, 3, 9, 4, 5]])
    assert np.allclose(y[:, 11], frames.wrap_angle(x[:, 13]))


def test_jacobian_against_central_differences(rtk):
    x = np.zeros(NSTATES)
    x[[0, 1, 8, 4, 5, 13]] = [10.0, -2.0, 1.0, 0.1, -0.05, 0.7]
    h = 1e-6
    fd = np.column_stack([(rtk._h_complex(x + h * e) - rtk._h_complex(x - h * e)) / (2 * h)
                          for e in np.eye(NSTATES)])
    J = rtk.jacobian(x)
    assert np.allclose(J, fd, atol=1e-7)
    assert abs(J[3, NL_STATE_NAMES.index("psi")]) > 1.0      # V_N turns with the heading


def test_the_full_suite_sees_every_mode(rtk):
    table = rtk.observability()
    assert table["observable"].all()
    assert table["multiplicity"].sum() == NSTATES
    zero = table[np.abs(table["eigenvalue"]) < 1e-9]
    assert zero["multiplicity"].tolist() == [4]              # psi and N, E, D integrate


@pytest.mark.parametrize("dropped, unseen", [(("N", "E", "D"), "N, E, D"), (("psi",), "psi")])
def test_an_unobservable_set_is_refused_naming_the_modes(dropped, unseen):
    keep = [c for c in sensors.CHANNELS if c not in dropped]
    with pytest.raises(ValueError, match=rf"channels: .*lambda = 0 1/s \(unseen: {unseen}\)"):
        sensors.load("rtk", channels=keep)


def test_a_set_without_the_velocity_channels_is_still_observable():
    keep = [c for c in sensors.CHANNELS if not c.startswith("V_")]
    suite = sensors.load("rtk", channels=keep)
    assert suite.observability()["observable"].all()
    with pytest.raises(ValueError, match="channels"):
        sensors.load("rtk", channels=["N", "X"])


@pytest.mark.parametrize("edit, message", [
    (lambda t: t[~((t["grade"] == "rtk") & (t["channel"] == "q"))], r"lacks the channel\(s\) \['q'\]"),
    (lambda t: t.replace({"channel": {"theta": "tehta"}}), r"unknown channel\(s\) \['tehta'\]"),
    (lambda t: t.assign(noise=t["noise"].where(t["channel"] != "E", "0")),
     r"noise that is not a finite number > 0 for the channel\(s\) \['E'\]"),
    (lambda t: t.assign(noise=t["noise"].where(t["channel"] != "p", "-0.1")),
     r"noise .* \['p'\]"),
    (lambda t: t.assign(bias=t["bias"].where(t["channel"] != "p", "x")), r"bias .* \['p'\]"),
    (lambda t: t.assign(unit=t["unit"].where(t["channel"] != "phi", "m")),
     r"channel 'phi' in 'm'; its unit must be one of \['rad', 'deg'\]"),
    (lambda t: t.drop(columns="basis"), r"lacks the column\(s\) \['basis'\]"),
    (lambda t: pd.concat([t, t.iloc[:1]]), r"defines the channel\(s\) \['N'\] more than once"),
])
def test_a_bad_file_is_refused_naming_the_path(tmp_path, edit, message):
    path = _write(tmp_path, edit)
    with pytest.raises(ValueError, match=message) as info:
        sensors.load("rtk", path=path)
    assert "path" in str(info.value)


def test_a_bad_grade_or_missing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="grade"):
        sensors.load("dgps")
    with pytest.raises(ValueError, match="path"):
        sensors.load("rtk", path=tmp_path / "none.csv")
    with pytest.raises(TypeError, match="grade"):
        sensors.load(1)


def test_a_rate_above_or_not_dividing_the_controllers_is_refused(tmp_path):
    path = _write(tmp_path, lambda t: t.assign(rate_hz=t["rate_hz"].where(t["channel"] != "p", "200")))
    fast = sensors.load("rtk", path=path)
    with pytest.raises(ValueError, match="rate_hz of channel 'p' is 200 Hz; .* at most 100 Hz"):
        fast.periods(0.01)
    assert fast.periods(0.005)[6] == 1
    path = _write(tmp_path, lambda t: t.assign(rate_hz=t["rate_hz"].where(t["channel"] != "p", "30")))
    with pytest.raises(ValueError, match="divide"):
        sensors.load("rtk", path=path).fresh(0.01)


def test_periods_and_the_pattern(rtk):
    assert rtk.periods(0.01).tolist() == [10, 10, 10, 10, 10, 10, 1, 1, 1, 2, 2, 5]
    pattern = rtk.fresh(0.01)
    assert pattern.shape == (10, 12) and pattern[0].all()
    assert pattern.sum(axis=0).tolist() == [1, 1, 1, 1, 1, 1, 10, 10, 10, 5, 5, 2]
    assert sensors.load("gps").fresh(0.01).shape[0] == 20


def test_the_measurement_holds_each_channel_between_its_samples(rtk):
    t = np.arange(41) * 0.01
    states = np.zeros((t.size, NSTATES))
    states[:, 14] = 10.0 * t                      # flying north at 10 ft/s
    states[:, 2] = 0.01 * np.sin(t)
    y, fresh = sensors.measure(rtk, states, 0.01, seed=5)
    assert fresh[:, 0].tolist() == [k % 10 == 0 for k in range(t.size)]
    for k in range(t.size):                       # N held since its last sample
        last = 10 * (k // 10)
        assert y[k, 0] == y[last, 0]
    assert np.all(np.diff(y[:, 6]) != 0)          # p is new at every sample
    again, _ = sensors.measure(rtk, states, 0.01, seed=5)
    other, _ = sensors.measure(rtk, states, 0.01, seed=6)
    assert np.array_equal(y, again) and not np.array_equal(y, other)


def test_noise_and_bias_have_the_files_spread():
    gps = sensors.load("gps")
    n = 4000
    states = np.zeros((n, NSTATES))
    m = sensors.Measurement(gps, 0.01, seed=11)
    rows = 200
    errors = []
    for k in range(0, 40):
        y, fresh = m(k, np.zeros((rows, NSTATES)))
        if k == 0:
            first = y.copy()
        errors.append(y[:, 6])                    # p: bias + noise, fresh every sample
    errors = np.array(errors)                     # (40, rows)
    # The bias is constant per row: the mean over time of each row estimates it.
    bias = errors.mean(axis=0)
    noise = errors - bias
    sigma_p, bias_p = gps.noise[6], gps.bias[6]
    dof = errors.size - rows
    assert noise.std(ddof=0) * math.sqrt(errors.size / dof) == pytest.approx(sigma_p, rel=0.05)
    # The spread of the row biases: bias_p^2 + sigma_p^2 / 40 for their estimate.
    assert bias.std() == pytest.approx(math.hypot(bias_p, sigma_p / math.sqrt(40)), rel=0.15)
    assert first.shape == (rows, 12) and states.shape == (n, NSTATES)


def test_a_batch_row_is_the_same_flight_alone(rtk):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 3, NSTATES))
    batch = sensors.Measurement(rtk, 0.01, seed=2, first=4)
    alone = sensors.Measurement(rtk, 0.01, seed=2, first=5)
    for k in range(30):
        yb, _ = batch(k, x[k])
        ya, _ = alone(k, x[k, 1])
        assert np.array_equal(yb[1], ya)
    batch.reset()
    assert np.array_equal(batch(0, x[0])[0], sensors.Measurement(rtk, 0.01, seed=2, first=4)(0, x[0])[0])
    with pytest.raises(ValueError, match="k: the measurement expects sample 1"):
        batch(3, x[3])
