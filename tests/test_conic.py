"""The direct conic path (fdcontrol.synthesis.conic) against the cvxpy path, and checked alone.

Independent checks: LMI (12) and the pole-region LMIs are evaluated here with numpy from the
returned variables, written from the paper's 6 x 6 block form (not from the code under test);
the svec convention is checked on a hand example solved by Clarabel; the eliminated form is
checked against the full form and by evaluating its own LMIs.

Random plants: "well-posed" cases are seeds whose γ-optimal ``X, Y`` are bounded (norm below
1e3); there every path reaches Clarabel's full accuracy and the γ agree to 1e-5. At an
ill-posed optimum (``X`` or ``Y`` unbounded, as for the paper plant) the γ-minimisation stops
at an accuracy of about 1e-3 in γ whichever path builds it, so there the tests compare
loosely and check one-sided bounds that must hold exactly.
"""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

from engine_helpers import problem_of, solver_problem
from fdcontrol.errors import ParameterError, SynthesisError
from fdcontrol.synthesis import conic
from fdcontrol.synthesis import lmi as cvx
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.regions import PoleRegion

# --------------------------------------------------------------------------------------------
# Plants
# --------------------------------------------------------------------------------------------


def random_lmi_plant(n: int, seed: int, unstable: bool, rank_deficient: bool) -> Problem:
    """Random plant with D = 0: nu = 2, ny = 3, nd = 2, nf = 2, nz = 3.

    ``rank_deficient``: ``Dz`` of rank 1 and ``Dd = 0`` with a zero row in ``Df``.
    """
    rng = np.random.default_rng(seed)
    nu, ny, nd, nf, nz = 2, 3, 2, 2, 3
    a = rng.standard_normal((n, n)) / np.sqrt(n) + (0.3 if unstable else -1.0) * np.eye(n)
    dz = rng.standard_normal((nz, nu))
    dd = rng.standard_normal((ny, nd))
    df = rng.standard_normal((ny, nf))
    if rank_deficient:
        dz[:, 1] = 0.0
        dz[2:] = 0.0
        dd[:] = 0.0
        df[2:] = 0.0
    return problem_of(
        A=a,
        B=rng.standard_normal((n, nu)),
        Bd=rng.standard_normal((n, nd)),
        Bf=rng.standard_normal((n, nf)),
        C=rng.standard_normal((ny, n)),
        Dd=dd,
        Df=df,
        Cz=rng.standard_normal((nz, n)),
        Dz=dz,
        Dzd=0.1 * rng.standard_normal((nz, nd)),
    )


def _case(n, unstable, rank_deficient, seed):
    return random_lmi_plant(
        n, 1000 * n + 100 * unstable + 10 * rank_deficient + seed, unstable, rank_deficient
    )


#: (n, unstable A, rank-deficient Dz/Dd, seed) with a well-posed γ optimum.
WELL_POSED = [
    (3, False, False, 1),
    (3, True, False, 0),
    (5, False, True, 0),
    (5, True, False, 2),
    (8, False, True, 1),
    (12, False, False, 0),
]
#: Cases whose γ optimum is ill-posed (unbounded X or Y): only loose / one-sided checks.
ILL_POSED = [(3, True, True, 0), (6, True, True, 1), (10, True, False, 0)]


@pytest.fixture(scope="module")
def paper_lmi_plant() -> Problem:
    """The paper plant with D = 0, scaled as synthesis scales it (its base chain)."""
    from fdcontrol_railway import paper_plant

    plant = paper_plant()
    return solver_problem(plant.replace(D=np.zeros_like(plant.D)))[1]


# --------------------------------------------------------------------------------------------
# Independent numpy evaluation of the LMIs
# --------------------------------------------------------------------------------------------


