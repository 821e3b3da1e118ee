"""Riccati (γ-iteration) synthesis against independent computations.

Every controller is checked on the closed loop it makes with the plant, formed by
:func:`fdcontrol.systems.closed_loop.closed_loop` (the signal equations, not the Riccati
formulas) and measured by :func:`fdcontrol.analysis.norms.hinf_norm` and a frequency sweep. γ_opt
is compared with SLICOT's SB10AD (python-control ``hinfsyn``), with the LMI (12)
(:func:`fdcontrol.synthesis.lmi.solve_lmi12`) and, for a DGKF-normalised problem, with the
textbook Riccati bisection of ``reference_hinf``.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine_helpers import problem_of
from fdcontrol.analysis.norms import hinf_norm
from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis.lmi import solve_lmi12
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.riccati import is_regular, solve_riccati
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol_railway import paper_plant
from reference_hinf import dgkf_gamma_opt, sweep_peak

FIELDS = ("A", "B", "Bd", "Bf", "C", "Dd", "Df", "Cz", "Dz", "Dzd")


def random_plant(seed: int, n: int, nu=2, ny=3, nd=4, nf=2, nz=3) -> Plant:
    """A random plant with ``D = 0``, ``Dz`` full column rank and ``Dd`` full row rank."""
    rng = np.random.default_rng(seed)
    g = rng.standard_normal
    return Plant(
        A=g((n, n)),
        B=g((n, nu)),
        Bd=g((n, nd)),
        Bf=g((n, nf)),
        C=g((ny, n)),
        Dd=g((ny, nd)),
        Df=g((ny, nf)),
        Cz=g((nz, n)),
        Dz=g((nz, nu)),
        Dzd=g((nz, nd)),
        name=f"random {seed}",
    )


def regular_paper_plant(noise: float = 1e-3, effort: float = 1e-6) -> Plant:
    """The paper plant plus sensor noise ``Dd ← [Dd, noise·I]`` (new disturbances, m/s² and m
    per unit) and an effort weight ``z ← [z; effort·u]`` (per N); ``D`` kept (≠ 0). Built by
    the weighted-plant builder with static weights."""
    return weighted_plant(paper_plant(), noise=noise, u=effort).as_plant()


def shifted(plant: Plant) -> Problem:
    """The plant for ``y₀ = y - D u`` (``D`` dropped), the input of both design paths."""
    return problem_of(**{k: np.asarray(getattr(plant, k)) for k in FIELDS})


def shift_back(k: Controller, D: np.ndarray) -> ObserverController:
    """Controller (4) for the true plant from one designed for ``y₀ = y - D u``, written
    out here from the signal equations: ``u = Ĉ x̂ + D̂ (y - D u)`` gives
    ``u = M (Ĉ x̂ + D̂ y)`` with ``M = (I + D̂ D)⁻¹``, and ``x̂``, ``r`` see ``y - D u``."""
    nu, nf, n = k.d.shape[0], k.d_ry.shape[0], k.a.shape[0]
    m = np.linalg.inv(np.eye(nu) + k.d @ D)
    c, d = m @ k.c, m @ k.d
    return ObserverController(
        a=k.a - k.b_y @ D @ c,
        b_u=np.zeros((n, nu)),
        b_y=k.b_y - k.b_y @ D @ d,
        c=c,
        d=d,
        c_r=k.c_r - k.d_ry @ D @ c,
        d_ru=np.zeros((nf, nu)),
        d_ry=k.d_ry - k.d_ry @ D @ d,
    )


def loop_norm(plant: Plant, k: Controller) -> tuple[float, float, float]:
    """(max Re pole, ‖T_inf‖∞ by the Hamiltonian method, sweep peak) of the true closed loop."""
    loop = closed_loop(plant, shift_back(k, np.asarray(plant.D)))
    poles = np.linalg.eigvals(loop.A)
    omega = np.concatenate([[0.0], np.logspace(-3, 4, 400)])
    return (
        float(np.max(poles.real)),
        hinf_norm(loop.A, loop.B, loop.C, loop.D),
        sweep_peak(loop.A, loop.B, loop.C, loop.D, omega),
    )


def assert_certified(plant: Plant, sol) -> float:
    """Stable, ``γ_opt (1 - 1e-5) <= ‖T_inf‖∞ <= γ (1 + 1e-6)``, sweep below the norm."""
    max_re, norm, sweep = loop_norm(plant, sol.controller)
    assert max_re < 0, f"closed loop unstable: max Re pole {max_re}"
    assert norm <= sol.gamma * (1 + 1e-6), (norm, sol.gamma)
    assert sweep <= norm * (1 + 1e-9)
    if sol.gamma_opt is not None:
        # No controller can beat γ_opt; the central one at (1 + δ) γ_opt is close to it.
        assert norm >= sol.gamma_opt * (1 - 1e-5), (norm, sol.gamma_opt)
    return norm


def generalized_ss(p: Problem):
    """The generalized plant of the integrated problem, built here from the brief's formulas."""
    n, nu = p.B.shape
    nf, nz, nd, ny = p.Bf.shape[1], p.Cz.shape[0], p.Bd.shape[1], p.C.shape[0]
    B1, B2 = np.hstack([p.Bd, p.Bf]), np.hstack([p.B, np.zeros((n, nf))])
    C1 = np.vstack([p.Cz, np.zeros((nf, n))])
    D11 = np.block([[p.Dzd, np.zeros((nz, nf))], [np.zeros((nf, nd)), -np.eye(nf)]])
    D12 = np.block([[p.Dz, np.zeros((nz, nf))], [np.zeros((nf, nu)), np.eye(nf)]])
    D21 = np.hstack([p.Dd, p.Df])
    D = np.block([[D11, D12], [D21, np.zeros((ny, nu + nf))]])
    return p.A, np.hstack([B1, B2]), np.vstack([C1, p.C]), D, ny, nu + nf


