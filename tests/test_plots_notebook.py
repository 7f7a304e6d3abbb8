"""Tests of the figure helpers used by the notebook chapters (r50lib.plots, second part)."""

import numpy as np
import pandas as pd
import pytest

from r50lib import plots
from r50lib.riccati import RiccatiSolution


def _texts(ax):
    return [t.get_text() for t in ax.texts]


def test_system_matrices_annotates_every_nonzero_entry():
    A = np.array([[0.0, 1.0, -2.5], [166.0, 0.0, 0.0], [0.0, -0.0505, 0.0]])
    B = np.array([[0.0], [3.58], [0.0]])
    fig = plots.system_matrices(A, B, ["x1", "x2", "x3"], ["u1"], title="t")
    axA, axB = fig.axes
    assert sorted(_texts(axA)) == sorted(["1", "-2.5", "166", "-0.0505"])
    assert _texts(axB) == ["3.58"]
    assert axA.get_title() == "A" and axB.get_title() == "B"
    assert [t.get_text() for t in axA.get_yticklabels()] == ["x1", "x2", "x3"]
    # Zeros are left blank (masked), signs map to opposite ends of the colour scale.
    data = axA.images[0].get_array()
    assert np.ma.is_masked(data[0, 0]) or np.isnan(data[0, 0])
    assert data[1, 0] > 0 > data[0, 2]


def test_system_matrices_single_panel_and_labels():
    K = np.array([[1.0, 0.0], [0.0, -2.0]])
    fig = plots.system_matrices(K, None, ["a", "b"], [], row_names=["u", "v"], labels=("K", ""))
    assert len(fig.axes) == 1
    assert fig.axes[0].get_title() == "K"
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["u", "v"]


def test_pole_map_plots_every_pole():
    poles = {"one": np.array([-1 + 2j, -1 - 2j, 0.3]), "two": np.array([-60.0])}
    fig = plots.pole_map(poles)
    ax = fig.axes[0]
    offsets = [c.get_offsets() for c in ax.collections]
    np.testing.assert_allclose(offsets[0], [[-1, 2], [-1, -2], [0.3, 0]])
    np.testing.assert_allclose(offsets[1], [[-60, 0]])
    assert ax.get_xscale() == "symlog"


def test_riccati_convergence_distance_panel():
    t = np.array([0.0, 1.0, 2.0])
    P = np.eye(2)
    K = np.stack([P * (1 + 1e-3), P * (1 + 1e-1), np.zeros((2, 2))])
    fig = plots.riccati_convergence(RiccatiSolution(t=t, K=K), P, [(0, 0)], ["a", "b"])
    left, right = fig.axes
    np.testing.assert_allclose(left.lines[0].get_ydata(), K[:, 0, 0])
    np.testing.assert_allclose(right.lines[0].get_ydata(), [1e-3, 1e-1, 1.0])


def test_responses_one_line_per_run_and_panel():
    t = np.linspace(0, 1, 5)
    curves = {"a": np.column_stack([t, 2 * t, 3 * t, 4 * t]), "b": np.zeros((5, 4))}
    fig = plots.responses(t, curves, ["p1", "p2", "p3", "p4"], units="ft")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(fig.axes) == 6 and len(visible) == 4
    for k, ax in enumerate(visible):
        assert len(ax.lines) == 2
        np.testing.assert_allclose(ax.lines[0].get_ydata(), (k + 1) * t)
        assert ax.get_ylabel() == f"p{k + 1} (ft)"


def test_sweep_heatmaps_places_values_on_the_grid():
    table = pd.DataFrame({"eta": [1.0, 10.0, 1.0, 10.0], "q": [0.1, 0.1, 1.0, 1.0],
                          "mse": [100.0, 10.0, 1000.0, np.nan]})
    fig = plots.sweep_heatmaps(table, {"mse": "mse", "twice": 2 * table["mse"].to_numpy()})
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2
    grid = panels[0].images[0].get_array()
    assert grid[0, 0] == pytest.approx(2.0) and grid[0, 1] == pytest.approx(1.0)
    assert grid[1, 0] == pytest.approx(3.0) and np.ma.is_masked(grid[1, 1])
    assert panels[1].images[0].get_array()[0, 1] == pytest.approx(np.log10(20.0))


def test_responses_time_axis_on_the_lowest_panel_of_each_column():
    t = np.linspace(0, 1, 3)
    fig = plots.responses(t, {"a": np.zeros((3, 4))}, ["p1", "p2", "p3", "p4"])
    labelled = [k for k, ax in enumerate(fig.axes) if ax.get_xlabel() == "t (s)"]
    assert labelled == [1, 2, 3]
