"""``fdcontrol replay`` is ``fdcontrol-replay`` (issue 18): the same Rust library, so the same
stdout, stderr, output files and exit statuses on the same command line, bad inputs
included; a reader that goes away ends both quietly with status 0; SIGINT stops the Python
entry between two rows with every replayed row written (status 130)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from fdcontrol.controller_file import CusumSettings, save_controller
from random_systems import random_controller
from schedule_reference import scheduled

PYTHON_REPLAY = [sys.executable, "-m", "fdcontrol.cli", "replay"]


def _rows(count: int, start: int = 0) -> str:
    lines = (f"{k * 0.01!r},{math.sin(k / 7)!r},{k % 5}\n" for k in range(start, start + count))
    return "".join(lines)


@pytest.fixture
def files(tmp_path):
    ctl = save_controller(
        tmp_path / "ctl.json",
        # |poles| < 5 rad/s: no sample-time warning at dt = 0.01 s.
        random_controller(5, (3, 1, 2, 1), a_scale=0.3, shift=1.0),
        cusum=[CusumSettings()],
    )
    (tmp_path / "in.csv").write_text("t,y1,y2\n" + _rows(500))
    (tmp_path / "bad_row.csv").write_text("t,y1,y2\n" + _rows(20) + "0.2,x,1\n" + _rows(5, 21))
    (tmp_path / "cut.csv").write_text("t,y1,y2\n" + _rows(20) + "0.2,0.5,")
    noted = "".join(line + ",1\n" for line in _rows(20).splitlines())
    (tmp_path / "cut_unread.csv").write_text("t,y1,y2,note\n" + noted + "0.2,0.5,1,")
    (tmp_path / "no_newline.csv").write_text("t,y1,y2\n" + _rows(20).rstrip("\n"))
    (tmp_path / "no_column.csv").write_text("t,y1,acc\n" + _rows(3))
    sched = scheduled((0.0, 0.5), dims=(3, 1, 2, 1), parameter="load", signal="load")
    save_controller(tmp_path / "sched.json", sched, cusum=[CusumSettings()])
    loads = "".join(f"{line},{k % 7 / 10!r}\n" for k, line in enumerate(_rows(60).splitlines()))
    (tmp_path / "loads.csv").write_text("t,y1,y2,load\n" + loads)
    (tmp_path / "bad_load.csv").write_text("t,y1,y2,load\n" + loads.replace(",0.3\n", ",\n", 1))
    doc = json.loads(ctl.read_text())
    doc["signals"]["u"][0]["name"] = "y1"
    (tmp_path / "bad_ctl.json").write_text(json.dumps(doc))
    (tmp_path / "not_utf8.json").write_bytes(ctl.read_bytes().replace(b'"u1"', b'"u\xff"'))
    (tmp_path / "a directory").mkdir()
    (tmp_path / "données.csv").write_text("t,y1,y2\n" + _rows(30))
    return tmp_path


CASES = {
    "replay to stdout": ["-c", "ctl.json", "-i", "in.csv"],
    "controller from stdin": ["-c", "-", "-i", "in.csv", "-o", "out.csv"],
    "csv from stdin": ["-c", "ctl.json", "-i", "-"],
    "dump": ["-c", "ctl.json", "--dump-controller", "-"],
    "bad row": ["-c", "ctl.json", "-i", "bad_row.csv", "-o", "out.csv"],
    "cut last line": ["-c", "ctl.json", "-i", "cut.csv", "--on-bad-row", "hold"],
    "cut in an unread column": ["-c", "ctl.json", "-i", "cut_unread.csv", "-o", "out.csv"],
    "last line without newline": ["-c", "ctl.json", "-i", "no_newline.csv"],
    "strict eof": ["-c", "ctl.json", "-i", "no_newline.csv", "--strict-eof"],
    "missing column": ["-c", "ctl.json", "-i", "no_column.csv", "-o", "out.csv"],
    "bad controller": ["-c", "bad_ctl.json", "-i", "in.csv"],
    "not utf-8": ["-c", "not_utf8.json", "-i", "in.csv"],
    "output is the input": ["-c", "ctl.json", "-i", "in.csv", "-o", "in.csv"],
    "bad argument": ["-c", "ctl.json", "-i", "in.csv", "--dt", "-1"],
    "scheduled": ["-c", "sched.json", "-i", "loads.csv"],
    "scheduled, bad parameter held": [
        "-c",
        "sched.json",
        "-i",
        "bad_load.csv",
        "--on-bad-row",
        "hold",
    ],
    "scheduled, no parameter column": ["-c", "sched.json", "-i", "in.csv"],
    "help": ["--help"],
    "version": ["--version"],
    # paths (issue 30, item 7): each refused alike, status 1 (I/O) or 2 (an argument)
    "missing input": ["-c", "ctl.json", "-i", "missing.csv", "-o", "out.csv"],
    "missing controller": ["-c", "missing.json", "-i", "in.csv"],
    "input is a directory": ["-c", "ctl.json", "-i", "a directory", "-o", "out.csv"],
    "controller is a directory": ["-c", "a directory", "-i", "in.csv"],
    "output in a missing directory": ["-c", "ctl.json", "-i", "in.csv", "-o", "no/out.csv"],
    "output is a directory": ["-c", "ctl.json", "-i", "in.csv", "-o", "a directory"],
    "non-ASCII path": ["-c", "ctl.json", "-i", "données.csv", "-o", "out.csv"],
    "input path not utf-8": ["-c", "ctl.json", "-i", b"in\xff.csv", "-o", "out.csv"],
    "output path not utf-8": ["-c", "ctl.json", "-i", "in.csv", "-o", b"out\xff.csv"],
}
#: The status of each path case: 1 a file that cannot be read or written, 2 a bad argument.
PATH_STATUS = {
    "missing input": 1,
    "missing controller": 1,
    "input is a directory": 1,
    "controller is a directory": 1,
    "output in a missing directory": 1,
    "output is a directory": 1,
    "non-ASCII path": 0,
    "input path not utf-8": 2,
    "output path not utf-8": 2,
}


def _run(command: list[str | bytes], cwd, stdin: bytes) -> tuple[int, bytes, bytes, bytes | None]:
    out_file = cwd / "out.csv"
    out_file.unlink(missing_ok=True)
    done = subprocess.run(command, cwd=cwd, input=stdin, capture_output=True, timeout=120)
    written = out_file.read_bytes() if out_file.exists() else None
    return done.returncode, done.stdout, done.stderr, written


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_fdcontrol_replay_is_byte_identical_to_the_binary(case, files, replay_binary):
    args = CASES[case]
    stdin = b""
    if "-" in args:
        source = "ctl.json" if args[args.index("-") - 1] == "-c" else "in.csv"
        stdin = (files / source).read_bytes()
    binary = _run([str(replay_binary), *args], files, stdin)
    python = _run([*PYTHON_REPLAY, *args], files, stdin)
    if case == "help":  # the usage line names the front end (issue 30, item 16); all else equal
        usage = b"\nUsage: fdcontrol-replay [OPTIONS]"
        assert binary[1].count(usage) == 1
        named = binary[1].replace(usage, b"\nUsage: fdcontrol replay [OPTIONS]")
        binary = (binary[0], named, *binary[2:])
    assert python == binary
    assert binary[0] in (0, 1, 2)
    if case in ("replay to stdout", "csv from stdin", "dump", "help", "version"):
        assert binary[0] == 0 and binary[1]
    if case in PATH_STATUS:
        assert binary[0] == PATH_STATUS[case], binary[2]
        assert (binary[2].startswith(b"error: ") and binary[3] is None) == (binary[0] != 0)
    if case == "non-ASCII path":
        assert binary[3] is not None and binary[3].count(b"\n") == 31
    if case == "cut in an unread column":  # the empty field is in `note`, which no one reads
        assert binary[0] == 2 and b"column `note` (4): empty cell" in binary[2], binary[2]
        assert b"the input looks cut off" in binary[2]


def test_the_replay_help_fits_80_columns_and_names_the_front_end(replay_binary):
    # issue 30, item 16: 87 lines, 14 over 100 characters, and `fdcontrol-replay` in the
    # usage line of `fdcontrol replay --help`
    env = {**os.environ, "COLUMNS": "80"}
    for command, name in (([str(replay_binary)], b"fdcontrol-replay"), (PYTHON_REPLAY, None)):
        out = subprocess.run([*command, "--help"], capture_output=True, env=env, check=True).stdout
        lines = out.decode().splitlines()
        assert max(len(line) for line in lines) <= 80 and len(lines) <= 80
        usage = next(line for line in lines if line.startswith("Usage: "))
        assert usage.startswith("Usage: " + (name or b"fdcontrol replay").decode() + " [OPTIONS]")


def test_fdcontrol_help_is_plain_text(capsys):
    from fdcontrol.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for sphinx in (":class:", ":func:", ":mod:", "``", "imports running one way"):
        assert sphinx not in text
    assert "fdcontrol replay" in text and "H-infinity" in text


def _in_shell(shell: str, script: str, command: list[str], cwd) -> subprocess.CompletedProcess:
    """``command`` run as ``"$@"`` in ``script`` by ``shell``."""
    return subprocess.run([shell, "-c", script, shell, *command], cwd=cwd, capture_output=True)


def test_a_closed_standard_output_fails_alike(files, replay_binary):
    for command in ([str(replay_binary)], PYTHON_REPLAY):
        done = _in_shell("sh", 'exec "$@" >&-', [*command, "-c", "ctl.json", "-i", "in.csv"], files)
        assert done.returncode == 1, done.stderr
        assert done.stderr == (
            b"error: writing <stdout>: the standard output is closed; give --output FILE or "
            b"redirect it\n"
        )


def test_a_reader_that_goes_away_ends_both_quietly_with_status_0(files, replay_binary):
    (files / "long.csv").write_text("t,y1,y2\n" + _rows(60_000))
    for command in ([str(replay_binary)], PYTHON_REPLAY):
        script = 'set -o pipefail; "$@" | head -n 2'
        done = _in_shell("bash", script, [*command, "-c", "ctl.json", "-i", "long.csv"], files)
        assert done.returncode == 0, done.stderr
        assert done.stderr == b""
        assert len(done.stdout.splitlines()) == 2


def test_sigint_stops_the_python_entry_with_every_replayed_row_written(files):
    out = files / "out.csv"
    child = subprocess.Popen(
        [*PYTHON_REPLAY, "-c", "ctl.json", "-i", "-", "-o", "out.csv", "-q"],
        cwd=files,
        stdin=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    child.stdin.write(b"t,y1,y2\n")
    deadline = time.monotonic() + 60
    block = 0
    try:
        while not (out.exists() and out.stat().st_size > 0):
            assert time.monotonic() < deadline, "no output after 60 s"
            child.stdin.write(_rows(2000, block * 2000).encode())
            block += 1
        child.send_signal(signal.SIGINT)
        while True:
            child.stdin.write(_rows(2000, block * 2000).encode())
            block += 1
    except BrokenPipeError:
        pass
    code = child.wait(timeout=60)
    stderr = child.stderr.read().decode()
    assert code == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    (line,) = stderr.splitlines()
    prefix = "error: interrupted by SIGINT: "
    assert line.startswith(prefix), line
    replayed = int(line.removeprefix(prefix).split()[0])
    text = out.read_text()
    assert text.endswith("\n")
    rows = text.splitlines()[1:]
    assert len(rows) == replayed > 0
    times = [float(r.split(",")[0]) for r in rows]
    assert times == [k * 0.01 for k in range(replayed)]


def test_the_replay_releases_the_gil(files):
    """The replay blocks reading a pipe that only this thread fills: were the GIL held while
    it runs, this thread could not write, and the replay would never end."""
    import threading

    from fdcontrol import _core

    read_end, write_end = os.pipe()
    codes: list[int] = []
    argv = ["fdcontrol-replay", "-c", str(files / "ctl.json"), "-i", f"/dev/fd/{read_end}"]
    argv += ["-o", str(files / "out.csv"), "-q"]
    replay = threading.Thread(target=lambda: codes.append(_core.replay_main(argv)))
    replay.start()
    with os.fdopen(write_end, "w") as pipe:
        pipe.write("t,y1,y2\n" + _rows(100))
    replay.join(timeout=60)
    os.close(read_end)
    assert not replay.is_alive()
    assert codes == [0]
    assert len((files / "out.csv").read_text().splitlines()) == 101
