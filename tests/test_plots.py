"""Tests of r50lib.plots: each figure kind draws what it says."""

import dataclasses
import io

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from r50lib import model, plots, tracking, trajectories
from r50lib.simulation import Simulation, simulate


@pytest.fixture(scope="module")
def sim(case3):
    ref = trajectories.from_waypoints([(30, 10, 5)], 10, 0.1, hold=1)
    return simulate(case3, ref, 0.01)


def _legend_texts(fig):
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def test_trajectory_has_3d_and_plan_view(sim):
    fig = plots.trajectory(sim, title="Fig. 2")
    assert isinstance(fig, Figure)
    assert [ax.name for ax in fig.axes] == ["3d", "rectilinear"]
    plan = fig.axes[1]
    ref_line, tracked, physical, local = plan.get_lines()[:4]
    np.testing.assert_array_equal(ref_line.get_xdata(), sim.reference.position[:, 1])
    # the solid curve, the one to compare with the paper's, is what the controller tracks
    assert tracked.get_linestyle() == "-" and ref_line.get_linestyle() == "--"
    np.testing.assert_array_equal(tracked.get_xdata(), sim.position[:, 1])
    np.testing.assert_array_equal(tracked.get_ydata(), sim.position[:, 0])
    np.testing.assert_array_equal(physical.get_ydata(), sim.inertial_position[:, 0])
    np.testing.assert_array_equal(local.get_ydata(), sim.local_position[:, 0])
    assert tracked.get_label() == "tracked position, body-integrated (what the controller sees)"
    assert physical.get_label().startswith("physical flight path")
    assert fig.get_suptitle() == "Fig. 2"
    # the legend is outside the axes, below them: it covers no curve
    assert not plan.get_legend() and len(fig.legends) == 1
    assert "reference" in _legend_texts(fig)
    # ref, tracked, start
    assert len(plots.trajectory(sim, local=False, inertial=False).axes[1].get_lines()) == 3


def test_trajectory_says_why_the_physical_path_leaves_the_tracked_one(case3):
    # a 90 deg right turn of the heading: the body-integrated and physical paths part
    ref = trajectories.from_waypoints([(30, 0, 0)], 10, 0.1, hold=1)
    n = ref.t.size
    z = np.zeros((n, 17))
    z[:, 3] = 10.0                                           # u = 10 ft/s
    z[:, 0] = 10.0 * ref.t                                   # x_pos
    z[:, 3 + model.STATE_NAMES.index("psi")] = np.pi / 2     # nose east
    turned = Simulation.from_states(case3, ref, z, np.zeros((n - 1, 4)))
    note = plots.trajectory(turned).legends[0].get_title().get_text()
    assert note.startswith("The physical path leaves the tracked one because the heading "
                           "swings up to 90 deg")
    straight = Simulation.from_states(case3, ref, z * np.r_[np.ones(16), 0.0],
                                      np.zeros((n - 1, 4)))
    assert plots.trajectory(straight).legends[0].get_title().get_text() == ""


def test_velocity_panels(sim):
    fig = plots.velocity(sim)
    assert [ax.get_ylabel() for ax in fig.axes] == ["V_N (ft/s)", "V_E (ft/s)", "V_A (ft/s)"]
    w = sim.x[:, model.STATE_NAMES.index("w")]
    tracked, physical = fig.axes[2].get_lines()[1:3]
    np.testing.assert_array_equal(tracked.get_ydata(), -w)   # climb = -w
    np.testing.assert_array_equal(physical.get_ydata(), sim.local_velocity[:, 2])
    assert tracked.get_label().startswith("tracked velocity") and not fig.axes[0].get_legend()


def test_controls_in_degrees_with_limits(sim):
    fig = plots.controls(sim)
    assert len(fig.axes) == 4
    for ax, limit, k in zip(fig.axes, (5, 5, 22, 10), range(4), strict=True):
        assert ax.get_ylabel().endswith("(deg)")
        levels = sorted(line.get_ydata()[0] for line in ax.get_lines()[1:3])
        np.testing.assert_allclose(levels, [-limit, limit])
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.rad2deg(sim.u[:, k]))
    assert "limit (eqs. 45-48)" in _legend_texts(fig)


@pytest.mark.parametrize("dt", [0.04, 0.05, 0.1])
def test_every_figure_of_a_diverging_run_draws(case1, dt):
    # reproduce --dt 0.04 / 0.05 / 0.1 used to fail inside matplotlib ("Singular matrix",
    # "arange: cannot compute length") on the inf inputs of the diverged Case 1 loop
    bad = simulate(case1, trajectories.paper_trajectory("rectangle"), dt)
    assert bad.diverged
    for draw in (plots.trajectory, plots.velocity, plots.controls):
        draw(bad, title="diverged").savefig(io.BytesIO(), format="png")
    fig = plots.controls(bad)
    assert fig.axes[0].get_title().startswith("the inputs: leaves the plot at t = ")
    assert len(fig.axes[0].get_lines()[0].get_xdata()) < bad.t.size


