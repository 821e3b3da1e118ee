"""A design made in discrete time in the controller file: discrete form only (method
"discrete-design"), replayed by fdcontrol-replay at its dt, a CSV at another rate refused."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.controller_file import DISCRETE_DESIGN, load_controller
from fdcontrol.synthesis.synthesize import synthesize
from oscillator_case import oscillator


@pytest.fixture(scope="module")
def design():
    plant = oscillator(output_names=["pos", "vel"], output_units=["m", "m/s"])
    return synthesize(plant.discretize(0.01), backoff=0.05)


def _csv(dt: float, y: np.ndarray) -> str:
    rows = ["t,pos,vel"] + [",".join(repr(float(v)) for v in (i * dt, *r)) for i, r in enumerate(y)]
    return "\n".join(rows) + "\n"


def test_a_discrete_design_is_saved_by_its_discrete_form_only(tmp_path, design):
    path = design.save(tmp_path / "d.json")
    doc = json.loads(path.read_text())
    assert "continuous" not in doc
    assert doc["discrete"]["method"] == DISCRETE_DESIGN == "discrete-design"
    assert doc["discrete"]["dt"] == 0.01
    assert doc["provenance"]["time_domain"] == "discrete"
    back = load_controller(path)
    assert back.continuous is None and back.discrete.method == DISCRETE_DESIGN
    for name, value in design.controller.matrices().items():
        np.testing.assert_array_equal(back.discrete.matrices()[name], value)
    with pytest.raises(errors.ParameterError, match="discrete_dt"):
        design.save(tmp_path / "e.json", discrete_dt=0.001)


def test_a_discrete_design_with_a_continuous_form_is_refused(tmp_path, design):
    doc = json.loads(design.save(tmp_path / "d.json").read_text())
    doc["continuous"] = {k: v for k, v in doc["discrete"].items() if k not in ("dt", "method")}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(errors.ControllerFileError, match="no continuous form"):
        load_controller(bad)


def test_replay_runs_it_at_its_dt_and_refuses_another_rate(tmp_path, design, replay_binary):
    path = design.save(tmp_path / "d.json")
    y = np.random.default_rng(0).normal(size=(300, 2))
    out = subprocess.run(
        [replay_binary, "--controller", path, "--input", "-", "--quiet"],
        input=_csv(0.01, y),
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    table = np.loadtxt(out.stdout.splitlines(), delimiter=",", skiprows=1, ndmin=2)
    u_ref, r_ref = design.controller.run(y)
    np.testing.assert_allclose(table[:, 1:2], u_ref, rtol=0, atol=1e-12 * np.abs(u_ref).max())
    np.testing.assert_allclose(table[:, 2:3], r_ref, rtol=0, atol=1e-12 * np.abs(r_ref).max())
    wrong = subprocess.run(
        [replay_binary, "--controller", path, "--input", "-", "--quiet"],
        input=_csv(0.001, y),
        capture_output=True,
        text=True,
    )
    assert wrong.returncode != 0
    assert "0.01" in wrong.stderr and "0.001" in wrong.stderr
