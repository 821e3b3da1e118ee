"""Fault signals ``f(t)`` for eqs. (1) and (3): step, ramp, pulse, intermittent, and the
Section IV scenario.

Every builder takes a 1-D time vector ``t`` (s) and returns ``f`` sampled at those times, in
the unit of the fault (for the railway deflection-sensor faults: metres of sensor error).
Switching instants are half-open: a signal that starts at ``t0`` is on at the first sample
with ``t >= t0``. A time vector built as ``np.arange(n) * dt`` puts ``t0 = 2 s`` on the
sample ``round(2 / dt)`` only if that product rounds to 2.0 exactly; build ``t`` from whole
sample indices if the onset sample matters.

Section IV scenario (:func:`paper_scenario`)
------------------------------------------
``f3`` (left deflection sensor) jumps abruptly at 2 s and ``f4`` (right deflection sensor) is
a negative unit step at 6 s. The paper gives no magnitude for the jump of ``f3``; it is taken
here as ``+1 m`` (a unit jump), and ``f4`` as ``−1 m``. Both persist to the end. These are
large against the suspension deflections the default track causes (RMS about 5.5-8 mm for the
passive vehicle), so the faults are obvious in the residual; the linear design does not depend
on the magnitude, only alarm-threshold studies do, and both magnitudes are arguments.
"""

from __future__ import annotations

import math

import numpy as np

from fdcontrol.errors import NonFiniteError, ParameterError, ShapeError

#: Onset of the left deflection-sensor fault ``f3`` in Section IV (s).
PAPER_F3_TIME = 2.0
#: Onset of the right deflection-sensor fault ``f4`` in Section IV (s).
PAPER_F4_TIME = 6.0
#: Magnitude chosen for the "abrupt jump" of ``f3`` (m); the paper prints none.
PAPER_F3_MAGNITUDE = 1.0
#: Magnitude of the "negative unit step" ``f4`` (m).
PAPER_F4_MAGNITUDE = -1.0


def step(t, time: float, magnitude: float = 1.0) -> np.ndarray:
    """Step of height ``magnitude`` at ``time``: ``magnitude`` for ``t >= time``, else 0.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), finite.
    time
        Onset (s).
    magnitude
        Height of the step (fault unit).

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    tv = _times(t)
    _finite("time", time)
    _finite("magnitude", magnitude)
    return np.where(tv >= time, float(magnitude), 0.0)


def ramp(t, start: float, end: float, magnitude: float = 1.0) -> np.ndarray:
    """Ramp (drift) fault: 0 before ``start``, linear to ``magnitude`` at ``end``, then held.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), finite.
    start, end
        Start and end of the rise (s), ``end > start``; the slope is
        ``magnitude / (end − start)`` per second.
    magnitude
        Final value (fault unit).

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    tv = _times(t)
    _finite("start", start)
    _finite("end", end)
    _finite("magnitude", magnitude)
    if not end > start:
        raise ParameterError(f"`end` must be > `start`, got start={start!r}, end={end!r}")
    fraction = np.clip((tv - start) / (end - start), 0.0, 1.0)
    return float(magnitude) * fraction


def pulse(t, start: float, width: float, magnitude: float = 1.0) -> np.ndarray:
    """Rectangular pulse: ``magnitude`` for ``start <= t < start + width``, else 0.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), finite.
    start
        Onset (s).
    width
        Duration (s), > 0.
    magnitude
        Height (fault unit).

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    tv = _times(t)
    _finite("start", start)
    _positive("width", width)
    _finite("magnitude", magnitude)
    on = (tv >= start) & (tv < start + width)
    return np.where(on, float(magnitude), 0.0)


def intermittent(
    t,
    start: float,
    period: float,
    width: float,
    magnitude: float = 1.0,
    stop: float = math.inf,
) -> np.ndarray:
    """Intermittent fault: pulses of ``width`` every ``period`` from ``start`` until ``stop``.

    The fault is ``magnitude`` when ``start <= t < stop`` and
    ``(t − start) mod period < width``, else 0.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), finite.
    start
        Onset of the first pulse (s).
    period
        Time between pulse onsets (s), > 0.
    width
        Duration of each pulse (s), ``0 < width <= period``.
    magnitude
        Height (fault unit).
    stop
        End of the intermittent episode (s), > ``start``; default never.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    tv = _times(t)
    _finite("start", start)
    _positive("period", period)
    _positive("width", width)
    _finite("magnitude", magnitude)
    if width > period:
        raise ParameterError(f"`width` must be <= `period`, got width={width}, period={period}")
    if isinstance(stop, bool) or math.isnan(stop) or not stop > start:
        raise ParameterError(f"`stop` must be > `start`, got start={start!r}, stop={stop!r}")
    phase = np.mod(tv - start, period)
    on = (tv >= start) & (tv < stop) & (phase < width)
    return np.where(on, float(magnitude), 0.0)


def paper_scenario(
    t,
    *,
    f3_magnitude: float = PAPER_F3_MAGNITUDE,
    f4_magnitude: float = PAPER_F4_MAGNITUDE,
) -> np.ndarray:
    """The fault scenario of Section IV: ``f3`` jumps at 2 s, ``f4`` steps at 6 s.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (s), finite.
    f3_magnitude
        Jump of the left deflection-sensor fault ``f3`` at 2 s (m); default +1 m (the paper
        prints no value).
    f4_magnitude
        Step of the right deflection-sensor fault ``f4`` at 6 s (m); default −1 m, the
        paper's "negative unit step".

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Columns ``f3`` and ``f4`` (m), in the order of the railway plant's faults.
    """
    return np.column_stack(
        [step(t, PAPER_F3_TIME, f3_magnitude), step(t, PAPER_F4_TIME, f4_magnitude)]
    )


def _times(t) -> np.ndarray:
    try:
        tv = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"`t` must be a 1-D numeric array of times: {exc}") from exc
    if tv.ndim != 1:
        raise ShapeError(f"`t` must be 1-D (N,), got shape {tv.shape}")
    if not np.all(np.isfinite(tv)):
        index = int(np.argwhere(~np.isfinite(tv))[0, 0])
        raise NonFiniteError(f"`t` has a non-finite entry {tv[index]} at [{index}]")
    return tv


def _finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`{name}` must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"`{name}` must be finite, got {value!r}")


def _positive(name: str, value: float) -> None:
    _finite(name, value)
    if not value > 0:
        raise ParameterError(f"`{name}` must be > 0, got {value!r}")
