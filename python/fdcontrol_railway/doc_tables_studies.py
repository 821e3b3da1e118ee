"""Generators of the study tables of ``docs/evaluation.md`` (detection over the operating
range) and ``docs/isolation.md`` (structure and Monte Carlo), for
:mod:`fdcontrol_railway.doc_tables`.

The Monte-Carlo studies are slow (minutes of CPU) and shared by their tables through
:func:`functools.cache`; the structure tables are quick (rank tests, seconds).
"""

from __future__ import annotations

import functools
import tempfile

import numpy as np

# --- docs/evaluation.md: detection over the operating range ----------------------------------

#: Sizes of the documented run (``python benchmarks/bench_detectors.py --calibration-runs 400
#: --validation-runs 200 --fault-runs 20``: half the default validation), seed 0.
RANGE_SIZES = {"calibration_runs": 400, "validation_runs": 200, "fault_runs": 20}


@functools.cache
def range_study() -> dict:
    """``detection_range.study`` of the paper controller at 1 kHz, as the benchmark runs it."""
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.rate_design import design_for_rate
    from fdcontrol_railway.vehicle import paper_plant

    controller = design_for_rate(paper_plant(), 1e-3).controller
    return dr.study(
        controller,
        seed=0,
        calibration_runs=RANGE_SIZES["calibration_runs"],
        validation_runs=RANGE_SIZES["validation_runs"],
        fault_runs=RANGE_SIZES["fault_runs"],
    )


def range_thresholds_rows() -> list[list[str]]:
    """Per test: its channels, drift ``k`` and the threshold set ``h`` over the grid."""
    from fdcontrol_railway import detection_range as dr

    result = range_study()
    # Residual channels: the fault estimates r_f, then their whitened innovations w_f.
    nr = len(result["tests"]["raw CUSUM"].channels)
    faults = dr.operating_plant(0.0, 55.0).fault_names[:nr]
    label = [f"r_{f}" for f in faults] + [f"w_{f}" for f in faults]
    rows = [["test", "channels", "k (σ)", "h (σ, or GLR log-likelihood)"]]
    for name, det in result["tests"].items():
        k = getattr(det, "k", None)
        ks = "-" if k is None else ", ".join(f"{v:.3g}" for v in k)
        hs = ", ".join(f"{v:.4g}" for v in result["thresholds"][name].h)
        rows.append([name, ", ".join(label[c] for c in det.channels), ks, hs])
    return rows


def range_held_out_rows() -> list[list[str]]:
    """Held-out false alarms/h of the worst channel per point and test, 95 % interval
    (:func:`fdcontrol.detection.calibration.run_rate`)."""
    result = range_study()
    names = list(result["tests"])
    rows = [["point", "on grid", *names]]
    for i, point in enumerate(result["grid"] + result["off_grid"]):
        cells = []
        for name in names:
            w = result["held_out"][name][i].worst
            cells.append(f"{w.rate:.3g} [{w.low:.3g}, {w.high:.3g}]")
        rows.append([str(point), "yes" if point in result["grid"] else "no", *cells])
    return rows


def _span(values, fmt: str) -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}–{hi}"


def range_delay_rows() -> list[list[str]]:
    """Per test and bias size: the best–worst median delay (ms, from the bias's first sample
    to the first alarm of either channel) over the points and sensors, and the range of
    P(miss) (share of runs without an alarm)."""
    from fdcontrol_railway import detection_range as dr

    result = range_study()
    dt = result["runs"].dt
    rows = [["test", *(f"{1e3 * b:g} mm" for b in dr.BIAS_SIZES)]]
    for name, delays in result["delays"].items():
        cells = []
        for size in dr.BIAS_SIZES:
            cases = [v for key, v in delays.items() if key[2] == size]
            medians = [1e3 * dt * float(np.median(found)) for found, _ in cases if found]
            missed = [m / (len(found) + m) for found, m in cases]
            median = "all missed" if not medians else f"median {_span(medians, '{:.0f}')} ms"
            cells.append(f"{median}, P(miss) {_span(missed, '{:.2f}')}")
        rows.append([name, *cells])
    return rows


# --- docs/isolation.md -----------------------------------------------------------------------


@functools.cache
def _structures() -> dict:
    from fdcontrol_railway.studies import isolation as iso

    return {k: v.as_dict() for k, v in iso.structures().items()}


def _short(fault: str) -> str:
    return fault.removeprefix("f_")


