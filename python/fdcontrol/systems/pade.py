"""Padé models of a pure delay ``e^{−sτ}``: the diagonal ``[N/N]`` approximant as a state
space, its phase error, and the order a phase tolerance asks for.

The ``[N/N]`` Padé approximant of ``e^{−sτ}`` is ``Q(−s)/Q(s)`` with
``Q(s) = Σ_k (2N−k)! N! / ((2N)! k! (N−k)!) (sτ)^k`` (Baker & Graves-Morris, *Padé
Approximants*, 1996, §1.2), and ``Q(s) ∝ θ_N(sτ/2)`` for the reverse Bessel polynomial
``θ_N``, whose roots ``x_i`` are the poles of the delay-normalised Bessel filter
(``scipy.signal.besselap(N, norm="delay")``, computed there to full accuracy for high
orders). So the poles are ``p_i = 2 x_i / τ``, the zeros ``−p_i``, and

.. math::  P_N(s) = \\prod_i \\frac{-s - p_i}{s - p_i},\\qquad |P_N(jω)| = 1,

an all-pass of unit DC gain whose only error is in phase. It is realised here as a cascade
of first- and second-order all-pass sections (real arithmetic, every entry of the order of
``|p_i|``), which stays well conditioned at orders where the polynomial coefficients of
``Q`` would span hundreds of decades.

The phase error ``φ_N(ω) + ωτ`` (``φ_N`` the unwrapped phase of ``P_N(jω)``) is computed
exactly from the poles: with ``p = −a + jb``, the factor's phase is
``−atan((ω + b)/a) − atan((ω − b)/a)``. It grows with ``ωτ`` as ``(ωτ)^{2N+1}`` at first and
stays below 0.1 rad for ``ωτ`` up to about ``1.1 N`` (N = 1), ``1.6 N`` (N = 8), ``1.8 N``
(N = 32); :func:`pade_order` checks the error numerically.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from fdcontrol.errors import ParameterError

#: Largest order accepted: ``scipy.signal.besselap``'s root finder converges for every order
#: up to 84 (not from 85 on, scipy 1.17), and a design model with more delay states than
#: this is not a sensible request.
MAX_ORDER = 80
#: Frequencies per unit of ``ωτ`` at which :func:`pade_order` checks the phase error.
CHECK_POINTS_PER_RADIAN = 50


def check_delay(delay) -> None:
    """Raise ``ParameterError`` unless ``delay`` is a finite number of seconds ``> 0``."""
    if isinstance(delay, bool) or not isinstance(delay, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`delay` must be a number of seconds, got {delay!r}")
    if not (math.isfinite(delay) and delay > 0):
        raise ParameterError(f"`delay` must be finite and > 0 s, got {delay!r}")


def _check_delay_order(delay, order) -> None:
    check_delay(delay)
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise ParameterError(f"`order` must be an integer, got {order!r}")
    if not 1 <= order <= MAX_ORDER:
        raise ParameterError(f"`order` must lie in 1..{MAX_ORDER}, got {order}")


def pade_poles(delay: float, order: int) -> np.ndarray:
    """Poles ``p_i = 2 x_i / τ`` (rad/s, all ``Re < 0``) of the ``[N/N]`` Padé model of
    ``e^{−s·delay}``; the zeros are ``−p_i``."""
    _check_delay_order(delay, order)
    _, poles, _ = scipy.signal.besselap(int(order), norm="delay")
    return 2.0 * np.asarray(poles) / float(delay)


def pade_delay(delay: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space ``(A, B, C, D)`` (``order`` states, one input, one output) of the
    ``[N/N]`` Padé model of ``e^{−s·delay}`` (``delay`` in s): a cascade of all-pass
    sections ``(a − s)/(s + a)`` and ``(s² − βs + κ)/(s² + βs + κ)``.

    Raises
    ------
    ParameterError
        ``delay`` is not a finite positive number or ``order`` not an integer in
        ``1..MAX_ORDER``.
    """
    poles = pade_poles(delay, order)
    sections = [_real_section(-p.real) for p in poles if abs(p.imag) <= 1e-9 * abs(p)]
    sections += [_pair_section(p) for p in poles if p.imag > 1e-9 * abs(p)]
    a, b, c, d = sections[0]
    for a2, b2, c2, d2 in sections[1:]:  # series: the next section is driven by this output
        n1, n2 = a.shape[0], a2.shape[0]
        a = np.block([[a, np.zeros((n1, n2))], [b2 @ c, a2]])
        b = np.vstack([b, b2 @ d])
        c = np.hstack([d2 @ c, c2])
        d = d2 @ d
    return a, b, c, d


