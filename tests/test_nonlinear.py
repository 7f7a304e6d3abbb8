"""Tests of r50lib.nonlinear: the quasi-nonlinear R-50."""

import numpy as np
import pytest

from r50lib import model
from r50lib.nonlinear import NL_STATE_NAMES, R50, TRIM_TOLERANCE

HELI = R50()
IX = {name: k for k, name in enumerate(NL_STATE_NAMES)}


def _state(**values):
    x = np.zeros(17)
    for name, value in values.items():
        x[IX[name]] = value
    return x


def _random_states(rng, n):
    x = rng.normal(size=(n, 17)) * 0.3
    x[:, [IX["u"], IX["v"], IX["w"]]] *= 20.0            # ft/s
    x[:, IX["psi"]] = rng.uniform(-np.pi, np.pi, n)
    return x, rng.normal(size=(n, 4)) * 0.05


def test_linearization_at_hover_is_the_linear_model():
    sys = HELI.linearize()
    lin = model.r50("hover")
    np.testing.assert_allclose(sys.A[:14, :14], lin.A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sys.B[:14], lin.B, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(sys.A[:14, 14:], 0.0)
    # N, E, D rows at zero attitude: the body velocities (eqs. 38-39).
    np.testing.assert_array_equal(sys.A[14:, [IX["u"], IX["v"], IX["w"]]], np.eye(3))
    assert list(sys.state_labels) == list(NL_STATE_NAMES)
    np.testing.assert_array_equal(HELI.f(np.zeros(17), np.zeros(4)), 0.0)   # hover is a trim


def test_jacobian_equals_central_differences():
    rng = np.random.default_rng(3)
    x, u = _random_states(rng, 4)
    A, B = HELI.jacobian(x, u)
    h = 1e-6
    for k in range(4):
        fd_a = np.column_stack([(HELI.f(x[k] + h * e, u[k]) - HELI.f(x[k] - h * e, u[k])) / (2 * h)
                                for e in np.eye(17)])
        fd_b = np.column_stack([(HELI.f(x[k], u[k] + h * e) - HELI.f(x[k], u[k] - h * e)) / (2 * h)
                                for e in np.eye(4)])
        np.testing.assert_allclose(A[k], fd_a, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(B[k], fd_b, rtol=1e-6, atol=1e-6)
    # the linearize of a trim is the Jacobian there
    x0, u0, _ = HELI.trim([8.0, -3.0, -0.5], heading=0.7)
    np.testing.assert_array_equal(HELI.linearize(x0, u0).A, HELI.jacobian(x0, u0)[0])


def test_f_by_hand_at_a_rolled_pitched_turned_state():
    # phi = theta = 30 deg, psi = 90 deg, u, v, w = 10, 2, 1 ft/s, p, q, r = 0.1, 0.2, 0.3 rad/s.
    # With s = sin 30 = 1/2, c = cos 30 = sqrt(3)/2, g = 32.174 and the hover derivatives:
    x = _state(u=10, v=2, w=1, p=0.1, q=0.2, r=0.3, phi=np.pi / 6, theta=np.pi / 6,
               psi=np.pi / 2, N=5.0, E=-7.0, D=3.0)
    expected = {
        "u": -16.192,                  # X_u u - g s + r v - q w = -0.505 - 16.087 + 0.6 - 0.2
        "v": 10.72375067068026,        # Y_v v + g s c + p w - r u = -0.308 + 13.93175 + 0.1 - 3
        "p": -1.154,                   # L_u u + L_v v = -1.44 + 0.286
        "q": -0.678,                   # M_u u + M_v v = -0.561 - 0.117
        "phi": 0.3077350269189626,     # p + (q s + r c) s / c
        "theta": 0.02320508075688774,  # q c - r s
        "a": -0.2, "b": -0.1,          # -q, -p (rows 7, 8 divided by tau_f)
        "w": -6.8575,                  # Z_w w + g (c c - 1) + q u - p v = -0.614 - 8.0435 + 2 - 0.2
        "r": -1.592,                   # N_p p + N_r r
        "r_fb": 0.648,                 # K_r r
        "c": -0.2, "d": -0.1,          # -q, -p (rows 12, 13 divided by tau_s)
        "psi": 0.4154700538379252,     # (q s + r c) / c
        # T' [u, v, w]: roll back (10, 1.2321, 1.8660), pitch back (9.5933, 1.2321, -3.3840),
        # yaw back by 90 deg (-1.2321, 9.5933, -3.3840): pitched up it climbs (D_dot < 0).
        "N": -1.2320508075688772, "E": 9.593266739736604, "D": -3.3839745962155616,
    }
    got = HELI.f(x, np.zeros(4))
    np.testing.assert_allclose(got, [expected[n] for n in NL_STATE_NAMES], rtol=1e-12, atol=1e-12)


def test_inputs_enter_as_in_the_linear_model():
    u = np.deg2rad([1.0, -2.0, 3.0, 4.0])
    np.testing.assert_allclose(HELI.f(np.zeros(17), u)[:14], model.r50("hover").B @ u, atol=1e-15)


def test_wind_acts_on_the_air_relative_velocity_only():
    # Hovering (zero ground velocity) facing east in a 5 ft/s wind from the north: the air flows
    # south, toward the body's right (+y), so relative to the air the helicopter moves at v = -5.
    x = _state(psi=np.pi / 2)
    got = HELI.f(x, np.zeros(4), wind=[-5.0, 0.0, 0.0])
    expected = model.r50("hover").A @ _state(v=-5.0)[:14]
    np.testing.assert_allclose(got[:14], expected, atol=1e-12)
    np.testing.assert_allclose(got[14:], 0.0, atol=1e-15)        # no ground velocity, no motion


def test_f_unchecked_is_f_on_checked_arguments():
    # one flight (the scalar path) and a batch (the numpy path), with and without wind
    rng = np.random.default_rng(3)
    x = 0.1 * rng.normal(size=(5, 17))
    u = np.deg2rad(rng.uniform(-3.0, 3.0, size=(5, 4)))
    wind = rng.normal(size=(5, 3))
    for args in ((x[0], u[0]), (x[0], u[0], wind[0]), (x, u), (x, u, wind)):
        np.testing.assert_allclose(HELI.f_unchecked(*args), HELI.f(*args), rtol=0, atol=1e-13)
    np.testing.assert_allclose(HELI.f_unchecked(x[1], u[1]), HELI.f(x, u)[1], rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("velocity, heading", [
    ([0, 0, 0], 0.0), ([10, 0, 0], 0.0), ([0, 10, 0], 0.0), ([-10, 0, -0.5], 0.0),
    ([7, 7, 0.3], 1.0), ([0, -10, 0], -2.5), ([20, 5, -2], 3.0),
])
def test_trim_residual_and_steady_flight(velocity, heading):
    x, u, residual = HELI.trim(velocity, heading)
    assert residual <= TRIM_TOLERANCE
    xdot = HELI.f(x, u)
    np.testing.assert_allclose(xdot[:14], 0.0, atol=TRIM_TOLERANCE)
    np.testing.assert_allclose(xdot[14:], velocity, atol=TRIM_TOLERANCE)
    assert x[IX["psi"]] == heading
    np.testing.assert_array_equal(x[[IX["p"], IX["q"], IX["r"], IX["r_fb"]]], 0.0)


def test_trim_forward_flight_is_nose_down():
    x, _, _ = HELI.trim([10.0, 0.0, 0.0])
    assert x[IX["theta"]] < 0 and x[IX["u"]] == pytest.approx(10.0 * np.cos(x[IX["theta"]]), abs=1e-3)


@pytest.mark.parametrize("velocity, match", [
    ([0, 0, -20], "delta_col"),       # 20 ft/s climb: collective beyond 10 deg
    ([40, 0, 0], "delta_lon"),        # 40 ft/s: longitudinal cyclic beyond 5 deg
])
def test_no_trim_is_a_clear_error(velocity, match):
    with pytest.raises(ValueError, match=f"velocity_ned: no trim.*{match}"):
        HELI.trim(velocity)


def test_batch_axis_gives_the_same_as_a_loop():
    rng = np.random.default_rng(7)
    x, u = _random_states(rng, 5)
    wind = rng.normal(size=(5, 3)) * 4
    batch = HELI.f(x, u, wind)
    A, B = HELI.jacobian(x, u)
    for k in range(5):
        np.testing.assert_allclose(batch[k], HELI.f(x[k], u[k], wind[k]), rtol=1e-13, atol=1e-12)
        A1, B1 = HELI.jacobian(x[k], u[k])
        # elementwise formulas (no matrix products): a batch and one state round alike
        np.testing.assert_array_equal(A[k], A1)
        np.testing.assert_array_equal(B[k], B1)
    velocity = np.array([[10.0, 0, 0], [0, -5, 0.5], [3, 4, 0]])
    heading = np.array([0.0, 1.0, -2.0])
    tb = HELI.trim(velocity, heading)
    for k in range(3):
        one = HELI.trim(velocity[k], heading[k])
        np.testing.assert_allclose(tb.x[k], one.x, atol=1e-12)
        np.testing.assert_allclose(tb.u[k], one.u, atol=1e-12)


def test_scaled_models_carry_a_batch_axis():
    factors = {"X_u": [0.8, 1.0, 1.3], "L_b": [1.0, 1.2, 0.7], "N_ped": [1.0, 1.0, 1.1]}
    batch = HELI.scaled(factors)
    assert batch.batch_shape == (3,)
    rng = np.random.default_rng(11)
    x, u = _random_states(rng, 3)
    wind = rng.normal(size=(3, 3))
    fb = batch.f(x, u, wind)
    A, B = batch.jacobian(x, u)
    rotor = [IX[n] for n in ("a", "b", "r_fb", "c", "d")]      # columns without exact terms
    for k in range(3):
        one = HELI.scaled({n: v[k:k + 1] for n, v in factors.items()})
        np.testing.assert_allclose(fb[k], one.f(x[k], u[k], wind[k])[0], rtol=1e-13, atol=1e-12)
        values = HELI.parameters["value"].to_dict()
        values.update({n: values[n] * v[k] for n, v in factors.items()})
        values["N_rfb"] = -values["N_ped"]             # eq. (6): N_rfb follows N_ped
        Am, Bm = model.assemble(values)
        np.testing.assert_allclose(A[k, :14][:, rotor], Am[:, rotor], rtol=1e-14)
        np.testing.assert_allclose(B[k, :14], Bm, rtol=1e-14)
    # one state for every sample broadcasts against the model's batch
    np.testing.assert_array_equal(batch.f(x[0], u[0]), batch.f(np.tile(x[0], (3, 1)), np.tile(u[0], (3, 1))))
    np.testing.assert_allclose(HELI.scaled({"X_u": [1.0]}).f(x, u), HELI.f(x, u), rtol=1e-13, atol=1e-12)
    trims = batch.trim([10.0, 0.0, 0.0])
    assert trims.x.shape == (3, 17) and trims.residual <= TRIM_TOLERANCE


def test_assemble_is_matrices():
    values = model.parameters("cruise")["value"].to_dict()
    np.testing.assert_array_equal(model.assemble(values)[0], model.matrices("cruise")[0])
    np.testing.assert_array_equal(model.assemble(values)[1], model.matrices("cruise")[1])


@pytest.mark.parametrize("call, match", [
    (lambda: R50("cruise"), "condition"),
    (lambda: R50("forward"), "condition"),
    (lambda: HELI.f(np.full(17, np.nan), np.zeros(4)), "x must contain only finite"),
    (lambda: HELI.f(np.zeros(14), np.zeros(4)), "x must have shape"),
    (lambda: HELI.f(np.zeros(17), np.zeros(3)), "u must have shape"),
    (lambda: HELI.f(np.zeros(17), [0, 0, np.inf, 0]), "u must contain only finite"),
    (lambda: HELI.f(np.zeros(17), np.zeros(4), wind=[1, 2]), "wind must be None or have shape"),
    (lambda: HELI.f(np.zeros(17), np.zeros(4), wind=[1, np.nan, 2]), "wind must contain"),
    (lambda: HELI.f(np.zeros((2, 17)), np.zeros((3, 4))), "broadcastable"),
    (lambda: HELI.trim([1, 2]), "velocity_ned must have shape"),
    (lambda: HELI.trim([1, 2, np.nan]), "velocity_ned must contain"),
    (lambda: HELI.trim([1, 0, 0], heading=np.inf), "heading"),
    (lambda: HELI.linearize(np.zeros(14)), "x0"),
    (lambda: HELI.scaled({"X_u": [1, 1]}).linearize(), "linearize needs one model"),
    (lambda: HELI.scaled({"nope": [1.0]}), "unknown or derived parameter 'nope'"),
    (lambda: HELI.scaled({"N_rfb": [1.0]}), "derived"),
    (lambda: HELI.scaled({"X_u": [1.0, -1.0]}), r"factors\['X_u'\] must be > 0"),
    (lambda: HELI.scaled({"X_u": [1.0, 1.0], "L_b": [1.0]}), "same length"),
    (lambda: HELI.scaled({}), "non-empty mapping"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_repr_says_the_condition_sizes_and_what_is_scaled():
    heli = R50()
    assert repr(heli) == "R50(hover, 17 states, 4 inputs)"
    assert repr(heli.scaled({"X_u": [0.9, 1.0, 1.25]})) == (
        "R50(hover, 17 states, 4 inputs; 3 models, X_u x0.9 to 1.25)")
    many = {name: [1.0, 1.1] for name in ("X_u", "M_a", "Z_w", "L_b")}
    assert repr(heli.scaled(many)) == (
        "R50(hover, 17 states, 4 inputs; 2 models, scaled X_u, M_a, Z_w and 1 more)")
