"""Isolation for the deployable controller: the ECU fault plant against ``ecu_plant`` (built
by other code), its structure against the normal-rank test and a direct SVD, and the done-when
row made from the computed structure."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fdcontrol.detection.isolation import rank_isolable
from fdcontrol.detection.structure import transfer_at
from fdcontrol_railway.deployable_isolation import (
    BOGIE_SENSORS,
    IsolationStatement,
    StructureCase,
    ecu_fault_plant,
    ecu_load_cell_plant,
    ecu_sim_plant,
    isolation_statement,
    structure_of,
)
from fdcontrol_railway.ecu import ACTUATOR_TAU, ecu_plant
from fdcontrol_railway.sensors import PAPER_SENSORS


@pytest.mark.parametrize(("load", "speed"), [(0.0, 30.0), (0.33, 65.0)])
def test_the_simulated_fault_plant_is_the_ecu_plant_on_the_paper_sensors(load, speed):
    ours, theirs = ecu_sim_plant(PAPER_SENSORS, load, speed), ecu_plant(load, speed)
    for name in ("A", "B", "Bd", "C", "D", "Dd"):
        np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-12)
    # the actuator faults are the command's columns (behind the lag), the sensor faults add to y
    np.testing.assert_array_equal(ours.Bf[:, 4:], ours.B)
    np.testing.assert_array_equal(ours.Df[:, 4:], np.zeros((4, 2)))
    np.testing.assert_array_equal(ours.Df[:, :4], np.eye(4))


def test_the_actuator_fault_reaches_the_sensors_through_the_lag():
    lagged, direct = ecu_fault_plant(PAPER_SENSORS), ecu_fault_plant(PAPER_SENSORS, tau=0.0)
    for s in (0.7j, 3.0 + 20j, 150j):
        g_lag = transfer_at(lagged.A, lagged.Bf[:, 4:], lagged.C, lagged.Df[:, 4:], s)
        g_force = transfer_at(direct.A, direct.Bf[:, 4:], direct.C, direct.Df[:, 4:], s)
        np.testing.assert_allclose(g_lag, g_force / (1 + ACTUATOR_TAU * s), rtol=1e-9)


@pytest.mark.parametrize("sensors", [PAPER_SENSORS, BOGIE_SENSORS])
def test_ecu_structure_groups_agree_with_the_normal_rank_test(sensors):
    plant = ecu_fault_plant(sensors, load=0.2)
    s = structure_of(plant)
    for i, j in itertools.combinations(range(plant.nf), 2):
        assert bool(s.isolable[i, j]) == rank_isolable(plant, i, j, [0, 1]), (i, j)
    names = s.group_names()
    if sensors == PAPER_SENSORS:
        assert names == [["f_Z3l''"], ["f_Z3r''"], ["f_Zl", "f_Ul"], ["f_Zr", "f_Ur"]]
    else:
        assert all(len(g) == 1 for g in names) and len(names) == 8


def test_the_tie_is_a_rank_deficiency_at_every_frequency_by_svd():
    """[G_yd g_Zl g_Ul] has rank 3 with the paper's sensors (the tie) and 4 with the bogie
    accelerometers, on the frequency axis, by a direct SVD of the frequency response."""
    for sensors, rank in ((PAPER_SENSORS, 3), (BOGIE_SENSORS, 4)):
        plant = ecu_fault_plant(sensors, load=0.4)
        zl, ul = plant.fault_names.index("f_Zl"), plant.fault_names.index("f_Ul")
        for w in (0.5, 6.0, 60.0):
            gd = transfer_at(plant.A, plant.Bd, plant.C, plant.Dd, 1j * w)
            gf = transfer_at(plant.A, plant.Bf, plant.C, plant.Df, 1j * w)[:, [zl, ul]]
            m = np.hstack([gd, gf])
            m = m / np.linalg.norm(m, axis=0)
            sv = np.linalg.svd(m, compute_uv=False)
            assert int(np.sum(sv > 1e-8 * sv[0])) == rank, (sensors, w, sv)


def _dc_rank(plant, b, d) -> int:
    """Rank of the system matrix ``[[−A, B], [C, D]]`` at s = 0 (SVD, relative 1e-9; the
    vehicle's ``A`` is singular, so not through ``A⁻¹``), columns scaled to unit norm."""
    m = np.block([[-plant.A, b], [plant.C, d]])
    norms = np.linalg.norm(m, axis=0)
    sv = np.linalg.svd(m / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return int(np.sum(sv > 1e-9 * sv[0]))


def test_load_cells_separate_an_actuator_bias_from_the_deflection_bias_at_dc():
    """At DC the pair (f_Zl, f_Ul) adds one to the rank of the track's system matrix on the
    ECU plant's 4 sensors and with the bogie accelerometers too (they see only the onset), two
    with a load cell on each actuator (numpy, independent of the structure matrix)."""
    cases = (
        (ecu_fault_plant(PAPER_SENSORS, 0.4), 1),
        (ecu_fault_plant(BOGIE_SENSORS, 0.4), 1),
        (ecu_load_cell_plant(PAPER_SENSORS, 0.4), 2),
    )
    for plant, added in cases:
        faults = [plant.fault_names.index(f) for f in ("f_Zl", "f_Ul")]
        track = _dc_rank(plant, plant.Bd, plant.Dd)
        both = _dc_rank(
            plant,
            np.hstack([plant.Bd, plant.Bf[:, faults]]),
            np.hstack([plant.Dd, plant.Df[:, faults]]),
        )
        assert both - track == added, (plant.output_names, track, both)
    cells = ecu_load_cell_plant(PAPER_SENSORS, 0.4)
    assert cells.fault_names[-2:] == ("f_F_l", "f_F_r")
    np.testing.assert_array_equal(cells.Df[-2:, -2:], np.eye(2))


def _case(groups, dc=()):
    return StructureCase("p", ["y"], [0.0], [groups], [list(dc)])


def test_the_done_when_row_is_made_from_the_structure():
    from fdcontrol_railway.deployable_detection import done_when_markdown

    computed = isolation_statement(loads=(0.0,))
    assert "{f_Zl, f_Ul}, {f_Zr, f_Ur} not isolable" in computed.paper_cell()
    assert "4 sensors: {f_Zl, f_Ul}, {f_Zr, f_Ur} not isolable" in computed.deployable_cell()
    assert "all 8 faults isolable; not at DC: f_Zl/f_Ul, f_Zr/f_Ur" in computed.deployable_cell()
    # a different structure gives a different row
    alone = [[f] for f in ("f_Z3l''", "f_Z3r''", "f_Zl", "f_Zr", "f_Ul", "f_Ur")]
    tied = [["f_Z3l''", "f_Z3r''"], ["f_Zl"], ["f_Zr"], ["f_Ul"], ["f_Ur"]]
    other = IsolationStatement(
        _case(alone), _case(tied), _case(alone, [["f_Zl", "f_Ul"]]), _case(tied)
    )
    assert other.paper_cell().endswith(": all 6 faults isolable")
    assert "4 sensors: {f_Z3l'', f_Z3r''} not isolable" in other.deployable_cell()
    assert (
        "all 6 faults isolable; not at DC: f_Zl/f_Ul; with a load cell" in other.deployable_cell()
    )
    assert other.deployable_cell().endswith("{f_Z3l'', f_Z3r''} not isolable")
    assert computed.deployable_cell().endswith(
        "not a sensor-study candidate): all 8 faults isolable"
    )

    from types import SimpleNamespace

    row_of = dict(
        controller_radius=0.9,
        unstable_loops=0,
        loops=1,
        residual_error_rms_measured_load=1e-4,
        force_rms=900.0,
    )
    rows = [SimpleNamespace(**row_of) for _ in range(3)]
    check = SimpleNamespace(
        rows=rows, ships="the scheduled controller", check_lags_ms=[0.0], check_loads=[0.0]
    )
    check.load_errors = [0.0]
    detection = SimpleNamespace(
        false_alarm_rate=10.0,
        worst_rate=0.0,
        points_proved=1,
        held_out=[1],
        worst_high=7.4,
        worst_median_delay={"1 mm": 0.01, "3 mm": 0.004},
        controller_file="controller.json",
        isolation=other,
    )
    paper = SimpleNamespace(
        result={"calibration": {"validated": [{"rate": 4.0, "low": 0.1, "high": 22.3}]}}
    )
    paper.result["detections"] = []
    lines = done_when_markdown(check, detection, paper)  # type: ignore[arg-type]
    row = next(line for line in lines if line.startswith("| single faults"))
    assert other.paper_cell() in row and other.deployable_cell() in row
    detection.isolation = None
    assert not any(
        line.startswith("| single faults")
        for line in done_when_markdown(check, detection, paper)  # type: ignore[arg-type]
    )


# --- the Monte Carlo for the deployable controller (small cases) ---------------------------


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (97, 100), (100, 100)])
def test_clopper_pearson_is_scipys_exact_interval(k, n):
    import scipy.stats

    from fdcontrol_railway.studies.isolation_deployable import clopper_pearson

    ci = scipy.stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


