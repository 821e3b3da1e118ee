"""The railway vehicle of Section IV: printed matrices, physical model, structure and PBH."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol_railway.vehicle import SEMI_SPACING, VehicleParams, paper_plant, vehicle_plant

# A second, independent transcription of the Section IV print, as text, so that the number
# of printed digits (and hence half a unit of the last one) is known for every entry.
PRINT = {
    "A": (
        "1",
        """
        0 0 0 0 -26.7368 -26.7368 26.7368 26.7368 0 0
        0 0 0 0 4.1784 -4.1784 -4.1784 4.1784 0 0
        0 0 -40.592 0 406.4 0 -406.4 0 -3948 0
        0 0 0 -40.592 0 406.4 0 -406.4 0 -3948
        1 -9.5 -1 0 0 0 0 0 0 0
        1 9.5 0 -1 0 0 0 0 0 0
        0 0 0 0 15.8478 0 -23.7716 0 0 0
        0 0 0 0 0 15.8478 0 -23.7716 0 0
        0 0 1 0 0 0 0 0 0 0
        0 0 0 1 0 0 0 0 0 0
        """,
    ),
    "B": (
        "0.001",
        """
        -0.0263 -0.0263
        0.0041 -0.0041
        0.4000 0
        0 0.4000
        0 0
        0 0
        0 0
        0 0
        0 0
        0 0
        """,
    ),
    "Bd": (
        "1",
        """
        0 0
        0 0
        40.5920 0
        0 40.5920
        0 0
        0 0
        0 0
        0 0
        -1.0000 0
        0 -1.0000
        """,
    ),
    "C": (
        "1",
        """
        0 0 0 0 -66.43 12.96 66.43 -12.96 0 0
        0 0 0 0 12.96 -66.43 -12.96 66.43 0 0
        0 0 0 0 1 0 0 0 0 0
        0 0 0 0 0 1 0 0 0 0
        """,
    ),
    "D": (
        "1.0e-4",
        """
        -0.65 0.13
        0.13 -0.65
        0 0
        0 0
        """,
    ),
    "Dd": ("1", "0 0\n0 0\n0 0\n0 0"),
    "Df": ("1", "0 0\n0 0\n1 0\n0 1"),
    "Bf": ("1", "\n".join(["0 0"] * 10)),
}


def _printed(key: str) -> tuple[np.ndarray, np.ndarray]:
    """Printed values and half a unit of each entry's last printed digit (both scaled)."""
    scale, text = PRINT[key]
    rows = [line.split() for line in text.strip().splitlines()]
    value = np.array([[float(Decimal(e) * Decimal(scale)) for e in r] for r in rows])
    half = np.array(
        [
            [
                float(Decimal(5).scaleb(Decimal(e).as_tuple().exponent - 1) * Decimal(scale))
                for e in r
            ]
            for r in rows
        ]
    )
    return value, half


# ---------------------------------------------------------------- the print


@pytest.mark.parametrize("key", ["A", "B", "Bd", "C", "D", "Dd", "Df", "Bf"])
def test_paper_plant_is_the_print(key):
    value, _ = _printed(key)
    np.testing.assert_allclose(getattr(paper_plant(), key), value, rtol=1e-15, atol=0)


def test_half_unit_parser():
    value, half = _printed("B")
    assert value[0, 0] == pytest.approx(-2.63e-5) and half[0, 0] == pytest.approx(5e-8)
    value, half = _printed("A")
    assert half[0, 4] == pytest.approx(5e-5) and half[2, 8] == pytest.approx(0.5)


def test_regulated_rows_come_from_the_output_equation():
    for reading in ("printed", "kinematic"):
        p = paper_plant(reading)
        np.testing.assert_array_equal(p.Cz, np.vstack([p.A[0], p.C[0], p.C[1]]))
        np.testing.assert_array_equal(p.Dz, np.vstack([p.B[0], p.D[0], p.D[1]]))
        np.testing.assert_array_equal(p.Dzd, np.vstack([p.Bd[0], p.Dd[0], p.Dd[1]]))
        assert not p.Dzd.any()


