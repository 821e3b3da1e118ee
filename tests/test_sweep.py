"""The generic sweep (fdcontrol.sweep): content keys, the resumable store, failures
reported as results, and a real 2-worker Dask LocalCluster giving the serial table."""

from __future__ import annotations

import json
import math
import operator

import numpy as np
import pytest

from fdcontrol.errors import InputError, ParameterError, StoreWarning
from fdcontrol.sweep import (
    ResultStore,
    SweepTask,
    TaskResult,
    content_key,
    local_cluster,
    run_sweep,
    run_task,
)
from fdcontrol_railway.vehicle import VehicleParams, vehicle_plant


def _division_tasks():
    # operator.truediv is importable by the workers; 1/0 raises ZeroDivisionError
    pairs = [(1.0, 4.0), (3.0, 0.0), (2.0, 8.0), (5.0, 2.0)]
    return [SweepTask(args=p, label={"a": p[0], "b": p[1]}) for p in pairs]


def test_content_key_follows_content_not_identity():
    a = np.arange(6.0).reshape(2, 3)
    k = content_key(operator.add, (a, 1.0))
    assert k == content_key(operator.add, (a.copy(), 1.0))
    assert k != content_key(operator.add, (a.reshape(3, 2), 1.0))  # same bytes, other shape
    assert k != content_key(operator.add, (a, 1))  # int and float are different content
    assert k != content_key(operator.sub, (a, 1.0))
    b = a.copy()
    b[0, 0] = np.nextafter(0.0, 1.0)
    assert k != content_key(operator.add, (b, 1.0))


def test_content_key_of_plants_and_dataclasses():
    p = vehicle_plant()
    assert content_key(operator.add, (p,)) == content_key(operator.add, (vehicle_plant(),))
    heavier = vehicle_plant(VehicleParams(body_mass=38001.0))
    assert content_key(operator.add, (p,)) != content_key(operator.add, (heavier,))
    assert content_key(operator.add, (), {"x": 1, "y": 2}) == content_key(
        operator.add, (), {"y": 2, "x": 1}
    )


def test_content_key_refuses_what_it_cannot_key():
    with pytest.raises(InputError, match="module-level"):
        content_key(lambda x: x, (1,))
    with pytest.raises(InputError, match="type object"):
        content_key(operator.add, (object(),))


def test_run_task_reports_errors_as_values():
    assert run_task(operator.truediv, (1.0, 4.0), {})["value"] == 0.25
    out = run_task(operator.truediv, (1.0, 0.0), {})
    assert out["ok"] is False and out["value"] is None
    assert out["error"].startswith("ZeroDivisionError: ")


def test_serial_sweep_reports_the_failure_and_goes_on(tmp_path):
    seen = []
    results = run_sweep(
        operator.truediv,
        _division_tasks(),
        store=tmp_path / "r.jsonl",
        scheduler="serial",
        progress=lambda done, total, r: seen.append((done, total, r.label["b"])),
    )
    assert [r.value for r in results] == [0.25, None, 0.25, 2.5]
    assert [r.ok for r in results] == [True, False, True, True]
    assert "ZeroDivisionError" in results[1].error
    assert [s[:2] for s in seen] == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert len((tmp_path / "r.jsonl").read_text().splitlines()) == 4


def test_resume_never_recomputes_a_finished_task(tmp_path):
    path = tmp_path / "r.jsonl"
    tasks = _division_tasks()
    run_sweep(operator.truediv, tasks[:2], store=path, scheduler="serial")
    # an interruption in the middle of writing the third line
    with path.open("a") as fh:
        fh.write('{"format": 1, "key": "abc", "ok": tr')
    with pytest.warns(StoreWarning, match=r"line 3: not JSON \(cut short"):
        results = run_sweep(operator.truediv, tasks, store=path, scheduler="serial")
    assert [r.cached for r in results] == [True, True, False, False]
    assert [r.value for r in results] == [0.25, None, 0.25, 2.5]
    store = ResultStore(path)
    with pytest.warns(StoreWarning, match="skipped 1 unusable line"):
        assert len(store.load()) == 4 and store.skipped_lines == 1
    with pytest.warns(StoreWarning):
        again = run_sweep(operator.truediv, tasks, store=path, scheduler="serial")
    assert all(r.cached for r in again)
    with pytest.warns(StoreWarning):
        retried = run_sweep(
            operator.truediv, tasks, store=path, scheduler="serial", retry_failed=True
        )
    assert [r.cached for r in retried] == [True, False, True, True]


def test_stored_line_round_trips(tmp_path):
    r = TaskResult("k", {"s": [1, 2]}, True, {"g": math.inf, "x": [0.1]}, None, 0.5)
    store = ResultStore(tmp_path / "s.jsonl")
    store.append(r)
    back = store.load()["k"]
    assert back.value == r.value and back.label == r.label and back.cached
    assert json.loads((tmp_path / "s.jsonl").read_text())["format"] == 1


def test_duplicate_tasks_run_once_and_keep_their_labels():
    calls = [SweepTask(args=(1.0, 2.0), label={"i": i}) for i in range(3)]
    results = run_sweep(operator.truediv, calls, scheduler="serial")
    assert [r.label["i"] for r in results] == [0, 1, 2]
    assert len({r.key for r in results}) == 1


def test_bad_scheduler_and_workers_are_typed_errors():
    with pytest.raises(ParameterError, match="scheduler"):
        run_sweep(operator.truediv, _division_tasks(), scheduler="slurm")
    with pytest.raises(ParameterError, match="n_workers"):
        local_cluster(0)


def test_unreachable_scheduler_is_a_typed_error(monkeypatch):
    import fdcontrol.sweep as sweep

    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(ParameterError, match="cannot reach the Dask scheduler"):
        run_sweep(operator.truediv, _division_tasks(), scheduler="tcp://127.0.0.1:9")


def test_local_cluster_gives_the_serial_table(tmp_path):
    """A real 2-worker LocalCluster, started and stopped here, no mock."""
    from distributed import Client

    tasks = _division_tasks()
    serial = run_sweep(operator.truediv, tasks, scheduler="serial")
    with local_cluster(2) as cluster, Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        parallel = run_sweep(operator.truediv, tasks, store=tmp_path / "r.jsonl", scheduler=client)
    assert [(r.key, r.ok, r.value, r.error) for r in parallel] == [
        (r.key, r.ok, r.value, r.error) for r in serial
    ]
    assert len(ResultStore(tmp_path / "r.jsonl").load()) == 4
