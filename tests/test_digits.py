"""The number policy's bound: a rounding-level quantity printed the same on any machine."""

import pytest

from r50lib import digits


@pytest.mark.parametrize("x", [0.0, 3.2e-17, 9.99e-13])
def test_everything_below_the_floor_prints_as_the_floor(x):
    assert digits.bound(x, floor=1e-12) == "< 1e-12"


def test_above_the_floor_the_decade_is_shown():
    assert digits.bound(2e-12, floor=1e-12) == "< 1e-11"
    assert digits.bound(0.5, floor=1e-8) == "< 1e0"


def test_without_a_floor_the_decade_of_the_value():
    assert digits.bound(3.2e-15) == "< 1e-14"
    assert digits.bound(1e-14) == "< 1e-13"


@pytest.mark.parametrize("floor", [-1e-12, 2e-12, float("inf")])
def test_a_floor_that_is_not_a_power_of_ten_is_refused(floor):
    with pytest.raises(ValueError, match="floor"):
        digits.bound(1e-15, floor=floor)


def test_a_negative_quantity_is_refused():
    with pytest.raises(ValueError, match="bound takes"):
        digits.bound(-1e-15, floor=1e-12)
