"""Frequency weights: validation (typed errors naming the weight), makeweight and the
first/second-order forms against closed forms and scipy/python-control frequency responses."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

from fdcontrol.errors import InputError, ParameterError, ShapeError
from fdcontrol.weighted.weights import (
    Weight,
    as_weight,
    first_order,
    makeweight,
    second_order,
    series,
)


def gain(w: Weight, omega: float) -> float:
    """|W(jω)| of a SISO weight from its realisation, written out here."""
    if w.n == 0:
        return float(abs(w.D[0, 0]))
    h = w.C @ np.linalg.solve(1j * omega * np.eye(w.n) - w.A, w.B) + w.D
    return float(abs(h[0, 0]))


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize(
    ("dc", "hf", "mag"), [(10.0, 0.1, 1.0), (0.01, 5.0, 1.0), (1.0, 0.02, 0.5)]
)
def test_makeweight_passes_its_three_gains(order, dc, hf, mag):
    w = makeweight(dc, 3.0, hf, magnitude=mag, order=order)
    assert w.n == order
    assert gain(w, 0.0) == pytest.approx(dc, rel=1e-12)
    assert gain(w, 3.0) == pytest.approx(mag, rel=1e-12)
    assert gain(w, 1e12) == pytest.approx(hf, rel=1e-6)
    # monotone between the two shelves (first-order factors)
    sweep = [gain(w, x) for x in np.geomspace(1e-3, 1e4, 60)]
    assert np.all(np.diff(sweep) <= 1e-12) if dc > hf else np.all(np.diff(sweep) >= -1e-12)


def test_makeweight_refuses_a_magnitude_outside_the_shelves():
    with pytest.raises(ParameterError, match="strictly between"):
        makeweight(1.0, 2.0, 0.1)  # crossover magnitude 1 is not strictly inside (0.1, 1)
    with pytest.raises(ParameterError, match="crossover"):
        makeweight(10.0, -1.0, 0.1)
    with pytest.raises(ParameterError, match="order"):
        makeweight(10.0, 1.0, 0.1, order=0)


def test_first_and_second_order_forms_against_their_transfer_functions():
    w1 = first_order(2.0, 5.0, 0.1)
    for om in (0.0, 1.0, 5.0, 50.0):
        s = 1j * om
        assert gain(w1, om) == pytest.approx(abs((0.1 * s + 2.0 * 5.0) / (s + 5.0)), rel=1e-12)
    w2 = second_order(3.0, 4.0, 0.3, hf=0.5)
    poles = np.linalg.eigvals(w2.A)
    assert np.sort_complex(poles) == pytest.approx(np.sort_complex(np.roots([1, 2.4, 16])))
    assert gain(w2, 0.0) == pytest.approx(3.0)
    assert gain(w2, 1e9) == pytest.approx(0.5, rel=1e-6)
    low = second_order(1.0, 10.0)
    assert gain(low, 10.0) == pytest.approx(1 / np.sqrt(2), rel=1e-12)  # Butterworth at corner


def test_as_weight_accepts_what_control_engineers_write():
    num, den = [1.0, 2.0], [1.0, 5.0]
    by_pair = as_weight((num, den), "W")
    by_scipy = as_weight(scipy.signal.lti(num, den), "W")
    by_tf = as_weight(control.tf(num, den), "W")
    by_ss = as_weight(control.ss(control.tf(num, den)), "W")
    for w in (by_scipy, by_tf, by_ss):
        for om in (0.0, 1.0, 30.0):
            assert gain(w, om) == pytest.approx(gain(by_pair, om), rel=1e-12)
    assert as_weight(2.0, "W", 3).D == pytest.approx(2.0 * np.eye(3))
    per_channel = as_weight([1.0, (num, den)], "W")
    assert (per_channel.inputs, per_channel.outputs, per_channel.n) == (2, 2, 1)
    assert as_weight(np.ones((2, 3)), "W", 3, side="inputs").D.shape == (2, 3)


@pytest.mark.parametrize(
    ("value", "kind", "words"),
    [
        (([1.0], [1.0, -1.0]), ParameterError, "not stable"),
        (([1.0], [1.0, 0.0]), ParameterError, "not stable"),  # an integrator
        (([1.0, 0.0, 0.0], [1.0, 1.0]), ParameterError, "improper"),
        (scipy.signal.dlti([1.0], [1.0, -0.5], dt=0.01), ParameterError, "discrete-time"),
        (control.tf([1.0], [1.0, -0.5], 0.01), ParameterError, "discrete-time"),
        (([1.0], [0.0]), ParameterError, "zero denominator"),
        ("fast", InputError, "cannot use"),
    ],
)
def test_bad_weights_raise_a_typed_error_naming_the_weight(value, kind, words):
    with pytest.raises(kind, match=words) as info:
        as_weight(value, "W_effort")
    assert "W_effort" in str(info.value)


def test_wrong_size_is_a_shape_error_naming_the_weight():
    with pytest.raises(ShapeError, match=r"W_e.*2 x 2"):
        as_weight(np.eye(3), "W_e", 2)
    with pytest.raises(ShapeError, match="W_d"):
        as_weight(np.ones((3, 1)), "W_d", 2, side="outputs")


def test_series_is_the_product_of_responses():
    a, b = first_order(1.0, 2.0, 0.1), second_order(2.0, 7.0, 0.4, 0.2)
    both = series([a, b], "ab")
    for om in (0.1, 2.0, 7.0, 100.0):
        assert gain(both, om) == pytest.approx(gain(a, om) * gain(b, om), rel=1e-10)


# ------------------------------------------- issue 30, item 11: typed errors and budgets


@pytest.mark.parametrize(
    ("build", "dc", "hf"),
    [
        (lambda: makeweight(1e-3, 1e190, 10.0), 1e-3, 10.0),  # pole near 1e190 rad/s
        (lambda: second_order(1.0, 1e200), 1.0, 0.0),
        (lambda: first_order(1e200, 1e200), 1e200, 0.0),
        (lambda: second_order(2.0, 1e150, 0.5, hf=1e-3), 2.0, 1e-3),
    ],
)
def test_extreme_but_representable_weights_are_built_without_overflow(build, dc, hf):
    w = build()
    assert np.all(np.isfinite(w.A)) and np.all(np.isfinite(w.C))
    assert gain(w, 0.0) == pytest.approx(dc, rel=1e-12)  # D - C A⁻¹ B, closed form: dc
    assert w.D[0, 0] == pytest.approx(hf, rel=1e-12)  # the gain at infinite frequency


def test_the_makeweight_crossover_holds_at_an_extreme_frequency():
    w = makeweight(1e-3, 1e190, 10.0)
    assert gain(w, 1e190) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(
    ("build", "words"),
    [
        (lambda: makeweight(1e200, 1.0, 1e-3), r"are 1e\+203 apart, more than 1e\+12"),
        (lambda: makeweight(1e-3, 1.0, 1e200), "lost to rounding"),
        (lambda: first_order(1e12, 1.0, 1e-3), "lost to rounding"),
        (lambda: second_order(1e-9, 1.0, 0.5, 1e9), "lost to rounding"),
        (lambda: makeweight(1e6, 1e-200, 0.1), r"pole at 9.94987e-207 rad/s.*integrator"),
        (lambda: makeweight(2.0, 1e305, 1.0, magnitude=2.0 - 4e-15), "pole at inf rad/s"),
        (lambda: second_order(1.0, 1e200, 1e200), r"2ζω = inf"),
        (lambda: makeweight(10.0, 1.0, 0.1, order=10_000), r"order.*1\.\.10, got 10000"),
        (lambda: makeweight(10.0, 1.0, 0.1, order=10**9), r"1\.\.10, got 1000000000"),
        (lambda: makeweight(10.0, 1.0, 0.1, order=2.0), "integer"),
        (lambda: as_weight(2.0, "W_e", size=2.5), r"`size` must be an integer >= 1, got 2\.5"),
        (lambda: as_weight(2.0, "W_e", size=True), "`size` must be an integer"),
        (lambda: as_weight(2.0, "W_e", size=0), r"1\.\.4096"),
        (lambda: as_weight(2.0, "W_e", size=100_000), r"`size` = 100000 must lie in 1\.\.4096"),
        (lambda: as_weight(([1.0], [1.0, 1.0]), "W_e", size=4000), "states, more than"),
        (lambda: as_weight([1.0] * 5000, "W_e"), "5000 channels, more than"),
    ],
)
def test_overflow_and_sizes_are_parameter_errors_not_crashes(build, words):
    with pytest.raises(ParameterError, match=words):
        build()


@pytest.mark.parametrize(
    "value",
    [
        (np.array([1.0 + 2.0j, 1.0]), [1.0, 2.0]),
        ([1.0, 1.0], np.array([1.0, 2.0 + 1e-3j])),
        (np.array([1.0 + 0.0j]), [1.0, 2.0]),  # complex dtype, even with zero imaginary part
    ],
)
def test_a_complex_coefficient_is_refused_not_truncated(value):
    with pytest.raises(InputError, match=r"`W_e (numerator|denominator)` is complex"):
        as_weight(value, "W_e")


def test_makeweight_of_the_highest_order_passes_its_gains():
    w = makeweight(1e4, 3.0, 1e-4, order=10)  # a pole of multiplicity 10 is still stable
    assert w.n == 10
    assert gain(w, 0.0) == pytest.approx(1e4, rel=1e-9)
    assert gain(w, 3.0) == pytest.approx(1.0, rel=1e-9)


# ---------------------------------- issue 30, item 13: a stiff stable weight is stable


def test_a_stable_weight_with_a_tiny_leading_coefficient_is_accepted():
    # 1/(1e-12 s² + s + 1): poles near -1 and -1e12; its A has norm 1e12, and a margin
    # relative to ‖A‖ called the pole at -1 "Re >= 0"
    w = as_weight(([1.0], [1e-12, 1.0, 1.0]), "W_e")
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(w.A).real), [-1e12, -1.0], rtol=1e-9)
    for omega in (0.0, 1.0, 1e3, 1e9):
        s = 1j * omega
        assert gain(w, omega) == pytest.approx(abs(1 / (1e-12 * s**2 + s + 1)), rel=1e-9)
    with pytest.raises(ParameterError, match="not stable"):  # an integrator still is not
        as_weight(([1.0], [1e-12, 1.0, 0.0]), "W_e")
