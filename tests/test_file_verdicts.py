"""One reader: Python's ``load_controller`` and ``fdcontrol-replay`` judge a file alike.

Each malformed file is refused by both with the same message after the source prefix (the
binary prints ``error: {path}: ...`` and exits 2); a valid one is accepted by both, and the
binary's normalised dump of it is the file Python wrote.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fdcontrol import _core
from fdcontrol.controller_file import (
    MAX_PROVENANCE_DEPTH,
    CusumSettings,
    load_controller,
    save_controller,
)
from fdcontrol.errors import ControllerFileError
from random_systems import random_controller


@pytest.fixture
def good_file(tmp_path):
    return save_controller(
        tmp_path / "good.json",
        random_controller(11, (2, 1, 2, 1)),
        discrete_dt=0.01,
        cusum=[CusumSettings()],
        provenance={"plant": "test"},
    )


def _edit(change):
    def make(good: dict) -> bytes:
        doc = json.loads(json.dumps(good))
        change(doc)
        return json.dumps(doc, indent=1).encode()

    return make


def _text(transform):
    def make(good: dict) -> bytes:
        return transform(json.dumps(good, indent=1)).encode()

    return make


def _set(path: str, value):
    def change(doc):
        *parents, last = path.split("/")
        target = doc
        for key in parents:
            target = target[int(key)] if key.isdigit() else target[key]
        if value is _DELETE:
            del target[int(last) if last.isdigit() else last]
        else:
            target[int(last) if last.isdigit() else last] = value

    return change


_DELETE = object()

MALFORMED = {
    "truncated": _text(lambda t: t[: len(t) // 2]),
    "nan": _text(lambda t: t.replace('"dt": 0.01', '"dt": NaN')),
    "not utf-8": lambda good: json.dumps(good).encode().replace(b"test", b"t\xffst"),
    "top level array": lambda good: b"[1, 2]",
    "other format": _edit(_set("format", "other")),
    "other version": _edit(_set("version", 3)),
    "unknown key": _edit(_set("colour", "red")),
    "missing signals": _edit(_set("signals", _DELETE)),
    "repeated key": _text(lambda t: t.replace('"version": 1', '"version": 1, "version": 1')),
    "repeated provenance key": _text(lambda t: t.replace('"plant": "test"', '"p": 1, "p": 2')),
    "short data": _edit(_set("continuous/b_y/data", [1.0, 2.0, 3.0])),
    "string entry": _edit(_set("continuous/c/data/0", "1")),
    "bad shape": _edit(_set("discrete/c_r", {"shape": [1, 3], "data": [1.0, 2.0, 3.0]})),
    "zero dt": _edit(_set("discrete/dt", 0)),
    "unknown method": _edit(_set("discrete/method", "tustin")),
    "too few signals": _edit(_set("signals/y", [{"name": "y1", "unit": ""}])),
    "repeated signal name": _edit(_set("signals/r/0/name", "y1")),
    "comma in a name": _edit(_set("signals/u/0/name", "a,b")),
    "zero sigma": _edit(_set("cusum/0/sigma", 0.0)),
    "integer reset": _edit(_set("cusum/0/reset", 1)),
    "missing k": _edit(_set("cusum/0/k", _DELETE)),
    "no form": lambda good: _edit(_set("discrete", _DELETE))(
        json.loads(_edit(_set("continuous", _DELETE))(good))
    ),
    "overflowing step matrix": _edit(
        lambda doc: [_set(f"discrete/{m}/data/0", 1e300)(doc) for m in ("b_u", "c")]
    ),
}


def _without_measurements(doc: dict) -> None:
    """ny = 0: no `y` signals, and the matrices that multiply `y` with no columns."""
    doc["signals"]["y"] = []
    for form in ("continuous", "discrete"):
        for name in ("b_y", "d", "d_ry"):
            rows = doc[form][name]["shape"][0]
            doc[form][name] = {"shape": [rows, 0], "data": []}


def _provenance(value: str):
    return _text(lambda t: t.replace('"plant": "test"', f'"plant": {value}'))


# The cases of issue 19 where the two readers disagreed, and the nesting limit.
MALFORMED |= {
    "400-digit integer": _provenance("9" * 400),
    "400-digit shape": _edit(_set("continuous/a/shape/0", 10**400)),
    "1000-deep nesting": _provenance("[" * 1000 + "]" * 1000),
    "provenance 1e400": _provenance("1e400"),
    "no measurements": _edit(_without_measurements),
    "provenance over the nesting limit": _provenance(
        "[" * MAX_PROVENANCE_DEPTH + '"x"' + "]" * MAX_PROVENANCE_DEPTH
    ),
    "over the size budget": lambda good: (
        json.dumps(good).encode() + b" " * _core.MAX_CONTROLLER_FILE_BYTES
    ),
}


def _replay_verdict(binary, path) -> tuple[int, str]:
    out = subprocess.run(
        [binary, "--controller", path, "--dump-controller", "-"], capture_output=True, text=True
    )
    return out.returncode, out.stderr if out.returncode else out.stdout


@pytest.mark.parametrize("case", list(MALFORMED), ids=list(MALFORMED))
def test_python_and_the_binary_refuse_a_malformed_file_with_the_same_message(
    case, good_file, tmp_path, replay_binary
):
    path = tmp_path / "bad.json"
    path.write_bytes(MALFORMED[case](json.loads(good_file.read_text())))
    with pytest.raises(ControllerFileError) as info:
        load_controller(path)
    python = str(info.value)
    code, stderr = _replay_verdict(replay_binary, path)
    assert code == 2, stderr
    prefix = f"{path}: "
    assert python.startswith(prefix)
    assert stderr.startswith(f"error: {prefix}"), stderr
    assert stderr.rstrip("\n").removeprefix(f"error: {prefix}") == python.removeprefix(prefix)


def test_python_and_the_binary_accept_a_valid_file_alike(good_file, replay_binary):
    f = load_controller(good_file)
    assert f.dims == (2, 1, 2, 1)
    code, dumped = _replay_verdict(replay_binary, good_file)
    assert code == 0
    assert dumped == good_file.read_text(encoding="utf-8")


def _nested(depth: int):
    """A provenance value that makes the provenance ``depth`` levels deep (itself level 1)."""
    value = "x"
    for _ in range(depth - 1):
        value = [value]
    return value


def test_the_writer_writes_the_deepest_provenance_the_readers_read(tmp_path, replay_binary):
    path = save_controller(
        tmp_path / "deep.json",
        random_controller(11, (2, 1, 2, 1)),
        provenance={"deep": _nested(MAX_PROVENANCE_DEPTH)},
    )
    assert load_controller(path).provenance["deep"] == _nested(MAX_PROVENANCE_DEPTH)
    code, dumped = _replay_verdict(replay_binary, path)
    assert code == 0, dumped
    assert dumped == path.read_text(encoding="utf-8")
    with pytest.raises(ControllerFileError, match=f"deeper than {MAX_PROVENANCE_DEPTH} levels"):
        save_controller(
            tmp_path / "deeper.json",
            random_controller(11, (2, 1, 2, 1)),
            provenance={"deep": _nested(MAX_PROVENANCE_DEPTH + 1)},
        )
    assert not (tmp_path / "deeper.json").exists()


CORPUS = Path(__file__).resolve().parent.parent / "crates" / "fdcontrol-file" / "tests" / "corpus"
CORPUS_FILES = sorted(CORPUS.glob("*/*.json"))


def _python_verdict(path) -> tuple[bool, str]:
    """(accepted, the message after the source prefix, or the normalised text)."""
    try:
        load_controller(path)
    except ControllerFileError as exc:
        return False, str(exc).removeprefix(f"{path}: ")
    return True, ""


def _binary_verdict(binary, path) -> tuple[bool, str]:
    code, text = _replay_verdict(binary, path)
    assert code in (0, 2), text
    if code == 0:
        return True, ""
    assert text.startswith(f"error: {path}: ") and text.endswith("\n"), text
    return False, text.removeprefix(f"error: {path}: ").removesuffix("\n")


@pytest.mark.parametrize(
    "path", CORPUS_FILES, ids=[f"{p.parent.name}/{p.name}" for p in CORPUS_FILES]
)
def test_the_corpus_gets_the_same_verdict_and_message_from_python_and_the_binary(
    path, replay_binary
):
    python = _python_verdict(path)
    assert python == _binary_verdict(replay_binary, path)
    assert python[0] == (path.parent.name == "accept"), python[1]


_TOKENS = ["1e400", "-0", "18446744073709551616", "[[", "]", "{}", "null", '"', ",", "NaN"]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    pick=st.integers(0, len(CORPUS_FILES) - 1),
    edits=st.lists(
        st.tuples(
            st.sampled_from(["replace", "delete", "insert", "cut"]),
            st.floats(0, 1),
            st.integers(0, 255),
            st.sampled_from(_TOKENS),
        ),
        min_size=1,
        max_size=5,
    ),
)
def test_python_and_the_binary_agree_on_mutated_files(pick, edits, tmp_path, replay_binary):
    data = bytearray(CORPUS_FILES[pick].read_bytes())
    for kind, where, byte, token in edits:
        at = min(int(where * len(data)), max(len(data) - 1, 0))
        if kind == "replace" and data:
            data[at] = byte
        elif kind == "delete":
            del data[at : at + 1 + byte % 16]
        elif kind == "insert":
            data[at:at] = token.encode()
        else:
            del data[at:]
    path = tmp_path / "mutated.json"
    path.write_bytes(bytes(data))
    assert _python_verdict(path) == _binary_verdict(replay_binary, path)
