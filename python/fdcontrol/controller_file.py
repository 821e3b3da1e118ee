"""The controller file (JSON, format versions 1 and 2, ``docs/controller-format.md``).

It carries one observer-controller of eq. (4) to a runtime (the Rust core,
``fdcontrol-replay``): the continuous matrices and, optionally, a discretised form with its
sample time, or a controller designed in discrete time by its discrete form only
(``method`` :data:`DISCRETE_DESIGN`), or (version 2) a discrete controller scheduled on a
measured parameter, one discrete form per breakpoint (:class:`ScheduleForm`); the names and
units of ``y``, ``u`` and ``r``; CUSUM settings per residual; and provenance. Floats are
written in the shortest form that reads back to the same double, so Python → file → Rust →
file → Python is bit-exact.

There is one reader and one writer, in Rust (``crates/fdcontrol-file``), shared with
``fdcontrol-replay`` through ``fdcontrol._core``: :func:`load_controller` reads and validates
a file into a :class:`ControllerFile` (read-only views of what the reader returns),
:func:`save_controller` writes one. Every problem raises
:class:`~fdcontrol.errors.ControllerFileError` naming the JSON path of the offending value, in
the words ``fdcontrol-replay`` prints.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol import _core
from fdcontrol.errors import ControllerFileError, FdcontrolError
from fdcontrol.runtime.controller import Controller
from fdcontrol.runtime.discrete_controller import DiscreteController
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.runtime.scheduled import ScheduledDiscreteController

#: Value of the top-level ``format`` key.
FORMAT: str = _core.FILE_FORMAT
#: The format version of a file without a schedule (every such file is written as version 1).
VERSION: int = _core.FILE_VERSION
#: The format version of a file with a ``schedule``.
SCHEDULE_VERSION: int = _core.FILE_SCHEDULE_VERSION
#: The format versions read.
VERSIONS: tuple[int, ...] = tuple(_core.FILE_VERSIONS)
#: The discretisation methods of the ``discrete`` form.
METHODS: tuple[str, ...] = _core.METHODS
#: ``discrete.method`` of a controller designed in discrete time (``"discrete-design"``): the
#: file then has no continuous form.
DISCRETE_DESIGN: str = _core.DISCRETE_DESIGN
#: The eight matrices of eq. (4), in the order of the file.
MATRIX_NAMES: tuple[str, ...] = _core.CONTROLLER_MATRIX_NAMES
#: Deepest nesting of lists and dicts in the provenance, the provenance dict being level 1:
#: the writer refuses deeper, so whatever it writes reads back.
MAX_PROVENANCE_DEPTH: int = _core.MAX_PROVENANCE_DEPTH


def _read_only(m: np.ndarray) -> np.ndarray:
    m.flags.writeable = False
    return m


@dataclass(frozen=True)
class Signal:
    """A named signal with its SI unit (``""``: unspecified)."""

    name: str
    unit: str = ""


@dataclass(frozen=True)
class Signals:
    """Names and units of the measurements ``y``, controls ``u`` and residuals ``r``."""

    y: tuple[Signal, ...]
    u: tuple[Signal, ...]
    r: tuple[Signal, ...]

    @classmethod
    def default(cls, ny: int, nu: int, nr: int) -> Signals:
        """``y1.., u1.., r1..`` without units."""
        return cls(
            y=tuple(Signal(f"y{i + 1}") for i in range(ny)),
            u=tuple(Signal(f"u{i + 1}") for i in range(nu)),
            r=tuple(Signal(f"r{i + 1}") for i in range(nr)),
        )

    @classmethod
    def _from_doc(cls, doc: Mapping[str, list[dict[str, str]]]) -> Signals:
        return cls(**{key: tuple(Signal(**s) for s in doc[key]) for key in ("y", "u", "r")})

    def _doc(self) -> dict[str, list[dict[str, str]]]:
        return {key: [dataclasses.asdict(s) for s in getattr(self, key)] for key in ("y", "u", "r")}


@dataclass(frozen=True)
class CusumSettings:
    """CUSUM settings of one residual channel.

    ``mu0`` and ``sigma`` (> 0) are in units of the residual; ``k`` (>= 0, drift), ``h``
    (> 0, threshold) and ``head_start`` (in ``[0, h)``) in units of ``sigma``. ``reset``:
    restart the statistic after an alarm (True) or alarm once per crossing (False).
    """

    mu0: float = 0.0
    sigma: float = 1.0
    k: float = 0.5
    h: float = 5.0
    reset: bool = True
    head_start: float = 0.0


@dataclass(frozen=True, eq=False)
class DiscreteForm:
    """The discretised controller: ``x̂[k+1] = a x̂[k] + b_u u[k] + b_y y[k]`` (``a, b_u, b_y``
    are ``Â_d, B̂u_d, B̂y_d``), outputs as in eq. (4), inputs held over ``[t_k, t_k + dt)``.
    ``dt`` in seconds; ``method`` is ``"zoh"`` or ``"rk4"`` (discretised from the continuous
    form), or :data:`DISCRETE_DESIGN` (designed in discrete time). Matrices are read-only.
    """

    a: np.ndarray
    b_u: np.ndarray
    b_y: np.ndarray
    c: np.ndarray
    d: np.ndarray
    c_r: np.ndarray
    d_ru: np.ndarray
    d_ry: np.ndarray
    dt: float
    method: str

    def matrices(self) -> dict[str, np.ndarray]:
        """The eight matrices by name."""
        return {name: getattr(self, name) for name in MATRIX_NAMES}

    @classmethod
    def _from_doc(cls, doc: Mapping[str, Any]) -> DiscreteForm:
        matrices = {name: _read_only(m) for name, m in doc["matrices"].items()}
        return cls(**matrices, dt=doc["dt"], method=doc["method"])

    def _doc(self) -> dict[str, Any]:
        return {"dt": self.dt, "method": self.method, "matrices": self.matrices()}


@dataclass(frozen=True, eq=False)
class ScheduleForm:
    """The ``schedule`` of a file: the discrete controller at each breakpoint of a measured
    parameter (``parameter``, read from the input column ``signal``, in ``unit``), every form
    at ``dt`` seconds by ``method``; :meth:`runtime` interpolates them at each sample's
    parameter (``docs/controller-format.md``)."""

    parameter: str
    signal: str
    unit: str
    breakpoints: tuple[float, ...]
    dt: float
    method: str
    discrete: tuple[DiscreteForm, ...]

    def runtime(self) -> ScheduledDiscreteController:
        """The runtime of the schedule, state zero."""
        method = None if self.method == DISCRETE_DESIGN else self.method
        controllers = [
            DiscreteController(**form.matrices(), dt=self.dt, method=method)
            for form in self.discrete
        ]
        return ScheduledDiscreteController(
            self.breakpoints,
            controllers,
            parameter=self.parameter,
            signal=self.signal,
            unit=self.unit,
        )

    @classmethod
    def _from_doc(cls, doc: Mapping[str, Any]) -> ScheduleForm:
        dt, method = doc["dt"], doc["method"]
        forms = tuple(
            DiscreteForm(**{name: _read_only(m) for name, m in f.items()}, dt=dt, method=method)
            for f in doc["discrete"]
        )
        return cls(
            parameter=doc["parameter"],
            signal=doc["signal"],
            unit=doc["unit"],
            breakpoints=tuple(float(b) for b in doc["breakpoints"]),
            dt=dt,
            method=method,
            discrete=forms,
        )

    def _doc(self) -> dict[str, Any]:
        return {
            "parameter": self.parameter,
            "signal": self.signal,
            "unit": self.unit,
            "breakpoints": [float(b) for b in self.breakpoints],
            "dt": self.dt,
            "method": self.method,
            "discrete": [form.matrices() for form in self.discrete],
        }


@dataclass(frozen=True, eq=False)
class ControllerFile:
    """A validated controller file (``schedule`` set for a scheduled controller, which then
    has no ``continuous`` or ``discrete`` form; ``version`` 2 then, else 1)."""

    continuous: ObserverController | None
    discrete: DiscreteForm | None
    signals: Signals
    cusum: tuple[CusumSettings, ...] | None
    provenance: dict[str, Any] = field(default_factory=dict)
    version: int = VERSION
    schedule: ScheduleForm | None = None

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """``(n, nu, ny, nr)``."""
        form = self.continuous if self.continuous is not None else self.discrete
        if form is None and self.schedule is not None:
            form = self.schedule.discrete[0]
        if form is None:
            raise ControllerFileError("the controller file has no form")
        return form.a.shape[0], form.c.shape[0], form.b_y.shape[1], form.c_r.shape[0]

    @classmethod
    def _from_doc(cls, doc: Mapping[str, Any]) -> ControllerFile:
        """The file of a document as ``_core.parse_controller_file`` returns it."""
        continuous = doc["continuous"]
        schedule = doc["schedule"]
        return cls(
            continuous=None if continuous is None else ObserverController(**continuous),
            discrete=None if doc["discrete"] is None else DiscreteForm._from_doc(doc["discrete"]),
            signals=Signals._from_doc(doc["signals"]),
            cusum=None if doc["cusum"] is None else tuple(CusumSettings(**c) for c in doc["cusum"]),
            provenance=doc["provenance"],
            version=doc["version"],
            schedule=None if schedule is None else ScheduleForm._from_doc(schedule),
        )

    def _doc(self) -> dict[str, Any]:
        """The document ``_core.write_controller_file`` writes."""
        return {
            "continuous": None if self.continuous is None else self.continuous.matrices(),
            "discrete": None if self.discrete is None else self.discrete._doc(),
            "schedule": None if self.schedule is None else self.schedule._doc(),
            "signals": self.signals._doc(),
            "cusum": None if self.cusum is None else [dataclasses.asdict(c) for c in self.cusum],
            "provenance": dict(self.provenance),
        }


def save_controller(
    path: str | os.PathLike[str],
    controller: Controller | ControllerFile | ScheduledDiscreteController | Any,
    *,
    discrete_dt: float | None = None,
    method: str = "zoh",
    signals: Mapping[str, Sequence[Any]] | Signals | None = None,
    cusum: Sequence[CusumSettings | Mapping[str, Any]] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``controller`` as a controller file at ``path``; returns the path.

    Parameters
    ----------
    controller
        The continuous controller of eq. (4), always written; or a sampled
        :class:`~fdcontrol.runtime.DiscreteController`, written as the discrete form only
        (its ``method``, or :data:`DISCRETE_DESIGN` when it has none: a controller designed
        in discrete time; ``discrete_dt`` and ``method`` must be left unset); or a
        :class:`ControllerFile`, written as it is (the other arguments must then be left at
        their defaults); or a scheduled controller (a
        :class:`~fdcontrol.runtime.ScheduledDiscreteController`, or anything with
        ``breakpoints``, ``controllers``, ``parameter``, ``signal`` and ``unit`` such as
        ``fdcontrol.tuning.schedule.ScheduledController``), written as a ``schedule``
        (format version 2): discrete controllers at their ``dt`` (``method`` the
        controllers' common one, else :data:`DISCRETE_DESIGN`), continuous ones each
        discretised at ``discrete_dt`` by ``method`` (the file then holds the interpolation of
        the discretised breakpoints, not the discretisation of the interpolated controller).
    discrete_dt
        Also write the discrete form at this sample time (seconds), computed by ``method``
        (``"zoh"`` or ``"rk4"``) with :func:`fdcontrol._core.discretize`, the runtime's one
        discretisation.
    signals
        ``{"y": [...], "u": [...], "r": [...]}``, each entry a name, ``(name, unit)`` or
        ``{"name": ..., "unit": ...}``; missing lists default to ``y1.., u1.., r1..``.
    cusum
        One :class:`CusumSettings` (or dict of some of its fields) per residual, or None.
    provenance
        Extra provenance; ``fdcontrol_version`` and ``created`` (UTC, ISO 8601) are added
        unless given.

    Raises
    ------
    ControllerFileError
        An argument does not make a valid file (the message names the field, as the reader
        would); nothing is written then.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> design = fdcontrol.synthesize(mass_spring())
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "controller.json"
    >>> fdcontrol.save_controller(path, design.controller, discrete_dt=1e-3) == path
    True
    >>> fdcontrol.load_controller(path).discrete.dt
    0.001
    """
    if isinstance(controller, ControllerFile):
        if (discrete_dt, method, signals, cusum, provenance) != (None, "zoh", None, None, None):
            raise ControllerFileError(
                "a ControllerFile is saved as it is: leave discrete_dt, method, signals, "
                "cusum and provenance unset"
            )
        document = controller._doc()
    elif isinstance(controller, ObserverController | DiscreteController) or _is_schedule(
        controller
    ):
        forms = (
            {"schedule": _schedule(controller, discrete_dt, method)}
            if _is_schedule(controller)
            else _forms(controller, discrete_dt, method)
        )
        ny, nu, nr = _sizes(controller)
        document = {
            **forms,
            "signals": _signals_arg(signals, ny, nu, nr),
            "cusum": None if cusum is None else [_cusum_arg(c) for c in cusum],
            "provenance": {
                "fdcontrol_version": _core.__version__,
                "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
                **(provenance or {}),
            },
        }
    else:
        raise ControllerFileError(
            "`controller` must be an ObserverController, a DiscreteController, a scheduled "
            f"controller or a ControllerFile, got {type(controller).__name__}"
        )
    # The writer validates exactly as the reader does before anything is written.
    text = _core.write_controller_file(document)
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path


