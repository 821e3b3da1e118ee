"""The synthesis engine: method choice, fast conic path vs the cvxpy reference, the back-off
ladder, and the recovery sequence with its record of attempts."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

from engine_helpers import problem_of, solver_problem
from fdcontrol import errors, synthesize
from fdcontrol.synthesis import recovery as solve_module
from fdcontrol.synthesis.lmi_path import AUTO_BACKOFFS, COND_LIMIT
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.recovery import RECOVERY, SolveRequest, solve
from fdcontrol.systems.plant import Plant
from fdcontrol_railway import paper_plant

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import compleib


def _regular_plant(seed: int, n: int = 4) -> Plant:
    """Random plant with sensor noise on every measurement and an effort output: regular."""
    rng = np.random.default_rng(seed)
    return Plant(
        A=rng.standard_normal((n, n)) / np.sqrt(n),
        B=rng.standard_normal((n, 2)),
        Bd=rng.standard_normal((n, 3)),
        C=rng.standard_normal((3, n)),
        Dd=np.hstack([np.zeros((3, 0)), 0.3 * rng.standard_normal((3, 3))]),
        Cz=np.vstack([rng.standard_normal((2, n)), np.zeros((2, n))]),
        Dz=np.vstack([np.zeros((2, 2)), 0.5 * np.eye(2)]),
        Df=np.zeros((3, 0)),
        name=f"regular {seed}",
    ).with_sensor_faults([0])


def test_auto_uses_riccati_on_regular_and_regularized_riccati_on_singular_problems():
    regular = synthesize(_regular_plant(0))
    assert regular.diagnostics.method == "riccati" and regular.certified
    assert regular.diagnostics.method_reason == "the problem is regular"
    paper = synthesize(paper_plant())
    assert paper.diagnostics.method == "riccati-regularized" and paper.certified
    assert (
        "singular" in paper.diagnostics.method_reason and "D21" in paper.diagnostics.method_reason
    )
    lmi = synthesize(paper_plant(), method="lmi")
    # Certified on the true plant, and no worse than the LMI's certified γ.
    assert paper.gamma_verified <= lmi.gamma_verified * (1 + 1e-3)


def test_regularization_trades_gamma_for_controller_speed():
    d = synthesize(paper_plant(), method="riccati-regularized")
    eps = [row[0] for row in d.diagnostics.tradeoff]
    gammas = [row[1] for row in d.diagnostics.tradeoff]
    speeds = [row[2] for row in d.diagnostics.tradeoff]
    assert len(d.diagnostics.tradeoff) >= 3 and eps == sorted(eps, reverse=True)
    assert all(b < a for a, b in itertools.pairwise(gammas))
    assert speeds[-1] > speeds[0]
    assert "ε" in d.diagnostics.backoff_reason


def test_max_speed_bounds_the_controller():
    free = synthesize(paper_plant())
    bound = free.fastest_mode / 100
    bounded = synthesize(paper_plant(), options=SynthesisOptions(max_speed=bound))
    assert bounded.certified
    assert bounded.fastest_mode <= bound
    assert bounded.gamma_verified > free.gamma_verified


@pytest.mark.parametrize("seed", [1, 2])
def test_riccati_and_lmi_reach_the_same_gamma_on_regular_problems(seed):
    plant = _regular_plant(seed)
    ric = synthesize(plant, method="riccati")
    lmi = synthesize(plant, method="lmi")
    assert ric.certified and lmi.certified
    assert ric.gamma_min == pytest.approx(lmi.gamma_min, rel=2e-3)
    # Riccati γ is no worse than the LMI's certified γ (up to the LMI's tolerance).
    assert ric.gamma_verified <= lmi.gamma_verified * (1 + 2e-3)


def test_riccati_forced_on_a_singular_problem_names_the_rank():
    with pytest.raises(errors.SynthesisError, match="D21") as info:
        synthesize(paper_plant(), method="riccati")
    assert info.value.attempts and info.value.attempts[0].step == "Riccati"


@pytest.mark.parametrize("seed", [3, 4])
def test_conic_path_equals_the_cvxpy_reference(seed):
    plant = _regular_plant(seed)
    fast = synthesize(plant, method="lmi", backoff=0.01, options=SynthesisOptions(backend="conic"))
    ref = synthesize(plant, method="lmi", backoff=0.01, options=SynthesisOptions(backend="cvxpy"))
    assert fast.certified and ref.certified
    assert fast.gamma_min == pytest.approx(ref.gamma_min, rel=2e-3)
    assert fast.gamma_verified == pytest.approx(ref.gamma_verified, rel=5e-3)


@pytest.mark.parametrize("name", ["AC4", "DIS2", "HE2", "REA2"])
def test_conic_path_equals_the_cvxpy_reference_on_compleib(name):
    plant = compleib.load_plant(name)
    fast = synthesize(plant, method="lmi", backoff=0.01, options=SynthesisOptions(backend="conic"))
    ref = synthesize(plant, method="lmi", backoff=0.01, options=SynthesisOptions(backend="cvxpy"))
    assert fast.certified and ref.certified
    assert fast.gamma_min == pytest.approx(ref.gamma_min, rel=5e-3)


def test_auto_backoff_is_near_optimal_and_says_why():
    plant = _regular_plant(5)
    d = synthesize(plant, method="lmi")
    assert d.certified
    assert d.diagnostics.backoff_used in AUTO_BACKOFFS
    assert d.gamma == pytest.approx((1 + d.diagnostics.backoff_used) * d.gamma_min, rel=1e-12)
    assert d.diagnostics.reconstruction.cond_i_minus_xy <= COND_LIMIT
    assert "smallest of" in d.diagnostics.backoff_reason
    if d.diagnostics.backoff_used == AUTO_BACKOFFS[0]:
        assert d.gamma_verified <= d.gamma_min * 1.002


def test_explicit_backoff_is_kept():
    d = synthesize(_regular_plant(6), method="lmi", backoff=0.02)
    assert d.diagnostics.backoff_used == 0.02 and d.diagnostics.backoff_reason == "asked for"
    assert d.gamma == pytest.approx(1.02 * d.gamma_min, rel=1e-12)


def _scaled_lmi_plant(seed: int, factor: float) -> Problem:
    """A problem whose states are in wildly different units (``x → diag(10^k) x``)."""
    plant = _regular_plant(seed)
    base = solver_problem(plant, scale=False)[1]
    t = np.diag(factor ** np.linspace(-1, 1, base.A.shape[0]))
    ti = np.linalg.inv(t)
    return problem_of(
        A=ti @ base.A @ t,
        B=ti @ base.B,
        Bd=ti @ base.Bd,
        Bf=ti @ base.Bf,
        C=base.C @ t,
        Dd=base.Dd,
        Df=base.Df,
        Cz=base.Cz @ t,
        Dz=base.Dz,
        Dzd=base.Dzd,
    )


def test_a_failed_first_solve_is_recovered_and_recorded():
    p = _scaled_lmi_plant(7, 1.0)
    attempts = []
    sol = solve(
        p,
        SolveRequest(),
        step="minimise γ",
        solver_options={"max_iter": 3},
        attempts=attempts,
    )
    assert attempts[0].outcome == "failed" and "MaxIterations" in attempts[0].message
    assert attempts[-1].outcome == "solved"
    assert attempts[-1].method.startswith(RECOVERY[1])
    reference = solve(p, SolveRequest(), step="reference", attempts=[])
    assert sol.gamma == pytest.approx(reference.gamma, rel=1e-3)


def test_extreme_scaling_ends_certified_or_lists_every_attempt():
    plant = _regular_plant(8)
    n = plant.A.shape[0]
    t = np.diag(1e4 ** np.linspace(-1, 1, n))
    ti = np.linalg.inv(t)
    bad = Plant(
        A=ti @ plant.A @ t,
        B=ti @ plant.B,
        Bd=ti @ plant.Bd,
        Bf=ti @ plant.Bf,
        C=plant.C @ t,
        D=plant.D,
        Dd=plant.Dd,
        Df=plant.Df,
        Cz=plant.Cz @ t,
        Dz=plant.Dz,
        Dzd=plant.Dzd,
    )
    try:
        d = synthesize(bad, method="lmi", options=SynthesisOptions(scale=False))
    except errors.SynthesisError as exc:
        assert exc.attempts, "a SynthesisError must list the attempts"
        for attempt in exc.attempts:
            assert attempt.line() in str(exc)
        assert any(a.outcome != "solved" for a in exc.attempts)
    else:
        assert d.certified
        assert len(d.diagnostics.attempts) >= 2


def test_infeasible_only_when_two_formulations_agree():
    p = _scaled_lmi_plant(9, 1.0)
    gamma_min = solve(p, SolveRequest(), step="minimise γ", attempts=[]).gamma
    attempts = []
    with pytest.raises(errors.InfeasibleError) as info:
        solve(p, SolveRequest(gamma=0.5 * gamma_min), step="fixed γ", attempts=attempts)
    verdicts = [a for a in attempts if a.outcome == "infeasible"]
    assert len({a.method.split(": ")[-1] for a in verdicts}) >= 2
    assert info.value.attempts == tuple(attempts)


def test_bisection_finds_the_minimum_by_feasibility():
    p = _scaled_lmi_plant(10, 1.0)
    reference = solve(p, SolveRequest(), step="reference", attempts=[]).gamma
    run = solve_module._formulation("conic", "CLARABEL", None)[1]
    sol = solve_module.bisect(p, SolveRequest(), run)
    assert reference * (1 - 1e-3) <= sol.gamma <= reference * (1 + 2 * solve_module.BISECTION_RTOL)


def test_riccati_path_with_d_nonzero_is_certified_on_the_true_plant():
    plant0 = _regular_plant(11)
    rng = np.random.default_rng(11)
    plant = plant0.replace(D=0.3 * rng.standard_normal(plant0.D.shape))
    d = synthesize(plant)
    assert d.diagnostics.method == "riccati" and d.certified
    lmi = synthesize(plant, method="lmi")
    assert d.gamma_verified <= lmi.gamma_verified * (1 + 2e-3)


def test_backoff_zero_reconstructs_the_gamma_optimal_point():
    plant = _regular_plant(12)
    d = synthesize(plant, method="lmi", backoff=0, require_certified=False)
    assert d.diagnostics.backoff_used == 0 and d.gamma == d.gamma_min
    assert d.diagnostics.conditioning == "none"


def test_gamma_below_the_optimum_is_an_infeasible_error_with_every_attempt():
    plant = _regular_plant(13)
    best = synthesize(plant, method="lmi")
    with pytest.raises(errors.InfeasibleError) as info:
        synthesize(plant, method="lmi", gamma=0.5 * best.gamma_min)
    assert info.value.attempts and all(a.line() in str(info.value) for a in info.value.attempts)


def test_max_speed_is_honoured_with_a_fixed_backoff():
    plant = paper_plant()
    free = synthesize(plant, method="lmi", backoff=0.01)
    with pytest.raises(errors.SynthesisError, match="max_speed"):
        synthesize(
            plant,
            method="lmi",
            backoff=0.01,
            options=SynthesisOptions(max_speed=free.fastest_mode / 1e3),
        )


def test_riccati_methods_refuse_pole_regions_and_strictly_proper():
    with pytest.raises(errors.ParameterError, match="pole region"):
        synthesize(paper_plant(), method="riccati-regularized", alpha=5.0)
    with pytest.raises(errors.ParameterError, match="strictly proper"):
        synthesize(_regular_plant(0), method="riccati", strictly_proper=True)


def test_bad_method_and_backend_are_named():
    with pytest.raises(errors.ParameterError, match="method"):
        synthesize(_regular_plant(0), method="magic")
    with pytest.raises(errors.ParameterError, match="backend"):
        synthesize(_regular_plant(0), options=SynthesisOptions(backend="mosek"))
    with pytest.raises(errors.ParameterError, match="backoff"):
        synthesize(_regular_plant(0), backoff="smallest")
