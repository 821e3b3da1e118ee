"""Both replay front ends (``fdcontrol-replay`` and ``fdcontrol replay``) on live streams and
unwritable messages (issue 30, items 5-7): a signal stops a replay that waits (an idle input
pipe, a controller file awaited on stdin, a full output pipe) and a signal as the input ends is
an interruption, the rows written those of an uninterrupted replay; a stderr that cannot be
written (full, or a pipe without a reader) changes nothing but the messages; a non-UTF-8
argument is a clean error. The two front ends give the same status and bytes; the one
difference, a directory as stdin (CPython refuses to start), is pinned as documented."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from fdcontrol.controller_file import CusumSettings, save_controller
from random_systems import random_controller

PYTHON_REPLAY = [sys.executable, "-m", "fdcontrol.cli", "replay"]
#: How long a stopped replay may take to exit, seconds (the wait slices are 100 ms, the write
#: grace 1 s; the rest is a loaded machine's margin).
EXIT_WITHIN = 15


def _rows(count: int, start: int = 0) -> str:
    return "".join(f"{k * 0.01!r},{(k % 7) / 10!r},{k % 3}\n" for k in range(start, start + count))


@pytest.fixture
def files(tmp_path):
    save_controller(
        tmp_path / "ctl.json",
        random_controller(5, (3, 1, 2, 1), a_scale=0.3, shift=1.0),
        cusum=[CusumSettings()],
    )
    (tmp_path / "in.csv").write_text("t,y1,y2\n" + _rows(300))
    (tmp_path / "bad.csv").write_text("t,y1,y2\n" + _rows(5) + "0.05,x,1\n")
    return tmp_path


@pytest.fixture(params=["binary", "python"])
def replay(request, replay_binary) -> list[str]:
    return [str(replay_binary)] if request.param == "binary" else PYTHON_REPLAY


def _wait(child: subprocess.Popen, what: str) -> int:
    try:
        return child.wait(timeout=EXIT_WITHIN)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
        pytest.fail(f"the replay ignored the signal while {what} ({EXIT_WITHIN} s later)")


def _wait_for_handler(child: subprocess.Popen, sig: signal.Signals) -> None:
    """Waits until ``child`` catches ``sig`` (its bit in ``SigCgt`` of /proc/PID/status): the
    replay has installed its handlers (Python's start-up can take seconds on a loaded machine,
    and a signal before that would kill it by default, not test the replay)."""
    deadline = time.monotonic() + 60
    while True:
        assert child.poll() is None, child.stderr.read()
        assert time.monotonic() < deadline, "the replay's handler not installed after 60 s"
        with open(f"/proc/{child.pid}/status") as status:
            fields = dict(line.split(":", 1) for line in status if ":" in line)
        if int(fields["SigCgt"].strip(), 16) >> (sig - 1) & 1:
            return
        time.sleep(0.02)


def _wait_for(path, child: subprocess.Popen) -> None:
    deadline = time.monotonic() + 60
    while not path.exists():
        assert child.poll() is None, child.stderr.read()
        assert time.monotonic() < deadline, f"{path} not created after 60 s"
        time.sleep(0.02)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_replay_waiting_on_an_idle_input(files, replay, replay_binary, sig):
    out = files / "out.csv"
    cmd = [*replay, "-c", "ctl.json", "-i", "-", "-o", "out.csv", "-q"]
    child = subprocess.Popen(cmd, cwd=files, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdin.write(("t,y1,y2\n" + _rows(120)).encode())
    child.stdin.flush()  # and the pipe stays open: a live stream with nothing more to say
    _wait_for(out, child)
    time.sleep(0.5)
    child.send_signal(sig)
    code = _wait(child, "waiting for input")
    child.stdin.close()
    stderr = child.stderr.read().decode()
    assert code == 128 + sig, stderr
    assert "Traceback" not in stderr
    assert stderr == (
        f"error: interrupted by {sig.name}: 120 rows replayed, every one of them written to "
        "out.csv\n"
    )
    assert len(out.read_text().splitlines()) == 121
    # the rows written are those of an uninterrupted replay of the same 120 rows, byte for byte
    (files / "first.csv").write_text("t,y1,y2\n" + _rows(120))
    whole = [str(replay_binary), "-c", "ctl.json", "-i", "first.csv", "-o", "whole.csv", "-q"]
    subprocess.run(whole, cwd=files, check=True, timeout=120)
    assert out.read_bytes() == (files / "whole.csv").read_bytes()


def test_a_signal_as_the_input_ends_is_an_interruption(files, replay):
    """Ctrl-C on ``cat data.csv | fdcontrol-replay``: the replay sees the signal and the end of
    its input together; the end must not turn the interruption into a success."""
    out = files / "out.csv"
    cmd = [*replay, "-c", "ctl.json", "-i", "-", "-o", "out.csv", "-q"]
    child = subprocess.Popen(cmd, cwd=files, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdin.write(("t,y1,y2\n" + _rows(50)).encode())
    child.stdin.flush()
    _wait_for(out, child)
    time.sleep(0.3)
    child.send_signal(signal.SIGINT)
    child.stdin.close()
    code = _wait(child, "its input ended")
    stderr = child.stderr.read().decode()
    assert code == 130, stderr
    assert stderr.startswith("error: interrupted by SIGINT: 50 rows replayed"), stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr


def test_a_signal_stops_a_replay_waiting_for_its_controller_file(files, replay):
    cmd = [*replay, "-c", "-", "-i", "in.csv", "-o", "out.csv"]
    child = subprocess.Popen(cmd, cwd=files, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_handler(child, signal.SIGTERM)
    time.sleep(0.3)
    child.send_signal(signal.SIGTERM)
    code = _wait(child, "waiting for the controller file")
    child.stdin.close()
    stderr = child.stderr.read().decode()
    assert code == 143, stderr
    assert stderr == (
        "error: interrupted by SIGTERM before the first row was replayed [no output written]\n"
    )
    assert not (files / "out.csv").exists()


def test_a_signal_stops_a_replay_blocked_on_a_full_output_pipe(files, replay):
    (files / "long.csv").write_text("t,y1,y2\n" + _rows(200_000))
    read_end, write_end = os.pipe()  # nobody reads: the pipe fills and the writes block
    cmd = [*replay, "-c", "ctl.json", "-i", "long.csv", "-q"]
    child = subprocess.Popen(cmd, cwd=files, stdout=write_end, stderr=subprocess.PIPE)
    os.close(write_end)
    _wait_for_handler(child, signal.SIGTERM)
    time.sleep(1.5)
    assert child.poll() is None, "the replay ended although nobody read its output"
    child.send_signal(signal.SIGTERM)
    code = _wait(child, "writing to a full pipe")
    os.close(read_end)
    stderr = child.stderr.read().decode()
    assert code == 143, stderr
    assert stderr.startswith("error: interrupted by SIGTERM: "), stderr
    assert "the output may hold fewer" in stderr, stderr


def _outcome(command: list[str], cwd, **streams) -> tuple[int, bytes | None]:
    done = subprocess.run(command, cwd=cwd, timeout=120, **streams)
    out = cwd / "out.csv"
    written = out.read_bytes() if out.exists() else None
    out.unlink(missing_ok=True)
    return done.returncode, written


@pytest.mark.parametrize("source", ["in.csv", "bad.csv"])
def test_an_unwritable_stderr_changes_nothing_but_the_messages(files, replay_binary, source):
    """``2>/dev/full``: the status and the output are those of a writable stderr (it aborted
    with SIGABRT before, leaving no output)."""
    args = ["-c", "ctl.json", "-i", source, "-o", "out.csv"]
    results = []
    for command in ([str(replay_binary), *args], [*PYTHON_REPLAY, *args]):
        normal = _outcome(command, files, stderr=subprocess.DEVNULL)
        with open("/dev/full", "w") as full:
            results.append(_outcome(command, files, stderr=full))
        assert results[-1] == normal
    assert results[0] == results[1]
    code, written = results[0]
    assert code == (0 if source == "in.csv" else 2)
    assert written is not None and written.count(b"\n") == (301 if source == "in.csv" else 6)


def test_a_stderr_whose_reader_goes_away_changes_nothing(files, replay_binary):
    """``2>&1 | head -1``: every row written, the status that of the replay (134 before)."""
    statuses = []
    for command in ([str(replay_binary)], PYTHON_REPLAY):
        script = 'set -o pipefail; "$@" -c ctl.json -i in.csv -o out.csv 2>&1 | head -n 1'
        shell = ["bash", "-c", script, "bash", *command]
        done = subprocess.run(shell, cwd=files, capture_output=True, timeout=120)
        statuses.append(done.returncode)
        assert done.stdout.startswith(b"fdcontrol-replay: 300 rows from in.csv"), done.stdout
        assert len((files / "out.csv").read_text().splitlines()) == 301
    assert statuses == [0, 0]


@pytest.mark.parametrize("source", ["in.csv", "bad.csv"])
def test_a_stderr_whose_reader_is_already_gone_changes_nothing(files, replay_binary, source):
    """A stderr pipe with no reader left (every message write fails with EPIPE): the status and
    the output are those of a writable stderr, in both front ends (the binary aborted, status
    134, and ``fdcontrol replay`` ended with status 1)."""
    args = ["-c", "ctl.json", "-i", source, "-o", "out.csv"]
    results = []
    for command in ([str(replay_binary), *args], [*PYTHON_REPLAY, *args]):
        normal = _outcome(command, files, stderr=subprocess.DEVNULL)
        read_end, write_end = os.pipe()
        os.close(read_end)
        try:
            results.append(_outcome(command, files, stderr=write_end))
        finally:
            os.close(write_end)
        assert results[-1] == normal
    assert results[0] == results[1]
    assert results[0][0] == (0 if source == "in.csv" else 2)


def test_a_directory_as_stdin_is_the_one_documented_difference(files, replay_binary):
    """``< /`` (docs/replay.md): the binary reads stdin only if asked to, and then reports the
    directory (status 1); CPython refuses to start with a directory as stdin, in
    ``init_sys_streams``, before any code of ``fdcontrol replay`` (or a ``site`` hook) runs, so
    the Python front end ends with the interpreter's fatal error, status 1, either way. When
    CPython accepts such a stdin this test fails, and the page must say so."""
    args = ["-c", "ctl.json", "-i", "in.csv", "-o", "out.csv"]
    normal = _outcome([str(replay_binary), *args], files)
    root = os.open("/", os.O_RDONLY)  # a directory (Python's open() refuses one)
    try:
        binary = _outcome([str(replay_binary), *args], files, stdin=root)
        assert binary == normal and binary[0] == 0
        asked = subprocess.run(
            [str(replay_binary), "-c", "ctl.json", "-i", "-"],
            cwd=files,
            stdin=root,
            capture_output=True,
            timeout=120,
        )
        assert (asked.returncode, asked.stdout) == (1, b"")
        assert asked.stderr == b"error: reading <stdin>: Is a directory (os error 21)\n"
        for python_args in (args, ["-c", "ctl.json", "-i", "-"]):
            python = subprocess.run(
                [*PYTHON_REPLAY, *python_args],
                cwd=files,
                stdin=root,
                capture_output=True,
                timeout=120,
            )
            assert (python.returncode, python.stdout) == (1, b"")
            assert python.stderr.startswith(
                b"Fatal Python error: init_sys_streams: <stdin> is a directory, cannot continue\n"
            ), python.stderr
            assert b"<no Python frame>" in python.stderr  # no code of ours had run
    finally:
        os.close(root)
    assert not (files / "out.csv").exists()


def test_a_non_utf8_argument_is_the_same_clean_error(files, replay_binary):
    args = [b"-c", b"ctl\xff.json", b"-i", b"in.csv"]
    binary = subprocess.run([str(replay_binary), *args], cwd=files, capture_output=True)
    python = subprocess.run([*PYTHON_REPLAY, *args], cwd=files, capture_output=True)
    assert (python.returncode, python.stdout, python.stderr) == (
        binary.returncode,
        binary.stdout,
        binary.stderr,
    )
    assert binary.returncode == 2
    assert binary.stderr.startswith(b"error: ") and b"Traceback" not in python.stderr
