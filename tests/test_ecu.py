"""The ECU design plant (fdcontrol_railway.ecu) against closed forms and the paper's plant."""

import math

import numpy as np
import pytest

from fdcontrol.analysis.norms import freqresp
from fdcontrol_railway import track
from fdcontrol_railway.deployable import railway_spec
from fdcontrol_railway.ecu import ACTUATOR_TAU, LOAD_ACCURACY, ecu_plant, with_actuators
from fdcontrol_railway.vehicle import loaded_plant


def _response(a, b, c, d, omega):
    return freqresp(a, b, c, d, np.array([omega]))[0]


@pytest.mark.parametrize("omega", [0.3, 6.0, 80.0])
def test_actuators_multiply_each_input_by_a_first_order_lag(omega):
    base = ecu_plant(0.1, 50.0, tau=0.0)
    tau = 0.0159
    lagged = with_actuators(base, tau)
    lag = 1.0 / (1j * omega * tau + 1.0)
    expected_y = _response(base.A, base.B, base.C, base.D, omega) * lag
    expected_z = _response(base.A, base.B, base.Cz, base.Dz, omega) * lag
    got_y = _response(lagged.A, lagged.B, lagged.C, lagged.D, omega)
    got_z = _response(lagged.A, lagged.B, lagged.Cz, lagged.Dz, omega)
    np.testing.assert_allclose(got_y, expected_y, rtol=1e-9, atol=1e-12 * abs(expected_y).max())
    np.testing.assert_allclose(got_z, expected_z, rtol=1e-9, atol=1e-12 * abs(expected_z).max())
    # the disturbance and fault paths do not pass through the actuators
    np.testing.assert_allclose(
        _response(lagged.A, lagged.Bd, lagged.C, lagged.Dd, omega),
        _response(base.A, base.Bd, base.C, base.Dd, omega),
        rtol=1e-9,
    )
    assert np.all(lagged.D == 0) and np.all(lagged.Dz == 0)


def test_zero_lag_returns_the_plant_and_a_bad_lag_is_named():
    base = ecu_plant(0.0, 50.0, tau=0.0)
    assert with_actuators(base, 0.0) is base
    for bad in (-1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match="tau"):
            with_actuators(base, bad)


def test_track_inputs_are_scaled_by_the_root_of_the_velocity_density_and_the_rest_is_the_load():
    speed = 42.0
    plant = ecu_plant(0.3, speed, tau=ACTUATOR_TAU)
    loaded = loaded_plant(0.3)
    scale = math.sqrt(track.velocity_density(speed))
    n = loaded.n
    np.testing.assert_allclose(plant.A[:n, :n], loaded.A, rtol=1e-12)
    np.testing.assert_allclose(plant.Bd[:n, :2], loaded.Bd * scale, rtol=1e-12)
    assert plant.n == loaded.n + 2 and plant.nd == 2 + plant.ny
    assert plant.regulated_names[-4:] == ("F_l", "F_r", "stroke_l", "stroke_r")
    # the regulated forces are the actuator states: the force equals the command at DC
    dc = _response(plant.A, plant.B, plant.Cz, plant.Dz, 0.0)
    np.testing.assert_allclose(dc[3:5].real, np.eye(2), atol=1e-9)


def test_the_railway_spec_tunes_over_the_load_estimates_accuracy():
    tune = railway_spec().tune
    assert tune is not None and tune.spread == LOAD_ACCURACY
