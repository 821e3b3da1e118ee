"""The types through which the library reads a plant (1)-(3), beside :class:`~fdcontrol.Plant`.

:class:`PlantMatrices` is what the closed loop, the certificate and the problem (9) read: the
eleven matrices and the sample time. :class:`fdcontrol.Plant` has them, and so has a
:class:`fdcontrol.synthesis.problem.Problem` of the structure (9) (its blocks as properties).
:class:`PlantLabels` is the names of its signals, which a plant may have (a ``Plant`` always
has them) and the exports take when it does. :class:`PlantFields` is the constructor
arguments of ``Plant`` by keyword, what :meth:`fdcontrol.Plant.replace` takes; a
:class:`NamedPlant` has both the matrices and the names.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, TypedDict, runtime_checkable

import numpy as np
import numpy.typing as npt


class PlantMatrices(Protocol):
    """The matrices ``A, B, Bd, Bf, C, D, Dd, Df, Cz, Dz, Dzd`` of eqs. (1)-(3) and the sample
    time ``dt`` (seconds; ``None`` in continuous time)."""

    @property
    def A(self) -> np.ndarray: ...
    @property
    def B(self) -> np.ndarray: ...
    @property
    def Bd(self) -> np.ndarray: ...
    @property
    def Bf(self) -> np.ndarray: ...
    @property
    def C(self) -> np.ndarray: ...
    @property
    def D(self) -> np.ndarray: ...
    @property
    def Dd(self) -> np.ndarray: ...
    @property
    def Df(self) -> np.ndarray: ...
    @property
    def Cz(self) -> np.ndarray: ...
    @property
    def Dz(self) -> np.ndarray: ...
    @property
    def Dzd(self) -> np.ndarray: ...
    @property
    def dt(self) -> float | None: ...


@runtime_checkable
class PlantLabels(Protocol):
    """The names of a plant's signals: one string per state, control, disturbance, fault,
    measurement and regulated output."""

    @property
    def state_names(self) -> tuple[str, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    @property
    def disturbance_names(self) -> tuple[str, ...]: ...
    @property
    def fault_names(self) -> tuple[str, ...]: ...
    @property
    def output_names(self) -> tuple[str, ...]: ...
    @property
    def regulated_names(self) -> tuple[str, ...]: ...


class PlantFields(TypedDict, total=False):
    """The constructor arguments of :class:`fdcontrol.Plant` by keyword (every key optional:
    what :meth:`fdcontrol.Plant.replace` takes)."""

    A: npt.ArrayLike
    B: npt.ArrayLike | None
    Bd: npt.ArrayLike | None
    Bf: npt.ArrayLike | None
    C: npt.ArrayLike | None
    D: npt.ArrayLike | None
    Dd: npt.ArrayLike | None
    Df: npt.ArrayLike | None
    Cz: npt.ArrayLike | None
    Dz: npt.ArrayLike | None
    Dzd: npt.ArrayLike | None
    name: str
    dt: float | None
    state_names: Sequence[str] | None
    input_names: Sequence[str] | None
    disturbance_names: Sequence[str] | None
    fault_names: Sequence[str] | None
    output_names: Sequence[str] | None
    regulated_names: Sequence[str] | None
    state_units: Sequence[str] | None
    input_units: Sequence[str] | None
    disturbance_units: Sequence[str] | None
    fault_units: Sequence[str] | None
    output_units: Sequence[str] | None
    regulated_units: Sequence[str] | None


class NamedPlant(PlantMatrices, PlantLabels, Protocol):
    """A plant with its matrices and its signal names (:class:`fdcontrol.Plant`): what the
    exports (``to_control``, ``save_mat``) read."""
