"""Tests of r50lib.truth_cases: the paper's cases flown on the truth model, as rows."""

import numpy as np
import pytest

from r50lib import tracker, truth_cases
from r50lib import trajectories as tr
from r50lib.cases import load_cases
from r50lib.nonlinear import R50

HELI = R50()
#: A short feasible reference: 36 ft diagonal with a 5 ft climb at 5 ft/s, 1 ft/s^2, 3 s hover.
HOP = tr.from_waypoints([(30.0, 20.0, 5.0)], 5.0, 0.01, hold=3.0, max_accel=1.0)


def test_fly_case_and_its_rows():
    case = load_cases()[1]
    runs = truth_cases.fly_case(case, dt=0.05)         # coarse: the rows, not the accuracy
    assert tuple(runs) == truth_cases.CONTROLLERS
    rows = truth_cases.case_rows(case, runs)
    assert list(rows.columns) == list(truth_cases.ROW_COLUMNS) and len(rows) == 3
    assert set(rows["frame"]) == {"inertial"} and (rows["case"] == 1).all()
    assert rows["trajectory"].str.contains("rectangle, feasible at max_accel = 1").all()
    assert list(rows["design_model"][:2]) == ["R-50 cruise", "R-50 hover"]
    np.testing.assert_allclose(rows["rms_n"] ** 2, rows["mse_n"])
    assert rows["rms_n"].iloc[2] < 0.1 and not rows["rms_n"].iloc[0] < 1.0   # (NaN: diverged)
    assert runs["paper_cruise"].bounds is None                        # Case 1: unbounded
    with pytest.raises(ValueError, match="controller: its sample period"):
        truth_cases.fly_case(case, dt=0.05, controller=tracker.tracker(HELI, HOP))
    with pytest.raises(ValueError, match="methods"):
        truth_cases.fly_case(case, methods=("optimal",))
    with pytest.raises(ValueError, match="methods must be a sequence of names like "
                                         r"\['paper_cruise', 'paper_hover'\], got the string"):
        truth_cases.fly_case(case, methods="tracker")
    only = truth_cases.fly_case(case, dt=0.05, methods=("paper_hover",))
    assert tuple(only) == ("paper_hover",)