def lmi12_matrix(p: Problem, s, gamma: float) -> np.ndarray:
    """The left side of (12), the paper's 6 x 6 block form, from the solution ``s``."""
    X, Y, Dh, Dry = s.X, s.Y, s.D_hat, s.Dry_t
    nd, nf, nz = p.Bd.shape[1], p.Bf.shape[1], p.Cz.shape[0]
    ga = [gamma * np.eye(k) for k in (nd, nf, nz, nf)]
    r1 = p.A @ X + p.B @ s.C_t
    r2 = Y @ p.A + s.By_t @ p.C
    lower = [
        [r1 + r1.T],
        [s.A_t + (p.A + p.B @ Dh @ p.C).T, r2 + r2.T],
        [(p.Bd + p.B @ Dh @ p.Dd).T, (Y @ p.Bd + s.By_t @ p.Dd).T, -ga[0]],
        [(p.Bf + p.B @ Dh @ p.Df).T, (Y @ p.Bf + s.By_t @ p.Df).T, np.zeros((nf, nd)), -ga[1]],
        [
            p.Cz @ X + p.Dz @ s.C_t,
            p.Cz + p.Dz @ Dh @ p.C,
            p.Dzd + p.Dz @ Dh @ p.Dd,
            p.Dz @ Dh @ p.Df,
            -ga[2],
        ],
        [s.Cr_t, Dry @ p.C, Dry @ p.Dd, Dry @ p.Df - np.eye(nf), np.zeros((nf, nz)), -ga[3]],
    ]
    sizes = [blk.shape[0] for blk in (r1, r2, ga[0], ga[1], ga[2], ga[3])]
    full = np.zeros((sum(sizes), sum(sizes)))
    off = np.cumsum([0, *sizes])
    for i, row in enumerate(lower):
        for j, blk in enumerate(row):
            full[off[i] : off[i + 1], off[j] : off[j + 1]] = blk
    return np.tril(full) + np.tril(full, -1).T


def script_a(p: Problem, s) -> np.ndarray:
    """``𝒜 = [[A X + B C̃, A + B D̂ C], [Ã, Y A + B̃y C]]``."""
    return np.block(
        [
            [p.A @ s.X + p.B @ s.C_t, p.A + p.B @ s.D_hat @ p.C],
            [s.A_t, s.Y @ p.A + s.By_t @ p.C],
        ]
    )


def script_x(s) -> np.ndarray:
    n = s.X.shape[0]
    return np.block([[s.X, np.eye(n)], [np.eye(n), s.Y]])


def region_matrices(p: Problem, s, region: PoleRegion) -> list[np.ndarray]:
    """Chilali-Gahinet LMIs (each must be negative definite)."""
    a, x = script_a(p, s), script_x(s)
    out = []
    if region.alpha is not None:
        out.append(a + a.T + 2 * region.alpha * x)
    if region.rho is not None:
        out.append(np.block([[-region.rho * x, a], [a.T, -region.rho * x]]))
    if region.min_damping is not None:
        th = np.arccos(region.min_damping)
        sn, cs = np.sin(th), np.cos(th)
        out.append(np.block([[sn * (a + a.T), cs * (a - a.T)], [cs * (a.T - a), sn * (a + a.T)]]))
    return out


def assert_negative(m: np.ndarray, rel: float = 1e-6) -> None:
    m = (m + m.T) / 2
    top = np.linalg.eigvalsh(m)[-1]
    assert top <= rel * max(1.0, np.abs(m).max()), f"largest eigenvalue {top:.3g} > 0"


def assert_solution_feasible(p: Problem, s, region: PoleRegion | None = None) -> None:
    """LMI (12) < 0, 𝒳 > 0, and the region LMIs, from the returned variables."""
    assert_negative(lmi12_matrix(p, s, s.gamma))
    assert_negative(-script_x(s))
    for m in region_matrices(p, s, region or PoleRegion()):
        assert_negative(m)


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), abs(b))


# --------------------------------------------------------------------------------------------
# svec convention
# --------------------------------------------------------------------------------------------


def test_svec_hand_example():
    m = np.array([[1.0, 2.0, 4.0], [2.0, 3.0, 5.0], [4.0, 5.0, 6.0]])
    r2 = np.sqrt(2.0)
    # upper triangle, column by column, off-diagonals times √2
    expected = np.array([1.0, r2 * 2.0, 3.0, r2 * 4.0, r2 * 5.0, 6.0])
    np.testing.assert_allclose(conic.svec(m), expected, rtol=0, atol=1e-15)
    w = conic.svec_operator(3)
    np.testing.assert_allclose(w @ m.ravel(order="F"), expected, rtol=0, atol=1e-15)
    # non-symmetric input: the operator takes the symmetric part
    q = np.arange(9.0).reshape(3, 3)
    np.testing.assert_allclose(w @ q.ravel(order="F"), conic.svec((q + q.T) / 2), atol=1e-14)


