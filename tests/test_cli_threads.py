"""The ``fdcontrol`` console script runs with single-threaded BLAS unless the user chose."""

from __future__ import annotations

import os
import subprocess
import sys

import threadpoolctl

import fdcontrol
from fdcontrol import cli


def _pools():
    """Thread count of every loaded pool, by library file, and the user APIs loaded."""
    info = threadpoolctl.threadpool_info()
    return {p["filepath"]: p["num_threads"] for p in info}, {p["user_api"] for p in info}


def _pools_during_command(monkeypatch, argv):
    """:func:`_pools` while ``main`` runs ``argv`` through the console script."""
    seen = {}

    def record(args):
        seen["argv"] = args
        seen["pools"], seen["apis"] = _pools()
        return 0

    monkeypatch.setattr(cli, "main", record)
    monkeypatch.setattr(sys, "argv", ["fdcontrol", *argv])
    assert cli.console_main() == 0
    return seen


def _unset_all(monkeypatch):
    for names in cli.BLAS_THREAD_VARIABLES.values():
        for name in names:
            monkeypatch.delenv(name, raising=False)


def test_blas_pools_run_single_threaded_during_the_command_and_are_restored(monkeypatch):
    _unset_all(monkeypatch)
    before, apis = _pools()
    assert "blas" in apis
    seen = _pools_during_command(monkeypatch, ["version"])
    assert seen["argv"] == ["version"]
    assert set(seen["pools"].values()) == {1}
    assert _pools()[0] == before


def test_a_thread_count_the_user_set_is_kept(monkeypatch):
    _unset_all(monkeypatch)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    with threadpoolctl.threadpool_limits(limits=2):
        chosen, _ = _pools()
        assert 2 in chosen.values()  # at least one pool really has two threads
        seen = _pools_during_command(monkeypatch, ["version"])
    assert seen["pools"] == chosen


def test_the_replay_runs_as_it_is(monkeypatch):
    _unset_all(monkeypatch)
    with threadpoolctl.threadpool_limits(limits=2):
        chosen, _ = _pools()
        assert 2 in chosen.values()
        seen = _pools_during_command(monkeypatch, ["replay", "--help"])
    assert seen["pools"] == chosen


def test_the_console_script_runs_the_command():
    env = {
        k: v
        for k, v in os.environ.items()
        if not any(k in names for names in cli.BLAS_THREAD_VARIABLES.values())
    }
    code = (
        "import sys; from fdcontrol.cli import console_main; "
        "sys.argv = ['fdcontrol', 'version']; sys.exit(console_main())"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"fdcontrol {fdcontrol.__version__}"