def test_diverging_run_is_cut_where_it_leaves_the_view(case3):
    ref = trajectories.from_waypoints([(30, 10, 5)], 10, 0.1, hold=1)
    bad = simulate(case3, ref, 0.05)            # sampled-data unstable at 20 Hz
    assert not bad.stable
    fig = plots.velocity(bad)
    flown = fig.axes[0].get_lines()[1]
    assert len(flown.get_xdata()) < bad.t.size
    assert "diverges" in fig.axes[0].get_title()


@pytest.mark.parametrize("draw", [plots.trajectory, plots.velocity, plots.controls])
@pytest.mark.parametrize("wrong", [None, pd.DataFrame({"t": [0.0, 1.0]})])
def test_figures_of_a_run_refuse_what_is_not_a_run(draw, wrong):
    with pytest.raises(TypeError, match="^sim must be a Run"):
        draw(wrong)


def _table2():
    rows = [{"case": 1, "source": "paper", "frame": "local", "mse_vx": 19.8, "mse_vy": 20.2,
             "mse_vz": 3.0, "mse_n": 148.0, "mse_e": 2043.0, "mse_a": 771.0}]
    for k, frame in enumerate(("body", "local")):
        rows.append({"case": 1, "source": "r50lib", "frame": frame,
                     **{c: 10.0 ** (k + i) for i, c in enumerate(
                         ("mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a"))}})
    rows.append({"case": 2, "source": "r50lib", "frame": "body", "mse_vx": 1.0, "mse_vy": 1.0,
                 "mse_vz": 1.0, "mse_n": 1.0, "mse_e": 1.0, "mse_a": float("nan")})
    return pd.DataFrame(rows)


def test_table2_bars_on_a_log_scale():
    fig = plots.table2(_table2(), frames={"body": "body-integrated", "local": "eq. 58"})
    (ax,) = fig.axes                       # one panel: only Case 1 has a paper row
    assert ax.get_yscale() == "log" and ax.get_title() == "Case 1"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["V_N", "V_E", "V_A", "N", "E", "A"]
    paper, body, local = ax.containers
    np.testing.assert_array_equal([b.get_height() for b in paper], [19.8, 20.2, 3, 148, 2043, 771])
    np.testing.assert_array_equal([b.get_height() for b in local], 10.0 ** np.arange(1, 7))
    assert _legend_texts(fig) == ["paper (Table 2)", "ours, body-integrated", "ours, eq. 58"]
    with pytest.raises(ValueError, match="no paper row"):
        plots.table2(_table2().query("source != 'paper'"))


def _sweep_table():
    return pd.DataFrame({
        "eta": [0.01, 5.0, 1.0, 1.0, 2.0],
        "q": [0.01, 1.0, 1.0, 1.0, 1.0],
        "r": [0.01, 1.0, 0.1, 1.0, 1.0],
        "energy": [0.01, 10.0, 1.0, 2.0, 3.0],
        "mse_n": [100.0, 5.0, 20.0, 30.0, 1.0],
        "mse_e": 0.0,
        "mse_a": 0.0,
        "stable": [True, True, True, True, False],
    })


def test_pareto_figure_draws_the_front_and_the_paper_weights():
    table = _sweep_table()
    fig = plots.pareto(table, title="t")
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    front = lines["Pareto front"]
    np.testing.assert_array_equal(front.get_xdata(), [0.01, 1.0, 10.0])
    np.testing.assert_array_equal(front.get_ydata(), [100.0, 20.0, 5.0])
    np.testing.assert_array_equal(lines["paper's Cases 1-2 weights, unbounded LQR"].get_xdata(),
                                  [0.01])
    star = "paper's Cases 3-4 weights, unbounded LQR (the paper: bounded optimum)"
    np.testing.assert_array_equal(lines[star].get_ydata(), [5.0])
    assert ax.collections[0].get_offsets().shape == (4, 2)  # the unstable row is left out
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert ax.get_xlabel() == "control energy sum u'u dt (rad$^2$ s)"
    assert ax.get_ylabel() == "position MSE N + E + A (ft$^2$), local frame (eq. 58)"
    clipped = {line.get_label() for line in plots.pareto(table, law="saturated LQR").axes[0].get_lines()}
    assert "paper's Cases 1-2 weights, saturated LQR (the paper: unbounded LQR)" in clipped


def test_pareto_figure_needs_a_stable_design():
    table = _sweep_table().assign(stable=False)
    with pytest.raises(ValueError, match="no stable design"):
        plots.pareto(table)
    with pytest.raises(ValueError, match="^y must name"):
        plots.pareto(_sweep_table(), y="mse_q")