def _forms(controller, discrete_dt: Any, method: Any) -> dict[str, Any]:
    """The ``continuous`` and ``discrete`` entries of the document for ``controller``."""
    if isinstance(controller, ObserverController):
        discrete = None if discrete_dt is None else _discrete(controller, discrete_dt, method)
        return {"continuous": controller.matrices(), "discrete": discrete}
    if (discrete_dt, method) != (None, "zoh"):
        raise ControllerFileError(
            "a DiscreteController is saved at its own dt and method: leave discrete_dt and "
            "method unset"
        )
    origin = controller.method if controller.method is not None else DISCRETE_DESIGN
    form = {"dt": controller.dt, "method": origin, "matrices": controller.matrices()}
    return {"continuous": None, "discrete": form}


def _is_schedule(controller: Any) -> bool:
    """Whether ``controller`` is a scheduled controller (breakpoints and controllers)."""
    return hasattr(controller, "breakpoints") and hasattr(controller, "controllers")


def _sizes(controller: Any) -> tuple[int, int, int]:
    """``(ny, nu, nr)`` of a controller or of a schedule's first controller (0s for none, the
    writer then names what is missing)."""
    if _is_schedule(controller):
        first = next(iter(controller.controllers), None)
        return (0, 0, 0) if first is None else (first.ny, first.nu, first.nr)
    return controller.ny, controller.nu, controller.nr


