"""``fdcontrol reproduce`` when something is missing or a step fails.

A missing matplotlib or an unwritable output folder stops the run before its first step; a
missing ``fdcontrol-replay`` gives one warning line first; a step that fails leaves
``report.json`` with everything finished before it, and the command prints one ``error:``
line (no traceback) and exits with status 2.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys

import pytest

from fdcontrol import errors
from fdcontrol.cli import main
from fdcontrol_railway import reproduce as rep
from fdcontrol_railway.report import ReportSections

#: Runs the command line with ``matplotlib`` (and its submodules) made unimportable.
WITHOUT_MATPLOTLIB = """
import sys

class BlockMatplotlib:
    def find_spec(self, name, path=None, target=None):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, BlockMatplotlib())
for loaded in [m for m in sys.modules if m.split(".")[0] == "matplotlib"]:
    del sys.modules[loaded]
from fdcontrol.cli import main
sys.exit(main(sys.argv[1:]))
"""


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def step_lines(stderr: str) -> list[str]:
    """The progress lines that announce a step (``[1] plants ...``)."""
    return [line for line in stderr.splitlines() if line.startswith("[")]


def test_without_matplotlib_the_command_stops_before_the_first_step(tmp_path, replay_binary):
    out = tmp_path / "results"
    env = {**os.environ, "FDCONTROL_REPLAY": str(replay_binary)}
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_MATPLOTLIB, "reproduce", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == error_lines(done.stderr)  # nothing else
    [line] = error_lines(done.stderr)
    assert "matplotlib" in line and "pip install matplotlib" in line
    assert step_lines(done.stderr) == []  # the γ step (and every other) never started
    assert not (out / "report.json").exists()
    assert done.stdout == ""


def test_matplotlib_set_to_none_in_sys_modules_fails_the_same_way(
    tmp_path, monkeypatch, capsys, replay_binary
):
    monkeypatch.setenv("FDCONTROL_REPLAY", str(replay_binary))
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "results")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"error: {rep.figures.MATPLOTLIB_MISSING}"]
    assert not (tmp_path / "results" / "report.json").exists()


def test_an_unwritable_output_folder_is_refused_before_the_first_step(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main(["reproduce", "--quick", "--out", str(blocker / "results")]) == 2
    err = capsys.readouterr().err
    [line] = err.strip().splitlines()
    assert line.startswith("error: the output folder") and "not writable" in line
    assert str(blocker / "results") in line


def test_preflight_finds_the_replay_binary_from_the_environment(
    tmp_path, monkeypatch, replay_binary
):
    monkeypatch.setenv("FDCONTROL_REPLAY", str(replay_binary))
    found = rep.preflight(tmp_path / "out", 7.0)
    assert found.replay_binary == replay_binary
    assert found.out_dir.is_dir()
    with pytest.raises(errors.ParameterError, match="duration"):
        rep.preflight(tmp_path / "out", 6.9)


@pytest.fixture(scope="module")
def failed_in_figures(tmp_path_factory):
    """A --quick run whose figures step raises as if matplotlib vanished; no replay binary."""
    out = tmp_path_factory.mktemp("failed")
    mp = pytest.MonkeyPatch()

    def no_matplotlib(*_args, **_kwargs):
        raise ModuleNotFoundError("No module named 'matplotlib'", name="matplotlib")

    mp.setattr(rep.figures, "regulated_outputs", no_matplotlib)
    mp.setattr(rep, "find_replay_binary", lambda: None)
    capture = {}
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            capture["status"] = main(
                ["reproduce", "--quick", "--duration", "7", "--seed", "3", "--out", str(out)]
            )
    finally:
        mp.undo()
    capture["stderr"] = stderr.getvalue()
    capture["out"] = out
    return capture


def test_a_failed_figures_step_exits_with_one_error_line(failed_in_figures):
    assert failed_in_figures["status"] == 2
    stderr = failed_in_figures["stderr"]
    assert "Traceback" not in stderr
    [line] = error_lines(stderr)
    assert line.startswith("error: step 7 (figures, controller file, sensor CSV, reports) failed")
    assert "pip install matplotlib" in line
    assert str(failed_in_figures["out"] / "report.json") in line


def test_the_missing_replay_binary_is_announced_before_the_first_step(failed_in_figures):
    lines = failed_in_figures["stderr"].splitlines()
    assert lines[0].startswith("warning: fdcontrol-replay not found")
    assert "replay check will be skipped" in lines[0]
    assert "cargo build --release -p fdcontrol-cli" in lines[0]
    assert lines[1].startswith("[1] plants")


def test_a_failed_step_leaves_the_finished_work_in_report_json(failed_in_figures):
    out = failed_in_figures["out"]
    report = json.loads((out / "report.json").read_text())
    assert report["gamma_table"][0]["certified"]
    assert report["gamma_table"][0]["gamma_verified"] > 0
    assert report["design"]["certified"] and report["design"]["gamma_verified"] > 0
    assert report["simulation"]["dt"] > 0 and report["detection"]["false_alarms_fault_free"] == 0
    assert "files" not in report and "replay" not in report
    status = report["status"]
    assert status["complete"] is False
    assert len(status["completed_steps"]) == 6 == len(report["steps"])
    assert status["failed_step"] == "figures, controller file, sensor CSV, reports"
    assert "matplotlib" in status["error"]
    # The outputs that need no matplotlib were written before the figures.
    assert (out / "controller_paper.json").is_file() and (out / "sensors.csv").is_file()
    assert not (out / "REPORT.md").exists()


def test_a_step_that_raises_is_recorded_and_reported_in_one_line(tmp_path):
    run = rep._Run(tmp_path, ReportSections("0", 0), progress=lambda _: None)
    with run.step("first"):
        pass
    with pytest.raises(rep.StepError) as caught, run.step("second"):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x.png"))
    message = str(caught.value)
    assert message.startswith("step 2 (second) failed: Permission denied: ")
    assert "\n" not in message and caught.value.step == "second"
    status = json.loads((tmp_path / "report.json").read_text())["status"]
    assert status == {
        "complete": False,
        "completed_steps": ["first"],
        "failed_step": "second",
        "error": f"Permission denied: {tmp_path / 'x.png'}",
    }
