"""The reproduction pipeline on a short horizon: physical and detection facts, not snapshots."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.cli import main
from fdcontrol.controller_file import load_controller
from fdcontrol_railway.deployable_detection import DetectionRuns
from fdcontrol_railway.reproduce import reproduce

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


#: The progress lines of the module's run.
PROGRESS: list[str] = []


@pytest.fixture(scope="module")
def run(tmp_path_factory, replay_binary):
    out = tmp_path_factory.mktemp("results")
    mp = pytest.MonkeyPatch()
    mp.setenv("FDCONTROL_REPLAY", str(replay_binary))
    try:
        yield reproduce(
            out,
            seed=3,
            duration=7.0,
            all_readings=False,
            progress=PROGRESS.append,
            rates=(1000.0,),
            detection_runs=DetectionRuns(calibration=30, validation=20, faults=4),
        )
    finally:
        mp.undo()


def test_progress_shows_each_gamma_row_inside_its_step(run):
    start = next(i for i, line in enumerate(PROGRESS) if line.startswith("[2] γ"))
    row = next(i for i, line in enumerate(PROGRESS) if "reading 1/1 " in line)
    done = next(i for i, line in enumerate(PROGRESS) if i > start and "done in" in line)
    assert start < row < done
    assert "γ verified" in PROGRESS[row]


def test_closed_loop_is_stable_and_certified(run):
    design, sim = run.report["design"], run.report["simulation"]
    assert design["certified"] and design["closed_loop_max_real_pole"] < 0
    assert 0 < sim["sampled_loop_spectral_radius"] < 1
    assert run.report["gamma_table"][0]["certified"]


def test_active_suspension_beats_the_passive_vehicle(run):
    ride = run.report["ride"]
    assert np.all(np.array(ride["rms_active_faulty"]) < np.array(ride["rms_passive"]))
    assert np.all(np.array(ride["rms_active_fault_free"]) < np.array(ride["rms_passive"]))


def test_each_residual_follows_its_fault(run):
    # Tolerance: 1 % of the unit faults, 0.1 s after each event.
    for interval in run.report["residual_tracking"]["intervals"]:
        assert max(interval["max_abs_error"]) < 0.01


def test_cusum_alarms_on_the_right_channel_after_each_onset_and_never_before(run):
    det = run.report["detection"]
    assert det["false_alarms_fault_free"] == 0
    assert det["alarms_before_first_fault"] == 0
    assert det["alarms_before_own_fault"] == 0
    for event, channel, onset in (("f3", 0, 2.0), ("f4", 1, 6.0)):
        hit = det["first_alarm_after"][event]
        assert hit is not None and hit["channel"] == channel
        assert hit["direction"] == hit["expected_direction"]
        assert onset <= hit["alarm_time"] < onset + 0.1


def test_figures_are_non_empty_png_images(run):
    import matplotlib.image

    for key in ("fig3", "fig4", "singular_values", "controller_magnitude", "pole_map"):
        path = run.files[key]
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 200 and image.shape[1] > 200
        assert image[..., :3].std() > 0.05  # not a blank canvas


def test_outputs_are_consistent(run):
    report = json.loads(run.files["report.json"].read_text())
    assert report["design"]["gamma_verified"] == run.report["design"]["gamma_verified"]
    text = run.files["REPORT.md"].read_text()
    assert "0.2155" in text and "fdcontrol-replay" in text
    controller = load_controller(run.files["controller_paper"])
    assert controller.discrete.dt == report["simulation"]["dt"]
    assert [s.name for s in controller.signals.r] == ["r_f3", "r_f4"]
    assert len(controller.cusum) == 2


def test_report_json_keeps_its_layout_and_says_the_run_completed(run):
    report = json.loads(run.files["report.json"].read_text())
    assert list(report) == [
        "fdcontrol_version",
        "seed",
        "plant",
        "gamma_table",
        "gamma_paper",
        "vehicle_plant",
        "design",
        "rate_design",
        "simulation",
        "ride",
        "detection",
        "residual_tracking",
        "files",
        "replay",
        "weighted",
        "track_delay",
        "operating_range",
        "design_plots",
        "sensor_faults",
        "deployable",
        "sample_rates",
        "steps",
        "status",
    ]
    assert report == json.loads(json.dumps(run.report))
    assert list(report["files"]) == [
        "fig3",
        "fig4",
        "controller_paper",
        "sensors",
        "residuals_inprocess",
    ]
    status = report["status"]
    assert status["complete"] and status["failed_step"] is None and status["error"] is None
    assert status["completed_steps"] == [s["name"] for s in report["steps"]]
    assert len(status["completed_steps"]) == 16
    assert "REPORT.md" not in run.files["REPORT.md"].read_text().split("## Files")[1]


def test_weighted_design_section_is_certified_and_rows_agree(run):
    weighted = run.report["weighted"]
    assert [r["c_rows"] for r in weighted["designs"]] == ["printed", "kinematic"]
    assert all(r["certified"] and r["states"] == 24 for r in weighted["designs"])
    assert abs(weighted["printed_vs_kinematic_gamma"]) < 0.02
    passive, ours = weighted["passive"], weighted["designs"][0]["practical"]
    comfort = zip(ours["comfort_wk_rms"], passive["comfort_wk_rms"], strict=True)
    assert all(active < still for active, still in comfort)
    assert run.files["weighted_fig"].read_bytes().startswith(PNG_SIGNATURE)
    assert "## Weighted design" in run.files["REPORT.md"].read_text()


def test_track_delay_section_converges_and_compares_the_two_designs(run):
    study = run.report["track_delay"]
    independent, with_delay = study["designs"]
    sweep = independent["gamma_delayed"]
    for order, norm in study["pade_convergence"]:
        if order >= 8:
            assert norm == pytest.approx(sweep, rel=1e-6)
    assert study["pade_max_phase_error"] <= study["phase_tolerance"]
    assert independent["gamma_delayed"] > independent["gamma_independent"]
    assert with_delay["gamma_delayed"] == pytest.approx(with_delay["design_gamma"], rel=0.01)
    assert with_delay["model_states"] == 24 + study["pade_order"]
    assert "## The front-rear delay in the H∞ model" in run.files["REPORT.md"].read_text()


def test_operating_range_is_stable_and_the_multimodel_design_trades(run):
    study = run.report["operating_range"]
    designs = (study["nominal"], study["multimodel"], study["tradeoff"])
    for design in designs:
        assert design["all_stable"]
        assert len(design["points"]) == len(study["loads"]) * len(study["speeds"])
    nominal, robust, traded = designs
    # the multi-model designs give up nominal γ for a lower worst case over the grid
    assert robust["worst_gamma"] < nominal["worst_gamma"]
    assert traded["worst_gamma"] < nominal["worst_gamma"]
    assert robust["nominal_gamma"] >= nominal["nominal_gamma"] * (1 - 1e-3)
    assert traded["nominal_gamma"] <= (1 + study["tradeoff_slack"]) * nominal["design_gamma"]
    history = [w for w, _ in study["multimodel_history"]]
    assert all(b <= a for a, b in itertools.pairwise(history))
    assert run.files["operating_range_fig"].read_bytes().startswith(PNG_SIGNATURE)
    assert "## Robustness over load and speed" in run.files["REPORT.md"].read_text()


def test_design_plots_section_matches_the_certificate(run):
    plots, design = run.report["design_plots"], run.report["design"]
    assert plots["gamma"] == design["gamma"] and plots["poles_inside"]
    assert plots["peaks"]["T_zd"]["norm"] == pytest.approx(design["hinf_zd"], rel=1e-6)
    assert plots["peaks"]["T_zf"]["norm"] == pytest.approx(design["hinf_zf"], rel=1e-6)
    e = max(plots["peaks"]["T_ed"]["norm"], plots["peaks"]["T_ef"]["norm"])
    assert e <= design["hinf_e"] * (1 + 1e-6)  # each half of [T_ed T_ef] is at most the whole
    assert "## Design plots" in run.files["REPORT.md"].read_text()
    assert "![pole_map](design_pole_map.png)" in run.files["REPORT.md"].read_text()


def test_replay_of_the_saved_controller_matches_the_in_process_run(run):
    replay = run.report["replay"]
    assert replay["ran"] and replay["ok"], replay["summary"]
    assert replay["alarm_rows_replay"] == replay["alarm_rows_inprocess"]


def test_the_design_for_1_khz_does_at_least_as_well_per_sample_as_the_zoh_design(run):
    zoh, designed = run.report["sample_rates"]["rows"]
    assert (zoh["controller"], designed["controller"]) == ("continuous + ZOH", "discrete design")
    assert zoh["stable"] and designed["stable"] and designed["error"] is None
    # the ZOH design meets the discrete problem's pole disc, so the designed one (1 % back-off)
    # can only be better per sample
    assert designed["gamma_discrete"] <= 1.01 * zoh["gamma_discrete"] * (1 + 1e-3)
    for row in (zoh, designed):
        assert row["sampled_data_norm"] >= 0.99 * row["gamma_discrete"]
        assert max(row["rms_residual_error"]) < 0.05
    passive = np.array(run.report["ride"]["rms_passive"])
    assert np.all(np.array(designed["rms_body_acceleration"]) < passive)
    assert "## Sample rates" in run.files["REPORT.md"].read_text()


def test_the_paper_controller_file_is_the_1_khz_discrete_design(run):
    from fdcontrol.controller_file import DISCRETE_DESIGN

    shipped = run.sections.rate_design.design
    assert shipped.dt == 1e-3 and shipped.certified
    assert run.report["rate_design"]["rate_hz"] == 1000.0
    # the file holds that design's discrete recursion only, at its dt
    saved = load_controller(run.files["controller_paper"])
    assert saved.continuous is None
    assert saved.discrete.method == DISCRETE_DESIGN and saved.discrete.dt == 1e-3
    for name, matrix in shipped.controller.matrices().items():
        np.testing.assert_array_equal(saved.discrete.matrices()[name], matrix, err_msg=name)
    # the simulation, the sensor CSV and the sensor-fault evaluation run it at 1 kHz
    assert run.report["simulation"]["dt"] == 1e-3
    t = np.genfromtxt(run.files["sensors"], delimiter=",", skip_header=1, usecols=0)
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-9)
    evaluated = load_controller(run.report["sensor_faults"]["files"]["controller"])
    assert evaluated.continuous is None and evaluated.discrete.method == DISCRETE_DESIGN
    np.testing.assert_array_equal(evaluated.discrete.a, saved.discrete.a)


def test_the_rate_table_reuses_the_shipped_design_at_1_khz(run):
    rates, shipped = run.sections.rates, run.sections.rate_design
    assert rates.designs[1000.0] is shipped.design  # designed once
    designed = next(r for r in rates.rows if r.controller == "discrete design")
    assert designed.gamma_discrete == shipped.gamma_verified
    assert designed.design_seconds == shipped.design.diagnostics.timings["total"]


def test_the_continuous_design_keeps_its_continuous_certificate(run):
    design = run.sections.design.design
    assert design.dt is None and design.certified
    assert run.report["design"]["closed_loop_max_real_pole"] < -0.1 * (1 - 1e-3)
    # run through ZOH it would need a faster rate than the 1 kHz the shipped design runs at
    sim = run.report["simulation"]
    assert (
        sim["zoh_rule_dt"] * sim["zoh_rule_fastest_mode"]
        <= 0.05
        < sim["dt"] * (sim["zoh_rule_fastest_mode"])
    )


def test_too_short_a_horizon_is_refused(tmp_path):
    with pytest.raises(errors.ParameterError, match="duration"):
        reproduce(tmp_path, duration=3.0, progress=lambda _: None)


def test_cli_reports_bad_options_as_errors(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--duration", "1"]) == 2
    assert "error: `duration`" in capsys.readouterr().err


def test_cli_summary_prints_files_and_total_time(run, capsys):
    from fdcontrol_railway.cli import _print_reproduction

    _print_reproduction(run, seed=3)
    out = capsys.readouterr().out
    assert "wrote:" in out and "report.json" in out
    running = run.sections.rate_design
    assert (
        f"controller that runs: designed for {running.rate_hz:g} Hz, gamma verified "
        f"{running.gamma_verified:.4g} per sample"
    ) in out
    total = sum(step.seconds for step in run.steps)
    assert f"time: {total:.1f} s in {len(run.steps)} steps" in out


def test_sensor_fault_evaluation_calibrates_and_detects_bias_faults(run):
    from fdcontrol.controller_file import load_controller

    ev = run.report["sensor_faults"]
    cal = ev["calibration"]
    assert cal["runs"]["calibration"] >= 10 / (1 - np.exp(-cal["false_alarm_rate"] * 9 / 3600))
    for sensor in (2, 3):
        rows = sorted(
            (d for d in ev["detections"] if d["sensor"] == sensor), key=lambda d: d["size"]
        )
        assert [d["size"] for d in rows] == [0.001, 0.003, 0.01]
        delays = [d["median_delay"] for d in rows]
        assert delays == sorted(delays, reverse=True)  # larger faults are found sooner
        # The residual of a deflection sensor's fault is its own channel (2 -> r1, 3 -> r2).
        assert rows[-1]["first_channel"][sensor - 2] == rows[-1]["runs"]
    saved = load_controller(ev["files"]["controller"]).cusum
    assert [c.h for c in saved] == cal["h"] and [c.k for c in saved] == cal["k"]
    assert "## Sensor faults" in run.files["REPORT.md"].read_text()
    # issue 30 item 16: `fdcontrol evaluate` prints result["files"]; evaluation.json is in it
    assert Path(ev["files"]["evaluation"]).name == "evaluation.json"
    assert json.loads(Path(ev["files"]["evaluation"]).read_text())["calibration"] == cal


def test_the_controller_that_ships_is_the_scheduled_deployable_one(run):
    from fdcontrol_railway import deployable, ecu_check

    section = run.sections.deployable
    saved = load_controller(run.files["controller"])
    assert saved.schedule is not None and saved.schedule.dt == 1e-3
    assert list(saved.schedule.breakpoints) == list(deployable.BREAKPOINTS)
    assert saved.schedule.signal == "load"
    # the file's breakpoint recursions are the designs' with the whitening folded in: the
    # control law (A, B, C, D) and the fault estimates (the first two residuals) unchanged
    for form, k in zip(saved.schedule.discrete, section.controller.controllers, strict=True):
        m, mk, n = form.matrices(), k.matrices(), k.n
        parts = {
            "a": m["a"][:n, :n],
            "b_y": m["b_y"][:n],
            "b_u": m["b_u"][:n],
            "c": m["c"][:, :n],
            "d": m["d"],
            "c_r": m["c_r"][:2, :n],
            "d_ry": m["d_ry"][:2],
            "d_ru": m["d_ru"][:2],
        }
        for name, part in parts.items():
            np.testing.assert_array_equal(part, mk[name], err_msg=name)
        # the whitening states neither drive the observer nor the command
        np.testing.assert_array_equal(m["a"][:n, n:], 0.0)
        np.testing.assert_array_equal(m["c"][:, n:], 0.0)
    paper, flat, sched = section.rows
    # the paper design: unstable with the actuators; the deployable one: stable everywhere
    assert paper.unstable_loops > 0
    assert sched.unstable_loops == 0 and sched.controller_radius < 1
    # independently of the report: the controller alone at a load between breakpoints
    a_k = section.controller.at(0.21).io_matrices()[0]
    assert np.max(np.abs(np.linalg.eigvals(a_k))) < 1
    assert sched.residual_error_rms_exact_load < flat.residual_error_rms_exact_load
    assert len(section.check_loads) == len(ecu_check.CHECK_LOADS)
    text = run.files["REPORT.md"].read_text()
    assert "## The deployable controller" in text and "controller_paper.json" in text
    # the suspension ±20 %, one parameter at a time and all together: every loop stays stable
    changes = [r.change for r in section.spread]
    assert len(changes) == 2 * (len(ecu_check.SPREAD_PARAMETERS) + 1) and "all x0.8" in changes
    assert all(r.unstable_loops == 0 and r.loops == 2 for r in section.spread)
    assert "Parameter spread" in text and "| all x1.2 |" in text


def test_the_shipped_file_detects_with_its_own_thresholds_off_the_grid(run):
    """The file ``fdcontrol reproduce`` ships, read back and run by the runtime (not the
    study's code): its CUSUM, at a point off the calibration grid and with the schedule at
    that load, raises no alarm on the whitened channels in the 2 s before a 3 mm bias and
    alarms on the biased sensor's whitened channel within the issue's 20 ms."""
    from fdcontrol.runtime import Cusum
    from fdcontrol.systems.simulation import runtime_loop
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.ecu import ecu_plant

    section = run.sections.deployable.detection
    saved = load_controller(run.files["controller"])
    assert saved.signals is not None
    assert [s.name for s in saved.signals.r] == ["r_f3", "r_f4", "w_f3", "w_f4"]
    assert [c.h for c in saved.cusum[2:]] == section.h and [
        c.k for c in saved.cusum[2:]
    ] == section.k
    assert len(section.held_out) == len(dr.GRID) + len(dr.OFF_GRID)
    point = dr.Point(0.33, 45.0)
    controller = dr.controller_at(dr.as_controller(run.files["controller"]), point)
    plant = ecu_plant(point.load, point.speed)
    n, onset = 6000, 3000
    d = dr.disturbance(point, n, 1e-3, plant.nd, seed=987_654)
    for sensor in (0, 1):
        f = np.zeros((n, plant.nf))
        f[onset:, sensor] = 0.003
        r = runtime_loop(plant, controller, 1e-3).run(d, f)[5]
        cusum = Cusum(
            k=[c.k for c in saved.cusum],
            h=[c.h for c in saved.cusum],
            mu0=[c.mu0 for c in saved.cusum],
            sigma=[c.sigma for c in saved.cusum],
            reset=True,
        )
        alarms = cusum.run(r[1000:]).alarms
        before = [a for a in alarms if a.sample + 1000 < onset and a.channel >= 2]
        after = [a for a in alarms if a.sample + 1000 >= onset and a.channel == 2 + sensor]
        assert not before
        assert after and after[0].sample + 1000 - onset <= 20


def test_the_report_puts_the_paper_and_the_deployable_controller_side_by_side(run):
    text = run.files["REPORT.md"].read_text()
    table = text.split("## Issue 26's figures")[1].split("\n## ")[0]
    rows = {
        line.split(" | ")[0].lstrip("| "): line.split(" | ")[1:]
        for line in table.splitlines()
        if line.startswith("| ") and not line.startswith("| figure")
    }
    paper_radius, ours_radius = (float(v.strip(" |")) for v in rows[next(iter(rows))])
    section = run.sections.deployable
    assert paper_radius == pytest.approx(section.rows[0].controller_radius, abs=1e-7)
    assert paper_radius > 1 > ours_radius  # the paper's compensator is unstable, ours is not
    assert len(rows) == 8
    isolation = section.detection.isolation
    paper_cell, ours_cell = (v.strip(" |") for v in rows[next(r for r in rows if "single" in r)])
    assert paper_cell == isolation.paper_cell() and ours_cell == isolation.deployable_cell()
    assert "{f_Zl, f_Ul}, {f_Zr, f_Ur} not isolable" in ours_cell
