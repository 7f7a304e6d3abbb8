"""Argument checks shared by the public functions.

Every public function of r50lib validates its arguments before doing any work and
raises an exception whose message names the argument and says what is allowed. These
helpers keep those messages uniform:

- an argument that must be an object of some kind (a design, a reference, an executor,
  a flag, an integer count) and is not raises :class:`InputTypeError` (public as
  ``r50lib.InputTypeError``), a :class:`TypeError` (:func:`as_instance`);
- a number or array that cannot be read as one (complex values included: their
  imaginary part is never dropped), or is out of range, raises :class:`ValueError`
  (every other helper);
- work whose arrays cannot fit in memory is refused before it starts
  (:func:`check_memory`, :func:`available_memory`);
- a file that is read is validated as an argument: an empty or unparsable CSV file
  raises ValueError naming it (:func:`read_csv`).

:class:`InputTypeError` is also a :class:`ValueError`, as numpy's ``AxisError`` is
also an ``IndexError``: code written when every bad argument raised ValueError keeps
working while it moves to ``except TypeError``.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence

import numpy as np
import pandas as pd

__all__ = ["InputTypeError", "as_instance", "as_progress", "as_finite_float", "as_finite_array",
           "as_system", "is_state_space", "as_weight", "as_weight_stack", "as_choice", "available_memory",
           "check_memory", "check_count_memory", "as_names", "read_csv"]


class InputTypeError(TypeError, ValueError):
    """An argument of the wrong type (see the module docstring).

    Public as ``r50lib.InputTypeError`` (its ``__module__``, so that a traceback and a
    pickle name it there): a caller catches it, or :class:`TypeError`.
    """

    __module__ = "r50lib"


def as_instance(value, name: str, kind, what: str):
    """Return ``value`` if it is an instance of ``kind`` (a class or a tuple of them).

    Otherwise raise :class:`InputTypeError` naming ``name``, saying that it must be
    ``what`` and what it is. ``bool`` is never accepted for ``int``.
    """
    wrong_bool = isinstance(value, bool) and not _admits_bool(kind)
    if wrong_bool or not isinstance(value, kind):
        raise InputTypeError(f"{name} must be {what}, got {type(value).__name__}")
    return value


def as_progress(value, name: str = "progress"):
    """Return ``value`` if it is None or a callable ``progress(done, total)``; otherwise
    raise :class:`InputTypeError` naming ``name``."""
    if value is not None and not callable(value):
        raise InputTypeError(f"{name} must be a callable progress(done, total) or None, "
                             f"got {type(value).__name__}")
    return value


def _admits_bool(kind) -> bool:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return bool in kinds


def _real(value, name: str) -> np.ndarray:
    """``value`` as a numpy array; complex values only when every imaginary part is 0."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers") from None
    if arr.dtype.kind in "USO" and any(isinstance(v, str | bytes) for v in arr.ravel()):
        raise ValueError(f"{name} must be an array of real numbers, got text")
    if arr.dtype.kind == "c":
        if np.any(arr.imag != 0):
            raise ValueError(f"{name} must be real, got complex values (the imaginary part is "
                             f"not dropped)")
        arr = arr.real
    return arr


def as_finite_float(value, name: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, or raise ValueError naming ``name``."""
    try:
        out = float(_real(value, name) if np.iscomplexobj(value) else value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not out > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and not out >= 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return out


def as_finite_array(value, name: str, *, ndim: int | None = None,
                    shape: tuple[int | None, ...] | None = None,
                    finite: bool = True) -> np.ndarray:
    """Return ``value`` as a float array of the given ``ndim``/``shape``.

    ``None`` entries of ``shape`` match any length. With ``finite=False`` NaN and inf
    pass (e.g. the states of a diverged run, which are a result, not an error).
    Complex values are refused unless every imaginary part is zero.
    """
    real = _real(value, name)
    try:
        arr = np.array(real, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            want = "x".join("n" if s is None else str(s) for s in shape)
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
    return arr


def as_system(A, B, names: tuple[str, str] = ("A", "B")) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(A, B)`` as finite arrays with A square (n x n) and B n x m; ``names``
    name them in the messages (``("Phi", "Gamma")`` for a sampled system)."""
    a, b = names
    A = as_finite_array(A, a, ndim=2)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"{a} must be square, got shape {A.shape}")
    B = as_finite_array(B, b, ndim=2)
    if B.shape[0] != n:
        raise ValueError(f"{b} must have {n} rows (as many as {a}), got shape {B.shape}")
    return A, B


