"""The ``fdcontrol`` console script runs with single-threaded BLAS unless the user chose."""

from __future__ import annotations

import os
import subprocess
import sys

import threadpoolctl

import fdcontrol
from fdcontrol import cli


def _pools_during_command(monkeypatch, argv):
    """The thread counts of the loaded pools, by user API, while ``main`` runs ``argv``."""
    seen = {}

    def record(args):
        seen["argv"] = args
        for pool in threadpoolctl.threadpool_info():
            seen.setdefault(pool["user_api"], set()).add(pool["num_threads"])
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
    before = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()}
    assert any(p["user_api"] == "blas" for p in threadpoolctl.threadpool_info())
    seen = _pools_during_command(monkeypatch, ["version"])
    assert seen["argv"] == ["version"]
    assert seen["blas"] == {1}
    after = {p["filepath"]: p["num_threads"] for p in threadpoolctl.threadpool_info()}
    assert after == before


def test_a_thread_count_the_user_set_is_kept(monkeypatch):
    _unset_all(monkeypatch)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        seen = _pools_during_command(monkeypatch, ["version"])
    assert seen["blas"] == {2}


def test_the_replay_runs_as_it_is(monkeypatch):
    _unset_all(monkeypatch)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        seen = _pools_during_command(monkeypatch, ["replay", "--help"])
    assert seen["blas"] == {2}


def test_the_console_script_runs_the_command():
    env = {k: v for k, v in os.environ.items()
           if not any(k in names for names in cli.BLAS_THREAD_VARIABLES.values())}  # fmt: skip
    code = (
        "import sys; from fdcontrol.cli import console_main; "
        "sys.argv = ['fdcontrol', 'version']; sys.exit(console_main())"
    )
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=False)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"fdcontrol {fdcontrol.__version__}"
