"""The sampled-data norm by fast sampling: N = 1 is the per-sample discrete problem, it settles
as the oversampling factor grows, and it tends to the continuous γ as dt → 0."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.analysis.certify import certify
from fdcontrol.analysis.sampled_data import MAX_LIFTED, sampled_data_convergence, sampled_data_norm
from fdcontrol.synthesis.synthesize import synthesize
from oscillator_case import oscillator


@pytest.fixture(scope="module")
def loop():
    plant = oscillator()
    return plant, synthesize(plant, backoff=0.05, alpha=0.5, rho=20.0)


def test_one_sub_interval_is_the_per_sample_discrete_problem(loop):
    # An independent route: Plant.discretize, the ZOH controller, the discrete certificate.
    plant, design = loop
    for dt in (0.2, 0.05):
        zoh = design.controller.discretize(dt)
        per_sample = certify(plant.discretize(dt), zoh).gamma_verified
        assert sampled_data_norm(plant, design.controller, dt, oversampling=1).norm == (
            pytest.approx(per_sample, rel=1e-7)
        )
        # the continuous controller and its ZOH give the same lifted loop
        assert sampled_data_norm(plant, zoh, dt, oversampling=4).norm == pytest.approx(
            sampled_data_norm(plant, design.controller, dt, oversampling=4).norm, rel=1e-9
        )


def test_the_approximation_settles_as_the_oversampling_grows(loop):
    plant, design = loop
    values = [
        r.norm for r in sampled_data_convergence(plant, design.controller, 0.2, (2, 4, 8, 16, 32))
    ]
    steps = np.abs(np.diff(values))
    assert steps[-1] < steps[0] / 4
    assert values[-1] == pytest.approx(values[-2], rel=1e-3)
    # inter-sample behaviour matters at this rate: the per-sample number is too optimistic
    assert sampled_data_norm(plant, design.controller, 0.2, oversampling=1).norm < values[-1]


def test_the_sampled_data_norm_tends_to_the_continuous_gamma(loop):
    plant, design = loop
    gaps = [
        abs(
            sampled_data_norm(plant, design.controller, dt, oversampling=8).norm
            - design.gamma_verified
        )
        for dt in (0.05, 0.01, 0.002)
    ]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] <= 1e-3 * design.gamma_verified
    stable = sampled_data_norm(plant, design.controller, 0.01)
    assert stable.spectral_radius < 1 and stable.oversampling == 16


def test_bad_arguments_are_typed_errors(loop):
    plant, design = loop
    with pytest.raises(errors.TimebaseError):
        sampled_data_norm(plant.discretize(0.1), design.controller, 0.1)
    with pytest.raises(errors.TimebaseError):
        sampled_data_norm(plant, design.controller.discretize(0.1), 0.2)
    with pytest.raises(errors.ParameterError, match="oversampling"):
        sampled_data_norm(plant, design.controller, 0.1, oversampling=0)
    with pytest.raises(errors.ParameterError, match="budget"):
        sampled_data_norm(plant, design.controller, 0.1, oversampling=MAX_LIFTED)
    with pytest.raises(errors.ParameterError, match="dt"):
        sampled_data_norm(plant, design.controller, -0.1)
