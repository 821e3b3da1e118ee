"""Type stubs of the Rust extension ``fdcontrol._core``.

Array arguments must be numpy float64 arrays (any memory order); anything else raises
``fdcontrol.errors.InputError`` (wrong type or dtype) or ``ShapeError`` (wrong shape), naming
the argument and the expected shape. Non-finite entries raise ``NonFiniteError``, bad scalar
parameters ``ParameterError``; all are ``ValueError`` subclasses. Arguments typed as one of the
classes below raise ``TypeError`` when given anything else. Time is in seconds; series are
``(N, width)`` with one sample per row. Batch calls release the GIL; a failed call leaves the
object's state unchanged.
"""

from collections.abc import Callable, Iterator
from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

__version__: str

#: The sample-time rule: ``dt`` is fast enough for a mode of ``w`` rad/s when ``w * dt <= 0.05``.
SAMPLES_RULE: float
#: Value of the controller file's top-level ``format`` key, ``"fdcontrol-controller"``.
FILE_FORMAT: str
#: The controller-file format version of a file without a schedule, ``1``.
FILE_VERSION: int
#: The controller-file format version of a file with a ``schedule``, ``2``.
FILE_SCHEDULE_VERSION: int
#: The controller-file format versions read, ``(1, 2)``.
FILE_VERSIONS: tuple[int, ...]
#: Relative tolerance within which a sample time matches a file's discrete ``dt`` (1e-9).
DT_MATCH_RTOL: float
#: Smallest accepted reciprocal condition number of the algebraic-loop matrix ``I - D d``
#: (1e-12); below it the loop is singular.
ALGEBRAIC_LOOP_RCOND: float
#: The eight matrix names of eq. (4), in order: ``("a", "b_u", "b_y", "c", "d", "c_r", "d_ru",
#: "d_ry")``.
CONTROLLER_MATRIX_NAMES: tuple[str, str, str, str, str, str, str, str]
#: The discretisation methods, ``("zoh", "rk4")``.
METHODS: tuple[str, str]
#: Largest controller file read, bytes (64 MiB).
MAX_CONTROLLER_FILE_BYTES: int
#: Deepest nesting of the controller file's provenance (itself level 1), 126.
MAX_PROVENANCE_DEPTH: int
#: Largest number of entries of any matrix taken from Python or allocated by the runtime
#: (2**28); a larger shape is refused before anything is copied.
MAX_WORK_ENTRIES: int
#: Largest order of a matrix exponential (1024): the ZOH of n states and m inputs needs
#: order n + m when m <= n, else 2n.
MAX_EXPM_ORDER: int
#: ``discrete.method`` of a controller designed in discrete time (``"discrete-design"``).
DISCRETE_DESIGN: str

_Array = npt.NDArray[np.float64]
#: ``(sample, channel, direction, onset, statistic)``, direction "up" or "down".
_AlarmTuple = tuple[int, int, str, int | None, float]

def discretize(
    a: _Array, b: _Array, dt: float, method: Literal["zoh", "rk4"]
) -> tuple[_Array, _Array]:
    """``(Ad, Bd)`` of ``x' = A x + B w`` with ``w`` held over a sample of ``dt`` seconds.

    ``"zoh"``: ``Ad = e^(A dt)``, ``Bd = ∫_0^dt e^(A s) ds B``; ``"rk4"``: one classical RK4 step,
    ``P = I + hA/2 + (hA)^2/6 + (hA)^3/24``, ``Ad = I + hA P``, ``Bd = h P B``. The one
    discretisation of the project. Raises ``ShapeError``, ``NonFiniteError``, ``ParameterError``
    (``dt <= 0``, an unknown ``method``, or an RK4 step that overflows).
    """

def c2d_zoh(a: _Array, b: _Array, dt: float) -> tuple[_Array, _Array]:
    """Zero-order-hold discretisation of ``x' = A x + B u`` at sample time ``dt`` seconds.

    ``discretize(a, b, dt, "zoh")``. Returns ``(Ad, Bd)``. Raises
    ``fdcontrol.errors.ShapeError`` for mismatched shapes, ``NonFiniteError`` for NaN/inf
    entries and ``ParameterError`` for ``dt <= 0``.
    """

class _SignalDict(TypedDict):
    """One signal of a controller file: name and SI unit (``""``: unspecified)."""

    name: str
    unit: str

class _SignalsDict(TypedDict):
    """Names and units of the measurements ``y``, controls ``u`` and residuals ``r``."""

    y: list[_SignalDict]
    u: list[_SignalDict]
    r: list[_SignalDict]

