"""The discrete controller scheduled on a measured parameter θ, run by the Rust core.

Breakpoints ``θ_0 < … < θ_m`` (in the parameter's unit) and one
:class:`~fdcontrol.runtime.DiscreteController` ``K_j`` per breakpoint, all of the same sizes
and sample time and one state realisation. At sample ``k`` the controller is
``K(θ[k]) = Σ_j φ_j(θ[k]) K_j`` with the piecewise-linear hat functions ``φ_j``: every entry of
the eight matrices interpolated linearly between the two breakpoints around ``θ[k]``, ``θ``
clamped to ``[θ_0, θ_m]`` (``fdcontrol.tuning.schedule.hat_weights`` is the reference); then
the recursion of eq. (4) advances the shared state. At a breakpoint, and wherever ``θ`` is
clamped, the step is that breakpoint's controller bit for bit. See
``docs/controller-format.md`` (``schedule``) for the runtime's design and cost.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_float_array
from fdcontrol.errors import InputError
from fdcontrol.runtime.discrete_controller import DiscreteController


class ScheduledDiscreteController:
    """A discrete controller scheduled on a measured parameter (module docstring).

    Parameters
    ----------
    breakpoints : (m + 1,) array_like
        ``θ_0 < … < θ_m``, finite, strictly increasing (at least one).
    controllers : sequence of DiscreteController
        The controller at each breakpoint: same ``(n, nu, ny, nr)`` and ``dt``.
    parameter, signal, unit : str
        The parameter's name, the measured signal (input column) it is read from, its unit.

    Raises
    ------
    ParameterError
        A breakpoint is not finite or they do not increase, or the sample times differ.
    ShapeError
        Not one controller per breakpoint, or their sizes differ.
    NonFiniteError
        The difference of two neighbouring controllers' matrices overflows a double.

    Notes
    -----
    The state starts at zero; :meth:`run` and :meth:`step` advance it and a failed call leaves
    it unchanged. :attr:`clamped` counts the samples whose ``θ`` was clamped since
    construction or :meth:`reset`. Calls from several threads run one after another, each
    whole; a batch releases the GIL.
    """

    __slots__ = ("_above", "_below", "_controllers", "_core", "parameter", "signal", "unit")

    def __init__(
        self,
        breakpoints: npt.ArrayLike,
        controllers: Sequence[DiscreteController],
        *,
        parameter: str = "theta",
        signal: str = "theta",
        unit: str = "",
    ) -> None:
        controllers = tuple(controllers)
        for j, k in enumerate(controllers):
            if not isinstance(k, DiscreteController):
                raise InputError(
                    f"`controllers[{j}]` must be a DiscreteController, got {type(k).__name__}"
                )
        b = np.atleast_1d(as_float_array("breakpoints", breakpoints))
        self._core = _core.ScheduledController(b, [k._core for k in controllers])
        self._controllers = controllers
        self.parameter, self.signal, self.unit = str(parameter), str(signal), str(unit)
        self._below = self._above = 0

    @classmethod
    def of(cls, scheduled) -> ScheduledDiscreteController:
        """The runtime of a scheduled controller such as
        ``fdcontrol.tuning.schedule.ScheduledController`` (anything with ``breakpoints``,
        ``controllers``, ``parameter``, ``signal`` and ``unit``) whose controllers are
        discrete."""
        controllers = tuple(scheduled.controllers)
        if any(not isinstance(k, DiscreteController) for k in controllers):
            raise InputError(
                "the scheduled controller is not discrete: discretise each breakpoint's "
                "controller first (or save it with save_controller(..., discrete_dt=...))"
            )
        return cls(
            scheduled.breakpoints,
            controllers,
            parameter=scheduled.parameter,
            signal=scheduled.signal,
            unit=scheduled.unit,
        )

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """``θ_0 < … < θ_m``."""
        return tuple(float(b) for b in self._core.breakpoints)

    @property
    def controllers(self) -> tuple[DiscreteController, ...]:
        """The controller at each breakpoint."""
        return self._controllers

    @property
    def dt(self) -> float:
        """Sample time in seconds."""
        return self._core.dt

    @property
    def n(self) -> int:
        """Number of controller states."""
        return self._core.n

    @property
    def nu(self) -> int:
        """Number of controls."""
        return self._core.nu

    @property
    def ny(self) -> int:
        """Number of measurements."""
        return self._core.ny

    @property
    def nr(self) -> int:
        """Number of residuals."""
        return self._core.nr

    @property
    def clamped(self) -> tuple[int, int]:
        """``(below, above)``: samples whose ``θ`` was below ``θ_0`` or above ``θ_m``."""
        return self._below, self._above

    def run(self, y: npt.ArrayLike, theta: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Run over ``N`` samples of measurements and parameter.

        Parameters
        ----------
        y : (N, ny) array_like
            Measurements ``y[k]``, one sample per row.
        theta : (N,) array_like
            The parameter ``θ[k]`` measured with each sample, in its unit.

        Returns
        -------
        u : (N, nu) ndarray
            Controls ``u[k]``.
        r : (N, nr) ndarray
            Residuals ``r[k]``.

        Raises
        ------
        ShapeError
            ``y`` is not ``(N, ny)`` or ``theta`` not ``(N,)``.
        NonFiniteError
            A sample of ``y`` or ``theta`` is NaN or infinite (the message names it and the
            sample); the state is then unchanged.
        """
        u, r, below, above = self._core.run(as_float_array("y", y), as_float_array("theta", theta))
        self._below += below
        self._above += above
        return u, r

    def run_open_loop(
        self, y: npt.ArrayLike, u: npt.ArrayLike, theta: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run ``N`` samples open loop: the applied controls ``u`` drive the observer of the
        controller interpolated at each ``θ[k]``.

        ``[x̂[k+1]; u_own[k]; r[k]] = F(θ[k]) [x̂[k]; y[k]; u[k]]`` with ``F`` the open-loop
        step matrix ``[[a, b_y, b_u], [c, d, 0], [c_r, d_ry, d_ru]]`` interpolated between the
        breakpoints (``fdcontrol-replay --open-loop`` on a schedule;
        :meth:`DiscreteController.run_open_loop` at one breakpoint). Starts from the current
        state and leaves it where the run ends.

        Parameters
        ----------
        y : (N, ny) array_like
            Measurements, one sample per row.
        u : (N, nu) array_like
            Applied (recorded) controls, one sample per row.
        theta : (N,) array_like
            The parameter measured with each sample, in its unit.

        Returns
        -------
        u_own : (N, nu) ndarray
            The controller's own controls.
        r : (N, nr) ndarray
            Residuals.

        Raises
        ------
        ShapeError, NonFiniteError
            As for :meth:`run` (``u`` named ``u_in``); the state is then unchanged.
        """
        u_own, r, below, above = self._core.run_open_loop(
            as_float_array("y", y), as_float_array("u", u), as_float_array("theta", theta)
        )
        self._below += below
        self._above += above
        return u_own, r

    def step(self, y: npt.ArrayLike, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance one sample: ``y[k]`` of shape ``(ny,)`` and ``θ[k]`` in, ``(u[k], r[k])``
        out (shapes ``(nu,)``, ``(nr,)``). Errors as for :meth:`run`."""
        u, r, clamp = self._core.step(theta, as_float_array("y", y))
        self._below += clamp < 0
        self._above += clamp > 0
        return u, r

    @property
    def state(self) -> np.ndarray:
        """The state ``x̂[k]`` before the next sample, shape ``(n,)`` (a copy)."""
        return self._core.state

    def set_state(self, x0: npt.ArrayLike) -> None:
        """Set the state to ``x0``, shape ``(n,)``, finite."""
        self._core.set_state(as_float_array("x0", x0))

    def reset(self) -> None:
        """Set the state to zero and the clamp counts to zero."""
        self._core.reset()
        self._below = self._above = 0

    def __repr__(self) -> str:
        b = self.breakpoints
        return (
            f"ScheduledDiscreteController(n={self.n}, nu={self.nu}, ny={self.ny}, "
            f"nr={self.nr}, dt={self.dt!r}, {self.parameter} in [{b[0]!r}, {b[-1]!r}] "
            f"{self.unit}, {len(b)} breakpoints)"
        )
