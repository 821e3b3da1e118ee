"""The sampled-data norm: certified bounds by lifting against closed forms (a held first-order
loop with and without feedback, and loops whose norm is the continuous one) and against fast
sampling at high N; fast sampling itself (N = 1 is the per-sample problem, it settles as N
grows, it tends to the continuous γ as dt → 0)."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.analysis.certify import certify
from fdcontrol.analysis.norms import hinf_norm
from fdcontrol.analysis.sampled_data import (
    MAX_LIFTED,
    fast_sampling_norm,
    sampled_data_convergence,
    sampled_data_norm,
)
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.systems.examples import held_first_order, held_first_order_norm
from fdcontrol.systems.plant import Plant
from oscillator_case import oscillator


@pytest.fixture(scope="module")
def loop():
    plant = oscillator()
    return plant, synthesize(plant, backoff=0.05, alpha=0.5, rho=20.0)


@pytest.mark.parametrize(
    ("a", "b", "kappa", "h"),
    [
        (1.0, 0.0, 1.0, 0.1),
        (1.0, 0.0, 1.0, 1.0),
        (2.0, 0.0, 1.0, 3.0),
        (0.5, 1.0, 0.8, 0.5),
        (0.5, 2.0, 1.2, 0.5),
        (3.0, 1.0, 5.0, 0.2),
    ],
)
def test_bounds_hold_the_closed_form_of_a_held_first_order_loop(a, b, kappa, h):
    plant, static = held_first_order(a, b, kappa)
    exact = held_first_order_norm(a, b, kappa, h)
    result = sampled_data_norm(plant, static, h)
    assert result.lower <= exact <= result.upper
    assert result.upper - result.lower <= 1e-6 * result.upper and result.converged
    assert result.norm == result.upper
    a_hat = np.exp(-a * h) - kappa * b * (1 - np.exp(-a * h)) / a
    # the peak is at θ = 0 for â > 0 and at the Nyquist frequency for â < 0
    assert result.frequency == pytest.approx(0.0 if a_hat > 0 else np.pi / h, abs=1e-6 / h)


def zero_controller_loop(plant: Plant) -> ObserverController:
    """A controller that does nothing (``u = 0``, ``r = 0``), so that the sampled-data loop is
    the continuous plant itself and its norm is the continuous ``max(‖T_zd‖∞, 1)`` (the
    residual error ``e = −f``, held, has gain 1)."""
    z = np.zeros
    return ObserverController(
        a=-np.eye(1),
        b_u=z((1, plant.nu)),
        b_y=z((1, plant.ny)),
        c=z((plant.nu, 1)),
        d=z((plant.nu, plant.ny)),
        c_r=z((plant.nf, 1)),
        d_ru=z((plant.nf, plant.nu)),
        d_ry=z((plant.nf, plant.ny)),
    )


@pytest.mark.parametrize("seed", range(6))
def test_without_feedback_the_bounds_hold_the_continuous_norm(seed):
    # An independent route: the continuous level-set norm (fdcontrol.analysis.norms) of
    # (A, Bd, Cz, Dzd); at sample times short and long against the plant's time constants.
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((3, 3))
    a -= (np.linalg.eigvals(a).real.max() + 0.2 + 0.3 * seed) * np.eye(3)  # stable
    bd, cz, dzd = (rng.standard_normal(shape) for shape in ((3, 2), (2, 3), (2, 2)))
    dzd = dzd * (seed % 2)  # half the systems with a feedthrough from d to z
    bd, cz = 3 * bd, 3 * cz  # a norm above 1, the residual's
    plant = Plant(
        A=a,
        B=np.zeros((3, 1)),
        Bd=bd,
        Bf=np.zeros((3, 1)),
        C=np.eye(3),
        D=np.zeros((3, 1)),
        Dd=np.zeros((3, 2)),
        Df=np.zeros((3, 1)),
        Cz=cz,
        Dz=np.zeros((2, 1)),
        Dzd=dzd,
    )
    exact = max(hinf_norm(a, bd, cz, dzd), 1.0)
    assert exact > 1.5
    for h in (0.05, 0.7, 3.0):
        result = sampled_data_norm(plant, zero_controller_loop(plant), h, oversampling=2)
        assert result.lower * (1 - 1e-9) <= exact <= result.upper * (1 + 1e-9), (h, result)
        assert result.upper - result.lower <= 1e-6 * result.upper


def test_bounds_contain_the_limit_of_fast_sampling(loop):
    # Fast sampling converges as N grows; its limit, extrapolated from N = 16 … 128 with the
    # order the steps show (here about 2: they fall fourfold per doubling), must lie in the
    # interval, and no fast-sampled value lies above the upper bound. At dt = 0.2 the
    # inter-sample response matters (N = 1 is 0.9 % low).
    plant, design = loop
    dt = 0.2
    result = sampled_data_norm(plant, design.controller, dt)
    values = [
        r.norm for r in sampled_data_convergence(plant, design.controller, dt, (16, 32, 64, 128))
    ]
    steps = np.diff(values)
    assert np.all(steps > 0) and max(values) <= result.upper
    order = np.log2(steps[-2] / steps[-1])
    assert 0.8 < order < 2.5
    limit = values[-1] + steps[-1] / (2**order - 1)
    assert result.lower * (1 - 1e-6) <= limit <= result.upper * (1 + 1e-6)
    assert values[0] < result.lower  # the approximation is visibly low at N = 16
    per_sample = fast_sampling_norm(plant, design.controller, dt, oversampling=1).norm
    assert per_sample < 0.995 * result.lower


def test_a_sampled_controller_gives_the_bounds_of_its_continuous_source(loop):
    plant, design = loop
    dt = 0.1
    a = sampled_data_norm(plant, design.controller, dt)
    b = sampled_data_norm(plant, design.controller.discretize(dt), dt)
    assert a.lower == pytest.approx(b.lower, rel=1e-9) and a.upper == pytest.approx(b.upper)


def test_an_unstable_sampled_loop_has_infinite_bounds(loop):
    plant, design = loop
    # the design's fast modes are not followed at this period: the sampled loop diverges
    result = sampled_data_norm(plant, design.controller, 2.0, oversampling=1)
    assert result.spectral_radius >= 1
    assert result.lower == result.upper == np.inf


def test_one_sub_interval_is_the_per_sample_discrete_problem(loop):
    # An independent route: Plant.discretize, the ZOH controller, the discrete certificate.
    plant, design = loop
    for dt in (0.2, 0.05):
        zoh = design.controller.discretize(dt)
        per_sample = certify(plant.discretize(dt), zoh).gamma_verified
        assert fast_sampling_norm(plant, design.controller, dt, oversampling=1).norm == (
            pytest.approx(per_sample, rel=1e-7)
        )
        # the continuous controller and its ZOH give the same lifted loop
        assert fast_sampling_norm(plant, zoh, dt, oversampling=4).norm == pytest.approx(
            fast_sampling_norm(plant, design.controller, dt, oversampling=4).norm, rel=1e-9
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
    assert fast_sampling_norm(plant, design.controller, 0.2, oversampling=1).norm < values[-1]


def test_the_sampled_data_norm_tends_to_the_continuous_gamma(loop):
    plant, design = loop
    gaps = [
        abs(
            sampled_data_norm(plant, design.controller, dt, oversampling=2).upper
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
    with pytest.raises(errors.ParameterError, match="rtol"):
        sampled_data_norm(plant, design.controller, 0.1, rtol=0.0)