def _real_section(alpha: float):
    """``(α − s)/(s + α) = −1 + 2α/(s + α)``, ``B = C = √(2α)``."""
    root = math.sqrt(2.0 * alpha)
    return (np.array([[-alpha]]), np.array([[root]]), np.array([[root]]), np.array([[-1.0]]))


def _pair_section(pole: complex):
    """``(s² − βs + κ)/(s² + βs + κ) = 1 − 2βs/(s² + βs + κ)`` with ``β = −2 Re p``,
    ``κ = |p|²``, in the real modal form of ``p``."""
    sigma, omega = pole.real, pole.imag
    beta = -2.0 * sigma
    a = np.array([[sigma, omega], [-omega, sigma]])
    # C (sI − A)⁻¹ B = b₂ (c₁ ω + c₂ (s − σ)) / (s² + βs + κ) for B = [0; b₂]: equal to
    # −2βs when b₂ c₂ = −2β and c₁ ω = c₂ σ.
    b = np.array([[0.0], [math.sqrt(2.0 * beta)]])
    c2 = -math.sqrt(2.0 * beta)
    c = np.array([[sigma * c2 / omega, c2]])
    return a, b, c, np.array([[1.0]])


def pade_phase_error(delay: float, order: int, omega) -> np.ndarray:
    """``|φ_N(ω) + ωτ|`` (rad): the phase error of the ``[N/N]`` Padé model of
    ``e^{−s·delay}`` at the frequencies ``omega`` (rad/s, >= 0), from the poles (exact)."""
    poles = pade_poles(delay, order)
    w = np.asarray(omega, dtype=float)[..., None]
    a, b = -poles.real, poles.imag
    phase = -np.sum(np.arctan((w + b) / a) + np.arctan((w - b) / a), axis=-1)
    return np.abs(phase + w[..., 0] * delay)


def pade_order(delay: float, band: float, tolerance: float) -> int:
    """The smallest order whose phase error stays within ``tolerance`` (rad) on
    ``[0, band]`` (rad/s), checked on a uniform grid of :data:`CHECK_POINTS_PER_RADIAN`
    points per radian of ``ω·delay`` and at the band edge.

    Raises
    ------
    ParameterError
        A non-positive ``band`` or ``tolerance``, or no order up to :data:`MAX_ORDER` is
        within the tolerance.
    """
    for name, value in (("band", band), ("tolerance", tolerance)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise ParameterError(f"`{name}` must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"`{name}` must be finite and > 0, got {value!r}")
    _check_delay_order(delay, 1)
    grid = np.linspace(0.0, band, max(2, int(CHECK_POINTS_PER_RADIAN * band * delay) + 2))
    if np.max(pade_phase_error(delay, MAX_ORDER, grid)) > tolerance:
        raise ParameterError(
            f"no Padé order up to {MAX_ORDER} keeps the phase error of a {delay:g} s delay "
            f"within {tolerance:g} rad up to {band:g} rad/s (ω·τ = {band * delay:.3g} rad)"
        )
    order = 1
    while np.max(pade_phase_error(delay, order, grid)) > tolerance:
        order += 1
    return order
