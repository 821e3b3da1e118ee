"""Can a sensor set diagnose its faults at all? Detectability and isolability before the LMI.

For a plant (1)-(3) the faults are judged from the transfer matrices ``G_yd(s)`` (from the
disturbances to decouple from, e.g. the track) and ``G_yf(s)`` to the measurements
(``u`` is known to the observer, so it does not matter). The classical conditions (Ding,
*Model-based Fault Diagnosis Techniques*, ch. 4; Gertler 1998), with normal ranks:

- fault ``j`` **reaches the sensors** when ``G_yf_j ≢ 0``; otherwise no residual responds to
  it: its estimate can only be ``r = 0``, so ``‖T_ef‖∞ >= 1`` whatever the design;
- fault ``j`` is **detectable** (decoupled from the disturbances) when
  ``rank [G_yd  G_yf_j] > rank G_yd``: some residual responds to it and not at all to ``d``;
  otherwise a disturbance can mimic the fault exactly and ``‖[T_ed T_ef]‖∞`` is bounded
  away from 0;
- the faults are **isolable** when ``rank [G_yd  G_yf] = rank G_yd + nf``: each can be told
  from the others and from ``d`` (this needs at least ``rank G_yd + nf`` sensors).

A set *cannot work* (the LMI is not worth solving) when a fault reaches no sensor, or the plant
is not stabilisable from ``u`` or not detectable from ``y`` (PBH), in which case synthesis
would refuse it; the reasons say which. Normal ranks are the ranks of ``G(s)`` at a few
fixed points of the complex plane away from the plant's poles (a rational matrix has its
normal rank at all but finitely many ``s``), rows and columns scaled to unit norm first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import InputError

#: Relative singular-value threshold of the normal-rank test (rows and columns at unit norm).
RANK_TOL = 1e-8
#: Evaluation points of the normal rank, in units of ``max(1, ‖A‖₂)``: irrational-looking
#: complex numbers in the right half-plane, off the real and imaginary axes.
RANK_POINTS = (0.3141 + 0.7183j, 0.5772 + 0.2718j, 1.4142 + 0.1732j)


@dataclass(frozen=True)
class FaultStructure:
    """What the sensors can see of one fault: ``reaches_sensors``, ``detectable``, why."""

    fault: str
    reaches_sensors: bool
    detectable: bool
    reason: str


@dataclass(frozen=True)
class Structure:
    """Structural verdict on a plant's sensor set for its faults.

    Attributes
    ----------
    faults
        One :class:`FaultStructure` per fault.
    isolable
        ``rank [G_yd G_yf] = rank G_yd + nf``.
    rank_yd, rank_ydf
        Normal ranks of ``G_yd`` and ``[G_yd G_yf]``.
    can_work
        No reason to refuse the design (see :attr:`reasons`).
    reasons
        Why the set cannot work (empty when ``can_work``).
    notes
        What it can do but imperfectly (faults not decoupled from ``d``, not isolable).
    """

    faults: tuple[FaultStructure, ...]
    isolable: bool
    rank_yd: int
    rank_ydf: int
    can_work: bool
    reasons: tuple[str, ...]
    notes: tuple[str, ...]

    def as_dict(self) -> dict:
        """A JSON-serialisable record."""
        return {
            "faults": [vars(f) for f in self.faults],
            "detectable": all(f.detectable for f in self.faults),
            "isolable": self.isolable,
            "rank_yd": self.rank_yd,
            "rank_ydf": self.rank_ydf,
            "can_work": self.can_work,
            "reasons": list(self.reasons),
            "notes": list(self.notes),
        }


def transfer_at(a, b, c, d, s: complex) -> np.ndarray:
    """``G(s) = C (sI - A)⁻¹ B + D`` at one complex ``s`` (not an eigenvalue of ``A``)."""
    n = a.shape[0]
    return c @ np.linalg.solve(s * np.eye(n) - a, b.astype(complex)) + d


def normal_rank(a, b, c, d, tol: float = RANK_TOL) -> int:
    """Normal rank of ``C (sI - A)⁻¹ B + D``: the largest rank at the :data:`RANK_POINTS`."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (a, b, c, d))
    if b.shape[1] == 0 or c.shape[0] == 0:
        return 0
    scale = max(1.0, float(np.linalg.norm(a, 2)))
    return max(_scaled_rank(transfer_at(a, b, c, d, p * scale), tol) for p in RANK_POINTS)