class _CusumDict(TypedDict):
    """CUSUM settings of one residual channel."""

    mu0: float
    sigma: float
    k: float
    h: float
    reset: bool
    head_start: float

class _DiscreteDict(TypedDict):
    """The discrete form: sample time (seconds), method and the eight discrete matrices."""

    dt: float
    method: Literal["zoh", "rk4", "discrete-design"]
    matrices: dict[str, _Array]

class _ScheduleDict(TypedDict):
    """The schedule of a file (version 2): the parameter, its input column and unit, the
    breakpoints, the sample time and method of every form, one dict of the eight discrete
    matrices per breakpoint."""

    parameter: str
    signal: str
    unit: str
    breakpoints: list[float]
    dt: float
    method: Literal["zoh", "rk4", "discrete-design"]
    discrete: list[dict[str, _Array]]

class _ControllerFileDict(TypedDict):
    """A controller file as plain data (``parse_controller_file``, ``write_controller_file``).

    ``continuous`` and ``discrete["matrices"]`` map the names of ``CONTROLLER_MATRIX_NAMES`` to
    2-D float64 arrays; ``provenance`` holds JSON-able values (dicts keep their key order).
    """

    format: str
    version: int
    continuous: dict[str, _Array] | None
    discrete: _DiscreteDict | None
    schedule: _ScheduleDict | None
    signals: _SignalsDict
    cusum: list[_CusumDict] | None
    provenance: dict[str, Any]

def parse_controller_file(text: str | bytes, source: str = "<text>") -> _ControllerFileDict:
    """Read and validate the controller file ``text`` with the strict Rust reader.

    Given ``bytes`` (the file's content), they are judged as ``fdcontrol-replay`` judges a
    file: at most ``MAX_CONTROLLER_FILE_BYTES``, UTF-8 (else the offset of the first bad
    byte), then the text.

    Raises ``fdcontrol.errors.ControllerFileError`` with the message ``fdcontrol-replay``
    prints: ``"{source}: ..."`` naming the JSON path (and line and column while reading the
    text): bad JSON, another ``format`` or ``version``, unknown, missing, repeated (also inside
    ``provenance``) or mistyped keys, inconsistent shapes, non-finite numbers, bad signals or
    CUSUM settings.
    """

def write_controller_file(doc: _ControllerFileDict | dict[str, Any]) -> str:
    """The text of the controller file ``doc``, as the Rust writer writes it (with a final newline).

    ``doc`` as returned by ``parse_controller_file``; ``format`` and ``version`` may be left
    out, ``continuous``, ``discrete``, ``schedule``, ``cusum`` and ``provenance`` left out or
    None (the version written is the lowest that holds the file: 2 with a schedule, else 1).
    Matrices must be 2-D float64 numpy arrays. Validated as the reader validates a file; raises
    ``fdcontrol.errors.ControllerFileError`` naming the field. The text is byte for byte what
    ``fdcontrol.controller_file.save_controller`` writes today (two-space indentation, arrays
    of scalars on one line, floats as ``repr``), so ``parse_controller_file`` of it round-trips.
    """

