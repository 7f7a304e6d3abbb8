"""Tests of r50lib.margins: margins at the plant input against theorems, closed forms and
python-control."""

import dataclasses
import importlib.util
import warnings

import control
import numpy as np
import pytest
import scipy.signal

from r50lib import InputTypeError, controller, lq, margins, riccati, sensors, tracker, trajectories
from r50lib.discretize import zoh
from r50lib.model import r50
from r50lib.nonlinear import R50
from r50lib.tracking import design

#: python-control's disk_margins (0.10.2 on) with SLICOT's mu bound (slycot) for MIMO loops.
HAS_DISK = hasattr(control, "disk_margins")
HAS_SLYCOT = importlib.util.find_spec("slycot") is not None


@pytest.fixture(scope="module")
def hover3():
    return design(r50("hover"), eta=5, Q=1, R=1)


@pytest.fixture(scope="module", params=[("hover", 0.01, 0.01, 0.01), ("hover", 5, 1, 1),
                                        ("cruise", 0.01, 0.01, 0.01), ("cruise", 5, 1, 1)],
                ids=lambda p: f"{p[0]}-eta{p[1]}")
def paper_design(request):
    condition, eta, q, r = request.param
    return design(r50(condition), eta=eta, Q=q, R=r)


# -- the LQR guarantees (a theorem: a miss is a bug) --------------------------------------

def test_continuous_lqr_keeps_kalmans_margins_on_every_loop(paper_design):
    m = margins.at_input(paper_design)
    assert list(m.index) == list(margins.INPUTS) and list(m.columns) == list(margins.COLUMNS)
    assert (m.gm_down_db >= margins.LQR_GAIN_MARGIN_DB - 1e-9).all(), m
    assert np.isinf(m.gm_up_db).all(), m
    assert (m.pm_deg >= margins.LQR_PHASE_MARGIN_DEG - 1e-9).all(), m
    # |1 + L| >= 1 puts the symmetric disk at alpha >= 2/3: 6.02 dB and 36.87 deg at once
    assert (m.disk_gm_db >= margins.disk_gain_db(margins.LQR_DISK_ALPHA) - 1e-9).all(), m
    assert (m.disk_pm_deg >= margins.disk_phase_deg(margins.LQR_DISK_ALPHA) - 1e-9).all(), m


def test_return_difference_holds_for_the_lqr_and_fails_sampled(paper_design):
    margin, _ = margins.return_difference(margins.design_loop(paper_design), paper_design.R)
    assert margin >= -1e-9
    sampled, w = margins.return_difference(margins.design_loop(paper_design, 0.02),
                                           paper_design.R)
    assert sampled < -0.01 and 0 < w <= np.pi / 0.02


def test_return_difference_is_the_smallest_singular_value_for_R_scalar(hover3):
    loop = margins.design_loop(hover3)
    omega = np.array([0.1, 1.0, 10.0])
    margin, w = margins.return_difference(loop, 1.0, omega)
    s = np.linalg.svd(np.eye(4) + loop.response(omega), compute_uv=False)[:, -1]
    assert margin == pytest.approx(s.min() ** 2 - 1, abs=1e-12)
    assert w == omega[np.argmin(s)]


def test_disk_formulas_at_known_points():
    assert margins.disk_gain_db(2 / 3) == pytest.approx(20 * np.log10(2), abs=1e-12)
    assert margins.disk_phase_deg(2 / 3) == pytest.approx(np.degrees(np.arccos(0.8)), abs=1e-12)
    assert margins.disk_gain_db(2.0) == np.inf and margins.disk_phase_deg(2.0) == 90.0
    assert np.isnan(margins.disk_gain_db(np.nan))


# -- closed forms -------------------------------------------------------------------------

