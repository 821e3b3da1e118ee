"""The controller file (JSON, format version 1, ``docs/controller-format.md``).

It carries one observer-controller of eq. (4) to a runtime (the Rust core,
``fdcontrol-replay``): the continuous matrices and, optionally, a discretised form with its
sample time; the names and units of ``y``, ``u`` and ``r``; CUSUM settings per residual; and
provenance. Floats are written with ``repr`` (shortest round trip), so Python → file → Rust →
file → Python is bit-exact.

:func:`save_controller` writes a file, :func:`load_controller` reads and validates one into a
:class:`ControllerFile`; every problem raises :class:`~fdcontrol.errors.ControllerFileError`
naming the JSON path of the offending value.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol._core import __version__
from fdcontrol.errors import ControllerFileError, FdcontrolError
from fdcontrol.model.sampled import discrete_controller
from fdcontrol.runtime.observer import ObserverController

#: Value of the top-level ``format`` key.
FORMAT = "fdcontrol-controller"
#: The format version written; the only one read.
VERSION = 1
#: The discretisation methods of the ``discrete`` form.
METHODS = ("zoh", "rk4")

_MATRICES = ("a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry")
_TOP_KEYS = {"format", "version", "continuous", "discrete", "signals", "cusum", "provenance"}
_CUSUM_KEYS = ("mu0", "sigma", "k", "h", "reset", "head_start")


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
    ``dt`` in seconds; ``method`` is ``"zoh"`` or ``"rk4"``. Matrices are read-only arrays.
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
        return {name: getattr(self, name) for name in _MATRICES}


@dataclass(frozen=True, eq=False)
class ControllerFile:
    """A validated controller file."""

    continuous: ObserverController | None
    discrete: DiscreteForm | None
    signals: Signals
    cusum: tuple[CusumSettings, ...] | None
    provenance: dict[str, Any] = field(default_factory=dict)
    version: int = VERSION

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """``(n, nu, ny, nr)``."""
        form = self.continuous if self.continuous is not None else self.discrete
        if form is None:
            raise ControllerFileError("the controller file has no form")
        return form.a.shape[0], form.c.shape[0], form.b_y.shape[1], form.c_r.shape[0]


def rk4_matrices(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of ``x' = a x + b w`` (``w`` held) as ``x+ = Ad x + Bd w``.

    ``P = I + hA/2 + (hA)^2/6 + (hA)^3/24``, ``Ad = I + hA P``, ``Bd = h P b`` with ``h = dt``
    seconds, evaluated as in the Rust core (Horner form).
    """
    n = a.shape[0]
    eye = np.eye(n)
    ha = a * dt
    p = eye + ha @ (eye + ha @ (eye + ha / 4.0) / 3.0) / 2.0
    return eye + ha @ p, (p @ b) * dt


def _signals_arg(
    signals: Mapping[str, Sequence[Any]] | Signals | None, dims: tuple[int, int, int, int]
) -> Signals:
    _, nu, ny, nr = dims
    default = Signals.default(ny, nu, nr)
    if signals is None:
        return default
    if isinstance(signals, Signals):
        return signals
    unknown = set(signals) - {"y", "u", "r"}
    if unknown:
        raise ControllerFileError(f"`signals` has unknown keys {sorted(unknown)}")
    out = {}
    for key in ("y", "u", "r"):
        if key not in signals:
            out[key] = getattr(default, key)
            continue
        items = []
        for i, item in enumerate(signals[key]):
            if isinstance(item, Signal):
                items.append(item)
            elif isinstance(item, str):
                items.append(Signal(item))
            elif isinstance(item, Mapping):
                items.append(Signal(str(item.get("name", "")), str(item.get("unit", ""))))
            elif isinstance(item, Sequence) and len(item) == 2:
                items.append(Signal(str(item[0]), str(item[1])))
            else:
                raise ControllerFileError(
                    f"`signals.{key}[{i}]` must be a name, (name, unit) or "
                    f"{{'name': ..., 'unit': ...}}; got {item!r}"
                )
        out[key] = tuple(items)
    return Signals(**out)


def _cusum_arg(cusum: Sequence[Any] | None) -> tuple[CusumSettings, ...] | None:
    if cusum is None:
        return None
    out = []
    for i, item in enumerate(cusum):
        if isinstance(item, CusumSettings):
            out.append(item)
        elif isinstance(item, Mapping):
            unknown = set(item) - set(_CUSUM_KEYS)
            if unknown:
                raise ControllerFileError(f"`cusum[{i}]` has unknown keys {sorted(unknown)}")
            out.append(CusumSettings(**item))
        else:
            raise ControllerFileError(f"`cusum[{i}]` must be a CusumSettings or a dict")
    return tuple(out)