@pytest.fixture(scope="module")
def schedule():
    from fdcontrol_railway import deployable

    return deployable.scheduled_controller()


def test_the_bank_on_the_ecu_plant_is_blind_to_the_track_in_the_deployable_loop(schedule):
    """Noise-free, track only, in closed loop with the schedule: the bank designed with the
    actuators leaves a small fraction of a 5σ bias's largest response (on Zl); the same bank
    designed without the actuators (the plant of the paper controller's study) leaks more
    (about 5 times)."""
    from fdcontrol.detection.residual_bank import append_bank, design_bank
    from fdcontrol.systems.simulation import runtime_loop
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.studies import isolation as iso
    from fdcontrol_railway.studies import isolation_deployable as idp

    point = dr.Point(0.3, 65.0)
    m = idp.monitor_at(schedule, point, None, 1e-3)
    n = 4000
    d = dr.disturbance(point, n, 1e-3, m.plant.nd, seed=5)
    d[:, 2:] = 0.0  # no sensor noise
    f = np.zeros((n, m.plant.nf))
    sizes = idp.fault_sizes(m, idp.McRuns(sizes=1, samples=4000), seed=1)
    step = np.zeros((n, m.plant.nf))
    step[2000:, 2] = sizes[2]  # a 5σ bias on Zl
    ch = list(m.channels)

    def leak(controller) -> float:
        track = runtime_loop(m.plant, controller, 1e-3).run(d, f)[5][1000:, ch]
        fault = runtime_loop(m.plant, controller, 1e-3).run(0 * d, step)[5][2000:, ch]
        seen = m.bank.structure[:, 2].astype(bool)
        return float(np.max(np.abs(track)) / np.max(np.abs(fault[:, seen])))

    ours = leak(m.controller)
    without = design_bank(
        ecu_fault_plant(BOGIE_SENSORS, point.load, tau=0.0),
        disturbances=[0, 1],
        rate=iso.RATE,
        band=iso.BAND,
        noise=iso.noise_densities(BOGIE_SENSORS),
    ).discretize(1e-3, "tustin")
    other = leak(append_bank(dr.controller_at(schedule, point), without))
    assert ours < 1e-2
    assert other > 3 * ours


