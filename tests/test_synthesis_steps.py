"""Each step of the synthesis pipeline alone, against an independent computation.

The steps are those of :func:`fdcontrol.synthesis.synthesize.synthesize` (check, the transforms
of the problem, rebalance, minimise γ, back off, reconstruct, deliver: the transforms undone and
the free gains, certify) and of
:func:`fdcontrol.synthesis.lmi.solve_lmi12` (variables, blocks of (12), pole regions, objective
and solve, solution). The references are numpy formulas written out here, the closed loop of
:mod:`fdcontrol.systems.closed_loop` (signal equations, not the LMI), the Riccati γ of
``reference_hinf`` and dense frequency sweeps.
"""

from __future__ import annotations

import dataclasses
import inspect

import cvxpy as cp
import numpy as np
import pytest

from engine_helpers import plant_of, solver_problem
from fdcontrol import errors
from fdcontrol.analysis.norms import hinf_norm
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis import lmi_path
from fdcontrol.synthesis import options as opt
from fdcontrol.synthesis import synthesize as syn
from fdcontrol.synthesis.delivery import Delivery, with_free_gains
from fdcontrol.synthesis.lmi import (
    Lmi12Blocks,
    lmi12_blocks,
    lmi12_variables,
    region_constraints,
    solve_lmi12,
)
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.reconstruct import factor_i_minus_xy, reconstruct
from fdcontrol.synthesis.regions import PoleRegion
from fdcontrol.synthesis.transforms import Chain, LoopShift, Scale, StateScale
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import paper_plant
from test_synthesis import _normalised_problem

# --------------------------------------------------------------------------------------------
# Independent helpers


def _response(A, B, C, D, omegas):
    """``C (jωI - A)⁻¹ B + D`` by a dense solve at each ω (rad/s)."""
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D for w in omegas])


def _sweep_peak(A, B, C, D, omegas):
    """Largest singular value over the frequencies ``omegas`` and where it is attained."""
    sig = np.array([np.linalg.norm(g, 2) for g in _response(A, B, C, D, omegas)])
    i = int(np.argmax(sig))
    return sig[i], omegas[i]


_plant_of = plant_of


def _shifted(plant: Plant) -> Plant:
    return plant.replace(D=np.zeros_like(plant.D))


def _controller(k: Controller, b_u=None, d_ru=None) -> ObserverController:
    b_u = np.zeros((k.n, k.nu)) if b_u is None else b_u
    d_ru = np.zeros((k.nr, k.nu)) if d_ru is None else d_ru
    return with_free_gains(k, b_u, d_ru)


def _t_inf_norm(plant, controller) -> float:
    loop = closed_loop(plant, controller)
    assert np.max(loop.poles().real) < 0
    return hinf_norm(loop.A, loop.B, loop.C, loop.D)


def _assert_same_loop(loop_a, loop_b):
    omegas = np.logspace(-2, 3, 41)
    ga = _response(loop_a.A, loop_a.B, loop_a.C, loop_a.D, omegas)
    gb = _response(loop_b.A, loop_b.B, loop_b.C, loop_b.D, omegas)
    np.testing.assert_allclose(ga, gb, rtol=1e-7, atol=1e-9 * np.abs(gb).max())


@pytest.fixture(scope="module")
def problem():
    """A small random problem (n = 3), its Riccati γ, and its steps."""
    plant, gamma_opt = _normalised_problem(1)
    options = opt.check(plant, backoff=0.01)
    chain, scaled = solver_problem(plant, backoff=0.01)
    delivery = Delivery(plant, chain, options)
    first, lmi_plant, balanced = lmi_path.rebalance(scaled, delivery, options, [])
    lowest = lmi_path.minimise_gamma(lmi_plant, options, [])
    final, chosen = lmi_path.back_off(lmi_plant, lowest[0].gamma, options, [])
    return dict(
        plant=plant,
        gamma_opt=gamma_opt,
        options=options,
        chain=chain,
        scaled=scaled,
        first=first,
        balanced=balanced,
        lmi_plant=lmi_plant,
        lowest=lowest,
        final=final,
        chosen=chosen,
    )