def is_state_space(value) -> bool:
    """Whether ``value`` is a ``control.StateSpace``, without importing python-control: a
    value cannot be one while python-control is not loaded (it is loaded at first use,
    not with r50lib)."""
    control = sys.modules.get("control")
    return control is not None and isinstance(value, control.StateSpace)


def as_weight(value, n: int, name: str, *, definite: bool) -> np.ndarray:
    """Return an ``n x n`` symmetric weight matrix built from ``value``.

    Parameters
    ----------
    value : float, 1-D array of length n, or n x n array
        A scalar means ``value * I_n``; a 1-D array is the diagonal; a matrix is used
        as is and must be symmetric.
    n : int
        Required size.
    name : str
        Argument name used in error messages.
    definite : bool
        If True the matrix must be positive definite (R), otherwise positive
        semi-definite (Q).
    """
    arr = as_finite_array(value, name)
    if arr.ndim == 0:
        mat = float(arr) * np.eye(n)
    elif arr.ndim == 1:
        if arr.shape[0] != n:
            raise ValueError(f"{name} as a 1-D diagonal must have length {n}, got {arr.shape[0]}")
        mat = np.diag(arr)
    elif arr.ndim == 2:
        if arr.shape != (n, n):
            raise ValueError(f"{name} must be a scalar, a length-{n} diagonal or {n}x{n}, "
                             f"got shape {arr.shape}")
        mat = arr.copy()
    else:
        raise ValueError(f"{name} must be a scalar, a length-{n} diagonal or {n}x{n}, "
                         f"got shape {arr.shape}")
    return _checked_weights(mat, name, definite=definite)


def as_weight_stack(value, k: int, n: int, name: str, *, definite: bool) -> np.ndarray:
    """Return ``value`` as ``k`` symmetric ``n x n`` weights, checked as by :func:`as_weight`.

    Raises ValueError naming ``name`` and the index of the first bad matrix.
    """
    arr = as_finite_array(value, name, shape=(k, n, n))
    return _checked_weights(arr, name, definite=definite)


def _checked_weights(mats: np.ndarray, name: str, *, definite: bool) -> np.ndarray:
    """Symmetrize a (..., n, n) stack of weights after checking symmetry and definiteness.

    Tolerances scale with the largest entry (at least 1) of each matrix and with n:
    asymmetry up to ``1e-12 * scale``, eigenvalues down to ``-1e-12 * scale * n`` (and,
    for a definite weight, above ``+1e-12 * scale * n``).
    """
    n = mats.shape[-1]
    stack = mats.reshape((-1, n, n))
    scale = np.maximum(1.0, np.abs(stack).max(axis=(1, 2), initial=0.0))
    asym = np.abs(stack - np.swapaxes(stack, -1, -2)).max(axis=(1, 2), initial=0.0)
    where = "" if mats.ndim == 2 else " [{}]"
    bad = np.flatnonzero(asym > 1e-12 * scale)
    if bad.size:
        raise ValueError(f"{name}{where.format(bad[0])} must be symmetric")
    sym = 0.5 * (stack + np.swapaxes(stack, -1, -2))
    eig_min = np.linalg.eigvalsh(sym).min(axis=1)
    tol = 1e-12 * scale * n
    bad = np.flatnonzero(~(eig_min > tol) if definite else eig_min < -tol)
    if bad.size:
        kind = "positive definite" if definite else "positive semi-definite"
        raise ValueError(f"{name}{where.format(bad[0])} must be {kind} "
                         f"(smallest eigenvalue {eig_min[bad[0]]:.3g})")
    return sym.reshape(mats.shape)


