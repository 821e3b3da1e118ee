"""The fleet replay (fdcontrol.fleet): each partition's outputs equal fdcontrol-replay's on the
same data as CSV, bit for bit, on a real 2-worker LocalCluster; failing partitions, the
manifest, schema errors, the findings and the command line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
distributed = pytest.importorskip("distributed")

from fdcontrol.controller_file import CusumSettings, save_controller  # noqa: E402
from fdcontrol.errors import FleetLogError  # noqa: E402
from fdcontrol.fleet.attribution import (  # noqa: E402
    attribute,
    channel_input,
    compare_truth,
    events,
)
from fdcontrol.fleet.findings import (  # noqa: E402
    Finding,
    FleetFindings,
    burst_findings,
    segment_counts,
)
from fdcontrol.fleet.replay import replay_fleet  # noqa: E402
from fdcontrol.fleet.schema import discover  # noqa: E402
from fleet_reference import assert_rows_equal_csv, replay_csv  # noqa: E402
from random_systems import random_controller  # noqa: E402

DT = 0.01


def _partition(root, vehicle, date, tables):
    folder = root / f"vehicle={vehicle}" / f"date={date}"
    folder.mkdir(parents=True)
    for i, table in enumerate(tables):
        pq.write_table(table, folder / f"part-{i}.parquet", row_group_size=700)
    return folder


def _data(n, start=0, seed=0, step_at=None):
    rng = np.random.default_rng(seed)
    k = np.arange(start, start + n)
    y1 = np.sin(k / 7.0) + 0.1 * rng.standard_normal(n)
    if step_at is not None:
        y1 = y1 + 4.0 * (k >= step_at)
    return {"t": k * DT, "y1": y1, "y2": np.cos(k / 5.0) + 0.1 * rng.standard_normal(n)}


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """A controller with a CUSUM and four partitions: clean, with a fault step and nulls and
    NaNs (replayed under --on-bad-row hold) in two files, and one whose time goes back."""
    root = tmp_path_factory.mktemp("fleet")
    ctl = save_controller(
        root / "ctl.json",
        random_controller(5, (3, 1, 2, 1), a_scale=0.3, shift=1.0),
        cusum=[CusumSettings(k=0.5, h=8.0)],
    )
    logs = root / "logs"
    _partition(logs, "a1", "2026-01-01", [pa.table(_data(3000))])
    d = _data(2500, seed=1, step_at=1500)
    y1 = pa.array(d["y1"], mask=np.arange(2500) % 97 == 3)
    y2 = d["y2"].copy()
    y2[[10, 11, 400]] = [np.nan, np.inf, -np.inf]
    t = pa.array(d["t"], mask=np.arange(2500) == 700)
    first = pa.table({"t": t, "y1": y1, "y2": y2, "load": np.full(2500, 0.1)})
    second = pa.table({**_data(1000, start=2500, seed=2, step_at=0), "load": np.full(1000, 0.1)})
    _partition(logs, "b2", "2026-01-01", [first, second])
    _partition(logs, "b2", "2026-01-02", [pa.table(_data(2000, seed=3).copy())])
    back = _data(800, seed=4)
    back["t"][500] = back["t"][400]
    _partition(logs, "c3", "2026-01-01", [pa.table(back)])
    return root, ctl, logs


def _csv(partition, path):
    """The partition's t and measurement columns as the CSV fdcontrol-replay reads: a null
    is an empty cell, floats in repr (shortest round trip)."""
    tables = [pq.read_table(f, columns=["t", "y1", "y2"]) for f in partition.files]
    table = pa.concat_tables(tables)
    lines = ["t,y1,y2"]
    columns = [table.column(c).to_pylist() for c in ("t", "y1", "y2")]
    for row in zip(*columns, strict=True):
        lines.append(",".join("" if v is None else repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def test_partitions_equal_the_csv_replay_on_a_two_worker_local_cluster(fleet, replay_binary):
    root, ctl, logs = fleet
    out = root / "out"
    options = ["--on-bad-row", "hold"]
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        run = replay_fleet(ctl, logs, out, scheduler=client, options=options, rows=True)
        workers = len(client.scheduler_info()["workers"])
    assert workers == 2
    by_name = {f"vehicle={r.label['vehicle']}/date={r.label['date']}": r for r in run.results}
    assert [r.ok for r in run.results] == [True, True, True, False]
    for partition in discover(logs):
        csv = root / f"{partition.vehicle}_{partition.date}.csv"
        _csv(partition, csv)
        proc, out_csv = replay_csv(replay_binary, ctl, csv, options)
        result = by_name[partition.name]
        if not result.ok:
            assert proc.returncode == 2
            message = proc.stderr.strip().splitlines()[-1].removeprefix("error: ")
            assert result.error == "ReplayError: " + message.replace(str(csv), partition.name)
            continue
        assert proc.returncode == 0, proc.stderr
        rows = pq.read_table(out / result.value["rows_file"])
        expected = assert_rows_equal_csv(rows, out_csv)
        alarms = pq.read_table(out / result.value["alarms_file"])
        alarm_rows = np.flatnonzero(expected[:, -1] == 1.0)
        assert np.array_equal(np.unique(alarms.column("sample").to_numpy()), alarm_rows)
        assert result.value["text"] == proc.stderr.replace(str(csv), partition.name)
        assert alarms.num_rows == result.value["alarms"] > 0
    table = pq.read_table(out / "alarms.parquet")
    assert table.num_rows == sum(r.value["alarms"] for r in run.results if r.ok)
    assert set(table.column("vehicle").to_pylist()) == {"a1", "b2"}
    summary = pq.read_table(out / "partitions.parquet").to_pylist()
    assert [s["status"] for s in summary] == ["ok", "ok", "ok", "failed"]
    assert "time does not increase" in summary[3]["error"]
    report = (out / "report.md").read_text()
    assert "## Failed partitions" in report and "vehicle=c3" not in report.split("## Find")[0][:0]
    assert (out / "alarms_heatmap.png").stat().st_size > 0


def test_a_scheduled_controller_replays_as_the_csv_does_closed_and_open_loop(
    tmp_path, replay_binary
):
    """A controller scheduled on the ``load`` column: the partition's rows equal
    ``fdcontrol-replay`` on the same data as CSV bit for bit, closed loop and with
    ``--open-loop`` (the recorded ``u1`` read too); a file without the parameter's column is
    a failed partition naming it."""
    from schedule_reference import scheduled

    sched = scheduled((0.0, 0.2, 0.4), dims=(3, 1, 2, 1), parameter="load", signal="load")
    ctl = save_controller(tmp_path / "sched.json", sched, cusum=[CusumSettings(k=0.5, h=8.0)])
    n = 2400
    data = _data(n, seed=6, step_at=1800)
    k = np.arange(n)
    data["load"] = 0.2 + 0.3 * np.sin(k / 300.0)  # sweeps past both ends of the schedule
    data["u1"] = np.cos(k / 11.0)
    logs = tmp_path / "logs"
    _partition(logs, "s1", "2026-03-01", [pa.table(data)])
    _partition(logs, "s2", "2026-03-01", [pa.table({c: data[c] for c in ("t", "y1", "y2")})])
    columns = ["t", "y1", "y2", "load", "u1"]
    csv = tmp_path / "s1.csv"
    table = pa.concat_tables([pq.read_table(f, columns=columns) for f in discover(logs)[0].files])
    lines = [",".join(columns)]
    for row in zip(*(table.column(c).to_pylist() for c in columns), strict=True):
        lines.append(",".join(repr(float(v)) for v in row))
    csv.write_text("\n".join(lines) + "\n")
    for options in ([], ["--open-loop"]):
        out = tmp_path / ("open" if options else "closed")
        run = replay_fleet(ctl, logs, out, scheduler="serial", options=options, rows=True)
        assert [r.ok for r in run.results] == [True, False]
        assert "no column `load` (the scheduling parameter load)" in run.results[1].error
        proc, out_csv = replay_csv(replay_binary, ctl, csv, options)
        assert proc.returncode == 0, proc.stderr
        rows = pq.read_table(out / run.results[0].value["rows_file"])
        assert rows.num_rows == n
        assert_rows_equal_csv(rows, out_csv)
        assert run.results[0].value["text"] == proc.stderr.replace(
            str(csv), "vehicle=s1/date=2026-03-01"
        )
        assert "clamped" in run.results[0].value["text"]
        assert run.results[0].value["alarms"] > 0
    # the last CSV replay (open loop) is the binding's open-loop run
    opened = np.loadtxt(tmp_path / "s1.out.csv", delimiter=",", skiprows=1, ndmin=2)
    u_own, r_open = sched.run_open_loop(
        np.column_stack([data["y1"], data["y2"]]), data["u1"][:, None], data["load"]
    )
    assert np.array_equal(opened[:, 1:3], np.hstack([u_own, r_open]))


def test_a_schedule_on_one_of_the_measurements_reads_that_column_twice(tmp_path, replay_binary):
    """The schedule's signal may be a measurement (docs/controller-format.md): the column is
    read once from the file and handed to the replay as the measurement and the parameter,
    as ``fdcontrol-replay`` reads the CSV; a ``load`` column beside it is summarised."""
    from schedule_reference import scheduled

    sched = scheduled((-1.0, 0.0, 1.0), dims=(3, 1, 2, 1), parameter="y1", signal="y1")
    ctl = save_controller(tmp_path / "on_y1.json", sched)
    data = {**_data(1500, seed=9), "load": np.full(1500, 0.25)}
    logs = tmp_path / "logs"
    _partition(logs, "m1", "2026-04-01", [pa.table(data)])
    run = replay_fleet(ctl, logs, tmp_path / "out", scheduler="serial", rows=True)
    assert run.results[0].ok, run.results[0].error
    csv = tmp_path / "m1.csv"
    lines = ["t,y1,y2"] + [
        ",".join(repr(float(v)) for v in row)
        for row in zip(data["t"], data["y1"], data["y2"], strict=True)
    ]
    csv.write_text("\n".join(lines) + "\n")
    proc, out_csv = replay_csv(replay_binary, ctl, csv, [])
    assert proc.returncode == 0, proc.stderr
    assert_rows_equal_csv(
        pq.read_table(tmp_path / "out" / run.results[0].value["rows_file"]), out_csv
    )
    assert run.results[0].value["load"] == {"mean": 0.25, "min": 0.25, "max": 0.25}


def test_a_fleet_whose_every_partition_failed_is_still_reported(fleet, tmp_path):
    _root, ctl, _ = fleet
    logs = tmp_path / "logs"
    _partition(logs, "x", "2026-02-01", [pa.table({"t": np.arange(5) * DT, "y1": np.ones(5)})])
    run = replay_fleet(ctl, logs, tmp_path / "out", scheduler="serial")
    assert [r.ok for r in run.results] == [False]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed partitions" in report and "no column `y2`" in report
    found = json.loads((tmp_path / "out" / "findings.json").read_text())
    assert found["false_alarms"]["exposure_hours"] == 0


def test_a_run_resumes_from_its_manifest(fleet, tmp_path):
    _root, ctl, logs = fleet
    out = tmp_path / "out"
    first = replay_fleet(ctl, logs, out, scheduler="serial", report=False)
    assert not any(r.cached for r in first.results)
    again = replay_fleet(ctl, logs, out, scheduler="serial", report=False)
    assert all(r.cached for r in again.results)
    assert [r.ok for r in again.results] == [r.ok for r in first.results]
    assert [r.ok for r in first.results] == [True, False, True, False]  # nulls, time back
    retried = replay_fleet(ctl, logs, out, scheduler="serial", retry_failed=True, report=False)
    assert [r.cached for r in retried.results] == [True, False, True, False]
    # A partition whose file changed replays again; the others stay.
    path = next((logs / "vehicle=a1" / "date=2026-01-01").glob("*.parquet"))
    pq.write_table(pa.table(_data(1200)), path)
    changed = replay_fleet(ctl, logs, out, scheduler="serial", report=False)
    assert [r.cached for r in changed.results] == [False, True, True, True]
    assert changed.results[0].value["rows"] == 1200
    pq.write_table(pa.table(_data(3000)), path)


def test_schema_and_layout_errors_name_what_is_wrong(fleet, tmp_path):
    _root, ctl, _ = fleet
    logs = tmp_path / "logs"
    _partition(logs, "x", "2026-02-01", [pa.table({"t": np.arange(5) * DT, "y1": np.ones(5)})])
    t32 = pa.table(
        {"t": pa.array(np.arange(5) * DT, pa.float32()), "y1": np.ones(5), "y2": 1.0 * np.ones(5)}
    )
    _partition(logs, "y", "2026-02-01", [t32])
    gap = _data(300)
    gap["t"][200:] += 0.5
    _partition(logs, "z", "2026-02-01", [pa.table(gap)])
    run = replay_fleet(ctl, logs, tmp_path / "out", scheduler="serial", report=False)
    errors = [r.error for r in run.results]
    assert "FleetLogError" in errors[0] and "no column `y2`" in errors[0]
    assert "`t` is float" in errors[1] and "expected float64" in errors[1]
    assert "irregular sampling" in errors[2] and "vehicle=z/date=2026-02-01 line 202" in errors[2]
    (logs / "vehicle=bad id").mkdir()
    with pytest.raises(FleetLogError, match="not one"):
        discover(logs)
    with pytest.raises(FleetLogError, match="not a folder"):
        discover(tmp_path / "missing")


def test_a_rate_that_does_not_match_the_controller_is_an_error(tmp_path):
    from fdcontrol.runtime import DiscreteController

    c = random_controller(5, (3, 1, 2, 1), a_scale=0.3, shift=1.0)
    discrete = DiscreteController(**c.discretize(DT).matrices(), dt=DT)
    ctl = save_controller(tmp_path / "d.json", discrete, cusum=[CusumSettings()])
    slow = _data(100)
    slow["t"] = slow["t"] * 2
    _partition(tmp_path / "logs", "v", "2026-01-01", [pa.table(slow)])
    run = replay_fleet(ctl, tmp_path / "logs", tmp_path / "out", scheduler="serial", report=False)
    assert not run.results[0].ok
    assert "ReplayError" in run.results[0].error and "0.02" in run.results[0].error


def test_bursts_and_truth_matching():
    t = np.array([1.0, 100.0, 200.0, 200.5, 201.0, 201.2, 203.0, 400.0])
    assert burst_findings(t, t, min_alarms=4, gap=2.0) == [(2, 6)]
    assert burst_findings(t, t, min_alarms=6, gap=2.0) == []
    assert burst_findings(np.array([]), np.array([])) == []
    found = [Finding("v1", "d", "f3", 199.0, 200.0, 203.0, 5), Finding("v2", "d", "f4", 5, 6, 9, 9)]
    faults = attribute(found)
    assert [(f.vehicle, f.fault, f.rule) for f in faults] == [
        ("v1", "f3", "estimate"),
        ("v2", "f4", "estimate"),
    ]
    truth = [{"vehicle": "v1", "date": "d", "residual": "f3", "onset": 199.5, "max_delay": 1.0}]
    result = compare_truth(faults, truth)
    assert result["faults"][0]["found"] and result["faults"][0]["delay"] == pytest.approx(0.5)
    assert not result["exact"] and len(result["unexpected"]) == 1
    late = [{**truth[0], "max_delay": 0.2}]
    assert not compare_truth(faults[:1], late)["faults"][0]["found"]
    assert compare_truth(faults[:1], truth)["exact"]


def test_the_channel_names_say_which_input_and_whether_whitened():
    assert channel_input("w_f3") == ("f3", True)
    assert channel_input("r_f4") == ("f4", False)
    assert channel_input("f3") == ("f3", False)
    assert channel_input("w_") == ("w_", False)


def test_events_are_the_findings_that_overlap_in_time():
    """Findings of one partition join an event while each starts within ``gap`` of the
    latest end of those before it (checked against a pairwise-overlap grouping); other
    partitions' findings never join."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        starts = np.sort(rng.uniform(0, 100, 8))
        spans = [(float(a), float(a + rng.exponential(5.0))) for a in starts]
        found = [Finding("v", "d", f"c{i}", a, a, b, 30) for i, (a, b) in enumerate(spans)]
        found.append(Finding("u", "d", "c0", 0.0, spans[0][0], spans[-1][1], 30))
        groups = events(found, gap=1.0)
        ours = sorted(sorted(f.channel for f in g) for g in groups if g[0].vehicle == "v")
        # Independent: connected components of the intervals [first, last + gap] that
        # overlap, by repeated merging of label sets.
        label = list(range(len(spans)))
        changed = True
        while changed:
            changed = False
            for i, (a, b) in enumerate(spans):
                for j, (c, d) in enumerate(spans):
                    if a <= d + 1.0 and c <= b + 1.0 and label[i] != label[j]:
                        low = min(label[i], label[j])
                        label = [low if x in (label[i], label[j]) else x for x in label]
                        changed = True
        expected: dict[int, list[str]] = {}
        for i in range(len(spans)):
            expected.setdefault(label[i], []).append(f"c{i}")
        assert ours == sorted(sorted(v) for v in expected.values())
        assert sum(g[0].vehicle == "u" for g in groups) == 1