def save_controller(
    path: str | os.PathLike[str],
    controller: ObserverController | ControllerFile,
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
        The continuous controller of eq. (4), always written; or a :class:`ControllerFile`,
        written as it is (the other arguments must then be left at their defaults).
    discrete_dt
        Also write the discrete form at this sample time (seconds), computed by ``method``:
        ``"zoh"`` with :func:`fdcontrol.model.sampled.discrete_controller` (the runtime's
        convention), ``"rk4"`` with :func:`rk4_matrices`.
    signals
        ``{"y": [...], "u": [...], "r": [...]}``, each entry a name, ``(name, unit)`` or
        ``{"name": ..., "unit": ...}``; missing lists default to ``y1.., u1.., r1..``.
    cusum
        One :class:`CusumSettings` (or dict of its fields) per residual, or None.
    provenance
        Extra provenance; ``fdcontrol_version`` and ``created`` (UTC, ISO 8601) are added
        unless given.

    Raises
    ------
    ControllerFileError
        An argument does not make a valid file (the message names the field).
    """
    if isinstance(controller, ControllerFile):
        if (discrete_dt, method, signals, cusum, provenance) != (None, "zoh", None, None, None):
            raise ControllerFileError(
                "a ControllerFile is saved as it is: leave discrete_dt, method, signals, "
                "cusum and provenance unset"
            )
        document = _document(controller)
    else:
        if not isinstance(controller, ObserverController):
            raise ControllerFileError(
                f"`controller` must be an ObserverController, got {type(controller).__name__}"
            )
        discrete = None
        if discrete_dt is not None:
            discrete = _discretise(controller, discrete_dt, method)
        prov = {
            "fdcontrol_version": __version__,
            "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
        prov.update(provenance or {})
        dims = (controller.n, controller.nu, controller.ny, controller.nr)
        document = _document(
            ControllerFile(
                continuous=controller,
                discrete=discrete,
                signals=_signals_arg(signals, dims),
                cusum=_cusum_arg(cusum),
                provenance=dict(prov),
            )
        )
    # Validate exactly as a reader would before anything is written.
    _validate(document)
    text = _dumps(document) + "\n"
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path


def design_provenance(design: Any) -> dict[str, Any]:
    """Provenance of a :class:`fdcontrol.Design`: γ, γ verified, certified, plant."""
    return {
        "gamma": float(design.gamma),
        "gamma_verified": float(design.gamma_verified),
        "certified": bool(design.certified),
        "plant": str(design.plant_name),
    }


def _discretise(controller: ObserverController, dt: float, method: str) -> DiscreteForm:
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ControllerFileError(f"`discrete.dt` = {dt!r} is invalid: need a finite dt > 0")
    if method == "zoh":
        try:
            ad, bud, byd = discrete_controller(controller, float(dt))
        except FdcontrolError as exc:
            raise ControllerFileError(f"`discrete`: {exc}") from exc
    elif method == "rk4":
        ad, bd = rk4_matrices(controller.a, np.hstack([controller.b_u, controller.b_y]), dt)
        bud, byd = bd[:, : controller.nu], bd[:, controller.nu :]
    else:
        raise ControllerFileError(f"`discrete.method` = {method!r}, expected one of {METHODS}")
    matrices = {**controller.matrices(), "a": ad, "b_u": bud, "b_y": byd}
    return _discrete_form(matrices, float(dt), method)


def _discrete_form(matrices: Mapping[str, Any], dt: float, method: str) -> DiscreteForm:
    try:
        checked = ObserverController(**matrices)
    except FdcontrolError as exc:
        raise ControllerFileError(f"`discrete`: {exc}") from exc
    return DiscreteForm(**checked.matrices(), dt=dt, method=method)


def _matrix_json(m: np.ndarray) -> dict[str, Any]:
    return {"shape": [int(m.shape[0]), int(m.shape[1])], "data": m.ravel(order="C").tolist()}


def _document(f: ControllerFile) -> dict[str, Any]:
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION}
    if f.continuous is not None:
        doc["continuous"] = {k: _matrix_json(v) for k, v in f.continuous.matrices().items()}
    if f.discrete is not None:
        doc["discrete"] = {
            "dt": float(f.discrete.dt),
            "method": f.discrete.method,
            **{k: _matrix_json(v) for k, v in f.discrete.matrices().items()},
        }
    doc["signals"] = {
        key: [{"name": s.name, "unit": s.unit} for s in getattr(f.signals, key)]
        for key in ("y", "u", "r")
    }
    doc["cusum"] = (
        None
        if f.cusum is None
        else [
            {
                "mu0": float(c.mu0),
                "sigma": float(c.sigma),
                "k": float(c.k),
                "h": float(c.h),
                "reset": bool(c.reset),
                "head_start": float(c.head_start),
            }
            for c in f.cusum
        ]
    )
    if f.provenance:
        doc["provenance"] = dict(f.provenance)
    return doc


def _dumps(value: Any, indent: str = "") -> str:
    """JSON with two-space indentation and every list of scalars on one line."""
    inner = indent + "  "
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        items = [inner + _dumps(v, inner) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + indent + "]"
    try:
        return json.dumps(value, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError) as exc:
        raise ControllerFileError(f"cannot write {value!r} as JSON: {exc}") from exc


def load_controller(path: str | os.PathLike[str]) -> ControllerFile:
    """Read and validate the controller file at ``path``.

    Raises
    ------
    ControllerFileError
        The file is not JSON, not a controller file, of another version, or invalid; the
        message names the JSON path (and line/column for syntax errors).
    OSError
        The file cannot be read.
    """
    text = Path(path).read_text(encoding="utf-8")
    return parse_controller(text, source=str(path))


def parse_controller(text: str, *, source: str = "<text>") -> ControllerFile:
    """Validate the controller file ``text`` (see :func:`load_controller`)."""
    try:
        document = json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ControllerFileError(
            f"{source}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from exc
    except ControllerFileError as exc:
        raise ControllerFileError(f"{source}: {exc}") from exc
    try:
        return _validate(document)
    except ControllerFileError as exc:
        raise ControllerFileError(f"{source}: {exc}") from exc


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ControllerFileError(f"duplicate key `{key}`")
        out[key] = value
    return out


def _no_constant(name: str) -> float:
    raise ControllerFileError(f"{name} is not valid JSON (matrix entries must be finite)")


def _object(path: str, value: Any, keys: Sequence[str], optional: Sequence[str] = ()) -> dict:
    if not isinstance(value, dict):
        raise ControllerFileError(f"`{path}` must be an object, got {type(value).__name__}")
    allowed = set(keys) | set(optional)
    unknown = [k for k in value if k not in allowed]
    if unknown:
        raise ControllerFileError(f"`{path}` has unknown key `{unknown[0]}`")
    missing = [k for k in keys if k not in value]
    if missing:
        raise ControllerFileError(f"`{path}` is missing the key `{missing[0]}`")
    return value


def _number(path: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ControllerFileError(f"`{path}` must be a number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise ControllerFileError(f"`{path}` = {value!r} is not finite")
    return result


def _string(path: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ControllerFileError(f"`{path}` must be a string, got {value!r}")
    return value


def _matrix(path: str, value: Any) -> np.ndarray:
    m = _object(path, value, ("shape", "data"))
    shape = m["shape"]
    if not (
        isinstance(shape, list)
        and len(shape) == 2
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in shape)
    ):
        raise ControllerFileError(f"`{path}.shape` must be [rows, cols], got {shape!r}")
    data = m["data"]
    if not isinstance(data, list):
        raise ControllerFileError(f"`{path}.data` must be a list of numbers")
    rows, cols = shape
    if len(data) != rows * cols:
        raise ControllerFileError(
            f"`{path}.data` has {len(data)} entries, expected rows x cols = "
            f"{rows} x {cols} = {rows * cols} from `shape`"
        )
    values = [_number(f"{path}.data[{i}]", v) for i, v in enumerate(data)]
    return np.array(values, dtype=np.float64).reshape(rows, cols)


def _matrices(path: str, value: dict) -> dict[str, np.ndarray]:
    return {name: _matrix(f"{path}.{name}", value[name]) for name in _MATRICES}


def _checked_controller(path: str, matrices: dict[str, np.ndarray]) -> ObserverController:
    try:
        return ObserverController(**matrices)
    except FdcontrolError as exc:
        raise ControllerFileError(f"`{path}`: {exc}") from exc


def _has_control(text: str) -> bool:
    """Whether ``text`` has a C0 or C1 control character (Unicode category Cc)."""
    return any(ord(ch) < 32 or 127 <= ord(ch) < 160 for ch in text)


def _signal_name_problem(name: str) -> str | None:
    if not name:
        return "is empty"
    if name.strip() != name:
        return "has leading or trailing whitespace"
    if _has_control(name):
        return "contains a control character"
    if "," in name or '"' in name:
        return "contains a comma or a double quote"
    return None


def _validate(document: Any) -> ControllerFile:
    if not isinstance(document, dict):
        raise ControllerFileError("the file must be a JSON object")
    if document.get("format") != FORMAT:
        raise ControllerFileError(
            f"`format` is {json.dumps(document.get('format'))}, expected {json.dumps(FORMAT)} "
            "(not an fdcontrol controller file)"
        )
    version = document.get("version")
    if type(version) is not int or version != VERSION:
        raise ControllerFileError(
            f"unsupported format version {json.dumps(version)}; this reader supports "
            f"version {VERSION}"
        )
    doc = _object(".", document, ("format", "version", "signals"), sorted(_TOP_KEYS))
    continuous = None
    if "continuous" in doc:
        raw = _object("continuous", doc["continuous"], _MATRICES)
        continuous = _checked_controller("continuous", _matrices("continuous", raw))
    discrete = None
    if "discrete" in doc:
        raw = _object("discrete", doc["discrete"], ("dt", "method", *_MATRICES))
        dt = _number("discrete.dt", raw["dt"])
        if dt <= 0:
            raise ControllerFileError(f"`discrete.dt` = {dt!r} is invalid: need dt > 0")
        method = raw["method"]
        if method not in METHODS:
            raise ControllerFileError(
                f"`discrete.method` = {method!r}, expected one of {list(METHODS)}"
            )
        checked = _checked_controller("discrete", _matrices("discrete", raw))
        discrete = DiscreteForm(**checked.matrices(), dt=dt, method=method)
    if continuous is None and discrete is None:
        raise ControllerFileError("the file has neither a `continuous` nor a `discrete` form")
    n, nu, ny, nr = _dims(continuous if continuous is not None else discrete)
    if continuous is not None and discrete is not None and _dims(discrete) != (n, nu, ny, nr):
        raise ControllerFileError(
            f"`discrete`: dimensions (n, nu, ny, nr) = {_dims(discrete)} differ from those "
            f"of `continuous`, {(n, nu, ny, nr)}"
        )
    signals = _validate_signals(doc["signals"], {"y": ny, "u": nu, "r": nr})
    cusum = _validate_cusum(doc.get("cusum"), nr)
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise ControllerFileError("`provenance` must be an object")
    return ControllerFile(
        continuous=continuous,
        discrete=discrete,
        signals=signals,
        cusum=cusum,
        provenance=provenance,
    )


def _dims(form: Any) -> tuple[int, int, int, int]:
    return form.a.shape[0], form.c.shape[0], form.b_y.shape[1], form.c_r.shape[0]


def _validate_signals(value: Any, sizes: dict[str, int]) -> Signals:
    raw = _object("signals", value, ("y", "u", "r"))
    seen: set[str] = set()
    out = {}
    for key in ("y", "u", "r"):
        items = raw[key]
        dim = {"y": "ny", "u": "nu", "r": "nr"}[key]
        if not isinstance(items, list) or len(items) != sizes[key]:
            count = len(items) if isinstance(items, list) else "no"
            raise ControllerFileError(
                f"`signals.{key}` has {count} entries, expected {dim} = {sizes[key]} "
                "(from the matrices)"
            )
        signals = []
        for i, item in enumerate(items):
            path = f"signals.{key}[{i}]"
            s = _object(path, item, ("name", "unit"))
            name = _string(f"{path}.name", s["name"])
            unit = _string(f"{path}.unit", s["unit"])
            problem = _signal_name_problem(name)
            if problem:
                raise ControllerFileError(f"`{path}.name`: {name!r} {problem}")
            if name in seen:
                raise ControllerFileError(
                    f"`{path}.name`: {name!r} is used twice (names are unique across y, u and r)"
                )
            if _has_control(unit):
                raise ControllerFileError(f"`{path}.unit`: {unit!r} contains a control character")
            seen.add(name)
            signals.append(Signal(name, unit))
        out[key] = tuple(signals)
    return Signals(**out)


def _validate_cusum(value: Any, nr: int) -> tuple[CusumSettings, ...] | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != nr:
        count = len(value) if isinstance(value, list) else "no"
        raise ControllerFileError(
            f"`cusum` has {count} entries, expected one per residual (nr = {nr}), or null"
        )
    out = []
    for i, item in enumerate(value):
        path = f"cusum[{i}]"
        raw = _object(path, item, _CUSUM_KEYS)
        numbers = {k: _number(f"{path}.{k}", raw[k]) for k in _CUSUM_KEYS if k != "reset"}
        if not isinstance(raw["reset"], bool):
            raise ControllerFileError(f"`{path}.reset` must be true or false")
        c = CusumSettings(**numbers, reset=raw["reset"])
        if c.k < 0:
            raise ControllerFileError(f"`{path}.k` = {c.k!r}: the drift must be >= 0")
        if c.h <= 0:
            raise ControllerFileError(f"`{path}.h` = {c.h!r}: the threshold must be > 0")
        if c.sigma <= 0:
            raise ControllerFileError(f"`{path}.sigma` = {c.sigma!r}: must be > 0")
        if not 0 <= c.head_start < c.h:
            raise ControllerFileError(
                f"`{path}.head_start` = {c.head_start!r}: must satisfy 0 <= head_start < h"
            )
        out.append(c)
    return tuple(out)
