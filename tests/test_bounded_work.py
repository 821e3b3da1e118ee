"""Bounded work (issue 19): the ZOH of many inputs on few states costs O(n³ + n²·m) through
the state-sized exponential, checked against scipy; sizes beyond the budgets are refused by
shape, before any copy, with a typed error naming the argument."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import fdcontrol
from fdcontrol import _core, errors
from fdcontrol.controller_file import load_controller, save_controller
from random_systems import random_controller


def _full_van_loan(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """scipy's exponential of the whole ``[[A, B], [0, 0]] dt``: the textbook form."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a * dt, b * dt
    e = scipy.linalg.expm(aug)
    return e[:n, :n], e[:n, n:]


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 8),
    extra=st.integers(1, 60),
    log_dt=st.floats(-3, 0),
    seed=st.integers(0, 2**32 - 1),
)
def test_many_inputs_match_scipy_full_exponential(n, extra, log_dt, seed):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal((n, n + extra))
    dt = 10.0**log_dt
    ad, bd = _core.discretize(a, b, dt, "zoh")
    want_a, want_b = _full_van_loan(a, b, dt)
    assert np.linalg.norm(ad - want_a) <= 1e-13 * np.linalg.norm(want_a)
    assert np.linalg.norm(bd - want_b) <= 1e-13 * np.linalg.norm(want_b)


def test_the_issue_case_6_states_3000_inputs_matches_scipy():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((6, 6)) - 3 * np.eye(6)
    b = rng.standard_normal((6, 3000))
    ad, bd = fdcontrol.c2d_zoh(a, b, 1e-3)
    # Column j of Bd depends on column j of B alone: scipy's full form, 50 columns at a time
    # (the whole 3006 x 3006 exponential takes scipy ~20 s).
    for j in range(0, 3000, 50):
        want_a, want_b = _full_van_loan(a, b[:, j : j + 50], 1e-3)
        np.testing.assert_allclose(ad, want_a, rtol=0, atol=1e-14)
        np.testing.assert_allclose(bd[:, j : j + 50], want_b, rtol=0, atol=1e-16)


@pytest.mark.parametrize("func", ["c2d_zoh", "discretize"])
def test_a_zero_stride_view_of_a_huge_shape_is_refused_before_any_copy(func):
    a = np.zeros((6, 6))
    huge = np.broadcast_to(np.float64(1.0), (6, 2**40))
    call = getattr(_core, func)
    args = (a, huge, 0.01) if func == "c2d_zoh" else (a, huge, 0.01, "zoh")
    with pytest.raises(errors.InputError, match="budget of 268435456 entries") as info:
        call(*args)
    assert "`B`" in str(info.value)


def test_every_matrix_argument_is_checked_by_size_before_the_copy():
    # 2**29 entries held in 8 bytes: refused by shape as `A`, not copied.
    huge = np.broadcast_to(np.float64(0.0), (2**15, 2**14))
    with pytest.raises(errors.ShapeError, match=r"`a` has shape \(32768, 16384\): more than"):
        _core.ObserverController(
            a=huge,
            b_u=np.zeros((1, 1)),
            b_y=np.zeros((1, 1)),
            c=np.zeros((1, 1)),
            d=np.zeros((1, 1)),
            c_r=np.zeros((1, 1)),
            d_ru=np.zeros((1, 1)),
            d_ry=np.zeros((1, 1)),
        )


def test_an_exponential_over_the_budget_is_refused_by_shape():
    n = _core.MAX_EXPM_ORDER // 2 + 1
    # Views of one zero: nothing of this size exists, and nothing is allocated.
    a = np.broadcast_to(np.float64(0.0), (n, n))
    b = np.broadcast_to(np.float64(0.0), (n, n + 1))
    with pytest.raises(errors.ParameterError, match="exceeds the budget of order 1024"):
        _core.discretize(a, b, 0.1, "zoh")