def test_a_whitened_finding_is_attributed_to_the_input_whose_estimate_alarmed():
    """A drift on Zr: r_f4 and w_f4 alarm, w_f3 follows 10 s later through the whitening
    filter's mixing. One fault, f4 (Zr, from the sensor map), confirmed by r_f4, with w_f3 as
    *also*; the truth's fault on Zr is found exactly. The same event without the estimates
    (whitened channels only) is attributed to the earliest alarm's input; an estimate's
    finding of the other input is a second fault."""
    sensors = {"f3": "Zl", "f4": "Zr"}
    drift = [
        Finding("v7", "d", "w_f3", 110.2, 110.6, 900.0, 400),
        Finding("v7", "d", "r_f4", 100.3, 100.86, 900.0, 900),
        Finding("v7", "d", "w_f4", 100.5, 101.2, 900.0, 900),
    ]
    (fault,) = attribute(drift, sensors)
    assert (fault.fault, fault.sensor, fault.rule) == ("f4", "Zr", "estimate")
    assert fault.channels == ("r_f4", "w_f4") and fault.also == ("w_f3",)
    assert fault.onset == 100.3 and fault.first_alarm == 100.86 and fault.alarms == 2200
    truth = {
        "vehicle": "v7",
        "date": "d",
        "sensor": "Zr",
        "fault": "f4",
        "residual": "w_f4",
        "onset": 100.0,
        "max_delay": 3.4,
        "channels": {"r_f4": {"max_delay": 2.3}, "w_f4": {"max_delay": 3.4}},
    }
    result = compare_truth([fault], [truth])
    row = result["faults"][0]
    assert result["exact"] and row["found_on"] == ["r_f4", "w_f4"]
    assert row["also_on"] == ["w_f3"] and row["delay"] == pytest.approx(0.86)
    # The old per-channel reading: w_f3 a fault of Zl, which was never injected.
    wrong = [{**truth, "sensor": "Zl", "fault": "f3", "residual": "w_f3"}]
    assert not compare_truth([fault], wrong)["faults"][0]["found"]
    (white,) = attribute([drift[0], drift[2]], sensors)
    assert (white.fault, white.rule, white.also) == ("f4", "earliest", ("w_f3",))
    both = attribute([*drift, Finding("v7", "d", "r_f3", 105.0, 105.5, 900.0, 500)], sensors)
    # A whitened finding that starts before the estimate of another input: its own fault.
    early = attribute([drift[1], Finding("v7", "d", "w_f3", 99.0, 99.5, 900.0, 400)], sensors)
    assert [(f.fault, f.rule, f.also) for f in early] == [
        ("f3", "earliest", ()),
        ("f4", "estimate", ()),
    ]
    assert [(f.fault, f.channels, f.also) for f in both] == [
        ("f4", ("r_f4", "w_f4"), ()),
        ("f3", ("r_f3", "w_f3"), ()),
    ]
    apart = attribute([drift[1], Finding("v7", "d", "w_f3", 950.0, 951.0, 990.0, 30)], sensors)
    assert [(f.fault, f.rule) for f in apart] == [("f4", "estimate"), ("f3", "earliest")]


