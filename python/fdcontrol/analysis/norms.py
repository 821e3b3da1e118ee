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

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from fdcontrol._arrays import as_matrix, matrix_dims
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
        ``‖G‖∞`` (``inf`` for an unstable system): at most ``2·rtol`` above the largest
        computed ``σ̄(G(jω))``, and no computed ``σ̄`` found above it, so that a certificate
        built on it errs on the safe side. Its accuracy is that of evaluating ``G(jω)``: for
        extremely lightly damped, high-gain systems (damping ``< 1e-4``, gains ``> 1e6``) two
        equivalent realisations can differ by ``1e-3`` relative at the peak.
    frequency
        A frequency in rad/s where the peak is attained (``inf`` when the peak is ``σ̄(D)`` at
        infinite frequency, ``nan`` for an unstable system).
    iterations
        Number of Hamiltonian eigenvalue problems solved.
    converged
        ``False`` when ``max_iterations`` ran out before the level iteration stopped: ``norm``
        is then only a lower bound, and no certificate may rest on it.
    """

    norm: float
    frequency: float
    iterations: int
    converged: bool = True


#: (row, column) dimensions of ``A, B, C, D``: ``n`` states, ``m`` inputs, ``p`` outputs.
SYSTEM_DIMS = {"A": ("n", "n"), "B": ("n", "m"), "C": ("p", "n"), "D": ("p", "m")}


def _check_system(A, B, C, D) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    given = {"A": A, "B": B, "C": C, "D": D}
    matrices = {key: as_matrix(key, value) for key, value in given.items()}
    matrix_dims(matrices, SYSTEM_DIMS)
    return matrices["A"], matrices["B"], matrices["C"], matrices["D"]


def is_stable(A, margin: float = 0.0) -> bool:
    """True when every eigenvalue of ``A`` has real part ``< -margin`` (continuous time)."""
    A = as_matrix("A", A)
    if A.size == 0:
        return True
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


def _sigma_maxes(A, B, C, D, omega: np.ndarray) -> np.ndarray:
    """``σ̄(G(jω))`` at each frequency of ``omega`` (zeros for an empty ``G``)."""
    g = _freqresp(A, B, C, D, np.asarray(omega, dtype=float))
    if g.shape[1] == 0 or g.shape[2] == 0:
        return np.zeros(g.shape[0])
    return np.linalg.svd(g, compute_uv=False)[:, 0]


def _sigma_max(A, B, C, D, w: float) -> float:
    return float(_sigma_maxes(A, B, C, D, np.array([w]))[0])


def hinf_norm(A, B, C, D, *, rtol: float = 1e-9) -> float:
    """H∞ norm ``sup_ω σ̄(C (jωI - A)^{-1} B + D)`` of a continuous-time system.

    Parameters
    ----------
    A, B, C, D
        State-space matrices, shapes ``(n, n), (n, m), (p, n), (p, m)``.
    rtol
        Relative accuracy: the result lies in ``[‖G‖∞, (1 + 2 rtol) ‖G‖∞]``.

    Returns
    -------
    float
        The norm, or ``inf`` when ``A`` has an eigenvalue with ``Re λ >= 0``.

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
    try:
        with np.errstate(over="raise"):
            result = _hinf_peak(A, B, C, D, rtol, max_iterations)
    except (OverflowError, FloatingPointError, np.linalg.LinAlgError) as exc:
        raise _overflow(A, B, C, D, exc) from exc
    if np.isinf(result.norm) and np.isnan(result.frequency):
        return result  # unstable: the norm is infinite by definition
    if not np.isfinite(result.norm):
        raise _overflow(A, B, C, D, OverflowError("the peak gain is not finite"))
    return result


def _overflow(A, B, C, D, exc: BaseException) -> NumericalError:
    largest = max((float(np.max(np.abs(m))) for m in (A, B, C, D) if m.size), default=0.0)
    return NumericalError(
        f"hinf_norm: the computation fails in float64 ({exc}); the largest entry of A, B, C, "
        f"D is {largest:.3g}: rescale the system's units (states, inputs, outputs, time) so "
        "that its gains and rates are far below 1e150"
    )


