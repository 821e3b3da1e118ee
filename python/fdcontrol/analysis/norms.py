"""System norms used to certify designs: the H∞ norm by the Hamiltonian level-set method.

The H∞ norm of a stable continuous-time system ``G(s) = C (sI - A)^{-1} B + D`` is
``sup_ω σ̄(G(jω))`` (the paper's ``‖G‖∞``, Section I). It is computed here by the quadratically
convergent algorithm of Bruinsma & Steinbuch (Systems & Control Letters 14, 1990): for a level
``γ`` above ``σ̄(D)``, the frequencies where ``σ̄(G(jω)) = γ`` are the imaginary eigenvalues of a
Hamiltonian matrix; the level is raised to the largest singular value found between them until
no crossing is left. This routine is independent of the LMI machinery in
:mod:`fdcontrol.synthesis.synthesize`, which is what makes it a certificate.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from fdcontrol._arrays import as_matrix, matrix_dims
from fdcontrol.analysis.schur_form import EPS, SchurBlock, SchurForm
from fdcontrol.errors import NumericalError, ParameterError

#: An eigenvalue ``λ`` of the Hamiltonian counts as imaginary when ``|Re λ| <= IMAG_TOL·|λ|``
#: (plus a tiny absolute floor). Counting too many is harmless: spurious crossings only add
#: test frequencies, whose singular values are exact lower bounds.
IMAG_TOL = 1e-4


@dataclass(frozen=True)
class HinfResult:
    """Outcome of :func:`hinf_peak`.

    Attributes
    ----------
    norm
        ``‖G‖∞`` (``inf`` for an unstable system). When ``uncertainty <= rtol`` it is at most
        ``2·rtol`` above the largest computed ``σ̄(G(jω))`` and no computed ``σ̄`` is above it,
        so that a certificate built on it errs on the safe side. Otherwise it is
        ``(1 + 2·rtol)`` times the largest ``σ̄`` found by iterative refinement (the exact
        data's value at that frequency), and ``uncertainty`` says how far the search for it
        can be trusted.
    frequency
        A frequency in rad/s where the peak is attained (``inf`` when the peak is ``σ̄(D)`` at
        infinite frequency, ``nan`` for an unstable system).
    iterations
        Number of Hamiltonian eigenvalue problems solved.
    converged
        ``False`` when ``max_iterations`` ran out before the level iteration stopped: ``norm``
        is then only a lower bound, and no certificate may rest on it.
    uncertainty
        Relative error at the peak of the double-precision evaluations of ``G(jω)`` the
        level-set search used (by the Schur form; refined once when those proved
        inaccurate to ``rtol``), measured against iterative refinement
        (:mod:`fdcontrol.analysis.schur_form`): the accuracy to which the search (its
        crossing test shares that error) established that no frequency exceeds ``norm``.
        About ``1e-16 · cond`` for a well-conditioned system, up to 1e-6 for a damping of 1e-5
        far below ``‖A‖``; ``inf`` when the refinement does not converge (``G(jω)`` is not
        determined in double precision). An estimate, measured at the peak only: above 1e-2
        the search itself is unreliable. A certificate needs it small
        (:data:`fdcontrol.analysis.certify.CERTIFY_UNCERTAINTY`) and ``norm · (1 +
        uncertainty)`` within its tolerance.
    """

    norm: float
    frequency: float
    iterations: int
    converged: bool = True
    uncertainty: float = 0.0


#: (row, column) dimensions of ``A, B, C, D``: ``n`` states, ``m`` inputs, ``p`` outputs.
SYSTEM_DIMS = {"A": ("n", "n"), "B": ("n", "m"), "C": ("p", "n"), "D": ("p", "m")}

#: Stability margin: a pole ``λ`` of ``A`` counts as stable only when
#: ``Re λ < -STABILITY_FACTOR · ε · ‖A_b‖_F`` (discrete time: ``|λ| < 1 - ...``), with ``A_b``
#: the balanced ``A`` and ``ε`` = 2.2e-16. The computed eigenvalues are exact for some
#: ``A_b + E`` with ``‖E‖_F`` a modest multiple of ``ε ‖A_b‖_F``, so a real part inside the
#: margin has no reliable sign, and such a loop is not called stable. The margin does not
#: grow with an eigenvalue's condition number: a loop whose poles are that sensitive shows it
#: in its norms' ``uncertainty`` instead. (SLICOT's AB13DD calls a norm infinite when
#: ``|Re λ| < ε (1000 + max |λ|)``.)
STABILITY_FACTOR = 100.0


#: Environment variables by which a user sets the BLAS thread count; when one was set as this
#: module was imported, :func:`single_threaded_blas` leaves the count alone.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Whether the user set the count: read once, at import. OpenBLAS and MKL read the variables
#: when they are loaded (numpy and scipy, imported above); one set later does not change the
#: loaded BLAS's count, and libraries do set them later: distributed's Nanny writes
#: ``OPENBLAS_NUM_THREADS=1`` into this process's environment before it spawns a worker.
_USER_SET_THREADS = any(name in os.environ for name in BLAS_THREAD_VARIABLES)
#: The cached ``threadpoolctl.ThreadpoolController`` and ``len(sys.modules)`` when it was made:
#: a library imported since may bring its own BLAS (slycot does), which a controller made
#: before it does not see.
_controller = None
_modules_seen = -1


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """The BLAS on one thread for the duration (``threadpoolctl``), unless the user set
    :data:`BLAS_THREAD_VARIABLES` (in the environment as it was at import). The norms' dense
    problems are small (a few hundred rows): a second thread only adds synchronisation, and on
    a loaded machine its waiting makes the certificates of large loops many times slower (the
    "BLAS threads" rows of ``benchmarks/bench_certify_size.py``'s table in ``docs/norms.md``).
    The limit is process-wide while it lasts, as ``threadpoolctl``'s limits are."""
    global _controller, _modules_seen
    if _USER_SET_THREADS:
        yield
        return
    if _controller is None or len(sys.modules) != _modules_seen:
        from threadpoolctl import ThreadpoolController

        _controller, _modules_seen = ThreadpoolController(), len(sys.modules)
    with _controller.limit(limits=1, user_api="blas"):
        yield


def _check_system(A, B, C, D) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    given = {"A": A, "B": B, "C": C, "D": D}
    matrices = {key: as_matrix(key, value) for key, value in given.items()}
    matrix_dims(matrices, SYSTEM_DIMS)
    return matrices["A"], matrices["B"], matrices["C"], matrices["D"]


def stability_margin(A) -> float:
    """The stated margin :data:`STABILITY_FACTOR` ``· ε · ‖A_b‖_F`` (1/s; 0 for an empty
    ``A``): poles with ``Re λ >= -margin`` count as unstable.

    Examples
    --------
    A pole at -1e-14 1/s beside one at -1e4 lies inside the margin (2.2e-10 1/s):

    >>> from fdcontrol.analysis import is_stable, stability_margin
    >>> A = [[-1e-14, 0.0], [0.0, -1e4]]
    >>> f"{stability_margin(A):.2g}", is_stable(A), is_stable(A, margin=0.0)
    ('2.2e-10', False, True)
    """
    A = as_matrix("A", A)
    if A.size == 0:
        return 0.0
    return _margin(scipy.linalg.matrix_balance(A, permute=False)[0])


def _margin(balanced: np.ndarray) -> float:
    """``STABILITY_FACTOR · ε · ‖balanced‖_F``, the norm taken of the matrix scaled by its
    largest entry (``np.linalg.norm`` sums squares: entries above 1e154 overflowed to an
    infinite margin, which called every pole unstable)."""
    scale = float(np.max(np.abs(balanced))) if balanced.size else 0.0
    if scale == 0.0 or not np.isfinite(scale):
        return STABILITY_FACTOR * EPS * scale
    return STABILITY_FACTOR * EPS * scale * float(np.linalg.norm(balanced / scale))


def is_stable(A, margin: float | None = None) -> bool:
    """True when every eigenvalue of ``A`` has real part ``< -margin`` (continuous time);
    ``margin=None``: the stated margin (:func:`stability_margin`); ``margin=0.0``: the bare
    sign of the computed real parts."""
    A = as_matrix("A", A)
    if A.size == 0:
        return True
    margin = stability_margin(A) if margin is None else margin
    return bool(np.max(np.linalg.eigvals(A).real) < -margin)


def freqresp(A, B, C, D, omega) -> np.ndarray:
    """Frequency response ``G(jω)`` at the frequencies ``omega`` (rad/s), shape ``(len, p, m)``."""
    A, B, C, D = _check_system(A, B, C, D)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    return _freqresp(A, B, C, D, omega)


#: Frequencies per batch of the linear solves of :func:`freqresp` (bounds the work memory to
#: ``FREQUENCY_BATCH · n (n + m)`` complex numbers).
FREQUENCY_BATCH = 128


def _freqresp(A, B, C, D, omega: np.ndarray) -> np.ndarray:
    """``C (jωI − A)⁻¹ B + D`` by batched solves; ``D`` at an infinite ``ω`` or for ``n = 0``."""
    out = np.empty((omega.size, C.shape[0], B.shape[1]), dtype=complex)
    out[:] = D
    finite = np.isfinite(omega) & (A.shape[0] > 0)
    w = omega[finite]
    solved = np.empty((w.size, *out.shape[1:]), dtype=complex)
    for start in range(0, w.size, FREQUENCY_BATCH):
        batch = w[start : start + FREQUENCY_BATCH]
        pencil = 1j * batch[:, None, None] * np.eye(A.shape[0]) - A
        solved[start : start + batch.size] = C @ np.linalg.solve(pencil, B[None]) + D
    out[finite] = solved
    return out


def hinf_norm(A, B, C, D, *, rtol: float = 1e-9) -> float:
    """H∞ norm ``sup_ω σ̄(C (jωI - A)^{-1} B + D)`` of a continuous-time system.

    Parameters
    ----------
    A, B, C, D
        State-space matrices, shapes ``(n, n), (n, m), (p, n), (p, m)``.
    rtol
        Relative accuracy: the result lies in ``[‖G‖∞, (1 + 2 rtol) ‖G‖∞]`` (up to the
        result's ``uncertainty``, see :class:`HinfResult`).

    Returns
    -------
    float
        The norm, or ``inf`` when a pole of ``A`` has ``Re λ >= -margin``, the stated
        stability margin (:func:`stability_margin`).

    Examples
    --------
    The first-order lag ``1/(s + 2)`` has H∞ norm ``1/2`` (at ω = 0):

    >>> from fdcontrol import hinf_norm
    >>> round(hinf_norm([[-2.0]], [[1.0]], [[1.0]], [[0.0]]), 6)
    0.5
    """
    return hinf_peak(A, B, C, D, rtol=rtol).norm


def hinf_peak(A, B, C, D, *, rtol: float = 1e-9, max_iterations: int = 100) -> HinfResult:
    """H∞ norm and a peak frequency; see :func:`hinf_norm` and :class:`HinfResult`.

    Raises :class:`~fdcontrol.errors.NumericalError` when the computation overflows float64
    (entries so large that ``γ²`` or ``G(jω)`` exceed 1.8e308, e.g. 1e160): a stable system's
    norm is finite, so an infinite or failed evaluation is never returned as its norm.
    """
    A, B, C, D = _check_system(A, B, C, D)
    return hinf_peaks(A, [(B, C, D)], rtol=rtol, max_iterations=max_iterations)[0]


def hinf_peaks(
    A, blocks: Sequence[tuple], *, rtol: float = 1e-9, max_iterations: int = 100
) -> list[HinfResult]:
    """:func:`hinf_peak` of each system ``(A, B, C, D)`` for ``(B, C, D)`` in ``blocks``: the
    balancing, the Schur form and the poles of ``A`` are computed once for all of them
    (:class:`~fdcontrol.analysis.schur_form.SchurForm`). Each result is the one
    :func:`hinf_peak` gives for its block alone.

    Examples
    --------
    Two outputs of one ``A``: ``1/(s + 1)`` and ``1/(s + 10)``, peaks 1 and 0.1 at ω = 0:

    >>> from fdcontrol.analysis import hinf_peaks
    >>> A, B = [[-1.0, 0.0], [0.0, -10.0]], [[1.0], [1.0]]
    >>> blocks = [(B, [[1.0, 0.0]], [[0.0]]), (B, [[0.0, 1.0]], [[0.0]])]
    >>> [round(r.norm, 6) for r in hinf_peaks(A, blocks)]
    [1.0, 0.1]
    """
    checked = [_check_system(A, B, C, D) for B, C, D in blocks]
    _check_options(rtol, max_iterations)
    with single_threaded_blas():
        return _peaks_of(checked, rtol, max_iterations)


def _peaks_of(
    checked: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    rtol: float,
    max_iterations: int,
) -> list[HinfResult]:
    """:func:`hinf_peaks` on checked ``(A, B, C, D)`` (all on the same ``A``)."""
    if not checked:
        return []
    A = checked[0][0]
    trivial = [A.shape[0] == 0 or B.shape[1] == 0 or C.shape[0] == 0 for A, B, C, D in checked]
    form = None
    if not all(trivial):
        try:
            with np.errstate(over="raise"):
                form = SchurForm(A)
        except (OverflowError, FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            raise _overflow(*checked[0], exc) from exc
    stable = form is not None and bool(np.max(form.poles.real) < -_margin(form.a))
    results = []
    for (A, B, C, D), static in zip(checked, trivial, strict=True):
        sigma_d = float(np.linalg.norm(D, 2)) if D.size else 0.0
        if static:
            results.append(HinfResult(sigma_d, np.inf, 0))
        elif form is None or not stable:
            results.append(HinfResult(np.inf, np.nan, 0))
        else:
            try:
                with np.errstate(over="raise"):
                    result = _block_norm(form.block(B, C, D), sigma_d, rtol, max_iterations)
            except (OverflowError, FloatingPointError, np.linalg.LinAlgError) as exc:
                raise _overflow(A, B, C, D, exc) from exc
            if not np.isfinite(result.norm):
                raise _overflow(A, B, C, D, OverflowError("the peak gain is not finite"))
            results.append(result)
    return results


def _check_options(rtol, max_iterations) -> None:
    if not (isinstance(rtol, int | float) and np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"`rtol` = {rtol!r} is invalid: it must lie in (0, 1)")
    if not (isinstance(max_iterations, int | np.integer) and max_iterations >= 1):
        raise ParameterError(f"`max_iterations` = {max_iterations!r} is invalid: need an int >= 1")


def _overflow(A, B, C, D, exc: BaseException) -> NumericalError:
    largest = max((float(np.max(np.abs(m))) for m in (A, B, C, D) if m.size), default=0.0)
    return NumericalError(
        f"hinf_norm: the computation fails in float64 ({exc}); the largest entry of A, B, C, "
        f"D is {largest:.3g}: rescale the system's units (states, inputs, outputs, time) so "
        "that its gains and rates are far below 1e150"
    )


def _block_norm(block: SchurBlock, sigma_d: float, rtol, max_iterations) -> HinfResult:
    """:func:`_level_set` with plain evaluations by (1); when they prove inaccurate to ``rtol``
    at the peak and refined ones (:meth:`SchurBlock.refined`) do not, again with those."""
    result, iterations = _level_set(block, sigma_d, rtol, max_iterations)
    if result is None:
        result, _ = _level_set(block.refined(), sigma_d, rtol, max_iterations, iterations)
    assert result is not None, "a refined block's search never defers to refined evaluations"
    return result


def _level_set(
    block: SchurBlock, sigma_d: float, rtol, max_iterations, iterations: int = 0
) -> tuple[HinfResult | None, int]:
    """The Bruinsma-Steinbuch iteration on one block of a Schur form, then the accurate
    evaluation of its peak (:func:`_accurate_peak`): ``(result, Hamiltonian eigenproblems
    solved)``, the result ``None`` when refined evaluations should take over
    (``iterations``: eigenproblems solved before)."""
    poles = block.form.poles
    # Initial lower bound (Bruinsma & Steinbuch, step 1, extended): σ̄ at zero frequency, at
    # every pole magnitude and damped frequency, and on a logarithmic grid around them, the
    # best of them polished by a local search. A level close to σ̄(D) makes the Hamiltonian
    # ill-conditioned (DᵀD - γ²I nearly singular) and its imaginary eigenvalues unreliable,
    # so the iteration starts as high as cheap evaluations allow.
    magnitudes = np.abs(poles)
    candidates = np.concatenate(
        [
            [0.0],
            magnitudes,
            np.abs(poles.imag),
            np.geomspace(magnitudes.min() / 10, magnitudes.max() * 10, 40),
        ]
    )
    gamma_lb, peak = sigma_d, np.inf
    sigmas = block.sigma_maxes(candidates)
    if sigmas.size and sigmas.max() > gamma_lb:
        best = int(np.argmax(sigmas))
        gamma_lb, peak = float(sigmas[best]), float(candidates[best])
        gamma_lb, peak = max((gamma_lb, peak), _maximise(block, peak, REFINE_WIDTH))
    if gamma_lb == 0.0:
        return HinfResult(0.0, np.inf, 0), iterations

    while True:
        if iterations >= max_iterations:
            unconverged = HinfResult(gamma_lb * (1.0 + 2.0 * rtol), peak, iterations, False)
            return unconverged, iterations
        iterations += 1
        gamma = (1.0 + 2.0 * rtol) * gamma_lb
        omegas = _crossing_frequencies(block, gamma)
        best_sigma, best_w = _best_between(block, omegas)
        maxima: list[tuple[float, float]] = []
        if best_sigma <= gamma:
            # No test point rose above the level. Crossings at a sharp peak come from nearly
            # coalescing eigenvalues, accurate only to about √eps, and may straddle the true
            # interval; a peak may also hide between crossings that were missed. So maximise
            # σ̄ locally around each crossing, each lightly damped pole and the peak so far
            # before accepting the level as an upper bound.
            maxima = _local_maxima(block, omegas, peak)
            best_sigma, best_w = max(maxima, default=(-np.inf, np.nan))
        if best_sigma <= gamma:
            return _accurate_peak(block, gamma, peak, maxima, iterations, rtol), iterations
        gamma_lb, peak = max((best_sigma, best_w), _maximise(block, best_w, REFINE_WIDTH))


def _best_between(block: SchurBlock, omegas: np.ndarray) -> tuple[float, float]:
    """Largest σ̄ over the test frequencies of one level-set step (``-inf`` without crossings).

    Between consecutive crossings: the arithmetic midpoint (Bruinsma-Steinbuch) and the
    geometric one (for intervals spanning decades, where the arithmetic midpoint sits where σ̄
    is barely above the level); one point beyond each end (the intervals (0, ω₁) and (ω_k, ∞)
    matter when the count is odd or a crossing is missed).
    """
    if omegas.size == 0:
        return -np.inf, np.nan
    low, high = omegas[:-1], omegas[1:]
    tests = np.concatenate(
        [(low + high) / 2.0, np.sqrt(low * high), [omegas[0] / 2, omegas[-1] * 2]]
    )
    sigmas = block.sigma_maxes(tests)
    best = int(np.argmax(sigmas))
    return float(sigmas[best]), float(tests[best])


#: Relative half-width of the neighbourhoods searched by :func:`_local_maxima`.
REFINE_WIDTH = 1e-2
#: Poles with damping below this get a second, tight neighbourhood of ``±3ζ`` (relative):
#: their peak is narrower than :data:`REFINE_WIDTH`, and a search over ±1 % can miss it.
SHARP_DAMPING = 1e-3


def _maximise(
    block: SchurBlock, centre: float, width: float, sigma=None, xatol: float = 1e-12
) -> tuple[float, float]:
    """Local maximum of ``sigma`` (default: plain σ̄) over ``ω ∈ centre · [1 - width, 1 +
    width]`` as ``(σ̄, ω)``, by bounded Brent in ``x = log(ω / centre)`` (whose tolerance,
    ``1.5e-8 |x| + xatol``, is relative to the bracket); ``(-inf, nan)`` for a centre <= 0."""
    if not (np.isfinite(centre) and centre > 0 and width > 0):
        return -np.inf, np.nan
    sigma = block.sigma_max if sigma is None else sigma
    result = scipy.optimize.minimize_scalar(
        lambda x: -sigma(centre * float(np.exp(x))),
        bounds=(np.log1p(-min(width, 0.5)), np.log1p(width)),
        method="bounded",
        options={"xatol": xatol},
    )
    return float(-result.fun), centre * float(np.exp(result.x))


def _local_maxima(block: SchurBlock, omegas, peak) -> list[tuple[float, float]]:
    """``(σ̄, ω)`` of the local maximum near each crossing, each lightly damped pole and
    ``peak``."""
    poles = block.form.poles
    damping = -poles.real / np.abs(poles)
    light = (damping < 0.2) & (poles.imag > 0)
    centres = list(omegas) + list(np.abs(poles[light]))
    widths = [REFINE_WIDTH] * len(omegas) + list(np.maximum(3 * damping[light], REFINE_WIDTH))
    sharp = light & (damping < SHARP_DAMPING)
    centres += list(np.abs(poles[sharp]))
    widths += list(3 * damping[sharp])
    if np.isfinite(peak) and peak > 0:
        centres.append(peak)
        widths.append(REFINE_WIDTH)
    found = [_maximise(block, c, w) for c, w in zip(centres, widths, strict=True)]
    return [f for f in found if np.isfinite(f[0])]


#: The level found with evaluations whose error at the peak is below this many ``rtol`` stands
#: (that error is the result's uncertainty: at most 1e-8 for the default ``rtol``, which a
#: certificate adds to the norm).
ACCEPT_ERROR = 10.0

#: Refined evaluations take over the search when they are this many times more accurate
#: at the peak than plain ones (or accurate to ``rtol``).
REFINED_GAIN = 0.1

#: Local maxima whose plain σ̄ is within this many of the peak's plain-evaluation errors below
#: the level are evaluated accurately too (one of them may be the highest in the exact data),
#: at most :data:`CLOSE_PEAKS_MAX` of them, highest first.
CLOSE_PEAKS = 10.0
CLOSE_PEAKS_MAX = 5


def _accurate_peak(block: SchurBlock, gamma, peak, maxima, iterations, rtol) -> HinfResult | None:
    """The converged level ``gamma`` checked by iterative refinement at the peak.

    When the block's evaluation there is accurate to :data:`ACCEPT_ERROR` ``rtol`` the level
    stands (raised if the accurate value is higher). When plain evaluations are not but
    refined ones are far better (:data:`REFINED_GAIN`: a realisation ill-conditioned in
    norm, not entry by entry), ``None``: search again with refined ones. Otherwise the search ran on
    evaluations of error ``δ`` (plain ones, whose error is a smooth bias, rather than
    refined ones, whose error is noise), and a frequency whose σ̄ is up to about ``δ`` below
    the level may be the exact data's peak: one more Hamiltonian test at ``(1 - CLOSE_PEAKS
    δ)`` times the level gives every interval above it; the local maxima of each interval
    (and those already found) are evaluated accurately, the best is maximised with accurate
    evaluations, and the norm is that value, with uncertainty ``δ``.
    """
    acc = block.accurate(peak)
    if not acc.converged:
        return HinfResult(gamma, peak, iterations, uncertainty=np.inf)
    error = abs(block.sigma_max(peak) / acc.sigma - 1) if np.isfinite(peak) else 0.0
    if error <= ACCEPT_ERROR * rtol:
        norm = max(gamma, (1.0 + 2.0 * rtol) * acc.sigma)
        return HinfResult(norm, peak, iterations, uncertainty=error)
    if not block.refine and abs(block.refined().sigma_max(peak) / acc.sigma - 1) <= max(
        rtol, REFINED_GAIN * error
    ):
        return None  # refined evaluations are far more accurate here: search again with them
    low = gamma / (1.0 + 2.0 * rtol) * (1.0 - CLOSE_PEAKS * error)
    found = list(maxima)
    sigma_d = float(np.linalg.norm(block.d, 2)) if block.d.size else 0.0
    if low > sigma_d * (1.0 + 1e-9):
        iterations += 1
        found += _interval_maxima(block, _crossing_frequencies(block, low), low)
    best_sigma, best_w, width_error = acc.sigma, peak, error
    for _, w in _distinct(sorted((m for m in found if m[0] >= low), reverse=True), peak):
        other = block.accurate(w)
        if not other.converged:
            error = np.inf
        elif other.sigma > best_sigma:
            best_sigma, best_w = other.sigma, w
    parabola = _parabolic_peak(block, best_w, _peak_width(block, best_w, width_error))
    if parabola[0] > best_sigma:
        best_sigma, best_w = parabola
    return HinfResult((1.0 + 2.0 * rtol) * best_sigma, best_w, iterations, uncertainty=error)


#: Plain evaluations per interval of :func:`_interval_maxima` (log-spaced).
INTERVAL_GRID = 64


def _distinct(maxima, peak: float) -> list[tuple[float, float]]:
    """The first :data:`CLOSE_PEAKS_MAX` of ``maxima`` (highest first) whose frequencies
    differ from each other's and from ``peak`` by more than 0.1 % (one per peak)."""
    kept: list[tuple[float, float]] = []
    seen = [peak]
    for sigma, w in maxima:
        if all(abs(w - v) > 1e-3 * max(abs(w), abs(v)) for v in seen):
            kept.append((sigma, w))
            seen.append(w)
        if len(kept) == CLOSE_PEAKS_MAX:
            break
    return kept


def _interval_maxima(
    block: SchurBlock, omegas: np.ndarray, low: float
) -> list[tuple[float, float]]:
    """``(σ̄, ω)`` of the local maxima of the plain σ̄ over the intervals between consecutive
    crossings ``omegas``, ``[ω₁/10, ω₁]`` and ``[ω_k, 10 ω_k]`` (and σ̄ at 0): each interval
    sampled at :data:`INTERVAL_GRID` points, and the highest sampled maxima within 1 % of
    ``low`` (at most ``2 CLOSE_PEAKS_MAX``) polished within their grid step. (An interval
    above the level may hold several maxima; a sharp one rising above the level has
    crossings of its own.)"""
    if omegas.size == 0:
        return []
    edges = [(lo, hi) for lo, hi in itertools.pairwise(omegas) if lo > 0]
    edges += [(omegas[0] / 10, omegas[0]), (omegas[-1], 10 * omegas[-1])]
    sampled = [(block.sigma_max(0.0), 0.0, 0.0)]
    for lo, hi in edges:
        if not (lo > 0 and hi > lo):
            continue
        grid = np.geomspace(lo, hi, INTERVAL_GRID)
        sigma = block.sigma_maxes(grid)
        padded = np.concatenate([[-np.inf], sigma, [-np.inf]])
        peaks = np.flatnonzero((sigma >= padded[:-2]) & (sigma >= padded[2:]))
        step = float(grid[1] / grid[0] - 1.0)
        sampled += [(float(sigma[i]), float(grid[i]), step) for i in peaks]
    sampled = sorted((m for m in sampled if m[0] >= 0.99 * low), reverse=True)
    out = []
    for s, w, step in sampled[: 2 * CLOSE_PEAKS_MAX]:
        out.append(max((s, w), _maximise(block, w, step)) if step > 0 else (s, w))
    return [f for f in out if np.isfinite(f[0])]


#: Rounds of :func:`_parabolic_peak`, each on a bracket ten times narrower.
PARABOLA_ROUNDS = 3


def _parabolic_peak(block: SchurBlock, centre: float, width: float) -> tuple[float, float]:
    """The best accurate ``(σ̄, ω)`` near ``centre`` by successive parabolas: accurate σ̄ at
    ``c · (1 + t · w)`` for ``t = -1, 0, 1`` and at the vertex of the parabola through them
    (clipped to the bracket), then again around the best point with ``w / 10``, for
    :data:`PARABOLA_ROUNDS` rounds. Near a resonance's top σ̄ is a parabola to many digits
    over a bracket well inside it (:func:`_peak_width`)."""
    if not (np.isfinite(centre) and centre > 0 and width > 0):
        return -np.inf, np.nan
    best = (block.accurate(centre).sigma, float(centre))
    for _ in range(PARABOLA_ROUNDS):
        c = best[1]
        f = np.array(
            [
                block.accurate(c * (1.0 - width)).sigma,
                best[0],
                block.accurate(c * (1.0 + width)).sigma,
            ]
        )
        trials = [(f[0], c * (1.0 - width)), best, (f[2], c * (1.0 + width))]
        curvature = f[0] - 2.0 * f[1] + f[2]
        if curvature < 0:
            w = c * (1.0 + float(np.clip(0.5 * (f[0] - f[2]) / curvature, -1.0, 1.0)) * width)
            trials.append((block.accurate(w).sigma, w))
        best = max(trials)
        best = (float(best[0]), float(best[1]))
        width /= 10.0
    return best


def _peak_width(block: SchurBlock, omega: float, error: float) -> float:
    """Relative half-width of the accurate search near ``ω``: the distance to the nearest
    pole (the width of its resonance) times ``CLOSE_PEAKS · √error``, which bounds how far an
    evaluation error ``error`` can move the peak (a smooth bias moves it by ``error`` widths,
    noise by ``√(2 error)``)."""
    if not (np.isfinite(omega) and omega > 0):
        return 0.0
    distance = float(np.min(np.abs(1j * omega - block.form.poles)))
    return float(np.clip(CLOSE_PEAKS * np.sqrt(error) * distance / omega, 1e-12, REFINE_WIDTH))


def _crossing_frequencies(block: SchurBlock, gamma: float) -> np.ndarray:
    """Sorted frequencies ``ω >= 0`` where ``σ(G(jω)) = γ`` for some singular value."""
    A, B, C, D = block.form.a, block.b, block.c, block.d
    m, p = B.shape[1], C.shape[0]
    r = D.T @ D - gamma**2 * np.eye(m)
    s = D @ D.T - gamma**2 * np.eye(p)
    r_inv_bt = np.linalg.solve(r, B.T)
    r_inv_dt_c = np.linalg.solve(r, D.T @ C)
    h11 = A - B @ r_inv_dt_c
    h12 = -gamma * B @ r_inv_bt
    h21 = gamma * C.T @ np.linalg.solve(s, C)
    h22 = -A.T + C.T @ D @ r_inv_bt
    ham = np.block([[h11, h12], [h21, h22]])
    eig = scipy.linalg.eigvals(ham, check_finite=False)
    floor = 1e-12 * max(1.0, float(np.linalg.norm(ham, 1)))
    imaginary = eig[np.abs(eig.real) <= IMAG_TOL * np.abs(eig) + floor]
    omegas = np.unique(np.round(np.abs(imaginary.imag), 12))
    return np.sort(omegas)
