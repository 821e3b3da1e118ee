"""Tuning goals: what :func:`fdcontrol.tune` asks of every closed loop (MATLAB ``systune``'s
vocabulary: ``TuningGoal.Gain``, ``Variance``, ``Poles``, ``ControllerPoles``).

A goal with ``bound=None`` is an **objective**: the tuner minimises the worst value over the
plants (of every objective, each divided by its value at the start). A goal with a number is a
**hard** goal: every plant must meet it. ``plants`` (``systune``'s ``Models``) restricts a
:class:`Gain`, :class:`Variance` or :class:`Poles` goal to some of the plants, by their index
in the order given to :func:`fdcontrol.tune` (a family's design points); such a goal is not
evaluated on a family's check points. Channels are named by the problem's signal groups —
inputs ``"d"`` (disturbances, sensor noise included) and ``"f"`` (faults), outputs ``"z"``
(regulated) and ``"e"`` (the fault-estimation error ``e = r − f``) — or by signal names (the
plant's disturbance, fault and regulated-output names; ``e_<fault>`` for the error rows).

* :class:`Gain`: the H∞ norm ``sup_ω σ̄(W_o T(jω) W_i)`` of a channel of the closed loop
  T_inf (9), optionally frequency weighted (``weight`` on the outputs, ``input_weight`` on the
  inputs: anything :func:`fdcontrol.weighted.weights.as_weight` accepts; continuous weights
  are mapped to discrete time by the bilinear transform for a discrete design);
* :class:`Variance`: the RMS of the (weighted) outputs, summed in quadrature, for independent
  white inputs of one-sided power spectral density ``density`` (unit²/Hz): ``√(S/2) ‖W_o T‖₂``
  in continuous time (infinite for a channel with a direct feedthrough); in discrete time the
  inputs are the step-averaged samples of the noise, of variance ``S/(2 dt)``;
* :class:`Poles`: every closed-loop pole in a region (``alpha``: decay rate ``Re λ <= −α``, in
  discrete time ``|z| <= e^{−α dt}``; ``rho``: ``|λ| <= ρ``, discrete ``|z − 1| <= ρ dt``;
  ``min_damping``: damping ratio ``>= ζ``, discrete of ``δ = (z − 1)/dt``; ``radius``:
  ``|z| <= radius``, discrete only);
* :class:`ControllerPoles`: every pole of the controller itself (from ``y`` to ``[u; r]``)
  with ``Re λ <= max_real`` (continuous) or ``|z| <= max_radius`` (discrete): a stable
  compensator with ``max_real=0`` / ``max_radius=1`` (the tuner aims ``margin`` inside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import InputError, ParameterError


def _names(value, what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        return (value,)
    try:
        out = tuple(value)
    except TypeError:
        raise InputError(
            f"`{what}` must be a signal group or name, or a sequence of them"
        ) from None
    if not out or not all(isinstance(v, str) for v in out):
        raise InputError(f"`{what}` must name at least one signal group or signal, got {value!r}")
    return out


def _plants(value) -> tuple[int, ...] | None:
    """The plant indices of a goal's ``plants`` (``None``: every plant)."""
    if value is None:
        return None
    try:
        out = tuple(value)
    except TypeError:
        raise ParameterError(f"`plants` must be a sequence of indices, got {value!r}") from None
    if not out or not all(
        isinstance(i, int | np.integer) and not isinstance(i, bool) and i >= 0 for i in out
    ):
        raise ParameterError(f"`plants` must be indices (integers >= 0), at least one: {value!r}")
    return tuple(sorted({int(i) for i in out}))


def _bound(value, what: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"`{what}` must be a number or None, got {value!r}")
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"`{what}` must be finite and > 0, got {value!r}")
    return value