def _hinf_peak(A, B, C, D, rtol, max_iterations) -> HinfResult:
    """The Bruinsma-Steinbuch iteration on checked matrices."""
    if not (isinstance(rtol, int | float) and np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"`rtol` = {rtol!r} is invalid: it must lie in (0, 1)")
    if not (isinstance(max_iterations, int | np.integer) and max_iterations >= 1):
        raise ParameterError(f"`max_iterations` = {max_iterations!r} is invalid: need an int >= 1")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    sigma_d = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if n == 0 or m == 0 or p == 0:
        return HinfResult(sigma_d, np.inf, 0)
    # Balancing is a diagonal similarity: it leaves G(s) unchanged and helps every eigensolve.
    A, T = scipy.linalg.matrix_balance(A, permute=False)
    B = np.linalg.solve(T, B)
    C = C @ T
    poles = np.linalg.eigvals(A)
    if np.max(poles.real) >= 0:
        return HinfResult(np.inf, np.nan, 0)

    # Initial lower bound (Bruinsma & Steinbuch, step 1, extended): σ̄ at zero frequency, at
    # every pole magnitude and damped frequency, and on a logarithmic grid around them. A
    # level close to σ̄(D) makes the Hamiltonian ill-conditioned (DᵀD - γ²I nearly singular)
    # and its imaginary eigenvalues unreliable, so the iteration starts as high as cheap
    # evaluations allow.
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
    sigmas = _sigma_maxes(A, B, C, D, candidates)
    if sigmas.size and sigmas.max() > gamma_lb:
        best = int(np.argmax(sigmas))
        gamma_lb, peak = float(sigmas[best]), float(candidates[best])
    if gamma_lb == 0.0:
        return HinfResult(0.0, np.inf, 0)

    iterations = 0
    while True:
        if iterations == max_iterations:
            return HinfResult(gamma_lb * (1.0 + 2.0 * rtol), peak, iterations, converged=False)
        iterations += 1
        gamma = (1.0 + 2.0 * rtol) * gamma_lb
        omegas = _crossing_frequencies(A, B, C, D, gamma)
        best_sigma, best_w = _best_between(A, B, C, D, omegas)
        if best_sigma <= gamma:
            # No test point rose above the level. Crossings at a sharp peak come from nearly
            # coalescing eigenvalues, accurate only to about √eps, and may straddle the true
            # interval; a peak may also hide between crossings that were missed. So maximise
            # σ̄ locally around each crossing, each lightly damped pole and the peak so far
            # before accepting the level as an upper bound.
            best_sigma, best_w = _local_refinement(A, B, C, D, omegas, poles, peak)
        if best_sigma <= gamma:
            return HinfResult(gamma, peak, iterations)
        gamma_lb, peak = best_sigma, best_w


def _best_between(A, B, C, D, omegas: np.ndarray) -> tuple[float, float]:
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
    sigmas = _sigma_maxes(A, B, C, D, tests)
    best = int(np.argmax(sigmas))
    return float(sigmas[best]), float(tests[best])


#: Relative half-width of the neighbourhoods searched by :func:`_local_refinement`.
REFINE_WIDTH = 1e-2


def _local_refinement(A, B, C, D, omegas, poles, peak) -> tuple[float, float]:
    """Largest local maximum of σ̄ near the crossings, the lightly damped poles and ``peak``."""
    centres = list(omegas)
    damping = -poles.real / np.abs(poles)
    light = (damping < 0.2) & (poles.imag > 0)
    centres += list(np.abs(poles[light]))
    widths = [REFINE_WIDTH] * len(omegas) + list(np.maximum(3 * damping[light], REFINE_WIDTH))
    if np.isfinite(peak) and peak > 0:
        centres.append(peak)
        widths.append(REFINE_WIDTH)
    best_sigma, best_w = -np.inf, np.nan
    for centre, width in zip(centres, widths, strict=True):
        if not centre > 0:
            continue
        result = scipy.optimize.minimize_scalar(
            lambda log_w: -_sigma_max(A, B, C, D, float(np.exp(log_w))),
            bounds=(np.log(centre) + np.log1p(-min(width, 0.5)), np.log(centre) + np.log1p(width)),
            method="bounded",
            options={"xatol": 1e-12},
        )
        if -result.fun > best_sigma:
            best_sigma, best_w = float(-result.fun), float(np.exp(result.x))
    return best_sigma, best_w


def _crossing_frequencies(A, B, C, D, gamma: float) -> np.ndarray:
    """Sorted frequencies ``ω >= 0`` where ``σ(G(jω)) = γ`` for some singular value."""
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
    eig = scipy.linalg.eigvals(ham)
    floor = 1e-12 * max(1.0, float(np.linalg.norm(ham, 1)))
    imaginary = eig[np.abs(eig.real) <= IMAG_TOL * np.abs(eig) + floor]
    omegas = np.unique(np.round(np.abs(imaginary.imag), 12))
    return np.sort(omegas)
