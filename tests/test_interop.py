"""Issue 18, interop: python-control and scipy systems in, python-control and MATLAB out.

Against the real python-control package. The frequency responses of the exported systems are
checked against evaluations that do not go through the exported matrices: the original
python-control system, the signal equations of eq. (4) solved at each frequency, and
python-control's own interconnection of the exported plant and controller by signal name.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.io
import scipy.signal

import fdcontrol
from fdcontrol import Plant, errors

control = pytest.importorskip("control")

INPUTS = ["F", "w", "f_acc", "f_defl"]
OUTPUTS = ["acc", "defl", "ride"]
STATES = ["p", "v", "q"]
GROUPS_IN = {"u": "F", "d": ["w"], "f": ["f_acc", "f_defl"]}
GROUPS_OUT = {"y": ["acc", "defl"], "z": ["ride"]}
OMEGA = np.geomspace(1e-2, 1e3, 25)


def _system(seed: int = 0, dt=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 3)) - 3.0 * np.eye(3)
    b, c, d = rng.normal(size=(3, 4)), rng.normal(size=(3, 3)), rng.normal(size=(3, 4))
    d[2, 2:] = 0.0  # eq. (2): no fault feedthrough into z
    return control.ss(a, b, c, d, dt, inputs=INPUTS, outputs=OUTPUTS, states=STATES, name="veh")


def _plant(seed: int = 0) -> Plant:
    return Plant.from_statespace(_system(seed), inputs=GROUPS_IN, outputs=GROUPS_OUT)


def _response(system, omega=OMEGA) -> np.ndarray:
    """python-control's own evaluation, shape (len(omega), outputs, inputs)."""
    return np.stack([np.atleast_2d(system(1j * w)) for w in omega])


# ------------------------------------------------------------------------------------ in
def test_control_round_trip_keeps_matrices_and_names():
    original = _system()
    plant = _plant()
    assert plant.name == "veh"
    assert (plant.input_names, plant.disturbance_names, plant.fault_names) == (
        ("F",),
        ("w",),
        ("f_acc", "f_defl"),
    )
    assert (plant.output_names, plant.regulated_names) == (("acc", "defl"), ("ride",))
    back = plant.to_control()
    for key in "ABCD":
        np.testing.assert_allclose(getattr(back, key), getattr(original, key), rtol=0, atol=1e-15)
    assert back.input_labels == INPUTS
    assert back.output_labels == OUTPUTS
    assert back.state_labels == STATES
    assert back.name == "veh" and back.dt == 0


def test_plant_blocks_are_the_named_signals():
    original, plant = _system(1), _plant(1)
    np.testing.assert_array_equal(plant.Bf, original.B[:, 2:])
    np.testing.assert_array_equal(plant.Dzd, original.D[2:, 1:2])
    np.testing.assert_array_equal(plant.Cz, original.C[2:])


def test_inputs_in_another_order_and_an_output_in_y_and_z():
    original = _system(2)
    plant = Plant.from_statespace(
        original,
        inputs={"f": ["f_defl", "f_acc"], "u": ["F"], "d": "w"},
        outputs={"y": ["ride", "defl"], "z": ["ride"]},
        name="reordered",
    )
    np.testing.assert_array_equal(plant.Bf, original.B[:, [3, 2]])
    np.testing.assert_array_equal(plant.C, original.C[[2, 1]])
    np.testing.assert_array_equal(plant.Cz, original.C[[2]])
    np.testing.assert_array_equal(plant.Df, original.D[[2, 1]][:, [3, 2]])
    assert plant.name == "reordered" and plant.output_names == ("ride", "defl")


def test_scipy_statespace_by_index():
    original = _system(3)
    plant = Plant.from_statespace(
        scipy.signal.StateSpace(original.A, original.B, original.C, original.D),
        inputs={"u": 0, "d": [1], "f": [2, 3]},
        outputs={"y": [0, 1], "z": [2]},
    )
    np.testing.assert_array_equal(plant.to_scipy().B, original.B)
    assert plant.input_names == ("u1",)  # scipy has no names: the plant's defaults


