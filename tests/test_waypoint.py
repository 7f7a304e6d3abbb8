"""Tests of r50lib.waypoint: minimum effort and terminal control (the concluding remarks'
criteria 2 and 3), against closed forms and independent least-squares solutions."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from r50lib import bounded, waypoint
from r50lib.model import r50

DT = 0.05


@pytest.fixture(scope="module")
def di():
    return control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])


@pytest.fixture(scope="module")
def north():
    target = np.zeros(17)
    target[0] = 100.0
    return target


def _lifted(plant, steps, dt=DT):
    """``x_N = F x0 + G u`` written out with the matrix exponential (independent of r50lib)."""
    A, B = np.asarray(plant.A, float), np.asarray(plant.B, float)
    n, m = B.shape
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    Phi, Gamma = E[:n, :n], E[:n, n:]
    G = np.empty((n, steps * m))
    power = np.eye(n)
    for k in range(steps - 1, -1, -1):
        G[:, k * m:(k + 1) * m] = power @ Gamma
        power = Phi @ power
    return power, G


def test_minimum_effort_inside_the_box_is_the_ball_constrained_least_norm_input(di):
    """min dt |u|^2 with |G u - b| <= tol: u = (a I + G'G)^-1 G' b, a set by |G u - b| = tol."""
    d, T, tol = 1.0, 4.0, waypoint.TERMINAL_TOLERANCE
    sol = waypoint.minimum_effort(di, [d, 0.0], T, limits=(-5, 5))
    _, G = _lifted(di, int(round(T / DT)))
    b = np.array([d, 0.0])

    def u_of(log_a):
        return np.linalg.solve(np.exp(log_a) * np.eye(G.shape[1]) + G.T @ G, G.T @ b)

    log_a = brentq(lambda la: np.linalg.norm(G @ u_of(la) - b) - tol, -30, 10)
    effort = DT * np.sum(u_of(log_a) ** 2)
    assert sol.feasible and sol.miss <= 1.0
    assert sol.effort == pytest.approx(effort, rel=2e-3)
    assert sol.effort <= 12 * d ** 2 / T ** 3      # the continuous, exact-terminal optimum


def test_minimum_effort_falls_as_the_time_allowed_grows(north):
    curve = waypoint.effort_curve(r50("hover"), north, [11.5, 13.0, 16.0, 24.0])
    assert curve["feasible"].all()
    assert np.all(np.diff(curve["effort"].to_numpy()) < 0)
    assert (curve["miss"] <= 1.0).all()
    lower = waypoint.terminal_problem(r50("hover"), north).lower
    assert np.all(curve[[f"peak_{n}" for n in ("delta_lat", "delta_lon")]].to_numpy() <= -lower[0] + 1e-12)


def test_minimum_effort_below_the_minimum_time_is_infeasible_and_at_it_feasible(di):
    t_min = bounded.minimum_time(di, [1.0, 0.0], dt=DT, limits=(-1, 1)).t_min
    below = waypoint.minimum_effort(di, [1.0, 0.0], t_min - 3 * DT, limits=(-1, 1))
    at = waypoint.minimum_effort(di, [1.0, 0.0], t_min, limits=(-1, 1))
    assert not below.feasible and below.u is None and np.isnan(below.effort)
    assert "infeasible" in repr(below)
    assert at.feasible and at.miss <= 1.0
    # at the minimum time the effort is near the bang-bang one, T * 1^2
    assert 0.8 * t_min <= at.effort <= t_min


def test_terminal_control_riccati_matches_the_gramian_closed_form(di):
    """Q = 0: the final deviation is (I + W_c(T) R^-1 H)^-1 times the free one, W_c the
    controllability Gramian [[T^3/3, T^2/2], [T^2/2, T]] of the double integrator."""
    T, h = 4.0, 10.0
    W = np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
    expected = np.linalg.solve(np.eye(2) + W * h, np.array([-1.0, 0.0]))
    run = waypoint.terminal_control(di, [1.0, 0.0], T, Q=0, R=1, H=h, dt=0.005, limits=(-50, 50),
                                    method="riccati")
    # sampling the continuous law at dt costs O(dt): 5e-4 of the 1 ft initial deviation
    np.testing.assert_allclose(run.x[-1] - [1.0, 0.0], expected, atol=5e-4)


def test_terminal_control_bounded_with_a_wide_box_is_the_least_squares_optimum(di):
    T, h = 4.0, 10.0
    steps = int(round(T / DT))
    run = waypoint.terminal_control(di, [1.0, 0.0], T, Q=0, R=1, H=h, limits=(-50, 50))
    _, G = _lifted(di, steps)
    # min 1/2 h |G u - b|^2 + 1/2 dt |u|^2
    u = np.linalg.solve(h * G.T @ G + DT * np.eye(steps), h * G.T @ np.array([1.0, 0.0]))
    np.testing.assert_allclose(run.u[:, 0], u, atol=1e-6)


def test_terminal_miss_shrinks_with_the_terminal_weight(di):
    table = waypoint.terminal_sweep(di, [1.0, 0.0], 4.0, 0, 1, [0, 1, 10, 100, 1000], limits=(-1, 1))
    for method in waypoint.TERMINAL_METHODS:
        assert np.all(np.diff(table[f"{method}_miss"].to_numpy()) < 0)
    assert table.loc[0.0, "bounded_miss"] == pytest.approx(1.0)
    assert table.loc[1000.0, "bounded_miss"] < 1e-3


def test_bounded_terminal_control_cannot_beat_the_minimum_time(north):
    """In 8 s (less than the 11.1 s minimum time) no terminal weight brings the R-50 within
    tolerance; in 15 s the largest weight does."""
    Qz, R = waypoint.paper_weights(r50("hover"), eta=5, Q=1, R=1)
    short = waypoint.terminal_sweep(r50("hover"), north, 8.0, Qz, R, [1, 1e4], methods=("bounded",))
    assert (short["bounded_scaled"] > 1.0).all()
    best = waypoint.reach(waypoint.terminal_problem(r50("hover"), north), 160)[0]
    assert short["bounded_scaled"].min() >= 0.95 * best
    longer = waypoint.terminal_sweep(r50("hover"), north, 15.0, 0, R, [1, 100, 1e4], methods=("bounded",))
    assert np.all(np.diff(longer["bounded_scaled"].to_numpy()) < 0)
    assert longer["bounded_scaled"].iloc[-1] <= 1.0


def test_paper_weights_are_the_augmented_weights_of_eq_44():
    Qz, R = waypoint.paper_weights(r50("hover"), eta=5, Q=2, R=3)
    assert Qz[0, 0] == pytest.approx(50) and Qz[3, 3] == pytest.approx(2)
    assert np.allclose(R, 3 * np.eye(4)) and np.count_nonzero(Qz - np.diag(np.diag(Qz))) == 0


@pytest.mark.parametrize("call, match", [
    (lambda p: waypoint.minimum_effort(p, [1.0, 0.0], -1.0, limits=(-1, 1)), "t_f"),
    (lambda p: waypoint.minimum_effort(p, [1.0, 0.0], 1.03, limits=(-1, 1)), "t_f"),
    (lambda p: waypoint.minimum_effort(p, [np.nan, 0.0], 1.0, limits=(-1, 1)), "target"),
    (lambda p: waypoint.effort_curve(p, [1.0, 0.0], [], limits=(-1, 1)), "times"),
    (lambda p: waypoint.terminal_control(p, [1.0, 0.0], 1.0, 0, 1, 1, limits=(-1, 1), method="x"),
     "method"),
    (lambda p: waypoint.terminal_control(p, [1.0, 0.0], 1.0, 0, 1, -1, limits=(-1, 1)), "H"),
    (lambda p: waypoint.terminal_sweep(p, [1.0, 0.0], 1.0, 0, 1, [-1], limits=(-1, 1)), "weights"),
    (lambda p: waypoint.paper_weights(p, 5, 1, 1), "plant"),
])
def test_bad_input_is_refused_naming_the_argument(di, call, match):
    with pytest.raises(ValueError, match=match):
        call(di)


def test_arrival_time_is_the_last_entry_into_the_ball():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    path = [[0, 0, 0], [0.95, 0, 0], [1.5, 0, 0], [1.05, 0, 0], [1.0, 0, 0]]
    assert waypoint.arrival_time(t, path, [1, 0, 0], 0.1) == 3.0
    assert np.isnan(waypoint.arrival_time(t, path, [5, 0, 0], 0.1))
    with pytest.raises(ValueError, match="within"):
        waypoint.arrival_time(t, path, [1, 0, 0], 0.0)


def test_case3_to_the_waypoint_arrives_after_the_minimum_time(north):
    """The paper's Case 3 bounded optimum to the same waypoint is no faster than the minimum
    time, and its input energy is more than the least effort in the time it takes."""
    from r50lib.tracking import design
    case3 = bounded.to_waypoint(design(r50("hover"), eta=5, Q=1, R=1), [100.0, 0.0, 0.0], duration=24.0)
    arrive = waypoint.arrival_time(case3.t, case3.position, [100.0, 0.0, 0.0], 0.01)
    assert 11.1 < arrive < 24.0
    least = waypoint.minimum_effort(r50("hover"), north, float(np.ceil(arrive / DT) * DT))
    assert least.effort < np.sum(case3.u ** 2) * DT
