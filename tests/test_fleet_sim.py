"""The railway fleet simulation (fdcontrol_railway.fleet_sim): the track at a varying speed,
and the closed loop run in chunks equal to one run with the same faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdcontrol import _core
from fdcontrol.detection import sensor_faults as sf
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import fleet_sim as fs
from fdcontrol_railway import track
from random_systems import random_controller


def test_the_track_at_a_constant_speed_is_the_paper_process():
    dt, v = 1e-3, 55.0
    d = track.track_velocity_at(np.full(400_000, v), dt, seed=1)
    expected = track.sample_variance(track.velocity_density(v), dt)
    assert d[:, 0].var() == pytest.approx(expected, rel=0.02)
    # The rear meets the front's slope 2l later: sample k sees the slope of the sample whose
    # stretch of track holds the point 2l behind, k - ceil(2l / (v dt)); the paper's
    # whole-sample delay rounds the same 345.45 samples to 345.
    lag = math.ceil(2 * track.SEMI_SPACING / (v * dt))
    assert abs(lag - track.delay_samples(dt, speed=v)) <= 1
    k = np.arange(lag, 400_000)
    assert np.array_equal(d[k, 1], d[k - lag, 0])


def test_a_stopped_train_meets_no_track_and_speeds_are_checked():
    speed = np.concatenate([np.zeros(100), np.full(100, 10.0)])
    d = track.track_velocity_at(speed, 1e-3, seed=0)
    assert np.all(d[:100] == 0.0) and np.all(d[100:, 0] != 0.0)
    with pytest.raises(ValueError, match="speed"):
        track.track_velocity_at(np.array([1.0, -1.0]), 1e-3)


def test_the_duty_cycle_stays_within_its_speeds():
    rng = np.random.default_rng(0)
    v = fs.speed_profile(200_000, 1e-3, 50.0, rng)
    assert v.min() >= 0.0 and v.max() <= 50.0 + 1e-9
    assert np.all(np.abs(np.diff(v)) <= 0.8e-3 + 1e-9)


@pytest.mark.parametrize("model", ["bias", "drift", "gain", "stuck"])
def test_chunks_continue_the_faults_of_one_run(model):
    plant = fs.noisy_plant(0.1)
    controller = random_controller(3, (2, 2, 4, 2), a_scale=0.3, shift=1.0)
    dt, n, chunk = 1e-3, 3000, 700
    rng = np.random.default_rng(5)
    d = fs.disturbance(np.full(n, 40.0), dt, rng)
    fault = fs._fault(model, 2, 1.2)
    whole = sf.simulate_sensor_faults(plant, controller, d, dt, [fault]).sim.y
    loop = runtime_loop(plant, controller, dt, "zoh")
    onset, frozen, parts = sf.first_sample(1.2, dt), None, []
    names = ["a", "b", "c", "e"]
    for at in range(0, n, chunk):
        m = min(chunk, n - at)
        faults = [] if onset >= at + m else fs._continued(fault, onset, at, frozen, dt)
        specs = [sf.runtime_spec(f, i, names, m, dt) for i, f in enumerate(faults)]
        y = _core.run_with_sensor_faults(loop, d[at : at + m], np.zeros((m, 2)), specs)[3]
        if at <= onset - 1 < at + m:
            frozen = y[onset - 1 - at].copy()
        parts.append(y)
    np.testing.assert_allclose(np.vstack(parts), whole, rtol=1e-12, atol=1e-15)


def test_a_controller_file_without_a_discrete_form_is_refused_by_name(tmp_path):
    """A continuous-only controller file cannot drive the sampled fleet: a ParameterError
    naming the file, before any vehicle is simulated."""
    from fdcontrol.controller_file import save_controller
    from fdcontrol.errors import ParameterError

    path = save_controller(tmp_path / "continuous.json", random_controller(0, (3, 2, 4, 2)))
    with pytest.raises(ParameterError, match=r"continuous\.json.*no discrete form"):
        fs.simulate_fleet(
            fs.FleetSpec(vehicles=1, faulty=0), tmp_path / "out", controller_file=path
        )
    assert not list((tmp_path / "out").glob("vehicle=*"))
