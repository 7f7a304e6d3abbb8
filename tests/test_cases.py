"""Tests of r50lib.cases: the paper's four cases and the method registry."""

import numpy as np
import pandas as pd
import pytest

from r50lib import cases, metrics
from r50lib.cases import METHODS, Method, case_methods, load_cases, run_case
from r50lib.simulation import simulate, spectral_radius
from r50lib.trajectories import Reference


def test_the_four_cases_of_section_4():
    got = load_cases()
    assert sorted(got) == [1, 2, 3, 4]
    for n in (1, 2):
        assert (got[n].eta, got[n].q, got[n].r, got[n].bounded) == (0.01, 0.01, 0.01, False)
    for n in (3, 4):
        assert (got[n].eta, got[n].q, got[n].r, got[n].bounded) == (5.0, 1.0, 1.0, True)
    assert [got[n].trajectory for n in (1, 2, 3, 4)] == ["rectangle", "rectangle_circle"] * 2
    assert [got[n].figures for n in (1, 2, 3, 4)] == [(2, 3, 4), (5, 6, 7), (8, 9, 10),
                                                      (11, 12, 13)]
    assert got[3].weights == "eta = 5, Q = I17, R = I4"      # as the paper's captions write it
    assert got[1].weights == "eta = 0.01, Q = 0.01 I17, R = 0.01 I4"
    assert isinstance(got[2].reference(), Reference)


def test_registry_order_puts_the_paper_method_first(monkeypatch):
    got = load_cases()
    assert case_methods(got[1]) == ("lqr",)
    assert case_methods(got[3]) == ("optimal", "saturated", "mpc", "lqr")
    # adding a method is one entry
    extra = Method("plain LQR again", lambda d, r, dt, lim: simulate(d, r, dt), bounded=False)
    monkeypatch.setattr(cases, "METHODS", {**cases.METHODS, "again": extra})
    assert case_methods(got[3]) == ("optimal", "saturated", "mpc", "lqr", "again")
    assert case_methods(got[1]) == ("lqr", "again")


def _write(tmp_path, frame):
    path = tmp_path / "cases.csv"
    frame.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("column, value, match", [
    ("trajectory", "spiral", "trajectory"), ("bounded", "yes", "bounded"),
    ("eta", -1.0, "eta"), ("q", np.nan, "q"),
])
def test_load_cases_rejects_bad_rows(tmp_path, column, value, match):
    frame = pd.read_csv(cases.DATA_DIR / "cases.csv", dtype=str)
    frame.loc[0, column] = str(value)
    with pytest.raises(ValueError, match=match):
        load_cases(_write(tmp_path, frame))


def test_load_cases_rejects_missing_columns_and_duplicates(tmp_path):
    frame = pd.read_csv(cases.DATA_DIR / "cases.csv")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['eta'\]"):
        load_cases(_write(tmp_path, frame.drop(columns="eta")))
    with pytest.raises(ValueError, match="appears twice"):
        load_cases(_write(tmp_path, pd.concat([frame, frame.iloc[:1]])))
    with pytest.raises(ValueError, match="no such file"):
        load_cases(tmp_path / "none.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(ValueError, match="empty.csv': the file is empty; it must be a table of "
                                         "cases with the columns"):
        load_cases(tmp_path / "empty.csv")
    (tmp_path / "garbage.csv").write_text('case,eta\n1,2\n"3,4\n')
    with pytest.raises(ValueError, match="garbage.csv' is not a readable CSV table"):
        load_cases(tmp_path / "garbage.csv")
    with pytest.raises(ValueError, match="garbage.csv' is not a readable CSV table .*; it must be "
                                         "the paper's Table 2"):
        cases.paper_table2(tmp_path / "garbage.csv")


def test_run_case_rejects():
    case = load_cases()[1]
    with pytest.raises(ValueError, match="methods"):
        run_case(case, 0.01, methods=("dynamic programming",))
    with pytest.raises(ValueError, match="methods must be a sequence of names like "
                                         r"\['optimal', 'saturated'\], got the string 'lqr'"):
        run_case(case, 0.01, methods="lqr")
    with pytest.raises(ValueError, match="dt"):
        run_case(case, 0.0)
    with pytest.raises(TypeError, match="^case must be a Case"):
        run_case(1, 0.01)
    with pytest.raises(TypeError, match="^progress must be a callable"):
        run_case(case, 0.01, progress=True)


def test_run_case_passes_progress_to_the_stepwise_methods_only(monkeypatch):
    seen = {}

    def stepwise(design, reference, dt, limits, progress=None):
        progress(1, 1)
        return METHODS["lqr"].fly(design, reference, dt, limits)

    monkeypatch.setitem(METHODS, "mpc", Method("stepwise", stepwise, bounded=True, stepwise=True))
    assert not METHODS["lqr"].stepwise
    run_case(load_cases()[3], 0.05, methods=("mpc", "lqr"),
             progress=lambda done, total: seen.setdefault("calls", []).append((done, total)))
    assert seen["calls"] == [(1, 1)]


