"""The ``fdcontrol`` console script runs with single-threaded BLAS unless the user chose."""

from __future__ import annotations

import os
import subprocess
import sys

import fdcontrol
from fdcontrol import cli


def _capture(monkeypatch, argv):
    calls = []

    def fake_execve(path, args, env):
        calls.append((path, args, env))
        raise OSError("exec refused by the test")

    monkeypatch.setattr(os, "execve", fake_execve)
    monkeypatch.setattr(sys, "argv", ["fdcontrol", *argv])
    return calls


def test_unset_variables_are_set_to_one_and_the_command_runs_again(monkeypatch, capsys):
    for name in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the user's choice is kept
    calls = _capture(monkeypatch, ["version"])
    assert cli.console_main() == 0  # exec refused: runs on in this process
    [(path, args, env)] = calls
    assert path == sys.executable
    assert args == [sys.executable, "-m", "fdcontrol.cli", "version"]
    assert env["OPENBLAS_NUM_THREADS"] == env["MKL_NUM_THREADS"] == "1"
    assert env["OMP_NUM_THREADS"] == "3"
    assert capsys.readouterr().out.strip() == f"fdcontrol {fdcontrol.__version__}"


def test_no_second_run_when_all_are_set(monkeypatch):
    for name in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.setenv(name, "2")
    calls = _capture(monkeypatch, ["version"])
    assert cli.console_main() == 0
    assert calls == []


def test_the_replay_is_not_run_again(monkeypatch):
    for name in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    calls = _capture(monkeypatch, ["replay", "--help"])
    assert cli.console_main() == 0
    assert calls == []


def test_the_second_run_is_a_real_exec_with_the_same_output_and_status():
    env = {k: v for k, v in os.environ.items() if k not in cli.BLAS_THREAD_VARIABLES}
    code = (
        "import sys; from fdcontrol.cli import console_main; "
        "sys.argv = ['fdcontrol', 'version']; sys.exit(console_main())"
    )
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=False)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"fdcontrol {fdcontrol.__version__}"
