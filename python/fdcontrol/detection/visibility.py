"""Does the residual of a designed loop see each fault? Per-fault verdicts from ``T_inf`` (9).

A design can be certified (``‖T_inf‖∞ <= γ``) and still be useless for diagnosis: the residual
``r`` of eq. (4) may not respond to a fault at the frequencies where faults live (a sensor
bias at DC), so the estimation error ``e = r - f`` of eq. (7) is the fault itself there. For
the closed loop of a plant (1)-(3) and a controller (4), fault ``j`` is **seen** when both

- ``‖T_e,f_j‖∞ < 1`` (column ``j`` of ``T_ef``): the error is smaller than the fault at
  every frequency. The residual ``r = 0`` has ``T_ef = -I``, norm exactly 1, so a norm
  ``>= 1`` is no better than no residual at some frequency (for a fault that reaches the
  sensors only through the dynamics, ``Df_j = 0``, ``T_ef(∞) = -e_j`` and the norm is
  ``>= 1`` by construction: report the band gain instead);
- the residual's gain to the fault ``g_j(ω) = ‖T_r,f_j(jω)‖₂`` (``T_rf = T_ef + I``, since
  ``r = e + f``; dimensionless, the residual being in the fault's units) is at least
  ``floor`` at DC (``s = 0``; ``z = 1`` for a discrete loop) and at every frequency of
  ``band`` (rad/s, checked on a log grid of :data:`BAND_POINTS`). ``g_j(0)`` is the
  residual's steady response to a unit bias: ``g_j(0) = 0.054`` means a 0.05 m bias gives
  a residual mean of 0.0027 m.

:func:`fault_visibility` gives one :class:`FaultVisibility` per fault; its ``reason`` is a
sentence for a design summary. The structural question, whether *any* residual can see a
fault at a frequency, is :func:`fdcontrol.detection.structure.fault_structure`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.analysis.discrete_norms import dfreqresp, dhinf_peak
from fdcontrol.analysis.norms import freqresp, hinf_peak
from fdcontrol.errors import NumericalError, ParameterError
from fdcontrol.systems.closed_loop import closed_loop

#: Default smallest residual gain to a fault (dimensionless, residual per unit of fault) at DC
#: and in the band for the fault to count as seen: a residual carrying less than a tenth of a
#: bias is lost in any realistic noise.
DETECTION_FLOOR = 0.1
#: Frequencies of the log grid over ``band``.
BAND_POINTS = 200


@dataclass(frozen=True)
class FaultVisibility:
    """Whether the residual of a closed loop sees one fault (module docstring).

    Attributes
    ----------
    fault
        The fault's name.
    seen
        ``hinf_ef < 1`` and ``dc_gain >= floor`` and ``band_gain >= floor``.
    hinf_ef
        ``‖T_e,f_j‖∞`` (``inf`` for an unstable loop).
    dc_gain
        ``‖T_r,f_j(0)‖₂`` (``nan`` for an unstable loop).
    band_gain
        Smallest ``‖T_r,f_j(jω)‖₂`` over the band's grid (``nan`` without a band).
    floor
        The floor the gains were compared with.
    band
        ``(low, high)`` (rad/s), or ``None``.
    reason
        A sentence: the numbers, and what failed.
    """

    fault: str
    seen: bool
    hinf_ef: float
    dc_gain: float
    band_gain: float
    floor: float
    band: tuple[float, float] | None
    reason: str


def fault_visibility(
    plant,
    controller,
    *,
    floor: float = DETECTION_FLOOR,
    band: tuple[float, float] | None = None,
) -> tuple[FaultVisibility, ...]:
    """Per fault of ``plant``, whether the residual of ``controller`` sees it (module
    docstring).

    Parameters
    ----------
    plant, controller
        As for :func:`fdcontrol.closed_loop` (continuous, or discrete: the gains are then at
        ``z = e^{jω dt}``).
    floor
        Smallest residual gain to a fault at DC and in the band (dimensionless, > 0).
    band
        ``(low, high)`` with ``0 < low <= high`` (rad/s; at most the Nyquist frequency
        ``π/dt`` for a discrete loop): the frequencies, besides DC, at which the residual
        must see the faults; ``None``: DC only.

    Raises
    ------
    ParameterError
        ``floor`` not finite and > 0, or a ``band`` outside its domain.
    InputError, ShapeError, TimebaseError, SingularMatrixError
        Those of :func:`fdcontrol.closed_loop`.
    """
    if not (isinstance(floor, int | float) and np.isfinite(floor) and floor > 0):
        raise ParameterError(f"`floor` = {floor!r} must be a finite number > 0")
    loop = closed_loop(plant, controller)
    omega = _band_grid(band, loop.dt)
    names = tuple(getattr(plant, "fault_names", [f"f{j + 1}" for j in range(loop.nf)]))
    a, b, c, d = loop.block("e", "f")
    stable = _stable(a, loop.dt)
    out = []
    for j, name in enumerate(names):
        column = (a, b[:, [j]], c, d[:, [j]])
        if not stable:
            reason = f"fault {name}: NOT seen by the residual: the closed loop is unstable"
            out.append(FaultVisibility(name, False, np.inf, np.nan, np.nan, floor, band, reason))
            continue
        hinf = _hinf(*column, loop.dt)
        dc = float(_gains(*column, np.zeros(1), loop.dt, j)[0])
        in_band = float(np.min(_gains(*column, omega, loop.dt, j))) if omega.size else np.nan
        out.append(_verdict(name, hinf, dc, in_band, floor, band))
    return tuple(out)


def _band_grid(band, dt: float | None) -> np.ndarray:
    """The log grid over ``band`` (rad/s), empty for ``None``."""
    if band is None:
        return np.zeros(0)
    try:
        low, high = (float(v) for v in band)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"`band` must be (low, high) in rad/s; got {band!r}") from exc
    nyquist = np.inf if dt is None else np.pi / dt
    if not (0.0 < low <= high <= nyquist):
        limit = "" if dt is None else f" <= π/dt = {nyquist:.6g}"
        raise ParameterError(f"`band` = {band!r} must satisfy 0 < low <= high{limit} (rad/s)")
    return np.geomspace(low, high, BAND_POINTS)


def _stable(a: np.ndarray, dt: float | None) -> bool:
    poles = np.linalg.eigvals(a) if a.size else np.zeros(0)
    if dt is None:
        return bool(np.all(poles.real < 0))
    return bool(np.all(np.abs(poles) < 1.0))


def _hinf(a, b, c, d, dt: float | None) -> float:
    try:
        peak = hinf_peak(a, b, c, d) if dt is None else dhinf_peak(a, b, c, d, dt=dt)
    except NumericalError:
        return np.inf
    return float(peak.norm)


def _gains(a, b, c, d, omega: np.ndarray, dt: float | None, j: int) -> np.ndarray:
    """``‖T_r,f_j‖₂ = ‖T_e,f_j + e_j‖₂`` at the frequencies ``omega`` (rad/s)."""
    response = freqresp(a, b, c, d, omega) if dt is None else dfreqresp(a, b, c, d, omega * dt)
    response[:, j, 0] += 1.0
    return np.linalg.norm(response[:, :, 0], axis=1)


def _verdict(name, hinf, dc, in_band, floor, band) -> FaultVisibility:
    failed = []
    if not hinf < 1.0:
        failed.append(
            f"||T_ef||∞ = {hinf:.4g} >= 1 (the error e = r - f exceeds the fault at some "
            "frequency: no better than r = 0 there)"
        )
    if not dc >= floor:
        failed.append(
            f"the residual's DC gain to it is {dc:.3g} < {floor:g} (a constant fault of 1 "
            f"gives a residual mean of {dc:.3g})"
        )
    where = "" if band is None else f", at least {in_band:.3g} in {band[0]:g}-{band[1]:g} rad/s"
    if band is not None and not in_band >= floor:
        failed.append(
            f"the residual's gain to it falls to {in_band:.3g} < {floor:g} in the band "
            f"{band[0]:g}-{band[1]:g} rad/s"
        )
    if failed:
        reason = f"fault {name}: NOT seen by the residual: " + "; ".join(failed)
    else:
        reason = (
            f"fault {name}: seen (||T_ef||∞ = {hinf:.4g} < 1, residual gain {dc:.3g} at DC{where})"
        )
    return FaultVisibility(name, not failed, hinf, dc, in_band, floor, band, reason)
