"""numba for r50lib's compiled kernels: whether it loads here, and the one way they are compiled.

The module holds one concept: the compiler the kernels share (:mod:`r50lib._qp_kernel`, the
QP solver's block recursion; :mod:`r50lib._truth_kernel`, the truth model's Runge-Kutta
step). Each kernel module imports this one; the package imports a kernel module only when
it first needs it, so ``import r50lib`` does not load numba.

numba is not loaded when the environment variable ``R50LIB_NO_NUMBA`` is set to a non-empty
value other than ``0`` (the NumPy reference paths run instead), and a numba that cannot be
imported with this numpy is reported, not raised: :data:`numba` is then None and
:data:`REASON` says why. Compiled code is cached on disk next to the kernel's module, or in
numba's user-wide cache (or ``NUMBA_CACHE_DIR``) when the package folder is read-only; with no
writable place, a kernel is compiled in memory at its first call in each process.
"""

from __future__ import annotations

import os
import warnings

__all__ = ["numba", "REASON", "OPTIONS", "jit", "probe", "warn_slow"]


def _load():
    flag = os.environ.get("R50LIB_NO_NUMBA", "")
    if flag not in ("", "0"):
        return None, "R50LIB_NO_NUMBA is set"
    try:
        import numba as module
    except Exception as exc:            # also a numba that does not load with this numpy
        return None, f"numba cannot be imported ({exc})"
    return module, ""


#: The numba module, or None when it is not to be used here (:data:`REASON`).
numba, REASON = _load()

#: Compiler options: no Python-style division checks (a kernel guards its own divisions),
#: and sums that may be reordered and fused (the rounding of any order is as good; NaN and
#: infinity keep their meaning).
OPTIONS = {"nogil": True, "error_model": "numpy", "fastmath": {"reassoc", "contract", "nsz"}}

_warned: set[str] = set()


def jit(fn):
    """``numba.njit(**OPTIONS)`` with an on-disk cache where one can be written (else in
    memory); ``fn`` itself when numba is not loaded."""
    if numba is None:
        return fn
    try:
        return numba.njit(cache=True, **OPTIONS)(fn)
    except RuntimeError:                # no writable cache location for this file
        return numba.njit(cache=False, **OPTIONS)(fn)


def probe(run) -> str:
    """Run a kernel module's probe, ``run()``: ``""`` when it passes, else why its kernels
    cannot be used here (any failure to compile or to run them: the reference path then)."""
    try:
        run()
    except Exception as exc:
        return f"its compiled kernels fail here ({type(exc).__name__}: {exc})"
    return ""


def warn_slow(what: str, reason: str, remedy: str) -> None:
    """Say once per process and per ``what`` that it runs on its slower NumPy reference path."""
    if what not in _warned:
        _warned.add(what)
        warnings.warn(f"{what} runs on its slower NumPy reference path: {reason}; {remedy}",
                      RuntimeWarning, stacklevel=3)