def test_first_order_loop_margins_in_closed_form():
    # x_dot = a x + u, u = -k x: L = k/(s - a), stable for gains above a/k, |L| = 1 at
    # w^2 = k^2 - a^2 where Re L = -a/k
    a, k = 0.7, 3.0
    c = margins.channel_margins(margins.state_feedback_loop([[a]], [[1.0]], [[k]]))
    assert c.gm_down_db == pytest.approx(20 * np.log10(k / a), rel=1e-10)
    assert c.gm_up_db == np.inf
    assert c.pm_deg == pytest.approx(np.degrees(np.arccos(a / k)), rel=1e-10)
    assert c.w_phase == pytest.approx(np.sqrt(k ** 2 - a ** 2), rel=1e-10)


def test_sampled_first_order_loop_margins_in_closed_form():
    # L(z) = k G / (z - F): real at z = 1 (L = kG/(1 - F) < 0 for F > 1) and z = -1
    a, k, dt = 0.7, 3.0, 0.1
    F, G = np.exp(a * dt), (np.exp(a * dt) - 1) / a
    c = margins.channel_margins(margins.sampled_loop([[F]], [[G]], [[k]], dt))
    assert c.gm_up_db == pytest.approx(20 * np.log10((1 + F) / (k * G)), rel=1e-10)
    assert c.gm_down_db == pytest.approx(-20 * np.log10((F - 1) / (k * G)), rel=1e-10)
    assert c.w_up == pytest.approx(np.pi / dt) and c.w_down == 0.0
    # the phase margin: |L| = 1 on the unit circle, checked on the loop itself
    L = k * G / (np.exp(1j * c.w_phase * dt) - F)
    assert abs(L) == pytest.approx(1, abs=1e-9)
    assert c.pm_deg == pytest.approx(np.degrees(np.arccos(-L.real)), abs=1e-7)


def test_sampled_critical_gain_is_where_the_loop_goes_unstable(hover3):
    # independent of the crossing search: the spectral radius of the loop closed with the
    # gain just below and just above the critical one
    loop = margins.design_loop(hover3, 0.02)
    for i in range(4):
        single = loop.channel(i)
        c = margins.channel_margins(single)
        k = 10 ** (c.gm_up_db / 20)
        radius = [np.abs(np.linalg.eigvals(single.A - g * single.B @ single.C)).max()
                  for g in (k * (1 - 1e-6), k * (1 + 1e-6))]
        assert radius[0] < 1 < radius[1], (i, radius)


def test_sampled_margins_shrink_with_dt_until_the_loop_goes_unstable(hover3):
    tables = [margins.at_input(hover3, dt) for dt in (0.005, 0.01, 0.02, 0.03)]
    for column in ("gm_up_db", "disk_gm_db"):
        values = np.array([t.loc["col", column] for t in tables])
        assert np.all(np.diff(values) < 0), (column, values)
    pm = np.array([t.pm_deg.min() for t in tables])
    # below the continuous loop's from the first sample period on, below the LQR's 60
    # degrees at dt = 0.03 s
    assert np.all(np.diff(pm) < 0) and pm[0] < margins.at_input(hover3).pm_deg.min()
    assert pm[-1] < margins.LQR_PHASE_MARGIN_DEG
    assert margins.at_input(hover3, 0.035).notna().all().all()
    assert margins.at_input(hover3, 0.045).isna().all().all()


def test_discrete_lqr_gain_is_stable_where_the_held_gain_is_not(hover3):
    held = margins.at_input(hover3, 0.045)
    lqr = margins.at_input(hover3, 0.045, gain="discrete")
    assert held.isna().all().all() and (lqr.gm_up_db > 0).all() and (lqr.pm_deg > 0).all()


# -- python-control where it applies -------------------------------------------------------

def test_gain_and_phase_margins_agree_with_python_control(hover3):
    loop = margins.design_loop(hover3)
    for i in range(4):
        single = loop.channel(i)
        c = margins.channel_margins(single)
        gm, pm, _, _, wpc, _ = control.stability_margins(single.system, returnall=True)
        j = np.argmin(np.abs(pm))
        assert abs(pm[j]) == pytest.approx(c.pm_deg, abs=1e-6)
        assert wpc[j] == pytest.approx(c.w_phase, rel=1e-6)
        if np.isfinite(c.gm_down_db):
            # python-control's gains at its crossings; the largest below 1 is the margin
            down = gm[(gm < 1) & (gm > 1e-5)]
            assert -20 * np.log10(down.max()) == pytest.approx(c.gm_down_db, abs=1e-6)