# ------------------------------------------------------------------ (1) certified closed loops
@pytest.mark.parametrize("seed, n", [(0, 3), (1, 4), (2, 6), (3, 8), (4, 10)])
def test_random_controller_is_certified(seed, n):
    plant = random_plant(seed, n)
    sol = solve_riccati(shifted(plant))
    assert sol.gamma == pytest.approx(1.001 * sol.gamma_opt, rel=1e-12)
    assert 0 < sol.diagnostics.rho_ratio < 1
    assert (
        sol.diagnostics.gamma_lower
        <= sol.gamma_opt
        <= sol.diagnostics.gamma_lower * (1 + 1e-6) / (1 - 1e-6)
    )
    assert_certified(plant, sol)


@pytest.mark.parametrize("seed", [0, 1])
def test_square_d12_and_d21(seed):
    """``nz = nu`` and ``nd + nf = ny``: ``D12``, ``D21`` square, the blocks ``D1111``,
    ``D1112``, ``D1121`` of the normalised ``D11`` are empty; γ_opt still equals SLICOT's."""
    plant = random_plant(seed, 5, nu=2, ny=3, nd=1, nf=2, nz=2)
    sol = solve_riccati(shifted(plant))
    assert_certified(plant, sol)
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    A, B, C, D, nmeas, ncon = generalized_ss(shifted(plant))
    _, _, gam, _ = control.hinfsyn(control.ss(A, B, C, D), nmeas, ncon)
    assert sol.gamma_opt == pytest.approx(gam, rel=1e-4)


def test_given_gamma_above_opt_is_met_and_below_is_refused():
    plant = random_plant(7, 5)
    p = shifted(plant)
    opt = solve_riccati(p).gamma_opt
    sol = solve_riccati(p, gamma=1.2 * opt)
    assert sol.gamma_opt is None
    assert_certified(plant, sol)
    with pytest.raises(SynthesisError, match="not achievable"):
        solve_riccati(p, gamma=0.99 * opt)


def test_nonzero_d_plant_loop_shift():
    """``D != 0``: design for ``y₀ = y - D u``; the shifted-back controller meets γ on the
    true plant (the closed loop is formed with the true ``D``)."""
    base = random_plant(11, 5)
    plant = base.replace(D=0.5 * np.random.default_rng(5).standard_normal(base.D.shape))
    sol = solve_riccati(shifted(plant))
    assert_certified(plant, sol)


