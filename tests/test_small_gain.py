"""Small-gain segment synthesis: the certificate holds at every vertex and between them,
one vertex is the nominal design, vertices off one segment are refused."""

from __future__ import annotations

import numpy as np
import pytest

from affine_family import member
from fdcontrol.errors import InputError
from fdcontrol.weighted.design import certify_weighted, synthesize_weighted
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol.weighted.small_gain import segment, synthesize_small_gain
from fdcontrol.weighted.weights import first_order, makeweight


def weighted(theta: float):
    return weighted_plant(
        member(theta), u=0.3, e=makeweight(10.0, 1.0, 0.1), z=first_order(2.0, 3.0, 0.2), noise=0.05
    )


def test_certificate_holds_at_every_vertex_and_between():
    design = synthesize_small_gain([weighted(-1.0), weighted(1.0)])
    assert design.rank >= 1
    for theta in (-1.0, -0.5, 0.0, 0.3, 1.0):
        cert = certify_weighted(weighted(theta).augmented, design.controller)
        assert cert.stable
        assert cert.gamma_verified <= design.gamma * (1 + 1e-6)
    assert len(design.vertex_certificates) == 2
    assert design.worst_vertex_gamma <= design.gamma


def test_robust_level_is_not_below_any_vertex_optimum():
    design = synthesize_small_gain([weighted(-1.0), weighted(1.0)])
    for theta in (-1.0, 1.0):
        assert design.gamma >= synthesize_weighted(weighted(theta)).gamma_opt


def test_one_vertex_is_the_nominal_design():
    wp = weighted(0.0)
    single = synthesize_small_gain([wp])
    nominal = synthesize_weighted(wp, backoff=1e-3)
    assert single.rank == 0
    assert single.gamma == pytest.approx(nominal.gamma, rel=1e-12)
    for name, m in nominal.controller.matrices().items():
        np.testing.assert_allclose(single.controller.matrices()[name], m, rtol=1e-9, atol=1e-12)


def test_vertices_off_one_segment_are_refused():
    other = weighted_plant(
        member(0.0, seed=6),
        u=0.3,
        e=makeweight(10.0, 1.0, 0.1),
        z=first_order(2.0, 3.0, 0.2),
        noise=0.05,
    )
    with pytest.raises(InputError, match="not on the segment"):
        segment([weighted(-1.0), weighted(1.0), other])
    assert segment([weighted(-1.0), weighted(1.0), weighted(0.5)]).thetas == pytest.approx(
        (-1.0, 1.0, 0.5)
    )


def test_the_loaded_railway_vehicle_is_one_segment_in_the_inverse_mass():
    """Every matrix of the weighted railway plant is affine in 1/m_b (inertia scaled alike),
    so loads between empty and +40 % lie on the segment, at θ from s = 1/(1 + load)."""
    from fdcontrol_railway.studies.operating_range import loaded_plant
    from fdcontrol_railway.weighting import railway_weighted_plant

    loads = (0.0, 0.4, 0.2, 0.1)
    seg = segment([railway_weighted_plant(loaded_plant(x), 70.0) for x in loads])
    s = [1 / (1 + x) for x in loads]
    centre, half = (s[0] + s[1]) / 2, (s[1] - s[0]) / 2
    assert seg.thetas == pytest.approx([(v - centre) / half for v in s], abs=1e-9)
    assert seg.left.shape[1] == 2  # body bounce and pitch rows
