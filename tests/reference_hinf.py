"""Reference computations for the tests, independent of fdcontrol's own algorithms."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import scipy.linalg
import scipy.stats


def sweep_peak(A, B, C, D, omega: np.ndarray) -> float:
    """Largest singular value of ``C (jωI - A)^{-1} B + D`` over a frequency grid (rad/s)."""
    n = A.shape[0]
    best = np.linalg.norm(D, 2) if D.size else 0.0
    for w in omega:
        g = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
        best = max(best, np.linalg.norm(g, 2))
    return float(best)


def _stabilizing_are(hamiltonian: np.ndarray) -> np.ndarray | None:
    """Stabilising solution ``X = U21 U11⁻¹`` from the stable invariant subspace, or ``None``."""
    n = hamiltonian.shape[0] // 2
    eig = np.linalg.eigvals(hamiltonian)
    if np.min(np.abs(eig.real)) < 1e-9 * max(1.0, np.max(np.abs(eig))):
        return None
    _, u, sdim = scipy.linalg.schur(hamiltonian, sort="lhp")
    if sdim != n:
        return None
    u11, u21 = u[:n, :n], u[n:, :n]
    if np.linalg.cond(u11) > 1e12:
        return None
    x = u21 @ np.linalg.inv(u11)
    return (x + x.T) / 2


def dgkf_admissible(A, B1, B2, C1, C2, gamma: float) -> bool:
    """Doyle-Glover-Khargonekar-Francis (1989) test: is ``gamma`` achievable by output feedback?

    For the normalised problem ``D11 = 0``, ``D12ᵀ[C1 D12] = [0 I]``, ``D21 [B1ᵀ D21ᵀ] = [0 I]``:
    ``γ`` is admissible iff the two Riccati equations have stabilising solutions ``X, Y >= 0``
    and ``ρ(XY) < γ²``.
    """
    h_x = np.block([[A, B1 @ B1.T / gamma**2 - B2 @ B2.T], [-C1.T @ C1, -A.T]])
    h_y = np.block([[A.T, C1.T @ C1 / gamma**2 - C2.T @ C2], [-B1 @ B1.T, -A]])
    x = _stabilizing_are(h_x)
    y = _stabilizing_are(h_y)
    if x is None or y is None:
        return False
    if np.min(np.linalg.eigvalsh(x)) < -1e-9 or np.min(np.linalg.eigvalsh(y)) < -1e-9:
        return False
    return bool(np.max(np.abs(np.linalg.eigvals(x @ y))) < gamma**2)


def dgkf_gamma_opt(A, B1, B2, C1, C2, lo: float = 1e-6, hi: float = 1e6, rtol=1e-7) -> float:
    """Optimal γ of the normalised output-feedback H∞ problem, by bisection on DGKF."""
    assert dgkf_admissible(A, B1, B2, C1, C2, hi)
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if hi / lo > 4 else (lo + hi) / 2
        if dgkf_admissible(A, B1, B2, C1, C2, mid):
            hi = mid
        else:
            lo = mid
    return hi


def modal_system(
    rng,
    n: int,
    m: int,
    p: int,
    zeta: tuple[float, float],
    cond: float = 10.0,
    feedthrough: bool = True,
    decades: tuple[float, float] = (-1.0, 2.0),
):
    """A random stable system ``(A, B, C, D)`` from its modes: complex pairs of damping
    log-uniform in ``zeta = (low, high)`` and natural frequency log-uniform in
    ``10^decades`` rad/s (default 0.1..100), real poles likewise, in the coordinates of a
    similarity ``T = U diag(s) V`` (``U, V`` orthogonal, ``cond(T) <= cond``): the peak's
    sensitivity to rounding stays moderate even at a damping of 1e-5 (for the default
    decades), so double-precision references agree to 1e-7 and better."""
    blocks, k = [], 0
    while k < n:
        if n - k >= 2 and rng.random() < 0.7:
            wn = 10 ** rng.uniform(*decades)
            z = 10 ** rng.uniform(np.log10(zeta[0]), np.log10(zeta[1]))
            wd = wn * np.sqrt(1 - z**2)
            blocks.append(np.array([[-z * wn, wd], [-wd, -z * wn]]))
            k += 2
        else:
            blocks.append(np.array([[-(10 ** rng.uniform(*decades))]]))
            k += 1
    modal = scipy.linalg.block_diag(*blocks)
    u = scipy.stats.ortho_group.rvs(n, random_state=rng) if n > 1 else np.eye(1)
    v = scipy.stats.ortho_group.rvs(n, random_state=rng) if n > 1 else np.eye(1)
    t = u @ np.diag(np.exp(rng.uniform(0, np.log(cond), n))) @ v
    a = t @ modal @ np.linalg.inv(t)
    d = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    return a, rng.standard_normal((n, m)), rng.standard_normal((p, n)), d


def sharp_peak_system(fast_exponent: int, coupling: int):
    """A non-normal 4-state system with a sharp peak, exact in floating point, and its modal
    form.

    Modes: a pair ``-2⁻²² ± 2⁻⁶ j`` (damping 1.5e-5 at 0.0156 rad/s) and real poles
    ``-2^e``, ``-2^(e-1)`` (``e = fast_exponent``), coupled by ``T = L U`` with unit
    triangular ``L``, ``U`` of integer entries ``±coupling`` (so ``T⁻¹`` is an integer matrix):
    ``A = T Λ T⁻¹`` is computed exactly (checked with fractions), and ``(Λ, T⁻¹B, CT, D)``,
    also exact, is a realisation of the same ``G`` whose evaluation is accurate. Returns
    ``((A, B, C, D), (Λ, T⁻¹B, CT, D))``.
    """
    alpha, beta, fast = Fraction(2) ** -22, Fraction(2) ** -6, Fraction(2) ** fast_exponent
    lam = [[-alpha, beta, 0, 0], [-beta, -alpha, 0, 0], [0, 0, -fast, 0], [0, 0, 0, -fast / 2]]
    eye = [[Fraction(int(i == j)) for j in range(4)] for i in range(4)]
    lower, upper = [row[:] for row in eye], [row[:] for row in eye]
    lower_inv, upper_inv = [row[:] for row in eye], [row[:] for row in eye]
    for i, j, v in ((2, 0, coupling), (3, 1, coupling)):
        lower[i][j], lower_inv[i][j] = Fraction(v), Fraction(-v)
    for i, j, v in ((0, 2, coupling), (1, 3, -coupling)):
        upper[i][j], upper_inv[i][j] = Fraction(v), Fraction(-v)
    t, t_inv = _mm(lower, upper), _mm(upper_inv, lower_inv)
    assert _mm(t, t_inv) == eye
    a_exact = _mm(_mm(t, lam), t_inv)
    a = np.array(a_exact, dtype=float)
    assert all(Fraction(a[i, j]) == a_exact[i][j] for i in range(4) for j in range(4))
    b = np.array([[1.0], [0.0], [1.0], [-1.0]])
    c = np.array([[1.0, 1.0, 1.0, 1.0]])
    d = np.zeros((1, 1))
    t_f, t_inv_f = np.array(t, dtype=float), np.array(t_inv, dtype=float)
    return (a, b, c, d), (np.array(lam, dtype=float), t_inv_f @ b, c @ t_f, d)


def _mm(x, y):
    """Exact product of two square matrices of fractions (lists of rows)."""
    n = len(x)
    return [[sum(x[i][k] * y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]