@pytest.mark.skipif(not HAS_DISK, reason="control.disk_margins needs python-control >= 0.10.2")
@pytest.mark.parametrize("dt", [None, 0.02])
def test_loop_at_a_time_disk_margins_agree_with_python_control(hover3, dt):
    loop = margins.design_loop(hover3, dt)
    omega = margins.frequency_grid(dt, 500)
    mine = margins.disk_margins(loop, omega, refine=False)
    for i, name in enumerate(loop.names):
        DM, DGM, DPM = control.disk_margins(loop.channel(i).system, omega)
        assert mine.loc[name, "alpha"] == pytest.approx(DM, abs=1e-6)
        assert mine.loc[name, "disk_pm_deg"] == pytest.approx(DPM, abs=1e-6)
        if np.isfinite(DGM):
            assert mine.loc[name, "disk_gm_db"] == pytest.approx(DGM, abs=1e-6)
    refined = margins.disk_margins(loop, omega)
    assert (refined.alpha <= mine.alpha + 1e-15).all()


@pytest.mark.skipif(not (HAS_DISK and HAS_SLYCOT), reason="MIMO disk margins need slycot")
def test_multiloop_disk_margin_agrees_with_python_control(hover3):
    loop = margins.design_loop(hover3)
    omega = margins.frequency_grid(None, 400)
    alpha, _ = margins.multiloop_disk_margin(loop, omega, refine=False)
    DM, _, _ = control.disk_margins(loop.system, omega)
    assert alpha == pytest.approx(DM, rel=1e-6)
    # all four loops at once cannot have more margin than the weakest alone
    assert alpha <= margins.disk_margins(loop, omega, refine=False).alpha.min() + 1e-9


# -- the loop itself -------------------------------------------------------------------------

def test_the_loop_is_the_state_feedback_broken_at_the_input(hover3):
    loop = margins.design_loop(hover3)
    w = 2.5
    expected = hover3.K @ np.linalg.solve(1j * w * np.eye(17) - hover3.A, hover3.B)
    np.testing.assert_allclose(loop.response([w])[0], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(loop.closed_loop_poles),
                               np.sort_complex(hover3.closed_loop_poles), rtol=1e-8)
    Phi, Gamma = zoh(hover3.A, hover3.B, 0.02)
    sampled = margins.design_loop(hover3, 0.02)
    np.testing.assert_allclose(sampled.A, Phi) and np.testing.assert_allclose(sampled.C, hover3.K)


def test_a_channel_is_the_others_closed(hover3):
    loop = margins.design_loop(hover3)
    w = 3.0
    L = loop.response([w])[0]
    # closing loops 1-3 of L: the loop seen at input 0
    others = [1, 2, 3]
    inner = np.linalg.solve(np.eye(3) + L[np.ix_(others, others)], L[others, 0])
    expected = L[0, 0] - L[0, others] @ inner
    assert loop.channel(0).response([w])[0, 0, 0] == pytest.approx(expected, rel=1e-9)


# -- bad input: refused before any work ----------------------------------------------------

@pytest.mark.parametrize("omega, match", [([], "omega must hold at least one"),
                                          ([0.0, 1.0], "omega must hold frequencies > 0"),
                                          ([-1.0], "omega must hold frequencies > 0"),
                                          ([1.0, np.nan], "omega must contain only finite")])
def test_a_bad_frequency_grid_is_refused(hover3, omega, match):
    with pytest.raises(ValueError, match=match):
        margins.at_input(hover3, omega=omega)
    with pytest.raises(ValueError, match=match):
        margins.return_difference(margins.design_loop(hover3), 1.0, omega)