@pytest.mark.parametrize("ny", [4000, 16000])
def test_a_controller_with_thousands_of_measurements_discretises_and_saves(ny, tmp_path):
    """Issue 19: ny = 4000 ran 20 s at 863 MB and ny = 16000 aborted; the ZOH now works on
    the 2n-order exponential. Checked against scipy's full form on a slice of columns."""
    k = random_controller(7, (4, 2, ny, 1), a_scale=0.5)
    path = save_controller(tmp_path / "wide.json", k, discrete_dt=0.01)
    discrete = load_controller(path).discrete
    b = np.hstack([k.b_u, k.b_y])
    for j in (0, 2, ny // 2, ny + 1):
        _, want = _full_van_loan(k.a, b[:, j : j + 1], 0.01)
        got = np.hstack([discrete.b_u, discrete.b_y])[:, j : j + 1]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


# ----------------------------------------- issue 30, item 10: the Python boundary's budget

ROWS = 2**40  # a zero-stride view: 8 bytes of memory, 2^40 samples claimed


def _rows(cols: int, dtype=np.float64) -> np.ndarray:
    return np.broadcast_to(np.zeros(cols, dtype=dtype), (ROWS, cols))


def _square(dtype=np.float64) -> np.ndarray:
    return np.broadcast_to(np.zeros(1, dtype=dtype), (2**20, 2**20))


def _small_pair():
    k = random_controller(3, (2, 1, 2, 1))
    ones = np.ones((2, 1))
    plant = fdcontrol.Plant(A=-np.eye(2), B=ones, Bd=ones, Bf=ones, C=np.eye(2), Cz=np.eye(2))
    return plant, k


CASES = {
    "DiscreteController.run": ("y", lambda p, k: k.discretize(0.01).run(_rows(2))),
    "Cusum.run": ("r", lambda p, k: fdcontrol.Cusum(k=[0.1], h=5.0).run(_rows(1))),
    "Cusum.run of integers": (
        "r",
        lambda p, k: fdcontrol.Cusum(k=[0.1], h=5.0).run(_rows(1, np.int64)),
    ),
    "hinf_norm": (
        "A",
        lambda p, k: fdcontrol.hinf_norm(
            _square(), np.zeros((2**20, 1)), np.zeros((1, 2**20)), np.zeros((1, 1))
        ),
    ),
    "hinf_norm wide": (
        "B",
        lambda p, k: fdcontrol.hinf_norm(
            -np.eye(2),
            np.broadcast_to(0.0, (2, ROWS)),
            np.zeros((1, 2)),
            np.broadcast_to(0.0, (1, ROWS)),
        ),
    ),
    "Plant": ("A", lambda p, k: fdcontrol.Plant(A=_square())),
    "Plant of integers": ("A", lambda p, k: fdcontrol.Plant(A=_square(np.int64))),
    "ObserverController": ("a", lambda p, k: k.replace(a=_square())),
    "simulate": ("d", lambda p, k: fdcontrol.simulate(p, k, _rows(1), None, 0.01)),
    "simulate_open_loop": (
        "u",
        lambda p, k: fdcontrol.simulate_open_loop(p, None, _rows(1), None, 0.01),
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_zero_stride_view_of_2_40_rows_is_a_typed_error_naming_the_argument(case):
    name, call = CASES[case]
    plant, k = _small_pair()
    with pytest.raises(errors.ShapeError, match=rf"`{name}` has shape .*budget of 268435456"):
        call(plant, k)


def test_results_larger_than_the_budget_are_refused_before_the_run_allocates_them():
    # 2^24 samples of one measurement fit the budget; 32 controls per sample do not
    rows = np.broadcast_to(np.zeros(1), (2**24, 1))
    k = random_controller(4, (2, 32, 1, 1)).discretize(0.01)
    with pytest.raises(errors.ShapeError, match=r"`u` for the 16777216 samples of `y` would"):
        k.run(rows)
    one, row = np.ones((40, 1)), np.ones((1, 40))
    plant = fdcontrol.Plant(A=-np.eye(40), B=one, Bd=one, Bf=np.zeros((40, 0)), C=row, Cz=row)
    with pytest.raises(errors.ShapeError, match=r"`x` for the 16777216 samples of `d`"):
        fdcontrol.simulate_open_loop(plant, rows, None, None, 0.01)
    # within the budget the same views run (a smaller piece, the state carried over)
    u, r = k.run(np.broadcast_to(np.zeros(1), (1000, 1)))
    assert u.shape == (1000, 32) and r.shape == (1000, 1)