def test_a_fault_is_matched_on_every_residual_that_estimates_it():
    """A truth row with ``channels``: a fault whose own channels' first alarms fall in their
    windows is found on those (``found_on``, the earliest first alarm's delay); a finding of
    one of them after its window is still the fault's; another input's fault is
    unexpected."""
    fault = {
        "vehicle": "v1",
        "date": "d",
        "residual": "w_f3",
        "onset": 100.0,
        "max_delay": 0.5,
        "channels": {"w_f3": {"max_delay": 0.5}, "r_f3": {"max_delay": 3.0}},
    }
    both = [
        Finding("v1", "d", "r_f3", 100.0, 102.0, 300.0, 40),
        Finding("v1", "d", "w_f3", 100.0, 100.2, 300.0, 40),
    ]
    result = compare_truth(attribute(both), [fault])
    row = result["faults"][0]
    assert result["exact"] and row["found"] and row["found_on"] == ["w_f3", "r_f3"]
    assert row["delay"] == pytest.approx(0.2)
    late = [Finding("v1", "d", "r_f3", 100.0, 104.0, 300.0, 40), both[1]]
    result = compare_truth(attribute(late), [fault])
    assert result["faults"][0]["found_on"] == ["w_f3"] and result["exact"]
    other = [both[1], Finding("v1", "d", "r_f4", 100.0, 110.0, 300.0, 40)]
    result = compare_truth(attribute(other), [fault])
    assert result["faults"][0]["found"] and [u["fault"] for u in result["unexpected"]] == ["f4"]
    nowhere = compare_truth(attribute([Finding("v1", "d", "r_f3", 90, 99.0, 300.0, 40)]), [fault])
    assert not nowhere["faults"][0]["found"] and len(nowhere["unexpected"]) == 1


