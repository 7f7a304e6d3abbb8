"""Tests of the figures of turbulence and of the Monte-Carlo study (r50lib.plots)."""

import numpy as np
import pandas as pd
import pytest

from r50lib import plots, robustness


@pytest.fixture(scope="module")
def table():
    """A synthetic Monte-Carlo table: 20 samples, one diverged, one without a trim."""
    rng = np.random.default_rng(0)
    n = 20
    frame = pd.DataFrame({"f_X_u": np.exp(0.2 * rng.standard_normal(n)),
                          "stable": True, "tracks": True,
                          "rms": np.geomspace(0.01, 1.0, n), "max_error": np.geomspace(0.1, 20.0, n),
                          "spectral_radius": np.full(n, 0.995), "saturated_fraction": 0.01})
    frame.loc[n - 1, ["rms", "max_error", "saturated_fraction"]] = np.nan
    frame.loc[n - 1, ["stable", "tracks"]] = False
    frame.loc[0, "spectral_radius"] = np.inf
    frame.loc[0, ["stable", "tracks"]] = False
    frame["tracks"] &= ~(frame["max_error"] > 10.0)
    return frame


def test_spectra_draw_estimates_over_the_model():
    f = np.linspace(0.0, 5.0, 11)
    est = np.column_stack([1 / (1 + f), 2 / (1 + f), 3 / (1 + f)])
    fig = plots.spectra(f, {"Welch": est}, 0.5 * est, title="t")
    assert len(fig.axes) == 3 and [ax.get_title() for ax in fig.axes] == ["u", "v", "w"]
    welch, model = fig.axes[1].get_lines()
    np.testing.assert_array_equal(welch.get_xdata(), f[1:])          # f = 0 left out (log axes)
    np.testing.assert_array_equal(welch.get_ydata(), est[1:, 1])
    np.testing.assert_array_equal(model.get_ydata(), 0.5 * est[1:, 1])
    assert fig.get_suptitle() == "t"


def test_robustness_histograms_count_what_they_do_not_draw(table):
    fig = plots.robustness_histograms(table, nominal=0.02, track_bound=10.0, title="study")
    rms_ax, err_ax, rad_ax, sat_ax = fig.axes
    assert rms_ax.get_title() == "20 samples; 1 diverged (not drawn)"
    assert rms_ax.get_xscale() == "log"                      # 0.01 .. 0.95 ft: two decades
    assert sum(p.get_height() for p in rms_ax.patches) == 19
    cdf = err_ax.get_lines()[0]
    assert cdf.get_ydata()[-1] == pytest.approx(19 / 20)    # the diverged flight is missing
    assert "track bound 10 ft: 80.0 % track" in err_ax.get_legend().get_texts()[0].get_text()
    assert rad_ax.get_title().endswith("radius >= 1: 1 (no trim: 1)")
    assert sum(p.get_height() for p in rad_ax.patches) == 19
    assert sum(p.get_height() for p in sat_ax.patches) == 19


def test_robustness_vs_sigma_and_the_sensitivity_bars(table):
    quantiles = pd.DataFrame({"rms": [0.1, 0.5, np.inf]}, index=["q50", "q95", "max"])
    summaries = {0.1: robustness.Summary(10, 1.0, 1.0, quantiles * 0.5),
                 0.3: robustness.Summary(10, 0.8, 0.6, quantiles)}
    fig = plots.robustness_vs_sigma(summaries, nominal=0.05)
    err_ax, share_ax = fig.axes
    median, q95, largest, nominal = err_ax.get_lines()
    np.testing.assert_array_equal(median.get_xdata(), [10.0, 30.0])
    np.testing.assert_array_equal(q95.get_ydata(), [0.25, 0.5])
    assert largest.get_xdata().size == 0                      # infinite: left out
    np.testing.assert_array_equal(share_ax.get_lines()[1].get_ydata(), [100.0, 60.0])
    ranking = pd.DataFrame({"rho": [0.8, -0.05], "significant": [True, False]},
                           index=pd.Index(["M_a", "X_u"], name="parameter"))
    bars = plots.sensitivity_ranking(ranking).axes[0]
    labels = {t.get_position()[1]: t.get_text() for t in bars.get_yticklabels()}
    assert [labels[y] for y in sorted(labels, reverse=True)] == ["M_a", "X_u"]   # first on top
    assert [p.get_width() for p in bars.patches] == [0.8, -0.05]
