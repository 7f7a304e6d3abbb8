"""Tests of the figures of the stability margins at the plant input (r50lib.plots)."""

import numpy as np
import pandas as pd
import pytest

from r50lib import margins, plots


@pytest.fixture(scope="module")
def loop():
    # x_dot = 0.5 x + u, u = -2 x: L = 2 / (s - 0.5)
    return margins.state_feedback_loop([[0.5]], [[1.0]], [[2.0]])


def test_return_difference_curves_draw_one_plus_the_margin(loop):
    omega = np.array([0.1, 1.0, 10.0])
    curve = margins.return_difference_curve(loop, 1.0, omega)
    fig = plots.return_difference_curves(omega, {"LQR": curve, "broken": curve - 2.0}, title="t")
    ax = fig.axes[0]
    lqr, broken, bound = ax.get_lines()
    np.testing.assert_allclose(lqr.get_ydata(), 1.0 + curve)
    np.testing.assert_allclose(np.abs(1 + 2 / (1j * omega - 0.5)) ** 2, 1.0 + curve)
    assert np.isnan(broken.get_ydata()).sum() == np.sum(curve - 2.0 <= -1.0)   # log axis: gaps
    assert bound.get_ydata()[0] == 1.0 and ax.get_xscale() == "log"
    assert fig.get_suptitle() == "t"


def test_nyquist_margins_draws_each_loop_and_the_disk(loop):
    sampled = margins.sampled_loop([[np.exp(0.05)]], [[(np.exp(0.05) - 1) / 0.5]], [[2.0]], 0.1)
    omega = np.geomspace(0.01, 100.0, 50)
    fig = plots.nyquist_margins({"continuous": loop, "sampled": sampled}, omega)
    ax = fig.axes[0]
    lines = ax.get_lines()
    L = 2 / (1j * omega - 0.5)
    np.testing.assert_allclose(lines[0].get_xdata(), L.real)
    np.testing.assert_allclose(lines[1].get_ydata(), -L.imag)          # the mirror image
    assert lines[2].get_xdata().size == np.sum(omega <= np.pi / 0.1)   # up to Nyquist only
    disk = ax.patches[0].get_xy()
    assert np.allclose(np.hypot(disk[:, 0] + 1, disk[:, 1]), 1.0)
    assert ax.get_aspect() == 1.0


def test_margins_sweep_draws_each_input_with_gaps_and_tops():
    rows = ["lat", "lon"]

    def table(v):
        return pd.DataFrame({"gm_down_db": [v, np.inf], "gm_up_db": [2 * v, np.nan],
                             "pm_deg": [10 * v, 50.0], "disk_gm_db": [v / 2, 3.0]},
                            index=rows)
    x = [0.01, 0.02, 0.03]
    fig = plots.margins_sweep(x, [table(v) for v in (3.0, 2.0, 1.0)], xlabel="dt (s)",
                              reference=table(4.0))
    up, down, pm, disk = fig.axes
    lat_up, lon_up = up.get_lines()[0], up.get_lines()[2]
    np.testing.assert_array_equal(lat_up.get_ydata(), [6.0, 4.0, 2.0])
    assert np.isnan(lon_up.get_ydata()).all()                          # unstable: a gap
    lon_down = down.get_lines()[2]
    assert np.all(lon_down.get_ydata() == 40.0) and down.get_ylim()[1] == 40.0 * 1.02  # inf: top
    assert pm.get_ylim()[1] == pytest.approx(1.15 * 50.0 * 1.02)      # no cap reached
    assert pm.get_lines()[-1].get_ydata()[0] == 60.0                   # the LQR's 60 deg
    assert [t.get_text() for t in fig.legends[0].get_texts()] == rows
    assert disk.get_xlabel() == "dt (s)"
