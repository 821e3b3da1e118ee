"""Structural detectability and isolability (fdcontrol.detection.structure): the normal rank
against the Rosenbrock system matrix (a second algorithm), and hand-worked sensor sets of the
railway vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.detection.structure import fault_structure, normal_rank, reaches_outputs
from fdcontrol.errors import InputError
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import vehicle_plant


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