def test_sizes_names_and_units():
    for p in (paper_plant(), paper_plant("kinematic"), vehicle_plant()):
        assert (p.n, p.nu, p.nd, p.nf, p.ny, p.nz) == (10, 2, 2, 2, 4, 3)
        assert p.state_names[:2] == ("Z3c'", "theta'") and p.state_units[1] == "rad/s"
        assert p.state_units == ("m/s", "rad/s", "m/s", "m/s", "m", "m", "m", "m", "m", "m")
        assert p.input_names == ("Ul", "Ur") and p.input_units == ("N", "N")
        assert p.disturbance_names == ("Z0l'", "Z0r'") and p.disturbance_units == ("m/s", "m/s")
        assert p.output_names == ("Z3l''", "Z3r''", "Zl", "Zr")
        assert p.output_units == ("m/s^2", "m/s^2", "m", "m")
        assert p.regulated_names == ("Z3c''", "Z3l''", "Z3r''")
        assert p.regulated_units == ("m/s^2",) * 3
        assert p.fault_names == ("f3", "f4") and p.fault_units == ("m", "m")


def test_faults_are_the_deflection_sensor_faults():
    p = paper_plant()
    q = p.with_sensor_faults(["Zl", "Zr"], names=["f3", "f4"])
    np.testing.assert_array_equal(q.Df, p.Df)
    np.testing.assert_array_equal(q.Bf, p.Bf)
    assert q.fault_units == p.fault_units


# ---------------------------------------------------------------- printed vs kinematic C


def test_kinematic_reading_applies_z3_equals_z3c_minus_l_theta():
    p, k = paper_plant(), paper_plant("kinematic")
    np.testing.assert_array_equal(k.A, p.A)
    np.testing.assert_array_equal(k.C[2:], p.C[2:])
    for sign, row in ((-1.0, 0), (1.0, 1)):
        np.testing.assert_allclose(k.C[row], p.A[0] + sign * SEMI_SPACING * p.A[1], rtol=1e-15)
        np.testing.assert_allclose(k.D[row], p.B[0] + sign * SEMI_SPACING * p.B[1], rtol=1e-15)
    assert SEMI_SPACING == -p.A[4, 1] == p.A[5, 1]


def test_printed_c_is_the_kinematic_c_rounded():
    """The two readings differ, but only by less than half a unit of the printed digits."""
    p, k = paper_plant(), paper_plant("kinematic")
    for key in ("C", "D"):
        _, half = _printed(key)
        diff = np.abs(getattr(k, key) - getattr(p, key))
        assert np.all(diff <= half), key
        assert diff.max() > 0, key  # they are not the same matrices
    assert k.C[0, 4] == pytest.approx(-66.4316, abs=1e-9)
    assert k.C[0, 5] == pytest.approx(12.958, abs=1e-9)
    assert k.D[0, 0] == pytest.approx(-0.6525e-4, abs=1e-13)


@pytest.mark.parametrize("reading", ["printed", "kinematic"])
def test_acceleration_sensors_against_a_numerical_derivative(reading):
    """Z3l'' measured by C, D vs d/dt of Z3l' = Z3c' − l θ' along a simulated trajectory."""
    p = paper_plant(reading)
    rng = np.random.default_rng(0)
    x0 = rng.standard_normal(10) * 1e-2
    u = rng.standard_normal(2) * 1e3
    h = 1e-5
    aug = np.zeros((12, 12))  # x' = A x + B u with u constant: augmented exponential
    aug[:10, :10], aug[:10, 10:] = p.A, p.B
    z0 = np.concatenate([x0, u])
    states = [(scipy.linalg.expm(aug * t) @ z0)[:10] for t in (-h, h)]
    velocity = np.array([[1.0, -SEMI_SPACING], [1.0, SEMI_SPACING]])
    derivative = (velocity @ states[1][:2] - velocity @ states[0][:2]) / (2 * h)
    measured = p.C[:2] @ x0 + p.D[:2] @ u
    scale = np.abs(measured).max()
    err = np.abs(derivative - measured).max() / scale
    if reading == "kinematic":
        assert err < 1e-6
    else:
        assert 1e-6 < err < 1e-2  # the print's rounding shows, and stays small


# ---------------------------------------------------------------- physical model


@pytest.mark.parametrize("key", ["A", "B", "Bd", "C", "D", "Dd", "Df", "Bf"])
def test_vehicle_params_reproduce_every_printed_entry(key):
    value, half = _printed(key)
    got = getattr(vehicle_plant(), key)
    zero = value == 0
    np.testing.assert_array_equal(got[zero], 0.0)  # structural zeros are exact
    units = np.abs(got - value)[~zero] / (2 * half[~zero])  # error in units of the last digit
    assert units.max(initial=0.0) <= 0.5, (key, units.max(initial=0.0))