@pytest.mark.parametrize("dt", [-0.01, 0.0, np.inf, np.nan])
def test_a_bad_dt_is_refused(hover3, dt):
    with pytest.raises(ValueError, match="dt must be"):
        margins.at_input(hover3, dt)


def test_other_bad_arguments_are_refused(hover3):
    with pytest.raises(ValueError, match="gain must be one of"):
        margins.at_input(hover3, 0.01, gain="tustin")
    with pytest.raises(InputTypeError, match="design must be"):
        margins.at_input("case 3")
    with pytest.raises(ValueError, match="Nyquist"):
        margins.at_input(hover3, 0.1, omega=[1.0, 100.0])
    with pytest.raises(ValueError, match="q must be >= 0"):
        margins.lqg_loop(hover3, np.eye(17), 1.0, 1.0, q=-1.0)


# -- LQG loses the margins (Doyle 1978); loop transfer recovery wins them back ------------

def _doyle(size):
    """Doyle's example: x_dot = [[1, 1], [0, 1]] x + [0; 1] u, y = x_1; LQR gain
    f [1, 1] and Kalman gain d [1; 1] with f = d = 2 + sqrt(4 + size)."""
    A, B, C = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    f = 2 + np.sqrt(4 + size)
    return margins.observer_loop(A, B, C, f * np.ones((1, 2)), f * np.ones((2, 1))), f


def test_doyles_lqg_example_has_margins_that_vanish():
    previous = np.inf
    for size in (0.0, 10.0, 100.0, 1e3, 1e4):
        loop, f = _doyle(size)
        c = margins.channel_margins(loop)
        # the closed-loop polynomial's s coefficient d + f - 4 + 2 (m - 1) d f must stay
        # positive (Doyle): a bound the gain reduction cannot pass
        assert 10 ** (-c.gm_down_db / 20) >= 1 - (2 * f - 4) / (2 * f * f) - 1e-12
        # the critical gains are where the closed loop goes unstable (eigenvalues)
        for k, side in ((10 ** (-c.gm_down_db / 20), -1), (10 ** (c.gm_up_db / 20), 1)):
            inside = np.linalg.eigvals(loop.A - k * (1 - side * 1e-6) * loop.B @ loop.C).real.max()
            outside = np.linalg.eigvals(loop.A - k * (1 + side * 1e-6) * loop.B @ loop.C).real.max()
            assert inside < 0 < outside
        assert c.gm_up_db < previous
        previous = c.gm_up_db
    assert c.gm_up_db < 0.01 and c.pm_deg < 0.1


def test_loop_transfer_recovery_brings_back_the_lqr_disk_margin(hover3):
    suite = sensors.load("rtk")
    C = margins.measurement_on_augmented(suite.matrix(), hover3.eta)
    V = np.diag(suite.noise ** 2 / suite.rate_hz)     # sampled white noise as an intensity
    omega = margins.frequency_grid(None, 600)
    lqr = margins.disk_margins(margins.design_loop(hover3), omega).alpha
    alphas = []
    for q in (0.0, 1.0, 10.0, 100.0, 1000.0):
        loop = margins.lqg_loop(hover3, C, 1e-2, V, q)
        assert loop.is_stable
        alphas.append(margins.disk_margins(loop, omega).alpha)
    weakest = np.array([a.min() for a in alphas])
    assert np.all(np.diff(weakest) > 0), weakest
    # the filter costs margin on every loop, a third of it on the weakest
    assert (alphas[0] < lqr).all() and (alphas[0] / lqr).min() < 0.8
    np.testing.assert_allclose(alphas[-1], lqr, rtol=2e-3)       # recovered, every loop