# --------------------------------------------------------------------------------------------
# Options: every keyword is recorded, and the record repeats the design


def test_every_keyword_of_synthesize_is_a_common_option_field():
    params = inspect.signature(syn.synthesize).parameters
    keywords = [name for name, p in params.items() if p.kind is p.KEYWORD_ONLY]
    assert set(keywords) == {*opt.COMMON_NAMES, "options"}
    assert set(opt.COMMON_NAMES) < set(opt.OPTION_NAMES)
    # None means "as in options": a keyword left out never overrides the record.
    assert all(params[name].default is None for name in keywords)


def test_a_keyword_overrides_its_field_and_the_rest_come_from_options():
    plant, _ = _normalised_problem(0)
    base = SynthesisOptions(backoff=0.05, conditioning="feasibility", method="lmi")
    d = syn.synthesize(plant, options=base, backoff=0.02)
    assert d.options.backoff == 0.02 and d.options.conditioning == "feasibility"
    assert d.options.method == "lmi" and d.diagnostics.backoff_used == 0.02


def _assert_same_design(a, b):
    assert b.options == a.options
    assert b.gamma == pytest.approx(a.gamma, rel=1e-9)
    if a.gamma_min is None:
        assert b.gamma_min is None
    else:
        assert b.gamma_min == pytest.approx(a.gamma_min, rel=1e-9)
    assert b.gamma_verified == pytest.approx(a.gamma_verified, rel=1e-9)
    assert b.diagnostics.conditioning == a.diagnostics.conditioning
    pairs = (
        (a.controller, b.controller),
        (a.diagnostics.shifted_controller, b.diagnostics.shifted_controller),
    )
    for ka, kb in pairs:
        for name, m in ka.matrices().items():
            np.testing.assert_allclose(kb.matrices()[name], m, rtol=1e-9, atol=1e-12, err_msg=name)


def test_options_repeat_a_design_of_a_random_plant():
    plant0, _ = _normalised_problem(2)
    rng = np.random.default_rng(3)
    plant = plant0.replace(D=0.3 * rng.standard_normal(plant0.D.shape))
    b_u = rng.standard_normal((plant.n, plant.nu))
    d_ru = rng.standard_normal((plant.nf, plant.nu))
    design = syn.synthesize(
        plant,
        backoff=0.05,
        alpha=0.2,
        b_u=b_u,
        d_ru=d_ru,
        options=SynthesisOptions(conditioning="feasibility"),
    )
    o = design.options
    assert (o.backoff, o.alpha, o.rho, o.conditioning) == (0.05, 0.2, None, "feasibility")
    assert o.region == PoleRegion(alpha=0.2)
    np.testing.assert_array_equal(np.array(o.b_u), b_u)
    np.testing.assert_array_equal(np.array(o.d_ru), d_ru)
    hash(o)  # a record: immutable and hashable
    again = syn.synthesize(plant, options=o)
    _assert_same_design(design, again)
    np.testing.assert_array_equal(again.controller.b_u, b_u)
    # The record distinguishes designs: another back-off is another design.
    other = syn.synthesize(plant, options=dataclasses.replace(o, backoff=0.2))
    assert other.options != o and other.gamma > design.gamma * 1.1


def test_options_repeat_the_paper_runtime_design():
    plant = paper_plant()
    design = syn.synthesize(
        plant,
        alpha=0.1,
        rho=100,
        b_u="stabilizing",
        options=SynthesisOptions(conditioning="feasibility"),
    )
    o = design.options
    assert (o.alpha, o.rho, o.b_u, o.conditioning) == (0.1, 100.0, "stabilizing", "feasibility")
    assert isinstance(o.rho, float)
    again = syn.synthesize(plant, options=o)
    _assert_same_design(design, again)