@pytest.mark.parametrize(
    ("system", "error", "words"),
    [
        (control.tf([1.0], [1.0, 1.0]), errors.InputError, r"control\.ss\(sys\)"),
        (scipy.signal.TransferFunction([1.0], [1.0, 1.0]), errors.InputError, r"sys\.to_ss\(\)"),
        (scipy.signal.ZerosPolesGain([], [-1.0], 1.0), errors.InputError, r"sys\.to_ss\(\)"),
        (_system(dt=True), errors.TimebaseError, r"unspecified sample time \(dt = True\)"),
        (None, errors.InputError, r"control\.StateSpace or a scipy\.signal\.StateSpace"),
        (np.eye(2), errors.InputError, r"got ndarray"),
    ],
    ids=[
        "control-tf",
        "scipy-tf",
        "scipy-zpk",
        "discrete-unspecified",
        "None",
        "array",
    ],
)
def test_systems_that_are_not_a_continuous_statespace_are_refused(system, error, words):
    with pytest.raises(error, match=words):
        Plant.from_statespace(system, inputs={"u": 0}, outputs={"y": 0})


def test_a_discrete_system_gives_a_discrete_plant_with_its_dt():
    # issue 30, item 14: control.c2d(sys, 1e-3) was refused as "the plant is continuous"
    continuous = _system()
    sampled = control.c2d(continuous, 1e-3)  # python-control's ZOH (scipy)
    plant = Plant.from_statespace(sampled, inputs=GROUPS_IN, outputs=GROUPS_OUT)
    assert plant.dt == 1e-3 and plant.is_discrete and plant.to_control().dt == 1e-3
    # the same matrices as fdcontrol's own ZOH of the continuous plant (the Rust core)
    ours = _plant().discretize(1e-3)
    for key in ("A", "B", "Bd", "Bf", "C", "D", "Df", "Cz"):
        np.testing.assert_allclose(getattr(plant, key), getattr(ours, key), atol=1e-14)
    assert plant.fault_names == ("f_acc", "f_defl")
    design = fdcontrol.synthesize(plant)  # the discrete synthesis takes it
    assert design.time_domain == "discrete" and design.dt == 1e-3 and design.certified
    s = _system()
    from_scipy = Plant.from_statespace(
        scipy.signal.StateSpace(s.A, s.B, s.C, s.D, dt=0.1), inputs={"u": [0, 1, 2, 3]}, outputs={}
    )
    assert from_scipy.dt == 0.1


@pytest.mark.parametrize(
    ("inputs", "outputs", "words"),
    [
        ({**GROUPS_IN, "u": "G"}, GROUPS_OUT, r"`inputs\['u'\]`: unknown name 'G'"),
        (GROUPS_IN, {"y": ["acc"], "z": ["comfort"]}, r"`outputs\['z'\]`: unknown name"),
        ({**GROUPS_IN, "f": ["f_acc"]}, GROUPS_OUT, r"inputs 'f_defl' are in none of u, d, f"),
        ({**GROUPS_IN, "d": ["w", "F"]}, GROUPS_OUT, r"'F' is in both inputs\['u'\] and"),
        ({**GROUPS_IN, "x": ["w"]}, GROUPS_OUT, r"unknown group\(s\) \['x'\]"),
        (GROUPS_IN, {"y": ["acc"], "z": ["defl"]}, r"faults reach the regulated outputs"),
        (["F"], GROUPS_OUT, r"`inputs` must be a dict"),
    ],
    ids=["unknown-input", "unknown-output", "unassigned", "twice", "group", "Dzf", "not-dict"],
)
def test_bad_signal_assignments_say_what_is_wrong(inputs, outputs, words):
    with pytest.raises(errors.InputError, match=words):
        Plant.from_statespace(_system(), inputs=inputs, outputs=outputs)


def test_names_for_a_scipy_system_are_refused():
    s = _system()
    with pytest.raises(errors.InputError, match="has no signal names; select by 0-based index"):
        Plant.from_statespace(
            scipy.signal.StateSpace(s.A, s.B, s.C, s.D), inputs={"u": ["F"]}, outputs={}
        )


