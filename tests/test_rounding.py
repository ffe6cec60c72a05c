"""counter_cli.rounding.round_exact is Python's round(x, digits), bit for bit (signed zeros
included), on random values, exact decimal ties, their float neighbours and odd values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from counter_cli.rounding import round_exact


def python_round(x: np.ndarray, digits: int) -> np.ndarray:
    return np.array([round(float(v), digits) for v in x.reshape(-1)]).reshape(x.shape)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a.view(np.int64), b.view(np.int64)))


def hard_values(digits: int, rng: np.random.Generator) -> np.ndarray:
    s = 10**digits
    k = np.arange(-3000, 3000)
    mids = (k + 0.5) / s  # decimal midpoints (as floats: near, rarely on, a tie)
    ties = (2 * rng.integers(-10**6, 10**6, 4000) + 1) / 2.0**rng.integers(1, 8, 4000)
    near = np.concatenate([mids + m * np.spacing(mids) for m in range(-3, 4)])
    return np.concatenate([
        rng.uniform(-2000.0, 2000.0, 60_000), rng.uniform(-1.0, 1.0, 20_000),
        rng.normal(0.0, 1e6, 5000), k / s, ties, near,
        np.array([0.0, -0.0, 0.4 / s, -0.4 / s, 0.5 / s, -0.5 / s, 1.5 / s, -2.5 / s,
                  5e-324, -5e-324, 1e300, -1e300, 2.0**51 / s, 2.0**60, math.inf,
                  -math.inf])])


@pytest.mark.parametrize("digits", [0, 1, 3, 6])
def test_round_exact_is_pythons_round(digits):
    x = hard_values(digits, np.random.default_rng(digits))
    assert same_bits(round_exact(x, digits), python_round(x, digits))


def test_shapes_nan_and_bad_digits():
    x = np.array([[1.0005, -2.0015], [math.nan, 3.14159]])
    got = round_exact(x, 3)
    assert got.shape == (2, 2) and math.isnan(got[1, 0])
    assert got[0].tolist() == [round(1.0005, 3), round(-2.0015, 3)]
    strided = np.arange(24.0).reshape(4, 6)[:, ::2] / 7.0  # (a view: rounded as a copy)
    assert same_bits(round_exact(strided, 3), python_round(strided, 3))
    assert round_exact(np.float64(2.675), 2).shape == ()
    assert round_exact(2.675, 2) == round(2.675, 2)
    with pytest.raises(ValueError, match="digits"):
        round_exact(x, 7)