def _scaled_rank(g: np.ndarray, tol: float) -> int:
    """Rank of ``g`` after scaling its non-zero rows and columns to unit norm."""
    for axis in (1, 0):
        norms = np.linalg.norm(g, axis=axis, keepdims=True)
        g = np.divide(g, norms, out=np.zeros_like(g), where=norms > 0)
    sv = np.linalg.svd(g, compute_uv=False)
    return int(np.sum(sv > tol * sv[0])) if sv.size and sv[0] > 0 else 0


def reaches_outputs(a, bf_col, c, df_col, tol: float = 1e-12) -> bool:
    """``C (sI - A)⁻¹ bf + df ≢ 0``: ``df ≠ 0`` or a Markov parameter ``C Aᵏ bf ≠ 0``.

    ``Aᵏ bf`` is normalised at each power, and ``C v`` compared with ``tol ‖C‖₂``.
    """
    if np.any(np.asarray(df_col) != 0):
        return True
    v = np.asarray(bf_col, dtype=float)
    c_norm = float(np.linalg.norm(c, 2)) if c.size else 0.0
    for _ in range(a.shape[0]):
        size = float(np.linalg.norm(v))
        if size == 0.0 or c_norm == 0.0:
            return False
        v = v / size
        if np.linalg.norm(c @ v) > tol * c_norm:
            return True
        v = a @ v
    return False


def fault_structure(plant, disturbances: Sequence[int] | None = None) -> Structure:
    """Detectability and isolability of ``plant``'s faults from its sensors.

    Parameters
    ----------
    plant
        A :class:`~fdcontrol.Plant` with ``nf >= 1`` faults.
    disturbances
        Indices of the columns of ``d`` the faults must be told from (default: all). Sensor
        noise channels are usually left out: noise is attenuated, not decoupled.

    Raises
    ------
    InputError
        No faults, or a disturbance index out of range.
    """
    if plant.nf == 0:
        raise InputError("fault_structure: the plant has no faults (nf = 0)")
    cols = _columns(disturbances, plant.nd)
    a, c = plant.A, plant.C
    bd, dd = plant.Bd[:, cols], plant.Dd[:, cols]
    rank_yd = normal_rank(a, bd, c, dd)
    both = normal_rank(a, np.hstack([bd, plant.Bf]), c, np.hstack([dd, plant.Df]))
    faults = tuple(_one_fault(plant, j, bd, dd, rank_yd) for j in range(plant.nf))
    reasons = [f.reason for f in faults if not f.reaches_sensors]
    reasons += _pbh_reasons(plant)
    isolable = both == rank_yd + plant.nf
    notes = [f.reason for f in faults if f.reaches_sensors and not f.detectable]
    if not isolable and all(f.detectable for f in faults) and plant.nf > 1:
        notes.append(
            f"the faults are not isolable: rank [G_yd G_yf] = {both} < rank G_yd + nf = "
            f"{rank_yd + plant.nf} (needs at least that many independent sensors)"
        )
    return Structure(faults, isolable, rank_yd, both, not reasons, tuple(reasons), tuple(notes))


def _columns(disturbances, nd: int) -> list[int]:
    if disturbances is None:
        return list(range(nd))
    cols = [int(i) for i in disturbances]
    bad = [i for i in cols if not 0 <= i < nd]
    if bad:
        raise InputError(f"`disturbances` indices {bad} are out of range for nd = {nd}")
    return cols


def _one_fault(plant, j: int, bd, dd, rank_yd: int) -> FaultStructure:
    name = plant.fault_names[j]
    bf, df = plant.Bf[:, j : j + 1], plant.Df[:, j : j + 1]
    if not reaches_outputs(plant.A, bf[:, 0], plant.C, df[:, 0]):
        return FaultStructure(
            name,
            False,
            False,
            f"fault {name} acts on none of the sensors {list(plant.output_names)}: no "
            "residual responds to it, so ||T_ef|| >= 1",
        )
    rank = normal_rank(plant.A, np.hstack([bd, bf]), plant.C, np.hstack([dd, df]))
    if rank > rank_yd:
        return FaultStructure(name, True, True, f"fault {name} is detectable")
    return FaultStructure(
        name,
        True,
        False,
        f"fault {name} is not decoupled from the disturbances: rank [G_yd G_yf] = rank G_yd "
        f"= {rank_yd} with sensors {list(plant.output_names)}, so a disturbance can mimic it",
    )


def _pbh_reasons(plant) -> list[str]:
    reasons = []
    if not plant.is_stabilizable():
        reasons.append(f"not stabilisable from u: modes {plant.unstabilizable_modes()}")
    if not plant.is_detectable():
        reasons.append(
            f"not detectable from the sensors {list(plant.output_names)}: modes "
            f"{plant.undetectable_modes()}"
        )
    return reasons
