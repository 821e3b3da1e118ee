"""LMI (12) built directly as a sparse conic problem for Clarabel, assembled once per plant.

:func:`solve_lmi12` here has the signature, options and result of
:func:`fdcontrol.synthesis.lmi.solve_lmi12` (the cvxpy path; see its module docstring for the
blocks ``𝒜, ℬ, 𝒞, 𝒟, 𝒳`` of (12) and the pole-region LMIs) but skips cvxpy: every LMI is an
affine map of the stacked variable vector, computed by sparse linear algebra on each
variable's basis and kept in a per-plant cache, so a second solve on the same plant (the
back-off after the γ minimisation, a γ or pole-region sweep) only stacks cached rows, drops
the columns of variables that are fixed, and changes the objective and a few entries of ``b``.

Conic form (Clarabel): ``min qᵀx`` s.t. ``A x + s = b``, ``s ∈ K``. A symmetric LMI
``S(x) = S₀ + Σ xᵢ Sᵢ ⪰ 0`` is ``s = svec S(x)``, i.e. ``b = svec S₀`` and the columns of
``-A`` are ``svec Sᵢ``, with Clarabel's ``PSDTriangleConeT`` convention: the upper triangle
stacked column by column, off-diagonal entries scaled by ``√2`` (checked in the tests).

Matrices are vectorised column-major, ``vec(L M R) = (Rᵀ ⊗ L) vec(M)``; a symmetric variable
is its lower triangle through the duplication matrix ``vec X = 𝒟ₙ vech X``.

:func:`gamma_min_eliminated` is the eliminated (projection-lemma) form of the H∞ LMI in
``X, Y`` and γ only (Gahinet & Apkarian, Int. J. Robust Nonlinear Control 4, 1994): with
``w = [d; f]``, ``z_all = [z; e]``, ``v = [u; r]``, ``e = r - f``, T_inf (9) is the standard
problem ``B1 = [Bd Bf]``, ``B2 = [B 0]``, ``C1 = [Cz; 0]``, ``D11 = [[Dzd, 0], [0, -I]]``,
``D12 = [[Dz, 0], [0, I]]``, ``C2 = C``, ``D21 = [Dd Df]``, ``D22 = 0``; a (proper,
full-order) controller with ``‖T_inf‖∞ < γ`` exists iff for some symmetric ``X, Y``

* ``W_Xᵀ [[A X + X Aᵀ, X C1ᵀ, B1], [C1 X, -γI, D11], [B1ᵀ, D11ᵀ, -γI]] W_X < 0``,
  ``W_X = diag(N_X, I)``, ``N_X`` a basis of ``ker [B2ᵀ D12ᵀ]``;
* ``W_Yᵀ [[Aᵀ Y + Y A, Y B1, C1ᵀ], [B1ᵀ Y, -γI, D11ᵀ], [C1, D11, -γI]] W_Y < 0``,
  ``W_Y = diag(N_Y, I)``, ``N_Y`` a basis of ``ker [C2 D21]``;
* ``[[X, I], [I, Y]] >= 0``.

``X`` and ``Y`` are the ``X`` (in ``A X + B C̃``) and ``Y`` (in ``Y A + B̃y C``) of (12).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, field

import clarabel
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from fdcontrol.errors import InfeasibleError, ParameterError, SynthesisError
from fdcontrol.synthesis import sdp
from fdcontrol.synthesis import time_base as discrete
from fdcontrol.synthesis.affine import (
    Affine,
    Layout,
    Rows,
    bmat,
    psd_rows,
    svec,
    svec_operator,
)
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.regions import PoleRegion, disc_radius
from fdcontrol.synthesis.solution import LmiSolution

__all__ = [
    "clear_cache",
    "gamma_min_eliminated",
    "solve_lmi12",
    "svec",
    "svec_operator",
]

#: Clarabel statuses accepted as a solution, and the (cvxpy) status names reported for them.
_ACCEPTED = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate"}
#: Clarabel statuses that carry a certificate of primal infeasibility.
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")


def _lmi12_layout(p: Problem) -> Layout:
    n, nu = p.B.shape
    ny, nf = p.C.shape[0], p.Bf.shape[1]
    return Layout.build(
        [
            ("X", (n, n), True),
            ("Y", (n, n), True),
            ("A_t", (n, n), False),
            ("By_t", (n, ny), False),
            ("C_t", (nu, n), False),
            ("Cr_t", (nf, n), False),
            ("Dry_t", (nf, ny), False),
            ("D_hat", (nu, ny), False),
            ("g", (1, 1), False),
            ("t", (1, 1), False),
        ]
    )


@dataclass
class _Lmi12Structure:
    """Per-plant cache: the layout, the blocks ``𝒜, 𝒳`` and the rows of each constraint."""

    layout: Layout
    a_blk: Affine
    x_blk: Affine
    rows: dict[tuple, Rows] = field(default_factory=dict)
    dt: float | None = None
    #: Per (region, strictly_proper, margin): the primal-feasible iterates ``(γ, x)`` (full
    #: layout) of the last γ minimisation by the Schur IPM, warm starts of fixed-γ solves.
    paths: dict[tuple, list[tuple[float, np.ndarray]]] = field(default_factory=dict)


def _lmi12_blocks(p: Problem, lay: Layout) -> tuple[Affine, ...]:
    """``𝒜, ℬ, 𝒞, 𝒟, 𝒳`` of (12) (see :mod:`fdcontrol.synthesis.lmi`), affine in ``x``."""
    nv = lay.nvar
    n, nf = p.A.shape[0], p.Bf.shape[1]
    X, Y, D_hat = lay.var("X"), lay.var("Y"), lay.var("D_hat")
    A_t, By_t, C_t = lay.var("A_t"), lay.var("By_t"), lay.var("C_t")
    Cr_t, Dry_t = lay.var("Cr_t"), lay.var("Dry_t")

    def b_dh(left, right):  # left · D̂ · right
        return D_hat.lmul(left).rmul(right)

    a_blk = bmat(
        [
            [X.lmul(p.A) + C_t.lmul(p.B), b_dh(p.B, p.C) + p.A],
            [A_t, Y.rmul(p.A) + By_t.rmul(p.C)],
        ],
        nv,
    )
    b_blk = bmat(
        [
            [b_dh(p.B, p.Dd) + p.Bd, b_dh(p.B, p.Df) + p.Bf],
            [Y.rmul(p.Bd) + By_t.rmul(p.Dd), Y.rmul(p.Bf) + By_t.rmul(p.Df)],
        ],
        nv,
    )
    c_blk = bmat(
        [
            [X.lmul(p.Cz) + C_t.lmul(p.Dz), b_dh(p.Dz, p.C) + p.Cz],
            [Cr_t, Dry_t.rmul(p.C)],
        ],
        nv,
    )
    d_blk = bmat(
        [
            [b_dh(p.Dz, p.Dd) + p.Dzd, b_dh(p.Dz, p.Df) + p.dzf],
            [Dry_t.rmul(p.Dd), Dry_t.rmul(p.Df) - np.eye(nf)],
        ],
        nv,
    )
    x_blk = bmat([[X, np.eye(n)], [np.eye(n), Y]], nv)
    return a_blk, b_blk, c_blk, d_blk, x_blk


def _lmi12_structure(p: Problem) -> _Lmi12Structure:
    """The blocks of (12) and the rows of ``(12) <= -margin·I``, ``𝒳 >= margin·I``, ``γ >= 0``."""
    lay = _lmi12_layout(p)
    nv, nf = lay.nvar, p.Bf.shape[1]
    nw, nz = p.Bd.shape[1] + nf, p.Cz.shape[0] + nf
    a_blk, b_blk, c_blk, d_blk, x_blk = _lmi12_blocks(p, lay)
    s = _Lmi12Structure(layout=lay, a_blk=a_blk, x_blk=x_blk, dt=p.delta_dt)
    if p.delta_dt is not None:
        g_w, g_z = lay.scalar_eye("g", nw), lay.scalar_eye("g", nz)
        blocks = discrete.hinf_blocks(a_blk, b_blk, c_blk, d_blk, x_blk, g_w, g_z, p.delta_dt)
        s.rows[("hinf",)] = psd_rows(bmat(blocks, nv), 1.0)
    else:
        hinf = bmat(
            [
                [a_blk + a_blk.T, b_blk, c_blk.T],
                [b_blk.T, lay.scalar_eye("g", nw, -1.0), d_blk.T],
                [c_blk, d_blk, lay.scalar_eye("g", nz, -1.0)],
            ],
            nv,
        )
        s.rows[("hinf",)] = psd_rows(-hinf, 1.0)
    s.rows[("x",)] = psd_rows(x_blk, 1.0)
    g_col = lay.slices["g"].start
    s.rows[("g>=0",)] = Rows(
        A=sp.csc_matrix(([-1.0], ([0], [g_col])), shape=(1, nv)),
        b0=np.zeros(1),
        bm=np.zeros(1),
        cones=(("nonneg", 1),),
    )
    return s


def _region_rows(s: _Lmi12Structure, region: PoleRegion | None) -> list[Rows]:
    """Chilali-Gahinet LMIs of the region (each ``<= -margin·I``), cached per parameter.

    In delta form (``s.dt`` set) ``alpha``/``radius`` are the disc ``|z| <= r`` and ``rho``,
    ``min_damping`` the continuous LMIs on the delta block (regions of ``δ = (z - 1)/dt``)."""
    if region is None or region.is_empty_constraint():
        return []
    a_blk, x_blk, nv = s.a_blk, s.x_blk, s.layout.nvar
    out = []
    radius = None if s.dt is None else disc_radius(region.alpha, region.radius, s.dt)
    if radius is not None and s.dt is not None:
        key: tuple[str, float] | tuple[str, float, float] = ("disc", radius)
        if key not in s.rows:
            s.rows[key] = psd_rows(bmat(discrete.disc_blocks(a_blk, x_blk, radius, s.dt), nv), 1.0)
        out.append(s.rows[key])
    elif s.dt is None and region.alpha is not None:
        key = ("alpha", float(region.alpha))
        if key not in s.rows:
            s.rows[key] = psd_rows(-(a_blk + a_blk.T + x_blk * (2.0 * region.alpha)), 1.0)
        out.append(s.rows[key])
    if region.rho is not None:
        key = ("rho", float(region.rho))
        if key not in s.rows:
            rx = x_blk * (-region.rho)
            s.rows[key] = psd_rows(-bmat([[rx, a_blk], [a_blk.T, rx]], nv), 1.0)
        out.append(s.rows[key])
    if region.min_damping is not None:
        key = ("sector", float(region.min_damping))
        if key not in s.rows:
            theta = np.arccos(region.min_damping)
            sn, cs = np.sin(theta), np.cos(theta)
            sym_a, skew_a = a_blk + a_blk.T, a_blk - a_blk.T
            sector = bmat([[sym_a * sn, skew_a * cs], [-skew_a * cs, sym_a * sn]], nv)
            s.rows[key] = psd_rows(-sector, 1.0)
        out.append(s.rows[key])
    for beta, big in region.discs:
        key = ("general disc", float(beta), float(big))
        if key not in s.rows:
            blocks = discrete.general_disc_blocks(a_blk, x_blk, beta, big)
            s.rows[key] = psd_rows(bmat(blocks, nv), 1.0)
        out.append(s.rows[key])
    return out


def _xy_rows(s: _Lmi12Structure, separation: float) -> list[Rows]:
    """``X <= tI``, ``Y <= tI`` and, for ``κ > 1``, ``[[X, κI], [κI, Y]] >= 0``."""
    lay = s.layout
    n = lay.shapes["X"][0]
    if ("xy",) not in s.rows:
        t_eye = lay.scalar_eye("t", n)
        bounds = [psd_rows(t_eye - lay.var("X")), psd_rows(t_eye - lay.var("Y"))]
        s.rows[("xy",)] = _stack(bounds)
    out = [s.rows[("xy",)]]
    if separation > 1.0:
        key = ("sep", float(separation))
        if key not in s.rows:
            kappa = separation * np.eye(n)
            coupling = bmat([[lay.var("X"), kappa], [kappa, lay.var("Y")]], lay.nvar)
            s.rows[key] = psd_rows(coupling)
        out.append(s.rows[key])
    return out


def _stack(rows: list[Rows]) -> Rows:
    """Several constraints as one block of rows."""
    return Rows(
        A=sp.vstack([r.A for r in rows], format="csc"),
        b0=np.concatenate([r.b0 for r in rows]),
        bm=np.concatenate([r.bm for r in rows]),
        cones=tuple(c for r in rows for c in r.cones),
    )


# --------------------------------------------------------------------------------------------
# Per-plant cache
# --------------------------------------------------------------------------------------------

_CACHE_SIZE = 16
_cache: OrderedDict[tuple, object] = OrderedDict()


def _plant_key(kind: str, p: Problem) -> tuple:
    names = ("A", "B", "Bd", "Bf", "C", "Dd", "Df", "Cz", "Dz", "Dzd", "dzf")
    mats = [np.ascontiguousarray(getattr(p, k), dtype=float) for k in names]
    return (kind, p.form, p.dt, *((m.shape, m.tobytes()) for m in mats))


def _cached(kind: str, p: Problem, build):
    key = _plant_key(kind, p)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    value = build(p)
    _cache[key] = value
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return value


def clear_cache() -> None:
    """Forget every assembled plant (the next solve assembles again)."""
    _cache.clear()


# --------------------------------------------------------------------------------------------
# Clarabel
# --------------------------------------------------------------------------------------------


#: Clarabel threads (``max_threads``) unless ``solver_options`` says otherwise. Clarabel's
#: default, every core, makes the factorisation's rounding depend on the machine's core
#: count, and on these ill-conditioned problems (a singular H∞ problem's γ_min is an infimum
#: the iterates approach as ``X``, ``Y`` grow) that moved γ_min by 0.06 % (the paper plant at
#: 200 Hz: 0.60258 with 2 threads, 0.60222 with 1) and changed which recovery step
#: succeeded. One thread: the same γ on every machine, and no oversubscription of shared cores.
CLARABEL_THREADS = 1
#: Clarabel settings (through cvxpy) of the dense trust-region QPs, the steps of
#: :func:`fdcontrol.tune` and of the multi-model design (~10³ variables, ~10² dense cuts):
#: one thread as above, and QDLDL instead of the automatic choice, which factors these KKT
#: systems 2-3x slower (``python benchmarks/bench_tune_step.py``: the railway tuner's steps,
#: 2.4-3.2x on 2 shared cores, the steps equal to 4e-8 of the trust radius's unit).
QP_SETTINGS = {"max_threads": CLARABEL_THREADS, "direct_solve_method": "qdldl"}


#: Whether a continuous-time solve with a pole region, no ``solver_options`` and no
#: ``xy_bound`` objective (near γ_min that problem is often infeasible or unbounded, which
#: the IPM only finds out slowly, and Clarabel then fails on as well) goes to the
#: Schur-complement interior-point method of :mod:`fdcontrol.synthesis.sdp` first (Clarabel
#: when that leaves it unsolved). The region LMIs make cones of side ``2n`` and ``4n`` whose dense
#: scaling blocks dominate Clarabel's KKT factorisation; the Schur complement stays the size
#: of the variables (``benchmarks/bench_region.py`` measures both).
REGION_IPM = True


def _settings(solver_options: dict | None) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = CLARABEL_THREADS
    for name, value in (solver_options or {}).items():
        if not hasattr(settings, name):
            raise ParameterError(f"`solver_options`: Clarabel has no setting {name!r}")
        try:
            setattr(settings, name, value)
        except TypeError as exc:
            raise ParameterError(f"`solver_options`: bad value for {name!r}: {exc}") from exc
    return settings


def _clarabel_cones(rows: list[Rows]) -> list:
    make = {"psd": clarabel.PSDTriangleConeT, "nonneg": clarabel.NonnegativeConeT}
    return [make[kind](size) for r in rows for kind, size in r.cones]


@dataclass(frozen=True)
class _ConicResult:
    """A solve of :func:`_solve_conic`: ``clarabel_status`` is the status of the solver that
    solved it (Clarabel's, or the Schur IPM's when it did)."""

    x: np.ndarray
    status: str
    clarabel_status: str
    iterations: int
    solve_seconds: float
    objective: float


def _solve_conic(
    rows: list[Rows],
    keep: np.ndarray,
    fixed: dict[int, float],
    q_full: np.ndarray,
    margin: float,
    solver_options: dict | None,
    what: str,
    ipm: bool = False,
    x0: np.ndarray | None = None,
    path: list | None = None,
) -> _ConicResult:
    """Stack ``rows``, fix the columns in ``fixed`` (moved into ``b``), keep the columns
    ``keep``, and solve ``min q·x``; raises :class:`SynthesisError` unless solved. With
    ``ipm`` the Schur-complement method of :mod:`fdcontrol.synthesis.sdp` solves first;
    Clarabel solves (and classifies) what it leaves unsolved, its time and iterations added
    to the result's."""
    a_full = sp.vstack([r.A for r in rows], format="csc")
    b = np.concatenate([r.b0 + margin * r.bm for r in rows])
    for col, value in fixed.items():
        b = b - value * a_full[:, col].toarray().ravel()
    a = a_full[:, keep]
    a.eliminate_zeros()
    nx = keep.size
    spent = (0.0, 0, "")
    if ipm:
        cones = [c for r in rows for c in r.cones]
        res = sdp.solve(a, b, q_full[keep], cones, x0=x0, path=path)
        if res.status in _ACCEPTED:
            return _ConicResult(
                x=res.x,
                status=f"{_ACCEPTED[res.status]} (Schur IPM)",
                clarabel_status=res.status,
                iterations=res.iterations,
                solve_seconds=res.solve_seconds,
                objective=res.objective,
            )
        spent = (res.solve_seconds, res.iterations, f" (Clarabel after Schur IPM {res.status})")
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((nx, nx)),
        q_full[keep],
        a,
        b,
        _clarabel_cones(rows),
        _settings(solver_options),
    )
    sol = solver.solve()
    raw = str(sol.status)
    raw = raw.split(".")[-1]
    if raw not in _ACCEPTED:
        kind = InfeasibleError if raw in _INFEASIBLE else SynthesisError
        raise kind(f"{what}: Clarabel returned status {raw!r} (direct conic path)")
    return _ConicResult(
        x=np.asarray(sol.x, dtype=float),
        status=_ACCEPTED[raw] + spent[2],
        clarabel_status=raw,
        iterations=int(sol.iterations) + spent[1],
        solve_seconds=float(sol.solve_time) + spent[0],
        objective=float(sol.obj_val),
    )


