"""Closed loop of a plant (1)-(3) and an observer-controller (4), and its transfer T_inf (9).

The interconnection is formed from the signal equations directly, solving the algebraic loop
``y = C x + D u + Dd d + Df f``, ``u = Ĉ x̂ + D̂ y`` exactly. It holds for any ``D``, ``B̂u`` and
``D̂ru``, and does not use the paper's closed-loop formulas (5) (which assume ``D = 0``), so it
can check them and the synthesis that relies on them. A discrete plant (``plant.dt`` set) with
the matrices of a discrete controller gives the discrete closed loop by the same equations,
which hold at each sample (its ``A`` is then a transition matrix, its poles ``z``-plane poles)
and the loop keeps the plant's ``dt``: its python-control, scipy and ``.mat`` forms are
discrete with that sample time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal

from fdcontrol import _core
from fdcontrol._statespace import save_mat, to_control
from fdcontrol.errors import InputError, ShapeError, SingularMatrixError, TimebaseError
from fdcontrol.runtime.controller import Controller
from fdcontrol.runtime.discrete_controller import DiscreteController
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.interop import closed_loop_signals, closed_loop_system
from fdcontrol.systems.plant_types import PlantMatrices

#: Reciprocal condition number of ``I - D̂ D`` below which the algebraic loop is called singular
#: (1e-12; defined once, in the Rust core, which applies the same rule).
LOOP_RCOND: float = _core.ALGEBRAIC_LOOP_RCOND


@dataclass(frozen=True)
class ClosedLoop:
    """State space of ``T_inf`` (9): inputs ``[d; f]``, outputs ``[z; e]`` with ``e = r - f``.

    The state is ``[x; x̂]`` (plant, then controller). ``nd, nf, nz`` give the partition: the
    first ``nd`` inputs are ``d``, the next ``nf`` are ``f``; the first ``nz`` outputs are ``z``,
    the rest are ``e``. The names are the plant's (``e_<fault>`` for ``e``, ``xhat1..`` for the
    controller's states), used by :meth:`to_control` and :meth:`save_mat`. ``dt`` is ``None``
    for a continuous loop, else the sample time (s) of the discrete loop ``x[k+1] = A x[k] +
    B w[k]``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    nd: int
    nf: int
    nz: int
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()
    dt: float | None = None

    def block(
        self, outputs: str, inputs: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of one block: ``outputs`` in ``{"z", "e", "ze"}``, ``inputs`` in
        ``{"d", "f", "df"}``; e.g. ``block("z", "d")`` is ``T_zd``, ``block("e", "df")`` is
        ``[T_ed T_ef]``."""
        rows = {"z": slice(0, self.nz), "e": slice(self.nz, None), "ze": slice(None)}[outputs]
        cols = {"d": slice(0, self.nd), "f": slice(self.nd, None), "df": slice(None)}[inputs]
        return self.A, self.B[:, cols], self.C[rows], self.D[rows, cols]

    def poles(self) -> np.ndarray:
        """Closed-loop poles: ``s``-plane (rad/s) for a continuous loop, ``z``-plane
        (dimensionless) for a discrete one (see :meth:`equivalent_poles`)."""
        return np.linalg.eigvals(self.A)

    def equivalent_poles(self) -> np.ndarray:
        """Poles in rad/s: those of :meth:`poles` for a continuous loop, ``ln(z) / dt`` for a
        discrete one (``z = 0`` maps to ``-inf``)."""
        poles = self.poles()
        if self.dt is None:
            return poles
        with np.errstate(divide="ignore"):
            return np.log(poles.astype(complex)) / self.dt

    def to_scipy(self) -> scipy.signal.StateSpace:
        """``T_inf`` as a ``scipy.signal.StateSpace`` from ``[d; f]`` to ``[z; e]``
        (discrete with ``dt`` for a discrete loop)."""
        if self.dt is not None:
            return scipy.signal.StateSpace(self.A, self.B, self.C, self.D, dt=self.dt)
        return scipy.signal.StateSpace(self.A, self.B, self.C, self.D)

    def to_control(self):
        """``T_inf`` as a ``control.StateSpace`` with the signal names and ``dt`` (the
        ``control`` extra)."""
        matrices, signals = closed_loop_system(self)
        return to_control(matrices, self.dt, signals, "closed loop")

    def save_mat(self, path: str | Path) -> Path:
        """Write ``T_inf`` to a MATLAB ``.mat`` file with its names, ``Ts`` and the groups
        ``d, f`` / ``z, e`` (see :func:`fdcontrol._statespace.save_mat`)."""
        matrices, signals = closed_loop_system(self)
        return save_mat(path, matrices, self.dt, signals, "closed loop")


@dataclass(frozen=True)
class LoopSignals:
    """``u`` and ``y`` of the closed loop as linear maps, with the algebraic loop solved:
    ``u = u_x [x; x̂] + u_w [d; f]`` and ``y = y_x [x; x̂] + y_w [d; f]``."""

    u_x: np.ndarray
    u_w: np.ndarray
    y_x: np.ndarray
    y_w: np.ndarray


def loop_signals(plant: PlantMatrices, controller: Controller) -> LoopSignals:
    """Solve ``(I - D̂ D) u = Ĉ x̂ + D̂ (C x + Dd d + Df f)``, then ``y`` from (3).

    Raises
    ------
    ShapeError
        The controller's ``ny``, ``nu`` or ``nr`` does not match the plant's ``ny``, ``nu``, ``nf``.
    SingularMatrixError
        ``I - D̂ D`` is singular, so the algebraic loop has no unique solution.
    """
    check_loop_arguments(plant, controller)
    k = controller
    nu, ny, nf = plant.B.shape[1], plant.C.shape[0], plant.Bf.shape[1]
    for what, got, want in (("ny", k.ny, ny), ("nu", k.nu, nu), ("nr", k.nr, nf)):
        if got != want:
            raise ShapeError(
                f"controller has {what} = {got}, but the plant needs {want} "
                f"(ny, nu of the plant; nr = nf = number of faults)"
            )
    loop = np.eye(nu) - k.d @ plant.D
    if nu and np.linalg.cond(loop) * LOOP_RCOND > 1:
        raise SingularMatrixError("the algebraic loop matrix I - d D is singular")
    u_x = np.linalg.solve(loop, np.hstack([k.d @ plant.C, k.c]))
    u_w = np.linalg.solve(loop, k.d @ np.hstack([plant.Dd, plant.Df]))
    y_x = np.hstack([plant.C, np.zeros((ny, k.n))]) + plant.D @ u_x
    y_w = np.hstack([plant.Dd, plant.Df]) + plant.D @ u_w
    return LoopSignals(u_x=u_x, u_w=u_w, y_x=y_x, y_w=y_w)


#: What the closed loop reads from its ``plant``: the matrices of eqs. (1)-(3) and ``dt``
#: (:class:`~fdcontrol.systems.plant_types.PlantMatrices`).
PLANT_ATTRIBUTES = ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd", "dt")


def check_loop_arguments(plant: object, controller: object) -> None:
    """:class:`InputError` unless ``plant`` has the matrices of (1)-(3) and ``dt`` and
    ``controller`` is an :class:`ObserverController` (or, for the discrete loop, a
    :class:`DiscreteController`)."""
    missing = [name for name in PLANT_ATTRIBUTES if not hasattr(plant, name)]
    if missing:
        raise InputError(
            f"`plant` must be a fdcontrol.Plant; got {type(plant).__name__} (no {missing[0]})"
        )
    if not isinstance(controller, ObserverController | DiscreteController):
        raise InputError(
            "`controller` must be a fdcontrol.ObserverController or DiscreteController; got "
            f"{type(controller).__name__}"
        )


def _check_timebase(plant: PlantMatrices, controller: Controller) -> None:
    """:class:`TimebaseError` for a :class:`DiscreteController` on a continuous plant or one of
    another ``dt`` (the loop of :func:`closed_loop` is continuous or discrete throughout; the
    sampled-data loop of a continuous plant and a discrete controller is
    :mod:`fdcontrol.analysis.sampled_data`'s, which uses :func:`loop_signals` only)."""
    dt, k_dt = plant.dt, controller.dt
    if k_dt is not None and (dt is None or abs(k_dt - dt) > 1e-9 * dt):
        raise TimebaseError(
            f"`controller` is sampled at dt = {k_dt!r} s but `plant` has dt = {dt!r} s "
            "(None: continuous time); a discrete controller needs the plant discretised at its "
            "sample time: plant.discretize(controller.dt)"
        )


def closed_loop(plant: PlantMatrices, controller: Controller) -> ClosedLoop:
    """Connect ``plant`` (matrices ``A, B, Bd, Bf, C, D, Dd, Df, Cz, Dz, Dzd``) and ``controller``.

    The loop has the plant's ``dt`` (``None``: continuous). A discrete plant takes a
    :class:`DiscreteController` of its sample time, or an :class:`ObserverController` holding
    the matrices of the discrete recursion (4) (what discrete synthesis returns).

    Raises the errors of :func:`loop_signals`, and :class:`~fdcontrol.errors.TimebaseError`
    for a :class:`DiscreteController` on a continuous plant or on one of another ``dt``.

    Examples
    --------
    >>> import numpy as np
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> plant = mass_spring()
    >>> loop = fdcontrol.closed_loop(plant, fdcontrol.synthesize(plant).controller)
    >>> loop.A.shape, bool(np.max(loop.poles().real) < 0)
    ((4, 4), True)
    """
    check_loop_arguments(plant, controller)
    _check_timebase(plant, controller)
    k = controller
    n, ny = plant.A.shape[0], plant.C.shape[0]
    nd, nf, nz = plant.Bd.shape[1], plant.Bf.shape[1], plant.Cz.shape[0]
    nk = k.n
    signals = loop_signals(plant, k)
    u_x, u_w, y_x, y_w = signals.u_x, signals.u_w, signals.y_x, signals.y_w

    a_open = np.block([[plant.A, np.zeros((n, nk))], [np.zeros((nk, n)), k.a]])
    b_open = np.block([[plant.Bd, plant.Bf], [np.zeros((nk, nd + nf))]])
    into_u = np.vstack([plant.B, k.b_u])
    into_y = np.vstack([np.zeros((n, ny)), k.b_y])
    a_cl = a_open + into_u @ u_x + into_y @ y_x
    b_cl = b_open + into_u @ u_w + into_y @ y_w

    z_x = np.hstack([plant.Cz, np.zeros((nz, nk))]) + plant.Dz @ u_x
    z_w = np.hstack([plant.Dzd, np.zeros((nz, nf))]) + plant.Dz @ u_w
    e_x = np.hstack([np.zeros((nf, n)), k.c_r]) + k.d_ru @ u_x + k.d_ry @ y_x
    e_w = k.d_ru @ u_w + k.d_ry @ y_w - np.hstack([np.zeros((nf, nd)), np.eye(nf)])
    return ClosedLoop(
        A=a_cl,
        B=b_cl,
        C=np.vstack([z_x, e_x]),
        D=np.vstack([z_w, e_w]),
        nd=nd,
        nf=nf,
        nz=nz,
        **closed_loop_signals(plant, nk),
        dt=getattr(plant, "dt", None),
    )