def test_the_kalman_gain_solves_the_dual_riccati_equation():
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    C = np.array([[1.0, 0.0]])
    W, V = np.diag([0.1, 1.0]), np.array([[0.01]])
    L = margins.kalman_gain(A, C, W, V)
    P = riccati.care(A.T, C.T, W, V, method="scipy")    # the other solver
    np.testing.assert_allclose(L, P @ C.T / V[0, 0], rtol=1e-9)
    assert np.all(np.linalg.eigvals(A - L @ C).real < 0)
    # the observer loop closes on the poles of A - B K and A - L C (separation)
    B, K = np.array([[0.0], [1.0]]), np.array([[1.0, 2.0]])
    poles = margins.observer_loop(A, B, C, K, L).closed_loop_poles
    expected = np.concatenate([np.linalg.eigvals(A - B @ K), np.linalg.eigvals(A - L @ C)])
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(expected), rtol=1e-9)


def test_measurement_on_augmented_reads_the_error_as_position():
    C = np.zeros((2, 17))
    C[0, 14], C[1, 3] = 1.0, 1.0                        # N and q
    Ca = margins.measurement_on_augmented(C, 5.0)
    e = np.zeros(17)
    e[0] = 5.0 * -2.0                                   # e_x = eta (0 - N) with N = 2 ft
    e[3 + 3] = 0.1                                      # q
    np.testing.assert_allclose(Ca @ e, [2.0, 0.1])


# -- the flight-worthy tracker's regulator: a discrete LQR on the truth model -------------

def test_the_trackers_regulator_obeys_the_discrete_return_difference_inequality():
    heli = R50()
    rest = trajectories.Reference(t=[0.0, 4.0], position=np.zeros((2, 3)),
                                  velocity=np.zeros((2, 3)))
    ctl = tracker.tracker(heli, rest)
    Phi, Gamma, K = ctl.sampled_models(heli)
    np.testing.assert_allclose(Phi[0] - Gamma[0] @ K[0], ctl.sampled_loops(heli)[0], rtol=1e-14)
    loop = margins.sampled_loop(Phi[0], Gamma[0], K[0], ctl.dt)
    Q, R = lq.bryson_weights(**lq.REGULATOR_MAXIMA)
    K_d, P = riccati.dlqr(Phi[0], Gamma[0], Q, R)
    np.testing.assert_allclose(K[0], K_d, rtol=1e-9, atol=1e-12)      # the regulator is this LQR
    discrete, _ = margins.return_difference(loop, R, weight=R + Gamma[0].T @ P @ Gamma[0])
    assert discrete >= -1e-9
    plain, _ = margins.return_difference(loop, R)
    assert plain < -0.01                                   # Kalman's continuous form fails
    m = margins.table(loop)
    assert m.notna().all().all() and (m.pm_deg > 0).all() and np.isfinite(m.gm_up_db).all()


def test_the_paper_law_on_the_truth_model_has_the_linear_margins_at_hover(hover3):
    rest = trajectories.Reference(t=[0.0, 4.0], position=np.zeros((2, 3)),
                                  velocity=np.zeros((2, 3)))
    heli = R50()
    law = controller.paper_law(hover3, rest, 0.01)
    Phi, Gamma, K = law.sampled_model(heli)
    np.testing.assert_allclose(Phi - Gamma @ K, law.sampled_loop(heli), rtol=1e-14, atol=1e-15)
    truth = margins.table(margins.sampled_loop(Phi, Gamma, K, law.dt))
    linear = margins.at_input(hover3, 0.01)
    # the same loop but for the law's trapezoidal position integral
    np.testing.assert_allclose(truth.to_numpy(), linear.to_numpy(), rtol=0, atol=0.05)