# --------------------------------------------------------------------------------------------
# LMI (12), full form
# --------------------------------------------------------------------------------------------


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
    """Solve LMI (12) (plus pole regions) for ``p``, straight to Clarabel (no cvxpy).

    Same options and result as :func:`fdcontrol.synthesis.lmi.solve_lmi12`: ``gamma=None``
    minimises γ; a number fixes it (feasibility, or with ``xy_bound`` minimise ``t`` with
    ``X, Y <= tI`` and, for ``separation = κ > 1``, ``[[X, κI], [κI, Y]] >= 0``); ``region``
    adds the Chilali-Gahinet LMIs; ``strictly_proper`` fixes ``D̂ = 0``; every strict
    inequality is imposed with ``margin``. ``solver`` must be ``"CLARABEL"``;
    ``solver_options`` are Clarabel settings (``clarabel.DefaultSettings`` attributes, e.g.
    ``max_iter``, ``tol_gap_rel``), as cvxpy passes them.

    The constraint rows are assembled once per plant (by value of its matrices) and cached;
    ``setup_seconds`` is everything but Clarabel's ``solve_time`` (assembly, or only stacking
    on a cached plant, and Clarabel's own setup). ``status`` is ``"optimal"`` (Clarabel
    ``Solved``) or ``"optimal_inaccurate"`` (``AlmostSolved``), the names cvxpy uses.

    With a pole region in continuous time (and no ``solver_options``, no ``xy_bound``) the
    Schur-complement IPM of :mod:`fdcontrol.synthesis.sdp` solves first (:data:`REGION_IPM`;
    ``status`` then ends in ``"(Schur IPM)"``), and a fixed-γ solve starts from the
    primal-feasible iterate of the last γ minimisation with the largest γ below it.

    Raises
    ------
    ParameterError
        ``solver`` is not Clarabel, or an unknown Clarabel setting.
    SynthesisError
        Any other Clarabel status (infeasible, iteration limit, numerical error, ...); the
        message names it.
    """
    t0 = time.perf_counter()
    if str(solver).upper() != "CLARABEL":
        raise ParameterError(f"the direct conic path solves with Clarabel only, got {solver!r}")
    s = _cached("lmi12", p, _lmi12_structure)
    problem = _lmi12_problem(s, gamma, region, strictly_proper, xy_bound, separation)
    what = f"LMI (12) with γ = {gamma:.6g}" if gamma is not None else "LMI (12), minimum γ"
    ipm = (
        REGION_IPM
        and solver_options is None
        and s.dt is None
        and not xy_bound
        and bool(_region_rows(s, region))
    )
    key = (region, strictly_proper, float(margin))
    path: list | None = [] if ipm and gamma is None else None
    x0 = _warm_start(s, key, problem[1], gamma) if ipm else None
    res = _solve_conic(*problem, margin, solver_options, what, ipm, x0, path)
    if path:
        s.paths[key] = [(x[s.layout.slices["g"].start], x) for x in _full(problem[1], path, s)]
    return _lmi12_solution(s.layout, res, problem, gamma, strictly_proper, t0)


