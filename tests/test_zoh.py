"""ZOH discretisation through the Rust runtime, checked against scipy; ``_core.discretize``."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import fdcontrol
from fdcontrol import _core, errors


def _random_system(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    a = rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal((n, m))
    return a, b


def _scipy_zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    ad, bd, *_ = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, m))), dt, "zoh")
    return ad, bd


def _rel(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.linalg.norm(x - y) / max(np.linalg.norm(y), 1e-300))


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 30),
    m=st.integers(1, 6),
    log_dt=st.floats(-4, 0.5),
    seed=st.integers(0, 2**32 - 1),
    fortran=st.booleans(),
)
def test_matches_scipy_cont2discrete(n, m, log_dt, seed, fortran):
    a, b = _random_system(np.random.default_rng(seed), n, m)
    if fortran:
        a, b = np.asfortranarray(a), np.asfortranarray(b)
    dt = 10.0**log_dt
    ad, bd = fdcontrol.c2d_zoh(a, b, dt)
    ad_ref, bd_ref = _scipy_zoh(a, b, dt)
    assert ad.shape == (n, n) and bd.shape == (n, m)
    assert _rel(ad, ad_ref) <= 1e-10
    assert _rel(bd, bd_ref) <= 1e-10


def test_scalar_closed_form():
    a, b, dt = -3.0, 2.0, 0.2
    ad, bd = fdcontrol.c2d_zoh(np.array([[a]]), np.array([[b]]), dt)
    assert ad[0, 0] == pytest.approx(np.exp(a * dt), rel=1e-14)
    assert bd[0, 0] == pytest.approx((np.exp(a * dt) - 1.0) / a * b, rel=1e-13)


@pytest.mark.parametrize(
    ("a", "b", "dt", "exc", "needle"),
    [
        (np.zeros((2, 3)), np.zeros((2, 1)), 0.1, errors.ShapeError, "`A`"),
        (np.zeros((2, 2)), np.zeros((3, 1)), 0.1, errors.ShapeError, "`B`"),
        (np.zeros(2), np.zeros((2, 1)), 0.1, errors.ShapeError, "`A`"),
        (np.eye(2, dtype=np.int64), np.zeros((2, 1)), 0.1, errors.InputError, "`A`"),
        (
            np.array([[0.0, np.nan], [0.0, 0.0]]),
            np.zeros((2, 1)),
            0.1,
            errors.NonFiniteError,
            "[0, 1]",
        ),
        (np.zeros((2, 2)), np.array([[np.inf], [0.0]]), 0.1, errors.NonFiniteError, "`B`"),
        (np.zeros((2, 2)), np.zeros((2, 1)), 0.0, errors.ParameterError, "`dt`"),
        (np.zeros((2, 2)), np.zeros((2, 1)), -1.0, errors.ParameterError, "`dt`"),
        (np.zeros((2, 2)), np.zeros((2, 1)), float("nan"), errors.ParameterError, "`dt`"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(a, b, dt, exc, needle):
    with pytest.raises(exc) as info:
        fdcontrol.c2d_zoh(a, b, dt)
    assert isinstance(info.value, ValueError)
    assert needle in str(info.value)


# --- the one discretisation entry, `_core.discretize` ------------------------------------------


def test_discretize_zoh_is_c2d_zoh_bit_for_bit():
    a, b = _random_system(np.random.default_rng(8), 5, 3)
    for got, ref in zip(
        _core.discretize(a, b, 0.02, "zoh"), fdcontrol.c2d_zoh(a, b, 0.02), strict=True
    ):
        np.testing.assert_array_equal(got, ref)


def test_discretize_rk4_is_the_closed_form_of_one_rk4_step():
    a, b = _random_system(np.random.default_rng(9), 4, 2)
    h = 0.05
    ha = a * h
    p = np.eye(4) + ha / 2 + ha @ ha / 6 + ha @ ha @ ha / 24
    ad, bd = _core.discretize(a, b, h, "rk4")
    np.testing.assert_allclose(ad, np.eye(4) + ha @ p, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(bd, h * p @ b, rtol=1e-13, atol=1e-15)


def test_discretize_names_a_bad_method_or_an_overflowing_rk4_step():
    a, b = np.eye(2), np.ones((2, 1))
    with pytest.raises(errors.ParameterError, match="`method` = 'tustin'"):
        _core.discretize(a, b, 0.1, "tustin")
    assert _core.METHODS == ("zoh", "rk4")
    with pytest.raises(errors.ParameterError, match=r"`dt`.*RK4 step matrix .* overflows"):
        _core.discretize(1e300 * a, b, 1e10, "rk4")
