"""Time-domain simulation of the plant, eqs. (1)-(3), alone or with the controller of eq. (4).

Run by the Rust core (``fdcontrol._core``), without per-sample Python work. Time is in
seconds: sample ``k`` is at ``t_k = k dt``, row ``k`` of every output series holds the values
at ``t_k``, and the exogenous inputs ``d[k]``, ``f[k]`` (and, open loop, ``u[k]``) are held
over ``[t_k, t_k + dt)``. The algebraic loop ``y = C x + D u + Dd d + Df f``,
``u = Ĉ x̂ + D̂ y`` is solved exactly at every sample (and every RK4 stage).

Two loops (``method``):

* ``"zoh"``: the sampled-data loop the runtime executes. The plant is discretised by the exact
  zero-order hold with ``[d, u, f]`` held, the controller by the ZOH of eq. (4) with
  ``(u[k], y[k])`` held (:meth:`fdcontrol.ObserverController.discretize`).
* ``"rk4"``: the continuous closed loop, plant and continuous controller together, integrated
  by classical fourth-order Runge-Kutta with step ``dt``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_float_array, check_rows
from fdcontrol.errors import InputError, ParameterError
from fdcontrol.runtime import DiscreteController
from fdcontrol.runtime.controller import Controller
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.plant import Plant

_METHODS = _core.METHODS


@dataclass(frozen=True)
class Simulation:
    """Closed-loop time series; row ``k`` of each array is the value at ``t[k] = k dt``."""

    #: Sample times in seconds, shape ``(N,)``.
    t: np.ndarray
    #: Plant state, shape ``(N, n)``.
    x: np.ndarray
    #: Controller state, shape ``(N, nc)``.
    xhat: np.ndarray
    #: Regulated output, eq. (2), shape ``(N, nz)``.
    z: np.ndarray
    #: Measurements, eq. (3), shape ``(N, ny)``.
    y: np.ndarray
    #: Controls, eq. (4), shape ``(N, nu)``.
    u: np.ndarray
    #: Residuals, eq. (4), shape ``(N, nr)``.
    r: np.ndarray


@dataclass(frozen=True)
class OpenLoopSimulation:
    """Open-loop time series of the plant; row ``k`` is the value at ``t[k] = k dt``."""

    #: Sample times in seconds, shape ``(N,)``.
    t: np.ndarray
    #: Plant state, shape ``(N, n)``.
    x: np.ndarray
    #: Regulated output, eq. (2), shape ``(N, nz)``.
    z: np.ndarray
    #: Measurements, eq. (3), shape ``(N, ny)``.
    y: np.ndarray


def _core_plant(plant: Plant) -> _core.Plant:
    try:
        plant.require_continuous("simulation (it integrates the plant between samples)")
        p = plant
        matrices = {
            "a": p.A,
            "b": p.B,
            "bd": p.Bd,
            "bf": p.Bf,
            "c": p.C,
            "d": p.D,
            "dd": p.Dd,
            "df": p.Df,
            "cz": p.Cz,
            "dz": p.Dz,
            "dzd": p.Dzd,
        }
    except AttributeError as exc:
        raise InputError(
            f"`plant` must be a fdcontrol.Plant (matrices A, B, Bd, Bf, C, D, Dd, Df, Cz, "
            f"Dz, Dzd); got {type(plant).__name__}"
        ) from exc
    return _core.Plant(**{key: as_float_array(key, m) for key, m in matrices.items()})


def _check_method(method: object) -> str:
    if not isinstance(method, str) or method not in _METHODS:
        raise ParameterError(f'`method` = {method!r} is invalid: expected "zoh" or "rk4"')
    return method


def _inputs(
    given: dict[str, object], widths: dict[str, int], results: dict[str, int]
) -> dict[str, np.ndarray]:
    """Input series by name; ``None`` becomes zeros with as many rows as the first series
    given (shape checks are the runtime's). The zero series and the ``results`` (name ->
    columns) of the run are checked against the size budget first."""
    arrays = {name: None if v is None else as_float_array(name, v) for name, v in given.items()}
    present = {name: a for name, a in arrays.items() if a is not None}
    if not present:
        names = " or ".join(f"`{name}`" for name in given)
        raise InputError(f"give {names}: the number of samples N is its number of rows")
    first, rows = next(((k, a.shape[0]) for k, a in present.items() if a.ndim == 2), ("", 0))
    zeros = {name: widths[name] for name, a in arrays.items() if a is None}
    check_rows(first, rows, {**zeros, **results})
    return {name: np.zeros((rows, widths[name])) if a is None else a for name, a in arrays.items()}


def _times(rows: int, dt: float) -> np.ndarray:
    return np.arange(rows) * float(dt)


def simulate(
    plant: Plant,
    controller: Controller,
    d: npt.ArrayLike | None,
    f: npt.ArrayLike | None,
    dt: float,
    *,
    method: str = "zoh",
    x0: npt.ArrayLike | None = None,
    xhat0: npt.ArrayLike | None = None,
) -> Simulation:
    """Simulate the plant (1)-(3) in closed loop with the controller (4).

    Parameters
    ----------
    plant : fdcontrol.Plant
        The plant (anything with its matrices ``A, B, Bd, Bf, C, D, Dd, Df, Cz, Dz, Dzd``).
    controller : ObserverController or DiscreteController
        The continuous controller of eq. (4), discretised at ``dt`` by ZOH for ``"zoh"``; or a
        :class:`~fdcontrol.runtime.DiscreteController` of sample time ``dt`` (within a relative
        ``_core.DT_MATCH_RTOL`` = 1e-9, as a runtime matches a file's ``dt``), used as is
        (``"zoh"`` only; its own state is neither used nor changed).
    d : (N, nd) array_like or None
        Disturbance ``d[k]``, held over each sample; None for zero.
    f : (N, nf) array_like or None
        Faults ``f[k]``, held over each sample; None for zero. ``d`` and ``f`` cannot both be
        None: the number of samples ``N`` is their number of rows.
    dt : float
        Sample time (``"zoh"``) or RK4 step (``"rk4"``) in seconds, ``> 0``.
    method : {"zoh", "rk4"}
        The sampled-data loop, or the continuous loop integrated by RK4 (see the module
        documentation).
    x0 : (n,) array_like, optional
        Initial plant state (default zero).
    xhat0 : (nc,) array_like, optional
        Initial controller state (default zero).

    Returns
    -------
    Simulation
        ``t, x, xhat, z, y, u, r`` at ``t_k = k dt``, ``k = 0, ..., N-1`` (the values at
        ``t_k`` before the step to ``t_{k+1}``).

    Raises
    ------
    ShapeError
        An input series or initial state has the wrong shape, or the controller's ``nu`` or
        ``ny`` is not the plant's.
    NonFiniteError
        An input sample is NaN or infinite (the message gives series, sample and channel).
    ParameterError
        ``dt`` is not finite and positive, ``method`` is unknown, or a ``DiscreteController``
        is given with ``method="rk4"`` or another ``dt``.
    SingularMatrixError
        ``I - D D̂`` is singular: the algebraic loop has no unique solution.
    InputError
        ``plant`` or ``controller`` is of the wrong type, or an input is not numeric.

    Examples
    --------
    >>> import numpy as np
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> plant = mass_spring()
    >>> k = fdcontrol.synthesize(plant).controller.discretize(1e-3)
    >>> d = np.ones((2000, 1))                       # a 1 N step of the disturbance
    >>> sim = fdcontrol.simulate(plant, k, d, None, 1e-3)
    >>> sim.y.shape, sim.u.shape, sim.r.shape
    ((2000, 2), (2000, 1), (2000, 1))
    """
    loop, core_plant = _runtime_loop(plant, controller, dt, method)
    loop.set_controller_state(
        np.zeros(loop.nc) if xhat0 is None else as_float_array("xhat0", xhat0)
    )
    if x0 is not None:
        loop.set_plant_state(as_float_array("x0", x0))
    p, nc = core_plant, loop.nc
    outputs = {"x": p.n, "xhat": nc, "z": p.nz, "y": p.ny, "u": p.nu, "r": p.nf}
    series = _inputs({"d": d, "f": f}, {"d": core_plant.nd, "f": core_plant.nf}, outputs)
    x, xhat, z, y, u, r = loop.run(series["d"], series["f"])
    return Simulation(_times(x.shape[0], loop.dt), x, xhat, z, y, u, r)


def runtime_loop(
    plant: Plant, controller: Controller, dt: float, method: str = "zoh"
) -> _core.ClosedLoop:
    """The runtime's closed loop of ``plant`` and ``controller`` (arguments as for
    :func:`simulate`), both states zero; errors as :func:`simulate` raises them. Calls on it
    from several threads run one after another, each whole (docs/toolbox.md, Threads)."""
    return _runtime_loop(plant, controller, dt, method)[0]


def _runtime_loop(
    plant: Plant, controller: Controller, dt: float, method: str
) -> tuple[_core.ClosedLoop, _core.Plant]:
    method = _check_method(method)
    core_plant = _core_plant(plant)
    if isinstance(controller, DiscreteController):
        if method != "zoh":
            raise ParameterError(
                '`method` = "rk4" needs the continuous ObserverController; a DiscreteController '
                'runs in the sampled-data loop (method="zoh")'
            )
        # The rule by which a runtime picks a file's discrete form for a requested dt.
        try:
            same_dt = abs(float(dt) - controller.dt) <= _core.DT_MATCH_RTOL * controller.dt
        except (TypeError, ValueError):
            same_dt = False
        if not same_dt:
            raise ParameterError(
                f"`dt` = {dt!r} is invalid: the DiscreteController samples every "
                f"{controller.dt!r} s"
            )
        loop = _core.ClosedLoop.sampled(core_plant, controller._core)
    elif isinstance(controller, ObserverController):
        core_controller = _core.ObserverController(**controller.matrices())
        if method == "zoh":
            loop = _core.ClosedLoop.sampled(core_plant, core_controller.discretize(dt, "zoh"))
        else:
            loop = _core.ClosedLoop.continuous(core_plant, core_controller, dt)
    else:
        raise InputError(
            "`controller` must be a fdcontrol.ObserverController or "
            f"fdcontrol.runtime.DiscreteController; got {type(controller).__name__}"
        )
    return loop, core_plant


def simulate_open_loop(
    plant: Plant,
    d: npt.ArrayLike | None,
    u: npt.ArrayLike | None,
    f: npt.ArrayLike | None,
    dt: float,
    *,
    method: str = "zoh",
    x0: npt.ArrayLike | None = None,
) -> OpenLoopSimulation:
    """Simulate the plant (1)-(3) alone, e.g. the passive vehicle (``u = None``, zero).

    Parameters
    ----------
    plant : fdcontrol.Plant
        The plant.
    d, u, f : (N, nd), (N, nu), (N, nf) array_like or None
        Disturbance, control and faults, held over each sample; None for zero (at least one
        must be given: ``N`` is its number of rows).
    dt : float
        Sample time in seconds, ``> 0``.
    method : {"zoh", "rk4"}
        Exact zero-order-hold step, or one classical RK4 step per sample.
    x0 : (n,) array_like, optional
        Initial state (default zero).

    Returns
    -------
    OpenLoopSimulation
        ``t, x, z, y`` at ``t_k = k dt``.

    Raises
    ------
    ShapeError, NonFiniteError, ParameterError, InputError
        As for :func:`simulate`.

    Examples
    --------
    The passive mass under a 1 N force settles at the static deflection ``1/4`` m:

    >>> import numpy as np
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> sim = fdcontrol.simulate_open_loop(mass_spring(), np.ones((60000, 1)), None, None, 1e-3)
    >>> round(float(sim.y[-1, 0]), 4)
    0.25
    """
    method = _check_method(method)
    core_plant = _core_plant(plant)
    sim = _core.PlantSimulator(core_plant, dt, method)
    if x0 is not None:
        sim.set_state(as_float_array("x0", x0))
    widths = {"d": core_plant.nd, "u": core_plant.nu, "f": core_plant.nf}
    outputs = {"x": core_plant.n, "z": core_plant.nz, "y": core_plant.ny}
    series = _inputs({"d": d, "u": u, "f": f}, widths, outputs)
    x, z, y = sim.run(series["d"], series["u"], series["f"])
    return OpenLoopSimulation(_times(x.shape[0], sim.dt), x, z, y)


def time_rms(series: npt.ArrayLike) -> np.ndarray:
    """Root mean square over time of each column of a sampled series (rows are samples):
    ``sqrt(mean_k x[k]²)`` per channel, in the series' unit, shape ``(channels,)``."""
    series = np.asarray(series, dtype=float)
    return np.sqrt(np.mean(series**2, axis=0))
