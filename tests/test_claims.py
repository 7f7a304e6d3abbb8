"""Tests of r50lib.claims: Table 2 and the paper's claims, judged per frame, on hand-built
flights whose errors are known (a constant offset d ft from a hovering reference has
MSE d^2), and the registry of frames."""

import numpy as np
import pandas as pd
import pytest

from r50lib import cases, claims, metrics
from r50lib.claims import View
from r50lib.simulation import Simulation
from r50lib.trajectories import Reference

N_SAMPLES = 41
PAPER = cases.paper_table2()


@pytest.fixture(scope="module")
def all_cases():
    return cases.load_cases()


def _hover(offset, n=N_SAMPLES, design=None, late=None, bounds=None):
    """A run hovering ``offset`` (N, E, A in ft) away from a reference at the origin;
    ``late`` replaces the offset over the last quarter of the samples."""
    ref = Reference(t=0.5 * np.arange(n), position=np.zeros((n, 3)), velocity=np.zeros((n, 3)))
    z = np.zeros((n, 17))
    z[:, :3] = np.asarray(offset, float) * [1.0, 1.0, -1.0]     # position, z down
    if late is not None:
        z[3 * n // 4:, :3] = np.asarray(late, float) * [1.0, 1.0, -1.0]
    return Simulation.from_states(design, ref, z, np.zeros((n - 1, 4)), bounds=bounds)


@pytest.fixture(scope="module")
def flown(case3):
    """Per frame key, per case: 'body' where Case 3 tracks 20x closer than Case 1 (MSE
    1/400), 'local' where it does not (1/4)."""
    def frame(offsets):
        return {n: View(_hover(d, design=case3), "body", "test") for n, d in offsets.items()}
    return {"body": frame({1: (10, 10, 10), 3: (0.5, 0.5, 0.5)}),
            "local": frame({1: (10, 10, 10), 3: (5, 5, 5)})}


def test_orders_of_magnitude_holds_only_where_the_ratio_is_below_a_tenth(flown):
    table = claims.judge(flown, PAPER).set_index("claim")
    row = table.loc["case3_vs_case1"]
    assert row["body"] == "N 0.0025, E 0.0025, A 0.0025" and row["body_holds"] is True
    assert row["local"] == "N 0.25, E 0.25, A 0.25" and row["local_holds"] is False
    assert row["verdict"] == "holds only in the body-integrated frame"
    assert row["paper"] == "N 0.0649, E 0.0142, A 0.000233 (Table 2)"   # 9.6/148, 29/2043, ...
    # equal ratios: the effect is not more pronounced for E and A
    assert table.loc["q_acts_most_on_e_and_a", "verdict"] == "does not hold"


def test_claims_that_need_a_case_not_flown_cannot_be_judged(flown):
    table = claims.judge(flown, PAPER).set_index("claim")
    row = table.loc["case4_handles_the_complex_path"]
    assert row["body"] == "Case 4 not flown" and row["body_holds"] is None
    assert row["verdict"] == "cannot be judged"


def test_table2_reproduces_within_a_factor_of_ten(case3):
    # Case 3 flown 3 ft off in N, E, A: MSE 9 ft^2 against the paper's 9.6, 29, 0.18
    flight = {3: View(_hover((3, 3, 3), design=case3), "body", "test")}
    finding = claims.CLAIMS[-1].judge(flight, PAPER)
    assert claims.CLAIMS[-1].key == "table2_case3"
    assert finding.text.endswith("N 1/1.07, E 1/3.22, A 50x the paper's")
    assert finding.holds is False                       # A is 50x the paper's
    assert finding.text.startswith("Vx 0, Vy 0, Vz 0,")   # hovering: no velocity error


def test_case1_degrading_at_the_end_in_altitude(case3):
    # 40 samples: the last quarter is samples 30-39
    rising = {1: View(_hover((2, 2, 1), n=40, design=case3, late=(2, 2, 4)), "body", "test")}
    claim = next(c for c in claims.CLAIMS if c.key == "case1_degrades_at_the_end")
    found = claim.judge(rising, PAPER)
    assert found.holds is True and found.text == "N 1, E 1, A 4"
    steady = {1: View(_hover((2, 2, 4), n=40, design=case3, late=(2, 2, 1)), "body", "test")}
    assert claim.judge(steady, PAPER).holds is False


def test_a_diverged_run_is_not_judged(case3):
    bad = _hover((1e10, 0, 0), design=case3)
    assert bad.diverged
    flight = {1: View(bad, "body", "test"), 3: View(_hover((1, 1, 1), design=case3), "body",
                                                         "test")}
    found = claims.CLAIMS[0].judge(flight, PAPER)
    assert found == claims.Finding("Case 1 diverged at t = 0.0 s", None)
    assert np.isnan(flight[1].mse()).all()


@pytest.mark.parametrize("holds, expected", [
    ({"body": True, "local": True, "inertial": True}, "holds"),
    ({"body": False, "local": False, "inertial": False}, "does not hold"),
    ({"body": True, "local": False, "inertial": True},
     "holds only in the body-integrated and inertial frames"),
    ({"body": None, "local": None, "inertial": None}, "cannot be judged"),
    ({"body": True, "local": None, "inertial": None},
     "holds (cannot be judged in the local (eq. 58) and inertial frames)"),
])
def test_verdict(holds, expected):
    assert claims.verdict(holds) == expected


def test_verdict_names_the_truth_model_as_a_plant_and_what_holds_by_construction():
    why = {"truth": "the saturated LQR clips every input to its limit"}
    assert claims.verdict({"body": False, "truth": True}) == (
        "holds only on the truth model, inertial frame")
    assert claims.verdict({"body": True, "inertial": True, "truth": True}, why) == (
        "holds (on the truth model, inertial frame: by construction, the saturated LQR clips "
        "every input to its limit)")
    assert claims.verdict({"body": True, "local": None, "truth": None}) == (
        "holds (cannot be judged in the local (eq. 58) frame and on the truth model, inertial "
        "frame)")


def test_inputs_within_limits_on_a_saturated_law_say_they_hold_by_construction(case3):
    clipped = _hover((1, 0, 0), design=case3, bounds="saturate")
    found = claims.CLAIMS[2].judge({3: View(clipped, "inertial", "test"),
                                    4: View(clipped, "inertial", "test")}, PAPER)
    assert found.holds and found.by_construction.startswith("the saturated LQR clips")
    assert "by construction" in found.text
    plain = claims.CLAIMS[2].judge({3: View(_hover((1, 0, 0), design=case3), "body", "test"),
                                    4: View(_hover((1, 0, 0), design=case3), "body", "test")},
                                   PAPER)
    assert plain.holds and plain.by_construction == "" and "construction" not in plain.text


def test_claim_lines_give_the_verdict_then_the_figures_per_frame(flown):
    lines = claims.claim_lines(claims.judge(flown, PAPER))
    assert lines[0] == ("1. Case 3 tracks with orders of magnitude lower MSE than Case 1 in N, "
                        "E and A (each at most 0.1 of Case 1's): holds only in the "
                        "body-integrated frame")
    assert lines[1:5] == ["     Case 3 / Case 1 position MSE:",
                          "       paper            N 0.0649, E 0.0142, A 0.000233 (Table 2)",
                          "       body-integrated  N 0.0025, E 0.0025, A 0.0025",
                          "       local (eq. 58)   N 0.25, E 0.25, A 0.25"]
    assert len(lines) == 5 * len(claims.CLAIMS)


def test_flights_take_the_paper_method_and_table2_every_frame(all_cases, case3):
    runs = {1: {"lqr": _hover((10, 0, 0), design=case3)},
            3: {"lqr": _hover((9, 0, 0), design=case3), "optimal": _hover((1, 0, 0), design=case3)}}
    flown = claims.flights(all_cases, runs)
    assert list(flown) == list(claims.FRAMES) == ["body", "local", "inertial", "truth"]
    assert flown["local"][3].run is runs[3]["optimal"]      # the paper's method of Case 3
    assert flown["body"][3].method == cases.METHODS["optimal"].label
    table = claims.table2(flown, PAPER)
    assert list(table.columns) == list(claims.TABLE2_COLUMNS)
    assert list(zip(table["case"], table["source"], table["frame"], strict=True)) == [
        (1, "paper", "local"), (1, "r50lib", "body"), (1, "r50lib", "local"),
        (1, "r50lib", "inertial"), (1, "r50lib", "truth"),
        (3, "paper", "local"), (3, "r50lib", "body"), (3, "r50lib", "local"),
        (3, "r50lib", "inertial"), (3, "r50lib", "truth")]
    assert table["mse_n"].tolist()[1:4] == [100.0] * 3 and table["mse_n"].tolist()[6] == 1.0
    with pytest.raises(ValueError, match=r"runs\[3\] has no run of Case 3's paper method "
                                         r"'optimal'"):
        claims.flights(all_cases, {3: {"lqr": runs[3]["lqr"]}})
    with pytest.raises(TypeError, match=r"runs\[1\]\['lqr'\] must be a Run"):
        claims.flights(all_cases, {1: {"lqr": pd.DataFrame()}})


def test_the_truth_flights_may_be_flown_elsewhere(all_cases, case3):
    runs = {1: {"lqr": _hover((10, 0, 0), design=case3)}, 3: {"optimal": _hover((1, 0, 0), design=case3)}}
    given = {n: seen.run for n, seen in claims.flights(all_cases, runs)["truth"].items()}
    flown = claims.flights(all_cases, runs, on_truth=given)
    assert all(flown["truth"][n].run is given[n] for n in (1, 3))
    assert flown["truth"][3].method.endswith("cruise design, on the quasi-nonlinear R-50")
    with pytest.raises(ValueError, match=r"^on_truth has no flight of Case 3$"):
        claims.flights(all_cases, runs, on_truth={1: given[1]})
    shorter = {**runs, 1: {"lqr": _hover((10, 0, 0), n=N_SAMPLES - 2, design=case3)}}
    with pytest.raises(ValueError, match=r"^on_truth\[1\] flew another reference or dt"):
        claims.flights(all_cases, shorter, on_truth=given)
    with pytest.raises(TypeError, match=r"on_truth\[3\] must be a Flight"):
        claims.flights(all_cases, runs, on_truth={1: given[1], 3: runs[3]["optimal"]})


def test_adding_a_frame_is_one_entry(all_cases, case3, monkeypatch):
    # e.g. the truth-model flight: another run of the same case, seen along its path
    other = _hover((2, 0, 0), design=case3)
    extra = claims.Frame("stand-in model", "another run of the same design",
                         lambda case, sim: (other, "inertial", f"stand-in of Case {case.number}"))
    monkeypatch.setitem(claims.FRAMES, "model", extra)
    runs = {1: {"lqr": _hover((10, 0, 0), design=case3)},
            3: {"optimal": _hover((1, 0, 0), design=case3)}}
    flown = claims.flights(all_cases, runs)
    table2 = claims.table2(flown, PAPER)
    assert table2.loc[table2["frame"] == "model", "mse_n"].tolist() == [4.0, 4.0]
    assert table2.loc[table2["frame"] == "model", "method"].tolist() == ["stand-in of Case 1",
                                                                        "stand-in of Case 3"]
    judged = claims.judge(flown, PAPER)
    assert {"model", "model_holds"} <= set(judged.columns)
    assert judged.loc[0, "model"] == "N 1, E nan, A nan"    # 4 / 4; 0 / 0 in E and A
    lines = claims.claim_lines(judged)
    assert lines[7].startswith("       stand-in model ")


def test_the_measures_come_from_the_metrics(case3):
    run = _hover((3, 4, 0), design=case3)
    flight = View(run, "inertial", "test")
    np.testing.assert_array_equal(flight.mse(), metrics.tracking_mse(run, "inertial").to_numpy())
    assert flight.mse()[3:5].tolist() == [9.0, 16.0]
    assert flight.peak_over_limit() == 0.0


@pytest.mark.parametrize("call", [
    lambda: claims.flights(cases.load_cases(), None),
    lambda: claims.judge(None),
    lambda: claims.table2({"body": {1: "run"}}),
    lambda: claims.verdict(None),
    lambda: claims.claim_lines(None),
])
def test_wrong_types_are_type_errors(call):
    with pytest.raises(TypeError, match="must be"):
        call()
