"""The independent ECU check (fdcontrol_railway.ecu_check) against the library's closed loop,
discrete Lyapunov equations (with an exact delay line) and a scipy simulation."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from fdcontrol.errors import ParameterError
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol_railway import ecu_check, track
from fdcontrol_railway.deployable import weighted_design_at
from fdcontrol_railway.ecu import ACTUATOR_TAU, ECU_DT, ecu_plant


@pytest.fixture(scope="module")
def controller():
    return weighted_design_at(0.1)


@pytest.mark.parametrize("tau", [0.0, ACTUATOR_TAU])
def test_the_loop_has_the_poles_of_the_librarys_closed_loop(controller, tau):
    loop = ecu_check.discrete_loop(0.1, 50.0, tau, controller)
    reference = closed_loop(ecu_plant(0.1, 50.0, tau).discretize(ECU_DT), controller)
    mine = np.sort_complex(np.linalg.eigvals(loop.A))
    theirs = np.sort_complex(np.linalg.eigvals(reference.A))
    np.testing.assert_allclose(mine, theirs, rtol=1e-7, atol=1e-9)


def _random_loop(seed, n=5, m=4, p=3):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    a *= 0.9 / np.max(np.abs(np.linalg.eigvals(a)))
    return ecu_check.Loop(
        a,
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        0.1 * rng.standard_normal((p, m)),
        0,
        0,
    )


def _lyapunov_rms(a, b, c, d, dt):
    # held inputs of one-sided unit density: sample covariance I / (2 dt)
    s = np.eye(b.shape[1]) / (2 * dt)
    p = scipy.linalg.solve_discrete_lyapunov(a, b @ s @ b.T)
    return np.sqrt(np.diag(c @ p @ c.T + d @ s @ d.T))


@pytest.mark.parametrize("samples", [0, 3])
def test_rms_with_the_delayed_pair_is_the_lyapunov_value_of_a_delay_line(samples):
    dt = 0.01
    loop = _random_loop(samples)
    n, k = loop.A.shape[0], samples
    # one input w for the pair: w itself to column 0, w delayed by k samples to column 1
    a = np.zeros((n + k, n + k))
    a[:n, :n] = loop.A
    b = np.zeros((n + k, 1 + 2))
    c = np.hstack([loop.C, np.zeros((loop.C.shape[0], k))])
    d = np.zeros((loop.C.shape[0], 3))
    b[:n, 0] = loop.B[:, 0]
    d[:, 0] = loop.D[:, 0]
    if k:
        a[n, n] = 0.0
        b[n, 0] = 1.0  # the delay line's first cell takes w
        for i in range(1, k):
            a[n + i, n + i - 1] = 1.0
        a[:n, n + k - 1] = loop.B[:, 1]
        c[:, n + k - 1] += loop.D[:, 1]
    else:
        b[:n, 0] += loop.B[:, 1]
        d[:, 0] += loop.D[:, 1]
    b[:n, 1:] = loop.B[:, 2:]
    d[:, 1:] = loop.D[:, 2:]
    expected = _lyapunov_rms(a, b, c, d, dt)
    got = ecu_check.loop_rms(loop, dt, k * dt, weighted_rows=slice(0, 0))
    np.testing.assert_allclose(got, expected, rtol=2e-3)


def test_the_unclipped_run_is_a_scipy_simulation_of_the_loop(controller):
    load, speed, seconds, seed = 0.1, 50.0, 2.0, 4
    run = ecu_check.saturation_run(
        controller, load, speed, seconds=seconds, seed=seed, limit=math.inf
    )
    loop = ecu_check.discrete_loop(load, speed, ACTUATOR_TAU, controller)
    steps = round(seconds / ECU_DT)
    rail = track.track_velocity(steps, ECU_DT, speed=speed, seed=seed) / math.sqrt(
        track.velocity_density(speed)
    )
    rng = np.random.default_rng(seed + 1)
    noise = math.sqrt(track.sample_variance(1.0, ECU_DT)) * rng.standard_normal((steps, 4))
    _, out, _ = scipy.signal.dlsim(
        (loop.A, loop.B, loop.C, loop.D, ECU_DT), np.hstack([rail, noise])
    )
    forces, residuals = out[:, ecu_check.FORCES], out[:, loop.nz + loop.nu :]
    np.testing.assert_allclose(run.force_rms, np.sqrt(np.mean(forces**2, axis=0)), rtol=1e-8)
    np.testing.assert_allclose(
        run.residual_error_rms, np.sqrt(np.mean(residuals**2, axis=0)), rtol=1e-8
    )
    assert run.clipped_fraction == 0 and run.finite


def test_clipped_commands_keep_the_forces_within_the_limit(controller):
    run = ecu_check.saturation_run(controller, 0.1, 70.0, seconds=1.0, limit=200.0)
    assert run.peak_command > 200.0 and run.clipped_fraction > 0
    assert max(run.force_rms) <= 200.0 and run.finite


def test_a_continuous_controller_or_no_lag_in_the_saturation_run_is_refused(controller):
    with pytest.raises(ParameterError, match="tau"):
        ecu_check.saturation_run(controller, 0.0, 50.0, tau=0.0)
    with pytest.raises(ParameterError, match="discrete"):
        ecu_check.discrete_loop(0.0, 50.0, ACTUATOR_TAU, _Continuous(controller))


class _Continuous:
    """A controller without a sample time (only ``dt`` is read before the refusal)."""

    def __init__(self, controller):
        self.dt = None


def test_a_load_is_the_body_mass_and_inertia_of_the_vehicles_parameters():
    """``loaded_plant(load, params)``: the load scales the given vehicle's body mass and pitch
    inertia (closed form: +20 % load = the parameters with both times 1.2)."""
    from dataclasses import replace

    from fdcontrol_railway.vehicle import VehicleParams, loaded_plant

    p = VehicleParams()
    heavy = replace(p, body_mass=p.body_mass * 1.2, body_pitch_inertia=p.body_pitch_inertia * 1.2)
    np.testing.assert_allclose(loaded_plant(0.0, heavy).A, loaded_plant(0.2).A, rtol=1e-14)
    assert np.array_equal(ecu_plant(0.2, 50.0, params=p).A, ecu_plant(0.2, 50.0).A)


def test_the_spread_check_perturbs_one_parameter_and_all_of_them(controller):
    rows = ecu_check.spread_check(controller, loads=(0.1,), spread=0.1)
    names = [change for change, _, _ in rows]
    assert len(rows) == 2 * (len(ecu_check.SPREAD_PARAMETERS) + 1)
    assert names[0] == "primary_stiffness x0.9" and names[-1] == "all x1.1"
    assert {load for _, load, _ in rows} == {0.1}
    nominal = ecu_check.check_point(controller, 0.1, 70.0, ACTUATOR_TAU)
    changed = {change: p for change, _, p in rows}["secondary_stiffness x1.1"]
    # the loop really changed: the airspring is in the residual's model
    assert changed.residual_error_rms != nominal.residual_error_rms
    plant = ecu_plant(0.1, 70.0, params=ecu_check.spread_params({"secondary_stiffness": 1.1}))
    loop = ecu_check.discrete_loop(0.1, 70.0, ACTUATOR_TAU, controller)
    reference = closed_loop(plant.discretize(ECU_DT), controller)
    assert changed.loop_radius == pytest.approx(max(abs(np.linalg.eigvals(reference.A))), rel=1e-9)
    assert nominal.loop_radius == pytest.approx(max(abs(np.linalg.eigvals(loop.A))), rel=1e-12)
    unchanged = ecu_check.spread_params(dict.fromkeys(ecu_check.SPREAD_PARAMETERS, 1.0))
    assert ecu_check.check_point(controller, 0.1, 70.0, ACTUATOR_TAU, params=unchanged) == nominal
    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(ParameterError, match="spread"):
            ecu_check.spread_check(controller, spread=bad)


def _open_loop_rms(observer_at, producers, seed: int) -> list[np.ndarray]:
    """RMS of the fault-free residual of ``observer_at()`` (a fresh controller each time) run
    open loop on 20 s streams of the ECU plant at +10 % / 50 m/s that each producer's loop
    made (the first 5 s left out)."""
    from fdcontrol.systems.simulation import runtime_loop
    from fdcontrol_railway import detection_range as dr

    plant = ecu_plant(0.1, 50.0)
    n = 20_000
    d = dr.disturbance(dr.Point(0.1, 50.0), n, ECU_DT, plant.nd, seed=seed)
    f = np.zeros((n, plant.nf))
    rms = []
    for producer in producers:
        _, _, _, y, u, _ = runtime_loop(plant, producer, ECU_DT).run(d, f)
        _, r = observer_at().run_open_loop(y, u)
        rms.append(np.sqrt(np.mean(r[5000:] ** 2, axis=0)))
    return rms


def _passive(k):
    """A controller of ``k``'s sizes whose commands are all zero."""
    return k.with_matrices(**{name: 0 * v for name, v in k.matrices().items()})


