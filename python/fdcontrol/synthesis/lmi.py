"""The LMI (12) of Lemma 3.1, with Chilali-Gahinet pole-region LMIs, built and solved in cvxpy.

The plant must have ``D = 0`` here (the loop shift in :mod:`fdcontrol.synthesis.synthesize`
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

The data are a :class:`~fdcontrol.synthesis.problem.Problem` of the form (9) (its properties
``A, B, Bd, Bf, C, Dd, Df, Cz, Dz, Dzd, dzf``); for a problem in delta form
(``form="delta"``) (12) is replaced by its discrete-time analogue and the pole region by a
disc (:mod:`fdcontrol.synthesis.time_base`).

:func:`solve_lmi12` is six steps, each a function: :func:`lmi12_variables` (the variables of
Lemma 3.1), :func:`lmi12_blocks` (``𝒜, ℬ, 𝒞, 𝒟, 𝒳``), :func:`lmi12_constraints` (LMI (12)),
:func:`region_constraints` (pole regions), :func:`lmi12_objective` and :func:`solve_problem`
(objective and solve), :func:`lmi12_solution` (the values at the solution).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from fdcontrol.errors import InfeasibleError, ParameterError, SynthesisError
from fdcontrol.synthesis import time_base as discrete
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.regions import PoleRegion, disc_radius
from fdcontrol.synthesis.solution import LmiSolution


@dataclass(frozen=True)
class Lmi12Variables:
    """The cvxpy variables of (12): ``X, Y, Ã, B̃y, C̃, C̃r, D̃ry, D̂`` and ``γ``.

    ``D_hat`` is the zero matrix for a strictly proper control law, and ``g`` the float γ
    when γ is given (then (12) is linear in the remaining variables).
    """

    X: cp.Variable
    Y: cp.Variable
    A_t: cp.Variable
    By_t: cp.Variable
    C_t: cp.Variable
    Cr_t: cp.Variable
    Dry_t: cp.Variable
    D_hat: cp.Variable | np.ndarray
    g: cp.Variable | float


@dataclass(frozen=True)
class Lmi12Blocks:
    """The affine blocks ``𝒜, ℬ, 𝒞, 𝒟`` of (12) and ``𝒳 = [[X, I], [I, Y]]``."""

    a: cp.Expression
    b: cp.Expression
    c: cp.Expression
    d: cp.Expression
    x: cp.Expression


def _sym(m):
    return (m + m.T) / 2


def _solved(variable: cp.Variable) -> np.ndarray:
    """The value of ``variable`` after a solve that reported success."""
    value = variable.value
    if value is None:
        raise SynthesisError(f"LMI (12): the solver left {variable.name()} without a value")
    return value


def lmi12_variables(
    p: Problem, gamma: float | None = None, strictly_proper: bool = False
) -> Lmi12Variables:
    """Step 1: the variables of Lemma 3.1 for the plant ``p`` (``X, Y`` are n x n, symmetric).

    ``gamma`` given fixes γ (the H∞ bound on T_inf (9), in the units of ``z`` and ``e`` per
    unit of ``d`` and ``f``); ``strictly_proper`` fixes ``D̂ = 0``.
    """
    n, nu = p.B.shape
    ny, nf = p.C.shape[0], p.Bf.shape[1]
    return Lmi12Variables(
        X=cp.Variable((n, n), symmetric=True, name="X"),
        Y=cp.Variable((n, n), symmetric=True, name="Y"),
        A_t=cp.Variable((n, n), name="A_tilde"),
        By_t=cp.Variable((n, ny), name="By_tilde"),
        C_t=cp.Variable((nu, n), name="C_tilde"),
        Cr_t=cp.Variable((nf, n), name="Cr_tilde"),
        Dry_t=cp.Variable((nf, ny), name="Dry_tilde"),
        D_hat=np.zeros((nu, ny)) if strictly_proper else cp.Variable((nu, ny), name="D_hat"),
        g=cp.Variable(name="gamma", nonneg=True) if gamma is None else float(gamma),
    )


def lmi12_blocks(p: Problem, v: Lmi12Variables) -> Lmi12Blocks:
    """Step 2: the blocks ``𝒜, ℬ, 𝒞, 𝒟`` of (12) (see the module docstring), affine in ``v``."""
    n, nf = p.A.shape[0], p.Bf.shape[1]
    X, Y, D_hat, ident = v.X, v.Y, v.D_hat, np.eye(n)
    a_blk = cp.bmat(
        [
            [p.A @ X + p.B @ v.C_t, p.A + p.B @ D_hat @ p.C],
            [v.A_t, Y @ p.A + v.By_t @ p.C],
        ]
    )
    b_blk = cp.bmat(
        [
            [p.Bd + p.B @ D_hat @ p.Dd, p.Bf + p.B @ D_hat @ p.Df],
            [Y @ p.Bd + v.By_t @ p.Dd, Y @ p.Bf + v.By_t @ p.Df],
        ]
    )
    c_blk = cp.bmat(
        [
            [p.Cz @ X + p.Dz @ v.C_t, p.Cz + p.Dz @ D_hat @ p.C],
            [v.Cr_t, v.Dry_t @ p.C],
        ]
    )
    d_blk = cp.bmat(
        [
            [p.Dzd + p.Dz @ D_hat @ p.Dd, p.dzf + p.Dz @ D_hat @ p.Df],
            [v.Dry_t @ p.Dd, v.Dry_t @ p.Df - np.eye(nf)],
        ]
    )
    x_blk = cp.bmat([[X, ident], [ident, Y]])
    return Lmi12Blocks(a=a_blk, b=b_blk, c=c_blk, d=d_blk, x=x_blk)


def lmi12_constraints(blocks: Lmi12Blocks, g, margin: float, dt: float | None = None) -> list:
    """Step 3: LMI (12), ``[[𝒜 + 𝒜ᵀ, ℬ, 𝒞ᵀ], [ℬᵀ, -γI, 𝒟ᵀ], [𝒞, 𝒟, -γI]] <= -margin·I``, and
    ``𝒳 >= margin·I`` (the second inequality of (12)); ``g`` is γ, variable or float. With
    ``dt`` (delta form of a discrete plant): the discrete analogue ``>= margin·I``
    (:func:`fdcontrol.synthesis.time_base.hinf_blocks`)."""
    a_blk, b_blk, c_blk, d_blk = blocks.a, blocks.b, blocks.c, blocks.d
    nw, nv = b_blk.shape[1], c_blk.shape[0]
    size = a_blk.shape[0] + nw + nv
    x_ok = _sym(blocks.x) >> margin * np.eye(blocks.x.shape[0])
    if dt is not None:
        rows = discrete.hinf_blocks(
            a_blk, b_blk, c_blk, d_blk, blocks.x, g * np.eye(nw), g * np.eye(nv), dt
        )
        return [_sym(cp.bmat(rows)) >> margin * np.eye(size + blocks.x.shape[0]), x_ok]
    hinf = cp.bmat(
        [
            [a_blk + a_blk.T, b_blk, c_blk.T],
            [b_blk.T, -g * np.eye(nw), d_blk.T],
            [c_blk, d_blk, -g * np.eye(nv)],
        ]
    )
    return [_sym(hinf) << -margin * np.eye(size), x_ok]


def region_constraints(
    region: PoleRegion | None, blocks: Lmi12Blocks, margin: float, dt: float | None = None
) -> list:
    """Step 4: Chilali-Gahinet LMIs for the closed-loop poles, in the variables of (12).

    ``𝒜 + 𝒜ᵀ + 2α𝒳 < 0`` (decay rate α, 1/s), ``[[-ρ𝒳, 𝒜], [𝒜ᵀ, -ρ𝒳]] < 0`` (disc of radius
    ρ, rad/s) and the sector of half-angle ``acos ζ`` (damping ζ), each ``<= -margin·I``. With
    ``dt`` (discrete plant, delta form): ``alpha``/``radius`` give the disc ``|z| <= r`` of
    :func:`fdcontrol.synthesis.time_base.disc_radius`, and ``rho``, ``min_damping`` the same disc
    and sector LMIs on the delta block, i.e. regions of ``δ = (z - 1)/dt``
    (:mod:`fdcontrol.synthesis.time_base`).
    """
    if region is None or region.is_empty_constraint():
        return []
    a_blk, x_blk = blocks.a, blocks.x
    size = x_blk.shape[0]
    out = []
    radius = None if dt is None else disc_radius(region.alpha, region.radius, dt)
    if radius is not None and dt is not None:
        rows = discrete.disc_blocks(a_blk, x_blk, radius, dt)
        out.append(_sym(cp.bmat(rows)) >> margin * np.eye(2 * size))
    elif dt is None and region.alpha is not None:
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
    for beta, big in region.discs:
        rows = discrete.general_disc_blocks(a_blk, x_blk, beta, big)
        out.append(_sym(cp.bmat(rows)) >> margin * np.eye(2 * size))
    return out


def lmi12_objective(
    v: Lmi12Variables, gamma: float | None, xy_bound: bool, separation: float
) -> tuple[cp.Minimize, list]:
    """Step 5a: the objective and its extra constraints.

    Minimise γ (``gamma`` is ``None``); or, at a given γ with ``xy_bound``, minimise ``t`` with
    ``X, Y <= t I`` and ``[[X, κI], [κI, Y]] >= 0`` (κ = ``separation`` > 1); otherwise a plain
    feasibility problem.
    """
    if gamma is None:
        return cp.Minimize(v.g), []
    if not xy_bound:
        return cp.Minimize(0), []
    ident = np.eye(v.X.shape[0])
    t = cp.Variable(name="t")
    extra = [v.X << t * ident, v.Y << t * ident]
    if separation > 1.0:
        kappa = separation * ident
        extra.append(_sym(cp.bmat([[v.X, kappa], [kappa, v.Y]])) >> 0)
    return cp.Minimize(t), extra


def solve_problem(
    problem: cp.Problem,
    v: Lmi12Variables,
    gamma: float | None,
    solver: str,
    solver_options: dict | None,
) -> tuple[str, float, int]:
    """Step 5b: run ``solver`` on ``problem``; returns (status, solve seconds, iterations).

    Raises
    ------
    SynthesisError
        The solver failed, or its status is neither optimal nor optimal-inaccurate, or it left
        ``X`` without a value.
    ParameterError
        ``solver_options`` holds a setting ``solver`` does not take.
    """
    try:
        with warnings.catch_warnings():
            # An inaccurate solution is reported through `status` and judged by certification.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=solver, **(solver_options or {}))
    except cp.error.SolverError as exc:
        raise SynthesisError(f"LMI (12): solver {solver} failed: {exc}") from exc
    except TypeError as exc:
        if not solver_options:
            raise
        raise ParameterError(f"`solver_options` for {solver}: {exc}") from exc
    stats = problem.solver_stats
    solve_seconds = float(stats.solve_time or 0.0) if stats is not None else 0.0
    iterations = int(stats.num_iters or 0) if stats is not None else 0
    status = str(problem.status)
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or v.X.value is None:
        what = f"γ = {gamma:.6g}" if gamma is not None else "minimum γ"
        kind = (
            InfeasibleError
            if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
            else SynthesisError
        )
        raise kind(f"LMI (12) with {what}: solver {solver} returned status {status!r}")
    return status, solve_seconds, iterations


def lmi12_solution(
    v: Lmi12Variables, status: str, iterations: int, setup_seconds: float, solve_seconds: float
) -> LmiSolution:
    """Step 6: the variables' values at the solution (``X``, ``Y`` symmetrised)."""
    return LmiSolution(
        X=_sym(_solved(v.X)),
        Y=_sym(_solved(v.Y)),
        A_t=_solved(v.A_t),
        By_t=_solved(v.By_t),
        C_t=_solved(v.C_t),
        Cr_t=_solved(v.Cr_t),
        D_hat=v.D_hat if isinstance(v.D_hat, np.ndarray) else _solved(v.D_hat),
        Dry_t=_solved(v.Dry_t),
        gamma=float(v.g) if isinstance(v.g, float) else float(_solved(v.g)),
        status=status,
        iterations=iterations,
        setup_seconds=max(setup_seconds - solve_seconds, 0.0),
        solve_seconds=solve_seconds,
    )


def solve_lmi12(
    p: Problem,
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
    """Solve LMI (12) (plus pole regions) for the plant ``p``: steps 1-6 of this module.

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
    v = lmi12_variables(p, gamma, strictly_proper)
    blocks = lmi12_blocks(p, v)
    constraints = lmi12_constraints(blocks, v.g, margin, p.delta_dt)
    constraints += region_constraints(region, blocks, margin, p.delta_dt)
    objective, extra = lmi12_objective(v, gamma, xy_bound, separation)
    problem = cp.Problem(objective, constraints + extra)
    status, solve_seconds, iterations = solve_problem(problem, v, gamma, solver, solver_options)
    setup = time.perf_counter() - t0
    return lmi12_solution(v, status, iterations, setup, solve_seconds)
