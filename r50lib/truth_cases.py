"""The paper's four cases flown on the truth model: the flights and rows of ``nonlinear.csv``.

Each case of :mod:`r50lib.cases` (Section 4) is flown on the quasi-nonlinear R-50 by
three controllers (:data:`CONTROLLERS`): the paper's law as published (designed on the
cruise model), the same weights designed on the hover model, and the flight-worthy
tracker; :func:`fly_case` flies them along the feasible version of the case's
trajectory, and :func:`case_rows` turns the flights into the rows of
``nonlinear.csv`` (:data:`ROW_COLUMNS`, inertial frame), as
:func:`r50lib.cases.case_rows` does for the runs on the linear model.

The reproduce job (:mod:`r50lib.reproduce`), the benchmarks and notebook 08 fly these
same flights. How a controller is flown is :mod:`r50lib.flight`; how the paper's own
law is judged on the truth model, beside the frames of the linear model, is
:mod:`r50lib.claims`.
"""

from __future__ import annotations

import pandas as pd

from . import metrics
from ._validation import as_finite_float, as_names
from .controller import paper_law
from .flight import Flight, fly, summary
from .nonlinear import R50
from .tracker import Tracker, tracker
from .trajectories import feasible_trajectory

__all__ = ["ROW_COLUMNS", "CONTROLLERS", "fly_case", "case_rows"]

#: Columns of :func:`case_rows`: the case, what was flown, and the inertial measures.
ROW_COLUMNS = (
    "case", "method", "design_model", "trajectory", "truth_model", "frame",
    "mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a",
    "rms_n", "rms_e", "rms_a", "max_error", "max_heading_error_deg",
    "max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg",
    "saturated_fraction", "stable", "divergence_time", "dt",
)
#: Keys of :func:`fly_case`, in row order.
CONTROLLERS = ("paper_cruise", "paper_hover", "tracker")


def fly_case(case, dt=0.01, *, max_accel=1.0, heli: R50 | None = None,
             controller: Tracker | None = None, methods=CONTROLLERS,
             substeps: int | None = None) -> dict[str, Flight]:
    """One of the paper's cases flown on the truth model, by the paper's law and the tracker.

    All three fly the **feasible** version of the case's trajectory
    (:func:`r50lib.trajectories.feasible_trajectory` at ``max_accel``) on the hover
    quasi-nonlinear model, from hover at its start:

    - ``"paper_cruise"``: the paper's law as published, designed on the cruise model
      (``case.design()``), unbounded for Cases 1-2, saturated by eq. (56) for Cases 3-4
      (the bounded optimum is an open-loop plan, not a law: not flown);
    - ``"paper_hover"``: the same weights designed on the hover model, the model of the
      flight (so the difference to the first is the design model, not the frame);
    - ``"tracker"``: the flight-worthy tracker with its defaults.

    Parameters
    ----------
    case : r50lib.cases.Case
        Used through ``number``, ``trajectory``, ``bounded`` and ``design(condition)``.
    dt : float
        Sample period in s, > 0.
    max_accel : float
        Of the feasible trajectory, ft/s^2 (>= 1 for the circle of Cases 2 and 4).
    heli : R50, optional
        The truth model; default ``R50()``.
    controller : Tracker, optional
        A tracker already designed for this feasible trajectory and ``dt`` (e.g. shared
        by Cases 1 and 3); default: designed here (when ``"tracker"`` is flown).
    methods : sequence of str
        Which of :data:`CONTROLLERS` to fly (default all).
    substeps : int, optional
        RK4 steps of the truth model per sample period (:func:`r50lib.flight.fly`: at
        least :func:`r50lib.flight.min_substeps`; default that smallest number).

    Returns
    -------
    dict of str to r50lib.flight.Flight
        Keyed by ``methods``, in the order of :data:`CONTROLLERS`.
    """
    methods = as_names(methods, "methods", CONTROLLERS)
    heli = R50() if heli is None else heli
    dt = as_finite_float(dt, "dt", positive=True)
    reference = feasible_trajectory(case.trajectory, max_accel=max_accel, dt=dt)
    bounds = "saturate" if case.bounded else None
    controllers = {}
    for key in CONTROLLERS:
        if key not in methods:
            continue
        if key == "tracker":
            controllers[key] = tracker(heli, reference, dt) if controller is None else controller
        else:
            condition = key.removeprefix("paper_")
            controllers[key] = paper_law(case.design(condition), reference, dt, bounds=bounds)
    return {key: fly(heli, ctl, reference, dt, substeps=substeps)
            for key, ctl in controllers.items()}


def case_rows(case, flights: dict[str, Flight], *, max_accel=1.0) -> pd.DataFrame:
    """The rows of the flights of :func:`fly_case`, columns :data:`ROW_COLUMNS`.

    The MSE columns are Table 2's (:func:`r50lib.metrics.tracking_mse`) in the
    **inertial** frame, against the feasible reference; the other measures are those of
    :func:`r50lib.flight.summary`.
    """
    rows = []
    for fl in flights.values():
        design_model = fl.design.plant.name if fl.design is not None else "R-50 hover (nonlinear)"
        mse = metrics.tracking_mse(fl, frame="inertial").to_numpy()
        rows.append({"case": case.number, "method": fl.label, "design_model": design_model,
                     "trajectory": f"{case.trajectory}, feasible at max_accel = {max_accel:g} "
                                   f"ft/s^2",
                     "truth_model": "quasi-nonlinear R-50 (hover)", "frame": "inertial",
                     **dict(zip(ROW_COLUMNS[6:12], mse, strict=True)), **summary(fl),
                     "dt": fl.dt})
    return pd.DataFrame(rows, columns=list(ROW_COLUMNS))
