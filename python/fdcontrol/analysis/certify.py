"""Independent certification of a design: closed-loop stability and the H∞ norms of T_inf (9).

Nothing here uses the LMI: the closed loop is formed from the signal equations
(:func:`fdcontrol.systems.closed_loop.closed_loop`) and its norms are computed by the Hamiltonian
level-set method (:func:`fdcontrol.analysis.norms.hinf_peaks`: the Schur form of the loop's
``A`` once for the four blocks). A discrete-time plant (``dt`` set) and its discrete controller
are certified in discrete time only: the same interconnection (the signal equations hold at
each sample) and the discrete H∞ norm (:func:`fdcontrol.analysis.discrete_norms.dhinf_peaks`).

Stability is decided with the stated margin :func:`fdcontrol.analysis.norms.stability_margin`
(``100 ε ‖A_b‖_F``, ``A_b`` the loop's balanced ``A``): every pole must have ``Re λ < -margin``
(discrete time: ``|λ| < 1 - margin``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.analysis.discrete_norms import dhinf_peak, dhinf_peaks
from fdcontrol.analysis.norms import (
    HinfResult,
    hinf_peak,
    hinf_peaks,
    single_threaded_blas,
    stability_margin,
)
from fdcontrol.errors import NumericalError
from fdcontrol.runtime.controller import Controller
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant_types import PlantMatrices

#: ``certified`` requires ``gamma_verified (1 + uncertainty) <= gamma (1 + CERTIFY_RTOL)``.
CERTIFY_RTOL = 1e-3
#: ... and ``uncertainty <= CERTIFY_UNCERTAINTY``: the norms known to a tenth of the tolerance.
#: Beyond it the level-set search ran on evaluations too inaccurate to trust its claim that no
#: frequency exceeds the norm (the uncertainty is measured at the peak only).
CERTIFY_UNCERTAINTY = 1e-4


@dataclass(frozen=True)
class Certificate:
    """What the closed loop of a plant and a controller does, computed independently.

    Attributes
    ----------
    stable
        Every closed-loop pole has ``Re λ < -margin`` (discrete time: ``|z| < 1 - margin``),
        the pole's stated margin (module docstring).
    max_real_part
        Largest real part of the closed-loop poles (1/s); in discrete time that of the
        equivalent continuous poles, ``max log|z| / dt``.
    poles
        Closed-loop poles (rad/s; discrete time: the ``z``-plane poles, dimensionless).
    gamma_verified
        ``‖T_inf‖∞`` (``inf`` when unstable; discrete time: the discrete norm over the unit
        circle).
    peak_frequency
        Frequency (rad/s) of that peak.
    hinf_zd, hinf_zf, hinf_e
        ``‖T_zd‖∞``, ``‖T_zf‖∞`` and ``‖[T_ed T_ef]‖∞``.
    converged
        Every norm computation converged (otherwise they are only lower bounds).
    dt
        Sample time (s) of a discrete-time certificate; ``None`` in continuous time.
    uncertainty
        Largest :attr:`~fdcontrol.analysis.norms.HinfResult.uncertainty` of the four norms:
        the relative accuracy to which double precision determines them (``inf``: not at all).
    stability_margin
        The margin the poles had to clear (1/s; discrete time: in ``|z|``).
    """

    stable: bool
    max_real_part: float
    poles: np.ndarray
    gamma_verified: float
    peak_frequency: float
    hinf_zd: float
    hinf_zf: float
    hinf_e: float
    converged: bool
    dt: float | None = None
    uncertainty: float = 0.0
    stability_margin: float = 0.0

    def within(self, gamma: float, rtol: float = CERTIFY_RTOL) -> bool:
        """True when the loop is stable, the norms converged and are determined
        (``uncertainty <= CERTIFY_UNCERTAINTY``), and
        ``gamma_verified (1 + uncertainty) <= gamma (1 + rtol)``."""
        if not (self.stable and self.converged and self.uncertainty <= CERTIFY_UNCERTAINTY):
            return False
        return self.gamma_verified * (1.0 + self.uncertainty) <= gamma * (1.0 + rtol)


def _peak(a, b, c, d, dt: float | None = None) -> HinfResult:
    """:func:`hinf_peak` (``dt`` given: :func:`dhinf_peak`), with a norm that overflows float64
    an unconverged ``inf`` (a loop with such gains is never certified)."""
    try:
        return hinf_peak(a, b, c, d) if dt is None else dhinf_peak(a, b, c, d, dt=dt)
    except NumericalError:
        return HinfResult(np.inf, np.nan, 0, converged=False)


#: The blocks of ``T_inf`` (9) a certificate measures: the whole, ``T_zd``, ``T_zf`` and
#: ``[T_ed T_ef]``, as ``(outputs, inputs)`` of :meth:`fdcontrol.ClosedLoop.block`.
BLOCKS = (("ze", "df"), ("z", "d"), ("z", "f"), ("e", "df"))


def _peaks(loop, dt: float | None) -> list[HinfResult]:
    """:func:`_peak` of each of :data:`BLOCKS`, all blocks on one Schur form of the loop's
    ``A`` (:func:`hinf_peaks`; discrete time: one Cayley map, :func:`dhinf_peaks`), block by
    block should one fail."""
    blocks = [loop.block(out, inp) for out, inp in BLOCKS]
    try:
        if dt is None:
            return hinf_peaks(loop.A, [b[1:] for b in blocks])
        return dhinf_peaks(loop.A, [b[1:] for b in blocks], dt=dt)
    except NumericalError:
        pass  # the failing block alone becomes an unconverged inf below
    return [_peak(a, b, c, d, dt=dt) for a, b, c, d in blocks]


def _stable(poles: np.ndarray, margin: float, dt: float | None) -> bool:
    """Every pole inside the stated margin (module docstring)."""
    if poles.size == 0:
        return True
    distance = poles.real if dt is None else np.abs(poles) - 1.0
    return bool(np.max(distance) < -margin)


def certify(plant: PlantMatrices, controller: Controller) -> Certificate:
    """Certificate of the closed loop of ``plant`` (1)-(3) and ``controller`` (4).

    For a discrete plant (``plant.dt`` set) the controller's matrices are those of the
    discrete recursion (4) (a :class:`~fdcontrol.runtime.DiscreteController` must have the
    plant's ``dt``), and the certificate is the discrete one.

    Raises
    ------
    TimebaseError
        A discrete controller for a continuous plant, or one of another sample time.
    """
    with single_threaded_blas():
        loop = closed_loop(plant, controller)  # raises the TimebaseError
        return _certify(loop, loop.dt)


def _certify(loop, dt: float | None) -> Certificate:
    """:func:`certify` of the closed loop ``loop``."""
    poles = loop.poles()
    if dt is None:
        max_real = float(np.max(poles.real)) if poles.size else -np.inf
    else:
        radius = float(np.max(np.abs(poles))) if poles.size else 0.0
        max_real = np.log(radius) / dt if radius > 0 else -np.inf
    total, *blocks = _peaks(loop, dt)
    margin = stability_margin(loop.A)
    return Certificate(
        stable=_stable(poles, margin, dt),
        max_real_part=max_real,
        poles=poles,
        gamma_verified=total.norm,
        peak_frequency=total.frequency,
        hinf_zd=blocks[0].norm,
        hinf_zf=blocks[1].norm,
        hinf_e=blocks[2].norm,
        converged=total.converged and all(b.converged for b in blocks),
        dt=dt,
        uncertainty=max(r.uncertainty for r in (total, *blocks)),
        stability_margin=margin,
    )
