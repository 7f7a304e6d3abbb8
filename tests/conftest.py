"""Fixtures shared by the test modules: the plant, the paper's two designs, a short reference.

Session-scoped and never modified by a test (designs and references are frozen
dataclasses of arrays that the tests only read).
"""

import pandas as pd
import pytest

from r50lib import model, sensors, tracking, trajectories


@pytest.fixture(scope="session")
def plant():
    """The R-50 in cruise, :func:`r50lib.model.r50`."""
    return model.r50("cruise")


@pytest.fixture(scope="session")
def case1(plant):
    """The design of Cases 1-2: eta = 0.01, Q = 0.01 I17, R = 0.01 I4."""
    return tracking.design(plant, eta=0.01, Q=0.01, R=0.01)


@pytest.fixture(scope="session")
def case3(plant):
    """The design of Cases 3-4: eta = 5, Q = I17, R = I4."""
    return tracking.design(plant, eta=5, Q=1, R=1)


@pytest.fixture(scope="session")
def short_ref():
    """A 2 s climbing leg and 1 s of hover, sampled at 0.1 s: 30 steps at dt = 0.1."""
    return trajectories.from_waypoints([(20.0, 0.0, 2.0)], speed=10.0, dt=0.1, hold=1.0)


@pytest.fixture(scope="session")
def single_rate(tmp_path_factory):
    """The RTK suite with every channel at 100 Hz (a user's own sensor file): a single-rate filter."""
    table = pd.read_csv(sensors.SENSOR_FILE, dtype=str, keep_default_na=False)
    table["rate_hz"] = "100"
    path = tmp_path_factory.mktemp("sensors") / "single_rate.csv"
    table.to_csv(path, index=False)
    return sensors.load("rtk", path=path)


#: Fixtures that run a whole job (``reproduce`` at the tests' settings): every test that
#: uses one is slow, and ``make check`` leaves it out.
SLOW_FIXTURES = frozenset({"stepwise", "coarsest", "executed"})


def pytest_collection_modifyitems(items):
    for item in items:
        if SLOW_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
