"""Tests of the figures of output feedback (r50lib.plots): the filter's error and the authority search."""

import numpy as np
import pandas as pd
import pytest

from r50lib import authority, estimation, plots
from r50lib.nonlinear import NL_STATE_NAMES, NSTATES


def test_estimation_errors_draw_the_error_in_the_readers_units():
    t = np.arange(6) * 0.01
    states = np.zeros((6, NSTATES))
    est = np.zeros((6, estimation.NFILTER))
    est[:, NL_STATE_NAMES.index("N")] = 0.5
    est[:, NL_STATE_NAMES.index("phi")] = np.deg2rad(2.0)
    posterior = np.stack([np.eye(estimation.NFILTER) * v for v in (1e-4, 4e-4)])   # period 2
    fig = plots.estimation_errors(t, states, est, posterior, names=("N", "phi"), title="kf")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == ["N (ft)", "phi (deg)"]
    np.testing.assert_allclose(visible[0].get_lines()[0].get_ydata(), 0.5)
    np.testing.assert_allclose(visible[1].get_lines()[0].get_ydata(), 2.0)
    band = visible[0].collections[0].get_paths()[0].vertices[:, 1]
    assert band.max() == pytest.approx(0.02)              # the larger phase's 1-sigma
    assert fig.get_suptitle() == "kf"


def test_error_bars_group_the_states_by_unit():
    table = pd.DataFrame({"rms": np.full(NSTATES, 0.1), "max_abs": 0.3, "predicted": 0.2},
                         index=pd.Index(NL_STATE_NAMES, name="state"))
    fig = plots.estimation_error_bars({"rtk": table, "gps": 2 * table})
    assert len(fig.axes) == 3
    ft, speed, deg = fig.axes
    assert [tick.get_text() for tick in ft.get_xticklabels()] == ["N", "E", "D"]
    heights = sorted({round(p.get_height(), 12) for p in deg.patches})
    assert heights == pytest.approx([np.rad2deg(0.1), np.rad2deg(0.2)])


def test_authority_search_marks_the_limit_found():
    trials = pd.DataFrame({"cyclic_deg": [5.0, 15.0, 10.0, 7.5], "tracks": [0.5, 1.0, 1.0, 0.97],
                           "q95_max_error": [np.inf, 1.0, 1.2, 3.0], "median_rms": 0.3})
    result = authority.Authority(limit=7.5, trials=trials, required=0.95, intensity="moderate",
                                 samples=40, tolerance=0.5)
    fig = plots.authority_search(result, title="a")
    share, err = fig.axes
    line = share.get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), [5.0, 7.5, 10.0, 15.0])
    np.testing.assert_array_equal(line.get_ydata(), [50.0, 97.0, 100.0, 100.0])
    assert err.get_lines()[0].get_ydata()[0] == pytest.approx(30.0)       # inf at the top edge
    assert any("7.5 deg" in t.get_text() for t in share.get_legend().get_texts())
    assert "95 %" in str(result) and "7.5 deg" in str(result)