def test_run_open_loop_the_design_observes_the_commands_of_any_controller(controller):
    """The scheduled weighted design carries the observer's free gains
    (``spec_tuning.observer_free_gains``): on streams that other controllers' commands made,
    its open-loop residual is its own loop's (to 1 %; it was 1.35x to 48x with ``B̂u = 0``)."""
    other = weighted_design_at(0.54)
    own, *foreign = _open_loop_rms(
        lambda: weighted_design_at(0.1), (controller, other, _passive(other)), seed=11
    )
    assert np.all(own > 0)
    for rms in foreign:
        np.testing.assert_allclose(rms, own, rtol=0.01)


def test_run_open_loop_the_shipped_tuned_schedule_observes_other_commands(controller):
    """The same for the schedule that ships (tuned; its map is an observer's only
    approximately, so this bounds a measurement, not an identity): within 5 % at +10 % /
    50 m/s (measured: 2.3 % on the weighted design's stream; without the free gains the
    tuned schedule was 19x and 71x off on other streams)."""
    from fdcontrol_railway import deployable

    shipped = deployable.scheduled_controller()
    own, *foreign = _open_loop_rms(
        lambda: shipped.at(0.1), (shipped.at(0.1), controller, _passive(controller)), seed=12
    )
    for rms in foreign:
        np.testing.assert_allclose(rms, own, rtol=0.05)
