"""Candidate sensors of the railway vehicle (fdcontrol_railway.sensors): rows derived from the
model, checked against the paper's plant and against simulated state derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdcontrol.errors import InputError, ParameterError
from fdcontrol.systems.simulation import simulate_open_loop
from fdcontrol_railway import track
from fdcontrol_railway.sensors import (
    CANDIDATES,
    PAPER_SENSORS,
    candidates,
    sensor_rows,
    subset_plant,
)
from fdcontrol_railway.vehicle import STATE_NAMES, VehicleParams, vehicle_plant
from fdcontrol_railway.weighting import ACCELEROMETER_NOISE, DEFLECTION_NOISE

MATRICES = ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd")


@pytest.mark.parametrize("params", [None, VehicleParams(body_mass=30000.0, semi_spacing=8.0)])
def test_paper_sensors_without_noise_are_the_vehicle_plant(params):
    mine = subset_plant(PAPER_SENSORS, params=params, noise=False)
    theirs = vehicle_plant(params)
    for key in MATRICES:
        assert np.array_equal(getattr(mine, key), getattr(theirs, key)), key
    assert mine.output_names == theirs.output_names


def test_candidates_are_what_they_say_in_a_free_response():
    """Every sensor against finite differences of a simulated free response (RK4)."""
    l_arm = 9.5
    plant = subset_plant([s.name for s in CANDIDATES], faults=(), noise=False)
    x0 = np.random.default_rng(1).normal(size=plant.n) * 1e-2
    dt = 1e-4
    sim = simulate_open_loop(plant, np.zeros((400, plant.nd)), None, None, dt, method="rk4", x0=x0)
    x, y = sim.x, sim.y
    col = {name: i for i, name in enumerate(plant.output_names)}
    st = {name: x[:, i] for i, name in enumerate(STATE_NAMES)}
    deriv = {
        "Z3c''": st["Z3c'"],
        "Z3l''": st["Z3c'"] - l_arm * st["theta'"],
        "Z3r''": st["Z3c'"] + l_arm * st["theta'"],
        "Z1l''": st["Z1l'"],
        "Z1r''": st["Z1r'"],
        "Zl'": st["Z3l-Z1l"],
        "Zr'": st["Z3r-Z1r"],
    }
    for name, signal in deriv.items():
        central = (signal[2:] - signal[:-2]) / (2 * dt)
        scale = np.max(np.abs(central))
        assert np.max(np.abs(y[1:-1, col[name]] - central)) <= 1e-4 * scale, name
    # kinematics of the state definition: (Z3l - Z1l)' = Z3c' - l θ' - Z1l'
    np.testing.assert_allclose(
        y[:, col["Zl'"]], st["Z3c'"] - l_arm * st["theta'"] - st["Z1l'"], rtol=1e-12, atol=1e-15
    )
    np.testing.assert_array_equal(y[:, col["theta'"]], st["theta'"])
    np.testing.assert_array_equal(y[:, col["Zl"]], st["Z3l-Z1l"])


def test_bogie_accelerometers_see_the_track_directly():
    _, _, dd = sensor_rows(CANDIDATES)
    names = [s.name for s in CANDIDATES]
    p = VehicleParams()
    front = dd[names.index("Z1l''")]
    assert front[0] == pytest.approx(p.primary_damping / p.bogie_mass) and front[1] == 0
    assert not np.any(dd[names.index("Z3c''")])


def test_noise_channels_carry_the_density_over_the_track_density():
    plant = subset_plant(["Z3c''", "Zl"], faults=["Zl"])
    assert plant.disturbance_names == ("Z0l'", "Z0r'", "n_Z3c''", "n_Zl")
    root = math.sqrt(track.velocity_density())
    np.testing.assert_allclose(
        plant.Dd[:, 2:], np.diag([ACCELEROMETER_NOISE / root, DEFLECTION_NOISE / root])
    )
    assert not np.any(plant.Bd[:, 2:]) and not np.any(plant.Dzd[:, 2:])
    quiet = subset_plant(["Z3c''", "Zl"], faults=["Zl"], catalogue=candidates(noise={"Z3c''": 0.0}))
    assert quiet.disturbance_names == ("Z0l'", "Z0r'", "n_Zl")


def test_a_fault_on_a_missing_sensor_reaches_nothing():
    plant = subset_plant(["Z3l''", "Z3r''"], noise=False)
    assert plant.fault_names == ("f_Zl", "f_Zr")
    assert not np.any(plant.Df) and not np.any(plant.Bf)


def test_overrides_and_bad_input():
    custom = candidates(noise={"Zl": 2e-5}, cost={"theta'": 4.0})
    by_name = {s.name: s for s in custom}
    assert by_name["Zl"].noise == 2e-5 and by_name["theta'"].cost == 4.0
    assert by_name["Zr"].noise == DEFLECTION_NOISE  # the others are unchanged
    with pytest.raises(InputError, match="unknown sensor"):
        candidates(cost={"lidar": 1.0})
    with pytest.raises(ParameterError, match="noise"):
        candidates(noise={"Zl": -1.0})
    with pytest.raises(InputError):
        subset_plant(["Zl", "Zl"])
    with pytest.raises(InputError):
        subset_plant(["Zl"], faults=["nope"])