def structure_rows() -> list[list[str]]:
    """The structure matrix with the paper's 4 sensors (generic rank): the residual blind to
    the track only and the residual blind to each isolation group (1: the fault shows in
    it). A ``ValueError`` if the DC or band matrix differs (the docs say they agree)."""
    s = _structures()["paper"]
    faults = s["faults"]
    groups = [sorted(g) for g in s["groups"]]
    rows = [["residual blind to", *faults]]
    for p in s["patterns"]:
        if p["decoupled"] and sorted(p["decoupled"]) not in groups:
            continue
        if not (p["generic"] == p["dc"] == p["band"]):
            raise ValueError(f"structure of {p['decoupled']}: generic, DC and band differ")
        label = ", ".join(p["decoupled"]) or "(track only)"
        rows.append([label, *(str(v) for v in p["generic"])])
    return rows


def extra_sensor_rows() -> list[list[str]]:
    """Per extra sensor (set): the non-isolable groups and the pairs not isolable at DC."""
    from fdcontrol_railway.studies.isolation_report import non_isolable

    rows = [["extra sensor(s)", "non-isolable groups (generic, band)", "pairs not isolable at DC"]]
    for name, s in _structures().items():
        if name == "paper":
            continue
        multi, pairs = non_isolable(s)
        dc = [f"{_short(a)}/{_short(b)}" for a, b in pairs]
        groups = ["{" + ", ".join(_short(x) for x in g) + "}" for g in multi]
        sensors, _, note = name.partition(" ")
        label = " + ".join(f"`{x}`" for x in sensors.split("+")) + (f" {note}" if note else "")
        rows.append([label, ", ".join(groups) or "none", ", ".join(dc) or "none"])
    return rows


@functools.cache
def isolation_study() -> dict:
    """``fdcontrol study isolation --workers 2`` with its defaults (the paper controller at
    1 kHz, 100 runs per fault and point, 200 held-out runs per point, seed 0)."""
    from fdcontrol_railway.rate_design import design_for_rate
    from fdcontrol_railway.studies import isolation as iso
    from fdcontrol_railway.studies import isolation_report
    from fdcontrol_railway.vehicle import paper_plant

    controller = design_for_rate(paper_plant(), 1e-3).controller
    with tempfile.TemporaryDirectory(prefix="isolation_") as out:
        return isolation_report.run(
            controller, out, iso.Runs(workers=2), progress=lambda _line: None
        )


def isolation_rows(configuration: str) -> list[list[str]]:
    """Per point: the share of 5σ-bias runs attributed to the right fault (for a fault of a
    non-isolable group, in brackets, to the right group) and the worst bank channel's
    held-out false alarms/h (95 % upper bound in brackets)."""
    c = isolation_study()["configurations"][configuration]
    rows = [["load", "speed", *c["bank"]["faults"], "worst FA/h (95 % high)"]]
    for p in c["points"]:
        cells = []
        for a in p["attribution"]:
            cell = f"{a['right']:.2f}"
            if len(a["group"]) > 1:
                cell += f" ({a['right_group']:.2f})"
            cells.append(cell)
        worst = max(p["false_alarms"], key=lambda r: r["rate"])
        rows.append(
            [
                f"{p['load']:g}",
                f"{p['speed']:g}",
                *cells,
                f"{worst['rate']:.1f} ({worst['high']:.1f})",
            ]
        )
    return rows


@functools.cache
def deployable_isolation_study() -> dict:
    """The isolation Monte Carlo of the deployable controller
    (:func:`fdcontrol_railway.studies.isolation_deployable.study`, default sizes, 2 workers,
    seed 0)."""
    from fdcontrol_railway.studies import isolation_deployable as idp

    return idp.study(runs=idp.McRuns(workers=2), seed=0)


def _share(a: dict) -> str:
    return f"{a['right']:.2f} [{a['right_low']:.2f}, {a['right_high']:.2f}]"


def deployable_isolation_rows() -> list[list[str]]:
    """Per point: the worst bank channel's held-out false alarms/h [95 %] and per fault the
    share of 5σ-bias runs attributed to it alone [95 % Clopper-Pearson]."""
    points = deployable_isolation_study()["points"]
    faults = points[0]["faults"]
    rows = [["point", "on grid", "worst FA/h [95 %]", *faults]]
    for p in points:
        worst = max(p["false_alarms"], key=lambda r: r["rate"])
        high = max(r["high"] for r in p["false_alarms"])
        rows.append(
            [
                str(p["point"]),
                "yes" if p["on_grid"] else "no",
                f"{worst['rate']:.3g} [{worst['low']:.3g}, {high:.3g}]",
                *(_share(a) for a in p["attribution"]),
            ]
        )
    return rows