@final
class ObserverController:
    """Continuous-time observer-controller of eq. (4)."""

    def __new__(
        cls,
        *,
        a: _Array,
        b_u: _Array,
        b_y: _Array,
        c: _Array,
        d: _Array,
        c_r: _Array,
        d_ru: _Array,
        d_ry: _Array,
    ) -> ObserverController: ...
    def discretize(self, dt: float, method: str) -> DiscreteController:
        """The sampled runtime at ``dt`` seconds; ``method`` "zoh" or "rk4"."""
    @property
    def a(self) -> _Array: ...
    @property
    def b_u(self) -> _Array: ...
    @property
    def b_y(self) -> _Array: ...
    @property
    def c(self) -> _Array: ...
    @property
    def d(self) -> _Array: ...
    @property
    def c_r(self) -> _Array: ...
    @property
    def d_ru(self) -> _Array: ...
    @property
    def d_ry(self) -> _Array: ...
    @property
    def n(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def ny(self) -> int: ...
    @property
    def nr(self) -> int: ...

@final
class DiscreteController:
    """The sampled observer-controller of eq. (4); the state starts at zero."""

    def __new__(
        cls,
        *,
        a: _Array,
        b_u: _Array,
        b_y: _Array,
        c: _Array,
        d: _Array,
        c_r: _Array,
        d_ru: _Array,
        d_ry: _Array,
        dt: float,
    ) -> DiscreteController: ...
    def step(self, y: _Array) -> tuple[_Array, _Array]:
        """``y`` ``(ny,)`` in, ``(u, r)`` of shapes ``(nu,)``, ``(nr,)`` out."""
    def run(self, y: _Array) -> tuple[_Array, _Array]:
        """``y`` ``(N, ny)`` in, ``(u, r)`` of shapes ``(N, nu)``, ``(N, nr)`` out."""
    def run_open_loop(self, y: _Array, u_in: _Array) -> tuple[_Array, _Array]:
        """``y`` ``(N, ny)`` and the applied controls ``u_in`` ``(N, nu)`` drive the observer;
        the controller's own ``u`` ``(N, nu)`` and ``r`` ``(N, nr)`` out; the state carries
        over."""
    @property
    def state(self) -> _Array: ...
    def set_state(self, x0: _Array) -> None: ...
    def reset(self) -> None: ...
    @property
    def dt(self) -> float: ...
    @property
    def a(self) -> _Array: ...
    @property
    def b_u(self) -> _Array: ...
    @property
    def b_y(self) -> _Array: ...
    @property
    def c(self) -> _Array: ...
    @property
    def d(self) -> _Array: ...
    @property
    def c_r(self) -> _Array: ...
    @property
    def d_ru(self) -> _Array: ...
    @property
    def d_ry(self) -> _Array: ...
    @property
    def n(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def ny(self) -> int: ...
    @property
    def nr(self) -> int: ...

@final
class ScheduledController:
    """A discrete controller scheduled on a measured parameter: at each sample's ``theta``
    every matrix is interpolated between the two breakpoints around it (clamped to the
    breakpoints); the state starts at zero."""

    def __new__(
        cls, breakpoints: _Array, controllers: list[DiscreteController]
    ) -> ScheduledController: ...
    def step(self, theta: float, y: _Array) -> tuple[_Array, _Array, int]:
        """``theta`` and ``y`` ``(ny,)`` in, ``(u, r, clamp)`` out, ``clamp`` -1, 0 or 1."""
    def run(self, y: _Array, theta: _Array) -> tuple[_Array, _Array, int, int]:
        """``y`` ``(N, ny)`` and ``theta`` ``(N,)`` in; ``(u, r, below, above)`` out."""
    def run_open_loop(
        self, y: _Array, u_in: _Array, theta: _Array
    ) -> tuple[_Array, _Array, int, int]:
        """``y`` ``(N, ny)``, the applied ``u_in`` ``(N, nu)`` and ``theta`` ``(N,)`` in;
        ``(u_own, r, below, above)`` out."""
    @property
    def state(self) -> _Array: ...
    def set_state(self, x0: _Array) -> None: ...
    def reset(self) -> None: ...
    @property
    def breakpoints(self) -> _Array: ...
    @property
    def dt(self) -> float: ...
    @property
    def n(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def ny(self) -> int: ...
    @property
    def nr(self) -> int: ...

@final
class Plant:
    """The continuous LTI plant of eqs. (1)-(3)."""

    def __new__(
        cls,
        *,
        a: _Array,
        b: _Array,
        bd: _Array,
        bf: _Array,
        c: _Array,
        d: _Array,
        dd: _Array,
        df: _Array,
        cz: _Array,
        dz: _Array,
        dzd: _Array,
    ) -> Plant: ...
    @property
    def n(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def nd(self) -> int: ...
    @property
    def nf(self) -> int: ...
    @property
    def ny(self) -> int: ...
    @property
    def nz(self) -> int: ...

@final
class PlantSimulator:
    """Open-loop plant simulation, ``method`` "zoh" or "rk4"; the state starts at zero.
    Calls from several threads run one after another, each whole (a lock per object)."""

    def __new__(cls, plant: Plant, dt: float, method: str) -> PlantSimulator: ...
    def run(self, d: _Array, u: _Array, f: _Array) -> tuple[_Array, _Array, _Array]:
        """``d, u, f`` ``(N, nd)``, ``(N, nu)``, ``(N, nf)`` in; ``(x, z, y)`` out."""
    @property
    def state(self) -> _Array: ...
    def set_state(self, x0: _Array) -> None: ...
    def reset(self) -> None: ...
    @property
    def dt(self) -> float: ...

@final
class ClosedLoop:
    """Plant and controller in closed loop, sampled every ``dt`` seconds. Calls from several
    threads (``run_with_sensor_faults`` too) run one after another, each whole."""

    @staticmethod
    def continuous(plant: Plant, controller: ObserverController, dt: float) -> ClosedLoop:
        """Plant and continuous controller integrated together by RK4 with step ``dt``."""
    @staticmethod
    def sampled(plant: Plant, controller: DiscreteController) -> ClosedLoop:
        """Plant ZOH at the controller's ``dt`` with a copy of the discrete controller."""
    def run(self, d: _Array, f: _Array) -> tuple[_Array, _Array, _Array, _Array, _Array, _Array]:
        """``d, f`` ``(N, nd)``, ``(N, nf)`` in; ``(x, xhat, z, y, u, r)`` out."""
    @property
    def plant_state(self) -> _Array: ...
    @property
    def controller_state(self) -> _Array: ...
    def set_plant_state(self, x0: _Array) -> None: ...
    def set_controller_state(self, xhat0: _Array) -> None: ...
    def reset(self) -> None: ...
    @property
    def dt(self) -> float: ...
    @property
    def nc(self) -> int: ...

def run_with_sensor_faults(
    lp: ClosedLoop,
    d: _Array,
    f: _Array,
    faults: list[tuple[str, int, int, int | None, float, int, int, int]],
) -> tuple[_Array, _Array, _Array, _Array, _Array, _Array, _Array]:
    """``lp`` run with sensor faults ``(kind, sensor, onset, end, value, period, width,
    seed)`` (samples); ``(x, xhat, z, y, u, r, reading)`` out, ``y`` as reported."""

@final
class Cusum:
    """Two-sided Page CUSUM; settings are ``(nr,)`` arrays, ``nr`` fixed by ``k``."""

    def __new__(
        cls,
        k: _Array,
        h: _Array,
        mu0: _Array,
        sigma: _Array,
        head_start: _Array,
        reset: bool,
    ) -> Cusum: ...
    def update(self, r: _Array) -> list[_AlarmTuple]:
        """One sample ``r`` ``(nr,)``; returns its alarms."""
    def run(self, r: _Array) -> tuple[_Array, _Array, list[_AlarmTuple], int]:
        """``r`` ``(N, nr)`` in; ``(g_pos, g_neg, alarms, first)`` out, ``g_*`` of shape
        ``(N, nr)``, ``first`` the number of the first sample."""
    def reset(self) -> None: ...
    @property
    def g_pos(self) -> _Array: ...
    @property
    def g_neg(self) -> _Array: ...
    @property
    def samples(self) -> int: ...
    @property
    def nr(self) -> int: ...
    @property
    def k(self) -> _Array: ...
    @property
    def h(self) -> _Array: ...
    @property
    def mu0(self) -> _Array: ...
    @property
    def sigma(self) -> _Array: ...
    @property
    def head_start(self) -> _Array: ...
    @property
    def reset_after_alarm(self) -> bool: ...

def calibrate(r: _Array) -> tuple[_Array, _Array]:
    """``(mu0, sigma)`` per channel of the fault-free residuals ``r`` ``(N, nr)``, ``N >= 2``."""

def replay_main(argv: list[str], closed: tuple[bool, bool, bool] = ...) -> int:
    """Run ``fdcontrol-replay`` with the command line ``argv`` (program name first) in this
    process, on descriptors 0, 1 and 2, and return its exit status (0, 1 I/O failure, 2 bad
    input, 130/143 on SIGINT/SIGTERM). The GIL is released while it runs. ``closed`` says
    which standard streams were closed at start-up (``sys.__stdin__ is None``, ...).
    """

def replay_columns(
    controller: str,
    name: str,
    batches: Iterator[
        tuple[
            npt.NDArray[np.float64],
            npt.NDArray[np.bool_] | None,
            list[npt.NDArray[np.float64]],
            list[npt.NDArray[np.bool_] | None],
        ]
    ],
    emit: Callable[[str, dict[str, np.ndarray]], None],
    options: list[str] = ...,
    rows: bool = ...,
) -> dict[str, Any]:
    """Replay the batches ``(t, t_missing, [y...], [y_missing...])`` (the measurements in the
    controller file's order; masks of missing values or ``None``) through the controller file
    with ``fdcontrol-replay``'s row loop and row options (``--dt``, ``--method``,
    ``--time-tolerance``, ``--irregular``, ``--on-bad-row``); ``emit("alarms", columns)`` as
    alarms are raised, ``emit("rows", columns)`` with the replayed rows when ``rows``. Returns
    the summary's numbers; raises ``fdcontrol.errors.ReplayError`` with the binary's message
    and status. The GIL is released between batches."""