def test_check_records_defaults_and_rejects_what_synthesize_rejects():
    plant, _ = _normalised_problem(0)
    assert opt.check(plant) == SynthesisOptions()
    o = opt.check(plant, gamma=3, separation=2, solver_options={"max_iter": 50})
    assert o.gamma == 3.0 and isinstance(o.gamma, float) and o.separation == 2.0
    assert o.solver_options == {"max_iter": 50}
    with pytest.raises(errors.ParameterError, match="separation"):
        opt.check(plant, separation=0.9)
    with pytest.raises(errors.ShapeError, match="d_ru"):
        opt.check(plant, d_ru=np.zeros((2, 2)))
    undetectable = Plant(
        A=np.diag([1.0, -1.0]),
        B=np.ones((2, 1)),
        Bd=np.ones((2, 1)),
        Df=np.zeros((1, 1)),
        C=np.array([[0.0, 1.0]]),
        Cz=np.eye(2),
    )
    with pytest.raises(errors.SynthesisError, match=r"detectable.*1\+0j"):
        opt.check(undetectable)


# --------------------------------------------------------------------------------------------
# Scale and rebalance


def _scale(problem) -> Scale:
    scale = problem["chain"].steps[1]
    assert isinstance(scale, Scale)
    return scale


def test_scaled_plant_has_the_scaled_transfer_functions(problem):
    plant, s = problem["plant"], _scale(problem)
    e = problem["balanced"].chain.steps[-1].e
    p = problem["lmi_plant"]
    su, sy = s.su, s.sy
    omegas = np.array([0.0, 0.7, 5.0, 60.0])
    # ũ = Su⁻¹ u, ỹ = Sy⁻¹ y₀; the state change is invisible from outside.
    inputs = {"u": (plant.B, p.B, su), "d": (plant.Bd, p.Bd, None), "f": (plant.Bf, p.Bf, None)}
    for b, bt, scale_in in inputs.values():
        g = _response(plant.A, b, plant.C, np.zeros((plant.ny, b.shape[1])), omegas)
        gt = _response(p.A, bt, p.C, np.zeros((plant.ny, b.shape[1])), omegas)
        want = g / sy[None, :, None] * (1.0 if scale_in is None else scale_in[None, None, :])
        np.testing.assert_allclose(gt, want, rtol=1e-12, atol=1e-14)
    gz = _response(plant.A, plant.B, plant.Cz, plant.Dz, omegas)
    gzt = _response(p.A, p.B, p.Cz, p.Dz, omegas)
    np.testing.assert_allclose(gzt, gz * su[None, None, :], rtol=1e-12, atol=1e-14)
    for d in (s.t, s.su, s.sy, e):  # powers of two: the scaling is exact
        np.testing.assert_array_equal(d, 2.0 ** np.round(np.log2(d)))


def test_scaling_leaves_the_norm_of_t_inf_unchanged(problem):
    """A controller for the scaled plant, mapped back, gives the same ‖T_inf‖∞ on the plant."""
    plant, lmi_plant = problem["plant"], problem["lmi_plant"]
    io_scaled, _ = reconstruct(lmi_plant, problem["final"][-1])
    scaled_norm = _t_inf_norm(_plant_of(lmi_plant), _controller(io_scaled))
    unscaled = problem["balanced"].shifted(io_scaled)
    plain_norm = _t_inf_norm(_shifted(plant), _controller(unscaled))
    assert plain_norm == pytest.approx(scaled_norm, rel=1e-7)
    A = closed_loop(_shifted(plant), _controller(unscaled))
    peak, _ = _sweep_peak(A.A, A.B, A.C, A.D, np.logspace(-3, 4, 3000))
    assert peak <= plain_norm * (1 + 1e-9) and peak >= plain_norm * (1 - 1e-2)


def test_without_scaling_the_steps_are_identities(problem):
    plant = problem["plant"]
    chain, p = solver_problem(plant, scale=False)
    s = chain.steps[1]
    for d in (s.t, s.su, s.sy):
        np.testing.assert_array_equal(d, np.ones_like(d))
    options = opt.check(plant, scale=False)
    delivery = Delivery(plant, chain, options)
    assert lmi_path.rebalance(p, delivery, options, []) == ([], p, delivery)
    np.testing.assert_array_equal(p.A, plant.A)
    np.testing.assert_array_equal(p.C, plant.C)