def _full(keep: np.ndarray, path: list, s: _Lmi12Structure) -> list[np.ndarray]:
    """The iterates of ``path`` (``(objective, x)``, ``x`` over the columns ``keep``) in the
    full layout."""
    out = []
    for _, x in path:
        full = np.zeros(s.layout.nvar)
        full[keep] = x
        out.append(full)
    return out


def _warm_start(s, key, keep, gamma) -> np.ndarray | None:
    """A warm start of a fixed-γ solve: the iterate of the last γ minimisation (same region,
    ``strictly_proper``, margin) with the largest γ below ``gamma``. The LMIs only loosen as
    γ grows, so it is strictly feasible at ``gamma`` (the solver checks, and starts cold if
    not)."""
    if gamma is None or key not in s.paths:
        return None
    below = [(g, x) for g, x in s.paths[key] if g < gamma]
    if not below:
        return None
    return max(below, key=lambda item: item[0])[1][keep]


def _lmi12_problem(
    s: _Lmi12Structure,
    gamma: float | None,
    region: PoleRegion | None,
    strictly_proper: bool,
    xy_bound: bool,
    separation: float,
) -> tuple[list[Rows], np.ndarray, dict[int, float], np.ndarray]:
    """The cached rows a solve needs, the columns it keeps, the columns fixed to a value
    (γ when given) and the objective: ``(rows, keep, fixed, q)``."""
    lay = s.layout
    rows = [s.rows[("hinf",)], s.rows[("x",)], *_region_rows(s, region)]
    use_t = gamma is not None and xy_bound
    g_col, t_col = lay.slices["g"].start, lay.slices["t"].start
    drop, fixed = set(), {}
    q = np.zeros(lay.nvar)
    if gamma is None:
        rows.append(s.rows[("g>=0",)])
        q[g_col] = 1.0
    else:
        fixed[g_col] = float(gamma)
        drop.add(g_col)
    if use_t:
        rows.extend(_xy_rows(s, separation))
        q[t_col] = 1.0
    else:
        drop.add(t_col)
    if strictly_proper:
        drop.update(range(lay.slices["D_hat"].start, lay.slices["D_hat"].stop))
    keep = np.setdiff1d(np.arange(lay.nvar), np.fromiter(drop, dtype=np.int64))
    return rows, keep, fixed, q


