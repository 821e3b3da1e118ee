"""Controllers scheduled on a measured parameter: matrices interpolated between breakpoints.

A schedule has breakpoints ``θ_0 < … < θ_m`` and a controller ``K_j`` (one state-space
realisation, the same state for all) at each; at a parameter ``θ`` the controller is
``K(θ) = Σ_j φ_j(θ) K_j`` with the piecewise-linear hat functions ``φ_j`` (``θ`` clamped to
``[θ_0, θ_m]``): linear interpolation of every matrix entry between the two breakpoints
around ``θ``, as a gain-scheduled ECU does with a look-up table. One breakpoint is an
unscheduled controller. The runtime interpolates the same way from a measured signal column
(``docs/controller-format.md``).

:class:`Schedule` is the tuner's view (the packed variable of every ``K_j``);
:class:`ScheduledController` is the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import InputError, ParameterError
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.tuning.loops import ControllerMatrices


def hat_weights(breakpoints: np.ndarray, theta: float | None) -> np.ndarray:
    """``φ_j(θ)`` (module docstring); ``θ`` clamped to the breakpoints' range; one breakpoint
    or ``θ = None``: ``[1]`` (for ``None`` with several breakpoints, the first)."""
    m = breakpoints.size
    phi = np.zeros(m)
    if m == 1 or theta is None:
        phi[0] = 1.0
        return phi
    t = float(np.clip(theta, breakpoints[0], breakpoints[-1]))
    j = int(np.clip(np.searchsorted(breakpoints, t, side="right") - 1, 0, m - 2))
    span = breakpoints[j + 1] - breakpoints[j]
    s = (t - breakpoints[j]) / span
    phi[j], phi[j + 1] = 1.0 - s, s
    return phi


@dataclass(frozen=True)
class Schedule:
    """The packed variable of a schedule: ``x = [vec K_0, …, vec K_m]`` (stacked ``K``)."""

    breakpoints: np.ndarray
    nv: int
    ny: int
    nk: int
    discrete: bool = False

    @classmethod
    def of(cls, family, k0: ControllerMatrices, discrete: bool = False) -> Schedule:
        """The schedule of a family (its breakpoints, default its design points) or a single
        breakpoint without one; ``discrete``: the controllers are discrete (see
        :meth:`scales`)."""
        nv, ny = k0.shape
        if family is None:
            return cls(np.zeros(1), nv, ny, k0.n, discrete)
        points = family.breakpoints if family.breakpoints is not None else family.design
        b = np.unique(np.asarray(points, dtype=float))
        if b.size == 0 or not np.all(np.isfinite(b)):
            raise ParameterError(f"schedule breakpoints must be finite numbers, got {points!r}")
        return cls(b, nv, ny, k0.n, discrete)

    @property
    def size(self) -> int:
        """Entries of one stacked ``K``."""
        return (self.nv + self.nk) * (self.ny + self.nk)

    def pack(self, k0: ControllerMatrices | tuple[ControllerMatrices, ...]) -> np.ndarray:
        """``x`` with every breakpoint's controller ``k0``, or with one controller per
        breakpoint (a tuple, in the breakpoints' order)."""
        if isinstance(k0, tuple):
            if len(k0) != self.breakpoints.size:
                raise ParameterError(
                    f"{len(k0)} start controllers for {self.breakpoints.size} breakpoints"
                )
            return np.concatenate([k.stacked.ravel() for k in k0])
        return np.tile(k0.stacked.ravel(), self.breakpoints.size)

    def at(self, x: np.ndarray, theta: float | None) -> tuple[ControllerMatrices, np.ndarray]:
        """The interpolated controller at ``θ`` and the weights ``φ(θ)``."""
        phi = hat_weights(self.breakpoints, theta)
        blocks = x.reshape(self.breakpoints.size, self.size)
        k = (phi @ blocks).reshape(self.nv + self.nk, self.ny + self.nk)
        return ControllerMatrices.from_stacked(k, self.nv, self.ny), phi

    def slope(self, slope: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """A gradient with respect to the interpolated ``K`` as one with respect to ``x``."""
        return np.concatenate([p * slope.ravel() for p in phi])

    def scales(self, x: np.ndarray) -> np.ndarray:
        """Per entry of ``x``, the size its steps are relative to: its magnitude (zeros stay
        zero), except the state matrix of a discrete controller, whose entries are relative to
        ``|A − I|``: ``A = I + dt A_δ`` at a high rate, so a relative change of a diagonal entry
        near 1 would move a pole by orders of magnitude more than its own rate (the delta
        form's entries are what carry the dynamics)."""
        s = np.abs(x).reshape(self.breakpoints.size, self.nv + self.nk, self.ny + self.nk)
        if self.discrete and self.nk:
            a = x.reshape(s.shape)[:, self.nv :, self.ny :]
            s[:, self.nv :, self.ny :] = np.abs(a - np.eye(self.nk)[None, :, :])
        return s.ravel()

    def controller(self, x: np.ndarray, nu: int, dt: float | None, family):
        """The result: a :class:`~fdcontrol.runtime.controller.Controller` without a family, a
        :class:`ScheduledController` with one."""
        blocks = x.reshape(self.breakpoints.size, self.size)
        ks = [
            ControllerMatrices.from_stacked(
                b.reshape(self.nv + self.nk, self.ny + self.nk), self.nv, self.ny
            )
            for b in blocks
        ]
        controllers = [_controller(k, nu, dt) for k in ks]
        if family is None:
            return controllers[0]
        return ScheduledController(
            breakpoints=tuple(float(b) for b in self.breakpoints),
            controllers=tuple(controllers),
            parameter=family.name,
            signal=family.signal,
            unit=family.unit,
        )


def _controller(k: ControllerMatrices, nu: int, dt: float | None) -> Controller:
    return io_controller(a=k.A, b_y=k.B, c=k.C[:nu], d=k.D[:nu], c_r=k.C[nu:], d_ry=k.D[nu:], dt=dt)


@dataclass(frozen=True)
class ScheduledController:
    """A controller scheduled on a measured parameter (module docstring).

    Attributes
    ----------
    breakpoints
        ``θ_0 < … < θ_m`` in the parameter's unit.
    controllers
        The controller at each breakpoint (one realisation: same sizes, same time domain).
    parameter, signal, unit
        The parameter's name, the measured signal it is read from, its unit.
    """

    breakpoints: tuple[float, ...]
    controllers: tuple[Controller, ...]
    parameter: str = "theta"
    signal: str = "theta"
    unit: str = ""

    def __post_init__(self) -> None:
        b = np.asarray(self.breakpoints, dtype=float)
        if b.size != len(self.controllers) or b.size == 0:
            raise InputError("a schedule needs one controller per breakpoint")
        if b.size > 1 and not np.all(np.diff(b) > 0):
            raise InputError(f"schedule breakpoints must increase, got {self.breakpoints}")
        first = self.controllers[0]
        for k in self.controllers[1:]:
            if (k.n, k.nu, k.ny, k.nr, k.dt) != (first.n, first.nu, first.ny, first.nr, first.dt):
                raise InputError("every controller of a schedule must have the same sizes and dt")

    @property
    def dt(self) -> float | None:
        """The controllers' sample time (``None``: continuous)."""
        return self.controllers[0].dt

    def at(self, theta: float) -> Controller:
        """The controller at ``θ``: every matrix interpolated (module docstring)."""
        phi = hat_weights(np.asarray(self.breakpoints), float(theta))
        mats = [k.matrices() for k in self.controllers]
        merged = {
            name: sum(p * m[name] for p, m in zip(phi, mats, strict=True)) for name in mats[0]
        }
        return self.controllers[0].with_matrices(**merged)
