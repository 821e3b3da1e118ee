"""The usable CPUs (fdcontrol._cpus.usable_cpus): the process's affinity mask, not the
machine's CPU count, in the helper and in the worker-count defaults that use it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fdcontrol import _cpus
from fdcontrol._cpus import usable_cpus
from fdcontrol_railway import detection_range, fleet_sim
from fdcontrol_railway.studies import isolation


def test_the_affinity_mask_counts_not_the_machine(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 64)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {1, 5, 7}, raising=False)
    assert usable_cpus() == 3
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {2}, raising=False)
    assert usable_cpus() == 1


def test_without_an_affinity_the_cpu_count(monkeypatch):
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 5)
    assert usable_cpus() == 5
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # undeterminable
    assert usable_cpus() == 1

    def refused(pid):
        raise OSError("no affinity here")

    monkeypatch.setattr(os, "sched_getaffinity", refused, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert usable_cpus() == 6


def test_the_worker_defaults_follow_the_affinity(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 64)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    assert fleet_sim.FleetSpec().workers == 3
    assert detection_range.Runs().workers == 3
    assert isolation.workers_default() == 3


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity here")
def test_a_process_pinned_to_one_cpu_uses_one():
    cpu = min(os.sched_getaffinity(0))
    code = f"import runpy; print(runpy.run_path({_cpus.__file__!r})['usable_cpus']())"
    done = subprocess.run(
        [sys.executable, "-c", code],
        preexec_fn=lambda: os.sched_setaffinity(0, {cpu}),  # as `taskset -c CPU`
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.strip() == "1"
