"""Tests of the figures of the concluding remarks' criteria (r50lib.plots, last section)."""

import control
import numpy as np
import pandas as pd
import pytest

from r50lib import bounded, plots
from r50lib.model import r50


@pytest.fixture(scope="module")
def hop():
    """Minimum time to hover 10 ft north: a short problem."""
    target = np.zeros(17)
    target[0] = 10.0
    return bounded.minimum_time(r50("hover"), target)


def test_minimum_time_draws_the_optimum_and_the_limits(hop):
    fig = plots.minimum_time(hop)
    axes = fig.axes
    north = axes[0]
    np.testing.assert_allclose(north.lines[0].get_ydata(), hop.x[:, 0])
    lat = axes[1]
    flat = sorted({float(ln.get_ydata()[0]) for ln in lat.lines
                   if len(ln.get_ydata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]})
    assert flat == pytest.approx([-5.0, 5.0])


def test_minimum_time_refuses_an_infeasible_search():
    di = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    sol = bounded.minimum_time(di, [100.0, 0.0], limits=(-1, 1), max_time=1.0)
    with pytest.raises(ValueError, match="feasible"):
        plots.minimum_time(sol)


def test_effort_tradeoff_draws_the_feasible_points_only():
    curve = pd.DataFrame({"feasible": [False, True, True], "effort": [np.nan, 2.0, 1.0]},
                         index=pd.Index([1.0, 2.0, 3.0], name="t_f"))
    fig = plots.effort_tradeoff(curve, t_min=2.0, others={"Case 3": (4.0, 3.0)})
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [2.0, 3.0])
    assert ax.get_yscale() == "log" and len(ax.lines) == 3


def test_terminal_miss_leaves_out_the_zero_weight():
    table = pd.DataFrame({"bounded_scaled": [1.0, 0.1, 0.01]}, index=pd.Index([0.0, 1.0, 10.0], name="h"))
    fig = plots.terminal_miss({"15 s": table, "8 s": 2 * table}, floors={"best in 8 s": 0.5},
                              tolerance=1.0)
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [1.0, 10.0])
    np.testing.assert_allclose(ax.lines[1].get_ydata(), [0.2, 0.02])
    assert len(ax.lines) == 4
