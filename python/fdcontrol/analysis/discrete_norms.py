"""The H∞ norm of a discrete-time system, by the bilinear (Cayley) map to continuous time.

For ``G(z) = C (zI - A)^{-1} B + D`` the norm is ``sup_θ σ̄(G(e^{jθ}))``, ``θ`` in radians per
sample (``ω = θ / dt`` rad/s). The Cayley map ``z = (1 + s) / (1 - s)`` takes the imaginary
axis onto the unit circle (``s = jν`` ↦ ``θ = 2 atan ν``) and the open left half-plane onto the
open unit disc, so with ``M = (I + A)^{-1}``

.. math::

    A_c = M (A - I), \\quad B_c = \\sqrt 2 M B, \\quad C_c = \\sqrt 2 C M, \\quad
    D_c = D - C M B

is a continuous-time system with ``G_c(jν) = G(e^{jθ})`` for every ``ν``: the same peak, the
same stability. Its norm is computed by the level-set method of :mod:`fdcontrol.analysis.norms`,
and the peak is checked by evaluating ``G`` on the unit circle directly. When ``A`` has an
eigenvalue near ``-1`` (``I + A`` ill-conditioned), the map is applied to ``G(-z)``, the system
``(-A, B, -C, D)``, whose frequency response is that of ``G`` turned by ``π``.

Several systems on one ``A`` (the blocks of a closed loop, :func:`dhinf_peaks`) share the
spectral radius, the choice of side, the factors of ``I ± A`` and ``A_c``: they are computed
once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

from fdcontrol.analysis.norms import HinfResult, _check_system, hinf_peaks
from fdcontrol.errors import ParameterError


def spectral_radius(A) -> float:
    """Largest eigenvalue magnitude of ``A`` (0 for an empty matrix)."""
    A = np.asarray(A, dtype=float)
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def is_schur_stable(A, margin: float = 0.0) -> bool:
    """True when every eigenvalue of ``A`` has ``|λ| < 1 - margin`` (discrete time)."""
    return spectral_radius(A) < 1.0 - margin


def dfreqresp(A, B, C, D, theta) -> np.ndarray:
    """``G(e^{jθ})`` at the angles ``theta`` (rad/sample), shape ``(len, p, m)``."""
    A, B, C, D = _check_system(A, B, C, D)
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    n = A.shape[0]
    out = np.empty((theta.size, C.shape[0], B.shape[1]), dtype=complex)
    for i, t in enumerate(theta):
        out[i] = D if n == 0 else C @ np.linalg.solve(np.exp(1j * t) * np.eye(n) - A, B) + D
    return out


class _CayleyMap:
    """The map of the module docstring for ``G(sign · z)`` on one ``A``: ``I + sign·A``
    factored and ``A_c`` formed once, then :meth:`apply` for each ``(B, C, D)``."""

    def __init__(self, A: np.ndarray, sign: float, cond: float | None = None) -> None:
        n = A.shape[0]
        ident = np.eye(n)
        a = sign * A
        plus = ident + a
        if n and (np.linalg.cond(plus) if cond is None else cond) * np.finfo(float).eps > 1e-3:
            raise ParameterError(
                "`A` has an eigenvalue at -1: the Cayley map z = (1+s)/(1-s) fails"
            )
        self.sign = sign
        self.factors = scipy.linalg.lu_factor(plus) if n else None
        self.a_c = self._solve(a - ident)

    def _solve(self, rhs: np.ndarray, trans: int = 0) -> np.ndarray:
        """``(I + sign·A)⁻¹ rhs`` (``trans = 1``: with the transpose)."""
        if self.factors is None:
            return np.zeros_like(rhs)
        return scipy.linalg.lu_solve(self.factors, rhs, trans=trans)

    def apply(self, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(A_c, B_c, C_c, D_c)`` of ``(sign·A, B, sign·C, D)``."""
        c = self.sign * C
        mb = self._solve(B)
        c_m = self._solve(c.T, trans=1).T
        return self.a_c, np.sqrt(2.0) * mb, np.sqrt(2.0) * c_m, D - c @ mb


def bilinear_to_continuous(A, B, C, D) -> tuple[np.ndarray, ...]:
    """``(A_c, B_c, C_c, D_c)`` with ``G_c(s) = G((1 + s) / (1 - s))`` (module docstring).

    Raises
    ------
    ParameterError
        ``A`` has an eigenvalue at ``-1`` (``I + A`` singular to working precision).
    """
    A, B, C, D = _check_system(A, B, C, D)
    return _CayleyMap(A, 1.0).apply(B, C, D)