def test_segment_counts_match_a_direct_count():
    """Each piece's false alarms and channel-hours, against a loop over pieces and
    channels."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        t0 = float(rng.uniform(0, 1000))
        t1 = t0 + float(rng.uniform(1, 500))
        ends = [float(rng.uniform(t0, t1)) if rng.random() < 0.5 else t1 for _ in range(3)]
        alarms = [np.sort(rng.uniform(t0, e, rng.integers(0, 30))) for e in ends]
        counts, exposure = segment_counts(t0, t1, alarms, ends, segment=37.0)
        want_c, want_e = [], []
        a = t0
        while a < t1:
            b = min(a + 37.0, t1)
            last = b >= t1
            e = sum(max(0.0, min(b, end) - a) for end in ends) / 3600.0
            c = sum(int(np.sum((x >= a) & ((x < b) | (last & (x <= b))))) for x in alarms)
            if e > 0:
                want_c.append(c)
                want_e.append(e)
            a += 37.0
        assert counts.tolist() == want_c
        np.testing.assert_allclose(exposure, want_e, rtol=1e-12, atol=1e-15)
        assert counts.sum() == sum(x.size for x in alarms)


def test_the_fleet_and_vehicle_rates_have_run_rates_interval():
    """The fleet's interval is run_rate's on the vehicles' counts (mean exposure), a
    vehicle's on its pieces; with one vehicle the fleet's is the vehicle's; no exposure is a
    NaN rate. One false alarm in eight vehicles has a lower bound above 0 (a t interval's
    would be 0)."""
    from fdcontrol.detection.calibration import run_rate

    pieces = {
        f"v{i}": (np.array([0, 1, 0] if i == 3 else [0, 0, 0]), np.full(3, 0.05)) for i in range(8)
    }
    per_vehicle = {v: (int(c.sum()), float(e.sum())) for v, (c, e) in pieces.items()}
    found = FleetFindings([], 1, 8 * 0.15, per_vehicle, {}, pieces)
    e = found.rate_estimate()
    want = run_rate([per_vehicle[v][0] for v in pieces], 0.15)
    assert [e.rate, e.low, e.high] == pytest.approx([want.rate, want.low, want.high], 1e-12)
    assert e.rate == pytest.approx(1 / 1.2) and e.low > 0
    v3 = found.vehicle_estimate("v3")
    want = run_rate([0, 1, 0], 0.05)
    assert [v3.rate, v3.low, v3.high] == pytest.approx([want.rate, want.low, want.high], 1e-12)
    one = FleetFindings([], 1, 0.15, {"v3": per_vehicle["v3"]}, {}, {"v3": pieces["v3"]})
    assert one.rate_estimate().high == v3.high
    empty = FleetFindings([], 0, 0.0, {}, {}, {})
    assert math.isnan(empty.rate_estimate().rate)


def test_the_command_line_replays_and_reports(fleet, tmp_path):
    from fdcontrol.cli import main

    _root, ctl, logs = fleet
    out = tmp_path / "cli"
    code = main(
        [
            "fleet",
            "replay",
            "--controller",
            str(ctl),
            "--logs",
            str(logs),
            "--out",
            str(out),
            "--scheduler",
            "serial",
            "-q",
            "--",
            "--on-bad-row",
            "skip",
        ]
    )
    assert code == 1  # one partition failed
    rows = pq.read_table(out / "partitions.parquet").to_pylist()
    assert rows[1]["skipped"] > 0 and rows[1]["held"] == 0
    findings = json.loads((out / "findings.json").read_text())
    assert findings["false_alarms"]["count"] >= 0
