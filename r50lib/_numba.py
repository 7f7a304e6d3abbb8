"""numba for r50lib's compiled kernels: whether they run here, and the one way they are compiled.

The module holds one concept: the compiler the kernels share (:mod:`r50lib._qp_kernel`, the
QP solver's block recursion; :mod:`r50lib._truth_kernel`, the truth model's Runge-Kutta
step; :mod:`r50lib._lq_kernel`, the preview LQ solution's Riccati recursion;
:mod:`r50lib._engine_kernel`, the weight sweep's batch of loops), and, for
each module that uses a kernel module, whether that one runs here (:class:`Kernels`).
numba is imported, and a kernel module with it, at the first call that may run compiled,
so ``import r50lib`` does not load numba.

numba is not loaded when the environment variable ``R50LIB_NO_NUMBA`` is set to a non-empty
value other than ``0`` (the NumPy reference paths run instead), and a numba that cannot be
imported with this numpy is reported, not raised: :func:`load` says why. Compiled code is
cached on disk next to the kernel's module, or in numba's user-wide cache (or
``NUMBA_CACHE_DIR``) when the package folder is read-only; with no writable place, a kernel
is compiled in memory at its first call in each process.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

__all__ = ["load", "OPTIONS", "jit", "Kernels", "warn_slow"]


def _load():
    flag = os.environ.get("R50LIB_NO_NUMBA", "")
    if flag not in ("", "0"):
        return None, "R50LIB_NO_NUMBA is set"
    try:
        import numba as module
    except Exception as exc:            # also a numba that does not load with this numpy
        return None, f"numba cannot be imported ({exc})"
    return module, ""


_loaded: tuple | None = None


def load():
    """``(numba, "")`` when numba is to be used here, else ``(None, why not)``; numba is
    imported at the first call."""
    global _loaded
    if _loaded is None:
        _loaded = _load()
    return _loaded


#: Compiler options: no Python-style division checks (a kernel guards its own divisions),
#: and sums that may be reordered and fused (the rounding of any order is as good; NaN and
#: infinity keep their meaning).
OPTIONS = {"nogil": True, "error_model": "numpy", "fastmath": {"reassoc", "contract", "nsz"}}

_warned: set[str] = set()


def jit(fn=None, *, inline: bool = False):
    """``numba.njit(**OPTIONS)`` with an on-disk cache where one can be written (else in
    memory); ``fn`` itself when numba is not loaded (:func:`load`). With ``inline``
    (``@jit(inline=True)``), a kernel's body is inlined into every compiled caller, so
    that a row helper called in a loop costs what the same loop written out would."""
    if fn is None:
        return lambda f: jit(f, inline=inline)
    numba = load()[0]
    if numba is None:
        return fn
    options = {**OPTIONS, "inline": "always"} if inline else OPTIONS
    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:                # no writable cache location for this file
        return numba.njit(cache=False, **options)(fn)


class Kernels:
    """The kernel module a module may run its work in: whether it runs here, found once
    per process at the first call that may use it.

    Parameters
    ----------
    what : str
        Who runs slowly without it, for the one warning that says so (:func:`warn_slow`).
    remedy : str
        How to get it, for that warning.
    load : callable
        ``load()`` imports the kernel module and returns it. Its function named ``probe``
        runs every kernel of this use once on a tiny problem with a known answer (so
        compiles it, or loads it from the cache) and raises if any fails.
    probe : str
        That function's name: ``"probe"``, or another where one kernel module serves
        several uses, each compiled only when first needed.
    """

    def __init__(self, what: str, remedy: str, load, probe: str = "probe"):
        self.what, self.remedy, self._load, self._probe = what, remedy, load, probe
        #: Why the kernels do not run here; empty while they do or are not yet probed.
        self.reason = ""
        self._module = None
        self._probed = False

    def usable(self) -> bool:
        """Whether the kernels run here: numba loaded (:func:`load`), the kernel module
        imported and its probe passed, at the first call. A numba that imports but cannot
        compile or run them (an older release, a broken install) sets :attr:`reason`, so
        the caller takes its reference path."""
        if not self._probed:
            self._probed = True
            self.reason = load()[1]
            if not self.reason:
                try:
                    module = self._load()
                    getattr(module, self._probe)()
                except Exception as exc:
                    self.reason = f"its compiled kernels fail here ({type(exc).__name__}: {exc})"
                else:
                    self._module = module
        return self._module is not None

    def module(self, compiled: bool | None = None):
        """The kernel module when a call runs in it, else None, given the caller's
        ``compiled``: None where the kernels run (saying once otherwise that it runs
        slowly), True to require them (a ValueError when they do not run here), False
        for the reference path (nothing is imported). Any other value is a ValueError."""
        if not (compiled is None or isinstance(compiled, bool | np.bool_)):
            raise ValueError(f"compiled must be True, False or None, got {compiled!r}")
        if self._module is not None:
            return self._module if compiled is None or compiled else None
        if compiled is not None and not compiled:
            return None
        if self.usable():
            return self._module
        if compiled:
            raise ValueError(f"compiled=True needs the compiled kernels, which are not available: "
                             f"{self.reason}")
        warn_slow(self.what, self.reason, self.remedy)
        return None


def warn_slow(what: str, reason: str, remedy: str) -> None:
    """Say once per process and per ``what`` that it runs on its slower NumPy reference path."""
    if what not in _warned:
        _warned.add(what)
        warnings.warn(f"{what} runs on its slower NumPy reference path: {reason}; {remedy}",
                      RuntimeWarning, stacklevel=3)