def dhinf_norm(A, B, C, D, *, rtol: float = 1e-9) -> float:
    """H∞ norm ``sup_θ σ̄(C (e^{jθ} I - A)^{-1} B + D)`` of a discrete-time system.

    ``inf`` when ``A`` has an eigenvalue with ``|λ| >= 1``. See :func:`dhinf_peak`.
    """
    return dhinf_peak(A, B, C, D, rtol=rtol).norm


def dhinf_peak(A, B, C, D, *, dt: float | None = None, rtol: float = 1e-9) -> HinfResult:
    """Discrete H∞ norm and a peak frequency (module docstring).

    Parameters
    ----------
    A, B, C, D
        State-space matrices of ``x[k+1] = A x[k] + B w[k]``, ``v[k] = C x[k] + D w[k]``.
    dt
        Sample time (s): the peak frequency is returned in rad/s; ``None``: in rad/sample.
    rtol
        Relative accuracy, as for :func:`fdcontrol.analysis.norms.hinf_peak`.

    Returns
    -------
    HinfResult
        ``norm`` (``inf`` when unstable), ``frequency`` of the peak in ``[0, π/dt]`` (``nan``
        when unstable), iterations and convergence of the level-set iteration.
    """
    return dhinf_peaks(A, [(B, C, D)], dt=dt, rtol=rtol)[0]


def dhinf_peaks(
    A, blocks: Sequence[tuple], *, dt: float | None = None, rtol: float = 1e-9
) -> list[HinfResult]:
    """:func:`dhinf_peak` of each system ``(A, B, C, D)`` for ``(B, C, D)`` in ``blocks``,
    with the spectral radius of ``A`` and its Cayley map computed once for all of them."""
    checked = _balanced([_check_system(A, B, C, D) for B, C, D in blocks])
    if dt is not None and not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
        raise ParameterError(f"`dt` = {dt!r} is invalid: need a finite number > 0 (s)")
    scale = 1.0 if dt is None else float(dt)
    trivial = [A.shape[0] == 0 or B.shape[1] == 0 or C.shape[0] == 0 for A, B, C, D in checked]
    cayley = None if all(trivial) else _map_of_stable(checked[0][0])
    mapped = []
    if cayley is not None:
        kept = [c for c, static in zip(checked, trivial, strict=True) if not static]
        mapped = [cayley.apply(B, C, D) for _, B, C, D in kept]
    peaks = iter(hinf_peaks(mapped[0][0], [m[1:] for m in mapped], rtol=rtol) if mapped else [])
    results = []
    for (A, B, C, D), static in zip(checked, trivial, strict=True):
        if static:
            results.append(HinfResult(float(np.linalg.norm(D, 2)) if D.size else 0.0, 0.0, 0))
        elif cayley is None:
            results.append(HinfResult(np.inf, np.nan, 0))
        else:
            results.append(_checked_on_circle(cayley, A, B, C, D, next(peaks), scale))
    return results


def _balanced(systems: list[tuple[np.ndarray, ...]]) -> list[tuple[np.ndarray, ...]]:
    """The systems (one ``A``) with the state diagonally balanced (``scipy.linalg.
    matrix_balance``, powers of two: exact). The norms are unchanged; the Cayley map's
    ``cond(I ± A)`` no longer depends on the units of the states."""
    A = systems[0][0]
    if A.shape[0] == 0:
        return systems
    a, T = scipy.linalg.matrix_balance(A, permute=False)
    t = np.diag(T)
    return [(a, B / t[:, None], C * t[None, :], D) for _, B, C, D in systems]


def _map_of_stable(A: np.ndarray) -> _CayleyMap | None:
    """The Cayley map of ``A`` on the better-conditioned side, ``None`` when ``A`` is not
    Schur stable. ``G(-z)`` when ``I - A`` is better conditioned than ``I + A``: the map
    fails only at ``z = -1``."""
    if spectral_radius(A) >= 1.0:
        return None
    ident = np.eye(A.shape[0])
    minus, plus = np.linalg.cond(ident - A), np.linalg.cond(ident + A)
    return _CayleyMap(A, -1.0, minus) if minus < plus else _CayleyMap(A, 1.0, plus)


def _checked_on_circle(
    cayley: _CayleyMap, A, B, C, D, result: HinfResult, scale: float
) -> HinfResult:
    """The continuous peak ``result`` of the mapped system, its frequency mapped back and
    checked on the unit circle."""
    theta = 2.0 * np.arctan(result.frequency) if np.isfinite(result.frequency) else np.pi
    if cayley.sign < 0:
        theta = np.pi - theta  # z ↦ -z turns the circle by π; σ̄ is even in θ
    direct = float(np.linalg.norm(dfreqresp(A, B, C, D, theta)[0], 2))
    norm = max(result.norm, direct)
    return HinfResult(
        norm, float(theta) / scale, result.iterations, result.converged, result.uncertainty
    )
