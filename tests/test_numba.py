"""Whether a kernel module's kernels run here (r50lib._numba.Kernels), on probes that pass or fail."""

import warnings

import pytest

from r50lib import _numba

pytestmark = pytest.mark.skipif(_numba.numba is None, reason=f"numba is not loaded: {_numba.REASON}")


def _counting(fails: bool):
    calls = []

    def probe():
        calls.append(1)
        if fails:
            raise TypeError("no such signature")
    return calls, probe


def test_a_passing_probe_runs_once_and_every_choice_is_honoured():
    calls, probe = _counting(fails=False)
    kernels = _numba.Kernels("the test's solver", "install numba", probe)
    assert calls == []                                  # nothing is probed before it is asked for
    assert kernels.chosen(False) is False and calls == []
    assert kernels.chosen(None) is True and kernels.chosen(True) is True
    assert kernels.usable() and calls == [1] and kernels.reason == ""


def test_a_failing_probe_sends_the_caller_to_its_reference_path_and_says_so_once(monkeypatch):
    monkeypatch.setattr(_numba, "_warned", set())
    calls, probe = _counting(fails=True)
    kernels = _numba.Kernels("the test's solver", "install numba for it", probe)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert kernels.chosen(None) is False and kernels.chosen(None) is False
    assert calls == [1]
    assert [str(w.message) for w in caught] == [
        "the test's solver runs on its slower NumPy reference path: its compiled kernels fail "
        "here (TypeError: no such signature); install numba for it"]
    with pytest.raises(ValueError, match=r"compiled=True needs the compiled kernels, which are not "
                                         r"available: its compiled kernels fail here \(TypeError"):
        kernels.chosen(True)
    assert kernels.chosen(False) is False and calls == [1]


def test_a_reason_known_before_the_probe_skips_it():
    calls, probe = _counting(fails=False)
    kernels = _numba.Kernels("the test's solver", "install numba", probe, "BLAS is missing")
    assert not kernels.usable() and kernels.reason == "BLAS is missing" and calls == []
