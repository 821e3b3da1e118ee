"""Closed-loop pole regions: what :func:`~fdcontrol.synthesis.synthesize` can ask of the poles.

A :class:`PoleRegion` is the intersection of the regions whose parameter is set, each an
LMI region of Chilali & Gahinet (IEEE TAC 41(3), 1996) in the variables of LMI (12). In
discrete time the regions are of the poles ``z`` (``radius``, and ``alpha`` as
``|z| <= e^{-alpha dt}``: :func:`disc_radius`) or of the delta poles ``δ = (z - 1)/dt``
(``rho``, ``min_damping``); a discrete problem solved in Tustin form imposes them as discs
in ``s`` (:func:`tustin_discs`, :func:`tustin_region`; :mod:`fdcontrol.synthesis.time_base`
has the map).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoleRegion:
    """Closed-loop pole region, the intersection of the regions whose parameter is set.

    Attributes
    ----------
    alpha
        Minimum decay rate (1/s): ``Re λ <= -alpha``.
    rho
        Maximum pole magnitude (rad/s): ``|λ| <= rho``.
    min_damping
        Minimum damping ratio ``ζ`` in (0, 1]: ``|Im λ| <= tan(acos ζ) |Re λ|``, ``Re λ < 0``.
    radius
        Discrete time only: ``|z| <= radius`` (in (0, 1]); with ``alpha`` the disc of radius
        ``min(radius, e^{-alpha dt})``.
    discs
        Continuous time: discs ``(β, R)``, ``|λ + β + R| <= R`` (radius ``R``, rightmost point
        ``-β``): the discrete regions in the Tustin form
        (:func:`fdcontrol.synthesis.time_base.tustin_discs`).
    """

    alpha: float | None = None
    rho: float | None = None
    min_damping: float | None = None
    radius: float | None = None
    discs: tuple[tuple[float, float], ...] = ()

    def is_empty_constraint(self) -> bool:
        """True when no region is requested."""
        return (
            self.alpha is None
            and self.rho is None
            and self.min_damping is None
            and self.radius is None
            and not self.discs
        )


def disc_radius(alpha: float | None, radius: float | None, dt: float) -> float | None:
    """Radius of the closed-loop pole disc: ``|z| <= radius`` and a decay rate ``alpha``
    (1/s), ``|z| <= e^{-alpha dt}``; the smaller, or ``None`` when neither is asked."""
    bounds = [r for r in (radius, None if alpha is None else float(np.exp(-alpha * dt))) if r]
    return min(bounds) if bounds else None


def tustin_discs(region, dt: float) -> tuple[tuple[float, float], ...]:
    """The discrete ``alpha``/``radius`` and ``rho`` regions as discs ``(β, R)`` in ``s``:
    radius ``R``, rightmost point ``-β`` (centre ``-(β + R)``); see the module docstring."""
    discs = []
    r = disc_radius(region.alpha, region.radius, dt)
    if r is not None and r < 1.0:
        c = (1.0 + r * r) / (1.0 - r * r)
        root = np.sqrt((c - 1.0) * (c + 1.0))
        discs.append(((2.0 / dt) / (c + root), (2.0 / dt) * root))
    if region.rho is not None:
        rho = float(region.rho)
        a = 1.0 - (rho * dt) ** 2 / 4.0
        q = rho * rho * dt / (2.0 * a)
        big = np.sqrt(q * q + rho * rho / a)
        discs.append((q - big, big))
    return tuple(discs)


#: Largest relative tightening of the decay bound accepted when the ``alpha``/``radius``
#: disc is replaced by a half-plane (:func:`tustin_region`).
HALF_PLANE_RTOL = 1e-2


def tustin_region(region, dt: float) -> dict:
    """The keywords of the continuous :class:`~fdcontrol.synthesis.lmi.PoleRegion` imposing the
    discrete ``region`` in Tustin form: ``discs`` from :func:`tustin_discs`, except that with
    ``rho`` the ``alpha``/``radius`` disc ``(β, R)`` (radius ``~2/(α dt²)``, a 40 x 40 LMI
    for the paper plant, nearly block diagonal and slow to solve) becomes the half-plane
    ``Re s <= -β''`` (20 x 20), ``β'' = β + R_ρ²/(R + √(R² - R_ρ²))``: inside the ``rho``
    disc (radius ``R_ρ``, so ``|Im s| <= R_ρ``) that half-plane lies within the disc, so the
    poles are still in the region asked for, which is tightened by ``β'' - β`` (1/s, 2.5e-4
    for α = 0.1, ρ = 100 at 1 kHz). Used only when that is at most :data:`HALF_PLANE_RTOL`
    of ``β`` and the ``rho`` disc lies within ``R`` of the line."""
    discs = tustin_discs(region, dt)
    if region.rho is None or len(discs) < 2:
        return {"discs": discs}
    (beta, big), (beta_r, big_r) = discs
    tighter = big_r * big_r / (big + np.sqrt((big - big_r) * (big + big_r)))
    if tighter <= HALF_PLANE_RTOL * beta and beta_r + 2 * big_r - beta <= big:
        return {"alpha": beta + tighter, "discs": discs[1:]}
    return {"discs": discs}