def test_svec_is_clarabels_psd_triangle():
    """min x s.t. M0 + x I ⪰ 0 in Clarabel with our svec: x = -λ_min(M0).

    A different ordering (e.g. row by row) or scaling of the triangle hands Clarabel another
    matrix with another λ_min (checked: the row-by-row layout gives a different answer).
    """
    m0 = np.array([[2.0, 1.0, -3.0], [1.0, 2.0, 0.5], [-3.0, 0.5, 1.0]])
    settings = clarabel.DefaultSettings()
    settings.verbose = False

    def solve(b):
        a = -sp.csc_matrix(conic.svec(np.eye(3))[:, None])
        sol = clarabel.DefaultSolver(
            sp.csc_matrix((1, 1)),
            np.array([1.0]),
            a,
            b,
            [clarabel.PSDTriangleConeT(3)],
            settings,
        ).solve()
        assert str(sol.status) == "Solved"
        return sol.x[0]

    assert solve(conic.svec(m0)) == pytest.approx(-np.linalg.eigvalsh(m0)[0], abs=1e-7)
    r, c = np.triu_indices(3)  # row-by-row upper triangle: not Clarabel's layout
    wrong = np.where(r == c, 1.0, np.sqrt(2.0)) * m0[r, c]
    assert abs(solve(wrong) + np.linalg.eigvalsh(m0)[0]) > 1e-3


# --------------------------------------------------------------------------------------------
# Full form against cvxpy
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", WELL_POSED, ids=str)
def test_gamma_min_matches_cvxpy(case):
    p = _case(*case)
    ref = cvx.solve_lmi12(p)
    fast = conic.solve_lmi12(p)
    assert fast.status == "optimal"
    assert rel(fast.gamma, ref.gamma) < 1e-5
    assert_solution_feasible(p, fast)
    assert fast.iterations > 0 and fast.solve_seconds > 0 and fast.setup_seconds >= 0


@pytest.mark.parametrize("case", ILL_POSED, ids=str)
def test_gamma_min_ill_posed_loosely(case):
    p = _case(*case)
    ref = cvx.solve_lmi12(p)
    fast = conic.solve_lmi12(p)
    assert rel(fast.gamma, ref.gamma) < 2e-2
    assert_solution_feasible(p, fast)


REGIONS = [
    PoleRegion(alpha=0.5),
    PoleRegion(rho=8.0),
    PoleRegion(min_damping=0.5),
    PoleRegion(alpha=0.2, rho=10.0, min_damping=0.3),
]


@pytest.mark.parametrize("region", REGIONS, ids=repr)
@pytest.mark.parametrize("case", [WELL_POSED[0], WELL_POSED[3]], ids=str)
def test_region_matches_cvxpy(case, region):
    p = _case(*case)
    ref = cvx.solve_lmi12(p, region=region)
    fast = conic.solve_lmi12(p, region=region)
    assert rel(fast.gamma, ref.gamma) < 1e-4
    assert fast.gamma >= conic.solve_lmi12(p).gamma * (1 - 1e-6)  # a region never helps
    assert_solution_feasible(p, fast, region)


def test_strictly_proper_matches_cvxpy():
    p = _case(*WELL_POSED[1])
    ref = cvx.solve_lmi12(p, strictly_proper=True)
    fast = conic.solve_lmi12(p, strictly_proper=True)
    assert np.all(fast.D_hat == 0.0)
    assert rel(fast.gamma, ref.gamma) < 1e-4
    assert_solution_feasible(p, fast)