def test_range_thresholds_hold_on_their_calibration_runs_and_are_tight(schedule):
    """Recount the alarms with the runtime's CUSUM on re-simulated calibration runs: at most
    the allowed count at every grid point at ``h``, and above it somewhere just below ``h``."""
    from fdcontrol.runtime import Cusum
    from fdcontrol_railway.studies import isolation_deployable as idp

    runs = idp.McRuns(standardise=2, calibration=6, sizes=1, samples=3000, warmup=500)
    runs = idp.McRuns(**{**vars(runs), "onset": 1000, "fault_samples": 2000})
    cal = idp.calibrate(schedule, runs, seed=11)
    det = cal.detector
    allowed = idp.FALSE_ALARM_RATE / idp.MARGIN * runs.calibration * runs.hours
    below = np.zeros(len(cal.h), dtype=bool)
    for i, point in enumerate(idp.GRID):
        m = idp.monitor_at(schedule, point, cal.sizes_reference, runs.dt)
        rs = idp._free_runs(m, runs, range(11 + 10**6 * i, 11 + 10**6 * i + runs.calibration))

        def count(h, rs=rs) -> np.ndarray:
            total = np.zeros(len(h), dtype=int)
            for r in rs:
                for a in (
                    Cusum(k=det.k, h=h, mu0=det.mu0, sigma=det.sigma, reset=True).run(r).alarms
                ):
                    total[a.channel] += 1
            return total

        assert np.all(count(cal.h) <= allowed)
        below |= count(cal.h * (1 - 1e-6)) > allowed
    assert np.all(below | (cal.h < 1e-9))


