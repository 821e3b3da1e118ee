"""Windowed GLR test for a step fault of unknown size with a known signature (per channel).

Willsky & Jones (1976), Basseville & Nikiforov (1993) §2.4 and §7.2: in a white residual
``ε`` of unit variance, a step fault of size ``b`` starting at sample ``θ`` adds the mean
``b ρ[k − θ]`` (``ρ`` the *signature*: the channel's response to a unit step of its fault).
The log-likelihood ratio of "a step at ``θ``" against "no fault", maximised over ``b``, is
``c²/(2e)`` with ``c = Σ_{j<m} ρ[j] ε[θ + j]`` and ``e = Σ_{j<m} ρ[j]²`` (``m = k − θ + 1``
samples since the onset). The windowed GLR maximises it over the onsets of the last ``M``
samples::

    g[k] = max_{1 <= m <= min(M, k − s + 1)} c_m(k)² / (2 e_m),                        (G1)

``s`` the first sample monitored (0, or the sample after the last alarm: the test restarts
after each alarm, as the CUSUM with ``reset`` does). An alarm when ``g[k] > h``. A constant
signature ``ρ = 1`` is the GLR of a mean shift (B&N eq. (2.4.40)).

This module is the reference implementation (numpy/scipy, ``O(M² N)`` per channel); the
comparison of :mod:`fdcontrol.detection.range_calibration` runs it.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from fdcontrol.errors import ParameterError, ShapeError

__all__ = ["GlrChannel", "glr_alarms", "glr_statistics", "prefix_maxima"]

#: Longest window (samples) the reference accepts: the work is ``O(M² N)``.
MAX_WINDOW = 400


class GlrChannel:
    """The windowed GLR (G1) of one residual channel with signature ``rho`` (length ``M``,
    the window; ``rho[0] != 0`` not required, but ``Σ rho² > 0``)."""

    def __init__(self, rho) -> None:
        rho = np.asarray(rho, dtype=float)
        if rho.ndim != 1 or rho.size == 0:
            raise ShapeError(f"`rho` must be a non-empty 1-D signature; got shape {rho.shape}")
        if rho.size > MAX_WINDOW:
            raise ParameterError(
                f"`rho` has {rho.size} samples: the window is at most {MAX_WINDOW} samples"
            )
        if not np.all(np.isfinite(rho)):
            raise ParameterError("`rho` has a non-finite entry")
        energy = np.cumsum(rho**2)
        if not energy[0] > 0:
            raise ParameterError("`rho[0]` must be non-zero (e_1 = rho[0]² > 0 in (G1))")
        self.rho = rho
        self.energy = energy

    @property
    def window(self) -> int:
        return self.rho.size

    def terms(self, eps: np.ndarray) -> np.ndarray:
        """``T[m−1, k] = c_m(k)² / (2 e_m)`` for ``m = 1..M`` (``−inf`` where the onset
        ``k − m + 1`` is before sample 0), shape ``(M, N)``."""
        eps = np.asarray(eps, dtype=float)
        if eps.ndim != 1:
            raise ShapeError(f"`eps` must be 1-D; got shape {eps.shape}")
        out = np.empty((self.window, eps.size))
        for m in range(1, self.window + 1):
            c = scipy.signal.lfilter(self.rho[:m][::-1], [1.0], eps)
            out[m - 1] = c * c / (2.0 * self.energy[m - 1])
            out[m - 1, : m - 1] = -np.inf
        return out


def glr_statistics(channel: GlrChannel, eps) -> np.ndarray:
    """``g[k]`` of (G1) with ``s = 0`` (no restart), shape ``(N,)``."""
    return channel.terms(eps).max(axis=0)


def prefix_maxima(channel: GlrChannel, eps) -> np.ndarray:
    """``max_{m' <= m} T[m' − 1, k]`` (:meth:`GlrChannel.terms`), shape ``(M, N)``, float32:
    what :func:`glr_alarms` needs, computed once per record."""
    return np.maximum.accumulate(channel.terms(eps), axis=0).astype(np.float32)


def glr_alarms(
    channel: GlrChannel, eps, h: float, *, start: int = 0, prefix: np.ndarray | None = None
) -> list[int]:
    """Samples ``k >= start`` at which (G1) exceeds ``h``, the test restarting after each
    alarm (``s`` = the sample after it) and first started at ``start``; ``prefix``: the
    record's :func:`prefix_maxima`, if already computed (``eps`` is then not read)."""
    if not (np.isfinite(h) and h > 0):
        raise ParameterError(f"`h` = {h!r} is invalid: need finite > 0")
    terms = prefix_maxima(channel, eps) if prefix is None else prefix
    full = terms[-1]
    n, window = terms.shape[1], channel.window
    alarms: list[int] = []
    s = start
    while s < n:
        # the first M - 1 samples after a (re)start see fewer onsets: m <= k - s + 1
        ks = np.arange(s, min(s + window - 1, n))
        near = terms[ks - s, ks] > h
        if near.any():
            k = int(ks[np.argmax(near)])
        else:
            rest = full[s + window - 1 :] > h
            if not rest.any():
                break
            k = s + window - 1 + int(np.argmax(rest))
        alarms.append(k)
        s = k + 1
    return alarms