def _lmi12_solution(
    lay: Layout,
    res: _ConicResult,
    problem: tuple,
    gamma: float | None,
    strictly_proper: bool,
    t0: float,
) -> LmiSolution:
    """The variables of (12) from Clarabel's ``x`` (fixed columns put back)."""
    _, keep, fixed, _ = problem
    x = np.zeros(lay.nvar)
    x[keep] = res.x
    for col, value in fixed.items():
        x[col] = value
    D_hat = lay.value("D_hat", x)
    total = time.perf_counter() - t0
    return LmiSolution(
        X=lay.value("X", x),
        Y=lay.value("Y", x),
        A_t=lay.value("A_t", x),
        By_t=lay.value("By_t", x),
        C_t=lay.value("C_t", x),
        Cr_t=lay.value("Cr_t", x),
        D_hat=np.zeros_like(D_hat) if strictly_proper else D_hat,
        Dry_t=lay.value("Dry_t", x),
        gamma=float(gamma) if gamma is not None else float(x[lay.slices["g"].start]),
        status=res.status,
        iterations=res.iterations,
        setup_seconds=max(total - res.solve_seconds, 0.0),
        solve_seconds=res.solve_seconds,
    )


# --------------------------------------------------------------------------------------------
# Eliminated (projection-lemma) form, γ minimisation in X, Y only
# --------------------------------------------------------------------------------------------


