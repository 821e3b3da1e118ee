"""Sensor fault models run inside the closed loop: bias, drift, stuck-at, gain error,
intermittent, noise burst, on any sensor (row of the plant's ``C``).

While a fault is active, sensor ``j`` reports ``g·y_j + b`` instead of its true reading ``y_j``
(eq. (3) without the sensor fault); the additive sensor fault is ``f = reported − y_j``:

============== ======================================== ==================================
constructor    what the sensor reports                  additive fault ``f``
============== ======================================== ==================================
:func:`bias`   ``y_j + s·size``                         ``s·size`` (``s`` the direction)
:func:`drift`  ``y_j + s·rate·(t − onset)``             a ramp, ``rate`` in unit/s
:func:`stuck_at` its last value before the onset        ``y_frozen − y_j``
:func:`gain_error` ``gain · y_j``                        ``(gain − 1)·y_j``
:func:`intermittent` ``y_j + s·size`` in pulses of ``width`` every ``period``
:func:`noise_burst` ``y_j + std·w_k``, ``w_k`` standard normal (seeded)
============== ======================================== ==================================

Signal-dependent faults (stuck-at, gain) need the loop's own output at every sample, so they
are computed in the Rust closed loop (``fdcontrol._core.run_with_sensor_faults``), not added
to an input series. Times are in seconds, on from the first sample with ``t_k = k·dt >= onset``
and off from the first sample with ``t_k >= until``. Every argument is checked, and every
fault against the plant and the run's length, before any simulation starts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_float_array
from fdcontrol.errors import ParameterError
from fdcontrol.runtime.controller import Controller
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import Simulation, runtime_loop

__all__ = [
    "FaultySimulation",
    "SensorFault",
    "bias",
    "drift",
    "gain_error",
    "intermittent",
    "noise_burst",
    "simulate_sensor_faults",
    "stuck_at",
]

#: The fault models, as the runtime names them.
KINDS = ("bias", "drift", "stuck", "gain", "intermittent", "noise")


@dataclass(frozen=True)
class SensorFault:
    """One fault on one sensor; build it with the constructors of this module.

    ``sensor`` is an index into the plant's outputs or one of its ``output_names``;
    ``value`` the signed size (bias, intermittent; sensor unit), rate (drift; unit/s),
    gain, or standard deviation (noise burst); times in seconds.
    """

    kind: str
    sensor: int | str
    onset: float
    until: float | None = None
    value: float = 0.0
    period: float = 0.0
    width: float = 0.0
    seed: int = 0

    def additive(self) -> bool:
        """True when the fault does not depend on the reading (bias, drift, intermittent,
        noise burst)."""
        return self.kind not in ("stuck", "gain")


def _number(name: str, value, *, low: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`{name}` must be a number, got {value!r}")
    value = float(value)
    ok = value > low if strict else value >= low
    if not (math.isfinite(value) and ok):
        raise ParameterError(
            f"`{name}` = {value!r} is invalid: need finite {'>' if strict else '>='} {low:g}"
        )
    return value


def _direction(direction) -> int:
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ParameterError(f"`direction` = {direction!r} is invalid: expected +1 or -1")
    return int(direction)


def _times(onset, until) -> tuple[float, float | None]:
    onset = _number("onset", onset)
    if until is None:
        return onset, None
    until = _number("until", until)
    if not until > onset:
        raise ParameterError(f"`until` = {until!r} is invalid: need until > onset = {onset!r}")
    return onset, until


def _sensor(sensor) -> int | str:
    if isinstance(sensor, str):
        return sensor
    if isinstance(sensor, bool) or not isinstance(sensor, (int, np.integer)) or sensor < 0:
        raise ParameterError(f"`sensor` = {sensor!r} is invalid: need an index >= 0 or a name")
    return int(sensor)


def bias(sensor, size: float, onset: float, *, direction: int = 1, until=None) -> SensorFault:
    """Constant offset ``direction·size`` (sensor unit, ``size >= 0``) from ``onset`` (s)."""
    size = _number("size", size)
    return SensorFault("bias", _sensor(sensor), *_times(onset, until), _direction(direction) * size)


def drift(sensor, rate: float, onset: float, *, direction: int = 1, until=None) -> SensorFault:
    """Ramp ``direction·rate·(t − onset)`` (``rate >= 0`` in sensor unit per second)."""
    rate = _number("rate", rate)
    return SensorFault(
        "drift", _sensor(sensor), *_times(onset, until), _direction(direction) * rate
    )


def stuck_at(sensor, onset: float, *, until=None) -> SensorFault:
    """The sensor repeats the value it reported at the last sample before ``onset`` (s)."""
    return SensorFault("stuck", _sensor(sensor), *_times(onset, until))


def gain_error(sensor, gain: float, onset: float, *, until=None) -> SensorFault:
    """The sensor reports ``gain·y`` (``gain >= 0``; 1 is no fault), from ``onset`` (s)."""
    gain = _number("gain", gain)
    return SensorFault("gain", _sensor(sensor), *_times(onset, until), gain)


def intermittent(
    sensor, size: float, onset: float, period: float, width: float, *, direction=1, until=None
) -> SensorFault:
    """Offset ``direction·size`` for ``width`` seconds out of every ``period`` seconds."""
    size = _number("size", size)
    period = _number("period", period, strict=True)
    width = _number("width", width, strict=True)
    if width > period:
        raise ParameterError(f"`width` = {width!r} is invalid: need width <= period = {period!r}")
    times = _times(onset, until)
    return SensorFault(
        "intermittent", _sensor(sensor), *times, _direction(direction) * size, period, width
    )


def noise_burst(sensor, std: float, onset: float, until: float, *, seed: int = 0) -> SensorFault:
    """White Gaussian noise of standard deviation ``std`` (sensor unit) on
    ``onset <= t < until`` (s), reproducible from ``seed`` (an integer in [0, 2^64))."""
    std = _number("std", std)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise ParameterError(f"`seed` = {seed!r} is invalid: need an integer in [0, 2**64)")
    return SensorFault("noise", _sensor(sensor), *_times(onset, until), std, seed=int(seed))


def first_sample(time: float, dt: float) -> int:
    """Index of the first sample with ``k·dt >= time``."""
    k = max(math.ceil(time / dt), 0)
    while k > 0 and (k - 1) * dt >= time:
        k -= 1
    while k * dt < time:
        k += 1
    return k


def _samples(name: str, seconds: float, dt: float) -> int:
    count = round(seconds / dt)
    if count < 1:
        raise ParameterError(f"`{name}` = {seconds!r} s is shorter than one sample ({dt!r} s)")
    return count


def runtime_spec(
    fault: SensorFault, index: int, output_names, n_samples: int, dt: float
) -> tuple[str, int, int, int | None, float, int, int, int]:
    """The runtime's tuple for ``fault`` in a run of ``n_samples`` samples of ``dt`` seconds;
    errors name ``faults[index]`` and the parameter."""
    if not isinstance(fault, SensorFault):
        raise ParameterError(f"`faults[{index}]` must be a SensorFault, got {fault!r}")
    names = list(output_names)
    sensor = fault.sensor
    if isinstance(sensor, str):
        if sensor not in names:
            raise ParameterError(f"`faults[{index}].sensor` = {sensor!r}: no such sensor {names}")
        sensor = names.index(sensor)
    if sensor >= len(names):
        raise ParameterError(
            f"`faults[{index}].sensor` = {sensor}: no such sensor (the plant has "
            f"ny = {len(names)}: {names})"
        )
    onset = first_sample(fault.onset, dt)
    if onset >= n_samples:
        raise ParameterError(
            f"`faults[{index}].onset` = {fault.onset!r} s is past the run's end "
            f"({n_samples} samples of {dt!r} s)"
        )
    if fault.kind == "stuck" and onset == 0:
        raise ParameterError(
            f"`faults[{index}].onset` = {fault.onset!r} s: a stuck-at fault freezes the last "
            "value before its onset, so it needs onset >= dt"
        )
    end = None if fault.until is None else first_sample(fault.until, dt)
    period = width = 0
    if fault.kind == "intermittent":
        period = _samples(f"faults[{index}].period", fault.period, dt)
        width = min(_samples(f"faults[{index}].width", fault.width, dt), period)
    return (fault.kind, sensor, onset, end, float(fault.value), period, width, fault.seed)


@dataclass(frozen=True)
class FaultySimulation:
    """A closed-loop run with sensor faults: ``sim.y`` is what the sensors reported (what the
    controller saw), ``reading`` their true values, ``sensor_fault = sim.y − reading``."""

    sim: Simulation
    reading: np.ndarray

    @property
    def sensor_fault(self) -> np.ndarray:
        """The additive sensor fault of every sensor, shape ``(N, ny)``."""
        return self.sim.y - self.reading


def simulate_sensor_faults(
    plant: Plant,
    controller: Controller,
    d: npt.ArrayLike,
    dt: float,
    faults: Sequence[SensorFault],
    *,
    f: npt.ArrayLike | None = None,
) -> FaultySimulation:
    """Simulate the sampled-data loop (:func:`fdcontrol.systems.simulation.simulate`,
    ``method="zoh"``) with the sensor faults ``faults`` computed inside it.

    Parameters
    ----------
    plant, controller
        As for :func:`~fdcontrol.systems.simulation.simulate`.
    d : (N, nd) array_like
        Disturbance, held over each sample; its rows are the samples ``N``.
    dt : float
        Sample time (s).
    faults : sequence of SensorFault
        The sensor faults; checked (sensor, onset within the run) before the run.
    f : (N, nf) array_like, optional
        The plant's own fault inputs (eqs. (1), (3)); default zero.
    """
    loop = runtime_loop(plant, controller, dt, "zoh")
    d = as_float_array("d", d)
    n_samples = d.shape[0] if d.ndim == 2 else 0
    f = np.zeros((n_samples, plant.Bf.shape[1])) if f is None else as_float_array("f", f)
    names = plant.output_names
    specs = [runtime_spec(fault, i, names, n_samples, dt) for i, fault in enumerate(faults)]
    x, xhat, z, y, u, r, reading = _core.run_with_sensor_faults(loop, d, f, specs)
    t = np.arange(x.shape[0]) * float(dt)
    return FaultySimulation(Simulation(t, x, xhat, z, y, u, r), reading)
