"""The search over the cyclic limit: the bisection's answer, and the study it runs."""

import numpy as np
import pandas as pd
import pytest

from r50lib import authority, trajectories
from r50lib.nonlinear import R50


@pytest.fixture(scope="module")
def hop():
    return trajectories.from_waypoints([(20.0, 0.0, 0.0)], 5.0, 0.01, hold=1.0, max_accel=1.0)


def _fake(threshold, samples=20):
    """A study whose fraction tracking rises from 0 to 1 over a degree below ``threshold``."""
    def trial(heli, reference, cyclic, **kw):
        share = float(np.clip(cyclic - threshold + 1.0, 0.0, 1.0))
        tracks = np.arange(samples) < round(share * samples)
        return pd.DataFrame({"tracks": tracks, "stable": True, "max_error": np.where(tracks, 1.0, 50.0),
                             "rms": 0.1})
    return trial


@pytest.mark.parametrize("threshold", [6.3, 9.87, 14.2])
def test_the_bisection_brackets_the_threshold(monkeypatch, hop, threshold):
    monkeypatch.setattr(authority, "trial", _fake(threshold))
    result = authority.cyclic_authority(R50(), hop, tolerance=0.25)
    # 95 % of 20 flights is 19: the fake passes from threshold - 0.05 on.
    assert threshold - 0.05 <= result.limit <= threshold - 0.05 + 0.25
    assert result.trials["cyclic_deg"].tolist()[:2] == [5.0, 15.0]
    assert result.trials.shape[1] == 4


def test_the_search_says_when_the_bracket_does_not_hold(monkeypatch, hop):
    monkeypatch.setattr(authority, "trial", _fake(30.0))
    assert np.isnan(authority.cyclic_authority(R50(), hop).limit)
    monkeypatch.setattr(authority, "trial", _fake(2.0))
    result = authority.cyclic_authority(R50(), hop)
    assert result.limit == 5.0 and len(result.trials) == 1


def test_a_real_study_at_the_papers_limit(hop):
    table = authority.trial(R50(), hop, 5.0, intensity="light", samples=2)
    assert table["tracks"].all() and len(table) == 2
    result = authority.cyclic_authority(R50(), hop, intensity="light", samples=2)
    assert result.limit == 5.0
    assert result.trials["tracks"].iloc[0] == 1.0


def test_bad_arguments_are_refused(hop):
    with pytest.raises(ValueError, match="low and high"):
        authority.cyclic_authority(R50(), hop, low=8.0, high=6.0)
    with pytest.raises(ValueError, match="required"):
        authority.cyclic_authority(R50(), hop, required=1.5)
    with pytest.raises(ValueError, match="intensity"):
        authority.cyclic_authority(R50(), hop, intensity="stormy")
    with pytest.raises(ValueError, match="tolerance"):
        authority.cyclic_authority(R50(), hop, tolerance=0.0)
    assert authority.limits_for(7.0) == [7.0, 7.0, 22.0, 10.0]