def test_flight_comparison_draws_the_inertial_flight():
    from r50lib import controller, flight
    from r50lib.nonlinear import R50

    ref = trajectories.from_waypoints([(10, 5, 2)], 2.0, 0.01, hold=1.0, max_accel=1.0)
    law = controller.paper_law(tracking.design(model.r50("hover"), 1.0, 1.0, 1.0), ref)
    fl = flight.fly(R50(), law, ref)
    fig = plots.flight_comparison({"paper": fl, "again": fl}, title="t")
    plan, alt, head, err = fig.axes
    np.testing.assert_array_equal(plan.get_lines()[1].get_xdata(), fl.inertial_position[:, 1])
    np.testing.assert_array_equal(alt.get_lines()[1].get_ydata(), fl.inertial_position[:, 2])
    np.testing.assert_allclose(head.get_lines()[0].get_ydata(), np.rad2deg(fl.heading_error))
    assert err.get_yscale() == "log" and plan.get_xlabel() == "E (ft)"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["reference", "paper", "again"]
    zoomed = plots.flight_comparison({"paper": fl}, plan_limits=(2.0, 6.0, 5.0, 11.0)).axes[0]
    assert zoomed.get_xlim() == (2.0, 6.0) and zoomed.get_ylim() == (5.0, 11.0)
    assert zoomed.get_title().splitlines()[1] == "zoomed in"
    with pytest.raises(ValueError, match="plan_limits must be four finite numbers"):
        plots.flight_comparison({"paper": fl}, plan_limits=(6.0, 2.0, 5.0, 11.0))
    # A flight that sinks out of the altitude panel but stays in the plan view: the note
    # names the panel it leaves, and the plan view still draws the whole path.
    states = fl.states.copy()
    states[-100:, -1] = 60.0                         # D: 60 ft below the start (the view: 50 ft)
    sinking = dataclasses.replace(fl, states=states)
    plan, alt, head, err = plots.flight_comparison({"sinks": sinking}).axes
    assert plan.get_title().splitlines()[1].startswith("sinks: leaves the altitude panel at t = ")
    assert plan.get_lines()[1].get_xdata().size == states.shape[0]
    assert alt.get_lines()[1].get_ydata().size == states.shape[0] - 100
    # its heading up to where it leaves the neighbourhood, its error whole
    assert head.get_lines()[0].get_ydata().size == states.shape[0] - 100
    assert err.get_lines()[0].get_ydata().size == states.shape[0]
    # More than 100 ft off, a flight is lost: path, altitude and heading end there.
    states[-100:, -1] = 1000.0
    lost = dataclasses.replace(fl, states=states)
    plan, alt, head, err = plots.flight_comparison({"sinks": lost}).axes
    assert plan.get_title().splitlines()[1] == (f"sinks: lost (more than 100 ft off) at t = "
                                                f"{fl.t[-100]:.1f} s")
    assert [line.get_xdata().size for line in (plan.get_lines()[1], alt.get_lines()[1],
                                               head.get_lines()[0])] == [states.shape[0] - 100] * 3
    assert err.get_lines()[0].get_ydata().size == states.shape[0]


def test_speed_profiles_draw_speed_and_acceleration():
    ref = trajectories.from_waypoints([(100, 0, 0)], 10.0, 0.1, hold=0.0, max_accel=1.0)
    fig = plots.speed_profiles({"feasible": ref}, t_max=15.0)
    speed, accel = fig.axes
    keep = ref.t <= 15.0
    np.testing.assert_allclose(speed.get_lines()[0].get_ydata(), np.abs(ref.velocity[keep, 0]))
    np.testing.assert_allclose(accel.get_lines()[0].get_ydata(), np.abs(ref.acceleration[keep, 0]))


def test_responses_legend_below():
    t = np.linspace(0, 1, 5)
    fig = plots.responses(t, {"a": t, "b": 2 * t}, ["A"], units="ft", panel_size=(9.0, 3.0),
                          legend_below=True)
    assert fig.legends and fig.axes[0].get_legend() is None
    assert tuple(fig.get_size_inches()) == (9.0, 3.6)


def test_a_wrapped_heading_is_broken_where_it_wraps_not_joined():
    # 179 -> -179 deg is a wrap of 2 deg, not a swing of 358: no line is drawn across.
    t, deg = plots._broken_at_wraps(np.arange(4.0), np.array([170.0, 179.0, -179.0, -170.0]))
    np.testing.assert_array_equal(t, [0.0, 1.0, np.nan, 2.0, 3.0])
    np.testing.assert_array_equal(deg, [170.0, 179.0, np.nan, -179.0, -170.0])
    t, deg = plots._broken_at_wraps(np.arange(3.0), np.array([0.0, 90.0, -80.0]))   # no wrap
    np.testing.assert_array_equal(deg, [0.0, 90.0, -80.0])