def deployable_isolation_below_rows() -> list[list[str]]:
    """Every (point, fault) attributed alone in fewer than 95 % of runs: the share, what the
    other runs were given (a tie names its candidates), missed runs, the median delay."""
    from fdcontrol_railway.studies.isolation_deployable import REQUIRED_SHARE

    rows = [
        [
            "point",
            "fault",
            "attributed alone",
            "given instead (share)",
            "missed",
            "median delay (ms)",
        ]
    ]
    for p in deployable_isolation_study()["points"]:
        for a in p["attribution"]:
            if a["right"] >= REQUIRED_SHARE:
                continue
            runs = a["runs"]
            other = ", ".join(f"{k} {v / runs:.2f}" for k, v in a["wrong"].items()) or "-"
            delay = a["median_delay_s"]
            rows.append(
                [
                    str(p["point"]),
                    a["fault"],
                    _share(a),
                    other,
                    f"{a['missed']:.2f}",
                    "-" if delay is None else f"{1e3 * delay:.0f}",
                ]
            )
    return rows


def deployable_isolation_transient_rows() -> list[list[str]]:
    """Per point, for each fault of a pair not isolable at DC: the largest CUSUM statistic of
    the noise-free response to its 5σ bias in the row that sees it only at the onset, against
    that row's threshold (both σ)."""
    points = deployable_isolation_study()["points"]
    cases = [(t["fault"], t["row"]) for t in points[0]["transients"]]
    rows = [["point", *(f"{f} in {r}: CUSUM peak / h" for f, r in cases)]]
    for p in points:
        by_case = {(t["fault"], t["row"]): t for t in p["transients"]}
        cells = [f"{by_case[c]['cusum_peak']:.3g} / {by_case[c]['h']:.3g}" for c in cases]
        rows.append([str(p["point"]), *cells])
    return rows


# --- docs/replay.md: the deployable controller open loop on data it did not produce -------

#: The operating point of the streams (off the design grid) and their length (s; the first
#: :data:`FOREIGN_WARMUP` s are left out of the RMS).
FOREIGN_POINT = (0.27, 55.0)
FOREIGN_SECONDS = 60.0
FOREIGN_WARMUP = 5.0


def foreign_data_rows() -> list[list[str]]:
    """The deployable controller (``deployable.scheduled_controller()`` at the true load) run
    open loop (:meth:`~fdcontrol.runtime.DiscreteController.run_open_loop`: recorded ``y`` and
    ``u`` drive its observer) on fault-free streams of the ECU plant produced by other
    controllers: its fault-estimate error RMS (the residual itself, the faults being zero)
    against the same on the stream of its own loop. Same track and noise seed for every
    stream."""
    from fdcontrol.runtime import DiscreteController
    from fdcontrol.systems.simulation import runtime_loop
    from fdcontrol_railway import deployable
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.ecu import ecu_plant

    load, speed = FOREIGN_POINT
    point = dr.Point(load, speed)
    plant = ecu_plant(load, speed)
    dt = 1e-3
    n, skip = round(FOREIGN_SECONDS / dt), round(FOREIGN_WARMUP / dt)
    scheduled = deployable.scheduled_controller()
    ours = scheduled.at(load)
    m = ours.matrices()
    passive = DiscreteController(
        a=np.zeros((1, 1)),
        b_u=np.zeros((1, m["b_u"].shape[1])),
        b_y=np.zeros((1, m["b_y"].shape[1])),
        c=np.zeros((m["c"].shape[0], 1)),
        d=np.zeros_like(m["d"]),
        c_r=np.zeros((m["c_r"].shape[0], 1)),
        d_ru=np.zeros_like(m["d_ru"]),
        d_ry=np.zeros_like(m["d_ry"]),
        dt=dt,
    )
    producers = [
        ("its own loop (the deployable controller at the true load)", ours),
        (
            f"the same schedule read at {load - 0.1:+.2f} (a load 10 % low)",
            scheduled.at(load - 0.1),
        ),
        (
            f"the unscheduled design (one design at {deployable.UNSCHEDULED_LOAD:+.2f})",
            deployable.unscheduled_controller(),
        ),
        ("passive (no control: u = 0)", passive),
    ]
    d = dr.disturbance(point, n, dt, plant.nd, seed=2026)
    f = np.zeros((n, plant.nf))
    rows = [
        [
            "stream produced by",
            "command RMS of the stream, Ul / Ur (N)",
            "residual error RMS open loop, f3 / f4 (mm)",
            "/ own loop",
        ]
    ]
    own = None
    for name, producer in producers:
        _, _, _, y, u, _ = runtime_loop(plant, producer, dt).run(d, f)
        observer = scheduled.at(load)  # a fresh state for every stream
        assert isinstance(observer, DiscreteController)  # a schedule of discrete designs
        _, r = observer.run_open_loop(y, u)
        error = np.sqrt(np.mean(r[skip:] ** 2, axis=0))
        force = np.sqrt(np.mean(u[skip:] ** 2, axis=0))
        own = error if own is None else own
        rows.append(
            [
                name,
                " / ".join(f"{v:.0f}" for v in force),
                " / ".join(f"{1e3 * v:.4f}" for v in error),
                " / ".join(f"{v:.2f}" for v in error / own),
            ]
        )
    return rows
