"""Whether a kernel module runs here (r50lib._numba.Kernels), on probes that pass or fail."""

import types
import warnings

import pytest

from r50lib import _numba

pytestmark = pytest.mark.skipif(_numba.load()[0] is None,
                                reason=f"numba is not loaded: {_numba.load()[1]}")


def _kernels(fails: bool, remedy: str = "install numba"):
    """A Kernels of a stand-in kernel module whose probe passes or fails, and its calls."""
    calls = []

    def probe():
        calls.append("probe")
        if fails:
            raise TypeError("no such signature")

    def load():
        calls.append("import")
        return types.SimpleNamespace(probe=probe)

    return _numba.Kernels("the test's solver", remedy, load), calls


def test_a_passing_probe_runs_once_and_every_choice_is_honoured():
    kernels, calls = _kernels(fails=False)
    assert kernels.module(False) is None and calls == []     # the reference path imports nothing
    module = kernels.module(None)
    assert module is not None and kernels.module(True) is module and kernels.module() is module
    assert kernels.module(False) is None
    assert kernels.usable() and kernels.reason == "" and calls == ["import", "probe"]


def test_a_failing_probe_sends_the_caller_to_its_reference_path_and_says_so_once(monkeypatch):
    monkeypatch.setattr(_numba, "_warned", set())
    kernels, calls = _kernels(fails=True, remedy="install numba for it")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert kernels.module(None) is None and kernels.module(None) is None
    assert calls == ["import", "probe"]
    assert [str(w.message) for w in caught] == [
        "the test's solver runs on its slower NumPy reference path: its compiled kernels fail "
        "here (TypeError: no such signature); install numba for it"]
    with pytest.raises(ValueError, match=r"compiled=True needs the compiled kernels, which are not "
                                         r"available: its compiled kernels fail here \(TypeError"):
        kernels.module(True)
    assert kernels.module(False) is None and calls == ["import", "probe"]


@pytest.mark.parametrize("compiled", ["yes", 1, 0.0])
def test_a_compiled_argument_that_is_not_true_false_or_none_is_refused_before_any_import(compiled):
    kernels, calls = _kernels(fails=False)
    with pytest.raises(ValueError, match=r"compiled must be True, False or None, got"):
        kernels.module(compiled)
    assert calls == []
