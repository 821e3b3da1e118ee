"""Multi-model synthesis (sequential convex, worst vertex): certificates at every vertex by an
independent norm, one vertex is the nominal design, the worst case never increases, the
derivative of σ̄ against finite differences, the nominal cap, typed errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg

from affine_family import member as _member
from fdcontrol.errors import InputError, ParameterError
from fdcontrol.weighted.design import synthesize_weighted, weighted_loop
from fdcontrol.weighted.multimodel import (
    blended,
    k_matrices,
    loop_sigma,
    observer_controller,
    sigma_gradient,
    synthesize_multimodel,
)
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol.weighted.weights import first_order, makeweight


def member(theta: float, seed: int = 5):
    """The affine family with a θ-dependent u → y feedthrough."""
    return _member(theta, seed, feedthrough=0.1)


def weighted(theta: float):
    return weighted_plant(
        member(theta), u=0.3, e=makeweight(10.0, 1.0, 0.1), z=first_order(2.0, 3.0, 0.2), noise=0.05
    )


VERTICES = (0.0, -1.0, 1.0)


@pytest.fixture(scope="module")
def design():
    return synthesize_multimodel([weighted(t) for t in VERTICES], max_iterations=25)


def response(loop, w: float) -> np.ndarray:
    """``C (jωI − A)⁻¹ B + D`` by scipy's LU."""
    n = loop.A.shape[0]
    return loop.C @ scipy.linalg.solve(1j * w * np.eye(n) - loop.A, loop.B) + loop.D


def sweep_peak(aug, controller) -> float:
    """Largest σ̄ of the weighted loop on a dense grid (a lower bound of ‖·‖∞), a second
    algorithm beside the certificate's Hamiltonian level sets."""
    loop = weighted_loop(aug, controller)
    return max(scipy.linalg.svdvals(response(loop, w))[0] for w in np.logspace(-3, 4, 3000))


def test_the_certificate_holds_at_every_vertex(design):
    assert len(design.vertex_certificates) == len(VERTICES)
    for theta, cert in zip(VERTICES, design.vertex_certificates, strict=True):
        aug = weighted(theta).augmented
        assert cert.stable and cert.converged
        assert np.max(np.linalg.eigvals(weighted_loop(aug, design.controller).A).real) < 0
        peak = sweep_peak(aug, design.controller)
        assert peak <= cert.gamma_verified * (1 + 1e-6)
        assert peak >= cert.gamma_verified * (1 - 1e-2)
    assert design.worst_gamma == max(c.gamma_verified for c in design.vertex_certificates)


def test_it_trades_the_nominal_for_the_worst_case(design):
    optima = [synthesize_weighted(weighted(t)).gamma_opt for t in VERTICES]
    nominal_worst = design.start_worst_gamma
    assert design.worst_gamma <= nominal_worst
    assert design.worst_gamma >= max(optima) * (1 - 1e-6)  # no vertex below its own optimum
    assert design.nominal_gamma >= optima[0] * (1 - 1e-6)
    k_nominal = synthesize_weighted(weighted(0.0)).controller
    worst_of_nominal = max(sweep_peak(weighted(t).augmented, k_nominal) for t in VERTICES)
    assert design.worst_gamma < 0.9 * worst_of_nominal


def test_the_start_is_no_worse_than_any_vertex_design(design):
    for t in VERTICES:
        k = synthesize_weighted(weighted(t)).controller
        worst = max(sweep_peak(weighted(v).augmented, k) for v in VERTICES)
        assert design.start_worst_gamma <= worst * (1 + 1e-6)


def test_a_blended_design_model_is_the_convex_combination_of_the_vertices():
    a, b = weighted(-1.0), weighted(1.0)
    assert blended(a, b, 0.0).augmented.A.tolist() == a.augmented.A.tolist()
    mid = blended(a, b, 0.25).augmented
    for name in ("A", "B2", "C2", "D22"):
        expected = 0.75 * getattr(a.augmented, name) + 0.25 * getattr(b.augmented, name)
        np.testing.assert_allclose(getattr(mid, name), expected, rtol=1e-15, atol=1e-15)
    assert mid.blocks == a.augmented.blocks and mid.nu == a.augmented.nu


def test_the_worst_case_never_increases_over_the_iterations(design):
    values = [design.start_worst_gamma] + [h.worst_gamma for h in design.history]
    assert len(design.history) >= 3
    assert all(b <= a for a, b in itertools.pairwise(values))
    assert values[-1] == design.worst_gamma


def test_one_vertex_is_the_nominal_design():
    wp = weighted(0.0)
    nominal = synthesize_weighted(wp)
    single = synthesize_multimodel([wp], max_iterations=10)
    assert single.nominal_gamma_opt == pytest.approx(nominal.gamma_opt, rel=1e-12)
    assert single.start_worst_gamma == pytest.approx(nominal.gamma_verified, rel=1e-9)
    assert nominal.gamma_opt * (1 - 1e-6) <= single.worst_gamma <= nominal.gamma_verified
    assert single.worst_gamma == pytest.approx(nominal.gamma_opt, rel=5e-3)


def test_the_nominal_cap_holds_with_a_slack():
    vertices = [weighted(t) for t in VERTICES]
    traded = synthesize_multimodel(vertices, nominal_slack=0.05, max_iterations=10)
    start = traded.start_certificates[0].gamma_verified
    assert traded.gamma_cap == pytest.approx(max(1.05 * traded.nominal_gamma_opt, start))
    assert traded.nominal_gamma <= traded.gamma_cap * (1 + 1e-9)
    assert all(h.nominal_gamma <= traded.gamma_cap * (1 + 1e-9) for h in traded.history)


def test_sigma_and_its_gradient_against_the_loop_and_finite_differences():
    wp = weighted(1.0)
    km = k_matrices(synthesize_weighted(wp).controller)
    aug = wp.augmented
    loop = weighted_loop(aug, observer_controller(km, wp.plant.nu))
    rng = np.random.default_rng(3)
    direction = rng.standard_normal(km.vector().size)
    for w in (0.05, 1.3, 40.0):
        value, slope = sigma_gradient(aug, km, w)
        assert value == pytest.approx(scipy.linalg.svdvals(response(loop, w))[0], rel=1e-9)
        step = 1e-6
        up = loop_sigma(aug, km.with_vector(km.vector() + step * direction), np.array([w]))[0]
        down = loop_sigma(aug, km.with_vector(km.vector() - step * direction), np.array([w]))[0]
        assert slope @ direction == pytest.approx((up - down) / (2 * step), rel=1e-5, abs=1e-9)


def test_the_controller_round_trips_through_its_matrices():
    k = synthesize_weighted(weighted(0.5)).controller
    back = observer_controller(k_matrices(k), k.nu)
    wp = weighted(0.5)
    a, b = weighted_loop(wp.augmented, k), weighted_loop(wp.augmented, back)
    np.testing.assert_allclose(b.A, a.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.C, a.C, rtol=1e-12, atol=1e-12)


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="vertices"):
        synthesize_multimodel([])
    other = weighted_plant(member(0.0), u=0.3, e=makeweight(10.0, 1.0, 0.1), noise=0.05)
    with pytest.raises(InputError, match="structure"):
        synthesize_multimodel([weighted(0.0), other])
    with pytest.raises(ParameterError, match="nominal_slack"):
        synthesize_multimodel([weighted(0.0)], nominal_slack=-0.1)
    with pytest.raises(ParameterError, match="max_iterations"):
        synthesize_multimodel([weighted(0.0)], max_iterations=2.5)
