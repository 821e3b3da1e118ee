"""The variables of LMI (12) at a solution: what a solve returns and (13) reconstructs from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LmiSolution:
    """Variables of (12) at the solution, with solver information.

    ``A_t, By_t, C_t, Cr_t`` are the paper's ``Ã, B̃y, C̃, C̃r``; ``D_hat`` is ``D̂`` and
    ``Dry_t`` is ``D̃ry`` (= ``D̂ry + D̂ru D̂``).
    """

    X: np.ndarray
    Y: np.ndarray
    A_t: np.ndarray
    By_t: np.ndarray
    C_t: np.ndarray
    Cr_t: np.ndarray
    D_hat: np.ndarray
    Dry_t: np.ndarray
    gamma: float
    status: str
    iterations: int
    setup_seconds: float
    solve_seconds: float