def test_complex_statespace_matrices_are_refused():
    s = scipy.signal.StateSpace(np.array([[-1.0 + 1j]]), [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(errors.InputError, match=r"`sys\.A` is complex"):
        Plant.from_statespace(s, inputs={"u": 0}, outputs={"y": 0})


# ------------------------------------------------------------------------------------ out
def _controller(plant: Plant, seed: int = 4) -> fdcontrol.ObserverController:
    """A controller for ``plant`` with random (stable-ish) matrices: exports need no design."""
    rng = np.random.default_rng(seed)
    n, nu, ny, nr = 2, plant.nu, plant.ny, plant.nf
    return fdcontrol.ObserverController(
        a=rng.normal(size=(n, n)) - 2 * np.eye(n),
        b_u=rng.normal(size=(n, nu)),
        b_y=rng.normal(size=(n, ny)),
        c=0.1 * rng.normal(size=(nu, n)),
        d=0.1 * rng.normal(size=(nu, ny)),
        c_r=rng.normal(size=(nr, n)),
        d_ru=rng.normal(size=(nr, nu)),
        d_ry=rng.normal(size=(nr, ny)),
    )


def _eq4_response(k, s: complex) -> np.ndarray:
    """``[u; r]`` per unit ``y`` at ``s``, from the signal equations of eq. (4) solved as one
    linear system in ``(x̂, u)`` (not from ``io_matrices``)."""
    n, nu = k.n, k.nu
    lhs = np.block([[s * np.eye(n) - k.a, -k.b_u], [-k.c, np.eye(nu)]])
    rhs = np.vstack([k.b_y, k.d])
    xu = np.linalg.solve(lhs, rhs)
    x, u = xu[:n], xu[n:]
    r = k.c_r @ x + k.d_ru @ u + k.d_ry
    return np.vstack([u, r])


def test_plant_export_has_the_response_of_the_original_system():
    np.testing.assert_allclose(
        _response(_plant(5).to_control()), _response(_system(5)), rtol=1e-12, atol=1e-12
    )


def test_controller_export_names_and_response():
    plant = _plant()
    k = _controller(plant)
    exported = k.to_control(plant)
    assert exported.input_labels == ["acc", "defl"]
    assert exported.output_labels == ["F", "r_f_acc", "r_f_defl"]
    assert exported.state_labels == ["xhat1", "xhat2"] and exported.dt == 0
    expected = np.stack([_eq4_response(k, 1j * w) for w in OMEGA])
    np.testing.assert_allclose(_response(exported), expected, rtol=1e-10, atol=1e-12)
    assert k.to_control().input_labels == ["y1", "y2"]  # without a plant: default names


def test_discrete_controller_export_keeps_dt_and_the_response():
    plant = _plant()
    k = _controller(plant)
    dt = 0.01
    kd = k.discretize(dt)
    exported = kd.to_control(plant)
    assert exported.dt == dt and exported.output_labels[0] == "F"
    disc = fdcontrol.ObserverController(**{**kd.matrices()})  # eq. (4) with the sampled a, b
    for w in (0.1, 3.0, 100.0):
        z = np.exp(1j * w * dt)
        np.testing.assert_allclose(
            np.atleast_2d(exported(z)), _eq4_response(disc, z), rtol=1e-10, atol=1e-12
        )


def test_closed_loop_export_equals_python_controls_interconnection():
    # D = 0: python-control's interconnect refuses the algebraic loop u -> y -> u
    plant = _plant(6).replace(D=np.zeros((2, 1)))
    k = _controller(plant, 7)
    loop = fdcontrol.closed_loop(plant, k)
    exported = loop.to_control()
    assert exported.input_labels == ["w", "f_acc", "f_defl"]
    assert exported.output_labels == ["ride", "e_f_acc", "e_f_defl"]
    assert exported.state_labels == [*STATES, "xhat1", "xhat2"]
    # python-control connects the exported plant and controller by signal name
    wired = control.interconnect(
        [plant.to_control(), k.to_control(plant)],
        inplist=["w", "f_acc", "f_defl"],
        outlist=["ride", "r_f_acc", "r_f_defl"],
    )
    expected = _response(wired)
    expected[:, 1:, 1:] -= np.eye(2)  # e = r - f
    np.testing.assert_allclose(_response(exported), expected, rtol=1e-9, atol=1e-12)


def test_save_mat_reads_back_with_scipy(tmp_path):
    plant = _plant()
    path = plant.save_mat(tmp_path / "plant.mat")
    m = scipy.io.loadmat(path, simplify_cells=True)
    original = _system()
    for key in "ABCD":
        np.testing.assert_array_equal(np.atleast_2d(m[key]), getattr(original, key))
    assert m["Ts"] == 0.0 and m["Name"] == "veh"
    names = m["names"]
    assert list(names["InputName"]) == INPUTS and list(names["OutputName"]) == OUTPUTS
    assert list(names["StateName"]) == STATES
    np.testing.assert_array_equal(names["InputGroup"]["f"], [3, 4])  # 1-based, MATLAB's
    assert names["InputGroup"]["u"] == 1 and names["OutputGroup"]["z"] == 3
    assert m["load_command"].startswith("s = load('plant.mat'); sys = ss(s.A, s.B, s.C, s.D, s.Ts")


def test_save_mat_of_the_discrete_controller_and_the_closed_loop(tmp_path):
    plant = _plant()
    kd = _controller(plant).discretize(0.002)
    m = scipy.io.loadmat(kd.save_mat(tmp_path / "kd.mat", plant), simplify_cells=True)
    assert m["Ts"] == 0.002
    np.testing.assert_array_equal(m["A"], kd.io_matrices()[0])
    assert list(m["names"]["OutputName"]) == ["F", "r_f_acc", "r_f_defl"]
    loop = fdcontrol.closed_loop(plant, _controller(plant))
    m = scipy.io.loadmat(loop.save_mat(tmp_path / "loop.mat"), simplify_cells=True)
    np.testing.assert_array_equal(m["D"], loop.D)
    np.testing.assert_array_equal(m["names"]["OutputGroup"]["e"], [2, 3])


def test_save_mat_wants_a_mat_suffix(tmp_path):
    with pytest.raises(errors.InputError, match=r"must end in \.mat"):
        _plant().save_mat(tmp_path / "plant.txt")


def test_repeated_names_are_refused_on_export():
    plant = _plant().replace(regulated_names=("acc",))  # same name as a measurement
    with pytest.raises(errors.InputError, match=r"output names must be unique.*\['acc'\]"):
        plant.to_control()


def test_controller_names_from_a_plant_that_does_not_fit():
    plant = _plant()
    k = _controller(plant).replace(
        c_r=np.zeros((1, 2)), d_ru=np.zeros((1, 1)), d_ry=np.zeros((1, 2))
    )
    with pytest.raises(
        errors.InputError,
        match=r"`plant` has ny, nu, nf = 2, 1, 2, but the controller has ny, nu, nr = 2, 1, 1",
    ):
        k.to_control(plant)


def test_missing_python_control_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    with pytest.raises(errors.MissingDependencyError, match=r"pip install 'fdcontrol\[control\]'"):
        Plant(
            -np.eye(1),
            np.ones((1, 1)),
            np.zeros((1, 0)),
            np.zeros((1, 0)),
            np.ones((1, 1)),
            Cz=np.ones((1, 1)),
        ).to_control()


@pytest.mark.parametrize(
    ("path", "words"),
    [
        ("/nonexistent/x.mat", r"the directory '/nonexistent' does not exist"),
        (None, r"`path` must be a file path \(str or os.PathLike\).*got NoneType"),
        (3, "got int"),
    ],
)
def test_save_mat_to_an_unusable_path_is_an_input_error_naming_it(path, words):
    # issue 30, item 13: scipy's "Reader needs file name or open file-like object", TypeError
    plant = _plant()
    for save in (plant.save_mat, _controller(plant).save_mat):
        with pytest.raises(errors.InputError, match=words):
            save(path)


def test_save_mat_onto_a_directory_says_why(tmp_path):
    (tmp_path / "d.mat").mkdir()
    with pytest.raises(errors.InputError, match=r"cannot write `path` = .*d\.mat'"):
        _plant().save_mat(tmp_path / "d.mat")
