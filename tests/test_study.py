"""The sensor study (fdcontrol_railway.studies.sensor_study and its report, ``fdcontrol study
sensors``): the
plan, the paper's four sensors against a direct synthesize call, a real 2-worker Dask
LocalCluster giving the serial table with a raising task reported, and the files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fdcontrol.cli import main
from fdcontrol.errors import InputError, ParameterError
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol_railway.sensors import PAPER_SENSORS, subset_plant
from fdcontrol_railway.studies.sensor_study import (
    StudyConfig,
    plan,
    ride_comfort,
    run_study,
    subsets_of,
)
from fdcontrol_railway.studies.sensor_study_report import (
    SubsetScore,
    cheapest,
    pareto,
    scores,
    write_study,
)
from fdcontrol_railway.vehicle import vehicle_plant

#: Two cheap designs and one task that raises at once: d_ru of 1 x 2 fits the single-fault
#: hypotheses (nf = 1) and not the deflection one (nf = 2).
SMALL = StudyConfig(
    subsets=(("Zl", "Zr"),), include_paper=False, duration=1.0, synthesis={"d_ru": ((0.0, 0.0),)}
)
TIMING = {"design_seconds", "seconds"}


def _comparable(rows) -> list:
    """The table without wall times (which differ from run to run)."""
    out = []
    for r in rows:
        rec = r.record()
        rec.pop("seconds"), rec.pop("cached")
        if rec["design"]:
            rec["design"] = {k: v for k, v in rec["design"].items() if k not in TIMING}
            rec["design"]["ride"] = {
                k: v for k, v in rec["design"]["ride"].items() if k not in TIMING
            }
        out.append(rec)
    return out


def test_subsets_up_to_a_size_with_the_paper_set():
    subsets = subsets_of(StudyConfig(max_size=2))
    assert len(subsets) == 10 + 45 + 1 and subsets[-1] == PAPER_SENSORS
    assert subsets_of(StudyConfig(max_size=4)).count(PAPER_SENSORS) == 1
    with pytest.raises(ParameterError, match="max_size"):
        StudyConfig(max_size=0)
    with pytest.raises(ParameterError, match="hypotheses"):
        StudyConfig(hypotheses=("all",))
    with pytest.raises(InputError, match="unknown or repeated"):
        subsets_of(StudyConfig(subsets=(("Zl", "lidar"),)))


def test_plan_says_why_a_row_cannot_work():
    rows = plan(StudyConfig(subsets=(("Z3l''", "Z3r''"),), include_paper=False))
    by_hyp = {r.hypothesis: r for r in rows}
    assert set(by_hyp) == {"deflection", "sensor:Z3l''", "sensor:Z3r''"}
    assert not by_hyp["deflection"].structure.can_work
    assert "f_Zl acts on none" in by_hyp["deflection"].structure.reasons[0]
    assert by_hyp["sensor:Z3l''"].structure.can_work
    assert by_hyp["deflection"].cost == 2.0


def test_paper_sensors_equal_a_direct_synthesize_call():
    config = StudyConfig(
        subsets=(PAPER_SENSORS,), hypotheses=("deflection",), noise=False, duration=1.0
    )
    (row,) = run_study(config, scheduler="serial")
    direct = synthesize(vehicle_plant())
    v = row.result.value
    assert row.status == "designed"
    for key in ("gamma", "gamma_verified"):
        assert v[key] == pytest.approx(getattr(direct, key), rel=1e-9)
    c = direct.certificate
    assert (v["hinf_zd"], v["hinf_zf"], v["hinf_e"]) == pytest.approx(
        (c.hinf_zd, c.hinf_zf, c.hinf_e), rel=1e-9
    )
    assert v["method"] == direct.diagnostics.method
    assert v["ride"] == {
        **ride_comfort(vehicle_plant(), direct, 1.0, 0),
        "seconds": v["ride"]["seconds"],
    }


def test_local_cluster_gives_the_serial_table_and_reports_the_raising_task(tmp_path):
    """A real 2-worker LocalCluster, started and stopped here, no mock; its workers run
    without the statistical profiler (local_cluster's WORKER_CONFIG) and with their heartbeat."""
    from distributed import Client

    from fdcontrol.sweep import local_cluster

    serial = run_study(SMALL, scheduler="serial")
    assert [r.status for r in serial] == ["failed", "designed", "designed"]
    assert serial[0].result.error.startswith(("ShapeError", "ParameterError", "InputError"))
    with local_cluster(2) as cluster, Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        callbacks = client.run(lambda dask_worker: sorted(dask_worker.periodic_callbacks))
        assert len(callbacks) == 2
        assert all("heartbeat" in c and "profile" not in c for c in callbacks.values())
        parallel = run_study(SMALL, tmp_path, scheduler=client)
    assert _comparable(parallel) == _comparable(serial)
    again = run_study(SMALL, tmp_path, scheduler="serial")  # resumed: nothing recomputed
    assert all(r.result.cached for r in again)
    assert _comparable(again) == _comparable(serial)


def test_pareto_and_cheapest_by_hand():
    def s(name, cost, g, e, zd=1.0):
        return SubsetScore((name,), "deflection", cost, g, zd, e, 0.0, 0.0)

    items = [s("a", 1, 5.0, 0.5), s("b", 2, 6.0, 0.1), s("c", 2, 1.0, 0.3), s("d", 3, 2.0, 0.05)]
    assert [x.sensors[0] for x in pareto(items, "gamma")] == ["a", "c"]
    assert [x.sensors[0] for x in pareto(items, "hinf_e")] == ["a", "b", "d"]
    assert [x.sensors[0] for x in cheapest(items, 1.0, 0.3)] == ["b", "c"]
    assert cheapest(items, 0.5, 1.0) == []


def test_files(tmp_path):
    rows = run_study(SMALL, tmp_path, scheduler="serial")
    paths = write_study(tmp_path, SMALL, rows)
    doc = json.loads(paths["json"].read_text())
    assert [r["status"] for r in doc["rows"]] == ["failed", "designed", "designed"]
    assert "| Zl, Zr | deflection | 1.6 | failed |" in paths["markdown"].read_text()
    assert paths["figure"].stat().st_size > 1000
    # only the single-fault family is complete for {Zl, Zr}
    assert [x.family for x in scores(rows)] == ["each sensor in turn"]


def test_command(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["study", "sensors", "--subsets", "Zl,Zr", "--scheduler", "serial", "--out", str(out)]
    assert main(argv) == 0
    doc = json.loads((out / "study.json").read_text())
    subsets = {tuple(r["sensors"]) for r in doc["rows"]}
    assert subsets == {("Zl", "Zr"), PAPER_SENSORS}  # the paper's set is the reference
    assert {a["family"] for a in doc["answer"]} == {"deflection", "each sensor in turn"}
    assert "8 designed" in capsys.readouterr().out
    assert main(argv) == 0  # resumed: everything read back
    assert "(8 from earlier runs)" in capsys.readouterr().out
    assert main(["study", "sensors", "--scheduler", "nowhere", "--out", str(out)]) == 2
    assert "scheduler" in capsys.readouterr().err


def test_noise_makes_the_paper_set_a_different_problem():
    noisy, quiet = subset_plant(PAPER_SENSORS), subset_plant(PAPER_SENSORS, noise=False)
    assert noisy.nd == quiet.nd + 4
    np.testing.assert_array_equal(noisy.Dd[:, :2], quiet.Dd)


def test_ride_comfort_against_the_rk4_closed_loop():
    """The exact ZOH of the closed loop against the Rust RK4 integration of plant and
    continuous controller (the algebraic loop solved there, not through closed_loop)."""
    from fdcontrol.systems.simulation import simulate
    from fdcontrol_railway import track

    plant = subset_plant(["Z3l''", "Z3r''"], faults=["Z3l''"], noise=False)
    design = synthesize(plant)
    dt, duration, seed = 1e-4, 0.5, 3
    ride = ride_comfort(plant, design, duration, seed, dt=dt)
    n = round(duration / dt)
    d = track.track_velocity(n, dt, seed=seed)
    sim = simulate(plant, design.controller, d, np.zeros((n, 1)), dt, method="rk4")
    np.testing.assert_allclose(ride["rms_z"], np.sqrt(np.mean(sim.z**2, axis=0)), rtol=1e-4)
    np.testing.assert_allclose(ride["rms_u"], np.sqrt(np.mean(sim.u**2, axis=0)), rtol=1e-4)
    assert ride["samples"] == n and ride["closed_loop_fastest_pole"] > 0
