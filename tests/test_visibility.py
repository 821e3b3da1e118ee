"""Whether the residual of a designed loop sees each fault (fdcontrol.detection.visibility):
the certified two-mass design that is blind to a bias (issue 30, item 2), its DC gain against
python-control's interconnection, closed forms for the floor and ``‖T_ef‖∞``, discrete
loops, and bad arguments."""

from __future__ import annotations

import numpy as np
import pytest

import fdcontrol
from fdcontrol import errors
from fdcontrol.detection.visibility import DETECTION_FLOOR, fault_visibility
from two_mass_case import two_mass


def _static_residual(gain: float, a: float = -1.0):
    """``y = x + f`` (``x`` driven by ``d`` only) and the residual ``r = gain · y`` with no
    controller state: ``T_rf = gain`` and ``T_ef = gain - 1`` exactly."""
    plant = fdcontrol.Plant(
        A=[[a]], B=[[1.0]], Bd=[[1.0]], Bf=[[0.0]], C=[[1.0]], Df=[[1.0]], Cz=[[1.0]]
    )
    empty = np.zeros((0, 0))
    controller = fdcontrol.ObserverController(
        a=empty,
        b_u=np.zeros((0, 1)),
        b_y=np.zeros((0, 1)),
        c=np.zeros((1, 0)),
        d=[[0.0]],
        c_r=np.zeros((1, 0)),
        d_ru=[[0.0]],
        d_ry=[[gain]],
    )
    return plant, controller


def test_a_certified_design_that_cannot_see_a_bias_is_reported():
    plant = two_mass()
    design = fdcontrol.synthesize(plant)
    assert design.certified
    (v,) = fault_visibility(plant, design.controller, band=(0.1, 10.0))
    assert not v.seen and v.fault == "bias_x1"
    assert v.dc_gain < 1e-6 and v.hinf_ef >= 1.0 - 1e-9
    assert "NOT seen" in v.reason and "DC gain" in v.reason
    # the DC gain r/f by python-control's interconnection of the same parts
    control = pytest.importorskip("control")
    sums = control.summing_junction(inputs=["r_bias_x1"], output="r_out")
    loop = control.interconnect(
        [plant.to_control(), design.controller.to_control(plant=plant), sums],
        inplist=["bias_x1"],
        outlist=["r_out"],
        check_unused=False,
    )
    assert abs(control.dcgain(loop)) == pytest.approx(v.dc_gain, abs=1e-9)


def test_with_a_second_position_sensor_the_design_sees_the_bias():
    plant = two_mass(second_position_sensor=True)
    (v,) = fault_visibility(plant, fdcontrol.synthesize(plant).controller, band=(0.1, 10.0))
    assert v.seen and v.hinf_ef < 1e-3
    assert v.dc_gain == pytest.approx(1.0, abs=1e-3) and v.band_gain > 0.99
    assert v.reason.startswith("fault bias_x1: seen")


def test_a_discrete_loop_is_judged_at_z_equal_one():
    plant = two_mass().discretize(0.01)
    (v,) = fault_visibility(plant, fdcontrol.synthesize(plant).controller)
    assert not v.seen and v.dc_gain < 1e-6
    with pytest.raises(errors.ParameterError, match=r"π/dt"):
        fault_visibility(plant, fdcontrol.synthesize(plant).controller, band=(1.0, 1e3))


def test_the_floor_decides_a_weak_residual_in_closed_form():
    plant, k = _static_residual(0.05)
    (v,) = fault_visibility(plant, k)  # T_ef = -0.95: below 1, but r carries 5 % of f
    assert v.hinf_ef == pytest.approx(0.95, rel=1e-8) and v.dc_gain == pytest.approx(0.05)
    assert v.floor == DETECTION_FLOOR and not v.seen and "0.05 < 0.1" in v.reason
    (v,) = fault_visibility(plant, k, floor=0.01, band=(1.0, 10.0))
    assert v.seen and v.band_gain == pytest.approx(0.05)


def test_an_error_as_large_as_the_fault_is_not_seen():
    plant, k = _static_residual(2.0)  # r = 2 f: DC gain 2, but |T_ef| = 1
    (v,) = fault_visibility(plant, k)
    assert v.hinf_ef == pytest.approx(1.0, rel=1e-8) and not v.seen and "||T_ef||∞" in v.reason


def test_an_unstable_loop_sees_nothing():
    plant, k = _static_residual(0.5, a=1.0)
    (v,) = fault_visibility(plant, k)
    assert not v.seen and v.hinf_ef == np.inf and "unstable" in v.reason


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"floor": 0.0}, "floor"),
        ({"floor": float("nan")}, "floor"),
        ({"band": (0.0, 1.0)}, "band"),
        ({"band": (2.0, 1.0)}, "band"),
        ({"band": "x"}, "band"),
    ],
)
def test_bad_arguments_are_parameter_errors(kwargs, match):
    plant, k = _static_residual(0.5)
    with pytest.raises(errors.ParameterError, match=match):
        fault_visibility(plant, k, **kwargs)


def test_the_design_summary_warns_of_a_fault_the_residual_does_not_see():
    plant = two_mass()
    design = fdcontrol.synthesize(plant)
    assert design.certified
    (v,) = design.visibility
    assert v == fault_visibility(plant, design.controller)[0] and not v.seen
    assert "WARNING: fault bias_x1: NOT seen by the residual" in design.summary()
    seen = fdcontrol.synthesize(two_mass(second_position_sensor=True))
    assert seen.visibility[0].seen
    assert "WARNING" not in seen.summary() and "fault bias_x1: seen" in seen.summary()