def _null_space(m: np.ndarray) -> np.ndarray:
    """Orthonormal basis of ``ker m`` (columns); ``(m.shape[1], 0)`` if trivial."""
    if m.shape[0] == 0:
        return np.eye(m.shape[1])
    return scipy.linalg.null_space(m)


@dataclass
class _EliminatedStructure:
    layout: Layout
    rows: list[Rows]
    kernel_dims: tuple[int, int]


def _eliminated_structure(p: Problem) -> _EliminatedStructure:
    """The two projected bounded-real LMIs and the coupling LMI, in ``X, Y, γ``."""
    sp_ = p
    n, nw, nza = p.A.shape[0], sp_.B1.shape[1], sp_.C1.shape[0]
    lay = Layout.build([("X", (n, n), True), ("Y", (n, n), True), ("g", (1, 1), False)])
    nv = lay.nvar
    X, Y = lay.var("X"), lay.var("Y")
    n_x = _null_space(np.hstack([sp_.B2.T, sp_.D12.T]))  # (n + nza) x kx
    n_y = _null_space(np.hstack([sp_.C2, sp_.D21]))  # (n + nw) x ky
    # Φ_X = G + Gᵀ with G = [[A X, 0, 0], [C1 X, -γ/2 I, 0], [B1ᵀ, D11ᵀ, -γ/2 I]].
    g_x = bmat(
        [
            [X.lmul(sp_.A), None, None],
            [X.lmul(sp_.C1), lay.scalar_eye("g", nza, -0.5), None],
            [sp_.B1.T, sp_.D11.T, lay.scalar_eye("g", nw, -0.5)],
        ],
        nv,
    )
    w_x = scipy.linalg.block_diag(n_x, np.eye(nw))
    # Φ_Y = G + Gᵀ with G = [[Y A, 0, 0], [B1ᵀ Y, -γ/2 I, 0], [C1, D11, -γ/2 I]].
    g_y = bmat(
        [
            [Y.rmul(sp_.A), None, None],
            [Y.lmul(sp_.B1.T), lay.scalar_eye("g", nw, -0.5), None],
            [sp_.C1, sp_.D11, lay.scalar_eye("g", nza, -0.5)],
        ],
        nv,
    )
    w_y = scipy.linalg.block_diag(n_y, np.eye(nza))
    rows = []
    for g_blk, w in ((g_x, w_x), (g_y, w_y)):
        h = g_blk.lmul(w.T).rmul(w)
        rows.append(psd_rows(-(h + h.T), 1.0))
    rows.append(psd_rows(bmat([[X, np.eye(n)], [np.eye(n), Y]], nv)))
    g_col = lay.slices["g"].start
    rows.append(
        Rows(
            A=sp.csc_matrix(([-1.0], ([0], [g_col])), shape=(1, nv)),
            b0=np.zeros(1),
            bm=np.zeros(1),
            cones=(("nonneg", 1),),
        )
    )
    return _EliminatedStructure(lay, rows, (n_x.shape[1], n_y.shape[1]))