def test_case_rows_have_the_measures_and_when_a_run_diverged():
    got = load_cases()
    runs = run_case(got[3], 0.025, methods=("saturated", "lqr"))
    rows = cases.case_rows(got[3], runs)
    assert list(rows.columns) == list(cases.ROW_COLUMNS)
    assert rows["method"].tolist() == [cases.METHODS[k].label for k in ("saturated", "lqr")]
    sat, lqr = rows.iloc[0], rows.iloc[1]
    # the saturated law diverges: no measures (not 1e57), stable False, and when
    assert runs["saturated"].diverged and not sat["stable"]
    assert rows.loc[0, list(metrics.SUMMARY_COLUMNS[:-1])].isna().all()
    assert sat["diverged_at"] == runs["saturated"].divergence_time > 0
    assert lqr["stable"] and np.isnan(lqr["diverged_at"]) and lqr["dt"] == 0.025
    np.testing.assert_allclose(rows.loc[1, list(metrics.MSE_COLUMNS)].to_numpy(float),
                               runs["lqr"].mse().to_numpy())
    with pytest.raises(TypeError, match=r"^runs\['lqr'\] must be a Run"):
        cases.case_rows(got[3], {"lqr": rows})


def test_the_paper_method_of_each_case():
    got = load_cases()
    assert [cases.paper_method(got[n]) for n in (1, 2, 3, 4)] == ["lqr", "lqr", "optimal",
                                                                  "optimal"]
    with pytest.raises(TypeError, match="^case must be a Case"):
        cases.paper_method("Case 1")


def test_memory_estimate_from_the_array_sizes():
    got = load_cases()
    methods = {1: ("lqr",), 3: ("optimal", "mpc")}
    samples = {n: got[n].reference().samples(0.01) for n in (1, 3)}
    mpc_samples = got[3].reference().samples(cases.MPC_MIN_DT)      # mpc's coarser grid
    expected = 8 * (samples[1] * (cases.METHODS["lqr"].floats_per_sample
                                  + cases.FIGURE_FLOATS_PER_SAMPLE)
                    + samples[3] * (cases.METHODS["optimal"].floats_per_sample
                                    + cases.FIGURE_FLOATS_PER_SAMPLE)
                    + mpc_samples * cases.METHODS["mpc"].floats_per_sample)
    assert cases.memory_estimate(got, methods, 0.01) == pytest.approx(expected)
    assert samples[1] == 12501                        # 125 s at 100 Hz
    assert cases.memory_estimate(got, methods, 0.001) > 9 * cases.memory_estimate(got, methods,
                                                                                   0.01)
    assert cases.memory_estimate(got, methods, 1e-320) == float("inf")


def test_case3_bounded_optimum_beats_case1_tenfold_in_the_frame_it_tracks():
    # The paper's claim for the bounded Cases 3-4 (Table 2: position MSE far below Case 1's,
    # inputs within eqs. 45-48), measured where the controller measures it (eqs. 38-39):
    # the bounded optimum of Case 3 stays inside every limit with position MSE at least
    # ten times below Case 1's (docs/NOTES.md section 5). (In the local frame of eq. 58
    # and on the inertial path this fails: the heading swings far from zero; see
    # notebook 06.)
    got = load_cases()
    case1 = run_case(got[1], 0.025)["lqr"]
    case3 = run_case(got[3], 0.05, methods=("optimal",))["optimal"]
    ratio = case1.mse("body")[["N", "E", "A"]] / case3.mse("body")[["N", "E", "A"]]
    assert (ratio >= 10).all()
    assert np.all(case3.u >= case3.lower - 1e-12) and np.all(case3.u <= case3.upper + 1e-12)
    assert case3.stable


def test_result_columns_come_from_the_metrics():
    assert cases.ROW_COLUMNS == ("case", "method", *metrics.SUMMARY_COLUMNS, "diverged_at", "dt")


def test_figure_titles():
    case = load_cases()[3]
    assert case.figure_title("velocity") == ("Fig. 9 (r50lib): " + case.captions[1]
                                             + ", eta = 5, Q = I17, R = I4")
    assert case.figure_title("control", "note").endswith(", eta = 5, Q = I17, R = I4\nnote")
    with pytest.raises(ValueError, match="^kind"):
        case.figure_title("attitude")


@pytest.mark.parametrize("dt", [0.0, -0.01, 0.1 + 1e-9, float("nan")])
def test_sample_period_rejects(dt):
    with pytest.raises(ValueError, match="^dt"):
        cases.sample_period(dt)
    assert cases.sample_period(0.1) == 0.1



def test_the_sampled_loops_lose_stability_where_documented():
    # cases' docstring: above about 0.031 s (Cases 3-4) and 0.033 s (Cases 1-2); every
    # allowed dt still flies, a diverging loop being a result (tests/test_reproduce.py)
    got = load_cases()
    for number, stable_at, unstable_at in ((1, 0.033, 0.034), (3, 0.030, 0.031)):
        design = got[number].design()
        assert spectral_radius(design, stable_at) < 1.0 < spectral_radius(design, unstable_at)


@pytest.mark.parametrize("wrong", [None, pd.DataFrame({"bounded": [True]})])
def test_functions_of_a_case_refuse_what_is_not_a_case(wrong):
    for function in (cases.case_methods, cases.paper_method):
        with pytest.raises(TypeError, match="^case must be a Case"):
            function(wrong)
    with pytest.raises(TypeError, match="^cases must be a mapping"):
        cases.memory_estimate(wrong, {}, 0.01)
