"""`fdcontrol design SPEC.toml --out DIR` (fdcontrol.design_spec): the files it writes, its
certificates against independent computations, and the errors of bad specs."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io
import scipy.linalg

from fdcontrol.cli import main
from fdcontrol.controller_file import load_controller
from fdcontrol.design_spec import run_spec
from fdcontrol.spec_file import SpecError, build_plant, load_spec
from fdcontrol.systems.closed_loop import closed_loop, loop_signals
from fdcontrol.systems.plant import Plant


def _plant() -> Plant:
    g = np.random.default_rng(5).standard_normal
    return Plant(
        A=g((3, 3)) - 2.5 * np.eye(3),
        B=g((3, 1)),
        Bd=g((3, 1)),
        Bf=g((3, 1)),
        C=g((2, 3)),
        D=np.zeros((2, 1)),
        Dd=np.zeros((2, 1)),  # no feedthrough from d: a finite continuous H2 norm
        Df=g((2, 1)),
        Cz=g((1, 3)),
        Dz=np.zeros((1, 1)),
        Dzd=np.zeros((1, 1)),
    )


SPEC = """
name = "small plant"
[plant]
file = "{file}"
[design]
{dt}
[weights]
u = 0.1
noise = [0.05, 0.05]
e = 1.0
[[goals]]
kind = "variance"
name = "e_f1"
inputs = ["d"]
outputs = ["e_f1"]
bound = {bound}
[[goals]]
kind = "poles"
alpha = 0.0
[[goals]]
kind = "controller_poles"
{controller_poles}
"""


def _write(tmp_path, *, suffix=".npz", dt=None, bound=1e3):
    p = _plant()
    fields = {k: getattr(p, k) for k in ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz")}
    if suffix == ".npz":
        np.savez(tmp_path / "plant.npz", **fields)
    else:
        scipy.io.savemat(tmp_path / "plant.mat", fields)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        SPEC.format(
            file=f"plant{suffix}",
            dt="" if dt is None else f"dt = {dt}",
            bound=bound,
            controller_poles="max_real = 0.0" if dt is None else "max_radius = 1.0",
        )
    )
    return spec, p


@pytest.mark.parametrize("dt", [None, 0.01])
def test_the_design_writes_its_files_and_its_certificates_are_independent_values(tmp_path, dt):
    spec, plant = _write(tmp_path, dt=dt)
    result = run_spec(spec, tmp_path / "out")
    assert {"controller", "design", "report"} <= set(result.files)
    controller = result.controller
    loaded = load_controller(result.files["controller"])
    assert loaded.dims == (controller.n, 1, 2, 1)
    certs = {row[0]: row for row in result.certificates[0].rows}
    # the residual error's RMS by a Lyapunov equation on the library's closed loop, d white
    # of one-sided unit density (variance H2² / 2; held samples of variance 1 / (2 dt))
    true = plant if dt is None else plant.discretize(dt)
    loop = closed_loop(true, controller)
    signals = loop_signals(true, controller)
    assert signals is not None
    a, b = loop.A, loop.B[:, :1]  # d only
    c, d = loop.C[-1:], loop.D[-1:, :1]  # the residual: e = r when f = 0
    if dt is None:
        gram = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
        rms = float(np.sqrt((c @ gram @ c.T)[0, 0] / 2))
    else:
        gram = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
        rms = float(np.sqrt((c @ gram @ c.T + d @ d.T)[0, 0] / (2 * dt)))
    label = next(k for k in certs if "e_f1" in k)
    assert certs[label][1] == pytest.approx(rms, rel=1e-6)
    assert result.all_hold
    report = (tmp_path / "out" / "REPORT.md").read_text()
    assert "every goal holds at every point" in report
    doc = json.loads((tmp_path / "out" / "design.json").read_text())
    assert doc["all_goals_hold"] and doc["points"][0]["goals"][0]["value"] == pytest.approx(rms)


def test_a_goal_that_fails_is_reported_and_the_command_exits_nonzero(tmp_path, capsys):
    spec, _ = _write(tmp_path, bound=1e-9)
    code = main(["design", str(spec), "--out", str(tmp_path / "out")])
    assert code == 1
    assert "does NOT hold" in capsys.readouterr().out
    assert "| NO |" in (tmp_path / "out" / "REPORT.md").read_text()


def test_a_mat_file_gives_the_plant_of_the_npz_file(tmp_path):
    spec_npz, _ = _write(tmp_path)
    _write(tmp_path, suffix=".mat")
    a = build_plant(load_spec(spec_npz), None)
    spec_mat_text = spec_npz.read_text().replace("plant.npz", "plant.mat")
    (tmp_path / "mat.toml").write_text(spec_mat_text)
    b = build_plant(load_spec(tmp_path / "mat.toml"), None)
    for key in ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


_SCHEDULED = "[plant]\nbuilder = 'a:b'\n[operating]\nparameter = 'q'\nbreakpoints = [0, 1]\n"
_GOAL = "[[goals]]\nkind = 'poles'\nalpha = 0.0\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = 'x'", r"missing \[plant\]"),
        ("[plant]\nbuilder = 'a:b'\nfile = 'p.npz'", "exactly one of"),
        ("[plant]\nfile = 'p.npz'\n[operating]\nparameter = 'q'\nbreakpoints = [0, 1]", "builder"),
        (
            "[plant]\nbuilder = 'a:b'\n[operating]\nparameter = 'q'\nbreakpoints = [1, 0]",
            "increasing",
        ),
        ("[plant]\nfile = 'p.npz'\n[weights]\nw = 1", "unknown keys"),
        ("[plant]\nfile = 'p.npz'\n[[goals]]\nkind = 'fast'", "kind"),
        ("[plant]\nfile = 'p.npz'\n[design]\ndt = -1", "dt"),
        ("[plant\n", "not a TOML file"),
        ("[plant]\nfile = 'p.npz'\n[tune]\nspread = 0.1", r"needs \[operating\]"),
        (_SCHEDULED + "[tune]\nspread = -1\n" + _GOAL, "`spread` must be"),
        (_SCHEDULED + "[tune]\nspread = 1\niterations = 0\n" + _GOAL, "`iterations` must"),
        (_SCHEDULED + "[tune]\nspread = 1\nsteps = 3\n" + _GOAL, "unknown keys"),
        (_SCHEDULED + "[tune]\nspread = 1\n", r"needs \[\[goals\]\]"),
        (_SCHEDULED + "[tune]\nspread = true\n" + _GOAL, "`spread` must be"),
        (_SCHEDULED + "[tune]\niterations = 3\n" + _GOAL, "missing `spread`"),
        (_SCHEDULED + "[tune]\nspread = 1\ntimeout = 0\n" + _GOAL, "`timeout` must be"),
        (_SCHEDULED + "[tune]\nspread = 1\ntimeout = 'long'\n" + _GOAL, "`timeout` must be"),
        (_SCHEDULED + "[tune]\nspread = 1\ntimeout = inf\n" + _GOAL, "`timeout` must be"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SpecError, match=message):
        load_spec(path)


def test_a_missing_plant_file_and_a_bad_builder_are_named(tmp_path):
    (tmp_path / "a.toml").write_text("[plant]\nfile = 'nothere.npz'")
    with pytest.raises(SpecError, match="no file"):
        build_plant(load_spec(tmp_path / "a.toml"), None)
    (tmp_path / "b.toml").write_text("[plant]\nbuilder = 'fdcontrol.nothing:plant'")
    with pytest.raises(SpecError, match="cannot load"):
        build_plant(load_spec(tmp_path / "b.toml"), None)
    (tmp_path / "c.toml").write_text("[plant]\nbuilder = 'numpy:eye'\n[plant.arguments]\nN = 2")
    with pytest.raises(SpecError, match="not a Plant"):
        build_plant(load_spec(tmp_path / "c.toml"), None)