def _schedule(scheduled: Any, discrete_dt: Any, method: Any) -> dict[str, Any]:
    """The ``schedule`` entry of the document for a scheduled controller."""
    controllers = tuple(scheduled.controllers)
    continuous = [isinstance(k, ObserverController) for k in controllers]
    if any(continuous):
        if not all(continuous):
            raise ControllerFileError(
                "`schedule.discrete`: a schedule's controllers are all continuous or all discrete"
            )
        if discrete_dt is None:
            raise ControllerFileError(
                "`schedule.dt`: the schedule's controllers are continuous; give discrete_dt to "
                "discretise each breakpoint's controller"
            )
        forms = [_discrete(k, discrete_dt, method, where="schedule") for k in controllers]
        dt, origin = float(discrete_dt), method
    else:
        if (discrete_dt, method) != (None, "zoh"):
            raise ControllerFileError(
                "a schedule of DiscreteControllers is saved at its own dt and method: leave "
                "discrete_dt and method unset"
            )
        methods = {getattr(k, "method", None) for k in controllers}
        origin = methods.pop() if len(methods) == 1 else None
        origin = DISCRETE_DESIGN if origin is None else origin
        forms = [{"matrices": k.matrices()} for k in controllers]
        dt = controllers[0].dt if controllers else 0.0
    return {
        "parameter": str(scheduled.parameter),
        "signal": str(scheduled.signal),
        "unit": str(scheduled.unit),
        "breakpoints": np.atleast_1d(np.asarray(scheduled.breakpoints)).tolist(),
        "dt": dt,
        "method": origin,
        "discrete": [form["matrices"] for form in forms],
    }