def test_sampled_margins_agree_with_python_control_on_a_small_loop():
    # python-control's polynomial method is exact for a first-order sampled loop; it looks
    # for crossings below the Nyquist frequency only, so it misses the one at z = -1, where
    # the upward margin of a sampled loop sits (checked by the closed loop's eigenvalues in
    # test_sampled_critical_gain_is_where_the_loop_goes_unstable)
    a, k, dt = 0.7, 3.0, 0.1
    F, G = np.exp(a * dt), (np.exp(a * dt) - 1) / a
    loop = margins.sampled_loop([[F]], [[G]], [[k]], dt)
    c = margins.channel_margins(loop)
    gm, pm, _, w_gm, w_pm, _ = control.stability_margins(loop.system, returnall=True)
    assert -20 * np.log10(gm.min()) == pytest.approx(c.gm_down_db, abs=1e-6)
    assert w_gm[np.argmin(gm)] == c.w_down == 0.0
    assert np.all(w_gm < np.pi / dt) and c.w_up == pytest.approx(np.pi / dt)
    j = np.argmin(np.abs(pm))
    assert abs(pm[j]) == pytest.approx(c.pm_deg, abs=1e-6)
    assert w_pm[j] == pytest.approx(c.w_phase, rel=1e-6)


def test_recovery_is_partial_when_the_sensors_see_zeros_on_the_imaginary_axis(hover3):
    suite = sensors.load("rtk", channels=("N", "E", "D", "psi"))
    C = margins.measurement_on_augmented(suite.matrix(), hover3.eta)
    zeros = margins.transmission_zeros(hover3.A, hover3.B, C)
    on_axis = zeros[np.abs(zeros.real) < 1e-6 * np.maximum(1.0, np.abs(zeros))]
    assert on_axis.size >= 2 and np.all(np.abs(on_axis.imag) > 1.0)
    V = np.diag(suite.noise ** 2 / suite.rate_hz)
    omega = margins.frequency_grid(None, 600)
    lqr = margins.disk_margins(margins.design_loop(hover3), omega).alpha["lat"]
    lat = [margins.disk_margins(margins.lqg_loop(hover3, C, 1e-2, V, q), omega).alpha["lat"]
           for q in (0.0, 10.0, 1000.0, 1e4)]
    assert np.all(np.diff(lat) > 0) and lat[0] < 0.25 * lqr
    assert lat[-1] < 0.95 * lqr                      # still short of the LQR's at q = 1e4


def test_an_lqg_loop_breaks_the_inequality_and_recovery_mends_it(hover3):
    suite = sensors.load("rtk")
    C = margins.measurement_on_augmented(suite.matrix(), hover3.eta)
    V = np.diag(suite.noise ** 2 / suite.rate_hz)
    worst = [margins.return_difference(margins.lqg_loop(hover3, C, 1e-2, V, q), hover3.R)[0]
             for q in (0.0, 10.0, 1000.0)]
    assert worst[0] < -0.1 and np.all(np.diff(worst) > 0) and -0.01 < worst[-1] < 0


def test_at_input_takes_any_tracking_design_such_as_a_placed_gain(hover3):
    # a gain placed elsewhere (not an LQR: no guarantee), in the same TrackingDesign
    poles = 1.3 * hover3.closed_loop_poles
    with warnings.catch_warnings():     # its robustness search need not converge; the poles do
        warnings.simplefilter("ignore", UserWarning)
        K = scipy.signal.place_poles(hover3.A, hover3.B, poles).gain_matrix
    placed_poles = np.linalg.eigvals(hover3.A - hover3.B @ K)
    np.testing.assert_allclose(np.sort_complex(placed_poles), np.sort_complex(poles), rtol=1e-6)
    placed = dataclasses.replace(hover3, K=K, closed_loop_poles=placed_poles)
    m = margins.at_input(placed)
    assert m.notna().all().all()
    loop = margins.design_loop(placed)
    for i, name in enumerate(margins.INPUTS):
        single = loop.channel(i)
        for db, side in ((m.loc[name, "gm_up_db"], 1), (-m.loc[name, "gm_down_db"], -1)):
            if np.isfinite(db):
                k = 10 ** (db / 20)
                inside = np.linalg.eigvals(single.A - k * (1 - side * 1e-6) * single.B @ single.C)
                outside = np.linalg.eigvals(single.A - k * (1 + side * 1e-6) * single.B @ single.C)
                assert inside.real.max() < 0 < outside.real.max(), (name, side)
