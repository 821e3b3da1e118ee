"""The front-rear delay in the railway's H∞ model: the Padé track weight, the delayed-input
norm of a weighted loop and the operating-range grid point that reports it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdcontrol.analysis.delayed_norm import pade_input_norm
from fdcontrol.analysis.norms import freqresp
from fdcontrol.weighted.design import synthesize_weighted, weighted_loop
from fdcontrol_railway import paper_plant, track
from fdcontrol_railway.studies.operating_range import grid_point, loaded_plant
from fdcontrol_railway.weighting import (
    DELAY_PHASE_TOLERANCE,
    delayed_weighted_norm,
    railway_weighted_plant,
    track_band,
)


@pytest.fixture(scope="module")
def nominal():
    """The nominal weighted design (empty vehicle, 55 m/s, independent track inputs)."""
    return synthesize_weighted(railway_weighted_plant(loaded_plant(0.0)))


def test_front_rear_delay_is_the_bogie_spacing_over_the_speed():
    assert track.front_rear_delay(55.0) == pytest.approx(19.0 / 55.0, rel=1e-15)
    assert track.realised_delay(1e-5, speed=70.0) == pytest.approx(19.0 / 70.0, abs=5e-6)


@pytest.mark.parametrize("speed", [30.0, 55.0, 70.0])
def test_padé_track_weight_is_the_delay_within_its_phase_tolerance_over_the_band(speed):
    """W_d = √S₁ [1; P_N]: front exact, rear within √S₁·tol of √S₁ e^{−jωτ} on the band,
    all-pass everywhere."""
    plant = paper_plant()
    wp = railway_weighted_plant(plant, speed, delay=True)
    w_d = wp.weights["W_d"]
    band = track_band(plant, speed)
    omega = np.linspace(0.0, band, 4001)
    g = freqresp(w_d.A, w_d.B, w_d.C, w_d.D, omega)[:, :, 0]
    root = math.sqrt(track.velocity_density(speed))
    np.testing.assert_allclose(g[:, 0], root, rtol=1e-14)
    exact = root * np.exp(-1j * omega * track.front_rear_delay(speed))
    assert np.max(np.abs(g[:, 1] - exact)) <= root * DELAY_PHASE_TOLERANCE
    far = freqresp(w_d.A, w_d.B, w_d.C, w_d.D, np.geomspace(band, 1e4, 200))[:, 1, 0]
    np.testing.assert_allclose(np.abs(far), root, rtol=1e-10)
    assert wp.augmented.nd == 1 and wp.augmented.A.shape[0] == 24 + w_d.n


def test_track_band_is_where_the_passive_weighted_response_falls_to_a_tenth():
    """Independent: the passive vehicle's σ̄(W_z T_zd W_d) from the unweighted plant and the
    comfort weight, evaluated directly."""
    from fdcontrol_railway.weighting import comfort_weight

    plant = paper_plant()
    band = track_band(plant, 55.0)
    wz = comfort_weight()
    root = math.sqrt(track.velocity_density(55.0))

    def gain(w):
        tzd = freqresp(plant.A, plant.Bd, plant.Cz, plant.Dzd, [w])[0]
        wk = freqresp(wz.A, wz.B, wz.C, wz.D, [w])[0, 0, 0]
        return float(np.linalg.norm(wk * tzd * root, 2))

    peak = max(gain(w) for w in np.geomspace(0.1, 100.0, 2000))
    assert gain(band) >= 0.1 * peak > gain(band * 1.02)
    assert track_band(plant, 30.0) == band  # W_d scales all channels alike


def test_delayed_norm_of_the_weighted_loop_equals_the_padé_level_set(nominal):
    aug = railway_weighted_plant(loaded_plant(0.0), 55.0).augmented
    result = delayed_weighted_norm(aug, nominal.controller, 55.0)
    loop = weighted_loop(aug, nominal.controller)
    tau = track.front_rear_delay(55.0)
    pade = pade_input_norm(loop.A, loop.B, loop.C, loop.D, lead=0, lag=1, delay=tau, order=16)
    assert result.norm == pytest.approx(pade, rel=1e-6)
    assert result.independent == pytest.approx(nominal.gamma_verified, rel=1e-6)
    assert nominal.gamma_verified < result.norm <= result.bound


def test_grid_point_reports_the_delayed_norm_beside_gamma(nominal):
    point = grid_point(nominal.controller, 0.4, 70.0)
    aug = railway_weighted_plant(loaded_plant(0.4), 70.0).augmented
    assert point.gamma_delayed == delayed_weighted_norm(aug, nominal.controller, 70.0).norm
    assert point.gamma < point.gamma_delayed <= math.sqrt(2.0) * point.gamma * (1 + 1e-9)


def test_a_design_with_the_padé_delay_model_is_certified_on_the_real_delay():
    """Designed on the Padé model (one track input), its loop's norm with the exact delay
    is its certified γ within 1 % (the Padé phase error's share)."""
    plant = paper_plant()
    design = synthesize_weighted(railway_weighted_plant(plant, 55.0, delay=True))
    assert design.certified
    aug = railway_weighted_plant(plant, 55.0).augmented
    exact = delayed_weighted_norm(aug, design.controller, 55.0).norm
    assert exact == pytest.approx(design.gamma_verified, rel=0.01)


def test_an_explicit_delay_order_is_used_and_a_bad_one_is_refused():
    from fdcontrol import errors

    plant = paper_plant()
    assert railway_weighted_plant(plant, 55.0, delay=True, delay_order=4).weights["W_d"].n == 4
    with pytest.raises(errors.ParameterError, match="`order`"):
        railway_weighted_plant(plant, 55.0, delay=True, delay_order=0)
