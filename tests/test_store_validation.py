"""Every line of a result store is validated (issue 30, item 4): a line of the right shape but
the wrong types, a NaN or negative norm, or a byte that is not UTF-8 is skipped with a
StoreWarning naming the line, and its task runs again; the sensor study never uses or crashes
on such a line."""

from __future__ import annotations

import json
import operator

import pytest

from fdcontrol.errors import StoreWarning
from fdcontrol.sweep import ResultStore, SweepTask, run_sweep
from fdcontrol_railway.studies.sensor_study import check_design_summary, run_study
from fdcontrol_railway.studies.sensor_study_report import write_study
from test_study import SMALL, _comparable

TASKS = [SweepTask(args=(a, 4.0), label={"a": a}) for a in (1.0, 2.0, 3.0)]


def _store_lines(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _write(path, records, raw_tail: bytes = b"") -> None:
    path.write_bytes(b"".join(json.dumps(r).encode() + b"\n" for r in records) + raw_tail)


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"ok": "false"}, "'ok' must be true or false, got str 'false'"),
        ({"ok": 1}, "'ok' must be true or false"),
        ({"seconds": "0.1"}, "'seconds' must be a number"),
        ({"seconds": -1.0}, "'seconds' must be finite and >= 0"),
        ({"seconds": float("nan")}, "'seconds' must be finite and >= 0"),
        ({"label": ["a", 1]}, "'label' must be an object"),
        ({"key": 7}, "'key' must be a non-empty string"),
        ({"format": True}, "format True is not this store's 1"),
        ({"error": "boom"}, "'error' must be null for a finished task"),
    ],
)
def test_a_line_of_the_wrong_types_is_skipped_and_rerun(tmp_path, change, problem):
    path = tmp_path / "r.jsonl"
    run_sweep(operator.truediv, TASKS, store=path, scheduler="serial")
    records = _store_lines(path)
    records[1].update(change)
    _write(path, records)
    with pytest.warns(StoreWarning, match=rf"line 2: {problem}"):
        results = run_sweep(operator.truediv, TASKS, store=path, scheduler="serial")
    assert [r.cached for r in results] == [True, False, True]
    assert [r.value for r in results] == [0.25, 0.5, 0.75]


def test_a_byte_that_is_not_utf8_is_skipped_not_a_crash(tmp_path):
    path = tmp_path / "r.jsonl"
    run_sweep(operator.truediv, TASKS[:2], store=path, scheduler="serial")
    with path.open("ab") as fh:
        fh.write(b'{"format": 1, "key": "\xff\xfe"}\n')
    store = ResultStore(path)
    with pytest.warns(StoreWarning, match=r"line 3: not UTF-8 \(byte 0xff at column 23\)"):
        assert len(store.load()) == 2
    assert store.skipped_lines == 1 and store.problems == [
        "line 3: not UTF-8 (byte 0xff at column 23)"
    ]


def test_a_failed_task_with_a_value_is_not_reused(tmp_path):
    path = tmp_path / "r.jsonl"
    tasks = [SweepTask(args=(1.0, 0.0))]
    run_sweep(operator.truediv, tasks, store=path, scheduler="serial")
    (record,) = _store_lines(path)
    assert record["ok"] is False
    _write(path, [{**record, "value": 3.0}])
    with pytest.warns(StoreWarning, match="'value' of a failed task must be null"):
        assert ResultStore(path).load() == {}


def test_a_superseded_bad_line_is_not_reported_again(tmp_path, recwarn):
    path = tmp_path / "r.jsonl"
    run_sweep(operator.truediv, TASKS, store=path, scheduler="serial")
    records = _store_lines(path)
    _write(path, [{**records[0], "ok": "yes"}, *records])  # bad, then the good line
    store = ResultStore(path)
    assert len(store.load()) == 3 and store.skipped_lines == 1
    assert not [w for w in recwarn if issubclass(w.category, StoreWarning)]


def test_the_value_check_refuses_a_summary_of_the_wrong_shape(tmp_path):
    path = tmp_path / "r.jsonl"
    run_sweep(operator.truediv, TASKS, store=path, scheduler="serial")
    store = ResultStore(path, check_value=lambda v: None if isinstance(v, float) else "no")
    records = _store_lines(path)
    _write(path, [records[0], {**records[1], "value": "garbage"}, records[2]])
    with pytest.warns(StoreWarning, match="line 2: 'value': no"):
        assert sorted(r.value for r in store.load().values()) == [0.25, 0.75]


# ------------------------------------------------------------------- the sensor study


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The SMALL study run once into a directory, and its rows."""
    out = tmp_path_factory.mktemp("study")
    return out, run_study(SMALL, out, scheduler="serial")


def _design_lines(out) -> list[dict]:
    return [r for r in _store_lines(out / "results.jsonl") if r["ok"]]


CORRUPTIONS = [
    ("value garbage", lambda r: r.update(value="garbage"), "the design summary must be an"),
    ("ok as a string", lambda r: r.update(ok="false"), "'ok' must be true or false"),
    ("number as a string", lambda r: r["value"].update(gamma="0.3"), "'gamma' must be a number"),
    (
        "NaN gamma_verified",
        lambda r: r["value"].update(gamma_verified=float("nan")),
        "'gamma_verified' must be finite and >= 0, got nan",
    ),
    ("negative norm", lambda r: r["value"].update(hinf_e=-0.5), "'hinf_e' must be finite"),
    ("certified as a string", lambda r: r["value"].update(certified="true"), "'certified'"),
    (
        "ride rms as strings",
        lambda r: r["value"]["ride"].update(rms_z=["0.1"]),
        r"'ride.rms_z\[0\]' must be a number",
    ),
    ("ride missing", lambda r: r["value"].pop("ride"), "'ride' must be an object"),
]


@pytest.mark.parametrize(
    ("what", "corrupt", "problem"), CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS]
)
def test_a_corrupted_study_line_is_designed_again(study, tmp_path, what, corrupt, problem):
    out, first = study
    records = _store_lines(out / "results.jsonl")
    target = next(i for i, r in enumerate(records) if r["ok"])
    corrupt(records[target])
    _write(tmp_path / "results.jsonl", records)
    with pytest.warns(StoreWarning, match=f"line {target + 1}: .*{problem}"):
        rows = run_study(SMALL, tmp_path, scheduler="serial")
    assert sum(not r.result.cached for r in rows if r.result) == 1  # that design ran again
    assert _comparable(rows) == _comparable(first)
    write_study(tmp_path, SMALL, rows)  # and the report reads it


def test_a_non_utf8_byte_in_the_study_store_is_skipped(study, tmp_path):
    out, first = study
    raw = (out / "results.jsonl").read_bytes()
    (tmp_path / "results.jsonl").write_bytes(raw.replace(b'"method": "', b'"method": "\xe9', 1))
    with pytest.warns(StoreWarning, match="not UTF-8"):
        rows = run_study(SMALL, tmp_path, scheduler="serial")
    assert _comparable(rows) == _comparable(first)


def test_every_summary_of_a_real_design_passes_the_check(study):
    out, _ = study
    for record in _design_lines(out):
        assert check_design_summary(record["value"]) is None
    summary = _design_lines(out)[0]["value"]
    assert check_design_summary({**summary, "gamma": 0.0}) == "'gamma' must be > 0, got 0.0"
    uncertified = {**summary, "certified": False, "gamma_verified": float("inf")}
    assert check_design_summary(uncertified) is None  # an unstable loop's norm is inf
    assert "finite" in check_design_summary({**summary, "gamma_verified": float("inf")})