def as_choice(value, name: str, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ValueError naming ``name``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def available_memory() -> float:
    """Bytes of memory this process can allocate without swapping, as the system reports it.

    Linux: ``MemAvailable`` of ``/proc/meminfo``; elsewhere the physical memory
    (``os.sysconf``); ``inf`` when neither is known (nothing is then refused).
    """
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return math.inf


def _size(nbytes: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 1e3:.3g} kB"


def check_memory(nbytes, name: str, step: float, unit: str = "s") -> None:
    """Refuse a step so small that the arrays of the work cannot fit in memory.

    For work whose arrays grow as ``1 / step`` (a run sampled every ``dt``): when the
    caller's estimate ``nbytes`` exceeds :func:`available_memory`, the message names
    the step and the smallest one that would fit.

    Parameters
    ----------
    nbytes : float
        Estimated bytes, from the sizes of the arrays the work allocates (inf and NaN
        are refused).
    name : str
        The argument, e.g. ``"dt"``.
    step : float
        Its value, > 0.
    unit : str, optional

    Raises
    ------
    ValueError
        ``"dt = 1e-09 s is too small: its arrays would need about 3 TB of memory, more
        than the 24 GB available; dt must be at least 1.3e-07 s"``.

    Examples
    --------
    >>> check_memory(8e3, "dt", 0.01)
    >>> check_memory(float("inf"), "dt", 1e-300)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: dt = 1e-300 s is too small: its arrays would not fit in the ... available
    """
    available = available_memory()
    nbytes = float(nbytes)
    if nbytes <= available:
        return
    have = f"{_size(available)} available" if math.isfinite(available) else "memory available"
    if not math.isfinite(nbytes):
        raise ValueError(f"{name} = {step:g} {unit} is too small: its arrays would not fit in "
                         f"the {have}")
    raise ValueError(f"{name} = {step:g} {unit} is too small: its arrays would need about "
                     f"{_size(nbytes)} of memory, more than the {have}; {name} must be at "
                     f"least {step * nbytes / available:.2g} {unit}")


def as_names(value, name: str, choices: Sequence[str],
             like: Sequence[str] | None = None) -> tuple[str, ...]:
    """Return ``value``, a sequence of names each one of ``choices``, as a tuple.

    A string is refused (iterating it would give its letters), as is anything that is
    not a sequence; an unknown name raises as :func:`as_choice`. The messages show
    ``like`` (default the first two choices) as an example.

    Examples
    --------
    >>> as_names(["lqr"], "methods", ("lqr", "optimal"))
    ('lqr',)
    >>> as_names("lqr optimal", "methods", ("lqr", "optimal"))
    Traceback (most recent call last):
    ...
    ValueError: methods must be a sequence of names like ['lqr', 'optimal'], got the string 'lqr optimal'
    """
    like = list(choices[:2] if like is None else like)
    if isinstance(value, str):
        raise ValueError(f"{name} must be a sequence of names like {like}, got the string "
                         f"{value!r}")
    if not isinstance(value, Sequence | set | frozenset):
        raise ValueError(f"{name} must be a sequence of names like {like}, got "
                         f"{type(value).__name__}")
    return tuple(as_choice(key, name, choices) for key in value)


def read_csv(path, what: str, **kwargs):
    """Read the CSV file ``path`` with :func:`pandas.read_csv` (keywords ``kwargs``).

    An empty file, one that is not a table of comma-separated values, or one that is
    not text raises ValueError naming ``path`` and saying what it must hold (``what``,
    e.g. ``"a parameter file (CSV with columns name, hover, cruise, ...)"``), instead of
    pandas' ``EmptyDataError`` or ``ParserError``.
    """
    try:
        return pd.read_csv(path, **kwargs)
    except pd.errors.EmptyDataError:
        raise ValueError(f"path {str(path)!r}: the file is empty; it must be {what}") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"path {str(path)!r} is not a readable CSV table ({reason}); it must "
                         f"be {what}") from None


def check_count_memory(count: int, nbytes_each: float, name: str, what: str) -> None:
    """Refuse a count (aircraft, designs, ...) whose arrays cannot fit in memory.

    For work whose arrays grow as the count: when ``count * nbytes_each`` exceeds
    :func:`available_memory`, the message names the count and the largest that fits.

    Parameters
    ----------
    count : int
        The value, e.g. of ``--samples``.
    nbytes_each : float
        Estimated bytes per unit of ``count``, from the sizes of the arrays allocated.
    name : str
        The argument or option, e.g. ``"--samples"``.
    what : str
        What the memory holds, e.g. ``"the drawn factors and the table"``.

    Raises
    ------
    ValueError
        ``"--samples = 1000000000 would need about 300 GB of memory (the drawn factors
        and the table), more than the 12 GB available; --samples must be at most
        40000000"``.

    Examples
    --------
    >>> check_count_memory(1000, 8.0, "samples", "the table")
    >>> check_count_memory(10**30, 8.0, "samples", "the table")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: samples = 1000000000000000000000000000000 would need about 8e+18 TB of ...
    """
    available = available_memory()
    nbytes = float(count) * float(nbytes_each)
    if nbytes <= available:
        return
    have = f"{_size(available)} available" if math.isfinite(available) else "memory available"
    raise ValueError(f"{name} = {count} would need about {_size(nbytes)} of memory ({what}), "
                     f"more than the {have}; {name} must be at most "
                     f"{max(int(available // nbytes_each), 1)}")
