"""Reference computations for the tests, independent of fdcontrol's own algorithms."""

from __future__ import annotations

import numpy as np
import scipy.linalg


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
