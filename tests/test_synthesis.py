"""LMI synthesis (Lemma 3.1) against the Riccati solution, with its certificate."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.analysis.norms import freqresp
from fdcontrol.synthesis.options import COMMON_NAMES, SynthesisOptions
from fdcontrol.synthesis.synthesize import synthesize as _synthesize
from fdcontrol.synthesis.transforms import LoopShift
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import paper_plant
from reference_hinf import dgkf_gamma_opt


def synthesize(plant, options: SynthesisOptions | None = None, **settings):
    """The LMI path of :func:`fdcontrol.synthesize` (this file tests Lemma 3.1), with the 1 %
    back-off these tests were written for unless another is given; a rare setting among
    ``settings`` goes into ``options``."""
    common = {k: v for k, v in settings.items() if k in COMMON_NAMES}
    rare = {k: v for k, v in settings.items() if k not in COMMON_NAMES}
    base = SynthesisOptions(**rare) if options is None else options.with_(**rare)
    return _synthesize(plant, **{"method": "lmi", "backoff": 0.01, **common}, options=base)


def _normalised_problem(seed: int, n: int = 3, with_fault_sensor: bool = True):
    """A DGKF-normalised problem (D11 = 0, D12 = [0; I], D21 = [0 I]) as a plant (1)-(3).

    With ``with_fault_sensor``, each fault drives a measurement of its own and nothing else,
    so ``r = y_f`` gives ``e = 0``: the optimal ‖T_inf‖∞ is then the optimal ‖T_zd‖∞, i.e. the
    Riccati (DGKF) γ of the normalised problem.
    """
    rng = np.random.default_rng(seed)
    nu, ny, nw1, nz1, nf = 1, 1, 2, 2, (1 if with_fault_sensor else 0)
    A = rng.standard_normal((n, n))
    B1 = rng.standard_normal((n, nw1))
    B2 = rng.standard_normal((n, nu))
    C1 = rng.standard_normal((nz1, n))
    C2 = rng.standard_normal((ny, n))
    nd = nw1 + ny
    plant = Plant(
        A=A,
        B=B2,
        Bd=np.hstack([B1, np.zeros((n, ny))]),
        Bf=np.zeros((n, nf)),
        C=np.vstack([C2, np.zeros((nf, n))]),
        D=np.zeros((ny + nf, nu)),
        Dd=np.vstack([np.hstack([np.zeros((ny, nw1)), np.eye(ny)]), np.zeros((nf, nd))]),
        Df=np.vstack([np.zeros((ny, nf)), np.eye(nf)]),
        Cz=np.vstack([C1, np.zeros((nu, n))]),
        Dz=np.vstack([np.zeros((nz1, nu)), np.eye(nu)]),
        Dzd=np.zeros((nz1 + nu, nd)),
        name=f"normalised problem {seed}",
    )
    gamma_opt = dgkf_gamma_opt(A, B1, B2, C1, C2)
    return plant, gamma_opt


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_minimum_gamma_matches_riccati_optimum(seed):
    plant, gamma_opt = _normalised_problem(seed)
    design = synthesize(plant)
    assert design.certified
    # The LMI minimum approaches the Riccati infimum from above (strictness margin, solver
    # tolerance); the verified norm of the reconstructed controller cannot go below it.
    assert design.gamma_min == pytest.approx(gamma_opt, rel=2e-3)
    assert design.gamma == pytest.approx(1.01 * design.gamma_min, rel=1e-12)
    assert gamma_opt * (1 - 1e-6) <= design.gamma_verified <= design.gamma * (1 + 1e-3)


def test_without_faults_it_is_plain_hinf_output_feedback():
    plant, gamma_opt = _normalised_problem(5, with_fault_sensor=False)
    design = synthesize(plant)
    assert design.controller.nr == 0
    assert design.gamma_min == pytest.approx(gamma_opt, rel=2e-3)


def test_backoff_and_given_gamma_are_certified_above_the_minimum():
    plant, gamma_opt = _normalised_problem(1)
    backed = synthesize(plant, backoff=0.1)
    assert backed.gamma == pytest.approx(1.1 * backed.gamma_min, rel=1e-9)
    assert backed.certified and backed.gamma_verified <= backed.gamma * (1 + 1e-3)
    given = synthesize(plant, gamma=1.5 * gamma_opt)
    assert given.gamma_min is None and given.gamma == 1.5 * gamma_opt
    assert given.certified


def test_gamma_below_the_optimum_is_infeasible():
    plant, gamma_opt = _normalised_problem(2)
    with pytest.raises(errors.SynthesisError, match="status"):
        synthesize(plant, gamma=0.5 * gamma_opt)


def _freq_close(loop_a, loop_b, omegas=(0.0, 0.3, 2.0, 17.0, 150.0)):
    ga = freqresp(loop_a.A, loop_a.B, loop_a.C, loop_a.D, omegas)
    gb = freqresp(loop_b.A, loop_b.B, loop_b.C, loop_b.D, omegas)
    np.testing.assert_allclose(ga, gb, rtol=1e-7, atol=1e-9 * np.abs(gb).max())


def test_free_gains_bu_dru_leave_the_closed_loop_unchanged():
    plant, _ = _normalised_problem(3)
    rng = np.random.default_rng(7)
    base = synthesize(plant)
    b_u = rng.standard_normal((plant.n, plant.nu))
    d_ru = rng.standard_normal((plant.nf, plant.nu))
    other = synthesize(plant, b_u=b_u, d_ru=d_ru)
    np.testing.assert_array_equal(other.controller.b_u, b_u)
    np.testing.assert_array_equal(other.controller.d_ru, d_ru)
    assert not np.allclose(other.controller.a, base.controller.a)
    _freq_close(closed_loop(plant, other.controller), closed_loop(plant, base.controller))
    assert other.gamma_verified == pytest.approx(base.gamma_verified, rel=1e-9)


def test_loop_shift_gives_the_designed_closed_loop_on_the_true_plant():
    plant0, _ = _normalised_problem(0)
    rng = np.random.default_rng(11)
    plant = plant0.replace(D=0.5 * rng.standard_normal(plant0.D.shape))
    design = synthesize(plant, backoff=0.05)
    assert design.certified
    # Closed loop of the true plant (D != 0) with the returned controller equals that of the
    # shifted plant (D = 0) with the controller the LMI designed for it.
    _freq_close(
        closed_loop(plant, design.controller),
        closed_loop(plant.replace(D=np.zeros_like(plant.D)), design.diagnostics.shifted_controller),
    )
    assert not np.allclose(design.controller.d, design.diagnostics.shifted_controller.d)


def test_pole_region_is_respected():
    plant, _ = _normalised_problem(1)
    alpha, rho = 0.5, 20.0
    design = synthesize(plant, alpha=alpha, rho=rho, min_damping=0.3, backoff=0.05)
    poles = design.closed_loop_poles
    assert np.all(poles.real <= -alpha * (1 - 1e-6))
    assert np.all(np.abs(poles) <= rho * (1 + 1e-6))
    damping = -poles.real / np.abs(poles)
    assert np.all(damping >= 0.3 * (1 - 1e-6))


def test_strictly_proper_control_has_no_feedthrough():
    plant, gamma_opt = _normalised_problem(0)
    design = synthesize(plant, strictly_proper=True, backoff=0.05)
    np.testing.assert_array_equal(design.controller.d, 0.0)
    assert design.certified and design.gamma_min >= gamma_opt * (1 - 2e-3)


def test_paper_plant_is_certified():
    design = synthesize(paper_plant())
    assert design.certified
    c = design.certificate
    assert c.stable and np.isfinite(design.gamma_verified)
    assert max(c.hinf_zd, c.hinf_zf, c.hinf_e) <= design.gamma_verified * (1 + 1e-9)
    assert design.controller.nu == 2 and design.controller.ny == 4 and design.controller.nr == 2


def test_unstabilisable_plant_is_rejected_naming_the_mode():
    plant = Plant(
        A=np.diag([1.0, -1.0]),
        B=np.array([[0.0], [1.0]]),
        Bd=np.ones((2, 1)),
        C=np.eye(2),
        Df=np.zeros((2, 1)),
        Cz=np.eye(2),
    )
    with pytest.raises(errors.SynthesisError, match=r"stabilisable.*1\+0j"):
        synthesize(plant)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        (dict(backoff=-0.1), "backoff"),
        (dict(gamma=0.0), "gamma"),
        (dict(alpha=-1.0), "alpha"),
        (dict(rho=0.0), "rho"),
        (dict(min_damping=1.5), "min_damping"),
        (dict(min_damping=1.0), "min_damping"),
        (dict(gamma="big"), "gamma"),
        (dict(alpha=float("nan")), "alpha"),
        (dict(separation=0.5), "separation"),
        (dict(margin=-1e-7), "margin"),
        (dict(b_u=np.zeros((3, 3))), "b_u"),
        (dict(d_ru=np.zeros((1, 5))), "d_ru"),
    ],
)
def test_bad_options_are_value_errors_naming_the_option(kwargs, needle):
    plant, _ = _normalised_problem(0)
    with pytest.raises(ValueError, match=needle):
        synthesize(plant, **kwargs)


def test_stabilizing_bu_makes_the_observer_hurwitz_and_keeps_the_loop():
    plant = paper_plant()
    base = synthesize(plant)
    stab = synthesize(plant, b_u="stabilizing")
    assert np.max(np.linalg.eigvals(base.controller.a).real) > 0  # Ā itself is unstable here
    assert np.max(np.linalg.eigvals(stab.controller.a).real) < 0
    _freq_close(closed_loop(plant, stab.controller), closed_loop(plant, base.controller))
    with pytest.raises(errors.ParameterError, match="b_u"):
        synthesize(plant, b_u="stable")


def test_feasibility_conditioning_and_bad_choice():
    plant, _ = _normalised_problem(2)
    design = synthesize(plant, backoff=0.05, options=SynthesisOptions(conditioning="feasibility"))
    assert design.diagnostics.conditioning == "feasibility" and design.certified
    with pytest.raises(errors.ParameterError, match="conditioning"):
        synthesize(plant, options=SynthesisOptions(conditioning="tight"))


def test_loop_shift_margin_is_the_smallest_singular_value():
    plant = paper_plant()
    design = synthesize(plant)
    shifted = design.diagnostics.shifted_controller
    want = np.linalg.svd(np.eye(2) + shifted.d @ plant.D, compute_uv=False)[-1]
    assert design.diagnostics.loop_shift_margin == pytest.approx(want, rel=1e-12)
    assert 0 < design.diagnostics.loop_shift_margin < 1
    assert LoopShift(D=plant.D).margin(np.zeros((2, 4))) == 1.0


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_a_setting_the_cvxpy_solver_does_not_take_is_a_parameter_error(solver):
    with pytest.raises(errors.ParameterError, match=f"solver_options.*{solver}.*bogus_setting"):
        _synthesize(
            paper_plant(),
            method="lmi",
            options=SynthesisOptions(
                backend="cvxpy", solver=solver, solver_options={"bogus_setting": 1}
            ),
        )
