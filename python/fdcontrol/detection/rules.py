"""Design rules for the CUSUM residual evaluator: thresholds from false-alarm targets.

The runtime (:class:`fdcontrol.runtime.Cusum`) runs the two-sided Page CUSUM on the
standardised residual ``s = (r - mu0) / sigma`` with drift ``k`` and threshold ``h``. For
independent unit Gaussian ``s``, Siegmund's approximation of the one-sided in-control average
run length (D. Siegmund, *Sequential Analysis*, Springer 1985, eq. (2.56)) is

    ARL₁(k, h) ≈ (exp(2 k b) - 2 k b - 1) / (2 k²),   b = h + 1.166,

and the two-sided scheme, alarming when either side does, has ``1/ARL = 2/ARL₁``.
A residual sampled much faster than it decorrelates is not independent from sample to sample
(:func:`correlation_time` measures by how much), so the approximation holds for samples
spaced by more than the correlation time, or when ``k`` is many ``sigma``.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize

from fdcontrol._arrays import as_matrix
from fdcontrol.errors import ParameterError, ShapeError

#: Siegmund's correction of the threshold for the overshoot of a Gaussian random walk.
SIEGMUND_OVERSHOOT = 1.166


def _check(name: str, value: float, low: float, inclusive: bool) -> None:
    ok = np.isfinite(value) and (value >= low if inclusive else value > low)
    if not ok:
        relation = ">=" if inclusive else ">"
        raise ParameterError(f"`{name}` = {value} is invalid: need finite {relation} {low}")


def arl0_two_sided(k: float, h: float) -> float:
    """In-control average run length (samples) of the two-sided CUSUM, Siegmund's approximation."""
    _check("k", k, 0.0, inclusive=False)
    _check("h", h, 0.0, inclusive=False)
    b = h + SIEGMUND_OVERSHOOT
    one_sided = (np.expm1(2 * k * b) - 2 * k * b) / (2 * k**2)
    return float(one_sided / 2)


def threshold_for_arl0(k: float, arl0: float) -> float:
    """Threshold ``h`` at which the two-sided CUSUM with drift ``k`` has in-control ARL ``arl0``.

    ``arl0`` is in samples of the CUSUM's input.
    """
    _check("k", k, 0.0, inclusive=False)
    _check("arl0", arl0, 1.0, inclusive=False)
    if arl0_two_sided(k, 1e-9) >= arl0:
        raise ParameterError(f"`arl0` = {arl0} is below what any threshold gives with k = {k}")
    upper = 1.0
    while arl0_two_sided(k, upper) < arl0:
        upper *= 2
    return float(scipy.optimize.brentq(lambda h: arl0_two_sided(k, h) - arl0, 1e-9, upper))


def correlation_time(r: np.ndarray, *, max_lag: int | None = None) -> int:
    """First lag (samples) at which the autocorrelation of each channel of ``r`` drops below
    ``1/e``; the largest over channels. ``max_lag`` (default N/4) bounds the search."""
    r = as_matrix("r", r, expected="(N >= 8, channels)")
    if r.shape[0] < 8:
        raise ShapeError(f"`r` has shape {r.shape}, expected (N >= 8, channels)")
    if max_lag is None:
        max_lag = r.shape[0] // 4
    if not (isinstance(max_lag, int | np.integer) and 1 <= max_lag < r.shape[0]):
        raise ParameterError(f"`max_lag` = {max_lag!r} is invalid: need an int in [1, N)")
    worst = 1
    for x in (r - r.mean(axis=0)).T:
        spectrum = np.fft.rfft(x, 2 * x.size)
        acf = np.fft.irfft(spectrum * np.conj(spectrum))[: max_lag + 1]
        if acf[0] <= 0:
            continue
        below = np.nonzero(acf / acf[0] < np.exp(-1))[0]
        worst = max(worst, int(below[0]) if below.size else max_lag)
    return worst