def test_matches_dgkf_on_normalised_problem():
    """DGKF normalised data (D11 = 0 in the z-block; a fault sensor so that r = y_f makes
    e = 0): γ_opt equals the textbook Riccati bisection of ``reference_hinf``."""
    rng = np.random.default_rng(3)
    n, nw1, nz1 = 4, 2, 2
    A, B1, B2 = (
        rng.standard_normal((n, n)),
        rng.standard_normal((n, nw1)),
        rng.standard_normal((n, 1)),
    )
    C1, C2 = rng.standard_normal((nz1, n)), rng.standard_normal((1, n))
    plant = Plant(
        A=A,
        B=B2,
        Bd=np.hstack([B1, np.zeros((n, 1))]),
        Bf=np.zeros((n, 1)),
        C=np.vstack([C2, np.zeros((1, n))]),
        Dd=np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]),
        Df=np.array([[0.0], [1.0]]),
        Cz=np.vstack([C1, np.zeros((1, n))]),
        Dz=np.array([[0.0], [0.0], [1.0]]),
        Dzd=np.zeros((3, 3)),
    )
    sol = solve_riccati(shifted(plant))
    assert sol.gamma_opt == pytest.approx(dgkf_gamma_opt(A, B1, B2, C1, C2), rel=1e-5)
    assert_certified(plant, sol)


# ------------------------------------------------------------------ (2) SLICOT SB10AD
@pytest.mark.parametrize("seed, n", [(0, 3), (1, 5), (2, 7), (3, 10)])
def test_gamma_matches_slicot(seed, n):
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    plant = random_plant(seed, n)
    p = shifted(plant)
    sol = solve_riccati(p)
    A, B, C, D, nmeas, ncon = generalized_ss(p)
    k, _, gam, _ = control.hinfsyn(control.ss(A, B, C, D), nmeas, ncon)
    ours = assert_certified(plant, sol)
    assert ours >= gam * (1 - 1e-5), "our loop beats SLICOT's γ_opt"
    # SLICOT forms its controller at its γ_opt itself, without back-off: there Z∞ is singular
    # and the gains can be garbage (seed 3: entries 1.5e13, an unstable loop). When its loop
    # is stable, it cannot beat our γ_opt either.
    nu = p.B.shape[1]
    ks = io_controller(a=k.A, b_y=k.B, c=k.C[:nu], d=k.D[:nu], c_r=k.C[nu:], d_ry=k.D[nu:])
    max_re, slicot_norm, _ = loop_norm(plant, ks)
    if max_re < 0:
        assert slicot_norm >= sol.gamma_opt * (1 - 1e-5), "SLICOT's loop beats our γ_opt"
    assert sol.gamma_opt == pytest.approx(gam, rel=1e-4)


def test_regular_paper_not_worse_than_slicot():
    """On the noisy-sensor paper plant SLICOT struggles: ``control.hinfsyn`` (SB10AD from
    γ = 1e100) does not return within minutes, and SB10AD from γ = 10 stops at a γ above the
    optimum (its rcond tests reject the ill-conditioned X-Riccati equation) with a controller
    that does not even meet that γ. Ours is certified and at least as good."""
    pytest.importorskip("control")
    slycot = pytest.importorskip("slycot")
    plant = regular_paper_plant()
    p = shifted(plant)
    sol = solve_riccati(p)
    ours = assert_certified(plant, sol)
    A, B, C, D, nmeas, ncon = generalized_ss(p)
    out = slycot.sb10ad(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, 10.0, A, B, C, D, job=3)
    nu = p.B.shape[1]
    k = io_controller(
        a=out[1], b_y=out[2], c=out[3][:nu], d=out[4][:nu], c_r=out[3][nu:], d_ry=out[4][nu:]
    )
    max_re, slicot_norm, _ = loop_norm(plant, k)
    assert max_re < 0
    assert sol.gamma_opt <= out[0] * (1 + 1e-6)
    assert ours <= slicot_norm * (1 + 1e-6)


# ------------------------------------------------------------------ (3) the LMI (12)
@pytest.mark.parametrize("seed, n", [(20, 3), (21, 5), (22, 7), (23, 10)])
def test_gamma_matches_lmi(seed, n):
    plant = random_plant(seed, n)
    p = shifted(plant)
    sol = solve_riccati(p)
    lmi = solve_lmi12(p)
    # The LMI minimum is an interior-point approximation of the same infimum, from above.
    assert lmi.gamma == pytest.approx(sol.gamma_opt, rel=1e-3)
    assert lmi.gamma >= sol.gamma_opt * (1 - 1e-4)
    assert_certified(plant, sol)


