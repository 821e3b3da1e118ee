"""Fault isolation: the structure matrix, the nullspace bank and the signature decision, each
against an independent computation (normal ranks, the railway's body equations written out by
hand, a limit taken numerically, a NumPy recursion, scipy's frequency responses, simulation)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from fdcontrol.detection.isolation import (
    nullspace_basis,
    plant_signals,
    rank_isolable,
    seen,
    structure_matrix,
)
from fdcontrol.detection.residual_bank import append_bank, design_bank, verify_bank
from fdcontrol.detection.signatures import alarm_signature, attribute, groups_of
from fdcontrol.errors import InputError, ParameterError, TimebaseError
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.studies import isolation as iso
from fdcontrol_railway.vehicle import VehicleParams, paper_plant

FAULTS = ("f_Z3l''", "f_Z3r''", "f_Zl", "f_Zr", "f_Ul", "f_Ur")


@pytest.fixture(scope="module")
def railway():
    return iso.fault_plant()


@pytest.fixture(scope="module")
def railway_structure(railway):
    return structure_matrix(railway, [0, 1], band=iso.BAND)


def test_railway_groups_and_the_normal_rank_test_agree(railway, railway_structure):
    sm = railway_structure
    assert sm.fault_names == FAULTS
    assert sm.rank_yd == 2
    assert sm.group_names() == [["f_Z3l''"], ["f_Z3r''"], ["f_Zl", "f_Ul"], ["f_Zr", "f_Ur"]]
    for i in range(6):
        for j in range(i + 1, 6):
            assert bool(sm.isolable[i, j]) == rank_isolable(railway, i, j, [0, 1]), (i, j)
    # the 1 - I structure of the residuals blind to one fault, Zl/Ul and Zr/Ur dragged together
    expected = np.ones((5, 6), dtype=int)
    expected[1, 0] = expected[2, 1] = 0
    expected[3, [2, 4]] = 0
    expected[4, [3, 5]] = 0
    for kind in ("generic", "dc", "band"):
        np.testing.assert_array_equal(sm.matrix(kind), expected)


def test_printed_matrices_separate_zl_from_ul_only_by_their_rounding():
    printed = paper_plant().with_sensor_faults([0, 1, 2, 3])
    printed = printed.with_actuator_faults([0, 1], append=True)
    assert rank_isolable(printed, 2, 4)  # the print's 2-digit D breaks the collinearity
    sm = structure_matrix(printed, [0, 1], band=iso.BAND)
    p = sm.pattern_for([2])
    assert 1e-5 < p.band_min[4] < 1e-2  # seen, but at the print's rounding level


def body_residual(s: complex, params: VehicleParams) -> np.ndarray:
    """The track-free residuals written out from the body's equations (docs/isolation.md):
    each accelerometer minus what the measured deflections (through the airspring's series
    stage) and the actuator forces make it read; rows on ``[y; u]``."""
    mb, iy, ls = params.body_mass, params.body_pitch_inertia, params.semi_spacing
    ks, kr, cr = params.secondary_stiffness, params.series_stiffness, params.series_damping
    spring = ks * (cr * s + kr) / (cr * s + ks + kr)  # airspring force per metre of deflection
    near, far = 1 / mb + ls**2 / iy, 1 / mb - ls**2 / iy
    g = np.array([[near, far], [far, near]])  # body accelerations per unit force at each end
    return np.hstack([np.eye(2), g * spring, g])


def test_basis_spans_the_body_equations_residuals(railway):
    signals = plant_signals(railway, [0, 1])
    basis = nullspace_basis(signals, ())
    assert basis.degrees == (1, 1)
    for s in (0.0, 2.0j, 7 + 30j, -3.0 + 1j):
        stacked = np.vstack([basis.at(s), body_residual(s, VehicleParams())])
        sv = np.linalg.svd(stacked / np.linalg.norm(stacked, axis=1, keepdims=True), compute_uv=0)
        assert sv[2] < 1e-9 * sv[0], s


def test_basis_annihilates_the_track_and_u_by_scipy_frequency_response(railway):
    basis = nullspace_basis(plant_signals(railway, [0, 1]), (2,))
    omega = np.array([0.3, 4.0, 60.0])
    b = np.hstack([railway.B, railway.Bd, railway.Bf])
    d = np.hstack([railway.D, railway.Dd, railway.Df])
    tfs = [scipy.signal.ss2tf(railway.A, b, railway.C, d, input=k) for k in range(10)]
    for w in omega:
        s = 1j * w
        g = np.column_stack(
            [[np.polyval(r, s) / np.polyval(den, s) for r in num] for num, den in tfs]
        )  # (ny, nu + nd + nf)
        n = basis.at(1j * w)
        n_y, n_u = n[:, :4], n[:, 4:]
        assert np.abs(n_y @ g[:, 2:4]).max() < 1e-9 * np.abs(n_y).max()  # track
        assert np.abs(n_y @ g[:, 6]).max() < 1e-9 * np.abs(n_y).max()  # the decoupled f_Zl
        assert np.abs(n_y @ g[:, :2] + n_u).max() < 1e-7 * np.abs(n_u).max()  # u (ss2tf: ~1e-9)


def test_dc_verdict_is_the_limit_of_the_rank_near_dc(railway):
    # G_yd(0) = 0 (a steady track velocity lifts the vehicle without deflecting it): the
    # verdict at DC comes from the nullspace basis, and agrees with the limit of the ranks
    # of [G_yd G_fUl] taken numerically as s -> 0
    signals = plant_signals(railway, [0, 1])
    basis = nullspace_basis(signals, (4,))
    assert seen(basis, signals, 0.0)[2] < 1e-10
    values = [_limit_sine(railway, [4], 2, eps) for eps in (1e-2, 1e-3, 1e-4)]
    assert values[0] > values[1] > values[2]
    assert values[2] < 1e-4
    assert _pointwise_sine(railway, [4], 2, 0.0) < 1e-9  # at DC each side balances alone


def _columns(plant, faults, s):
    from fdcontrol.detection.structure import transfer_at

    g = transfer_at(
        plant.A,
        np.hstack([plant.Bd[:, :2], plant.Bf]),
        plant.C,
        np.hstack([plant.Dd[:, :2], plant.Df]),
        s,
    )
    return g[:, : 2 + 0], g[:, 2:]


def _limit_sine(plant, decoupled, j, eps):
    """Sine of the angle of fault ``j``'s column at DC to the column space of ``[G_yd G_fS]``
    at ``s = eps (1 + i)``: tends to the nullspace verdict as eps -> 0."""
    gd, gf = _columns(plant, decoupled, eps * (1 + 1j))
    _, gf0 = _columns(plant, decoupled, 0.0)
    m = np.hstack([gd, gf[:, decoupled]])
    q = np.linalg.svd(m / np.linalg.norm(m, axis=0), full_matrices=False)[0]
    v = gf0[:, j]
    return float(np.linalg.norm(v - q @ (q.conj().T @ v)) / np.linalg.norm(v))


def _pointwise_sine(plant, decoupled, j, s):
    gd, gf = _columns(plant, decoupled, s)
    m = np.hstack([gd, gf[:, decoupled]])
    u, sv, _ = np.linalg.svd(m)
    q = u[:, : int(np.sum(sv > 1e-9 * max(sv[0], 1e-300)))]
    v = gf[:, j]
    return float(np.linalg.norm(v - q @ (q.conj().T @ v)) / np.linalg.norm(v))


def test_a_fault_entering_like_the_disturbance_is_not_detectable():
    a = np.array([[-1.0, 0.5], [0.0, -2.0]])
    bd = np.array([[1.0], [0.3]])
    plant = Plant(
        A=a,
        B=np.array([[0.0], [1.0]]),
        Bd=bd,
        Bf=np.hstack([bd, np.zeros((2, 1))]),
        C=np.eye(2),
        Df=np.array([[0.0, 1.0], [0.0, 0.0]]),
        Cz=np.eye(2),
    )
    sm = structure_matrix(plant, band=(0.1, 10.0), points=5)
    assert sm.detectable == (False, True)


def test_bank_meets_its_structure_and_the_sampled_bank_its_floor(railway):
    bank = design_bank(railway, disturbances=[0, 1], band=iso.BAND, rate=iso.RATE)
    assert bank.labels == ("r_not[f_Z3l'']", "r_not[f_Z3r'']", "r_not[f_Zl]", "r_not[f_Zr]")
    assert verify_bank(bank, railway, disturbances=[0, 1], band=iso.BAND, floor=1e-6).passed
    scales = dict(
        disturbance_scale=[0.37, 0.37],
        fault_scale=[0.07, 0.07, 0.05, 0.05, 2e4, 2e4],
        input_scale=[3.5e3, 3.5e3],
    )
    tustin = verify_bank(
        bank.discretize(1e-3, "tustin"),
        railway,
        disturbances=[0, 1],
        band=iso.BAND,
        floor=1e-2,
        **scales,
    )
    zoh = verify_bank(
        bank.discretize(1e-3, "zoh"),
        railway,
        disturbances=[0, 1],
        band=iso.BAND,
        floor=1e-2,
        **scales,
    )
    assert tustin.passed
    assert max(zoh.ratio) > 10 * max(tustin.ratio)


def test_bank_insensitive_to_track_and_u_by_simulation(railway):
    from fdcontrol.systems.simulation import simulate_open_loop

    dt, n = 1e-3, 4000
    bank = design_bank(railway, disturbances=[0, 1], band=iso.BAND).discretize(dt, "tustin")
    rng = np.random.default_rng(3)
    d = rng.normal(scale=0.3, size=(n, 2))
    u = np.cumsum(rng.normal(scale=200.0, size=(n, 2)), axis=0)
    f = np.zeros((n, 6))
    clean = simulate_open_loop(railway, d, u, f, dt)
    r_clean = _run_bank(bank, clean.y, u)
    for j, size in enumerate((0.07, 0.07, 0.05, 0.05, 2e4, 2e4)):
        f = np.zeros((n, 6))
        f[2000:, j] = size
        r = _run_bank(bank, simulate_open_loop(railway, d, u, f, dt).y, u)
        shift = np.abs(r[2500:] - r_clean[2500:]).max(axis=0)
        np.testing.assert_array_equal(shift > 1e-3 * shift.max(), bank.structure[:, j] == 1)
    assert np.abs(r_clean[200:]).max() < 1e-3 * np.abs(r - r_clean).max()


def _run_bank(bank, y, u):
    """The bank's recursion in NumPy: xi[k+1] = A xi + B_y y + B_u u, r = C xi + D_y y + D_u u."""
    xi = np.zeros(bank.n)
    out = []
    for yk, uk in zip(y, u, strict=True):
        out.append(bank.C @ xi + bank.D_y @ yk + bank.D_u @ uk)
        xi = bank.A @ xi + bank.B_y @ yk + bank.B_u @ uk
    return np.array(out)


