"""State-space systems in and out: python-control, ``scipy.signal`` and MATLAB ``.mat`` files.

One job: turn the ``(A, B, C, D)`` of a continuous (``dt = None``) or discrete (``dt``
seconds) system with named signals into a ``control.StateSpace`` or a ``.mat`` file, and read
the matrices, sample time and names back from a ``control.StateSpace`` or a
``scipy.signal.StateSpace``. The classes (:class:`fdcontrol.Plant`, the controllers, the closed
loop) call it through thin methods. python-control is optional (the ``control`` extra) and is
imported only by :func:`require_control`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from fdcontrol._arrays import as_matrix, matrix_dims
from fdcontrol.errors import InputError, MissingDependencyError

#: The command that installs python-control with fdcontrol.
CONTROL_EXTRA = "pip install 'fdcontrol[control]'"

_SYSTEM_DIMS = {"A": ("n", "n"), "B": ("n", "m"), "C": ("p", "n"), "D": ("p", "m")}


@dataclass(frozen=True)
class Signals:
    """Names of a system's inputs, outputs and states, and groups of its inputs and outputs.

    ``input_groups`` / ``output_groups`` map a group name (e.g. ``"u"``, ``"d"``, ``"f"``) to
    the 0-based indices of its signals, in order; MATLAB's ``InputGroup`` / ``OutputGroup``.
    """

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    input_groups: Mapping[str, tuple[int, ...]]
    output_groups: Mapping[str, tuple[int, ...]]


class SignalNames(Protocol):
    """The names a controller's signals take from its plant (:class:`fdcontrol.Plant` has
    them): measurements, controls and faults."""

    @property
    def output_names(self) -> tuple[str, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    @property
    def fault_names(self) -> tuple[str, ...]: ...


@dataclass(frozen=True)
class StateSpaceData:
    """What :func:`read_statespace` found: the matrices, the sample time and the names.

    ``dt`` is ``None`` for a continuous-time system, else the sample time in seconds (``True``
    for python-control's discrete system of unspecified period). The names are ``None``
    where the source has none (scipy).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | bool | None
    inputs: tuple[str, ...] | None
    outputs: tuple[str, ...] | None
    states: tuple[str, ...] | None
    source: str
    name: str | None = None


def require_control():
    """The ``control`` module, or :class:`~fdcontrol.errors.MissingDependencyError` saying
    how to install it."""
    try:
        import control
    except ImportError as exc:
        raise MissingDependencyError(
            f"python-control is not installed; it is fdcontrol's optional `control` extra: "
            f"{CONTROL_EXTRA}"
        ) from exc
    return control


def _kind(system: object) -> str:
    """``"control"`` or ``"scipy"`` by the module that defines ``system``'s class."""
    for cls in type(system).__mro__:
        top = cls.__module__.split(".")[0]
        if top in ("control", "scipy"):
            return top
    return ""


def read_statespace(system: object, name: str = "sys") -> StateSpaceData:
    """Matrices, sample time and signal names of a ``control.StateSpace`` or a
    ``scipy.signal.StateSpace`` (continuous or discrete).

    Raises
    ------
    InputError
        ``system`` is a transfer function or zeros-poles-gain form (the message gives the
        conversion command), a nonlinear system, or not a state-space system at all; or its
        matrices are not real and finite.
    """
    kind = _kind(system)
    if kind == "control":
        return _read_control(system, name)
    if kind == "scipy":
        return _read_scipy(system, name)
    raise InputError(
        f"`{name}` must be a control.StateSpace or a scipy.signal.StateSpace; got "
        f"{type(system).__name__} (for bare matrices use fdcontrol.Plant(A, B, ...))"
    )


def _read_control(system, name: str) -> StateSpaceData:
    control = require_control()
    if isinstance(system, control.TransferFunction):
        raise InputError(
            f"`{name}` is a control.TransferFunction; convert it to state space first: "
            f"control.ss({name}) (signal names are kept)"
        )
    if not isinstance(system, control.StateSpace):
        raise InputError(
            f"`{name}` is a {type(system).__name__}, not a linear control.StateSpace; "
            f"linearise it first: {name}.linearize(x0, u0)"
        )
    dt = system.dt
    return StateSpaceData(
        *_matrices(system.A, system.B, system.C, system.D, name),
        dt=None if dt in (0, None) else dt,
        inputs=tuple(system.input_labels),
        outputs=tuple(system.output_labels),
        states=tuple(system.state_labels),
        source="control.StateSpace",
        name=system.name,
    )


def _read_scipy(system, name: str) -> StateSpaceData:
    import scipy.signal

    for form in (scipy.signal.TransferFunction, scipy.signal.ZerosPolesGain):
        if isinstance(system, form):
            raise InputError(
                f"`{name}` is a scipy.signal.{form.__name__}; convert it to state space "
                f"first: {name}.to_ss()"
            )
    if not isinstance(system, scipy.signal.StateSpace):
        raise InputError(f"`{name}` must be a scipy.signal.StateSpace; got {type(system).__name__}")
    return StateSpaceData(
        *_matrices(system.A, system.B, system.C, system.D, name),
        dt=system.dt,
        inputs=None,
        outputs=None,
        states=None,
        source="scipy.signal.StateSpace",
    )


def _matrices(
    A: object, B: object, C: object, D: object, name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four matrices, real, finite and of matching shapes (errors say ``sys.A`` etc.)."""
    given = {"A": A, "B": B, "C": C, "D": D}
    checked = {key: as_matrix(f"{name}.{key}", value) for key, value in given.items()}
    matrix_dims(checked, _SYSTEM_DIMS)
    return checked["A"], checked["B"], checked["C"], checked["D"]


def _unique(what: str, names: Sequence[str]) -> list[str]:
    repeated = sorted({n for n in names if list(names).count(n) > 1})
    if repeated:
        raise InputError(
            f"the {what} names must be unique to export the system, but {repeated} repeat; "
            "rename them (e.g. Plant.replace(regulated_names=...))"
        )
    return list(names)


def to_control(matrices, dt: float | None, signals: Signals, name: str):
    """``(A, B, C, D)`` as a ``control.StateSpace`` with the names of ``signals``.

    ``dt`` is ``None`` for continuous time (python-control's ``dt = 0``), else seconds.
    Raises :class:`~fdcontrol.errors.MissingDependencyError` without python-control and
    :class:`~fdcontrol.errors.InputError` when names repeat (python-control would merge them).
    """
    control = require_control()
    a, b, c, d = (np.array(m, dtype=np.float64) for m in matrices)
    return control.ss(
        a,
        b,
        c,
        d,
        0 if dt is None else dt,
        inputs=_unique("input", signals.inputs),
        outputs=_unique("output", signals.outputs),
        states=_unique("state", signals.states),
        name=name,
    )


def _cell(names: Sequence[str]) -> np.ndarray:
    """A column cell array of strings for ``scipy.io.savemat``."""
    cell = np.empty((len(names), 1), dtype=object)
    for i, text in enumerate(names):
        cell[i, 0] = text
    return cell


def _groups(groups: Mapping[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """Group -> 1-based row vector of indices (MATLAB's InputGroup / OutputGroup)."""
    return {
        key: np.array([[i + 1 for i in index]], dtype=np.float64) for key, index in groups.items()
    }


def save_mat(path: str | Path, matrices, dt: float | None, signals: Signals, name: str) -> Path:
    """Write ``(A, B, C, D)`` and the names to a MATLAB ``.mat`` file (``scipy.io.savemat``).

    Variables: ``A, B, C, D``; ``Ts`` (0 for continuous time, else seconds); ``Name``; and the
    struct ``names`` with the cell arrays ``InputName``, ``OutputName``, ``StateName`` and the
    structs ``InputGroup``, ``OutputGroup`` (1-based indices). In MATLAB::

        s = load('plant.mat');
        sys = ss(s.A, s.B, s.C, s.D, s.Ts, 'InputName', s.names.InputName, ...
                 'OutputName', s.names.OutputName, 'StateName', s.names.StateName, ...
                 'InputGroup', s.names.InputGroup, 'OutputGroup', s.names.OutputGroup);

    (the same line is stored in the variable ``load_command``). Returns the path written.

    Raises :class:`~fdcontrol.errors.InputError` naming ``path`` when it is not a path
    (``str`` or ``os.PathLike``), does not end in ``.mat``, lies in a directory that does not
    exist, or cannot be written (the operating system's reason).
    """
    import scipy.io

    if not isinstance(path, str | os.PathLike):
        raise InputError(
            f"`path` must be a file path (str or os.PathLike) ending in .mat; got "
            f"{type(path).__name__}"
        )
    path = Path(path)
    if path.suffix != ".mat":
        raise InputError(f"`path` must end in .mat; got {str(path)!r}")
    if not path.parent.is_dir():
        raise InputError(
            f"cannot write `path` = {str(path)!r}: the directory {str(path.parent)!r} does not "
            "exist"
        )
    names = {
        "InputName": _cell(signals.inputs),
        "OutputName": _cell(signals.outputs),
        "StateName": _cell(signals.states),
        "InputGroup": _groups(signals.input_groups),
        "OutputGroup": _groups(signals.output_groups),
    }
    a, b, c, d = (np.array(m, dtype=np.float64) for m in matrices)
    content = {
        "A": a,
        "B": b,
        "C": c,
        "D": d,
        "Ts": 0.0 if dt is None else float(dt),
        "Name": name,
        "names": names,
        "load_command": MATLAB_LOAD.format(file=path.name),
    }
    try:
        with path.open("wb") as fh:
            scipy.io.savemat(fh, content, oned_as="column")
    except OSError as exc:
        raise InputError(f"cannot write `path` = {str(path)!r}: {exc.strerror or exc}") from exc
    return path


#: The MATLAB line that rebuilds the system from a file written by :func:`save_mat`.
MATLAB_LOAD = (
    "s = load('{file}'); sys = ss(s.A, s.B, s.C, s.D, s.Ts, 'InputName', s.names.InputName, "
    "'OutputName', s.names.OutputName, 'StateName', s.names.StateName, "
    "'InputGroup', s.names.InputGroup, 'OutputGroup', s.names.OutputGroup);"
)


def default_names(prefix: str, count: int) -> tuple[str, ...]:
    """``prefix1, prefix2, ...``: the names of signals that have none of their own."""
    return tuple(f"{prefix}{i + 1}" for i in range(count))


def controller_signals(
    n: int, nu: int, ny: int, nr: int, plant: SignalNames | None = None
) -> Signals:
    """Names of a controller of eq. (4) as a system from ``y`` to ``[u; r]``.

    With a ``plant`` (a :class:`fdcontrol.Plant`), ``y`` and ``u`` take its measurement and
    control names and residual ``i`` is ``r_<fault i>``; without, ``y1..``, ``u1..``, ``r1..``.
    The states are ``xhat1..``.
    """
    ys, us, rs = default_names("y", ny), default_names("u", nu), default_names("r", nr)
    if plant is not None:
        try:
            ys, us = tuple(plant.output_names), tuple(plant.input_names)
            rs = tuple(f"r_{f}" for f in plant.fault_names)
        except AttributeError as exc:
            raise InputError(
                f"`plant` must be a fdcontrol.Plant (for the signal names); got "
                f"{type(plant).__name__}"
            ) from exc
        if (len(ys), len(us), len(rs)) != (ny, nu, nr):
            raise InputError(
                f"`plant` has ny, nu, nf = {len(ys)}, {len(us)}, {len(rs)}, but the controller "
                f"has ny, nu, nr = {ny}, {nu}, {nr}"
            )
    return Signals(
        inputs=ys,
        outputs=us + rs,
        states=default_names("xhat", n),
        input_groups={"y": tuple(range(ny))},
        output_groups={"u": tuple(range(nu)), "r": tuple(range(nu, nu + nr))},
    )