def test_rebalance_makes_x_and_y_comparable(problem):
    (first,) = problem["first"]
    step = problem["balanced"].chain.steps[-1]
    assert isinstance(step, StateScale)
    # x̃ = E x̄: the first solution's X and Y in the new coordinates.
    x_bar = first.X / np.outer(step.e, step.e)
    y_bar = first.Y * np.outer(step.e, step.e)
    ratio = np.diag(x_bar) / np.diag(y_bar)
    assert np.all((ratio >= 0.25 - 1e-12) & (ratio <= 4 + 1e-12))  # E rounded to 2^k
    k = io_controller(
        a=-np.eye(1),
        b_y=np.ones((1, 1)),
        c=np.ones((1, 1)),
        d=np.zeros((1, 1)),
        c_r=np.zeros((0, 1)),
        d_ry=np.zeros((0, 1)),
    )
    assert step.back(k) is k  # a plant state change leaves the controller as it is
    assert first.gamma == pytest.approx(problem["gamma_opt"], rel=2e-3)  # no region here


# --------------------------------------------------------------------------------------------
# Solve (γ minimisation) and back off


def test_minimise_gamma_reaches_the_riccati_optimum(problem):
    (lowest,) = problem["lowest"]
    gamma_opt = problem["gamma_opt"]
    assert gamma_opt * (1 - 1e-6) <= lowest.gamma <= gamma_opt * (1 + 2e-3)
    given = opt.check(problem["plant"], gamma=2 * gamma_opt)
    assert lmi_path.minimise_gamma(problem["lmi_plant"], given, []) == []


def _lmi12_matrix(p: Problem, sol) -> tuple[np.ndarray, np.ndarray]:
    """LMI (12) and ``[[X, I], [I, Y]]`` written out in numpy from the paper."""
    X, Y, Dh, Dry = sol.X, sol.Y, sol.D_hat, sol.Dry_t
    n, nf, g = X.shape[0], p.Bf.shape[1], sol.gamma
    a = np.block(
        [[p.A @ X + p.B @ sol.C_t, p.A + p.B @ Dh @ p.C], [sol.A_t, Y @ p.A + sol.By_t @ p.C]]
    )
    b = np.block(
        [
            [p.Bd + p.B @ Dh @ p.Dd, p.Bf + p.B @ Dh @ p.Df],
            [Y @ p.Bd + sol.By_t @ p.Dd, Y @ p.Bf + sol.By_t @ p.Df],
        ]
    )
    c = np.block([[p.Cz @ X + p.Dz @ sol.C_t, p.Cz + p.Dz @ Dh @ p.C], [sol.Cr_t, Dry @ p.C]])
    d = np.block(
        [[p.Dzd + p.Dz @ Dh @ p.Dd, p.Dz @ Dh @ p.Df], [Dry @ p.Dd, Dry @ p.Df - np.eye(nf)]]
    )
    nw, nv = b.shape[1], c.shape[0]
    big = np.block([[a + a.T, b, c.T], [b.T, -g * np.eye(nw), d.T], [c, d, -g * np.eye(nv)]])
    return big, np.block([[X, np.eye(n)], [np.eye(n), Y]])


def test_back_off_solution_satisfies_lmi12_at_the_backed_off_gamma(problem):
    (sol,) = problem["final"]
    (lowest,) = problem["lowest"]
    options = problem["options"]
    assert sol.gamma == (1.0 + options.backoff) * lowest.gamma
    big, xy = _lmi12_matrix(problem["lmi_plant"], sol)
    assert np.max(np.linalg.eigvalsh((big + big.T) / 2)) < 0
    assert np.min(np.linalg.eigvalsh(xy)) > 0
    if problem["chosen"].startswith("xy-bound"):
        kappa = options.separation * np.eye(sol.X.shape[0])
        sep = np.block([[sol.X, kappa], [kappa, sol.Y]])
        assert np.min(np.linalg.eigvalsh(sep)) >= -1e-7 * np.abs(sep).max()