def design_provenance(design: Any) -> dict[str, Any]:
    """Provenance of a :class:`fdcontrol.Design`: γ, γ verified, certified, plant (and, for a
    design made in discrete time, ``time_domain`` and ``dt``)."""
    out = {
        "gamma": float(design.gamma),
        "gamma_verified": float(design.gamma_verified),
        "certified": bool(design.certified),
        "plant": str(design.plant_name),
    }
    if getattr(design, "dt", None) is not None:
        out.update(time_domain="discrete", dt=float(design.dt))
    return out


def _discrete(
    controller: ObserverController, dt: Any, method: Any, where: str = "discrete"
) -> dict[str, Any]:
    """The ``discrete`` form of ``controller`` at ``dt`` seconds by ``method``.

    An error of the discretisation is reported at the file's field it concerns,
    ``{where}.dt`` or ``{where}.method`` (``where`` for anything else).
    """
    b = np.hstack([controller.b_u, controller.b_y])
    try:
        ad, bd = _core.discretize(controller.a, b, dt, method)
    except (FdcontrolError, TypeError) as exc:
        message = str(exc)
        field = next(
            (name for name in ("dt", "method") if message.startswith(f"`{name}`")),
            "dt" if isinstance(exc, TypeError) else None,
        )
        path = where if field is None else f"{where}.{field}"
        raise ControllerFileError(f"`{path}`: {message}") from exc
    nu = controller.nu
    matrices = {**controller.matrices(), "a": ad, "b_u": bd[:, :nu], "b_y": bd[:, nu:]}
    return {"dt": float(dt), "method": method, "matrices": matrices}


