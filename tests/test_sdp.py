"""The Schur-complement interior-point method (fdcontrol.synthesis.sdp) and its use for the
pole-region LMIs.

Independent checks: eigenvalues by numpy (λ_max as an SDP), Clarabel on the same conic
problem, the cvxpy formulation of LMI (12) with regions (fdcontrol.synthesis.lmi), and the
closed-loop eigenvalues of a certified design.
"""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from fdcontrol.synthesis import conic, sdp
from fdcontrol.synthesis import lmi as cvx
from fdcontrol.synthesis.affine import svec
from fdcontrol.synthesis.regions import PoleRegion


def _smat(v: np.ndarray, k: int) -> np.ndarray:
    m = np.zeros((k, k))
    idx = 0
    for col in range(k):
        for r in range(col + 1):
            m[r, col] = m[col, r] = v[idx] if r == col else v[idx] / np.sqrt(2.0)
            idx += 1
    return m


def _inside(s: np.ndarray, cones) -> float:
    """Smallest eigenvalue of the slack over the cones (independent of sdp's helpers)."""
    low, start = np.inf, 0
    for kind, size in cones:
        if kind == "nonneg":
            low = min(low, float(s[start : start + size].min()))
            start += size
        else:
            numel = size * (size + 1) // 2
            low = min(low, float(np.linalg.eigvalsh(_smat(s[start : start + numel], size))[0]))
            start += numel
    return low


def lambda_max_problem(m: np.ndarray):
    """``min t`` s.t. ``t I - M ⪰ 0``: ``s = b - A x`` with ``b = svec(-M)``, ``A = -svec(I)``."""
    k = m.shape[0]
    a = sp.csc_matrix(-svec(np.eye(k))[:, None])
    return a, svec(-m), np.ones(1), [("psd", k)]


def random_sdp(seed: int, k: int = 6, nx: int = 5):
    """``min cᵀx`` s.t. ``F0 + Σ xᵢ Fᵢ ⪰ 0`` (F0 ≻ 0) and ``|xᵢ| <= 1``: bounded, strictly
    feasible at ``x = 0``."""
    rng = np.random.default_rng(seed)
    f0 = rng.standard_normal((k, k))
    f0 = f0 @ f0.T + k * np.eye(k)
    fs = [(lambda g: g + g.T)(rng.standard_normal((k, k))) for _ in range(nx)]
    a_psd = np.column_stack([-svec(f) for f in fs])
    a_box = np.vstack([np.eye(nx), -np.eye(nx)])
    a = sp.csc_matrix(np.vstack([a_psd, a_box]))
    b = np.concatenate([svec(f0), np.ones(2 * nx)])
    return a, b, rng.standard_normal(nx), [("psd", k), ("nonneg", 2 * nx)]


def clarabel_objective(a, b, q, cones) -> float:
    make = {"psd": clarabel.PSDTriangleConeT, "nonneg": clarabel.NonnegativeConeT}
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    n = a.shape[1]
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((n, n)), q, sp.csc_matrix(a), b, [make[c](s) for c, s in cones], settings
    )
    sol = solver.solve()
    assert str(sol.status).endswith("Solved")
    return float(sol.obj_val)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lambda_max_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    g = rng.standard_normal((7, 7))
    m = g + g.T
    res = sdp.solve(*lambda_max_problem(m))
    assert res.status == "Solved"
    assert res.x[0] == pytest.approx(np.linalg.eigvalsh(m)[-1], rel=1e-7, abs=1e-7)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_sdp_matches_clarabel(seed):
    a, b, q, cones = random_sdp(seed)
    res = sdp.solve(a, b, q, cones)
    assert res.status == "Solved"
    assert res.objective == pytest.approx(clarabel_objective(a, b, q, cones), rel=1e-6, abs=1e-7)
    assert _inside(b - a @ res.x, cones) > -1e-9


def test_warm_start_and_path():
    a, b, q, cones = random_sdp(5)
    path: list = []
    cold = sdp.solve(a, b, q, cones, path=path)
    assert path and all(_inside(b - a @ x, cones) > -1e-9 for _, x in path)
    # a strictly feasible start (x = 0 is inside) gives the same optimum
    warm = sdp.solve(a, b, q, cones, x0=np.zeros(a.shape[1]))
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6, abs=1e-7)
    # an infeasible start is ignored: the cold start's answer
    outside = sdp.solve(a, b, q, cones, x0=10.0 * np.ones(a.shape[1]))
    assert outside.objective == pytest.approx(cold.objective, rel=1e-6, abs=1e-7)


