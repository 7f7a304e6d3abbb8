"""The Kalman filter: the steady gain against python-control, the periodic filter, the noise model."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg as sla

from r50lib import estimation, riccati, sensors
from r50lib.estimation import NFILTER
from r50lib.nonlinear import NL_STATE_NAMES, NSTATES, R50

DT = 0.01


@pytest.fixture(scope="module")
def heli():
    return R50()


@pytest.fixture(scope="module")
def rtk():
    return sensors.load("rtk")


@pytest.fixture(scope="module")
def kf(rtk, heli):
    return estimation.kalman(rtk, DT, heli=heli)


def test_steady_gain_is_python_controls_dlqe(kf):
    Phi, C, Q, R = kf.Phi, kf.C, kf.Q, kf.R
    M, P = estimation.steady_gain(Phi, C, Q, R)
    L, P_control, _ = control.dlqe(Phi, np.eye(NFILTER), C, Q, R)
    assert np.abs(Phi @ M - L).max() <= 1e-8 * np.abs(L).max()
    assert np.abs(P - P_control).max() <= 1e-8 * np.abs(P).max()


def test_a_single_rate_pattern_gives_the_steady_gain(single_rate, heli):
    f = estimation.kalman(single_rate, DT, heli=heli)
    assert f.period == 1
    M, P = estimation.steady_gain(f.Phi, f.C, f.Q, f.R)
    assert np.abs(f.gains[0] - M).max() <= 1e-8 * np.abs(M).max()
    assert np.abs(f.prior[0] - P).max() <= 1e-8 * np.abs(P).max()


def test_the_periodic_filter_is_a_fixed_point_of_its_recursion(kf, rtk):
    assert kf.period == 10 and kf.gains.shape == (10, NFILTER, 12)
    stale = ~kf.pattern
    for j in range(kf.period):
        assert not kf.gains[j][:, stale[j]].any()      # a held channel is not used
    # One more period of the recursion from the prior at phase 0 returns to it.
    gains, prior, _ = estimation.periodic_gains(kf.Phi, kf.C, kf.Q, kf.R, kf.pattern,
                                                P0=kf.prior[0], tol=1e-300 + 1e-15)
    assert np.abs(prior - kf.prior).max() <= 1e-9 * np.abs(kf.prior).max()
    assert np.abs(gains - kf.gains).max() <= 1e-9 * np.abs(kf.gains).max()
    assert np.abs(np.linalg.eigvals(kf.closed_loop())).max() < 1.0


def test_between_gps_samples_the_position_uncertainty_grows(kf):
    north = NL_STATE_NAMES.index("N")
    sd = np.sqrt(kf.posterior[:, north, north])
    assert np.all(np.diff(sd) > 0)                     # no N sample after phase 0
    assert sd[0] < sensors.load("rtk").noise[0]        # below the GPS noise once fused


def test_process_noise_is_van_loans_integral(heli):
    Qd = estimation.process_noise(DT, "light", heli=heli)
    F, _, Qc = estimation._continuous(heli, "light", estimation.GUST_AIRSPEED, 20.0, None)
    s = np.linspace(0.0, DT, 401)
    integrand = np.array([sla.expm(F * t) @ Qc @ sla.expm(F * t).T for t in s])
    simpson = (DT / 1200) * (integrand[0] + integrand[-1] + 4 * integrand[1:-1:2].sum(0)
                             + 2 * integrand[2:-1:2].sum(0))
    assert np.abs(Qd - simpson).max() <= 1e-9 * np.abs(Qd).max()
    assert np.allclose(Qd, Qd.T) and np.linalg.eigvalsh(Qd).min() > -1e-15 * np.abs(Qd).max()


def test_the_gust_states_have_drydens_variance_and_time_constant(heli):
    T, sigma = estimation.gust_time_constants("moderate")
    F, _, Qc = estimation._continuous(heli, "moderate", 10.0, 20.0, None)
    gust = slice(NSTATES, NFILTER)
    assert np.allclose(np.diag(F[gust, gust]), -1 / T)
    # The stationary variance of W_dot = -W / T + n with intensity 2 sigma^2 / T is sigma^2.
    assert np.allclose(np.diag(Qc[gust, gust]) * T / 2, sigma ** 2)
    assert T[0] == pytest.approx(T[1]) and T[2] < T[0]          # L_w = h is the shortest


def test_the_gust_input_is_the_aerodynamic_velocity_derivatives(heli):
    G = estimation.gust_input(heli)
    values = heli.parameters["value"]
    u, v, p, q, w = (NL_STATE_NAMES.index(n) for n in ("u", "v", "p", "q", "w"))
    assert G[u, 0] == pytest.approx(-values["X_u"]) and G[v, 1] == pytest.approx(-values["Y_v"])
    assert G[p, 0] == pytest.approx(-values["L_u"]) and G[q, 1] == pytest.approx(-values["M_v"])
    assert G[w, 2] == pytest.approx(-values["Z_w"])
    assert not G[14:].any()                                     # position: ground speed


def _stabilizing_gain(f):
    """A discrete LQR of the filter's model: keeps the simulated aircraft near hover, where
    the measurement is linear."""
    K, _ = riccati.dlqr(f.Phi[:NSTATES, :NSTATES], f.Gamma[:NSTATES], 1.0, 100.0)
    return K


def test_noiseless_measurements_recover_the_state(single_rate, heli):
    """A limit case: on the filter's own linear model, measured exactly, the estimate
    converges to the state from a wrong start."""
    f = estimation.kalman(single_rate, DT, heli=heli, kinematics="linear")
    K = _stabilizing_gain(f)
    rng = np.random.default_rng(4)
    z = f.start(rng.normal(scale=0.3, size=NSTATES))
    prior = f.start(np.zeros(NSTATES))
    first = None
    for k in range(3000):
        zhat = f.update(k, prior, single_rate.h(z[:NSTATES]))
        first = np.abs(zhat - z).max() if first is None else first
        u = -K @ z[:NSTATES] + 0.01 * rng.standard_normal(4)
        prior = f.predict(zhat, u)
        z = f.Phi @ z + f.Gamma @ u
    assert first > 0.01
    assert np.abs(prior - z).max() < 1e-6


def test_the_filters_error_is_what_its_covariance_predicts(rtk, heli):
    """On its own model with its own noises the filter is optimal: the RMS error of every
    well-excited state matches the square root of its posterior covariance."""
    f = estimation.kalman(rtk, DT, heli=heli, kinematics="linear")
    K = _stabilizing_gain(f)
    rng = np.random.default_rng(9)
    steps = 6000
    chol = np.linalg.cholesky(f.Q + 1e-18 * np.eye(NFILTER))
    z = np.zeros(NFILTER)
    prior = f.start(np.zeros(NSTATES))
    errors = np.empty((steps, NFILTER))
    for k in range(steps):
        y = f.C @ z + rtk.noise * rng.standard_normal(12)
        zhat = f.update(k, prior, y)
        errors[k] = zhat - z
        u = -K @ zhat[:NSTATES]
        prior = f.predict(zhat, u)
        z = f.Phi @ z + f.Gamma @ u + chol @ rng.standard_normal(NFILTER)
    measured = np.sqrt(np.mean(errors[1000:, :NSTATES] ** 2, axis=0))
    predicted = np.sqrt(np.mean(np.diagonal(f.posterior, axis1=1, axis2=2), axis=0))[:NSTATES]
    for name in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "N", "E", "D"):
        i = NL_STATE_NAMES.index(name)
        assert measured[i] == pytest.approx(predicted[i], rel=0.2), name


def test_the_exact_kinematics_see_level_flight(kf, heli):
    trim = heli.trim([10.0, 0.0, 0.0])
    x = np.concatenate([trim.x, np.zeros(3)])
    linear = dataclasses.replace(kf, kinematics="linear")
    D = NL_STATE_NAMES.index("D")
    w = trim.x[NL_STATE_NAMES.index("w")]
    assert abs(w) > 0.2                                     # pitched: w in body axes
    assert abs(kf.predict(x, trim.u)[D]) < 1e-6             # level, as the truth model
    assert linear.predict(x, trim.u)[D] == pytest.approx(w * DT, rel=0.05)
    assert np.allclose(estimation.ground_velocity(trim.x), [10.0, 0.0, 0.0], atol=1e-12)


def test_along_a_hover_plan_the_gains_settle_to_the_periodic_ones(rtk, heli, kf):
    n = 400
    plan = estimation.along_plan(rtk, np.zeros((n, NSTATES)), np.zeros((n, 4)), DT, heli=heli)
    assert plan.gains.shape == (n, NFILTER, 12)
    for k in range(n - 10, n):
        assert np.abs(plan.gains[k] - kf.gains[k % 10]).max() <= 1e-6 * np.abs(kf.gains).max()


def test_error_table_reports_each_state(kf):
    truth = np.zeros((5, NSTATES))
    est = np.zeros((5, NFILTER))
    est[:, 0] = [0.0, 1.0, -1.0, 1.0, -1.0]
    est[:, 13] = 2 * np.pi + 0.1                             # a heading a full turn away
    table = estimation.error_table(truth, est, kf.posterior, skip=1)
    assert list(table.index) == list(NL_STATE_NAMES)
    assert table.loc["u", "rms"] == pytest.approx(1.0) and table.loc["u", "max_abs"] == 1.0
    assert table.loc["psi", "rms"] == pytest.approx(0.1)
    assert (table["predicted"] > 0).all()


def test_bad_arguments_are_refused(rtk, heli):
    with pytest.raises(ValueError, match="rate_hz of channel"):
        estimation.kalman(rtk, 0.003, heli=heli)
    with pytest.raises(ValueError, match="tuned: unknown state 'x'"):
        estimation.process_noise(DT, tuned={"x": 1.0})
    with pytest.raises(ValueError, match="kinematics"):
        estimation.kalman(rtk, DT, kinematics="curved")
    with pytest.raises(ValueError, match="pattern"):
        estimation.periodic_gains(np.eye(2), np.eye(2), np.eye(2), np.eye(2), [[True]])
    with pytest.raises(TypeError, match="suite"):
        estimation.kalman("rtk", DT)
    with pytest.raises(ValueError, match="intensity"):
        estimation.process_noise(DT, "stormy")