def test_regular_paper_gamma_matches_lmi():
    """The LMI on the noisy-sensor paper plant is ill-conditioned (Y∞ spans eight decades,
    a filter pole at -1e-3 rad/s): Clarabel stops about 0.6 % above γ_opt (0.7051 vs 0.7008,
    margins 1e-7, 1e-10 or 0 alike; feasibility at 0.7025 fails), while the Riccati central
    controller achieves 0.7015 on the true loop (also by SLICOT's AB13DD). So: agreement to
    1 %, the LMI never below γ_opt, and our certified norm below the LMI's γ."""
    plant = regular_paper_plant()
    p = shifted(plant)
    sol = solve_riccati(p)
    ours = assert_certified(plant, sol)
    lmi = solve_lmi12(p)
    assert lmi.gamma == pytest.approx(sol.gamma_opt, rel=1e-2)
    assert lmi.gamma >= sol.gamma_opt * (1 - 1e-4)
    assert ours < lmi.gamma


# ------------------------------------------------------------------ (4) regularity
def test_is_regular_refuses_literal_paper_plant():
    ok, reason = is_regular(shifted(paper_plant()))
    assert not ok
    assert "D21" in reason and "rank 2 < 4" in reason
    with pytest.raises(SynthesisError, match="D21"):
        solve_riccati(shifted(paper_plant()))


def test_is_regular_accepts_regular_variants():
    assert is_regular(shifted(regular_paper_plant())) == (True, "")
    assert is_regular(shifted(random_plant(0, 6))) == (True, "")


def test_is_regular_refuses_rank_deficient_dz():
    plant = random_plant(1, 4)
    dz = np.asarray(plant.Dz).copy()
    dz[:, 1] = 2.0 * dz[:, 0]
    ok, reason = is_regular(shifted(plant.replace(Dz=dz)))
    assert not ok and "D12" in reason and "rank 3 < 4" in reason


def test_is_regular_refuses_imaginary_axis_zeros():
    """An undamped mode at ±j rad/s that neither z nor the control channel can see is an
    invariant zero of [A - jωI, B2; C1, D12] on the axis; its dual is one of the measurement
    channel. Both plants are stabilisable and detectable."""
    plant = random_plant(2, 4)
    A = np.asarray(plant.A).copy()
    A[:2, :] = 0.0
    A[:, :2] = 0.0
    A[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]
    cz = np.asarray(plant.Cz).copy()
    cz[:, :2] = 0.0
    ok, reason = is_regular(shifted(plant.replace(A=A, Cz=cz)))
    assert not ok and "[A - jωI, B2; C1, D12]" in reason and "1j" in reason
    bd, bf = np.asarray(plant.Bd).copy(), np.asarray(plant.Bf).copy()
    bd[:2], bf[:2] = 0.0, 0.0
    ok, reason = is_regular(shifted(plant.replace(A=A, Bd=bd, Bf=bf)))
    assert not ok and "[A - jωI, B1; C2, D21]" in reason


def test_is_regular_refuses_undetectable():
    plant = random_plant(3, 4)
    A = np.asarray(plant.A).copy()
    A[0, :], A[:, 0] = 0.0, 0.0
    A[0, 0] = 1.0
    C = np.asarray(plant.C).copy()
    C[:, 0] = 0.0
    ok, reason = is_regular(shifted(plant.replace(A=A, C=C)))
    assert not ok and "detectable" in reason


def test_hopeless_plant_is_refused_with_a_reason():
    """Half the modes unstable with 2 inputs (random n = 60): X∞ is numerically unbounded at
    every γ; the iteration stops at the γ cap with a SynthesisError, it does not loop."""
    rng = np.random.default_rng(60)
    plant = random_plant(60, 60).replace(A=rng.standard_normal((60, 60)) / np.sqrt(60))
    with pytest.raises(SynthesisError, match="no feasible γ"):
        solve_riccati(shifted(plant), check_regular=False)
