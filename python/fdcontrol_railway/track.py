"""Stochastic track input of Section IV: vertical track velocity under the front and rear bogies.

The paper models the vertical track *velocity* ``Z0'`` under the front bogie as white noise
whose one-sided power spectral density is

.. math::  S_1 = 2 \\pi^2 A_r v \\quad [(\\mathrm{m/s})^2/\\mathrm{Hz}],

with track roughness ``A_r = 2.5e-7 m`` (a typical good-quality track) and train speed
``v = 55 m/s``; the rear bogie sees the same input delayed by ``2 l / v`` (``l`` the bogie
semi-spacing). The paper calls ``2π² A_r v`` a "variance"; its units, m·m/s = (m/s)²/Hz, are
those of a spectral density, and a white noise has no finite variance, so it is read here
as the one-sided density.

Sampled sequence
----------------
A simulation at step ``dt`` with the input held over each step (zero-order hold) can only
carry the noise averaged over each step. For continuous white noise ``w`` with one-sided
density ``S_1`` (so ``E[w(t) w(s)] = (S_1 / 2) δ(t − s)``) the step averages
``w_k = (1/dt) ∫ w`` are independent with variance

.. math::  σ^2 = \\frac{S_1}{2\\,dt},

see :func:`sample_variance`. Conversely an i.i.d. sequence of variance ``σ²`` at rate
``1/dt`` has a flat one-sided density ``2 σ² dt = S_1`` on ``[0, 1/(2 dt)]`` (what
``scipy.signal.welch`` estimates), and its variance equals ``S_1`` integrated up to the
Nyquist frequency.

Delay
-----
The rear sequence is the front sequence shifted by a whole number of samples,
``k = round(2 l / (v dt))`` (:func:`delay_samples`), so the delay is exact to the sample:
``rear[i + k] == front[i]`` bit for bit. The realised delay ``k·dt`` (:func:`realised_delay`)
differs from ``2 l / v`` by at most ``dt / 2``; choose ``dt`` dividing ``2 l / v`` to make
it exact. The ``k`` samples the rear sees before the front's first sample are drawn from the
same process, so both columns are stationary from ``t = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from fdcontrol.errors import ParameterError
from fdcontrol_railway.vehicle import SEMI_SPACING

#: Train speed of Section IV (m/s).
TRAIN_SPEED = 55.0
#: Track roughness of a typical good-quality track, Section IV (m).
TRACK_ROUGHNESS = 2.5e-7


def velocity_density(speed: float = TRAIN_SPEED, roughness: float = TRACK_ROUGHNESS) -> float:
    """One-sided power spectral density ``2 π² A_r v`` of the vertical track velocity.

    Parameters
    ----------
    speed
        Train speed ``v`` (m/s), > 0.
    roughness
        Track roughness ``A_r`` (m), >= 0.

    Returns
    -------
    float
        Density in (m/s)²/Hz; 2.714e-4 for the defaults.
    """
    _positive("speed", speed)
    _positive("roughness", roughness, allow_zero=True)
    return 2.0 * math.pi**2 * roughness * speed


def front_rear_delay(speed: float = TRAIN_SPEED, semi_spacing: float = SEMI_SPACING) -> float:
    """The rear bogie's delay ``2 l / v`` (s) behind the front one: the distance between the
    bogie centres over the train speed ``v`` (m/s); 0.3455 s at the defaults."""
    _positive("speed", speed)
    _positive("semi_spacing", semi_spacing, allow_zero=True)
    return 2.0 * semi_spacing / speed


def sample_variance(density: float, dt: float) -> float:
    """Variance ``S_1 / (2 dt)`` of the step-averaged samples of a white noise.

    Parameters
    ----------
    density
        One-sided power spectral density ``S_1`` of the continuous white noise
        (unit²/Hz), >= 0.
    dt
        Sample time (s), > 0.

    Returns
    -------
    float
        Variance (unit²) of the i.i.d. samples that represent the noise at step ``dt``.
    """
    _positive("density", density, allow_zero=True)
    _positive("dt", dt)
    return density / (2.0 * dt)


def delay_samples(
    dt: float, *, speed: float = TRAIN_SPEED, semi_spacing: float = SEMI_SPACING
) -> int:
    """Whole-sample delay ``k = round(2 l / (v dt))`` of the rear bogie's input.

    Parameters
    ----------
    dt
        Sample time (s), > 0.
    speed
        Train speed ``v`` (m/s), > 0.
    semi_spacing
        Bogie semi-spacing ``l`` (m), >= 0; default the paper's 9.5 m.

    Returns
    -------
    int
        ``k >= 0``; halves round up. 345 for ``dt = 1 ms`` and the defaults
        (``2 l / v = 0.345454... s``).
    """
    _positive("dt", dt)
    _positive("speed", speed)
    _positive("semi_spacing", semi_spacing, allow_zero=True)
    return math.floor(2.0 * semi_spacing / speed / dt + 0.5)


def realised_delay(
    dt: float, *, speed: float = TRAIN_SPEED, semi_spacing: float = SEMI_SPACING
) -> float:
    """The delay ``k·dt`` (s) that :func:`track_velocity` realises; within ``dt/2`` of ``2l/v``."""
    return delay_samples(dt, speed=speed, semi_spacing=semi_spacing) * dt


def track_velocity(
    n_samples: int,
    dt: float,
    *,
    speed: float = TRAIN_SPEED,
    roughness: float = TRACK_ROUGHNESS,
    semi_spacing: float = SEMI_SPACING,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Sampled vertical track velocities under the front and rear bogies.

    Parameters
    ----------
    n_samples
        Number of samples ``N`` (at times ``0, dt, ..., (N − 1) dt``), >= 1. For a duration
        ``T`` seconds use ``round(T / dt)``.
    dt
        Sample time (s), > 0.
    speed
        Train speed ``v`` (m/s), > 0.
    roughness
        Track roughness ``A_r`` (m), >= 0.
    semi_spacing
        Bogie semi-spacing ``l`` (m), >= 0; the rear is delayed by ``2 l / v``.
    seed
        Seed of ``numpy.random.default_rng`` (or a ``Generator``); the same seed gives the
        same sequence.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Column 0 the front velocity ``Z0l'``, column 1 the rear ``Z0r'`` (m/s): Gaussian,
        zero mean, variance ``sample_variance(velocity_density(speed, roughness), dt)``,
        with ``rear[i + k] == front[i]`` for ``k = delay_samples(dt, ...)``.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
        raise ParameterError(f"`n_samples` must be an integer, got {n_samples!r}")
    if n_samples < 1:
        raise ParameterError(f"`n_samples` must be >= 1, got {n_samples}")
    sigma = math.sqrt(sample_variance(velocity_density(speed, roughness), dt))
    k = delay_samples(dt, speed=speed, semi_spacing=semi_spacing)
    white = np.random.default_rng(seed).standard_normal(int(n_samples) + k) * sigma
    return np.column_stack([white[k:], white[: int(n_samples)]])


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`{name}` must be a number, got {value!r}")
    ok = value >= 0 if allow_zero else value > 0
    if not (math.isfinite(value) and ok):
        raise ParameterError(
            f"`{name}` must be finite and {'>=' if allow_zero else '>'} 0, got {value!r}"
        )


def track_velocity_at(
    speed: np.ndarray,
    dt: float,
    *,
    roughness: float = TRACK_ROUGHNESS,
    semi_spacing: float = SEMI_SPACING,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Vertical track velocities under the front and rear bogies of a train whose speed
    varies: ``speed[k]`` (m/s, >= 0) over sample ``k``.

    The track is one spatial process: over sample ``k`` the front bogie covers
    ``Δx_k = speed[k]·dt`` metres, whose mean slope ``s_k`` is Gaussian with variance
    ``π² A_r / Δx_k`` (a spatially white slope), and its velocity is ``speed[k]·s_k``: at a
    constant speed ``v`` that is :func:`track_velocity`'s sequence (variance
    ``sample_variance(velocity_density(v), dt)``), and a stopped train sees none. The rear
    bogie, ``2 l`` behind, meets at sample ``k`` the slope the front met at the last sample
    ``j`` with ``x_j <= x_k − 2 l`` (``x`` the distance run), at its own speed:
    ``rear[k] = speed[k]·s_j``; before the front has covered ``2 l`` it meets fresh track of
    the same process.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Front ``Z0l'`` and rear ``Z0r'`` (m/s).
    """
    speed = np.asarray(speed, dtype=np.float64)
    if speed.ndim != 1 or speed.size < 1 or not np.all(np.isfinite(speed)) or np.any(speed < 0):
        raise ParameterError("`speed` must be a 1-D array of finite speeds >= 0 (m/s)")
    _positive("dt", dt)
    _positive("roughness", roughness, allow_zero=True)
    rng = np.random.default_rng(seed)
    moving = speed > 0
    slope = np.zeros(speed.size)
    slope[moving] = rng.standard_normal(int(moving.sum())) * np.sqrt(
        math.pi**2 * roughness / (speed[moving] * dt)
    )
    x = np.concatenate([[0.0], np.cumsum(speed * dt)[:-1]])
    j = np.searchsorted(x, x - 2.0 * semi_spacing, side="right") - 1
    before = x < 2.0 * semi_spacing
    rear_slope = np.where(before, 0.0, slope[np.maximum(j, 0)])
    fresh = before & moving
    rear_slope[fresh] = rng.standard_normal(int(fresh.sum())) * np.sqrt(
        math.pi**2 * roughness / (speed[fresh] * dt)
    )
    return np.column_stack([speed * slope, speed * rear_slope])
