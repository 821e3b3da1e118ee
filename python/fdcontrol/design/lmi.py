"""The LMI (12) of Lemma 3.1, with Chilali-Gahinet pole-region LMIs, built and solved in cvxpy.

The plant must have ``D = 0`` here (the loop shift in :mod:`fdcontrol.design.synthesis`
takes care of ``D != 0``). With the residual ``r`` treated as a second controller output and
``e = r - f``, T_inf (9) is a standard output-feedback problem, and (12) is its bounded-real
LMI after the change of variables of Lemma 3.1:

* ``𝒜 = [[A X + B C̃, A + B D̂ C], [Ã, Y A + B̃y C]]``  (the blocks (1,1), (2,1), (2,2) of (12)),
* ``ℬ = [[Bd + B D̂ Dd, Bf + B D̂ Df], [Y Bd + B̃y Dd, Y Bf + B̃y Df]]``,
* ``𝒞 = [[Cz X + Dz C̃, Cz + Dz D̂ C], [C̃r, D̃ry C]]``,
* ``𝒟 = [[Dzd + Dz D̂ Dd, Dz D̂ Df], [D̃ry Dd, D̃ry Df - I]]``,

and (12) reads ``[[𝒜 + 𝒜ᵀ, ℬ, 𝒞ᵀ], [ℬᵀ, -γI, 𝒟ᵀ], [𝒞, 𝒟, -γI]] < 0`` with
``[[X, I], [I, Y]] > 0``. A pole region ``{λ : L + M λ + Mᵀ λ̄ < 0}`` for the closed loop is the
LMI ``L ⊗ 𝒳 + M ⊗ 𝒜 + Mᵀ ⊗ 𝒜ᵀ < 0`` in the same variables, with ``𝒳 = [[X, I], [I, Y]]``
(Chilali & Gahinet, IEEE TAC 41(3), 1996), sharing the Lyapunov matrix with the H∞ LMI.

Strict inequalities are imposed with a margin: ``F(x) <= -margin·I`` and ``𝒳 >= margin·I``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from fdcontrol.errors import SynthesisError


@dataclass(frozen=True)
class LmiPlant:
    """A plant (1)-(3) with ``D = 0``, in the (scaled) coordinates the LMI is solved in."""

    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    Bf: np.ndarray
    C: np.ndarray
    Dd: np.ndarray
    Df: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    Dzd: np.ndarray


@dataclass(frozen=True)
class PoleRegion:
    """Closed-loop pole region, the intersection of the regions whose parameter is set.

    Attributes
    ----------
    alpha
        Minimum decay rate (1/s): ``Re λ <= -alpha``.
    rho
        Maximum pole magnitude (rad/s): ``|λ| <= rho``.
    min_damping
        Minimum damping ratio ``ζ`` in (0, 1]: ``|Im λ| <= tan(acos ζ) |Re λ|``, ``Re λ < 0``.
    """

    alpha: float | None = None
    rho: float | None = None
    min_damping: float | None = None

    def is_empty_constraint(self) -> bool:
        """True when no region is requested."""
        return self.alpha is None and self.rho is None and self.min_damping is None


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


def _sym(m):
    return (m + m.T) / 2


def solve_lmi12(
    p: LmiPlant,
    *,
    gamma: float | None = None,
    region: PoleRegion | None = None,
    strictly_proper: bool = False,
    margin: float = 1e-7,
    xy_bound: bool = False,
    separation: float = 1.0,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
) -> LmiSolution:
    """Solve LMI (12) (plus pole regions) for the plant ``p``.

    Parameters
    ----------
    p
        Plant with ``D = 0``.
    gamma
        ``None``: minimise γ. A number: γ is fixed and the problem is a feasibility problem;
        with ``xy_bound`` the objective is then to minimise ``t`` with ``X <= t I``, ``Y <= t I``
        (a bounded Lyapunov matrix, hence a well-conditioned reconstruction (13)).
    separation
        ``κ >= 1`` in ``[[X, κI], [κI, Y]] >= 0`` (with ``xy_bound``): every eigenvalue of
        ``XY`` is then at least ``κ²``, which keeps ``I - XY`` away from singular. (Bounding
        ``X`` and ``Y`` alone would push them onto ``X = Y⁻¹``, where (13) breaks down.)
    region
        Closed-loop pole region, see :class:`PoleRegion`.
    strictly_proper
        Force ``D̂ = 0`` (a strictly proper control law; the residual keeps its feedthrough).
    margin
        Strictness margin of every inequality (in the solver's coordinates).
    solver, solver_options
        cvxpy solver name and keyword options passed to it.

    Raises
    ------
    SynthesisError
        The solver failed, or reported the problem infeasible.
    """
    t0 = time.perf_counter()
    n, nu = p.B.shape
    ny, nd, nf, nz = p.C.shape[0], p.Bd.shape[1], p.Bf.shape[1], p.Cz.shape[0]
    X = cp.Variable((n, n), symmetric=True, name="X")
    Y = cp.Variable((n, n), symmetric=True, name="Y")
    A_t = cp.Variable((n, n), name="A_tilde")
    By_t = cp.Variable((n, ny), name="By_tilde")
    C_t = cp.Variable((nu, n), name="C_tilde")
    Cr_t = cp.Variable((nf, n), name="Cr_tilde")
    Dry_t = cp.Variable((nf, ny), name="Dry_tilde")
    D_hat = np.zeros((nu, ny)) if strictly_proper else cp.Variable((nu, ny), name="D_hat")
    g = cp.Variable(name="gamma", nonneg=True) if gamma is None else float(gamma)

    ident = np.eye(n)
    a_blk = cp.bmat(
        [
            [p.A @ X + p.B @ C_t, p.A + p.B @ D_hat @ p.C],
            [A_t, Y @ p.A + By_t @ p.C],
        ]
    )
    b_blk = cp.bmat(
        [
            [p.Bd + p.B @ D_hat @ p.Dd, p.Bf + p.B @ D_hat @ p.Df],
            [Y @ p.Bd + By_t @ p.Dd, Y @ p.Bf + By_t @ p.Df],
        ]
    )
    c_blk = cp.bmat(
        [
            [p.Cz @ X + p.Dz @ C_t, p.Cz + p.Dz @ D_hat @ p.C],
            [Cr_t, Dry_t @ p.C],
        ]
    )
    d_blk = cp.bmat(
        [
            [p.Dzd + p.Dz @ D_hat @ p.Dd, p.Dz @ D_hat @ p.Df],
            [Dry_t @ p.Dd, Dry_t @ p.Df - np.eye(nf)],
        ]
    )
    nw, nv = nd + nf, nz + nf
    hinf = cp.bmat(
        [
            [a_blk + a_blk.T, b_blk, c_blk.T],
            [b_blk.T, -g * np.eye(nw), d_blk.T],
            [c_blk, d_blk, -g * np.eye(nv)],
        ]
    )
    x_blk = cp.bmat([[X, ident], [ident, Y]])
    size = 2 * n + nw + nv
    constraints = [
        _sym(hinf) << -margin * np.eye(size),
        _sym(x_blk) >> margin * np.eye(2 * n),
    ]
    constraints += _region_constraints(region, a_blk, x_blk, margin)

    if gamma is None:
        objective = cp.Minimize(g)
    elif xy_bound:
        t = cp.Variable(name="t")
        constraints += [X << t * ident, Y << t * ident]
        if separation > 1.0:
            kappa = separation * ident
            constraints.append(_sym(cp.bmat([[X, kappa], [kappa, Y]])) >> 0)
        objective = cp.Minimize(t)
    else:
        objective = cp.Minimize(0)
    problem = cp.Problem(objective, constraints)
    try:
        with warnings.catch_warnings():
            # An inaccurate solution is reported through `status` and judged by certification.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=solver, **(solver_options or {}))
    except cp.error.SolverError as exc:
        raise SynthesisError(f"LMI (12): solver {solver} failed: {exc}") from exc
    setup = time.perf_counter() - t0
    stats = problem.solver_stats
    solve_seconds = float(stats.solve_time or 0.0) if stats is not None else 0.0
    status = str(problem.status)
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or X.value is None:
        what = f"γ = {gamma:.6g}" if gamma is not None else "minimum γ"
        raise SynthesisError(f"LMI (12) with {what}: solver {solver} returned status {status!r}")
    return LmiSolution(
        X=_sym(X.value),
        Y=_sym(Y.value),
        A_t=A_t.value,
        By_t=By_t.value,
        C_t=C_t.value,
        Cr_t=Cr_t.value,
        D_hat=np.zeros((nu, ny)) if strictly_proper else D_hat.value,
        Dry_t=Dry_t.value,
        gamma=float(g.value) if gamma is None else float(gamma),
        status=status,
        iterations=int(stats.num_iters or 0) if stats is not None else 0,
        setup_seconds=max(setup - solve_seconds, 0.0),
        solve_seconds=solve_seconds,
    )


def _region_constraints(region: PoleRegion | None, a_blk, x_blk, margin: float) -> list:
    """Chilali-Gahinet LMIs for the closed-loop poles, in the variables of (12)."""
    if region is None or region.is_empty_constraint():
        return []
    size = x_blk.shape[0]
    out = []
    if region.alpha is not None:
        out.append(_sym(a_blk + a_blk.T + 2.0 * region.alpha * x_blk) << -margin * np.eye(size))
    if region.rho is not None:
        disc = cp.bmat([[-region.rho * x_blk, a_blk], [a_blk.T, -region.rho * x_blk]])
        out.append(_sym(disc) << -margin * np.eye(2 * size))
    if region.min_damping is not None:
        theta = np.arccos(region.min_damping)
        s, c = np.sin(theta), np.cos(theta)
        sector = cp.bmat(
            [
                [s * (a_blk + a_blk.T), c * (a_blk - a_blk.T)],
                [c * (a_blk.T - a_blk), s * (a_blk + a_blk.T)],
            ]
        )
        out.append(_sym(sector) << -margin * np.eye(2 * size))
    return out
