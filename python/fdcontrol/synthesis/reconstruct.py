"""Controller reconstruction (13) of Lemma 3.1 from a solution of LMI (12).

The factors of ``M Nᵀ = I - X Y`` come from a singular value decomposition,
``I - X Y = U Σ Vᵀ``, ``M = U Σ^½``, ``N = V Σ^½``: both then have condition number
``cond(I - X Y)^½``, the smallest possible for a pair whose product is ``I - X Y``, so
the inversions in (13) lose as little accuracy as the LMI solution allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.solution import LmiSolution


@dataclass(frozen=True)
class ReconstructionReport:
    """2-norm condition numbers met in the reconstruction (large values mean lost digits)."""

    cond_x: float
    cond_y: float
    cond_i_minus_xy: float
    cond_m: float
    cond_n: float


def factor_i_minus_xy(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Square factors ``M``, ``N`` with ``M Nᵀ = I - X Y`` (Lemma 3.1), and the singular values.

    ``I - X Y = U Σ Vᵀ``, ``M = U Σ^½``, ``N = V Σ^½``; returns ``(M, N, diag Σ)``.

    Raises
    ------
    SynthesisError
        ``I - X Y`` is singular to working precision, so (13) has no solution.
    """
    n = X.shape[0]
    u, s, vt = np.linalg.svd(np.eye(n) - X @ Y)
    if s[-1] <= s[0] * np.finfo(float).eps * n:
        raise SynthesisError(
            f"I - XY is singular (condition {s[0] / max(s[-1], 1e-300):.3g}); "
            "back off γ or bound X and Y"
        )
    root = np.sqrt(s)
    return u * root, vt.T * root, s


def reconstruct(p: Problem, sol: LmiSolution) -> tuple[Controller, ReconstructionReport]:
    """Controller (13) for the problem ``p`` (``D22 = 0``) from the LMI solution ``sol``, from
    ``y`` to ``[u; r]`` with the free gains zero
    (:func:`~fdcontrol.runtime.controller.io_controller`).

    ``Ĉ = (C̃ - D̂ C X) M⁻ᵀ``, ``C̄r = (C̃r - D̃ry C X) M⁻ᵀ``, ``B̄y = N⁻¹ (B̃y - Y B D̂)``,
    ``Ā = N⁻¹ (Ã - Y A X - Y B D̂ C X - N B̄y C X - Y B Ĉ Mᵀ) M⁻ᵀ``, with ``M``, ``N`` from
    :func:`factor_i_minus_xy`. The result is in the units of ``p``.

    Raises
    ------
    SynthesisError
        ``I - X Y`` is singular to working precision, so (13) has no solution.
    """
    X, Y = sol.X, sol.Y
    M, N, s = factor_i_minus_xy(X, Y)

    def right_solve_mt(z: np.ndarray) -> np.ndarray:
        """``z M^{-T}``."""
        return np.linalg.solve(M, z.T).T

    D_hat, Dry = sol.D_hat, sol.Dry_t
    c = right_solve_mt(sol.C_t - D_hat @ p.C @ X)
    c_r = right_solve_mt(sol.Cr_t - Dry @ p.C @ X)
    b_y = np.linalg.solve(N, sol.By_t - Y @ p.B @ D_hat)
    inner = (
        sol.A_t - Y @ p.A @ X - Y @ p.B @ D_hat @ p.C @ X - N @ b_y @ p.C @ X - Y @ p.B @ c @ M.T
    )
    a = right_solve_mt(np.linalg.solve(N, inner))
    report = ReconstructionReport(
        cond_x=float(np.linalg.cond(X)),
        cond_y=float(np.linalg.cond(Y)),
        cond_i_minus_xy=float(s[0] / s[-1]),
        cond_m=float(np.linalg.cond(M)),
        cond_n=float(np.linalg.cond(N)),
    )
    return io_controller(a=a, b_y=b_y, c=c, d=D_hat, c_r=c_r, d_ry=Dry), report
