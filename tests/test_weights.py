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
