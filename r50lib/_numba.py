"""numba for r50lib's compiled kernels: whether it loads here, and the one way they are compiled.

The module holds one concept: the compiler the kernels share (:mod:`r50lib._qp_kernel`, the
QP solver's block recursion; :mod:`r50lib._truth_kernel`, the truth model's Runge-Kutta
step), and whether a kernel module's kernels run here (:class:`Kernels`). Each kernel
module imports this one; the package imports a kernel module only when it first needs it,
so ``import r50lib`` does not load numba.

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

__all__ = ["numba", "REASON", "OPTIONS", "jit", "Kernels", "warn_slow"]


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


class Kernels:
    """The compiled kernels of one module: whether they run here, found once per process.

    Parameters
    ----------
    what : str
        Who runs slowly without them, for the one warning that says so (:func:`warn_slow`).
    remedy : str
        How to get them, for that warning.
    probe : callable
        ``probe()`` runs every kernel of the module once on a tiny problem with a known
        answer (so compiles it, or loads it from the cache) and raises if any fails.
    reason : str, optional
        Why they cannot run here, known before any probe (numba's own :data:`REASON` when
        it is not loaded, whatever is given).
    """

    def __init__(self, what: str, remedy: str, probe, reason: str = ""):
        self.what, self.remedy, self._probe = what, remedy, probe
        #: Why the kernels do not run here; empty while they do (or are not yet probed).
        self.reason = REASON or reason
        self._probed = False

    def usable(self) -> bool:
        """Whether the kernels run here: no :attr:`reason` so far, and the probe passed at
        the first call. A numba that imports but cannot compile or run them (an older
        release, a broken install) sets :attr:`reason`, so the caller takes its
        reference path."""
        if not self.reason and not self._probed:
            self._probed = True
            try:
                self._probe()
            except Exception as exc:
                self.reason = f"its compiled kernels fail here ({type(exc).__name__}: {exc})"
        return not self.reason

    def chosen(self, compiled: bool | None) -> bool:
        """Whether a computation runs in the kernels, given its caller's ``compiled``: None
        where they run (saying once otherwise that it runs slowly), True to require them
        (a ValueError when they do not run here), False for the reference path."""
        if compiled is None:
            if not self.usable():
                warn_slow(self.what, self.reason, self.remedy)
            return self.usable()
        if compiled and not self.usable():
            raise ValueError(f"compiled=True needs the compiled kernels, which are not available: "
                             f"{self.reason}")
        return bool(compiled)


def warn_slow(what: str, reason: str, remedy: str) -> None:
    """Say once per process and per ``what`` that it runs on its slower NumPy reference path."""
    if what not in _warned:
        _warned.add(what)
        warnings.warn(f"{what} runs on its slower NumPy reference path: {reason}; {remedy}",
                      RuntimeWarning, stacklevel=3)
