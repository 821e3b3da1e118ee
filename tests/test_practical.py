"""Practical quantities of the railway vehicle: the frequency-domain RMS values (exact
front-rear delay) against long sampled-data simulations in the Rust runtime, and the
weighted railway design."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol_railway import paper_plant
from fdcontrol_railway.practical import (
    Limits,
    Scenario,
    output_system,
    practical,
    rms_values,
    scenario_run,
    with_sensor_noise,
)
from fdcontrol_railway.weighting import railway_weighted_plant, sensor_noise

LONG = Scenario(noise=sensor_noise(), duration=200.0, seed=4)


def simulated_rms(run: dict, key: str) -> np.ndarray:
    return np.sqrt(np.mean(run[key][2000:] ** 2, axis=0))


def test_passive_stroke_and_acceleration_rms_match_a_long_simulation():
    plant = with_sensor_noise(paper_plant(), LONG.noise)
    system = output_system(plant, None)
    run = scenario_run(plant, None, LONG)
    rms = rms_values(plant, system, LONG, slice(0, None))
    nz, nu = plant.nz, plant.nu
    np.testing.assert_allclose(rms[nz + nu : nz + nu + 2], simulated_rms(run, "stroke"), rtol=0.15)
    np.testing.assert_allclose(rms[:nz], simulated_rms(run, "z"), rtol=0.15)


def test_closed_loop_force_rms_matches_a_long_simulation():
    from fdcontrol.weighted.design import synthesize_weighted

    design = synthesize_weighted(railway_weighted_plant(paper_plant()))
    plant = with_sensor_noise(paper_plant(), LONG.noise)
    system = output_system(plant, design.controller)
    run = scenario_run(plant, design.controller, LONG)
    rms = rms_values(plant, system, LONG, slice(0, None))
    nz, nu = plant.nz, plant.nu
    np.testing.assert_allclose(rms[nz : nz + nu], simulated_rms(run, "u"), rtol=0.15)
    np.testing.assert_allclose(rms[:nz], simulated_rms(run, "z"), rtol=0.15)


def test_the_delay_matters_and_is_the_exact_one():
    """Front and rear in phase (no delay) pitch the body less and bounce it more than the
    true delay: the centre acceleration of the passive vehicle must differ."""
    plant = paper_plant()
    system = output_system(plant, None)
    slow = rms_values(plant, system, Scenario(speed=55.0), slice(0, 1))
    far = rms_values(plant, system, Scenario(speed=5500.0, roughness=2.5e-9), slice(0, 1))
    # same density (A_r v constant), delay 100x shorter: not the same centre acceleration
    assert abs(far[0] / slow[0] - 1) > 0.05


def test_limits_are_checked_on_the_peaks():
    q = practical(paper_plant(), None, Scenario(duration=2.0), Limits(force=1.0, stroke=1e-4))
    assert q.force_peak == [0.0, 0.0] and q.force_within_limit
    assert max(q.stroke_peak) > 1e-4 and not q.stroke_within_limit
    assert q.residual_error_rms == []


def test_weighted_railway_design_printed_and_kinematic_rows_agree():
    """Once noise and effort make the problem regular, the print's rounding of the
    acceleration rows (parts in 1e4) must no longer move γ by more than a few percent."""
    from fdcontrol.weighted.design import synthesize_weighted

    gammas = []
    for rows in ("printed", "kinematic"):
        wp = railway_weighted_plant(paper_plant(rows))
        assert wp.augmented.A.shape == (24, 24)
        design = synthesize_weighted(wp)
        assert design.certified
        gammas.append(design.gamma_verified)
    assert gammas[1] == pytest.approx(gammas[0], rel=0.02)


def test_sensor_noise_channels_have_the_density_over_the_reference_and_skip_zeros():
    from fdcontrol import errors

    plant = paper_plant()
    densities = (2.0, 0.0, 3.0, 5.0)
    unit = with_sensor_noise(plant, densities)
    scaled = with_sensor_noise(plant, densities, reference_density=4.0, unit="m/s")
    assert unit.nd == scaled.nd == plant.nd + 3
    np.testing.assert_array_equal(unit.Dd[[0, 2, 3], plant.nd :], np.diag([2.0, 3.0, 5.0]))
    np.testing.assert_array_equal(unit.Dd[1, plant.nd :], 0.0)
    np.testing.assert_array_equal(scaled.Dd[:, plant.nd :], unit.Dd[:, plant.nd :] / 2.0)
    assert scaled.disturbance_names[plant.nd :] == tuple(
        f"n_{plant.output_names[i]}" for i in (0, 2, 3)
    )
    assert scaled.disturbance_units[plant.nd :] == ("m/s",) * 3
    with pytest.raises(errors.ShapeError, match="`densities`"):
        with_sensor_noise(plant, (1.0, 2.0))


def test_weighted_step_simulates_each_loop_once_and_draws_the_same_runs(tmp_path, monkeypatch):
    """Passive, literal and both weighted designs are simulated once each (four runs, not
    seven), and the peaks are those of a fresh simulation of the same loop."""
    from fdcontrol_railway import practical as practical_module
    from fdcontrol_railway import weighting as wr

    calls = []
    real = practical_module.scenario_run

    def counted(plant, controller, scenario):
        calls.append(controller)
        return real(plant, controller, scenario)

    monkeypatch.setattr(practical_module, "scenario_run", counted)
    monkeypatch.setattr(wr, "scenario_run", counted)
    drawn = {}
    monkeypatch.setattr(wr, "time_figure", lambda path, runs: drawn.update(runs) or path)
    short = Scenario(noise=sensor_noise(), duration=0.5)
    monkeypatch.setattr(wr, "Scenario", lambda noise: short)
    literal = wr.synthesize_weighted(railway_weighted_plant(paper_plant("kinematic"))).controller
    section = wr.weighted_step(tmp_path, literal)
    assert len(calls) == 4 and set(drawn) == {"passive", "paper-literal", "weighted"}
    assert drawn["weighted"] is section.designs[0].run
    fresh = practical(paper_plant(), section.designs[0].design.controller, short)
    assert section.designs[0].practical.force_peak == fresh.force_peak
    assert section.passive.stroke_peak == practical(paper_plant(), None, short).stroke_peak