def test_appended_bank_runs_in_the_runtime_as_in_numpy(railway):
    from fdcontrol.runtime import DiscreteController

    dt = 1e-3
    rng = np.random.default_rng(5)
    k = DiscreteController(
        a=0.9 * np.eye(3),
        b_u=rng.normal(size=(3, 2)),
        b_y=rng.normal(size=(3, 4)) * 1e-2,
        c=rng.normal(size=(2, 3)),
        d=rng.normal(size=(2, 4)),
        c_r=rng.normal(size=(2, 3)),
        d_ru=np.zeros((2, 2)),
        d_ry=rng.normal(size=(2, 4)),
        dt=dt,
    )
    bank = design_bank(railway, disturbances=[0, 1], band=iso.BAND).discretize(dt, "tustin")
    both = append_bank(k, bank)
    assert (both.n, both.nr) == (3 + bank.n, 2 + bank.nr)
    y = rng.normal(size=(500, 4))
    u, r = both.run(y)
    u0, r0 = k.run(y)
    np.testing.assert_allclose(u, u0, rtol=0, atol=1e-12 * np.abs(u0).max())
    np.testing.assert_allclose(r[:, :2], r0, rtol=0, atol=1e-12 * np.abs(r0).max())
    ref = _run_bank(bank, y, u0)
    np.testing.assert_allclose(r[:, 2:], ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_appended_bank_with_extra_sensors_pads_the_controller():
    from fdcontrol.runtime import DiscreteController

    plant = iso.fault_plant((*iso.PAPER_SENSORS, "Z1l''", "Z1r''"))
    bank = design_bank(plant, disturbances=[0, 1], band=iso.BAND).discretize(1e-3)
    k = DiscreteController(
        a=np.zeros((1, 1)),
        b_u=np.zeros((1, 2)),
        b_y=np.ones((1, 4)),
        c=np.ones((2, 1)),
        d=np.ones((2, 4)),
        c_r=np.ones((1, 1)),
        d_ru=np.zeros((1, 2)),
        d_ry=np.ones((1, 4)),
        dt=1e-3,
    )
    both = append_bank(k, bank)
    assert both.ny == 6 and bank.nr == 8
    np.testing.assert_array_equal(both.matrices()["d"][:, 4:], 0.0)


def test_controller_file_with_the_bank_replays(tmp_path, railway):
    from fdcontrol import _core
    from fdcontrol.controller_file import load_controller, save_controller
    from fdcontrol.runtime import DiscreteController

    bank = design_bank(railway, disturbances=[0, 1], band=iso.BAND).discretize(1e-3)
    k = DiscreteController(
        a=0.5 * np.eye(2),
        b_u=np.zeros((2, 2)),
        b_y=np.full((2, 4), 0.01),
        c=np.full((2, 2), 10.0),
        d=np.zeros((2, 4)),
        c_r=np.eye(2),
        d_ru=np.zeros((2, 2)),
        d_ry=np.zeros((2, 4)),
        dt=1e-3,
    )
    both = append_bank(k, bank)
    path = save_controller(
        tmp_path / "c.json",
        both,
        signals={"y": ["a1", "a2", "z1", "z2"], "r": ["r1", "r2", *bank.labels]},
    )
    assert load_controller(path).dims == (2 + bank.n, 2, 4, 6)
    y = np.random.default_rng(2).normal(size=(300, 4))
    csv = tmp_path / "y.csv"
    np.savetxt(
        csv,
        np.column_stack([np.arange(300) * 1e-3, y]),
        delimiter=",",
        header="t,a1,a2,z1,z2",
        comments="",
    )
    out = tmp_path / "out.csv"
    status = _core.replay_main(
        [
            "fdcontrol-replay",
            "--controller",
            str(path),
            "--input",
            str(csv),
            "--output",
            str(out),
            "--quiet",
        ],
        (False, False, False),
    )
    assert status == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    u_ref, r_ref = both.run(y)
    np.testing.assert_allclose(table[:, 1:3], u_ref, rtol=0, atol=1e-12 * np.abs(u_ref).max())
    np.testing.assert_allclose(table[:, 3:], r_ref, rtol=0, atol=1e-12 * np.abs(r_ref).max())


def test_signature_decision_on_synthetic_alarms():
    structure = np.array([[0, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 0]])
    assert groups_of(structure) == [(0,), (1,), (2, 3)]
    alarms = [(5, 0), (120, 1), (130, 2), (131, 1), (400, 0)]
    sig, first = alarm_signature(alarms, [0, 1, 2], start=100, window=50)
    assert (sig, first) == ((False, True, True), 120)
    assert attribute(sig, structure, first).fault == 0
    a = attribute((True, True, False), structure, 7)
    assert a.candidates == (2, 3) and a.fault is None and a.distance == 0
    near = attribute((True, True, True), structure, 1)
    assert near.distance == 1 and near.candidates == (0, 1, 2, 3)
    none = attribute(*alarm_signature([(3, 0)], [0, 1, 2], start=10, window=5)[:1], structure, None)
    assert none.fault is None and none.first_sample is None


def test_bad_inputs_are_typed_errors(railway):
    with pytest.raises(TimebaseError):
        structure_matrix(railway.discretize(1e-3))
    with pytest.raises(InputError, match="no faults"):
        structure_matrix(railway.without_faults())
    with pytest.raises(InputError, match="out of range"):
        structure_matrix(railway, [5])
    with pytest.raises(ParameterError, match="band"):
        structure_matrix(railway, [0, 1], band=(10.0, 1.0))
    with pytest.raises(InputError, match="no residual"):
        design_bank(railway, [(0, 1)], disturbances=[0, 1])
    with pytest.raises(ParameterError, match="rate"):
        design_bank(railway, disturbances=[0, 1], rate=-1.0)
    with pytest.raises(ParameterError, match="window"):
        alarm_signature([], [0], start=0, window=-1)
    bank = design_bank(railway, disturbances=[0, 1], band=iso.BAND)
    from fdcontrol.runtime import DiscreteController

    k = DiscreteController(
        a=np.zeros((1, 1)),
        b_u=np.zeros((1, 2)),
        b_y=np.zeros((1, 4)),
        c=np.zeros((2, 1)),
        d=np.zeros((2, 4)),
        c_r=np.zeros((0, 1)),
        d_ru=np.zeros((0, 2)),
        d_ry=np.zeros((0, 4)),
        dt=1e-3,
    )
    with pytest.raises(InputError, match="time"):
        append_bank(k, bank)