@dataclass(frozen=True)
class Gain:
    """The H∞ norm of the channel ``inputs → outputs`` (module docstring); ``bound=None``: an
    objective, else a hard bound on every plant (the units of the outputs per unit input), or
    on the plants of index ``plants``."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    bound: float | None = None
    weight: object = None
    input_weight: object = None
    name: str = ""
    plants: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", _names(self.inputs, "inputs"))
        object.__setattr__(self, "outputs", _names(self.outputs, "outputs"))
        object.__setattr__(self, "bound", _bound(self.bound, "bound"))
        object.__setattr__(self, "plants", _plants(self.plants))

    @property
    def label(self) -> str:
        """A short name for reports."""
        return self.name or f"Gain {','.join(self.inputs)} -> {','.join(self.outputs)}"


@dataclass(frozen=True)
class Variance:
    """The H2 norm (RMS for white inputs of ``density``) of ``inputs → outputs``; ``density``
    a number or one per input column (module docstring); ``plants`` as for :class:`Gain`."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    bound: float | None = None
    density: object = 1.0
    weight: object = None
    name: str = ""
    plants: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", _names(self.inputs, "inputs"))
        object.__setattr__(self, "outputs", _names(self.outputs, "outputs"))
        object.__setattr__(self, "bound", _bound(self.bound, "bound"))
        object.__setattr__(self, "plants", _plants(self.plants))
        density = np.atleast_1d(np.asarray(self.density, dtype=float))
        if density.ndim != 1 or not np.all(np.isfinite(density)) or np.any(density < 0):
            raise ParameterError(f"`density` must be finite and >= 0, got {self.density!r}")

    @property
    def label(self) -> str:
        """A short name for reports."""
        return self.name or f"Variance {','.join(self.inputs)} -> {','.join(self.outputs)}"


@dataclass(frozen=True)
class Poles:
    """Every closed-loop pole in the region of ``alpha`` (1/s), ``rho`` (rad/s),
    ``min_damping`` and, discrete only, ``radius`` (module docstring); always hard; on every
    plant or those of index ``plants``."""

    alpha: float | None = None
    rho: float | None = None
    min_damping: float | None = None
    radius: float | None = None
    name: str = ""
    plants: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "plants", _plants(self.plants))
        for key in ("alpha", "rho", "min_damping", "radius"):
            value = getattr(self, key)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"`{key}` must be a number or None, got {value!r}")
            ok = {
                "alpha": value >= 0,
                "rho": value > 0,
                "min_damping": 0 < value < 1,
                "radius": 0 < value <= 1,
            }[key]
            if not (np.isfinite(value) and ok):
                raise ParameterError(f"`{key}` = {value!r} is out of range")
        if all(getattr(self, k) is None for k in ("alpha", "rho", "min_damping", "radius")):
            raise ParameterError("`Poles` needs at least one of alpha, rho, min_damping, radius")

    bound = 0.0

    @property
    def label(self) -> str:
        """A short name for reports."""
        parts = [
            f"{k}={getattr(self, k):g}"
            for k in ("alpha", "rho", "min_damping", "radius")
            if getattr(self, k) is not None
        ]
        return self.name or f"Poles {' '.join(parts)}"


@dataclass(frozen=True)
class ControllerPoles:
    """Every pole of the controller (``y → [u; r]``) with ``Re λ <= max_real`` (1/s,
    continuous) or ``|z| <= max_radius`` (discrete); the tuner aims ``margin`` inside (1/s or
    per sample). Always hard."""

    max_real: float | None = None
    max_radius: float | None = None
    margin: float = 1e-3
    name: str = ""

    def __post_init__(self) -> None:
        if (self.max_real is None) == (self.max_radius is None):
            raise ParameterError("`ControllerPoles` needs exactly one of max_real, max_radius")
        for key in ("max_real", "max_radius", "margin"):
            value = getattr(self, key)
            if value is not None and not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and np.isfinite(value)
            ):
                raise ParameterError(f"`{key}` must be a finite number, got {value!r}")
        if self.max_radius is not None and not self.max_radius > 0:
            raise ParameterError(f"`max_radius` must be > 0, got {self.max_radius!r}")
        if self.margin < 0:
            raise ParameterError(f"`margin` must be >= 0, got {self.margin!r}")

    bound = 0.0
    #: The controller's own poles: one goal for every plant, never restricted to some.
    plants = None

    @property
    def label(self) -> str:
        """A short name for reports."""
        what = (
            f"Re λ <= {self.max_real:g}"
            if self.max_real is not None
            else f"|z| <= {self.max_radius:g}"
        )
        return self.name or f"ControllerPoles {what}"


Goal = Gain | Variance | Poles | ControllerPoles


def is_objective(goal: Goal) -> bool:
    """A goal without a bound (only :class:`Gain` and :class:`Variance` can be)."""
    return isinstance(goal, Gain | Variance) and goal.bound is None


def applies(goal: Goal, plant: int) -> bool:
    """Whether ``goal`` is evaluated on plant index ``plant`` (its ``plants``, else every one)."""
    return goal.plants is None or plant in goal.plants
