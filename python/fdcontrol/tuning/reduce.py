"""Reduced-order start controllers: balanced truncation of the stable part.

The controller ``(A, B, C, D)`` is split by an ordered real Schur form into its stable and
unstable parts (``Re λ < 0``, or ``|z| < 1`` in discrete time; the Sylvester equation decouples
them); the unstable part is kept whole and the stable part is reduced by square-root balanced
truncation (Laub, Heath, Paige & Ward, IEEE TAC 32(2), 1987), which keeps the largest Hankel
singular values. The tuner then improves the reduced controller against the goals.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from fdcontrol.errors import ParameterError
from fdcontrol.tuning.loops import ControllerMatrices


def balanced_truncation(k: ControllerMatrices, order: int, dt: float | None) -> ControllerMatrices:
    """``k`` reduced to ``order`` states (module docstring).

    Raises
    ------
    ParameterError
        ``order`` is negative, or below the number of unstable controller poles (which are
        kept).
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ParameterError(f"`order` must be an int >= 0, got {order!r}")
    n = k.n
    if order >= n:
        return k
    sort = "iuc" if dt is not None else "lhp"
    t, z, n_stable = scipy.linalg.schur(k.A, output="real", sort=sort)
    n_unstable = n - n_stable
    if order < n_unstable:
        raise ParameterError(
            f"`order` = {order} is below the controller's {n_unstable} unstable poles"
        )
    a11, a12, a22 = t[:n_stable, :n_stable], t[:n_stable, n_stable:], t[n_stable:, n_stable:]
    # decouple: T = [[A11, A12], [0, A22]] -> diag(A11, A22) with x1 += X x2, A11 X - X A22 = -A12
    x = scipy.linalg.solve_sylvester(a11, -a22, -a12)
    b = z.T @ k.B
    c = k.C @ z
    b1 = b[:n_stable] - x @ b[n_stable:]
    b2 = b[n_stable:]
    c1 = c[:, :n_stable]
    c2 = c[:, n_stable:] + c1 @ x
    keep = order - n_unstable
    a1r, b1r, c1r = _square_root_truncation(a11, b1, c1, keep, dt)
    a = scipy.linalg.block_diag(a1r, a22)
    return ControllerMatrices(A=a, B=np.vstack([b1r, b2]), C=np.hstack([c1r, c2]), D=k.D)


def _square_root_truncation(a, b, c, keep: int, dt: float | None):
    if a.shape[0] == 0 or keep >= a.shape[0]:
        return a, b, c
    if dt is None:
        wc = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
        wo = scipy.linalg.solve_continuous_lyapunov(a.T, -c.T @ c)
    else:
        wc = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
        wo = scipy.linalg.solve_discrete_lyapunov(a.T, c.T @ c)
    lc = _psd_factor(wc)
    lo = _psd_factor(wo)
    u, s, vt = np.linalg.svd(lo.T @ lc)
    s_keep = s[:keep]
    inv_root = 1.0 / np.sqrt(np.where(s_keep > 0, s_keep, np.finfo(float).tiny))
    t_right = lc @ vt[:keep].T * inv_root[None, :]
    t_left = (lo @ u[:, :keep] * inv_root[None, :]).T
    return t_left @ a @ t_right, t_left @ b, c @ t_right


def _psd_factor(w: np.ndarray) -> np.ndarray:
    """``L`` with ``L Lᵀ = w`` for a symmetric positive semidefinite ``w`` (by eigenvalues)."""
    vals, vecs = np.linalg.eigh((w + w.T) / 2)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))[None, :]
