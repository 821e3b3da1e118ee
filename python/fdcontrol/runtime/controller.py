"""The one interface of the observer-controller (4), continuous (``dt = None``) or discrete.

:class:`Controller` is the base of :class:`~fdcontrol.runtime.ObserverController`
(continuous, eq. (4)) and :class:`~fdcontrol.runtime.DiscreteController` (the recursion (4)
every ``dt`` seconds, run by the Rust core). Both hold the eight matrices ``a, b_u, b_y, c,
d, c_r, d_ru, d_ry`` and answer the same questions: sizes, the map from ``y`` to ``[u; r]``
(:meth:`Controller.io_matrices`), poles, fastest mode, export; ``dt`` says which time domain
the matrices are in. :func:`controller` builds either from matrices and ``dt``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import numpy.typing as npt
import scipy.signal

from fdcontrol import _core
from fdcontrol._statespace import controller_signals, save_mat, to_control

if TYPE_CHECKING:
    import control

    from fdcontrol._statespace import SignalNames

MATRIX_NAMES: tuple[str, ...] = tuple(_core.CONTROLLER_MATRIX_NAMES)


class Controller:
    """The observer-controller (4): the interface both time domains share.

    Subclasses provide :meth:`matrices`, ``n, nu, ny, nr``, :attr:`dt` (``None`` in
    continuous time, the sample time in seconds otherwise) and :meth:`fastest_mode`, and
    register as the class of their time domain (``class X(Controller, domain="discrete")``).
    """

    #: The class of each time domain, ``"continuous"`` and ``"discrete"``.
    _domains: ClassVar[dict[str, Callable[..., Controller]]] = {}

    if TYPE_CHECKING:
        # What every subclass provides (dataclass fields, or properties of the runtime):
        # the sizes and the eight matrices of eq. (4).
        @property
        def n(self) -> int: ...
        @property
        def nu(self) -> int: ...
        @property
        def ny(self) -> int: ...
        @property
        def nr(self) -> int: ...
        @property
        def a(self) -> np.ndarray: ...
        @property
        def b_u(self) -> np.ndarray: ...
        @property
        def b_y(self) -> np.ndarray: ...
        @property
        def c(self) -> np.ndarray: ...
        @property
        def d(self) -> np.ndarray: ...
        @property
        def c_r(self) -> np.ndarray: ...
        @property
        def d_ru(self) -> np.ndarray: ...
        @property
        def d_ry(self) -> np.ndarray: ...

    def __init_subclass__(cls, domain: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if domain is not None:
            Controller._domains[domain] = cls

    @property
    def dt(self) -> float | None:
        """Sample time in seconds; ``None`` for a continuous-time controller."""
        raise NotImplementedError

    @property
    def time_domain(self) -> str:
        """``"continuous"`` or ``"discrete"``."""
        return "continuous" if self.dt is None else "discrete"

    def matrices(self) -> dict[str, np.ndarray]:
        """The eight matrices of eq. (4) by name, in the order ``a, b_u, ..., d_ry``."""
        raise NotImplementedError

    def with_matrices(self, **changes: npt.ArrayLike) -> Controller:
        """A controller in the same time domain with some matrices replaced (validated)."""
        return controller({**self.matrices(), **changes}, self.dt)

    def at_dt(self, dt: float | None) -> Controller:
        """The same eight matrices read as a controller at sample time ``dt`` (``None``:
        continuous): a change of what the matrices mean, not a discretisation (for that see
        :meth:`fdcontrol.runtime.ObserverController.discretize`)."""
        return controller(self.matrices(), dt)

    def with_state_scale(self, scale: np.ndarray) -> Controller:
        """The same controller with state ``ξ = diag(scale) x̂`` (a diagonal similarity: the
        map from ``y`` to ``[u; r]`` is unchanged), ``scale`` of length :attr:`n`, nonzero."""
        s = np.asarray(scale, dtype=float)
        if s.shape != (self.n,) or not np.all(np.isfinite(s)) or np.any(s == 0):
            raise ValueError(f"`scale` must hold {self.n} finite nonzero numbers, got {s!r}")
        m = self.matrices()
        return self.with_matrices(
            a=m["a"] * s[:, None] / s[None, :],
            b_u=m["b_u"] * s[:, None],
            b_y=m["b_y"] * s[:, None],
            c=m["c"] / s[None, :],
            c_r=m["c_r"] / s[None, :],
        )

    def io_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A_k, B_k, C_k, D_k)`` of the controller as a system from ``y`` to ``[u; r]``.

        Eliminating the internal ``u`` from eq. (4): ``A_k = Â + B̂u Ĉ``,
        ``B_k = B̂y + B̂u D̂``, ``C_k = [Ĉ; Ĉr + D̂ru Ĉ]``, ``D_k = [D̂; D̂ry + D̂ru D̂]``.
        These are the ``Ā, B̄y, C̄r, D̄ry`` of Lemmas 3.1-3.2, on which alone the closed loop
        depends.
        """
        m = self.matrices()
        a_k = m["a"] + m["b_u"] @ m["c"]
        b_k = m["b_y"] + m["b_u"] @ m["d"]
        c_k = np.vstack([m["c"], m["c_r"] + m["d_ru"] @ m["c"]])
        d_k = np.vstack([m["d"], m["d_ry"] + m["d_ru"] @ m["d"]])
        return a_k, b_k, c_k, d_k

    def poles(self) -> np.ndarray:
        """Poles of the controller from ``y`` to ``[u; r]``: eig of the ``A_k`` of
        :meth:`io_matrices` (rad/s; ``z``-plane in discrete time)."""
        raise NotImplementedError

    def fastest_mode(self) -> float:
        """Largest pole magnitude as a rate, rad/s (0 for a static gain)."""
        raise NotImplementedError

    def to_scipy(self) -> scipy.signal.StateSpace:
        """The controller as a ``scipy.signal.StateSpace`` from ``y`` to ``[u; r]`` (discrete
        with ``dt`` seconds when :attr:`dt` is set)."""
        if self.dt is None:
            return scipy.signal.StateSpace(*self.io_matrices())
        return scipy.signal.StateSpace(*self.io_matrices(), dt=self.dt)

    def to_control(self, plant: SignalNames | None = None) -> control.StateSpace:
        """The controller as a ``control.StateSpace`` from ``y`` to ``[u; r]`` (see
        :meth:`io_matrices`), python-control's (the ``control`` extra), with ``dt``.

        With the ``plant`` it was designed for, the signals take its names (``y``, ``u`` and
        ``r_<fault>``); else ``y1..``, ``u1..``, ``r1..``. States are ``xhat1..``.
        """
        signals = controller_signals(self.n, self.nu, self.ny, self.nr, plant)
        return to_control(self.io_matrices(), self.dt, signals, self._system_name)

    def save_mat(self, path: str | Path, plant: SignalNames | None = None) -> Path:
        """Write the controller (``y`` to ``[u; r]``) to a MATLAB ``.mat`` file with its names
        (as :meth:`to_control`) and the groups ``y`` / ``u, r``; ``Ts`` is ``dt`` (0 in
        continuous time; see :func:`fdcontrol._statespace.save_mat`)."""
        signals = controller_signals(self.n, self.nu, self.ny, self.nr, plant)
        return save_mat(path, self.io_matrices(), self.dt, signals, self._system_name)

    @property
    def _system_name(self) -> str:
        return "controller" if self.dt is None else "discrete controller"


