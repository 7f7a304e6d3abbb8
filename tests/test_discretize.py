"""Tests of r50lib.discretize: the zero-order hold against closed forms."""

import numpy as np
import pytest

from r50lib import discretize


def test_zoh_scalar_closed_form():
    a, b, dt = -2.0, 3.0, 0.1
    Phi, Gamma = discretize.zoh([[a]], [[b]], dt)
    assert Phi[0, 0] == pytest.approx(np.exp(a * dt), rel=1e-14)
    assert Gamma[0, 0] == pytest.approx(b * (np.exp(a * dt) - 1) / a, rel=1e-13)


def test_zoh_double_integrator():
    Phi, Gamma = discretize.zoh([[0, 1], [0, 0]], [[0], [1]], 0.5)
    np.testing.assert_allclose(Phi, [[1, 0.5], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(Gamma, [[0.125], [0.5]], atol=1e-15)


def test_zoh_bad_dt():
    with pytest.raises(ValueError, match="dt"):
        discretize.zoh([[0.0]], [[1.0]], 0.0)


def _stack(seed, k, n=5, m=2, scale=30.0):
    """``k`` random systems; at ``scale`` 30 and dt 0.1 the norms are far above the
    series' 1/4 (several doublings)."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(k, n, n)) * scale, rng.normal(size=(k, n, m))


@pytest.mark.parametrize("k", [1, discretize._CHUNK - 1, discretize._CHUNK, 2 * discretize._CHUNK + 3])
def test_zoh_stack_is_zoh_of_each_across_its_chunks(k):
    A, B = _stack(1, k)
    Phi, Gamma = discretize.zoh_stack(A, B, 0.1)
    assert Phi.shape == A.shape and Gamma.shape == B.shape
    for i in sorted({0, k // 2, k - 1}):
        P1, G1 = discretize.zoh(A[i], B[i], 0.1)
        np.testing.assert_allclose(Phi[i], P1, rtol=1e-10, atol=1e-10 * np.abs(P1).max())
        np.testing.assert_allclose(Gamma[i], G1, rtol=1e-10, atol=1e-10 * np.abs(G1).max())


def test_zoh_stack_of_a_double_integrator_is_exact():
    # Below the series' 1/4 no doubling: Phi = I + A dt, Gamma = [dt^2/2, dt] exactly.
    A = np.tile([[0.0, 1.0], [0.0, 0.0]], (3, 1, 1))
    Phi, Gamma = discretize.zoh_stack(A, np.tile([[0.0], [1.0]], (3, 1, 1)), 0.125)
    np.testing.assert_array_equal(Phi, np.tile([[1.0, 0.125], [0.0, 1.0]], (3, 1, 1)))
    np.testing.assert_allclose(Gamma, np.tile([[0.0078125], [0.125]], (3, 1, 1)), rtol=1e-15)


@pytest.mark.parametrize("chunk", [1, 7, 10**6])
def test_zoh_stack_is_the_same_in_any_chunks(monkeypatch, chunk):
    # Each system's products do not depend on the others: a chunk of one and the whole
    # stack in one pass give the same bits.
    A, B = _stack(2, 150, n=17, m=4, scale=3.0)
    want = discretize.zoh_stack(A, B, 0.01)
    monkeypatch.setattr(discretize, "_CHUNK", chunk)
    got = discretize.zoh_stack(A, B, 0.01)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)


def test_zoh_stack_of_no_systems():
    Phi, Gamma = discretize.zoh_stack(np.zeros((0, 3, 3)), np.zeros((0, 3, 1)), 0.1)
    assert Phi.shape == (0, 3, 3) and Gamma.shape == (0, 3, 1)


@pytest.mark.parametrize("args, match", [
    ((np.zeros((2, 3, 4)), np.zeros((2, 3, 1)), 0.1), r"^A must be a stack of square"),
    ((np.zeros((2, 3, 3)), np.zeros((3, 3, 1)), 0.1), r"^B must have shape"),
    ((np.zeros((2, 3, 3)), np.zeros((2, 3, 1)), -0.1), r"dt"),
    ((np.full((2, 3, 3), np.nan), np.zeros((2, 3, 1)), 0.1), r"^A must contain only finite"),
])
def test_zoh_stack_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        discretize.zoh_stack(*args)