@pytest.mark.parametrize("separation", [1.0, 1.1])
def test_fixed_gamma_xy_bound_matches_cvxpy(separation):
    p = _case(*WELL_POSED[4])
    gamma = 1.05 * conic.solve_lmi12(p).gamma
    ref = cvx.solve_lmi12(p, gamma=gamma, xy_bound=True, separation=separation)
    fast = conic.solve_lmi12(p, gamma=gamma, xy_bound=True, separation=separation)
    assert fast.gamma == gamma

    def t_of(s):  # the objective t = max(λmax X, λmax Y) at the optimum
        return max(np.linalg.eigvalsh(s.X)[-1], np.linalg.eigvalsh(s.Y)[-1])

    assert rel(t_of(fast), t_of(ref)) < 1e-4
    assert_solution_feasible(p, fast)
    if separation > 1:
        n = p.A.shape[0]
        k = separation * np.eye(n)
        assert_negative(-np.block([[fast.X, k], [k, fast.Y]]))


def test_fixed_gamma_feasibility_and_region():
    p = _case(*WELL_POSED[3])
    region = PoleRegion(alpha=0.2, rho=10.0)
    gamma = 1.1 * conic.solve_lmi12(p, region=region).gamma
    fast = conic.solve_lmi12(p, gamma=gamma, region=region)
    assert fast.gamma == gamma
    assert_solution_feasible(p, fast, region)
    # and with the back-off objective of synthesis
    backed = conic.solve_lmi12(p, gamma=gamma, region=region, xy_bound=True, separation=1.1)
    assert_solution_feasible(p, backed, region)


def test_margin_is_imposed():
    p = _case(*WELL_POSED[0])
    s = conic.solve_lmi12(p, gamma=2.0 * conic.solve_lmi12(p).gamma, margin=1e-2)
    assert np.linalg.eigvalsh(lmi12_matrix(p, s, s.gamma))[-1] <= -1e-2 * (1 - 1e-6)
    assert np.linalg.eigvalsh(script_x(s))[0] >= 1e-2 * (1 - 1e-6)


def test_paper_plant_matches_cvxpy(paper_lmi_plant):
    p = paper_lmi_plant
    ref = cvx.solve_lmi12(p)
    fast = conic.solve_lmi12(p)
    # ill-posed optimum (‖Y‖ ~ 3e4): both stop within ~1e-3 of each other
    assert rel(fast.gamma, ref.gamma) < 2e-3
    assert_solution_feasible(p, fast)
    region = PoleRegion(alpha=0.5, min_damping=0.2)
    ref_r = cvx.solve_lmi12(p, region=region)
    fast_r = conic.solve_lmi12(p, region=region)
    assert rel(fast_r.gamma, ref_r.gamma) < 1e-3
    assert_solution_feasible(p, fast_r, region)


# --------------------------------------------------------------------------------------------
# Cache and errors
# --------------------------------------------------------------------------------------------


def test_cache_reused_and_not_stale():
    conic.clear_cache()
    p = _case(*WELL_POSED[0])
    first = conic.solve_lmi12(p)
    key = conic._plant_key("lmi12", p)
    structure = conic._cache[key]
    again = conic.solve_lmi12(p, gamma=1.1 * first.gamma, xy_bound=True)
    assert conic._cache[key] is structure
    assert ("xy",) in structure.rows
    # a changed plant is a different entry, with its own answer
    q = p.with_matrices(A=p.A - 0.5 * np.eye(p.A.shape[0]))
    changed = conic.solve_lmi12(q)
    assert rel(changed.gamma, cvx.solve_lmi12(q).gamma) < 1e-5
    assert rel(conic.solve_lmi12(p).gamma, first.gamma) < 1e-12
    assert again.gamma == pytest.approx(1.1 * first.gamma)


def test_infeasible_raises_with_status():
    p = _case(*WELL_POSED[0])
    gamma = 0.5 * conic.solve_lmi12(p).gamma
    with pytest.raises(
        SynthesisError, match=r"Clarabel returned status '(\w*Infeasible|NumericalError)'"
    ):
        conic.solve_lmi12(p, gamma=gamma)


def test_bad_solver_and_option():
    p = _case(*WELL_POSED[0])
    with pytest.raises(ParameterError):
        conic.solve_lmi12(p, solver="SCS")
    with pytest.raises(ParameterError, match="no_such_setting"):
        conic.solve_lmi12(p, solver_options={"no_such_setting": 1})
    with pytest.raises(SynthesisError, match="MaxIterations"):
        conic.solve_lmi12(p, solver_options={"max_iter": 2})


# --------------------------------------------------------------------------------------------
# Eliminated form
# --------------------------------------------------------------------------------------------


