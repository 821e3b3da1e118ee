"""The one input of the synthesis engine: a partitioned generalized plant.

.. math::

    \\dot x = A x + B_1 w + B_2 v,\\qquad ζ = C_1 x + D_{11} w + D_{12} v,\\qquad
    y = C_2 x + D_{21} w + D_{22} v,

with the exogenous input ``w`` and the regulated output ``ζ`` split into named groups, and the
controls ``v = [u; r]``: the ``nu`` plant inputs ``u`` and the residuals ``r``, which the
observer-controller (4) outputs and which do not act on the plant (``B2``, ``D22`` are zero in
their columns). For the plant (1)-(3) (:meth:`Problem.from_plant`) ``w = [d; f]``,
``ζ = [z; e]`` with ``e = r - f``, and

* ``B1 = [Bd Bf]``, ``B2 = [B 0]``, ``C1 = [Cz; 0]``, ``C2 = C``,
* ``D11 = [[Dzd, Dzf], [0, -I]]``, ``D12 = [[Dz, 0], [0, I]]``, ``D21 = [Dd Df]``,
  ``D22 = [D 0]``,

the problem T_inf (9) of Lemma 3.1. A weighted plant (:mod:`fdcontrol.weighted.plant`) is a
problem with more groups (``w = [d₀; v; f₀]``, ``ζ = [W_z z; W_u u; W_e e]``).

``form`` says what the matrices are: ``"continuous"`` (``ẋ``, s), ``"discrete"`` (``x[k+1]``,
sample time ``dt`` s), ``"delta"`` (the delta form ``(x[k+1] - x[k])/dt`` of a discrete
problem, whose LMI is the discrete analogue of (12)) or ``"tustin"`` (the continuous bilinear
image of a discrete problem, solved as a continuous one). The transforms of
:mod:`fdcontrol.synthesis.transforms` map one problem to another; the solvers take a problem
with ``D22 = 0``.

The LMI formulations of (12) read the plant's own blocks (``A, B, Bd, Bf, C, Dd, Df, Cz,
Dz, Dzd, Dzf``), available as properties when the problem has the structure of (9)
(:meth:`Problem.observer_structure`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, TypedDict, TypeVar

import numpy as np

from fdcontrol.errors import InputError

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from fdcontrol.systems.plant_types import PlantMatrices

#: Values of :attr:`Problem.form`.
FORMS = ("continuous", "discrete", "delta", "tustin")
#: The groups of the problem (9) of a plant (1)-(3): ``w = [d; f]``, ``ζ = [z; e]``.
PLANT_INPUTS = ("d", "f")
PLANT_OUTPUTS = ("z", "e")

Groups = tuple[tuple[str, int], ...]
#: ``(side, group) -> slice``: the columns of ``w`` (side ``"w"``) or rows of ``ζ`` (``"z"``).
Offsets = dict[tuple[str, str], slice]
#: A :class:`Problem` or a subclass (e.g. the weighted problem), kept by ``replace``.
ProblemT = TypeVar("ProblemT", bound="Problem")


class ProblemChanges(TypedDict, total=False):
    """What :meth:`Problem.with_matrices` may replace: the matrices and the form (the
    partition and ``dt`` stay)."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray
    form: str


