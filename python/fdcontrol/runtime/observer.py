"""The observer-based controller with residual output, the paper's equation (4).

.. math::

    \\dot{\\hat x} = \\hat A \\hat x + \\hat B_u u + \\hat B_y y,\\qquad
    u = \\hat C \\hat x + \\hat D y,\\qquad
    r = \\hat C_r \\hat x + \\hat D_{ru} u + \\hat D_{ry} y.

Matrices are named ``a, b_u, b_y, c, d, c_r, d_ru, d_ry``; time is in seconds, and the units of
``u``, ``y`` and ``r`` are those of the plant the controller was designed for.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdcontrol import _core
from fdcontrol._arrays import as_matrix, matrix_dims
from fdcontrol.errors import TimebaseError
from fdcontrol.runtime.controller import Controller
from fdcontrol.runtime.discrete_controller import CONTROLLER_DIMS, DiscreteController

_MATRIX_NAMES = _core.CONTROLLER_MATRIX_NAMES


@dataclass(frozen=True, eq=False)
class ObserverController(Controller, domain="continuous"):
    """Continuous-time observer-controller of eq. (4), with residual output ``r``.

    Parameters
    ----------
    a : (n, n) array
        Observer state matrix ``Â`` (1/s).
    b_u : (n, nu) array
        Gain of the applied control ``u`` into the observer, ``B̂u``.
    b_y : (n, ny) array
        Gain of the measurements ``y`` into the observer, ``B̂y``.
    c : (nu, n) array
        Control gain on the observer state, ``Ĉ``.
    d : (nu, ny) array
        Direct feedthrough from measurements to control, ``D̂``.
    c_r : (nr, n) array
        Residual gain on the observer state, ``Ĉr``.
    d_ru : (nr, nu) array
        Residual feedthrough of the control, ``D̂ru``.
    d_ry : (nr, ny) array
        Residual feedthrough of the measurements, ``D̂ry``.

    Every matrix is validated (2-D, finite, consistent shapes); a bad one raises
    :class:`fdcontrol.errors.ShapeError` or :class:`~fdcontrol.errors.NonFiniteError` naming it.
    The stored arrays are read-only copies.
    """

    a: np.ndarray
    b_u: np.ndarray
    b_y: np.ndarray
    c: np.ndarray
    d: np.ndarray
    c_r: np.ndarray
    d_ru: np.ndarray
    d_ry: np.ndarray
    n: int = field(init=False)
    nu: int = field(init=False)
    ny: int = field(init=False)
    nr: int = field(init=False)

    def __init__(self, *, a, b_u, b_y, c, d, c_r, d_ru, d_ry) -> None:
        given = dict(zip(_MATRIX_NAMES, (a, b_u, b_y, c, d, c_r, d_ru, d_ry), strict=True))
        values = {name: as_matrix(name, value) for name, value in given.items()}
        sizes = matrix_dims(values, CONTROLLER_DIMS)
        for name, value in values.items():
            value = np.array(value, dtype=np.float64, order="C")
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        for name in ("n", "nu", "ny", "nr"):
            object.__setattr__(self, name, sizes[name])

    def matrices(self) -> dict[str, np.ndarray]:
        """The eight matrices of eq. (4) by name, in the order ``a, b_u, ..., d_ry``."""
        return {name: getattr(self, name) for name in _MATRIX_NAMES}

    def replace(self, **changes: object) -> ObserverController:
        """A new controller with some matrices replaced (validated again)."""
        return ObserverController(**{**self.matrices(), **changes})

    @property
    def dt(self) -> None:
        """``None``: a continuous-time controller (rad/s, 1/s)."""
        return None

    def poles(self) -> np.ndarray:
        """Poles (rad/s) of the controller as a system from ``y`` to ``[u; r]``: eig(Â + B̂u Ĉ)."""
        return np.linalg.eigvals(self.io_matrices()[0])

    def fastest_mode(self) -> float:
        """Largest pole magnitude ``max |λ|`` of the controller, in rad/s (0 for a static gain)."""
        poles = self.poles()
        return float(np.max(np.abs(poles))) if poles.size else 0.0

    def discretize(self, dt: float, method: str = "zoh") -> DiscreteController:
        """The sampled runtime of this controller at sample time ``dt`` seconds.

        Over each sample ``[t_k, t_k + dt)`` the inputs of eq. (4), ``u[k]`` (what the hold
        outputs) and ``y[k]``, are held, so
        ``x̂[k+1] = Â_d x̂[k] + B̂u_d u[k] + B̂y_d y[k]`` with ``(Â_d, [B̂u_d B̂y_d])`` the
        discretisation of ``(Â, [B̂u B̂y])``; the output equations are unchanged.

        Parameters
        ----------
        dt : float
            Sample time in seconds, ``> 0``.
        method : {"zoh", "rk4"}
            ``"zoh"``: the exact zero-order hold, ``Â_d = e^{Â dt}``,
            ``[B̂u_d B̂y_d] = ∫_0^dt e^{Â s} ds [B̂u B̂y]``. ``"rk4"``: one classical
            Runge-Kutta step of the held-input ODE.

        Returns
        -------
        fdcontrol.runtime.DiscreteController
            Runs the controller (``run``, ``step``), state starting at zero.

        Raises
        ------
        ParameterError
            ``dt`` is not finite and positive (or too large for the matrix exponential), or
            ``method`` is unknown.
        ShapeError
            The controller has no measurement (``ny = 0``).
        """
        core = _core.ObserverController(**self.matrices()).discretize(dt, method)
        return DiscreteController._from_core(core, method)

    def __repr__(self) -> str:
        return (
            f"ObserverController(n={self.n}, nu={self.nu}, ny={self.ny}, nr={self.nr}, "
            f"fastest mode {self.fastest_mode():.3g} rad/s)"
        )


def continuous(k: Controller, what: str) -> ObserverController:
    """``k`` as the continuous-time controller it must be for ``what``; a
    :class:`~fdcontrol.errors.TimebaseError` for a discrete one."""
    if not isinstance(k, ObserverController):
        raise TimebaseError(f"{what} needs a continuous-time controller; got one with dt = {k.dt}")
    return k
