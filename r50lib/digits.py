"""The number policy: how many digits a number keeps when a person reads it.

A computed number's last digits depend on the machine: another CPU or BLAS kernel, another
thread count or a patch release of NumPy or SciPy changes the order of floating-point
operations, and with it the last bits of an eigenvalue, a Riccati solution or the mean
square error of a flight. A well-conditioned result keeps about 12 of its 16 digits; the
flights that diverge, or that end far from where they started, keep fewer. So everything
this project shows a person (notebook outputs, the command line's report, the CSV files
of ``reproduce``, the claims) follows one rule:

- a derived quantity is shown to :data:`SIGNIFICANT` (4) significant digits;
- a ratio to :data:`RATIO` (3) significant digits (``"206,000,000x"``, ``"1/46.6"``);
- a residual or an error that should vanish as a bound (``"< 1e-12"``), never its digits.

Numbers that are data rather than results (the paper's Table 3 and Table 2, a parameter
file's values, the weights a user typed) are shown as given. Machine-readable result
tables that a later run reads back (the sweep's and the Monte Carlo's chunks) keep full
precision: they are data for the next computation, not text for a reader.

``tests/test_notebook_structure.py`` scans every stored notebook output and fails on a
number with more significant digits than the rule allows.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["SIGNIFICANT", "RATIO", "FORMAT", "significant", "number", "short", "column", "ratio", "bound",
           "rounded"]

#: Significant digits of a derived quantity as shown.
SIGNIFICANT = 4
#: Significant digits of a ratio as shown.
RATIO = 3
#: printf-style format of a derived number in a table or CSV file (``%g``: no trailing zeros).
FORMAT = f"%.{SIGNIFICANT}g"


def significant(x, digits: int = SIGNIFICANT):
    """``x`` rounded to ``digits`` significant digits (arrays element-wise).

    NaN, infinities and zero are returned unchanged. A Python or NumPy scalar gives a
    Python float; an array gives an array.

    >>> significant(36224.075), significant(0.000233456), significant(-2.0), significant(1e-310)
    (36220.0, 0.0002335, -2.0, 1e-310)
    """
    if not isinstance(digits, int | np.integer) or digits < 1:
        raise ValueError(f"digits must be an integer >= 1, got {digits!r}")
    a = np.asarray(x, dtype=float)
    # Through decimal text: the correctly rounded digits, with no overflow of a scale
    # factor for the tiniest numbers.
    out = np.array([float(f"{v:.{digits - 1}e}") if math.isfinite(v) else v for v in a.ravel()],
                   dtype=float).reshape(a.shape)
    return float(out) if out.ndim == 0 else out


def number(x: float, digits: int = SIGNIFICANT) -> str:
    """``x`` as text with ``digits`` significant digits, thousands separated, no exponent
    between 1e-4 and 1e9.

    >>> number(36224.075), number(0.0142), number(206397088.0, 3), number(2.5e-7)
    ('36,220', '0.0142', '206,000,000', '2.5e-07')
    """
    v = significant(x, digits)
    if not math.isfinite(v) or v == 0:
        return f"{v:g}"
    if 1e-4 <= abs(v) < 1e9:
        decimals = max(0, digits - 1 - math.floor(math.log10(abs(v))))
        text = f"{v:,.{decimals}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    return f"{v:.{digits}g}"


def short(x: float) -> str:
    """``x`` in :data:`FORMAT`, the shortest text with :data:`SIGNIFICANT` digits (tables).

    >>> short(36224.075), short(0.0142), short(2.5e-7)
    ('3.622e+04', '0.0142', '2.5e-07')
    """
    return FORMAT % x


def column(values, digits: int = SIGNIFICANT, missing: str = "-") -> list[str]:
    """A column of numbers as text in one format, ``digits`` significant digits each.

    Plain (:func:`number`) when every finite non-zero value lies between 1e-4 and 1e9,
    otherwise all in exponent notation, so that a reader never meets ``3.619e+04`` beside
    ``9964``. NaN is shown as ``missing``.

    >>> column([36190.4, 9964.2, 0.05677]), column([3.715e7, 0.06393, float("nan")])
    (['36,190', '9,964', '0.05677'], ['37,150,000', '0.06393', '-'])
    >>> column([2.5e-7, 120.8])
    ['2.500e-07', '1.208e+02']
    """
    a = np.asarray(values, dtype=float).ravel()
    finite = a[np.isfinite(a) & (a != 0)]
    plain = bool(np.all((np.abs(finite) >= 1e-4) & (np.abs(finite) < 1e9)))
    return [missing if np.isnan(v) else number(v, digits) if plain or v == 0 or not math.isfinite(v)
            else f"{significant(v, digits):.{digits - 1}e}" for v in a]


def ratio(x: float) -> str:
    """A ratio that says which way it points, to :data:`RATIO` significant digits.

    >>> ratio(245.4), ratio(206397088.0), ratio(1 / 46.62), ratio(1.0)
    ('245x', '206,000,000x', '1/46.6', '1x')
    """
    x = float(x)
    if not math.isfinite(x) or x <= 0:
        return number(x, RATIO)
    return f"{number(x, RATIO)}x" if x >= 1 else f"1/{number(1 / x, RATIO)}"


def bound(x: float, floor: float = 0.0) -> str:
    """A small non-negative quantity (a residual, an error) as the power of ten above it.

    A quantity at rounding level lands in a different decade on another CPU or BLAS
    kernel; ``floor`` (a power of ten, the tolerance the quantity is checked against)
    prints every value below it as that same bound, so the text does not depend on where
    the rounding fell.

    >>> bound(3.2e-15), bound(2e-13), bound(0.0)
    ('< 1e-14', '< 1e-12', '0')
    >>> bound(3.2e-15, floor=1e-12), bound(0.0, floor=1e-12), bound(0.02, floor=1e-12)
    ('< 1e-12', '< 1e-12', '< 1e-1')
    """
    x = float(x)
    if not math.isfinite(x) or x < 0:
        raise ValueError(f"bound takes a finite number >= 0, got {x!r}")
    floor = float(floor)
    if floor:
        exponent = round(math.log10(floor)) if 0 < floor < math.inf else None
        if exponent is None or not math.isclose(floor, 10.0 ** exponent, rel_tol=1e-9):
            raise ValueError(f"floor must be 0 or a power of ten such as 1e-12, got {floor!r}")
        if x < floor:
            return f"< 1e{exponent:d}"
    if x == 0:
        return "0"
    return f"< 1e{math.floor(math.log10(x)) + 1:d}"


def rounded(table: pd.DataFrame | pd.Series, digits: int = SIGNIFICANT):
    """A copy of ``table`` with every float column rounded to ``digits`` significant digits.

    Integer, boolean and text columns are left as they are.

    >>> rounded(pd.Series([36224.075, 0.0142])).tolist()
    [36220.0, 0.0142]
    """
    if isinstance(table, pd.Series):
        if not pd.api.types.is_float_dtype(table.dtype):
            return table.copy()
        return pd.Series(significant(table.to_numpy(), digits), index=table.index, name=table.name)
    out = table.copy()
    for column in out.columns[[pd.api.types.is_float_dtype(t) for t in out.dtypes]]:
        out[column] = significant(out[column].to_numpy(), digits)
    return out