def test_back_off_choices(problem):
    lmi_plant, (lowest,) = problem["lmi_plant"], problem["lowest"]
    plant = problem["plant"]
    zero = opt.check(plant, backoff=0)
    assert lmi_path.back_off(lmi_plant, lowest.gamma, zero, []) == ([], "none")
    feasibility = opt.check(plant, backoff=0.1, conditioning="feasibility")
    (sol,), chosen = lmi_path.back_off(lmi_plant, lowest.gamma, feasibility, [])
    assert chosen == "feasibility" and sol.gamma == pytest.approx(1.1 * lowest.gamma, rel=1e-15)
    (given,), _ = lmi_path.back_off(lmi_plant, None, opt.check(plant, gamma=3 * lowest.gamma), [])
    assert given.gamma == 3 * lowest.gamma


# --------------------------------------------------------------------------------------------
# LMI (12) pieces


def _set_values(v, sol):
    for name in ("X", "Y", "A_t", "By_t", "C_t", "Cr_t", "Dry_t"):
        getattr(v, name).value = getattr(sol, name)
    if isinstance(v.D_hat, cp.Variable):
        v.D_hat.value = sol.D_hat


def test_lmi_blocks_are_the_closed_loop_seen_through_q(problem):
    """𝒜 = Q̃ᵀ A_cl Q, ℬ = Q̃ᵀ B_cl, 𝒞 = C_cl Q, 𝒟 = D_cl (proof of Lemma 3.1), with the
    closed loop formed from the signal equations and the controller reconstructed by (13)."""
    p, (sol,) = problem["lmi_plant"], problem["final"]
    v = lmi12_variables(p, sol.gamma)
    _set_values(v, sol)
    blocks = lmi12_blocks(p, v)
    io, _ = reconstruct(p, sol)
    loop = closed_loop(_plant_of(p), _controller(io))
    M, N, _ = factor_i_minus_xy(sol.X, sol.Y)
    n = sol.X.shape[0]
    Q = np.block([[sol.X, np.eye(n)], [M.T, np.zeros((n, n))]])
    Qt = np.block([[np.eye(n), sol.Y], [np.zeros((n, n)), N.T]])
    scale = max(1.0, np.abs(blocks.a.value).max())
    np.testing.assert_allclose(Qt.T @ loop.A @ Q, blocks.a.value, atol=1e-7 * scale)
    np.testing.assert_allclose(Qt.T @ loop.B, blocks.b.value, atol=1e-7 * scale)
    np.testing.assert_allclose(loop.C @ Q, blocks.c.value, atol=1e-7 * scale)
    np.testing.assert_allclose(loop.D, blocks.d.value, atol=1e-9)
    np.testing.assert_array_equal(
        blocks.x.value, np.block([[sol.X, np.eye(n)], [np.eye(n), sol.Y]])
    )


def test_region_constraints_hold_at_the_solution_and_bound_the_poles(problem):
    p = problem["lmi_plant"]
    region = PoleRegion(alpha=0.5, rho=20.0, min_damping=0.3)
    lowest = solve_lmi12(p, region=region)  # the region costs γ: well above the free minimum
    assert lowest.gamma > 2 * problem["lowest"][0].gamma
    sol = solve_lmi12(p, gamma=1.05 * lowest.gamma, region=region)
    v = lmi12_variables(p, sol.gamma)
    _set_values(v, sol)
    blocks = lmi12_blocks(p, v)
    assert region_constraints(None, blocks, 0.0) == []
    assert region_constraints(PoleRegion(), blocks, 0.0) == []
    cons = region_constraints(region, blocks, 1e-7)
    assert len(cons) == 3
    assert all(c.violation() <= 1e-6 for c in cons)
    io, _ = reconstruct(p, sol)
    poles = closed_loop(_plant_of(p), _controller(io)).poles()
    assert np.all(poles.real <= -0.5 * (1 - 1e-6))
    assert np.all(np.abs(poles) <= 20.0 * (1 + 1e-6))
    assert np.all(-poles.real / np.abs(poles) >= 0.3 * (1 - 1e-6))


