"""The delayed-input H∞ norm and the Padé delay models, against closed forms, scipy's Padé
coefficients and the level-set norm of Padé models of growing order."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.interpolate
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.analysis import delayed_norm as dn
from fdcontrol.analysis.delayed_norm import delayed_input_norm, pade_input_norm, with_delayed_input
from fdcontrol.analysis.norms import freqresp
from fdcontrol.systems.pade import pade_delay, pade_order, pade_phase_error

FIRST_ORDER = (np.array([[-1.0]]), np.array([[1.0, 1.0]]), np.array([[1.0]]), np.zeros((1, 2)))


def closed_form_peak(f) -> float:
    """``max f`` on [0, 60] rad/s by a 1e-5 rad/s grid and a bounded refinement."""
    w = np.linspace(0.0, 60.0, 6_000_001)
    i = int(np.argmax(f(w)))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    res = scipy.optimize.minimize_scalar(
        lambda x: -f(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}
    )
    return max(float(f(w[i])), -float(res.fun))


@pytest.mark.parametrize("tau", [0.3, 2.0, 10.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_first_order_pair_matches_its_closed_form(tau, sign):
    """T_f = 1/(s+1), T_r = ±1/(s+1): |1 ± e^{−jωτ}| / |jω + 1|."""
    a, b, c, d = FIRST_ORDER
    b = b * np.array([[1.0, sign]])
    result = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=tau)

    def f(w):
        return np.abs(1 + sign * np.exp(-1j * w * tau)) / np.abs(1j * w + 1)

    assert result.norm == pytest.approx(closed_form_peak(f), rel=1e-9)
    assert f(result.frequency) == pytest.approx(result.norm, rel=1e-9)  # attained there
    assert result.independent == pytest.approx(math.sqrt(2.0), rel=1e-8)
    assert result.norm <= result.bound * (1 + 1e-12) and result.tail_bound < result.norm


def test_a_third_input_and_a_second_output_against_a_dense_sweep():
    """Two states, three inputs (the third independent), two outputs, lead/lag swapped in
    the column order: the norm equals a 1e-4 rad/s sweep of σ̄ of the delayed matrix."""
    a = np.array([[-0.3, 2.0], [-2.0, -0.3]])
    b = np.array([[0.4, 1.0, 0.2], [1.0, -0.5, 0.1]])
    c = np.array([[1.0, 0.3], [0.0, 1.0]])
    d = np.array([[0.0, 0.05, 0.01], [0.02, 0.0, 0.0]])
    tau = 0.7
    result = delayed_input_norm(a, b, c, d, lead=1, lag=0, delay=tau)
    w = np.linspace(0.0, 40.0, 400_001)
    g = freqresp(a, b, c, d, w)
    combined = np.stack(
        [g[:, :, 1] + g[:, :, 0] * np.exp(-1j * w * tau)[:, None], g[:, :, 2]], axis=2
    )
    swept = np.max(np.linalg.norm(combined, 2, axis=(1, 2)))
    assert result.norm >= swept * (1 - 1e-12)
    assert result.norm == pytest.approx(swept, rel=1e-6)


def test_a_feedthrough_limit_is_approached_at_infinite_frequency():
    """T_f = 1, T_r = s/(s+1): |1 + e^{−jωτ} jω/(jω+1)| < 2 at every finite ω, and its sup,
    2, is the high-frequency limit max over |θ| = 1 of |1 + θ|."""
    a, b, c, d = np.array([[-1.0]]), np.array([[0.0, 1.0]]), np.array([[-1.0]]), np.ones((1, 2))
    result = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=0.5)
    assert result.norm == pytest.approx(2.0, rel=1e-9) and result.frequency == np.inf


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), tau=st.floats(0.05, 3.0))
def test_the_norm_lies_between_the_padé_and_the_square_root_two_bound(seed, tau):
    """Random stable systems: the sweep is at least the order-32 Padé model's norm less a
    small phase-error allowance, agrees with it, and never exceeds √2 ‖G‖∞."""
    rng = np.random.default_rng(seed)
    n = 4
    a = rng.standard_normal((n, n)) - 3.0 * np.eye(n)
    a -= max(0.0, np.max(np.linalg.eigvals(a).real) + 0.2) * np.eye(n)
    b, c = rng.standard_normal((n, 3)), rng.standard_normal((2, n))
    d = 0.1 * rng.standard_normal((2, 3))
    result = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=tau)
    pade = pade_input_norm(a, b, c, d, lead=0, lag=1, delay=tau, order=32)
    assert result.norm == pytest.approx(pade, rel=1e-4)
    assert result.norm <= result.bound * (1 + 1e-9)


def test_padé_level_set_norm_converges_to_the_sweep_as_the_order_grows():
    """A resonance at 3 rad/s with τ = 2 s (ωτ = 6 at the peak): the Padé error
    falls with the order and is below 1e-8 from N = 16."""
    a = np.array([[-0.2, 3.0], [-3.0, -0.2]])
    b, c, d = np.array([[0.0, 0.0], [1.0, 0.7]]), np.array([[1.0, 0.0]]), np.zeros((1, 2))
    exact = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=2.0).norm
    errors_by_order = [
        abs(pade_input_norm(a, b, c, d, lead=0, lag=1, delay=2.0, order=n) - exact) / exact
        for n in (2, 4, 8, 16, 24)
    ]
    assert errors_by_order[0] > 1e-3 and max(errors_by_order[3:]) < 1e-8
    assert errors_by_order[2] < errors_by_order[0]


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_padé_model_equals_scipy_padé_coefficients(order):
    tau = 0.345
    p, q = scipy.interpolate.pade(
        [(-tau) ** k / math.factorial(k) for k in range(2 * order + 1)], order
    )
    w = np.linspace(0.0, 40.0, 401)
    a, b, c, d = pade_delay(tau, order)
    ours = freqresp(a, b, c, d, w)[:, 0, 0]
    np.testing.assert_allclose(ours, p(1j * w) / q(1j * w), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("order", [4, 18, 40])
def test_padé_model_is_all_pass_and_its_phase_error_is_the_unwrapped_one(order):
    tau = 0.345
    w = np.linspace(0.0, 1.5 * order / tau, 3001)
    a, b, c, d = pade_delay(tau, order)
    p = freqresp(a, b, c, d, w)[:, 0, 0]
    np.testing.assert_allclose(np.abs(p), 1.0, atol=1e-12)
    unwrapped = np.abs(np.unwrap(np.angle(p)) + w * tau)
    np.testing.assert_allclose(pade_phase_error(tau, order, w), unwrapped, atol=1e-9)


@pytest.mark.parametrize(
    ("tau", "band", "tolerance"), [(0.345, 86.1, 0.1), (0.271, 50.0, 0.01), (0.633, 86.1, 0.1)]
)
def test_padé_order_is_the_smallest_within_the_phase_tolerance(tau, band, tolerance):
    n = pade_order(tau, band, tolerance)
    w = np.linspace(0.0, band, 20_001)
    assert np.max(pade_phase_error(tau, n, w)) <= tolerance
    assert np.max(pade_phase_error(tau, n - 1, w)) > tolerance


def test_series_connection_matches_its_frequency_response():
    a, b, c, d = FIRST_ORDER
    model = pade_delay(0.5, 3)
    system = with_delayed_input(a, b, c, d, lead=0, lag=1, model=model)
    w = np.linspace(0.0, 10.0, 51)
    p = freqresp(*model, w)[:, 0, 0]
    expected = (1 + p) / (1j * w + 1)
    np.testing.assert_allclose(freqresp(*system, w)[:, 0, 0], expected, rtol=1e-12)


def test_ill_conditioned_eigenvectors_use_the_linear_solves(monkeypatch):
    """The modal evaluation and the solves give the same norm (MODAL_COND forced to 0)."""
    a = np.array([[-1.0, 50.0], [0.0, -1.1]])
    b, c, d = np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 2))
    modal = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=1.3)
    monkeypatch.setattr(dn, "MODAL_COND", 0.0)
    solved = delayed_input_norm(a, b, c, d, lead=0, lag=1, delay=1.3)
    assert solved.norm == pytest.approx(modal.norm, rel=1e-10)


def test_unstable_system_has_an_infinite_norm():
    a, b, c, d = FIRST_ORDER
    assert delayed_input_norm(-a, b, c, d, lead=0, lag=1, delay=1.0).norm == np.inf


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"lead": 0, "lag": 0, "delay": 1.0}, "`lead` and `lag`"),
        ({"lead": 0, "lag": 2, "delay": 1.0}, "`lag`"),
        ({"lead": 0.0, "lag": 1, "delay": 1.0}, "`lead`"),
        ({"lead": 0, "lag": 1, "delay": -1.0}, "`delay`"),
        ({"lead": 0, "lag": 1, "delay": float("nan")}, "`delay`"),
    ],
)
def test_bad_arguments_are_parameter_errors_naming_them(kwargs, name):
    with pytest.raises(errors.ParameterError, match=name):
        delayed_input_norm(*FIRST_ORDER, **kwargs)


def test_bad_padé_arguments_are_parameter_errors():
    with pytest.raises(errors.ParameterError, match="`order`"):
        pade_delay(1.0, 0)
    with pytest.raises(errors.ParameterError, match="`delay`"):
        pade_delay(0.0, 3)
    with pytest.raises(errors.ParameterError, match="no Padé order"):
        pade_order(1.0, 500.0, 1e-3)
    with pytest.raises(errors.ShapeError):
        delayed_input_norm(
            np.eye(2), np.ones((3, 2)), np.ones((1, 2)), np.zeros((1, 2)), lead=0, lag=1, delay=1.0
        )
