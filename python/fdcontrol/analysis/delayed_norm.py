"""The H∞ norm of a system whose input ``lag`` is its input ``lead`` delayed by ``τ``.

For a stable ``G(s) = C (sI − A)⁻¹ B + D`` with input columns ``g_lead``, ``g_lag`` and the
rest ``G_rest``, driving the two columns by one signal ``w`` and its delay ``w(t − τ)`` gives

.. math::  G_τ(jω) = [\\, g_{lead}(jω) + g_{lag}(jω)\\, e^{−jωτ},\\; G_{rest}(jω) \\,],

(the railway's rear bogie sees the front's track ``2 l / v`` later). ``G_τ`` is not rational,
so there is no Hamiltonian level-set test; :func:`delayed_input_norm` computes
``sup_ω σ̄(G_τ(jω))`` by a sweep and reports what it guarantees:

1. a logarithmic grid (:data:`POINTS_PER_DECADE`) from a hundredth of the slowest pole to
   ``ω_top`` (at least 100 × the fastest pole), plus every pole's magnitude and damped
   frequency;
2. an envelope that no delay can exceed, ``U(ω)² = (|g_lead| + |g_lag|)² + σ̄(G_rest)²``
   (``σ̄([a, M])² ≤ |a|² + σ̄(M)²``): rational, so the log grid resolves it; wherever
   ``U`` reaches within :data:`ENVELOPE_MARGIN` of the best value found, the interval is
   re-sampled uniformly at :data:`POINTS_PER_TURN` points per turn ``2π/τ`` of the delay's
   phase;
3. a local maximisation (bounded, in ``ω``) around every local maximum of the combined grid
   within :data:`REFINE_WITHIN` of the best, each evaluation an independent linear solve;
4. the high-frequency limit ``max_θ σ̄([D_lead + θ D_lag, D_rest])`` over ``|θ| = 1``, and a
   tail bound: for ``ω ≥ ω_top > ‖A‖``, ``σ̄(G_τ(jω)) ≤ σ̄_∞ + √2 ‖C‖ ‖B‖ / (ω_top − ‖A‖)``
   (balanced coordinates), with ``ω_top`` raised until that bound is below the norm when
   the limit is.

Guaranteed: ``norm`` is attained (``σ̄(G_τ(jω))`` at the reported frequency, to rounding), so
it is a lower bound of the true norm; above ``ω_top`` nothing exceeds ``tail_bound``; no
delay can exceed ``bound = √2 ‖G‖∞`` (level set). Not guaranteed: a peak narrower than the
grid between two samples where the envelope allowed one; the Padé models of
:mod:`fdcontrol.systems.pade` (:func:`pade_input_norm`, a level-set norm of a rational model)
cross-check the sweep and converge to it as their order grows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from fdcontrol._arrays import as_matrix, matrix_dims
from fdcontrol.analysis.norms import SYSTEM_DIMS, freqresp, hinf_peak
from fdcontrol.errors import ParameterError
from fdcontrol.systems.pade import check_delay, pade_delay

#: Points per decade of the logarithmic grid.
POINTS_PER_DECADE = 200
#: Points per turn ``2π/τ`` of the delay's phase where the envelope allows a peak.
POINTS_PER_TURN = 64
#: Intervals whose envelope exceeds ``(1 − ENVELOPE_MARGIN)`` × the best found are re-sampled.
ENVELOPE_MARGIN = 0.05
#: Local maxima within this fraction of the best are refined.
REFINE_WITHIN = 0.02
#: A modal evaluation is used when ``cond(V) ≤ MODAL_COND`` (eigenvector matrix); else solves.
MODAL_COND = 1e8
#: Times ``ω_top`` may be raised (by up to 1000× each) to bring the tail bound below the norm.
MAX_TOP_EXTENSIONS = 4
#: Largest number of frequencies of one sweep (a budget on time and memory).
MAX_FREQUENCIES = 2_000_000


@dataclass(frozen=True)
class DelayedNorm:
    """Outcome of :func:`delayed_input_norm` (all norms dimensionless ratios of ``G``).

    Attributes
    ----------
    norm
        ``σ̄(G_τ(jω))`` at ``frequency``: the largest found, a lower bound of ``‖G_τ‖∞``.
    frequency
        rad/s (``inf``: the high-frequency limit).
    independent
        ``‖G‖∞`` with the two inputs independent (level set).
    bound
        ``√2 · independent``: no delay exceeds it.
    tail_bound, top
        Above ``top`` rad/s, ``σ̄(G_τ) ≤ tail_bound``.
    evaluations
        Frequencies evaluated.
    """

    norm: float
    frequency: float
    independent: float
    bound: float
    tail_bound: float
    top: float
    evaluations: int


def _checked(A, B, C, D, lead, lag, delay):
    given = {"A": A, "B": B, "C": C, "D": D}
    m = {key: as_matrix(key, value) for key, value in given.items()}
    dims = matrix_dims(m, SYSTEM_DIMS)
    for name, col in (("lead", lead), ("lag", lag)):
        if isinstance(col, bool) or not isinstance(col, (int, np.integer)):
            raise ParameterError(f"`{name}` must be an input index, got {col!r}")
        if not 0 <= col < dims["m"]:
            raise ParameterError(f"`{name}` = {col} is not an input of B ({dims['m']} columns)")
    if lead == lag:
        raise ParameterError(f"`lead` and `lag` must be different inputs, both are {lead}")
    check_delay(delay)
    return m["A"], m["B"], m["C"], m["D"]


def _order(m: int, lead: int, lag: int) -> list[int]:
    return [lead, lag] + [j for j in range(m) if j not in (lead, lag)]


class _Response:
    """``G(jω)`` with columns ``[lead, lag, rest]`` at many frequencies: modal when the
    eigenvectors are well conditioned, else by :func:`fdcontrol.analysis.norms.freqresp`."""

    def __init__(self, A, B, C, D):
        self.A, self.B, self.C, self.D = A, B, C, D
        lam, v = np.linalg.eig(A)
        self.modal = A.shape[0] > 0 and np.linalg.cond(v) <= MODAL_COND
        if self.modal:
            self.lam, self.cv, self.vb = lam, C @ v, np.linalg.solve(v, B)
        self.count = 0

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        self.count += omega.size
        if not self.modal:
            return freqresp(self.A, self.B, self.C, self.D, omega)
        out = np.empty((omega.size, self.C.shape[0], self.B.shape[1]), dtype=complex)
        for start in range(0, omega.size, 4096):
            w = omega[start : start + 4096]
            resolvent = 1.0 / (1j * w[:, None] - self.lam[None, :])
            out[start : start + w.size] = (
                np.einsum("pk,wk,km->wpm", self.cv, resolvent, self.vb) + self.D
            )
        return out


def _sigma(g: np.ndarray, omega: np.ndarray, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """``σ̄(G_τ)`` and the envelope ``U`` at each frequency of ``g`` (columns lead, lag, rest)."""
    combined = g[:, :, :1] + g[:, :, 1:2] * np.exp(-1j * omega * delay)[:, None, None]
    gt = np.concatenate([combined, g[:, :, 2:]], axis=2)
    sig = np.linalg.norm(gt, 2, axis=(1, 2))
    col = np.linalg.norm(g[:, :, 0], axis=1) + np.linalg.norm(g[:, :, 1], axis=1)
    rest = np.linalg.norm(g[:, :, 2:], 2, axis=(1, 2)) if g.shape[2] > 2 else 0.0
    return sig, np.sqrt(col**2 + rest**2)


def _limit(D: np.ndarray) -> float:
    """``max_θ σ̄([D_lead + θ D_lag, D_rest])`` over ``|θ| = 1`` (D in lead, lag, rest order)."""

    def value(phase: float) -> float:
        m = np.hstack([D[:, :1] + np.exp(1j * phase) * D[:, 1:2], D[:, 2:]])
        return float(np.linalg.norm(m, 2))

    phases = np.linspace(0.0, 2 * np.pi, 361)
    values = [value(p) for p in phases]
    k = int(np.argmax(values))
    bounds = (phases[max(k - 1, 0)], phases[min(k + 1, 360)])
    res = scipy.optimize.minimize_scalar(lambda p: -value(p), method="bounded", bounds=bounds)
    return max(values[k], -float(res.fun))


def _log_grid(low: float, top: float, poles: np.ndarray) -> np.ndarray:
    """A logarithmic grid on ``[low, top]`` with the poles' magnitudes and damped frequencies
    inside it (and 0 when ``low`` is the bottom of the sweep)."""
    grid = np.geomspace(low, top, max(int(math.log10(top / low) * POINTS_PER_DECADE), 2))
    marks = np.concatenate([np.abs(poles), np.abs(poles.imag)])
    return np.unique(np.concatenate([grid, marks[(marks >= low) & (marks <= top)]]))


def _fine_grid(omega: np.ndarray, envelope: np.ndarray, best: float, delay: float) -> np.ndarray:
    """Uniform samples, :data:`POINTS_PER_TURN` per turn of the delay's phase, in every
    interval of ``omega`` where the envelope comes within the margin of ``best``."""
    step = 2 * np.pi / delay / POINTS_PER_TURN
    high = np.maximum(envelope[:-1], envelope[1:]) >= (1 - ENVELOPE_MARGIN) * best
    pieces = []
    for lo, hi in zip(omega[:-1][high], omega[1:][high], strict=True):
        count = math.ceil((hi - lo) / step)
        if count > 1:
            pieces.append(np.linspace(lo, hi, count + 1)[1:-1])
    total = sum(p.size for p in pieces)
    if total > MAX_FREQUENCIES:
        raise ParameterError(
            f"the delayed-input sweep needs {total} frequencies (budget {MAX_FREQUENCIES}): "
            f"`delay` = {delay:g} s is long for the system's band"
        )
    return np.concatenate(pieces) if pieces else np.zeros(0)


def _refine(A, B, C, D, delay, omega, sigma) -> tuple[float, float]:
    """Bounded maximisation of ``σ̄(G_τ)`` (one solve per evaluation) around each local
    maximum of ``sigma`` within :data:`REFINE_WITHIN` of the best."""

    def value(w: float) -> float:
        g = freqresp(A, B, C, D, [w])
        return float(_sigma(g, np.array([w]), delay)[0][0])

    i = int(np.argmax(sigma))
    best, where = float(sigma[i]), float(omega[i])
    peaks = [
        k
        for k in range(1, omega.size - 1)
        if sigma[k] >= sigma[k - 1]
        and sigma[k] >= sigma[k + 1]
        and sigma[k] >= (1 - REFINE_WITHIN) * best
    ]
    for k in peaks:
        res = scipy.optimize.minimize_scalar(
            lambda w: -value(w),
            method="bounded",
            bounds=(omega[k - 1], omega[k + 1]),
            options={"xatol": 1e-10 * omega[k + 1]},
        )
        if -res.fun > best:
            best, where = float(-res.fun), float(res.x)
    return best, where


def delayed_input_norm(A, B, C, D, *, lead: int, lag: int, delay: float) -> DelayedNorm:
    """``sup_ω σ̄(G_τ(jω))`` of ``G`` with input ``lag`` equal to input ``lead`` delayed by
    ``delay`` seconds (the module docstring says how and what is guaranteed).

    Parameters
    ----------
    A, B, C, D
        A stable continuous-time system, shapes ``(n, n), (n, m), (p, n), (p, m)``.
    lead, lag
        Indices of the two input columns (``m >= 2``); the result's first input is the one
        signal that drives both, the others follow in their order.
    delay
        ``τ > 0`` (s).

    Returns
    -------
    DelayedNorm
        ``norm = inf`` (and every field ``inf``/``nan``) when ``A`` is not stable.

    Raises
    ------
    ParameterError, ShapeError
        Bad indices, delay or matrix sizes; a sweep beyond :data:`MAX_FREQUENCIES`.
    """
    A, B, C, D = _checked(A, B, C, D, lead, lag, delay)
    cols = _order(B.shape[1], lead, lag)
    B, D = B[:, cols], D[:, cols]
    independent = hinf_peak(A, B, C, D)
    if not np.isfinite(independent.norm):
        return DelayedNorm(np.inf, np.nan, np.inf, np.inf, np.inf, np.nan, 0)
    A, T = scipy.linalg.matrix_balance(A, permute=False)
    B, C = np.linalg.solve(T, B), C @ T
    poles = np.linalg.eigvals(A)
    norm_a = float(np.linalg.norm(A, 2))
    gain = math.sqrt(2.0) * float(np.linalg.norm(C, 2)) * float(np.linalg.norm(B, 2))
    mags = np.abs(poles)
    low = max(float(np.min(mags[mags > 0], initial=1.0)) / 100.0, 1e-12)
    top = max(100.0 * float(np.max(mags, initial=1.0)), 2.0 * norm_a, 1.0)
    limit = _limit(D)
    sweep = _Sweep(A, B, C, D, delay)
    sweep.add(np.concatenate([[0.0], _log_grid(low, top, poles)]), limit)
    for _ in range(MAX_TOP_EXTENSIONS):  # raise ω_top until the tail bound is below the norm
        best = max(float(np.max(sweep.sigma)), limit)
        if not (best > limit and gain > 0):
            break
        needed = norm_a + 1.01 * gain / (best - limit)
        if needed <= top:
            break
        sweep.add(_log_grid(top, min(needed, 1e3 * top), poles), limit)
        top = min(needed, 1e3 * top)
    best, where = _refine(A, B, C, D, delay, *sweep.sorted())
    if limit > best:
        best, where = limit, np.inf
    tail = limit + (gain / (top - norm_a) if gain > 0 else 0.0)
    return DelayedNorm(
        norm=best,
        frequency=where,
        independent=independent.norm,
        bound=math.sqrt(2.0) * independent.norm,
        tail_bound=tail,
        top=top,
        evaluations=sweep.response.count,
    )


class _Sweep:
    """The frequencies evaluated so far and ``σ̄(G_τ)`` at them."""

    def __init__(self, A, B, C, D, delay: float):
        self.response, self.delay = _Response(A, B, C, D), delay
        self.omega, self.sigma = np.zeros(0), np.zeros(0)

    def add(self, omega: np.ndarray, limit: float) -> None:
        """Evaluate ``omega``, then the fine grid of the intervals its envelope allows."""
        sigma, envelope = _sigma(self.response(omega), omega, self.delay)
        self.omega, self.sigma = np.append(self.omega, omega), np.append(self.sigma, sigma)
        best = max(float(np.max(self.sigma)), limit)
        fine = _fine_grid(omega, envelope, best, self.delay)
        if fine.size:
            sig = _sigma(self.response(fine), fine, self.delay)[0]
            self.omega, self.sigma = np.append(self.omega, fine), np.append(self.sigma, sig)

    def sorted(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.omega)
        return self.omega[order], self.sigma[order]


def with_delayed_input(A, B, C, D, *, lead: int, lag: int, model) -> tuple[np.ndarray, ...]:
    """The system with input ``lag`` driven by ``model`` (a SISO ``(a, b, c, d)``, e.g.
    :func:`fdcontrol.systems.pade.pade_delay`) of input ``lead``: inputs ``[w, others]``, the
    model's states appended after ``G``'s."""
    A, B, C, D = _checked(A, B, C, D, lead, lag, 1.0)
    a, b, c, d = (np.asarray(x, dtype=float) for x in model)
    cols = _order(B.shape[1], lead, lag)
    B, D = B[:, cols], D[:, cols]
    n, k = A.shape[0], a.shape[0]
    a_total = np.block([[A, B[:, 1:2] @ c], [np.zeros((k, n)), a]])
    b_lead = np.vstack([B[:, :1] + B[:, 1:2] @ d, b])
    b_total = np.hstack([b_lead, np.vstack([B[:, 2:], np.zeros((k, B.shape[1] - 2))])])
    c_total = np.hstack([C, D[:, 1:2] @ c])
    d_total = np.hstack([D[:, :1] + D[:, 1:2] @ d, D[:, 2:]])
    return a_total, b_total, c_total, d_total


def pade_input_norm(A, B, C, D, *, lead: int, lag: int, delay: float, order: int) -> float:
    """The level-set H∞ norm (:func:`fdcontrol.analysis.norms.hinf_peak`) of ``G`` with the
    delay replaced by its ``[order/order]`` Padé model: the rational cross-check of
    :func:`delayed_input_norm`, to which it converges as ``order`` grows."""
    system = with_delayed_input(A, B, C, D, lead=lead, lag=lag, model=pade_delay(delay, order))
    return hinf_peak(*system).norm
