"""Control input limits of the Yamaha R-50, paper eqs. (45)-(48).

The paper gives the limits in degrees: -5 <= delta_lat <= 5, -5 <= delta_lon <= 5,
-22 <= delta_ped <= 22 and -10 <= delta_col <= 10. People type and read limits in
degrees; the code works in radians. The conversion happens once, here.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ._validation import as_finite_array
from .model import INPUT_NAMES

__all__ = ["PAPER_LIMITS_DEG", "to_radians", "to_bounds"]

#: Symmetric half-widths of eqs. (45)-(48), in degrees, in the order of INPUT_NAMES.
PAPER_LIMITS_DEG: dict[str, float] = {
    "delta_lat": 5.0,
    "delta_lon": 5.0,
    "delta_ped": 22.0,
    "delta_col": 10.0,
}


def _half_widths_deg(limits, name: str) -> np.ndarray:
    if limits is None:
        limits = PAPER_LIMITS_DEG
    if isinstance(limits, Mapping):
        unknown = set(limits) - set(INPUT_NAMES)
        if unknown:
            raise ValueError(f"{name} has unknown inputs {sorted(unknown)}; "
                             f"valid names are {list(INPUT_NAMES)}")
        missing = [k for k in INPUT_NAMES if k not in limits]
        if missing:
            raise ValueError(f"{name} is missing limits for {missing}")
        limits = [limits[k] for k in INPUT_NAMES]
    deg = as_finite_array(limits, name, shape=(len(INPUT_NAMES),))
    if np.any(deg <= 0):
        raise ValueError(f"{name} must be > 0 degrees for every input, got {deg.tolist()}")
    return deg


def to_radians(limits=None) -> np.ndarray:
    """Symmetric limits M_i of eq. (56) in radians.

    Parameters
    ----------
    limits : None, mapping or sequence of 4 floats
        Half-widths in **degrees**: ``None`` for the paper's eqs. (45)-(48), a mapping
        from input name to degrees, or four numbers in the order of
        :data:`r50lib.model.INPUT_NAMES`.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Positive half-widths in radians.
    """
    return np.deg2rad(_half_widths_deg(limits, "limits"))


def to_bounds(limits=None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper input bounds ``-M^- <= u <= M^+`` of eq. (56), in radians.

    Parameters
    ----------
    limits : None, mapping, sequence of 4 floats, or pair of sequences
        Everything :func:`to_radians` accepts (symmetric bounds), or a pair
        ``(lower, upper)`` of four-element sequences in degrees for asymmetric
        bounds, with ``lower < upper`` element-wise.

    Returns
    -------
    (lower, upper) : tuple of numpy.ndarray, each shape (4,), in radians
    """
    if (not isinstance(limits, Mapping) and limits is not None
            and np.ndim(limits) == 2):
        pair = as_finite_array(limits, "limits", shape=(2, len(INPUT_NAMES)))
        lower, upper = pair
        if np.any(lower >= upper):
            raise ValueError("limits (lower, upper) must have lower < upper for every input, "
                             f"got lower={lower.tolist()}, upper={upper.tolist()}")
        return np.deg2rad(lower), np.deg2rad(upper)
    half = to_radians(limits)
    return -half, half
