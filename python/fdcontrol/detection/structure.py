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

**The frequencies that matter.** A normal rank misses the finitely many points where the rank
drops, and a drop on the frequency axis decides diagnosis: a fault ``j`` is *blind at* ``s₀``
when ``rank P_dj(s₀) = rank P_d(s₀)`` for the Rosenbrock system matrices

.. math::

    P_d(s) = \\begin{bmatrix} A - sI & B_d \\\\ C & D_d \\end{bmatrix}, \\quad
    P_{dj}(s) = \\begin{bmatrix} A - sI & B_d & b_{f,j} \\\\ C & D_d & d_{f,j} \\end{bmatrix},

i.e. some ``x₀, d₀`` give ``(A - s₀I) x₀ + Bd d₀ + bf = 0`` and ``C x₀ + Dd d₀ + df = 0``: the
fault ``e^{s₀t}`` is masked exactly by the disturbance ``d₀ e^{s₀t}`` and the state ``x₀ e^{s₀t}``
(poles of the plant at ``s₀`` included, e.g. a rigid-body mode at ``s = 0``), and every
residual decoupled from ``d`` is blind to it there. :func:`fault_structure` tests **DC**
(``s = 0``; ``z = 1`` for a discrete plant), where biases and drifts live, directly, and
**every other frequency** ``ω`` through the invariant zeros of ``P_dj`` (the only points where
its rank can drop: :func:`axis_zeros`) that lie on the imaginary axis (the unit circle), within
``band`` when one is given. A detectable fault blind at DC or in the band is reported as not
detectable, with the frequencies (:attr:`FaultStructure.blind_frequencies`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fdcontrol.errors import InputError

#: Relative singular-value threshold of the normal-rank test (rows and columns at unit norm).
RANK_TOL = 1e-8
#: Evaluation points of the normal rank, in units of ``max(1, ‖A‖₂)``: irrational-looking
#: complex numbers in the right half-plane, off the real and imaginary axes.
RANK_POINTS = (0.3141 + 0.7183j, 0.5772 + 0.2718j, 1.4142 + 0.1732j)
#: An invariant zero ``s₀`` counts as on the frequency axis when ``|Re s₀| <= AXIS_TOL
#: max(1, |s₀|)`` (discrete: ``||z₀| - 1| <= AXIS_TOL``).
AXIS_TOL = 1e-7


@dataclass(frozen=True)
class FaultStructure:
    """What the sensors can see of one fault: ``reaches_sensors``, ``detectable``, why.

    ``blind_frequencies`` (rad/s, ascending, ``0.0`` for DC) are the frequencies at which the
    fault is masked exactly by the disturbances and the plant's motion (module docstring); a
    fault with any is not ``detectable``.
    """

    fault: str
    reaches_sensors: bool
    detectable: bool
    reason: str
    blind_frequencies: tuple[float, ...] = ()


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
            "faults": [
                {**vars(f), "blind_frequencies": list(f.blind_frequencies)} for f in self.faults
            ],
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


def system_matrix_rank(a, b, c, d, s: complex, tol: float = RANK_TOL) -> int:
    """Rank of the Rosenbrock matrix ``[[A - sI, B], [C, D]]`` at one ``s`` (any ``s``, poles
    of ``A`` included), rows and columns scaled to unit norm first."""
    n = a.shape[0]
    pencil = np.block([[a - s * np.eye(n), b], [c, d]]).astype(complex)
    return _scaled_rank(pencil, tol) if pencil.size else 0


def axis_zeros(a, b, c, d, dt: float | None = None, tol: float = RANK_TOL) -> np.ndarray:
    """Frequencies ``ω >= 0`` (rad/s, ascending) of the invariant zeros of ``[[A - sI, B],
    [C, D]]`` on the imaginary axis (``dt`` set: on the unit circle, ``ω = arg z / dt``).

    The zeros are the finite eigenvalues of the square pencil ``L (M - sE) R`` (``M`` the
    matrix at ``s = 0``, ``E = diag(I, 0)``, ``L``, ``R`` fixed random orthonormal projections
    onto its normal rank), which holds every zero and some spurious values; a candidate is kept
    when the rank of the system matrix drops there (:func:`system_matrix_rank`).
    """
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    scale = max(1.0, float(np.linalg.norm(a, 2))) if n else 1.0
    rank = max(system_matrix_rank(a, b, c, d, pt * scale, tol) for pt in RANK_POINTS)
    if n == 0 or rank == 0:
        return np.zeros(0)
    rng = np.random.default_rng(20240530)  # fixed: the result must not vary between calls
    left = np.linalg.qr(rng.standard_normal((n + p, rank)))[0].T
    right = np.linalg.qr(rng.standard_normal((n + m, rank)))[0]
    matrix = np.block([[a, b], [c, d]])
    shift = np.zeros((n + p, n + m))
    shift[:n, :n] = np.eye(n)
    with np.errstate(all="ignore"):
        candidates = scipy.linalg.eigvals(left @ matrix @ right, left @ shift @ right)
    candidates = candidates[np.isfinite(candidates) & (np.abs(candidates) < 1e8 * scale)]
    found = []
    for s0 in candidates:
        if dt is None:
            on_axis = abs(s0.real) <= AXIS_TOL * max(1.0, abs(s0))
            point, omega = 1j * s0.imag, abs(s0.imag)
        else:
            on_axis = abs(abs(s0) - 1.0) <= AXIS_TOL
            point = np.exp(1j * np.angle(s0))
            omega = abs(np.angle(s0)) / dt
        if on_axis and system_matrix_rank(a, b, c, d, point, tol) < rank:
            found.append(float(omega))
    return np.unique(np.round(found, 12)) if found else np.zeros(0)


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


def fault_structure(
    plant,
    disturbances: Sequence[int] | None = None,
    band: tuple[float, float] | None = None,
) -> Structure:
    """Detectability and isolability of ``plant``'s faults from its sensors.

    A fault is detectable when it is decoupled from the disturbances generically (normal
    rank) *and* at DC *and* at every frequency of ``band`` (module docstring, "The
    frequencies that matter").

    Parameters
    ----------
    plant
        A :class:`~fdcontrol.Plant` with ``nf >= 1`` faults (continuous, or discrete: DC is
        then ``z = 1`` and the frequencies are those of the unit circle).
    disturbances
        Indices of the columns of ``d`` the faults must be told from (default: all). Sensor
        noise channels are usually left out: noise is attenuated, not decoupled.
    band
        ``(low, high)`` (rad/s): the frequencies besides DC at which a fault must be visible;
        default every frequency (``(0, inf)``; up to Nyquist ``π/dt`` for a discrete plant).
        DC is always tested.

    Raises
    ------
    InputError
        No faults, a disturbance index out of range, or a ``band`` that is not
        ``0 <= low <= high``.
    """
    if plant.nf == 0:
        raise InputError("fault_structure: the plant has no faults (nf = 0)")
    cols = _columns(disturbances, plant.nd)
    band = _band(band)
    a, c = plant.A, plant.C
    bd, dd = plant.Bd[:, cols], plant.Dd[:, cols]
    rank_yd = normal_rank(a, bd, c, dd)
    both = normal_rank(a, np.hstack([bd, plant.Bf]), c, np.hstack([dd, plant.Df]))
    faults = tuple(_one_fault(plant, j, bd, dd, rank_yd, band) for j in range(plant.nf))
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


def _band(band) -> tuple[float, float]:
    """``(low, high)`` rad/s with ``0 <= low <= high`` (``None``: every frequency)."""
    if band is None:
        return (0.0, np.inf)
    try:
        low, high = (float(v) for v in band)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`band` must be (low, high) in rad/s; got {band!r}") from exc
    if not (0.0 <= low <= high) or np.isnan(high):
        raise InputError(f"`band` = {band!r} must satisfy 0 <= low <= high (rad/s)")
    return (low, high)


def blind_frequencies(plant, j: int, bd, dd, band=(0.0, np.inf)) -> tuple[float, ...]:
    """Frequencies (rad/s; ``0.0`` is DC) at which fault ``j`` of ``plant`` is masked by the
    disturbance columns ``bd, dd`` and the plant's motion: DC (``s = 0``, or ``z = 1``) always,
    the other zeros of the system matrix on the axis (:func:`axis_zeros`) within ``band``.
    ``bd``, ``dd`` may have no columns (no disturbance: the fault's own transmission zeros)."""
    a, c, dt = plant.A, plant.C, plant.dt
    bf, df = plant.Bf[:, j : j + 1], plant.Df[:, j : j + 1]
    b_both, d_both = np.hstack([bd, bf]), np.hstack([dd, df])
    dc = 0.0 if dt is None else 1.0
    blind = []
    if system_matrix_rank(a, b_both, c, d_both, dc) == system_matrix_rank(a, bd, c, dd, dc):
        blind.append(0.0)
    for omega in axis_zeros(a, b_both, c, d_both, dt):
        point = 1j * omega if dt is None else np.exp(1j * omega * dt)
        if omega > 0 and band[0] <= omega <= band[1]:
            masked = system_matrix_rank(a, b_both, c, d_both, point)
            if masked == system_matrix_rank(a, bd, c, dd, point):
                blind.append(float(omega))
    return tuple(blind)


def _one_fault(plant, j: int, bd, dd, rank_yd: int, band) -> FaultStructure:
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
        blind = blind_frequencies(plant, j, bd, dd, band)
        if not blind:
            return FaultStructure(name, True, True, f"fault {name} is detectable")
        return FaultStructure(name, True, False, _blind_reason(plant, name, blind), blind)
    return FaultStructure(
        name,
        True,
        False,
        f"fault {name} is not decoupled from the disturbances: rank [G_yd G_yf] = rank G_yd "
        f"= {rank_yd} with sensors {list(plant.output_names)}, so a disturbance can mimic it",
    )


def _blind_reason(plant, name: str, blind: tuple[float, ...]) -> str:
    """Why a generically detectable fault is not: where it is masked, and what that means."""
    where = []
    if blind[0] == 0.0:
        where.append("DC (s = 0)" if plant.dt is None else "DC (z = 1)")
    where += [f"{w:.6g} rad/s" for w in blind if w > 0.0]
    dc = (
        " (a constant bias or a slow drift gives readings that a constant disturbance and a "
        "state offset give too)"
        if blind[0] == 0.0
        else ""
    )
    return (
        f"fault {name} is invisible at {', '.join(where)} with sensors "
        f"{list(plant.output_names)}: the disturbances and the plant's motion mask it exactly "
        f"there{dc}, so a residual that rejects d cannot respond to it at that frequency"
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
