"""The spec's tuning worker processes (fdcontrol.spec_tuning.tuned_points): a hung worker
is killed at the ``[tune]`` timeout, a failing one's traceback reaches the SpecError."""

from __future__ import annotations

import pickle
import signal
import subprocess
import time

import pytest

from fdcontrol import spec_tuning
from fdcontrol.spec_file import SpecError, load_spec
from fdcontrol.spec_tuning import tuned_points

SPEC = """
name = "springs"
[plant]
builder = "spec_builders:{builder}"
{arguments}
[operating]
parameter = "stiffness"
breakpoints = [4.0, 9.0]
[tune]
spread = 1.0
iterations = 2
timeout = {timeout}
[weights]
u = 0.1
noise = [0.05, 0.05]
[[goals]]
kind = "poles"
alpha = 0.0
"""


def _spec(tmp_path, builder: str, timeout: float = 3600.0, arguments: str = ""):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(builder=builder, timeout=timeout, arguments=arguments))
    return load_spec(path)


@pytest.fixture
def workers(monkeypatch) -> list[subprocess.Popen]:
    """Every process ``subprocess.Popen`` starts during the test."""
    started: list[subprocess.Popen] = []

    class Recorded(subprocess.Popen):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            started.append(self)

    monkeypatch.setattr(subprocess, "Popen", Recorded)
    return started


def test_a_hung_worker_is_killed_at_the_timeout_naming_the_breakpoint(tmp_path, workers):
    spec = _spec(tmp_path, "sleepy_spring", timeout=2)
    with pytest.raises(
        SpecError, match=r"breakpoint 4 took longer than the \[tune\] `timeout` of 2 s"
    ):
        tuned_points(spec, (4.0,), workers=1)
    assert len(workers) == 1
    assert workers[0].returncode is not None and workers[0].returncode < 0  # killed


def test_a_hung_worker_writes_its_stack_before_it_is_killed(tmp_path):
    ready = tmp_path / "ready"
    spec = _spec(tmp_path, "sleepy_spring", arguments=f"[plant.arguments]\nready = '{ready}'")
    with spec_tuning._start_worker() as worker:
        deadline = time.monotonic() + 300.0  # the worker's start on a loaded machine
        try:
            worker.communicate(pickle.dumps((spec, 4.0)), timeout=0.2)
        except subprocess.TimeoutExpired:
            pass
        while not ready.exists() and time.monotonic() < deadline:  # in the builder's sleep
            try:
                worker.communicate(timeout=0.2)
            except subprocess.TimeoutExpired:
                pass
        assert ready.exists(), "the worker never reached the builder"
        stack = spec_tuning._stop(worker).decode()
    assert "in sleepy_spring" in stack and "in tuned_matrices" in stack, stack
    assert worker.returncode == -signal.SIGKILL


def test_a_failing_worker_gives_its_traceback(tmp_path):
    with pytest.raises(SpecError) as raised:
        tuned_points(_spec(tmp_path, "broken_spring"), (4.0,), workers=1)
    message = str(raised.value)
    assert "breakpoint 4 failed in its worker process (exit status 1)" in message
    assert "Traceback (most recent call last)" in message
    assert "in broken_spring" in message and "in _break" in message
    assert message.endswith("RuntimeError: the spring broke at stiffness 4")


def test_the_quoted_standard_error_is_the_last_traceback_or_the_last_lines():
    lines = [f"line {i}" for i in range(50)]
    tail = spec_tuning._tail("\n".join(lines).encode() + b"\n\n").splitlines()
    assert tail == lines[-spec_tuning.STDERR_LINES :]
    trace = ["Traceback (most recent call last):", *lines, "ValueError: x"]
    chained = ["Traceback (most recent call last):", "  first", "KeyError: 1", "", *trace]
    assert spec_tuning._tail("\n".join(["noise", *chained]).encode()).splitlines() == trace
    long = ["Traceback (most recent call last):", *(lines * 10)]
    assert (
        spec_tuning._tail("\n".join(long).encode()).splitlines()
        == long[-spec_tuning.TRACEBACK_LINES :]
    )
    assert spec_tuning._tail(b"") == "(nothing)"
