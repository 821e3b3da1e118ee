"""The sampled controller of eq. (4) from Python, run by the Rust core (``fdcontrol._core``).

A batch call (:meth:`DiscreteController.run`) takes a whole ``(N, ny)`` array, runs without
the GIL and without any per-sample Python work, and returns new arrays; a C-ordered float64
input is read in place, anything else (F-ordered, strided, integer) is converted once. State
carries over from one call to the next, so a long record can be fed in pieces.

Time in seconds, sample ``k`` at ``t_k = k dt``; ``u[k]`` and ``y[k]`` are held over
``[t_k, t_k + dt)``:

.. math::

    u[k] = \\hat C \\hat x[k] + \\hat D y[k], \\qquad
    r[k] = \\hat C_r \\hat x[k] + \\hat D_{ru} u[k] + \\hat D_{ry} y[k], \\qquad
    \\hat x[k+1] = \\hat A_d \\hat x[k] + \\hat B_{u,d} u[k] + \\hat B_{y,d} y[k].
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_float_array, as_matrix, check_rows, matrix_dims
from fdcontrol.errors import ParameterError
from fdcontrol.runtime.controller import Controller

_MATRIX_NAMES = _core.CONTROLLER_MATRIX_NAMES
_METHODS = _core.METHODS
#: (row, column) dimensions of each matrix of eq. (4): ``n`` states, ``nu`` controls, ``ny``
#: measurements, ``nr`` residuals.
CONTROLLER_DIMS = {
    "a": ("n", "n"),
    "b_u": ("n", "nu"),
    "b_y": ("n", "ny"),
    "c": ("nu", "n"),
    "d": ("nu", "ny"),
    "c_r": ("nr", "n"),
    "d_ru": ("nr", "nu"),
    "d_ry": ("nr", "ny"),
}


def _matrix_property(name: str, doc: str) -> property:
    return property(lambda self: self._matrices[name], doc=doc)


class DiscreteController(Controller, domain="discrete"):
    """The observer-controller of eq. (4) sampled every ``dt`` seconds, run by the Rust core.

    Usually obtained from :meth:`fdcontrol.ObserverController.discretize`; this constructor
    builds one directly from discrete matrices (e.g. read from a controller file).

    Parameters
    ----------
    a : (n, n) array_like
        Discrete state matrix ``Â_d`` (dimensionless).
    b_u : (n, nu) array_like
        Discrete gain of the held control ``u[k]`` into the state, ``B̂u_d``.
    b_y : (n, ny) array_like
        Discrete gain of the held measurement ``y[k]`` into the state, ``B̂y_d``.
    c, d, c_r, d_ru, d_ry : array_like
        Output matrices of eq. (4), unchanged by the discretisation: ``c`` (nu, n), ``d``
        (nu, ny), ``c_r`` (nr, n), ``d_ru`` (nr, nu), ``d_ry`` (nr, ny).
    dt : float
        Sample time in seconds, ``> 0``.
    method : {"zoh", "rk4"} or None
        How the matrices were obtained from the continuous eq. (4), if known: exact zero-order
        hold, or one classical Runge-Kutta step of the held-input ODE.

    Raises
    ------
    ShapeError
        A matrix is not 2-D or does not fit the others (the message gives both shapes).
    NonFiniteError
        A matrix has a NaN or infinite entry.
    ParameterError
        ``dt`` is not finite and positive, or ``method`` is unknown.

    Notes
    -----
    The state starts at zero. :meth:`run` and :meth:`step` advance it; a call that fails (a
    non-finite sample, a wrong shape) leaves it unchanged. The matrix attributes are read-only
    copies.

    One object may be used from several threads: each call holds the runtime's lock for its
    whole duration, so calls run one after another, each one whole (a :meth:`run` is never
    interleaved with another call's samples), in the order the threads get the lock. A waiting
    call releases the GIL. For independent streams use one controller per stream.
    """

    __slots__ = ("_core", "_matrices", "_method")

    def __init__(self, *, a, b_u, b_y, c, d, c_r, d_ru, d_ry, dt, method=None) -> None:
        given = dict(zip(_MATRIX_NAMES, (a, b_u, b_y, c, d, c_r, d_ru, d_ry), strict=True))
        matrices = {name: as_matrix(name, value) for name, value in given.items()}
        matrix_dims(matrices, CONTROLLER_DIMS)
        self._attach(_core.DiscreteController(**matrices, dt=dt), method)

    @classmethod
    def _from_core(cls, core: _core.DiscreteController, method: str | None) -> DiscreteController:
        """Wrap a runtime object built by ``_core`` (used by ``ObserverController.discretize``)."""
        self = cls.__new__(cls)
        self._attach(core, method)
        return self

    def _attach(self, core: _core.DiscreteController, method: str | None) -> None:
        if method is not None and method not in _METHODS:
            raise ParameterError(f'`method` = {method!r} is invalid: expected "zoh", "rk4" or None')
        matrices = {}
        for name in _MATRIX_NAMES:
            value = getattr(core, name)
            value.flags.writeable = False
            matrices[name] = value
        self._core = core
        self._matrices = matrices
        self._method = method

    a = _matrix_property("a", "Discrete state matrix ``Â_d``, shape (n, n).")
    b_u = _matrix_property("b_u", "Discrete control gain ``B̂u_d``, shape (n, nu).")
    b_y = _matrix_property("b_y", "Discrete measurement gain ``B̂y_d``, shape (n, ny).")
    c = _matrix_property("c", "Control gain on the state ``Ĉ``, shape (nu, n).")
    d = _matrix_property("d", "Control feedthrough ``D̂``, shape (nu, ny).")
    c_r = _matrix_property("c_r", "Residual gain on the state ``Ĉr``, shape (nr, n).")
    d_ru = _matrix_property("d_ru", "Residual feedthrough of the control ``D̂ru``, (nr, nu).")
    d_ry = _matrix_property("d_ry", "Residual feedthrough of the measurements ``D̂ry``, (nr, ny).")

    @property
    def dt(self) -> float:
        """Sample time in seconds."""
        return self._core.dt

    @property
    def method(self) -> str | None:
        """``"zoh"`` or ``"rk4"`` when known: how the continuous eq. (4) was discretised."""
        return self._method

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

    def run(self, y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Run the controller over ``N`` samples of measurements.

        Parameters
        ----------
        y : (N, ny) array_like
            Measurements ``y[k]``, one sample per row, in the plant's output units. Any memory
            order; a C-ordered float64 array is read in place.

        Returns
        -------
        u : (N, nu) ndarray
            Controls ``u[k]`` (to be held over ``[t_k, t_k + dt)``).
        r : (N, nr) ndarray
            Residuals ``r[k]``.

        Raises
        ------
        ShapeError
            ``y`` is not of shape ``(N, ny)``, or ``y``, ``u`` or ``r`` would have more than
            :data:`fdcontrol._arrays.MAX_ENTRIES` entries (checked by shape, before anything
            is read or allocated).
        NonFiniteError
            A sample is NaN or infinite (the message gives sample and channel); the state is
            then unchanged.
        InputError
            ``y`` is not numeric.
        """
        y = as_float_array("y", y)
        if y.ndim == 2:
            check_rows("y", y.shape[0], {"u": self.nu, "r": self.nr})
        return self._core.run(y)

    def run_open_loop(self, y: npt.ArrayLike, u: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Run ``N`` samples open loop: the applied controls ``u`` drive the observer.

        ``x̂[k+1] = Ad x̂[k] + Byd y[k] + Bud u[k]`` and ``r[k] = c_r x̂[k] + d_ry y[k] +
        d_ru u[k]`` with the given ``u`` (the recorded actuator command), while the
        controller's own ``c x̂[k] + d y[k]`` is returned beside ``r`` for comparison (eq. (4)
        with the loop opened; ``fdcontrol-replay --open-loop``). Starts from the current
        state and leaves it where the run ends.

        Parameters
        ----------
        y : (N, ny) array_like
            Measurements, one sample per row.
        u : (N, nu) array_like
            Applied controls, one sample per row.

        Returns
        -------
        u_own : (N, nu) ndarray
            The controller's own controls.
        r : (N, nr) ndarray
            Residuals.

        Raises
        ------
        ShapeError, NonFiniteError, InputError
            As for :meth:`run` (``u`` named ``u_in``); the state is then unchanged.
        """
        return self._core.run_open_loop(as_float_array("y", y), as_float_array("u", u))

    def step(self, y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Advance one sample: ``y[k]`` of shape ``(ny,)`` in, ``(u[k], r[k])`` out.

        Shapes ``(nu,)`` and ``(nr,)``. Errors as for :meth:`run`.
        """
        return self._core.step(as_float_array("y", y))

    @property
    def state(self) -> np.ndarray:
        """The state ``x̂[k]`` before the next sample, shape ``(n,)`` (a copy)."""
        return self._core.state

    def set_state(self, x0: npt.ArrayLike) -> None:
        """Set the state to ``x0``, shape ``(n,)``, finite."""
        self._core.set_state(as_float_array("x0", x0))

    def reset(self) -> None:
        """Set the state to zero."""
        self._core.reset()

    def matrices(self) -> dict[str, np.ndarray]:
        """The eight discrete matrices by name, in the order ``a, b_u, ..., d_ry``."""
        return dict(self._matrices)

    def poles(self) -> np.ndarray:
        """Poles (``z``-plane, dimensionless) of the controller from ``y`` to ``[u; r]``:
        eig(Â_d + B̂u_d Ĉ), the ``A`` of :meth:`io_matrices`."""
        return np.linalg.eigvals(self.io_matrices()[0]).astype(complex)

    def equivalent_poles(self) -> np.ndarray:
        """The poles as continuous-time rates ``s = log(z) / dt`` (rad/s, principal branch,
        so ``|Im s| <= π/dt``); a pole at ``z = 0`` is taken at the smallest positive float,
        ``log z ≈ -708``."""
        z = self.poles()
        return np.log(np.where(z == 0, np.finfo(float).tiny, z)) / self.dt

    def fastest_mode(self) -> float:
        """Fastest mode as an equivalent continuous rate ``max |log z| / dt`` over the poles
        (rad/s; 0 for a static gain), comparable with
        :meth:`fdcontrol.ObserverController.fastest_mode`."""
        s = self.equivalent_poles()
        return float(np.max(np.abs(s))) if s.size else 0.0

    def __repr__(self) -> str:
        method = "" if self._method is None else f", method={self._method!r}"
        return (
            f"DiscreteController(n={self.n}, nu={self.nu}, ny={self.ny}, nr={self.nr}, "
            f"dt={self.dt!r}{method})"
        )