@pytest.mark.parametrize(
    ("region", "inside"),
    [
        (PoleRegion(alpha=0.9), True),
        (PoleRegion(alpha=1.1), False),
        (PoleRegion(rho=2.3), True),
        (PoleRegion(rho=2.2), False),
        (PoleRegion(min_damping=0.4), True),
        (PoleRegion(min_damping=0.5), False),
    ],
)
def test_each_region_lmi_is_exact_for_a_normal_matrix(region, inside):
    """With ``𝒳 = I`` and a normal ``𝒜`` with poles ``-1 ± 2j`` (decay 1 1/s, magnitude √5
    rad/s, damping 1/√5), each region LMI holds exactly when the poles lie in the region."""
    a = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    blocks = Lmi12Blocks(
        a=cp.Constant(a),
        b=cp.Constant(0.0),
        c=cp.Constant(0.0),
        d=cp.Constant(0.0),
        x=cp.Constant(np.eye(2)),
    )
    (con,) = region_constraints(region, blocks, 0.0)
    assert (float(np.max(con.residual)) <= 1e-12) == inside


def test_strictly_proper_variables_fix_d_hat(problem):
    v = lmi12_variables(problem["lmi_plant"], 2.0, strictly_proper=True)
    assert isinstance(v.D_hat, np.ndarray) and not np.any(v.D_hat) and v.g == 2.0


# --------------------------------------------------------------------------------------------
# Reconstruct


def test_factors_multiply_to_i_minus_xy_with_the_least_condition(problem):
    (sol,) = problem["final"]
    M, N, s = factor_i_minus_xy(sol.X, sol.Y)
    n = sol.X.shape[0]
    target = np.eye(n) - sol.X @ sol.Y
    np.testing.assert_allclose(M @ N.T, target, atol=1e-12 * np.abs(target).max())
    np.testing.assert_allclose(np.linalg.cond(M), np.sqrt(np.linalg.cond(target)), rtol=1e-8)
    np.testing.assert_allclose(s, np.linalg.svd(target, compute_uv=False), rtol=1e-12)
    X = np.array([[2.0, 0.5], [0.5, 1.0]])
    with pytest.raises(errors.SynthesisError, match="singular"):
        factor_i_minus_xy(X, np.linalg.inv(X))


def test_reconstruct_and_map_back_achieve_the_lmi_bound_on_the_shifted_plant(problem):
    plant, (sol,) = problem["plant"], problem["final"]
    io_scaled, report = reconstruct(problem["lmi_plant"], sol)
    io = problem["balanced"].shifted(io_scaled)
    norm = _t_inf_norm(_shifted(plant), _controller(io))
    assert problem["gamma_opt"] * (1 - 1e-6) <= norm <= sol.gamma * (1 + 1e-6)
    assert report.cond_i_minus_xy >= 1


# --------------------------------------------------------------------------------------------
# Deliver: loop shift and free gains


def _delivered_io(problem):
    """The shifted controller of the fixture's back-off solution (free gains zero)."""
    io_scaled, _ = reconstruct(problem["lmi_plant"], problem["final"][0])
    return problem["balanced"].shifted(io_scaled)


def _shift_only(plant) -> Chain:
    """The chain of a problem that only needs the loop shift of the plant's ``D``."""
    return Chain((LoopShift.of(Problem.from_plant(plant)),))


def _free_gains(plant, io, **settings):
    delivery = Delivery(plant, _shift_only(plant), opt.check(plant, **settings))
    return delivery.free_gains(io)


def test_delivery_gives_the_shifted_closed_loop_on_the_true_plant(problem):
    plant0 = problem["plant"]
    rng = np.random.default_rng(5)
    plant = plant0.replace(D=0.4 * rng.standard_normal(plant0.D.shape))
    io = _delivered_io(problem)
    b_u = rng.standard_normal((plant.n, plant.nu))
    d_ru = rng.standard_normal((plant.nf, plant.nu))
    controller, shifted = _free_gains(plant, io, b_u=b_u, d_ru=d_ru)
    np.testing.assert_array_equal(controller.b_u, b_u)
    np.testing.assert_array_equal(controller.d_ru, d_ru)
    assert not np.allclose(controller.d, shifted.d)
    _assert_same_loop(closed_loop(plant, controller), closed_loop(_shifted(plant), shifted))
    # The free gains of Lemma 3.2 change the controller, not the loop.
    bare, _ = _free_gains(plant, io)
    assert not np.allclose(controller.a, bare.a)
    _assert_same_loop(closed_loop(plant, controller), closed_loop(plant, bare))