def test_vehicle_regulated_rows_and_kinematics():
    v = vehicle_plant()
    np.testing.assert_array_equal(v.Cz, np.vstack([v.A[0], v.C[0], v.C[1]]))
    np.testing.assert_array_equal(v.Dz, np.vstack([v.B[0], v.D[0], v.D[1]]))
    arm = VehicleParams().semi_spacing
    expected = [v.A[0] - arm * v.A[1], v.A[0] + arm * v.A[1]]
    np.testing.assert_allclose(v.C[:2], expected, rtol=1e-15)


params_strategy = st.builds(
    VehicleParams,
    body_mass=st.floats(1e3, 1e5),
    body_pitch_inertia=st.floats(1e4, 1e7),
    bogie_mass=st.floats(1e2, 1e4),
    semi_spacing=st.floats(1.0, 15.0),
    primary_stiffness=st.floats(1e5, 1e8),
    primary_damping=st.floats(1e3, 1e6),
    secondary_stiffness=st.floats(1e4, 1e7),
    series_stiffness=st.floats(1e4, 1e7),
    series_damping=st.floats(1e3, 1e6),
    actuator_arm=st.one_of(st.none(), st.floats(0.0, 15.0)),
)


@settings(max_examples=60, deadline=None)
@given(params_strategy, st.integers(0, 2**32 - 1))
def test_energy_balance(params, seed):
    """dE/dt = −(power in the dampers) for u = d = 0, E the kinetic + spring energy.

    An independent statement of the mechanics: it checks every entry of A for any parameters.
    """
    p = params
    x = np.random.default_rng(seed).standard_normal(10)
    weights = [
        p.body_mass,
        p.body_pitch_inertia,
        p.bogie_mass,
        p.bogie_mass,
    ]
    # E = ½ Σ m v² + ½ ks Σ (Z3i − Z2i)² + ½ kr Σ (Z2i − Z1i)² + ½ kp Σ (Z1i − Z0i)²
    energy = np.zeros((10, 10))
    energy[range(4), range(4)] = weights
    for defl, node in ((4, 6), (5, 7)):
        e = np.zeros(10)
        e[defl], e[node] = 1.0, -1.0
        energy += p.secondary_stiffness * np.outer(e, e)
        energy[node, node] += p.series_stiffness
    energy[8, 8] = energy[9, 9] = p.primary_stiffness
    a = vehicle_plant(p).A
    xdot = a @ x
    power = x @ energy @ xdot
    dissipated = p.primary_damping * (x[2] ** 2 + x[3] ** 2) + p.series_damping * (
        xdot[6] ** 2 + xdot[7] ** 2
    )
    scale = abs(x) @ abs(energy) @ abs(xdot)
    assert power == pytest.approx(-dissipated, abs=1e-11 * scale)


@settings(max_examples=60, deadline=None)
@given(params_strategy, st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1.0, 1.0))
def test_static_deflections_under_constant_forces(params, ul, ur, climb):
    """Steady state x = −A⁻¹ (B u + Bd d) against the force balance solved by hand."""
    p = params
    plant = vehicle_plant(p)
    x = -np.linalg.solve(plant.A, plant.B @ [ul, ur] + plant.Bd @ [climb, climb])
    # spring forces s_i on the body: s_l + s_r = Ul + Ur, l (s_r − s_l) = la (Ur − Ul)
    diff = p.arm / p.semi_spacing * (ur - ul)
    s = np.array([(ul + ur - diff) / 2, (ul + ur + diff) / 2])
    u = np.array([ul, ur])
    expected = np.concatenate(
        [
            [climb, 0.0, climb, climb],  # the whole vehicle climbs with the track
            -s / p.secondary_stiffness - s / p.series_stiffness,  # Z3 − Z1
            -s / p.series_stiffness,  # Z2 − Z1
            (u - s) / p.primary_stiffness,  # Z1 − Z0
        ]
    )
    scale = np.abs(expected).max() + 1e-300
    np.testing.assert_allclose(x, expected, rtol=1e-7, atol=1e-8 * scale)


def test_changing_a_parameter_changes_the_plant():
    heavier = vehicle_plant(VehicleParams(body_mass=2 * VehicleParams().body_mass))
    base = vehicle_plant()
    assert heavier.A[0, 4] == pytest.approx(base.A[0, 4] / 2, rel=1e-14)
    assert heavier.B[0, 0] == pytest.approx(base.B[0, 0] / 2, rel=1e-14)
    np.testing.assert_array_equal(heavier.A[2:], base.A[2:])
    moved = vehicle_plant(VehicleParams(actuator_arm=5.0))
    assert moved.B[1, 0] == pytest.approx(5.0 / VehicleParams().body_pitch_inertia, rel=1e-14)
    assert VehicleParams(actuator_arm=5.0).arm == 5.0 and VehicleParams().arm == SEMI_SPACING