def test_five_sigma_biases_are_found_and_never_given_to_a_fault_outside_their_dc_pair(
    schedule,
):
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.studies import isolation_deployable as idp

    runs = idp.McRuns(standardise=2, calibration=4, validation=2, faults=4, sizes=1)
    result = idp.study(schedule, runs, points=[dr.Point(0.25, 45.0)], seed=3)
    (point,) = result["points"]
    assert [a["fault"] for a in point["attribution"]] == list(point["faults"])
    pairs = {"f_Ul": "f_Zl", "f_Ur": "f_Zr", "f_Zl": "f_Ul", "f_Zr": "f_Ur"}
    for a in point["attribution"]:
        assert a["missed"] == 0.0, a
        pair = pairs.get(a["fault"])
        allowed = set() if pair is None else {f"{pair}/{a['fault']}", f"{a['fault']}/{pair}"}
        assert set(a["wrong"]) <= allowed, a
        assert a["right_low"] <= a["right"] <= a["right_high"]
    sensors = [a for a in point["attribution"] if a["fault"] in ("f_Z3l''", "f_Zl", "f_Zr")]
    assert all(a["right"] == 1.0 for a in sensors)


def test_dc_transients_are_the_cusum_of_the_noise_free_onset_by_numpy(schedule):
    from fdcontrol.systems.simulation import runtime_loop
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.studies import isolation_deployable as idp

    runs = idp.McRuns(standardise=2, calibration=2, sizes=1, samples=3000, warmup=500)
    runs = idp.McRuns(**{**vars(runs), "onset": 1000, "fault_samples": 2500})
    cal = idp.calibrate(schedule, runs, seed=2)
    m = idp.monitor_at(schedule, dr.Point(0.3, 65.0), cal.sizes_reference, runs.dt)
    sizes = idp.fault_sizes(m, runs, seed=4)
    found = idp.dc_transients(m, cal, sizes, runs)
    assert {(t["fault"], t["row"]) for t in found} == {
        ("f_Zl", "r_not[f_Ul]"),
        ("f_Zr", "r_not[f_Ur]"),
        ("f_Ul", "r_not[f_Zl]"),
        ("f_Ur", "r_not[f_Zr]"),
    }
    det = cal.detector
    for t in found:
        j, i = m.plant.fault_names.index(t["fault"]), list(m.bank.labels).index(t["row"])
        f = np.zeros((runs.fault_samples, m.plant.nf))
        f[runs.onset :, j] = sizes[j]
        r = runtime_loop(m.plant, m.controller, runs.dt).run(
            np.zeros((runs.fault_samples, m.plant.nd)), f
        )[5][:, m.channels[i]]
        z, k = r / det.sigma[i], det.k[i]
        g_pos = g_neg = peak = 0.0
        for v in z:
            g_pos, g_neg = max(0.0, g_pos + v - k), max(0.0, g_neg - v - k)
            peak = max(peak, g_pos, g_neg)
        assert t["cusum_peak"] == pytest.approx(peak, rel=1e-9, abs=1e-12)
        assert t["peak_sigma"] == pytest.approx(np.max(np.abs(z)), rel=1e-12)
        assert t["h"] == cal.h[i]