def test_delivery_with_d_zero_is_the_identity_and_stabilizing_bu_is_hurwitz(problem):
    plant = problem["plant"]
    io = _delivered_io(problem)
    controller, shifted = _free_gains(plant, io)
    for name, m in controller.matrices().items():
        np.testing.assert_array_equal(shifted.matrices()[name], m)
    assert LoopShift(D=np.zeros_like(plant.D)).back(io) is io
    stab, _ = _free_gains(plant, io, b_u="stabilizing")
    assert np.max(np.linalg.eigvals(stab.a).real) < 0
    _assert_same_loop(closed_loop(plant, stab), closed_loop(plant, controller))


def test_loop_shift_back_refuses_an_ill_posed_loop():
    k = io_controller(
        a=-np.eye(1),
        b_y=np.ones((1, 1)),
        c=np.ones((1, 1)),
        d=-np.ones((1, 1)),
        c_r=np.zeros((0, 1)),
        d_ry=np.zeros((0, 1)),
    )
    with pytest.raises(errors.SynthesisError, match="singular"):
        LoopShift(D=np.ones((1, 1))).back(k)  # I + D̂₀ D = 0


# --------------------------------------------------------------------------------------------
# Certify


def test_certify_agrees_with_a_dense_frequency_sweep():
    plant = paper_plant()
    design = syn.synthesize(plant, method="lmi", backoff=0.01)
    c = design.certificate
    loop = closed_loop(plant, design.controller)
    assert c.stable == bool(np.max(np.linalg.eigvals(loop.A).real) < 0)
    # ω = 0 matters: T_zf peaks at DC and has dropped threefold by 1e-3 rad/s.
    grid = [[0.0], np.logspace(-6, 6, 3000), [c.peak_frequency]]
    omegas = np.unique(np.concatenate(grid))
    omegas = omegas[np.isfinite(omegas)]
    for (out, inp), norm in {
        ("ze", "df"): c.gamma_verified,
        ("z", "d"): c.hinf_zd,
        ("z", "f"): c.hinf_zf,
        ("e", "df"): c.hinf_e,
    }.items():
        peak, _ = _sweep_peak(*loop.block(out, inp), omegas)
        assert peak <= norm * (1 + 1e-8), (out, inp)
        assert peak >= norm * (1 - 1e-3), (out, inp)
    near = c.peak_frequency * np.linspace(0.999, 1.001, 201)
    peak, _ = _sweep_peak(*loop.block("ze", "df"), near)
    assert peak == pytest.approx(c.gamma_verified, rel=1e-6)


def test_delivery_raises_only_when_certification_is_required():
    plant, _ = _normalised_problem(0)
    design = syn.synthesize(plant)
    low = 0.5 * design.gamma_verified
    io = design.diagnostics.shifted_controller
    delivery = Delivery(plant, _shift_only(plant), design.options)
    with pytest.raises(errors.SynthesisError, match="certification"):
        delivery.deliver(io, low)
    d = delivery.deliver(io, low, require_certified=False)
    assert not d.certified and d.certificate.within(design.gamma)


def test_certify_of_the_default_design_agrees_with_a_dense_frequency_sweep():
    """The default (regularised Riccati) design of the paper plant has modes near 1e6 rad/s;
    its certified ‖T_inf‖∞ still matches a dense sweep."""
    plant = paper_plant()
    design = syn.synthesize(plant)
    c = design.certificate
    loop = closed_loop(plant, design.controller)
    omegas = np.unique(np.concatenate([[0.0], np.logspace(-6, 8, 4000), [c.peak_frequency]]))
    peak, _ = _sweep_peak(*loop.block("ze", "df"), omegas[np.isfinite(omegas)])
    assert c.gamma_verified * (1 - 1e-3) <= peak <= c.gamma_verified * (1 + 1e-7)