# ---------------------------------------------------------------- PBH


@pytest.mark.parametrize(
    "plant", [paper_plant(), paper_plant("kinematic"), vehicle_plant()], ids=lambda p: p.name
)
def test_paper_plant_is_stabilizable_and_detectable(plant):
    assert plant.is_stabilizable() and plant.is_detectable()
    # stronger than needed (A is Hurwitz): every mode is controllable from u, observable in y
    assert plant.uncontrollable_modes() == [] and plant.unobservable_modes() == []
    assert np.all(np.linalg.eigvals(plant.A).real < 0)


@pytest.mark.parametrize(
    "plant", [paper_plant(), paper_plant("kinematic"), vehicle_plant()], ids=lambda p: p.name
)
def test_one_actuator_or_one_sensor_suffices(plant):
    for keep in ([1.0, 0.0], [0.0, 1.0]):
        assert plant.replace(B=plant.B * keep).uncontrollable_modes() == []
    for sensor in plant.output_names:
        assert plant.select_sensors(sensor).unobservable_modes() == []


def _mirror() -> np.ndarray:
    """Front/rear mirror of the state: swaps left and right, reverses the pitch."""
    perm = [0, 1, 3, 2, 5, 4, 7, 6, 9, 8]
    m = np.eye(10)[perm]
    m[1, 1] = -1.0
    return m


def test_common_mode_actuation_cannot_move_pitch_modes():
    """Counterexample on the vehicle: one force applied equally at both bogies (B [1; 1]).

    The printed vehicle is front/rear symmetric (M A M = A, M B = B [[0, 1], [1, 0]]), so the
    five antisymmetric (pitch) modes stay uncontrollable from a common-mode force and are
    unobservable in the summed accelerations: PBH must find exactly them.
    """
    p = paper_plant()
    m = _mirror()
    np.testing.assert_array_equal(m @ p.A @ m, p.A)
    np.testing.assert_array_equal(m @ p.B, p.B[:, ::-1])
    w, v = np.linalg.eigh(m)
    anti = v[:, w < 0]  # orthonormal basis of the antisymmetric subspace
    pitch_modes = list(np.linalg.eigvals(anti.T @ p.A @ anti).astype(complex))
    common = p.replace(
        B=p.B @ [[1.0], [1.0]],
        D=p.D @ [[1.0], [1.0]],
        Dz=p.Dz @ [[1.0], [1.0]],
        input_names=["U"],
        input_units=["N"],
    )
    found = common.uncontrollable_modes()
    assert len(found) == 5
    for lam in pitch_modes:
        assert min(abs(f - lam) for f in found) < 1e-6 * abs(lam)
    assert common.is_stabilizable()  # those modes are stable (A is Hurwitz)
    summed = p.replace(
        C=[[1.0, 1.0, 0.0, 0.0]] @ p.C,
        D=[[1.0, 1.0, 0.0, 0.0]] @ p.D,
        Dd=np.zeros((1, 2)),
        Df=np.zeros((1, 2)),
        output_names=["sum"],
        output_units=["m/s^2"],
    )
    assert len(summed.unobservable_modes()) == 5 and summed.is_detectable()


# ---------------------------------------------------------------- bad input


def test_bad_arguments():
    with pytest.raises(errors.ParameterError, match="c_rows"):
        paper_plant("rounded")
    with pytest.raises(errors.ParameterError, match="body_mass"):
        VehicleParams(body_mass=-1.0)
    with pytest.raises(errors.ParameterError, match="series_damping"):
        VehicleParams(series_damping=0.0)
    with pytest.raises(errors.ParameterError, match="primary_stiffness"):
        VehicleParams(primary_stiffness=float("nan"))
    with pytest.raises(errors.ParameterError, match="bogie_mass"):
        VehicleParams(bogie_mass=True)
    with pytest.raises(errors.ParameterError, match="actuator_arm"):
        VehicleParams(actuator_arm=-0.1)
    with pytest.raises(errors.ParameterError, match="params"):
        vehicle_plant({"body_mass": 1.0})
    with pytest.raises(AttributeError):
        VehicleParams().body_mass = 1.0  # type: ignore[misc]