def gamma_min_eliminated(
    p: Problem, *, margin: float = 1e-7, solver_options: dict | None = None
) -> tuple[float, np.ndarray, np.ndarray, dict]:
    """Minimum γ of the H∞ problem T_inf (9) by the eliminated LMIs in ``X, Y`` only.

    Equal to the minimum γ of (12) without pole region and with ``D̂`` free (the projection
    lemma removes the controller variables exactly); much smaller: ``2·n(n+1)/2 + 1``
    variables, LMIs of sizes ``kx + nw``, ``ky + nz_all`` and ``2n`` (``kx, ky`` the kernel
    dimensions). The two projected LMIs are imposed ``<= -margin·I`` and the coupling LMI
    ``>= 0``. No controller is returned: to reconstruct one, solve (12) at a γ above this.

    Returns
    -------
    (gamma, X, Y, info)
        ``info`` holds ``status`` (as in :func:`solve_lmi12`), ``clarabel_status``,
        ``iterations``, ``setup_seconds``, ``solve_seconds``, ``kernel_dims`` ``(kx, ky)`` and
        ``lmi_sizes``.

    Raises
    ------
    SynthesisError
        Clarabel did not solve the problem (the message names its status).
    """
    t0 = time.perf_counter()
    s = _cached("eliminated", p, _eliminated_structure)
    lay = s.layout
    q = np.zeros(lay.nvar)
    q[lay.slices["g"].start] = 1.0
    keep = np.arange(lay.nvar)
    res = _solve_conic(s.rows, keep, {}, q, margin, solver_options, "eliminated H∞ LMIs, minimum γ")
    total = time.perf_counter() - t0
    info = {
        "status": res.status,
        "clarabel_status": res.clarabel_status,
        "iterations": res.iterations,
        "setup_seconds": max(total - res.solve_seconds, 0.0),
        "solve_seconds": res.solve_seconds,
        "kernel_dims": s.kernel_dims,
        "lmi_sizes": tuple(size for r in s.rows for kind, size in r.cones if kind == "psd"),
    }
    gamma = float(res.x[lay.slices["g"].start])
    return gamma, lay.value("X", res.x), lay.value("Y", res.x), info