@dataclass(frozen=True)
class Problem:
    """A partitioned generalized plant (module docstring), the engine's one problem type.

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22
        The matrices, ``B2`` and ``D12``, ``D22`` with columns ``v = [u; r]``.
    inputs, outputs
        ``((name, size), ...)`` of the groups of ``w`` and of ``ζ``, in order.
    nu
        Number of plant inputs ``u`` (the first columns of ``v``); the rest are residuals.
    form, dt
        What the matrices are (:data:`FORMS`) and the sample time in seconds (``None`` for
        ``"continuous"``).
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray
    inputs: Groups
    outputs: Groups
    nu: int
    form: str = "continuous"
    dt: float | None = None
    _offsets: Offsets = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise InputError(f"`form` must be one of {FORMS}, got {self.form!r}")
        if (self.dt is None) != (self.form == "continuous"):
            raise InputError(f"a {self.form!r} problem needs dt {'unset' if self.dt else 'set'}")
        n = self.A.shape[0]
        nw, nv, nzeta, ny = self.B1.shape[1], self.B2.shape[1], self.C1.shape[0], self.C2.shape[0]
        shapes = {
            "A": (n, n),
            "B1": (n, nw),
            "B2": (n, nv),
            "C1": (nzeta, n),
            "C2": (ny, n),
            "D11": (nzeta, nw),
            "D12": (nzeta, nv),
            "D21": (ny, nw),
            "D22": (ny, nv),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise InputError(
                    f"problem matrix {name} is {getattr(self, name).shape}, expected {shape}"
                )
        if sum(s for _, s in self.inputs) != nw or sum(s for _, s in self.outputs) != nzeta:
            raise InputError(
                f"the groups {self.inputs} / {self.outputs} do not partition w ({nw}) / ζ ({nzeta})"
            )
        if not 0 <= self.nu <= nv:
            raise InputError(f"nu = {self.nu} is outside 0..{nv} (the columns of v)")
        object.__setattr__(
            self, "_offsets", {**_offsets("w", self.inputs), **_offsets("z", self.outputs)}
        )

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_plant(cls, plant: PlantMatrices, dzf: np.ndarray | None = None) -> Problem:
        """The problem T_inf (9) of a plant (1)-(3) (``form`` from ``plant.dt``); ``dzf`` an
        optional ``f → z`` feedthrough (zero in eq. (2))."""
        n, nu = plant.B.shape
        nf, nz, nd = plant.Bf.shape[1], plant.Cz.shape[0], plant.Bd.shape[1]
        ny = plant.C.shape[0]
        dzf = np.zeros((nz, nf)) if dzf is None else dzf
        dt = plant.dt
        return cls(
            A=np.asarray(plant.A, dtype=float),
            B1=np.hstack([plant.Bd, plant.Bf]),
            B2=np.hstack([plant.B, np.zeros((n, nf))]),
            C1=np.vstack([plant.Cz, np.zeros((nf, n))]),
            C2=np.asarray(plant.C, dtype=float),
            D11=np.block([[plant.Dzd, dzf], [np.zeros((nf, nd)), -np.eye(nf)]]),
            D12=np.block([[plant.Dz, np.zeros((nz, nf))], [np.zeros((nf, nu)), np.eye(nf)]]),
            D21=np.hstack([plant.Dd, plant.Df]),
            D22=np.hstack([plant.D, np.zeros((ny, nf))]),
            inputs=(("d", nd), ("f", nf)),
            outputs=(("z", nz), ("e", nf)),
            nu=nu,
            form="continuous" if dt is None else "discrete",
            dt=None if dt is None else float(dt),
        )

    def discretize(self: ProblemT, dt: float) -> ProblemT:
        """The zero-order-hold problem at ``dt`` seconds, of the same class (inputs ``w`` and
        ``v`` held over each sample, outputs sampled): ``(Φ, [Γ1 Γ2]) = ZOH(A, [B1 B2])`` by
        the runtime's one discretisation (:func:`fdcontrol.runtime.zoh.c2d_zoh`), the output
        equations unchanged.

        Raises
        ------
        InputError
            The problem is not continuous.
        """
        from fdcontrol.runtime.zoh import c2d_zoh

        if self.form != "continuous":
            raise InputError(f"only a continuous problem is discretised, this one is {self.form}")
        nw = self.B1.shape[1]
        phi, gamma = c2d_zoh(self.A, np.hstack([self.B1, self.B2]), dt)
        return replace(
            self, A=phi, B1=gamma[:, :nw], B2=gamma[:, nw:], form="discrete", dt=float(dt)
        )

    def with_matrices(self, **changes: Unpack[ProblemChanges]) -> Problem:
        """The same partition and sample time with some matrices (or the form) replaced
        (shapes checked)."""
        return replace(self, **changes)

    # ----------------------------------------------------------------- sizes and groups
    @property
    def dims(self) -> tuple[int, int, int, int, int]:
        """``(n, m1, m2, p1, p2)``: states, ``w``, ``v``, ``ζ`` and ``y`` sizes."""
        return (
            self.A.shape[0],
            self.B1.shape[1],
            self.B2.shape[1],
            self.C1.shape[0],
            self.C2.shape[0],
        )

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nr(self) -> int:
        """Number of residuals (the columns of ``v`` after ``u``)."""
        return self.B2.shape[1] - self.nu

    def columns(self, name: str) -> slice:
        """The columns of ``w`` of input group ``name``."""
        return self._group("w", name, self.inputs)

    def rows(self, name: str) -> slice:
        """The rows of ``ζ`` of output group ``name``."""
        return self._group("z", name, self.outputs)

    def _group(self, side: str, name: str, groups: Groups) -> slice:
        key = (side, name)
        if key not in self._offsets:
            raise InputError(f"the problem has no {side} group {name!r}; it has {groups}")
        return self._offsets[key]

    def sample_time(self) -> float:
        """``dt`` in seconds of a sampled problem (every form but ``"continuous"``)."""
        if self.dt is None:
            raise InputError(f"a {self.form!r} problem has no sample time")
        return float(self.dt)

    @property
    def is_discrete_time(self) -> bool:
        """True for ``"discrete"``: no solver takes it before a time-base transform."""
        return self.form == "discrete"

    @property
    def delta_dt(self) -> float | None:
        """The sample time of a problem in delta form (its LMI is the discrete analogue of
        (12)), ``None`` for any other form."""
        return self.dt if self.form == "delta" else None

    @property
    def solved_as_continuous(self) -> bool:
        """``"continuous"`` or ``"tustin"``: the continuous solvers (Riccati, the eliminated
        LMIs, LMI (12)) apply."""
        return self.form in ("continuous", "tustin")

    # ----------------------------------------------------------------- the blocks of (9)
    def observer_structure(self) -> str | None:
        """Why the problem is not of the form (9) of a plant (1)-(3), or ``None`` if it is:
        groups ``w = [d; f]`` and ``ζ = [z; e]``, ``e = r - f`` exactly (``C1``, ``D11``,
        ``D12`` of the ``e`` rows ``0``, ``[0 -I]``, ``[0 I]``), the residuals acting on
        nothing (``B2``, ``D22`` and the ``z`` rows of ``D12`` zero in their columns)."""
        if tuple(g for g, _ in self.inputs) != PLANT_INPUTS:
            return f"its input groups are {self.inputs}, not (d, f)"
        if tuple(g for g, _ in self.outputs) != PLANT_OUTPUTS:
            return f"its output groups are {self.outputs}, not (z, e)"
        e, f, z = self.rows("e"), self.columns("f"), self.rows("z")
        nf, nu = f.stop - f.start, self.nu
        r = slice(nu, None)
        if e.stop - e.start != nf or self.nr != nf:
            return "it has not one residual and one error row per fault"
        exact = (
            not np.any(self.C1[e])
            and np.array_equal(self.D11[e, f], -np.eye(nf))
            and not np.any(self.D11[e, : f.start])
            and np.array_equal(self.D12[e, r], np.eye(nf))
            and not np.any(self.D12[e, :nu])
            and not np.any(self.D12[z, r])
            and not np.any(self.B2[:, r])
            and not np.any(self.D22[:, r])
        )
        return None if exact else "its error rows are not e = r - f"

    def _plant_block(self, matrix: str, rows: slice | None, cols: slice | None) -> np.ndarray:
        m = getattr(self, matrix)
        return m[
            rows if rows is not None else slice(None), cols if cols is not None else slice(None)
        ]

    @property
    def B(self) -> np.ndarray:
        """``B``: the ``u`` columns of ``B2``."""
        return self.B2[:, : self.nu]

    @property
    def Bd(self) -> np.ndarray:
        """``Bd``: the ``d`` columns of ``B1``."""
        return self.B1[:, self.columns("d")]

    @property
    def Bf(self) -> np.ndarray:
        """``Bf``: the ``f`` columns of ``B1``."""
        return self.B1[:, self.columns("f")]

    @property
    def C(self) -> np.ndarray:
        """``C = C2``."""
        return self.C2

    @property
    def D(self) -> np.ndarray:
        """``D``: the ``u`` columns of ``D22``."""
        return self.D22[:, : self.nu]

    @property
    def Dd(self) -> np.ndarray:
        """``Dd``: the ``d`` columns of ``D21``."""
        return self.D21[:, self.columns("d")]

    @property
    def Df(self) -> np.ndarray:
        """``Df``: the ``f`` columns of ``D21``."""
        return self.D21[:, self.columns("f")]

    @property
    def Cz(self) -> np.ndarray:
        """``Cz``: the ``z`` rows of ``C1``."""
        return self.C1[self.rows("z")]

    @property
    def Dz(self) -> np.ndarray:
        """``Dz``: the ``z`` rows and ``u`` columns of ``D12``."""
        return self.D12[self.rows("z"), : self.nu]

    @property
    def Dzd(self) -> np.ndarray:
        """``Dzd``: the ``z`` rows and ``d`` columns of ``D11``."""
        return self.D11[self.rows("z"), self.columns("d")]

    @property
    def dzf(self) -> np.ndarray:
        """``Dzf``: the ``z`` rows and ``f`` columns of ``D11`` (zero in eq. (2); the Tustin
        image of a discrete plant has one)."""
        return self.D11[self.rows("z"), self.columns("f")]


def _offsets(side: str, groups: Groups) -> Offsets:
    out: Offsets = {}
    start = 0
    for name, size in groups:
        out[(side, name)] = slice(start, start + size)
        start += size
    return out
