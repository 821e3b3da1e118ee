"""Ride comfort the railway way: the ISO 2631-1 weighting Wk and frequency-weighted RMS values.

ISO 2631-1:1997 (Annex A, Table A.1; the same parameters in ISO 8041:2005) defines the
frequency weighting ``Wk`` for vertical (z-axis) whole-body vibration of a seated or standing
person as the product of four factors in the Laplace variable ``p = j 2π f``:

* band limiting, a 2nd-order Butterworth high-pass at ``f1`` and low-pass at ``f2``:
  ``H_h = 1/(1 + √2 ω1/p + (ω1/p)²)``, ``H_l = 1/(1 + √2 p/ω2 + (p/ω2)²)``;
* the acceleration-velocity transition ``H_t = (1 + p/ω3)/(1 + p/(Q4 ω4) + (p/ω4)²)``;
* the upward step ``H_s = (1 + p/(Q5 ω5) + (p/ω5)²)/(1 + p/(Q6 ω6) + (p/ω6)²)·(ω5/ω6)²``;

with ``f1 = 0.4 Hz``, ``f2 = 100 Hz``, ``Q1 = Q2 = 1/√2``, ``f3 = f4 = 12.5 Hz``,
``Q4 = 0.63``, ``f5 = 2.37 Hz``, ``Q5 = 0.91``, ``f6 = 3.35 Hz``, ``Q6 = 0.91``, ``K = 1``.
:func:`wk_state_space` realises the product (8 states; :func:`wk_comfort_band` the 4-state
transition-and-step part that shapes 1-40 Hz, for use as a design weight).

The comfort figure of merit is the frequency-weighted RMS acceleration
``a_w = (∫₀^∞ |Wk(f)|² S_a(f) df)^½`` (m/s²) of ISO 2631-1 §6.4: :func:`spectral_rms`
evaluates such integrals for a linear system driven by white noise, with the rear bogie's
input a pure delay of the front's (:func:`delayed_pair_rms`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.signal

from fdcontrol.errors import ParameterError


@dataclass(frozen=True)
class WkParameters:
    """The ISO 2631-1 Table A.1 parameters of ``Wk`` (frequencies in Hz)."""

    f1: float = 0.4
    f2: float = 100.0
    q1: float = 1 / math.sqrt(2)
    q2: float = 1 / math.sqrt(2)
    f3: float = 12.5
    f4: float = 12.5
    q4: float = 0.63
    f5: float = 2.37
    q5: float = 0.91
    f6: float = 3.35
    q6: float = 0.91
    k: float = 1.0


WK = WkParameters()


def _factors(p: WkParameters = WK) -> list[tuple[list[float], list[float]]]:
    """``(num, den)`` in descending powers of ``s`` (rad/s) of ``H_h, H_l, H_t, H_s``."""
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * f for f in (p.f1, p.f2, p.f3, p.f4, p.f5, p.f6))
    high = ([1.0, 0.0, 0.0], [1.0, w1 / p.q1, w1**2])
    low = ([w2**2], [1.0, w2 / p.q2, w2**2])
    transition = ([w4**2 / w3, w4**2], [1.0, w4 / p.q4, w4**2])
    step = ([p.k, p.k * w5 / p.q5, p.k * w5**2], [1.0, w6 / p.q6, w6**2])
    return [high, low, transition, step]


def wk_gain(frequency_hz) -> np.ndarray:
    """``|Wk(j 2π f)|`` from the standard's four factors, at ``frequency_hz`` (Hz, > 0)."""
    f = np.asarray(frequency_hz, dtype=float)
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ParameterError("`frequency_hz` must hold finite frequencies > 0 Hz")
    s = 2j * np.pi * f
    out = np.ones_like(s)
    for num, den in _factors():
        out = out * np.polyval(num, s) / np.polyval(den, s)
    return np.abs(out)


def _cascade(factors) -> scipy.signal.StateSpace:
    num, den = np.array([1.0]), np.array([1.0])
    for n, d in factors:
        num, den = np.polymul(num, n), np.polymul(den, d)
    return scipy.signal.StateSpace(*scipy.signal.tf2ss(num, den))


def wk_state_space() -> scipy.signal.StateSpace:
    """``Wk(s)`` (s in rad/s) as an 8-state continuous ``scipy.signal.StateSpace``: input an
    acceleration (m/s²), output the weighted acceleration (m/s²)."""
    return _cascade(_factors())


def wk_comfort_band() -> scipy.signal.StateSpace:
    """The a-v transition and upward step of ``Wk`` without the band limiting (4 states):
    it leaves out only the band-limiting factors, so it is within 1.3 % of ``Wk`` from 1 to
    40 Hz (18 % high at 0.5 and 80 Hz): a design weight with half the states."""
    return _cascade(_factors()[2:])


def spectral_rms(response, density: float, omega: np.ndarray) -> np.ndarray:
    """RMS of each output of a system driven by white noise, by the trapezoidal rule in ω.

    ``response(omega)`` gives ``G(jω)`` of shape ``(len(omega), p, m)``; every input is an
    independent white noise of one-sided density ``density`` (unit²/Hz). The variance of
    output ``i`` is ``∫ Σ_j |G_ij(j 2π f)|² S df`` over ``f = ω/2π``; ``omega`` (rad/s) must
    cover the band where ``G`` matters (the tails beyond are dropped).
    """
    g = response(omega)
    integrand = np.sum(np.abs(g) ** 2, axis=2) * density
    return np.sqrt(scipy.integrate.trapezoid(integrand, omega / (2 * np.pi), axis=0))


def delayed_pair_rms(response, density: float, delay: float, omega: np.ndarray) -> np.ndarray:
    """RMS of each output when input 1 is input 0 delayed by ``delay`` seconds.

    ``response(omega)`` gives ``G(jω)`` with (at least) two inputs, the front and rear track
    velocities; one white noise ``w`` of one-sided density ``density`` drives
    ``[w(t); w(t − delay)]``, so the output is ``(G_0 + G_1 e^{−jωτ}) w`` (the delay is exact,
    not approximated).
    """
    g = response(omega)
    combined = g[:, :, 0] + g[:, :, 1] * np.exp(-1j * omega * delay)[:, None]
    return spectral_rms(lambda _: combined[:, :, None], density, omega)