def eliminated_matrices(p: Problem, X, Y, gamma):
    """The two projected LMIs (must be < 0) and the coupling matrix (must be >= 0), built
    here from the standard-plant data written out again."""
    n, nu = p.B.shape
    nf, nz, nd = p.Bf.shape[1], p.Cz.shape[0], p.Bd.shape[1]
    b1 = np.hstack([p.Bd, p.Bf])
    b2 = np.hstack([p.B, np.zeros((n, nf))])
    c1 = np.vstack([p.Cz, np.zeros((nf, n))])
    d11 = np.block([[p.Dzd, np.zeros((nz, nf))], [np.zeros((nf, nd)), -np.eye(nf)]])
    d12 = np.block([[p.Dz, np.zeros((nz, nf))], [np.zeros((nf, nu)), np.eye(nf)]])
    d21 = np.hstack([p.Dd, p.Df])
    nw, nza = b1.shape[1], c1.shape[0]
    n_x = scipy.linalg.null_space(np.hstack([b2.T, d12.T]))
    n_y = scipy.linalg.null_space(np.hstack([p.C, d21]))
    phi_x = np.block(
        [
            [p.A @ X + X @ p.A.T, X @ c1.T, b1],
            [c1 @ X, -gamma * np.eye(nza), d11],
            [b1.T, d11.T, -gamma * np.eye(nw)],
        ]
    )
    phi_y = np.block(
        [
            [p.A.T @ Y + Y @ p.A, Y @ b1, c1.T],
            [b1.T @ Y, -gamma * np.eye(nw), d11.T],
            [c1, d11, -gamma * np.eye(nza)],
        ]
    )
    w_x = scipy.linalg.block_diag(n_x, np.eye(nw))
    w_y = scipy.linalg.block_diag(n_y, np.eye(nza))
    return w_x.T @ phi_x @ w_x, w_y.T @ phi_y @ w_y, np.block([[X, np.eye(n)], [np.eye(n), Y]])


@pytest.mark.parametrize("case", WELL_POSED, ids=str)
def test_eliminated_equals_full(case):
    p = _case(*case)
    full = conic.solve_lmi12(p)
    gamma, X, Y, info = conic.gamma_min_eliminated(p)
    assert info["status"] == "optimal"
    assert rel(gamma, full.gamma) < 1e-5
    assert rel(gamma, cvx.solve_lmi12(p).gamma) < 1e-5
    mx, my, coupling = eliminated_matrices(p, X, Y, gamma)
    assert_negative(mx)
    assert_negative(my)
    assert_negative(-coupling)


@pytest.mark.parametrize("case", ILL_POSED, ids=str)
def test_eliminated_bounds_full_when_ill_posed(case):
    """The projection of any solution of (12) solves the eliminated LMIs at the same γ, so the
    eliminated minimum is never above the full one; loosely equal."""
    p = _case(*case)
    full = conic.solve_lmi12(p)
    # An ill-posed optimum (unbounded X or Y) may end at Clarabel's AlmostSolved, whose
    # feasibility is only guaranteed to its reduced tolerances (1e-4 instead of 1e-8).
    tol = 1e-6 if full.status == "optimal" else 1e-3
    mx, my, coupling = eliminated_matrices(p, full.X, full.Y, full.gamma)
    assert_negative(mx, tol)
    assert_negative(my, tol)
    assert_negative(-coupling, tol)
    gamma, _, _, _ = conic.gamma_min_eliminated(p)
    assert gamma <= full.gamma * (1 + 1e-4)
    assert rel(gamma, full.gamma) < 5e-2


def test_eliminated_paper_plant(paper_lmi_plant):
    p = paper_lmi_plant
    full = conic.solve_lmi12(p)
    gamma, X, Y, info = conic.gamma_min_eliminated(p)
    assert info["kernel_dims"] == (11, 10)  # n + nz - nu and n + nw - ny
    assert gamma <= full.gamma * (1 + 2e-3)
    assert rel(gamma, full.gamma) < 3e-3
    mx, my, coupling = eliminated_matrices(p, X, Y, gamma)
    assert_negative(mx)
    assert_negative(my)
    assert_negative(-coupling)