def _signals_arg(
    signals: Mapping[str, Sequence[Any]] | Signals | None, ny: int, nu: int, nr: int
) -> Any:
    """The ``signals`` of the document: the lists given (names, ``(name, unit)`` pairs,
    dicts or :class:`Signal`), the missing ones ``y1.., u1.., r1..``; other keys are left for
    the writer to reject."""
    default = Signals.default(ny, nu, nr)
    if signals is None:
        return default._doc()
    if isinstance(signals, Signals):
        return signals._doc()
    if not isinstance(signals, Mapping):
        return signals
    return {**default._doc(), **{key: _signal_list(items) for key, items in signals.items()}}


def _signal_list(items: Any) -> Any:
    if isinstance(items, str | bytes) or not isinstance(items, Sequence):
        return items
    return [_signal(item) for item in items]


def _signal(item: Any) -> Any:
    """One signal as ``{"name", "unit"}`` from a name, a pair, a dict or a :class:`Signal`."""
    if isinstance(item, Signal):
        return dataclasses.asdict(item)
    if isinstance(item, str):
        return {"name": item, "unit": ""}
    if isinstance(item, Mapping):
        return {"name": str(item.get("name", "")), "unit": str(item.get("unit", ""))}
    if isinstance(item, Sequence) and len(item) == 2:
        return {"name": str(item[0]), "unit": str(item[1])}
    return item


def _cusum_arg(item: Any) -> Any:
    """One CUSUM entry: a :class:`CusumSettings`, or a dict of some of its fields (the others
    at their defaults); anything else is left for the writer to reject."""
    if isinstance(item, CusumSettings):
        return dataclasses.asdict(item)
    if isinstance(item, Mapping):
        return {**dataclasses.asdict(CusumSettings()), **item}
    return item


def load_controller(path: str | os.PathLike[str]) -> ControllerFile:
    """Read and validate the controller file at ``path``.

    Raises
    ------
    ControllerFileError
        The file is larger than ``_core.MAX_CONTROLLER_FILE_BYTES``, not UTF-8 (the message
        gives the byte offset), not JSON, not a controller file, of another version, or
        invalid; the message names the file and the JSON path (and line and column while
        reading the text), in the words of ``fdcontrol-replay``.
    OSError
        The file cannot be read.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "k.json"
    >>> _ = fdcontrol.synthesize(mass_spring()).save(path)
    >>> loaded = fdcontrol.load_controller(path)
    >>> [s.name for s in loaded.signals.r]
    ['r_f_position']
    """
    with Path(path).open("rb") as f:
        # As fdcontrol-replay reads it: at most one byte over the budget, judged in Rust.
        data = f.read(_core.MAX_CONTROLLER_FILE_BYTES + 1)
    return ControllerFile._from_doc(_core.parse_controller_file(data, str(path)))


def parse_controller(text: str, *, source: str = "<text>") -> ControllerFile:
    """Validate the controller file ``text`` (see :func:`load_controller`); errors start with
    ``"{source}: "``."""
    return ControllerFile._from_doc(_core.parse_controller_file(text, source))