def test_infeasible_is_not_solved():
    # x >= 1 and x <= -1
    a = sp.csc_matrix(np.array([[-1.0], [1.0]]))
    res = sdp.solve(a, np.array([-1.0, -1.0]), np.zeros(1), [("nonneg", 2)])
    assert res.status not in ("Solved", "AlmostSolved")


# --------------------------------------------------------------------------------------------
# LMI (12) with pole regions
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rebalanced_paper_problem():
    """The paper plant's problem as synthesis solves it with a region (scaled, rebalanced)."""
    from fdcontrol.synthesis.options import check
    from fdcontrol.synthesis.problem import Problem
    from fdcontrol.synthesis.synthesize import base_chain
    from fdcontrol.synthesis.transforms import StateScale
    from fdcontrol_railway import paper_plant

    plant = paper_plant()
    p = Problem.from_plant(plant)
    p0 = base_chain(p, check(plant, method="lmi")).forward(p)
    _, x, y, _ = conic.gamma_min_eliminated(p0)
    return StateScale.balancing(x, y).forward(p0)


def _region_lmis_hold(p, s, region: PoleRegion) -> None:
    """The closed-loop matrix 𝒜 and 𝒳 of the returned variables satisfy the α and ρ LMIs
    (numpy; the module docstring of fdcontrol.synthesis.lmi has the blocks)."""
    n = p.A.shape[0]
    a = np.block(
        [
            [p.A @ s.X + p.B @ s.C_t, p.A + p.B @ s.D_hat @ p.C],
            [s.A_t, s.Y @ p.A + s.By_t @ p.C],
        ]
    )
    x = np.block([[s.X, np.eye(n)], [np.eye(n), s.Y]])
    scale = np.abs(a).max() + np.abs(x).max()
    alpha = a + a.T + 2 * region.alpha * x
    disc = np.block([[-region.rho * x, a], [a.T, -region.rho * x]])
    for m in (alpha, disc):
        assert np.linalg.eigvalsh((m + m.T) / 2)[-1] < 1e-7 * scale


def test_region_solve_matches_cvxpy_and_warm_back_off(rebalanced_paper_problem):
    p = rebalanced_paper_problem
    region = PoleRegion(alpha=0.1, rho=100.0)
    conic.clear_cache()
    fast = conic.solve_lmi12(p, region=region)
    assert fast.status.endswith("(Schur IPM)")
    ref = cvx.solve_lmi12(p, region=region)
    # an ill-posed optimum (X, Y grow towards it): the two agree to 0.5 %, the IPM's
    # feasible point is not worse than cvxpy's by more than 1e-4
    assert abs(fast.gamma - ref.gamma) / ref.gamma < 5e-3
    assert fast.gamma <= ref.gamma * (1 + 1e-4)
    _region_lmis_hold(p, fast, region)
    gamma = 1.01 * fast.gamma
    warm = conic.solve_lmi12(p, gamma=gamma, region=region)
    assert warm.status.endswith("(Schur IPM)")
    _region_lmis_hold(p, warm, region)
    conic.clear_cache()  # no iterates to start from
    cold = conic.solve_lmi12(p, gamma=gamma, region=region)
    _region_lmis_hold(p, cold, region)
    assert warm.iterations < cold.iterations


def test_paper_region_design_certified_as_main(monkeypatch):
    """The runtime design's region by the Schur IPM against main's Clarabel path: certified,
    poles in the region, the certified γ within 0.1 % of main's or below it."""
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.synthesize import synthesize
    from fdcontrol_railway import paper_plant

    plant = paper_plant()
    options = SynthesisOptions(
        method="lmi", alpha=0.1, rho=100.0, backoff=0.01, conditioning="feasibility"
    )
    conic.clear_cache()
    new = synthesize(plant, options=options)
    assert any("Schur IPM" in a.message for a in new.diagnostics.attempts)
    monkeypatch.setattr(conic, "REGION_IPM", False)
    conic.clear_cache()
    main = synthesize(plant, options=options)
    conic.clear_cache()
    assert new.certified and main.certified
    assert new.gamma_verified <= main.gamma_verified * (1 + 1e-3)
    poles = new.closed_loop_poles
    assert np.all(poles.real <= -0.1 + 1e-9)
    assert np.all(np.abs(poles) <= 100.0 + 1e-9)
