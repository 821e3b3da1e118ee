"""Structural detectability and isolability (fdcontrol.detection.structure): the normal rank
against the Rosenbrock system matrix (a second algorithm), hand-worked sensor sets of the
railway vehicle, and the faults blind at DC or at a frequency of the band (closed forms, and
the zeros against SLICOT's ab08nd)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from fdcontrol.detection.structure import (
    axis_zeros,
    fault_structure,
    normal_rank,
    reaches_outputs,
    transfer_at,
)
from fdcontrol.errors import InputError
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import vehicle_plant
from two_mass_case import two_mass


def _rosenbrock_rank(a, b, c, d, rng) -> int:
    """normrank G = normrank [[A - sI, B], [C, D]] - n, at a random complex s."""
    n = a.shape[0]
    s = complex(rng.normal(), rng.normal())
    pencil = np.block([[a - s * np.eye(n), b], [c, d]])
    return int(np.linalg.matrix_rank(pencil, tol=1e-9 * np.linalg.norm(pencil, 2))) - n


@pytest.mark.parametrize("seed", range(12))
def test_normal_rank_agrees_with_the_system_matrix(seed):
    rng = np.random.default_rng(seed)
    n, m, p = rng.integers(2, 7), rng.integers(1, 4), rng.integers(1, 4)
    a = rng.normal(size=(n, n))
    b = rng.normal(size=(n, m))
    c = rng.normal(size=(p, n))
    d = rng.normal(size=(p, m)) * (seed % 2)
    if seed % 3 == 0:  # rank-deficient: every input enters through one direction
        b = np.outer(rng.normal(size=n), rng.normal(size=m))
    if seed % 4 == 1:  # two identical sensors
        c = np.vstack([c, c[:1]])
        d = np.vstack([d, d[:1]])
    assert normal_rank(a, b, c, d) == _rosenbrock_rank(a, b, c, d, rng)


def test_normal_rank_closed_forms():
    # G(s) = [1/(s+1), 1/(s+2)]^T [1, 1]: rank one although B and C have full rank
    a = np.diag([-1.0, -2.0])
    b = np.array([[1.0, 1.0], [1.0, 1.0]])
    assert normal_rank(a, b, np.eye(2), np.zeros((2, 2))) == 1
    assert normal_rank(a, np.eye(2), np.eye(2), np.zeros((2, 2))) == 2
    assert normal_rank(a, np.zeros((2, 0)), np.eye(2), np.zeros((2, 0))) == 0


def test_reaches_outputs_through_the_dynamics_only():
    # f enters state 1, which drives state 0, which is measured: reaches through A
    a = np.array([[-1.0, 1.0], [0.0, -2.0]])
    c = np.array([[1.0, 0.0]])
    assert reaches_outputs(a, np.array([0.0, 1.0]), c, np.zeros(1))
    # f enters state 1 of a decoupled system, state 1 is not measured
    assert not reaches_outputs(np.diag([-1.0, -2.0]), np.array([0.0, 1.0]), c, np.zeros(1))
    assert reaches_outputs(a, np.zeros(2), c, np.ones(1))


def test_fault_in_the_disturbance_direction_is_not_detectable():
    a = np.diag([-1.0, -3.0])
    bd = np.array([[1.0], [0.0]])
    base = dict(A=a, B=np.zeros((2, 1)), Bd=bd, C=np.eye(2), Cz=np.eye(2))
    same = fault_structure(Plant(**base, Bf=bd))
    assert not same.faults[0].detectable and same.faults[0].reaches_sensors
    assert same.can_work and "mimic" in same.notes[0]
    other = fault_structure(Plant(**base, Bf=np.array([[0.0], [1.0]])))
    assert other.faults[0].detectable and other.isolable


def test_paper_sensors_detect_and_isolate_the_deflection_faults():
    s = fault_structure(vehicle_plant())
    assert s.can_work and s.isolable and all(f.detectable for f in s.faults)
    assert (s.rank_yd, s.rank_ydf) == (2, 4)


def test_without_deflection_sensors_their_faults_cannot_be_estimated():
    s = fault_structure(vehicle_plant().select_sensors(["Z3l''", "Z3r''"]))
    assert not s.can_work
    assert [f.reaches_sensors for f in s.faults] == [False, False]
    assert "f3 acts on none of the sensors" in s.reasons[0]


def test_deflection_sensors_alone_cannot_tell_faults_from_the_track():
    # two sensors, two track inputs: G_yd is square and invertible, so any sensor fault is
    # in its range (a track profile produces the same readings)
    s = fault_structure(vehicle_plant().select_sensors(["Zl", "Zr"]))
    assert s.can_work and s.rank_yd == 2
    assert not any(f.detectable for f in s.faults) and not s.isolable


def test_three_sensors_detect_but_cannot_isolate_two_faults():
    s = fault_structure(vehicle_plant().select_sensors(["Z3l''", "Zl", "Zr"]))
    assert all(f.detectable for f in s.faults)
    assert not s.isolable and s.rank_ydf == 3
    assert any("not isolable" in note for note in s.notes)


def test_bad_arguments():
    with pytest.raises(InputError, match="no faults"):
        fault_structure(vehicle_plant().without_faults())
    with pytest.raises(InputError, match="out of range"):
        fault_structure(vehicle_plant(), disturbances=[5])


# ---------------------------------------------------------- the frequencies that matter


def test_a_bias_masked_by_an_offset_is_invisible_at_dc():
    # normal ranks say detectable (rank [G_yd G_yf] = 2 > rank G_yd = 1), but at s = 0 the
    # offset x0 = [-1, -1, 0, 0] of both masses reads exactly like a unit bias on x1
    p = two_mass()
    s = fault_structure(p, disturbances=[0])
    assert (s.rank_yd, s.rank_ydf) == (1, 2)
    (fault,) = s.faults
    assert fault.reaches_sensors and not fault.detectable
    assert fault.blind_frequencies == (0.0,)
    assert "invisible at DC (s = 0)" in fault.reason and fault.reason in s.notes
    assert s.as_dict()["detectable"] is False
    x0 = np.array([-1.0, -1.0, 0.0, 0.0])  # closed form of the masking state
    np.testing.assert_allclose(p.A @ x0, 0.0, atol=1e-15)
    np.testing.assert_allclose(p.C @ x0 + p.Df[:, 0], 0.0, atol=1e-15)


def test_a_second_position_sensor_makes_the_bias_visible_at_dc():
    s = fault_structure(two_mass(second_position_sensor=True), disturbances=[0])
    assert s.faults[0].detectable and s.faults[0].blind_frequencies == ()


def test_dc_of_a_discrete_plant_is_z_equal_one():
    s = fault_structure(two_mass().discretize(0.01), disturbances=[0])
    assert not s.faults[0].detectable and s.faults[0].blind_frequencies == (0.0,)
    assert "DC (z = 1)" in s.faults[0].reason


def _notch_plant() -> Plant:
    """One sensor seeing the fault through G_f(s) = (s² + 4)/((s+1)(s+2)(s+3)): a
    transmission zero at 2 rad/s on the axis; no disturbance."""
    a, b, c, d = scipy.signal.tf2ss([1.0, 0.0, 4.0], np.poly([-1.0, -2.0, -3.0]))
    return Plant(A=a, B=b, Bd=np.zeros((3, 0)), Bf=b, C=c, Df=d, Cz=c)


def test_a_transmission_zero_on_the_axis_is_found_within_the_band():
    p = _notch_plant()
    assert abs(transfer_at(p.A, p.Bf, p.C, p.Df, 2j)[0, 0]) < 1e-12  # closed form: G_f(2j) = 0
    (fault,) = fault_structure(p).faults
    assert not fault.detectable
    np.testing.assert_allclose(fault.blind_frequencies, [2.0], rtol=1e-9)
    assert "2 rad/s" in fault.reason
    assert fault_structure(p, band=(1.0, 3.0)).faults[0].blind_frequencies == pytest.approx([2])
    assert fault_structure(p, band=(0.1, 1.0)).faults[0].detectable  # 2 rad/s is outside
    with pytest.raises(InputError, match="band"):
        fault_structure(p, band=(3.0, 1.0))


@pytest.mark.parametrize("seed", range(6))
def test_axis_zeros_agree_with_slycot_ab08nd(seed):
    # a random square system has complex zeros; shifting A by the real part of one puts that
    # pair on the imaginary axis (P(s) of A - σI is P(s + σ) of A)
    slycot = pytest.importorskip("slycot")
    rng = np.random.default_rng(seed)
    n, m = 5, 2
    a, b = rng.normal(size=(n, n)), rng.normal(size=(n, m))
    c, d = rng.normal(size=(m, n)), rng.normal(size=(m, m))
    zeros = _slycot_zeros(slycot, a, b, c, d)
    complex_zeros = zeros[np.abs(zeros.imag) > 1e-3]
    assert complex_zeros.size, "the seed must give a complex zero"
    target = complex_zeros[0]
    a = a - target.real * np.eye(n)
    zeros = _slycot_zeros(slycot, a, b, c, d)
    on_axis = np.abs(zeros.real) <= 1e-7 * np.maximum(1.0, np.abs(zeros))
    expected = np.unique(np.round(np.abs(zeros[on_axis].imag), 9))
    assert expected.size  # the shifted pair is on the axis
    np.testing.assert_allclose(axis_zeros(a, b, c, d), expected, rtol=1e-7)


def _slycot_zeros(slycot, a, b, c, d) -> np.ndarray:
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    nu, *_, af, bf = slycot.ab08nd(n, m, p, a, b, c, d)
    return scipy.linalg.eigvals(af[:nu, :nu], bf[:nu, :nu])
