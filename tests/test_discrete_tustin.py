"""The Tustin form of the discrete synthesis: the bilinear map of plant, controller and pole
regions checked by direct evaluation, and designs in Tustin form against the delta form (a
second formulation of the same discrete problem)."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.runtime.controller import io_controller
from fdcontrol.synthesis import conic, regions
from fdcontrol.synthesis import time_base as discrete
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.regions import PoleRegion
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.synthesis.transforms import LoopShift
from test_discrete_synthesis import _delta_poles, _discrete_plant


def _to_z(s: complex | np.ndarray, dt: float):
    """``z = (1 + s dt/2)/(1 - s dt/2)``."""
    return (1 + 0.5 * s * dt) / (1 - 0.5 * s * dt)


def _response(a, b, c, d, point: complex) -> np.ndarray:
    return c @ np.linalg.solve(point * np.eye(a.shape[0]) - a, b) + d


def test_tustin_problem_has_the_frequency_response_of_the_discrete_plant_on_every_channel():
    p = _discrete_plant(3, dt=0.05)
    problem = Problem.from_plant(p)
    t = discrete.tustin_problem(LoopShift.of(problem).forward(problem))
    assert t.form == "tustin" and t.dt == p.dt
    b_d = np.hstack([p.B, p.Bd, p.Bf])
    c_d = np.vstack([p.C, p.Cz])
    zero = np.zeros((p.nz, p.nf))
    d_d = np.block([[np.zeros_like(p.D), p.Dd, p.Df], [p.Dz, p.Dzd, zero]])  # D left out
    b_c = np.hstack([t.B, t.Bd, t.Bf])
    c_c = np.vstack([t.C, t.Cz])
    d_c = np.block([[t.D, t.Dd, t.Df], [t.Dz, t.Dzd, t.dzf]])
    assert np.abs(t.dzf).max() > 1e-3  # the map creates an f -> z feedthrough
    for theta in (1e-3, 0.3, 1.7, 3.0):
        nu = (2 / p.dt) * np.tan(theta / 2)
        g_d = _response(p.A, b_d, c_d, d_d, np.exp(1j * theta))
        g_c = _response(t.A, b_c, c_c, d_c, 1j * nu)
        np.testing.assert_allclose(g_c, g_d, atol=1e-10 * max(1.0, np.abs(g_d).max()))


def test_from_tustin_maps_a_controller_to_the_same_response_on_the_unit_circle():
    rng = np.random.default_rng(4)
    n, ny, nu, nf, dt = 4, 3, 2, 2, 0.01
    r = rng.standard_normal
    k = io_controller(
        a=r((n, n)) * 20,
        b_y=r((n, ny)),
        c=r((nu, n)),
        d=r((nu, ny)),
        c_r=r((nf, n)),
        d_ry=r((nf, ny)),
    )
    kd = discrete.from_tustin(k, dt)
    for theta in (0.01, 1.0, 2.9):
        s = 1j * (2 / dt) * np.tan(theta / 2)
        z = np.exp(1j * theta)
        for c, d, cd, dd in ((k.c, k.d, kd.c, kd.d), (k.c_r, k.d_ry, kd.c_r, kd.d_ry)):
            g_c = _response(k.a, k.b_y, c, d, s)
            g_d = _response(kd.a, kd.b_y, cd, dd, z)
            np.testing.assert_allclose(g_d, g_c, rtol=1e-9, atol=1e-9)
    assert kd.dt == dt
    one, zero = np.ones((1, 1)), np.zeros((1, 1))
    at_two_over_dt = io_controller(
        a=np.array([[2 / dt]]), b_y=one, c=one, d=zero, c_r=one, d_ry=zero
    )
    with pytest.raises(errors.SynthesisError, match="2/dt"):
        discrete.from_tustin(at_two_over_dt, dt)


@pytest.mark.parametrize("dt", [1e-3, 5e-3, 0.05])
def test_tustin_discs_are_the_images_of_the_discrete_regions(dt):
    alpha, rho = 0.1, 100.0
    (b1, r1), (b2, r2) = regions.tustin_discs(PoleRegion(alpha=alpha, rho=rho), dt)
    phi = np.linspace(0, 2 * np.pi, 13)
    z_alpha = _to_z(-(b1 + r1) + r1 * np.exp(1j * phi), dt)
    z_rho = _to_z(-(b2 + r2) + r2 * np.exp(1j * phi), dt)
    np.testing.assert_allclose(np.abs(z_alpha), np.exp(-alpha * dt), rtol=1e-9)
    np.testing.assert_allclose(np.abs(z_rho - 1), rho * dt, rtol=1e-9)
    assert regions.tustin_discs(PoleRegion(), dt) == ()


def test_the_general_disc_lmi_of_a_scalar_is_the_disc_on_the_real_axis():
    # [[1, (λ+β)/√R], [·, -2(λ+β)]] > 0  ⟺  -β - 2R < λ < -β (closed form)
    beta, big = 0.5, 10.0
    for lam, inside in ((-0.6, True), (-20.4, True), (-0.4, False), (-20.6, False)):
        blocks = discrete.general_disc_blocks(np.array([[lam]]), np.array([[1.0]]), beta, big)
        m = np.block(blocks)
        assert (np.linalg.eigvalsh(m).min() > 0) == inside


@pytest.mark.parametrize("region", [{}, {"alpha": 0.5, "rho": 4.0}, {"radius": 0.45}])
def test_tustin_and_delta_forms_agree_and_respect_the_region(region):
    p = _discrete_plant(5)
    tustin = synthesize(p, **region, options=SynthesisOptions(discrete_form="tustin"))
    delta = synthesize(p, **region, options=SynthesisOptions(discrete_form="delta"))
    assert tustin.options.discrete_form == "tustin" and "Tustin" in tustin.diagnostics.method_reason
    assert tustin.gamma_min == pytest.approx(delta.gamma_min, rel=2e-3)
    assert tustin.certified and delta.certified
    z = 1.0 + p.dt * _delta_poles(p, tustin.controller)
    if "rho" in region:
        assert np.max(np.abs(z - 1)) <= region["rho"] * p.dt * (1 + 1e-6)
        assert np.max(np.abs(z)) <= np.exp(-region["alpha"] * p.dt) * (1 + 1e-6)
    if "radius" in region:
        assert np.max(np.abs(z)) <= region["radius"] * (1 + 1e-6)


def test_the_form_is_resolved_and_recorded():
    p = _discrete_plant(6)
    assert synthesize(p).options.discrete_form == "tustin"
    design = synthesize(p, min_damping=0.9)
    assert design.options.discrete_form == "delta"
    for kwargs in ({"min_damping": 0.9}, {"strictly_proper": True}, {"rho": 30.0}):
        with pytest.raises(errors.ParameterError, match="tustin"):
            synthesize(p, **kwargs, options=SynthesisOptions(discrete_form="tustin"))
    with pytest.raises(errors.ParameterError, match="discrete_form"):
        synthesize(p, options=SynthesisOptions(discrete_form="bilinear"))
    with pytest.raises(errors.ParameterError, match="discrete-time plants only"):
        synthesize(p.replace(dt=None), options=SynthesisOptions(discrete_form="tustin"))


@pytest.mark.parametrize("form", ["tustin", "delta"])
def test_two_runs_give_the_same_gamma(form):
    p = _discrete_plant(2)
    runs = []
    for _ in range(2):
        conic.clear_cache()
        d = synthesize(
            p,
            alpha=0.5,
            backoff=0.01,
            options=SynthesisOptions(conditioning="feasibility", discrete_form=form),
        )
        runs.append((d.gamma_min, d.gamma_verified))
    assert runs[0] == runs[1]


def test_the_conic_backend_runs_clarabel_on_one_thread():
    # Clarabel's default (one thread per core) changed γ with the core count; the conic
    # backend sets one thread, so its default equals an explicit max_threads=1 on any machine.
    p = _discrete_plant(2)
    default = synthesize(
        p, alpha=0.5, backoff=0.01, options=SynthesisOptions(discrete_form="delta")
    )
    one = synthesize(
        p,
        alpha=0.5,
        backoff=0.01,
        options=SynthesisOptions(discrete_form="delta", solver_options={"max_threads": 1}),
    )
    assert default.gamma_min == one.gamma_min


@pytest.mark.parametrize("dt", [2e-4, 1e-3])
def test_the_half_plane_for_alpha_within_the_rho_disc_lies_in_the_alpha_disc(dt):
    alpha, rho = 0.1, 100.0
    kw = regions.tustin_region(PoleRegion(alpha=alpha, rho=rho), dt)
    ((beta_r, big_r),) = kw["discs"]
    assert alpha < kw["alpha"] <= alpha * 1.01  # tightened by at most 1 %
    # the boundary of {Re s <= -β''} ∩ rho disc: its chord and its left arc
    centre = -(beta_r + big_r)
    half = np.sqrt(big_r**2 - (kw["alpha"] + centre) ** 2)
    chord = -kw["alpha"] + 1j * np.linspace(-half, half, 201)
    phi = np.linspace(0, 2 * np.pi, 2001)
    arc = centre + big_r * np.exp(1j * phi)
    arc = arc[arc.real <= -kw["alpha"]]
    for s in (chord, arc):
        assert np.all(np.abs(_to_z(s, dt)) <= np.exp(-alpha * dt) * (1 + 1e-12))
        assert np.all(np.abs(_to_z(s, dt) - 1) <= rho * dt * (1 + 1e-12))
    # at 200 Hz the tightening would exceed 1 %: the exact disc is kept
    assert "alpha" not in regions.tustin_region(PoleRegion(alpha=alpha, rho=rho), 5e-3)


def test_a_solver_other_than_clarabel_gets_no_clarabel_settings():
    # The Tustin form's Clarabel setting (equilibration off) is not passed to another solver.
    p = _discrete_plant(2)
    design = synthesize(
        p,
        alpha=0.5,
        options=SynthesisOptions(backend="cvxpy", solver="SCS", discrete_form="tustin"),
    )
    assert design.options.discrete_form == "tustin"
    assert design.certified