def controller(matrices: Mapping[str, npt.ArrayLike], dt: float | None = None) -> Controller:
    """The controller (4) with these eight matrices: an
    :class:`~fdcontrol.runtime.ObserverController` for ``dt = None``, else a
    :class:`~fdcontrol.runtime.DiscreteController` at ``dt`` seconds (designed in discrete
    time: ``method`` ``None``)."""
    if dt is None:
        return Controller._domains["continuous"](**matrices)
    return Controller._domains["discrete"](**matrices, dt=dt)


def io_controller(
    a: npt.ArrayLike,
    b_y: npt.ArrayLike,
    c: npt.ArrayLike,
    d: npt.ArrayLike,
    c_r: npt.ArrayLike,
    d_ry: npt.ArrayLike,
    dt: float | None = None,
) -> Controller:
    """The controller from ``y`` to ``[u; r]`` with the free gains of Lemma 3.2 zero
    (``B̂u = 0``, ``D̂ru = 0``): ``Â = Ā``, ``B̂y = B̄y``, ``Ĉr = C̄r``, ``D̂ry = D̄ry``, the form
    the synthesis works in."""
    nu, nr = np.shape(c)[0], np.shape(c_r)[0]
    n = np.shape(a)[0]
    matrices: dict[str, npt.ArrayLike] = {
        "a": a,
        "b_u": np.zeros((n, nu)),
        "b_y": b_y,
        "c": c,
        "d": d,
        "c_r": c_r,
        "d_ru": np.zeros((nr, nu)),
        "d_ry": d_ry,
    }
    return controller(matrices, dt)
