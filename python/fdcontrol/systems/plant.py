"""The LTI plant of Li, Zolotas, Jaimoukha & Grigoriadis, eqs. (1)-(3).

.. math::

    \\dot x = A x + B_d d + B u + B_f f, \\qquad
    z = C_z x + D_{zd} d + D_z u, \\qquad
    y = C x + D_d d + D u + D_f f,

with state ``x`` (``n``), control ``u`` (``nu``), disturbance ``d`` (``nd``), faults ``f``
(``nf``), regulated output ``z`` (``nz``) and measurements ``y`` (``ny``). Time is in seconds;
the units of every signal are carried as strings on the :class:`Plant`.

A plant with ``dt`` set is the discrete-time plant ``x[k+1] = A x[k] + Bd d[k] + B u[k] +
Bf f[k]`` with the same output equations at ``t_k = k dt``; :meth:`Plant.discretize` makes one
from a continuous plant (zero-order hold on ``u``, ``d`` and ``f``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.signal

from fdcontrol import _core
from fdcontrol._arrays import as_matrix, select
from fdcontrol.errors import InputError, ParameterError, ShapeError, TimebaseError

if TYPE_CHECKING:
    import control
    from typing_extensions import Unpack

    from fdcontrol.systems.plant_types import PlantFields

#: Default relative rank tolerance of the PBH tests (see :meth:`Plant.unstabilizable_modes`).
PBH_RANK_TOL = 1e-9
#: Default relative tolerance on ``Re λ`` of the PBH tests (see
#: :meth:`Plant.unstabilizable_modes`).
PBH_REAL_TOL = 1e-9
#: Computed eigenvalues closer than this times ``max(1, ‖A‖₂)`` are one mode in the PBH tests.
PBH_CLUSTER_TOL = 1e-6

_MATRICES = ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd")
# signal -> (dimension symbol, default name prefix)
_SIGNALS = {
    "state": ("n", "x"),
    "input": ("nu", "u"),
    "disturbance": ("nd", "d"),
    "fault": ("nf", "f"),
    "output": ("ny", "y"),
    "regulated": ("nz", "z"),
}
# matrix -> (row dimension, column dimension)
_DIMS = {
    "A": ("n", "n"),
    "B": ("n", "nu"),
    "Bd": ("n", "nd"),
    "Bf": ("n", "nf"),
    "C": ("ny", "n"),
    "D": ("ny", "nu"),
    "Dd": ("ny", "nd"),
    "Df": ("ny", "nf"),
    "Cz": ("nz", "n"),
    "Dz": ("nz", "nu"),
    "Dzd": ("nz", "nd"),
}


@dataclass(frozen=True, init=False, eq=False, repr=False)
class Plant:
    """An LTI plant with control, disturbance and fault inputs, eqs. (1)-(3).

    Continuous time (``dt = None``, the default), or discrete time with sample time ``dt``:
    then ``A, B, Bd, Bf`` are the per-sample matrices of ``x[k+1] = A x[k] + ...`` (see
    :meth:`discretize`) and the output equations hold at each sample.

    Parameters
    ----------
    A : array_like, n x n
        State matrix (1/s for the usual first-order form).
    B : array_like, n x nu, optional
        Control input matrix.
    Bd : array_like, n x nd, optional
        Disturbance input matrix.
    Bf : array_like, n x nf, optional
        Fault input matrix.
    C : array_like, ny x n, optional
        Measurement matrix.
    D : array_like, ny x nu, optional
        Control feedthrough to the measurements.
    Dd : array_like, ny x nd, optional
        Disturbance feedthrough to the measurements.
    Df : array_like, ny x nf, optional
        Fault feedthrough to the measurements.
    Cz : array_like, nz x n, optional
        Regulated-output matrix.
    Dz : array_like, nz x nu, optional
        Control feedthrough to the regulated output.
    Dzd : array_like, nz x nd, optional
        Disturbance feedthrough to the regulated output.
    name : str
        Name of the plant, used in messages and reports.
    dt : float or None
        Sample time in seconds (finite, > 0) of a discrete-time plant; ``None`` (default): a
        continuous-time plant.
    state_names, input_names, disturbance_names, fault_names, output_names, regulated_names
        One string per signal component; unique within each signal. Default ``x1, x2, ...``,
        ``u1, ...``, ``d1, ...``, ``f1, ...``, ``y1, ...``, ``z1, ...``.
    state_units, input_units, disturbance_units, fault_units, output_units, regulated_units
        SI unit of each component, e.g. ``"m/s"``; default ``""`` (unspecified).

    Notes
    -----
    Any matrix except ``A`` may be omitted (``None``); it is then a zero matrix whose
    dimensions are taken from the other matrices. That is only possible where it is
    unambiguous: every dimension must appear in some given matrix, namely

    - ``nu`` in ``B``, ``D`` or ``Dz``;
    - ``nd`` in ``Bd``, ``Dd`` or ``Dzd``;
    - ``nf`` in ``Bf`` or ``Df``;
    - ``ny`` in ``C``, ``D``, ``Dd`` or ``Df``;
    - ``nz`` in ``Cz``, ``Dz`` or ``Dzd``.

    A plant without faults (or disturbances, ...) is written with an explicit empty matrix,
    e.g. ``Bf=np.zeros((n, 0))``. The first given matrix of each list fixes the dimension;
    every other matrix is checked against it.

    The plant is immutable: the matrices are read-only float64 copies of the arguments, the
    names and units are tuples. Use :meth:`replace` and the ``with_*`` / ``select_*`` helpers
    to derive new plants; they validate again.

    Raises
    ------
    ShapeError
        A matrix is not 2-D, ``A`` is not square, or a matrix does not fit the dimensions;
        the message names the matrix, its shape and the expected shape.
    NonFiniteError
        A matrix has a NaN or infinite entry.
    InputError
        A dimension cannot be inferred, or names/units are malformed (wrong count, not
        strings, duplicated names).
    """

    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    Bf: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Dd: np.ndarray
    Df: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    Dzd: np.ndarray
    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]
    fault_names: tuple[str, ...]
    output_names: tuple[str, ...]
    regulated_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_units: tuple[str, ...]
    disturbance_units: tuple[str, ...]
    fault_units: tuple[str, ...]
    output_units: tuple[str, ...]
    regulated_units: tuple[str, ...]
    dt: float | None

    def __init__(
        self,
        A: npt.ArrayLike,
        B: npt.ArrayLike | None = None,
        Bd: npt.ArrayLike | None = None,
        Bf: npt.ArrayLike | None = None,
        C: npt.ArrayLike | None = None,
        D: npt.ArrayLike | None = None,
        Dd: npt.ArrayLike | None = None,
        Df: npt.ArrayLike | None = None,
        Cz: npt.ArrayLike | None = None,
        Dz: npt.ArrayLike | None = None,
        Dzd: npt.ArrayLike | None = None,
        *,
        name: str = "plant",
        dt: float | None = None,
        state_names: Sequence[str] | None = None,
        input_names: Sequence[str] | None = None,
        disturbance_names: Sequence[str] | None = None,
        fault_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
        regulated_names: Sequence[str] | None = None,
        state_units: Sequence[str] | None = None,
        input_units: Sequence[str] | None = None,
        disturbance_units: Sequence[str] | None = None,
        fault_units: Sequence[str] | None = None,
        output_units: Sequence[str] | None = None,
        regulated_units: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(name, str):
            raise InputError(f"`name` must be a string, got {type(name).__name__}")
        given = {
            "A": A,
            "B": B,
            "Bd": Bd,
            "Bf": Bf,
            "C": C,
            "D": D,
            "Dd": Dd,
            "Df": Df,
            "Cz": Cz,
            "Dz": Dz,
            "Dzd": Dzd,
        }
        if A is None:
            raise InputError("`A` is required")
        raw = {key: as_matrix(key, value) for key, value in given.items() if value is not None}
        if raw["A"].shape[0] != raw["A"].shape[1]:
            raise ShapeError(f"`A` has shape {raw['A'].shape}, expected a square n x n matrix")
        dims, source = _infer_dims(raw)
        for key in _MATRICES:
            rdim, cdim = _DIMS[key]
            rows, cols = dims[rdim], dims[cdim]
            if key in raw:
                origins = f"{_origin(rdim, raw, source)}, {_origin(cdim, raw, source)}"
                words = f"{rdim} x {cdim} = ({rows}, {cols}) [{origins}]"
                matrix = as_matrix(key, raw[key], rows, cols, words)
            else:
                matrix = np.zeros((rows, cols))
            matrix = np.array(matrix, dtype=np.float64, copy=True)
            matrix.flags.writeable = False
            object.__setattr__(self, key, matrix)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "dt", _check_dt(dt))
        labels = {
            "state": (state_names, state_units),
            "input": (input_names, input_units),
            "disturbance": (disturbance_names, disturbance_units),
            "fault": (fault_names, fault_units),
            "output": (output_names, output_units),
            "regulated": (regulated_names, regulated_units),
        }
        for signal, (names, units) in labels.items():
            dim, prefix = _SIGNALS[signal]
            count = dims[dim]
            names_t = _labels(
                f"{signal}_names", names, count, [f"{prefix}{i + 1}" for i in range(count)]
            )
            if len(set(names_t)) != len(names_t):
                dup = sorted({x for x in names_t if names_t.count(x) > 1})
                raise InputError(f"`{signal}_names` must be unique; repeated: {dup}")
            units_t = _labels(f"{signal}_units", units, count, [""] * count)
            object.__setattr__(self, f"{signal}_names", names_t)
            object.__setattr__(self, f"{signal}_units", units_t)

    # ------------------------------------------------------------------ dimensions
    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        """Number of control inputs."""
        return self.B.shape[1]

    @property
    def nd(self) -> int:
        """Number of disturbance inputs."""
        return self.Bd.shape[1]

    @property
    def nf(self) -> int:
        """Number of faults."""
        return self.Bf.shape[1]

    @property
    def ny(self) -> int:
        """Number of measurements."""
        return self.C.shape[0]

    @property
    def nz(self) -> int:
        """Number of regulated outputs."""
        return self.Cz.shape[0]

    @property
    def is_discrete(self) -> bool:
        """``True`` for a discrete-time plant (``dt`` set)."""
        return self.dt is not None

    def __repr__(self) -> str:
        sampled = "" if self.dt is None else f", dt={self.dt!r}"
        return (
            f"Plant({self.name!r}, n={self.n}, nu={self.nu}, nd={self.nd}, nf={self.nf}, "
            f"ny={self.ny}, nz={self.nz}{sampled})"
        )

    def __reduce__(self) -> tuple[Callable[[dict[str, Any]], Plant], tuple[dict[str, Any]]]:
        # rebuild through the constructor, so that copies and unpickled plants are validated
        # and their matrices read-only again
        return (_from_fields, (self._fields(),))

    # ------------------------------------------------------------------ derivation
    def _fields(self) -> dict[str, Any]:
        """Every constructor argument by keyword (values of any type: the constructor
        validates them)."""
        fields: dict[str, Any] = {key: getattr(self, key) for key in _MATRICES}
        fields["name"] = self.name
        fields["dt"] = self.dt
        for signal in _SIGNALS:
            fields[f"{signal}_names"] = getattr(self, f"{signal}_names")
            fields[f"{signal}_units"] = getattr(self, f"{signal}_units")
        return fields

    def replace(self, **changes: Unpack[PlantFields]) -> Plant:
        """Return a new plant with some matrices, names or units changed, validated again.

        Parameters
        ----------
        **changes
            Any constructor argument (``A``, ..., ``Dzd``, ``name``, ``*_names``,
            ``*_units``). Names and units are kept as they are, so changing a dimension
            (e.g. a ``B`` with another number of columns) also needs the matching names
            and units, or ``None`` to get the defaults.

        Raises
        ------
        InputError
            Unknown keyword, or the changed plant is invalid (see :class:`Plant`).
        """
        fields = self._fields()
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise InputError(f"Plant.replace: unknown field(s) {unknown}; known: {list(fields)}")
        fields.update(changes)
        return Plant(**fields)

    def select_sensors(self, sensors: int | str | Iterable[int | str]) -> Plant:
        """Keep only some measurements: rows of ``C``, ``D``, ``Dd``, ``Df`` and their names.

        Parameters
        ----------
        sensors
            Index (0-based) or name of a measurement, or a sequence of them. The new
            measurements are in the order given. Faults keep their columns even if they no
            longer reach any kept sensor.

        Raises
        ------
        InputError
            Unknown name, index out of range, repeated or empty selection.
        """
        rows = select("sensors", sensors, self.output_names)
        fields = self._fields()
        for key in ("C", "D", "Dd", "Df"):
            fields[key] = getattr(self, key)[rows, :]
        fields["output_names"] = tuple(self.output_names[i] for i in rows)
        fields["output_units"] = tuple(self.output_units[i] for i in rows)
        return Plant(**fields)

    def with_sensor_faults(
        self,
        sensors: int | str | Iterable[int | str],
        *,
        append: bool = False,
        names: Sequence[str] | None = None,
    ) -> Plant:
        """Declare additive faults on chosen measurements.

        A fault on ``y_i`` adds the column ``e_i`` to ``Df`` and a zero column to ``Bf``, so
        the fault is an error of sensor ``i`` in that sensor's unit.

        Parameters
        ----------
        sensors
            Index (0-based) or name of a measurement, or a sequence of them.
        append
            ``False`` (default): the new faults *replace* all existing ones. ``True``: they
            are appended after the existing faults.
        names
            Fault names; default ``"f_<output name>"``. Units are the sensors' units.

        Raises
        ------
        InputError
            Bad selection, wrong number of names, or a fault name already in use.
        """
        rows = select("sensors", sensors, self.output_names)
        bf = np.zeros((self.n, len(rows)))
        df = np.eye(self.ny)[:, rows]
        default = [f"f_{self.output_names[i]}" for i in rows]
        units = [self.output_units[i] for i in rows]
        return self._with_faults(bf, df, names, default, units, append)

    def with_actuator_faults(
        self,
        inputs: int | str | Iterable[int | str],
        *,
        append: bool = False,
        names: Sequence[str] | None = None,
    ) -> Plant:
        """Declare additive faults on chosen control inputs.

        A fault on ``u_j`` acts like an extra force on that input: it adds ``B[:, j]`` to
        ``Bf`` and ``D[:, j]`` to ``Df``. Eq. (2) of the paper has no fault term, so the
        fault's effect on ``z`` through ``Dz[:, j]`` is *not* represented.

        Parameters
        ----------
        inputs
            Index (0-based) or name of a control input, or a sequence of them.
        append
            ``False`` (default): the new faults *replace* all existing ones. ``True``: they
            are appended after the existing faults.
        names
            Fault names; default ``"f_<input name>"``. Units are the inputs' units.

        Raises
        ------
        InputError
            Bad selection, wrong number of names, or a fault name already in use.
        """
        cols = select("inputs", inputs, self.input_names)
        default = [f"f_{self.input_names[j]}" for j in cols]
        units = [self.input_units[j] for j in cols]
        return self._with_faults(self.B[:, cols], self.D[:, cols], names, default, units, append)

    def without_faults(self) -> Plant:
        """Return the plant with no fault inputs (``nf = 0``)."""
        return self.replace(
            Bf=np.zeros((self.n, 0)),
            Df=np.zeros((self.ny, 0)),
            fault_names=(),
            fault_units=(),
        )

    def _with_faults(
        self,
        bf: np.ndarray,
        df: np.ndarray,
        names: Sequence[str] | None,
        default: list[str],
        units: list[str],
        append: bool,
    ) -> Plant:
        new_names = _labels("names", names, bf.shape[1], default)
        if append:
            bf = np.hstack([self.Bf, bf])
            df = np.hstack([self.Df, df])
            new_names = self.fault_names + new_names
            new_units = self.fault_units + tuple(units)
        else:
            new_units = tuple(units)
        return self.replace(Bf=bf, Df=df, fault_names=new_names, fault_units=new_units)

    # ------------------------------------------------------------------ interop
    @classmethod
    def from_statespace(
        cls,
        sys: object,
        inputs: Mapping[str, object],
        outputs: Mapping[str, object],
        *,
        name: str | None = None,
    ) -> Plant:
        """The plant of a ``control.StateSpace`` or ``scipy.signal.StateSpace``.

        ``inputs={"u": ..., "d": ..., "f": ...}`` and ``outputs={"y": ..., "z": ...}`` say
        which signals are which (names or 0-based indices; python-control's signal names
        become the plant's). Every input must be in one group; an output may be both ``y``
        and ``z``. A discrete system (``control.c2d(sys, dt)``, ``scipy``'s ``dt``) gives a
        discrete plant with that ``dt``. See :func:`fdcontrol.systems.interop.plant_fields`
        for the errors: a discrete system of unspecified sample time (``dt = True``) raises
        :class:`~fdcontrol.errors.TimebaseError`, a transfer function an
        :class:`~fdcontrol.errors.InputError` with the command that converts it.
        """
        from fdcontrol.systems.interop import plant_fields

        return cls(**plant_fields(sys, inputs, outputs, name))

    def to_control(self) -> control.StateSpace:
        """The plant as a ``control.StateSpace``: inputs ``[u; d; f]``, outputs ``[y; z]``,
        named as the plant's signals (python-control, the ``control`` extra)."""
        from fdcontrol._statespace import to_control
        from fdcontrol.systems.interop import plant_system

        matrices, signals = plant_system(self)
        return to_control(matrices, self.dt, signals, self.name)

    def to_scipy(self) -> scipy.signal.StateSpace:
        """The plant as a ``scipy.signal.StateSpace`` from ``[u; d; f]`` to ``[y; z]`` (no
        names; discrete with ``dt`` for a discrete plant)."""
        from fdcontrol.systems.interop import plant_system

        if self.dt is not None:
            return scipy.signal.StateSpace(*plant_system(self)[0], dt=self.dt)
        return scipy.signal.StateSpace(*plant_system(self)[0])

    def save_mat(self, path: str | Path) -> Path:
        """Write the plant to a MATLAB ``.mat`` file, loadable as ``ss(A, B, C, D)`` with its
        names and the groups ``u, d, f`` / ``y, z`` (see :func:`fdcontrol._statespace.save_mat`)."""
        from fdcontrol._statespace import save_mat
        from fdcontrol.systems.interop import plant_system

        matrices, signals = plant_system(self)
        return save_mat(path, matrices, self.dt, signals, self.name)

    def discretize(self, dt: float) -> Plant:
        """The discrete-time plant at sample time ``dt`` (seconds): the exact per-sample map.

        Zero-order hold on every input: ``u``, ``d`` and ``f`` are held constant over each
        ``[t_k, t_k + dt)``, so ``[A_d, B_d, Bd_d, Bf_d]`` is the exact ZOH of ``(A, [B Bd
        Bf])`` (``_core.discretize``, the runtime's one discretisation) and the plant's state
        at the samples is exact for piecewise-constant inputs. The output equations (2)-(3)
        are unchanged (``z`` and ``y`` sampled at ``t_k``). A disturbance that varies within
        a sample (the track input) is thereby represented by its sample values held, which is
        what a sampled simulation feeds the plant; its effect between samples is what
        :mod:`fdcontrol.analysis.sampled_data` measures.

        Raises
        ------
        TimebaseError
            The plant is already discrete.
        ParameterError
            ``dt`` is not finite and positive.
        """
        if self.dt is not None:
            raise TimebaseError(
                f"plant {self.name!r} is already discrete (dt = {self.dt!r} s): discretize a "
                "continuous-time plant"
            )
        dt = _check_sample_time(dt)
        inputs = np.hstack([self.B, self.Bd, self.Bf])
        phi, gamma = _core.discretize(self.A, inputs, dt, "zoh")
        nu, nd = self.nu, self.nd
        return self.replace(
            A=phi, B=gamma[:, :nu], Bd=gamma[:, nu : nu + nd], Bf=gamma[:, nu + nd :], dt=dt
        )

    def require_continuous(self, what: str) -> None:
        """Raise :class:`TimebaseError` naming ``what`` unless the plant is continuous."""
        if self.dt is not None:
            raise TimebaseError(
                f"{what} needs a continuous-time plant; plant {self.name!r} is discrete "
                f"(dt = {self.dt!r} s)"
            )

    # ------------------------------------------------------------------ PBH tests
    def uncontrollable_modes(self, tol: float = PBH_RANK_TOL) -> list[complex]:
        """Eigenvalues of ``A`` not controllable from ``u`` (PBH), stable or not.

        See :meth:`unstabilizable_modes` for the test and its tolerances.
        """
        return _pbh_modes(self.A, self.B, tol, None, self.is_discrete)

    def unobservable_modes(self, tol: float = PBH_RANK_TOL) -> list[complex]:
        """Eigenvalues of ``A`` not observable from ``y`` (PBH), stable or not.

        See :meth:`undetectable_modes` for the test and its tolerances.
        """
        return _pbh_modes(self.A.T, self.C.T, tol, None, self.is_discrete)

    def unstabilizable_modes(
        self, tol: float = PBH_RANK_TOL, re_tol: float = PBH_REAL_TOL
    ) -> list[complex]:
        """Eigenvalues ``λ`` of ``A`` with ``Re λ ≥ 0`` that ``u`` cannot move (PBH test).

        For a discrete plant the unstable modes are those with ``|λ| ≥ 1 − re_tol``.
        ``λ`` is reported when ``rank [A − λI, B] < n``. Stabilisability is with respect to
        the control input ``B`` only (not ``Bd`` or ``Bf``).

        Parameters
        ----------
        tol
            Relative rank tolerance: the rank is deficient when the ``n``-th singular value
            of ``[A − λI, B̂]`` is at most ``tol`` times its largest one. ``B̂`` is ``B``
            with every nonzero column scaled to 2-norm ``s = max(1, ‖A‖₂)``; column
            scaling does not change the rank, and it makes the verdict independent of the
            units of ``u`` (the railway actuator columns are ~1e-7 of ``‖A‖``).
        re_tol
            Tolerance on the real part: ``λ`` counts as not asymptotically stable when
            ``Re λ ≥ −re_tol·s``.

        Returns
        -------
        list of complex
            One entry per distinct mode, sorted by real then imaginary part. Computed
            eigenvalues closer than ``PBH_CLUSTER_TOL·s`` (1e-6·s) are one mode and tested
            at their mean, which is accurate even for a defective (Jordan) eigenvalue whose
            computed copies are spread by ~sqrt(eps).
        """
        return _pbh_modes(self.A, self.B, tol, re_tol, self.is_discrete)

    def undetectable_modes(
        self, tol: float = PBH_RANK_TOL, re_tol: float = PBH_REAL_TOL
    ) -> list[complex]:
        """Eigenvalues ``λ`` of ``A`` with ``Re λ ≥ 0`` invisible in ``y`` (PBH test).

        ``λ`` is reported when ``rank [A − λI; C] < n``; the test is
        :meth:`unstabilizable_modes` applied to ``(Aᵀ, Cᵀ)``, with the rows of ``C``
        scaled likewise, and the same ``tol`` and ``re_tol``. Detectability is with respect
        to the measurements ``C`` (not ``Cz``).
        """
        return _pbh_modes(self.A.T, self.C.T, tol, re_tol, self.is_discrete)

    def is_stabilizable(self, tol: float = PBH_RANK_TOL, re_tol: float = PBH_REAL_TOL) -> bool:
        """``True`` when :meth:`unstabilizable_modes` is empty."""
        return not self.unstabilizable_modes(tol, re_tol)

    def is_detectable(self, tol: float = PBH_RANK_TOL, re_tol: float = PBH_REAL_TOL) -> bool:
        """``True`` when :meth:`undetectable_modes` is empty."""
        return not self.undetectable_modes(tol, re_tol)


# ---------------------------------------------------------------------- helpers
def _from_fields(fields: dict[str, Any]) -> Plant:
    return Plant(**fields)


def _infer_dims(raw: dict[str, np.ndarray]) -> tuple[dict[str, int], dict[str, str]]:
    """Dimension sizes and, for each, the matrix that fixed it."""
    dims = {"n": raw["A"].shape[0]}
    source = {"n": "A"}
    candidates = {
        "nu": [("B", 1), ("D", 1), ("Dz", 1)],
        "nd": [("Bd", 1), ("Dd", 1), ("Dzd", 1)],
        "nf": [("Bf", 1), ("Df", 1)],
        "ny": [("C", 0), ("D", 0), ("Dd", 0), ("Df", 0)],
        "nz": [("Cz", 0), ("Dz", 0), ("Dzd", 0)],
    }
    for dim, options in candidates.items():
        for key, axis in options:
            if key in raw:
                dims[dim] = raw[key].shape[axis]
                source[dim] = key
                break
        else:
            keys = ", ".join(f"`{key}`" for key, _ in options)
            raise InputError(
                f"cannot infer {dim}: give at least one of {keys} "
                f"(an empty matrix such as np.zeros((n, 0)) if the signal is absent)"
            )
    return dims, source


def _origin(dim: str, raw: dict[str, np.ndarray], source: dict[str, str]) -> str:
    key = source[dim]
    return f"{dim} from `{key}` {raw[key].shape}"


def _labels(
    what: str, values: Sequence[str] | None, count: int, default: list[str]
) -> tuple[str, ...]:
    if values is None:
        return tuple(default)
    if isinstance(values, str) or not isinstance(values, Iterable):
        raise InputError(f"`{what}` must be a sequence of {count} strings, got {values!r}")
    out = tuple(values)
    if len(out) != count:
        raise InputError(f"`{what}` has {len(out)} entries, expected {count}")
    bad = [v for v in out if not isinstance(v, str)]
    if bad:
        raise InputError(f"`{what}` must hold strings; got {bad!r}")
    return out


def _check_dt(dt: object) -> float | None:
    """``None``, or ``dt`` as a float when it is a finite number > 0 (seconds)."""
    return None if dt is None else _check_sample_time(dt)


def _check_sample_time(dt: object) -> float:
    """``dt`` as a float when it is a finite number > 0 (seconds), else a ParameterError."""
    if (
        isinstance(dt, bool)
        or not isinstance(dt, int | float | np.integer | np.floating)
        or not (np.isfinite(dt) and dt > 0)
    ):
        raise ParameterError(f"`dt` = {dt!r} is invalid: the sample time must be finite and > 0 s")
    return float(dt)


def _pbh_modes(
    a: np.ndarray, b: np.ndarray, tol: float, re_tol: float | None, discrete: bool = False
) -> list[complex]:
    """Modes λ of ``a`` (distinct, clustered) with ``rank [a − λI, b] < n``.

    With ``re_tol`` given, only modes that are not asymptotically stable are tested:
    ``Re λ ≥ −re_tol·s`` in continuous time, ``|λ| ≥ 1 − re_tol`` in discrete time.
    """
    for label, value in (("tol", tol), ("re_tol", re_tol)):
        if value is not None and not (np.isfinite(value) and value >= 0):
            raise InputError(f"`{label}` must be a finite number >= 0, got {value!r}")
    n = a.shape[0]
    if n == 0:
        return []
    scale = max(1.0, float(np.linalg.norm(a, 2)))
    norms = np.linalg.norm(b, axis=0)
    b_hat = b[:, norms > 0] * (scale / norms[norms > 0])
    failing: list[complex] = []
    for lam in _cluster_means(np.linalg.eigvals(a), PBH_CLUSTER_TOL * scale):
        if re_tol is not None and (
            abs(lam) < 1 - re_tol if discrete else lam.real < -re_tol * scale
        ):
            continue
        pencil = np.hstack([a - lam * np.eye(n), b_hat])
        sv = np.linalg.svd(pencil, compute_uv=False)
        if sv[n - 1] <= tol * sv[0]:
            failing.append(complex(lam))
    return sorted(failing, key=lambda z: (z.real, z.imag))


def _cluster_means(eigs: np.ndarray, radius: float) -> list[complex]:
    """Means of the single-linkage clusters of ``eigs`` at distance ``radius``."""
    parent = list(range(len(eigs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(eigs)):
        for j in range(i + 1, len(eigs)):
            if abs(eigs[i] - eigs[j]) <= radius:
                parent[root(i)] = root(j)
    groups: dict[int, list[complex]] = {}
    for i, lam in enumerate(eigs):
        groups.setdefault(root(i), []).append(complex(lam))
    means = [complex(np.mean(members)) for members in groups.values()]
    # a real matrix's cluster straddling the real axis has a real mean up to rounding
    return [complex(m.real, 0.0) if abs(m.imag) <= radius else m for m in means]
