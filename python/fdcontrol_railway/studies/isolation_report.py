"""``fdcontrol study isolation``: run the isolation study and write ``isolation.json``,
``isolation.md`` and the controller file with the bank (``controller_isolation.json``), and
check that the file replays to the in-process residuals and the same attribution."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from fdcontrol import _core
from fdcontrol.controller_file import save_controller
from fdcontrol.detection.signatures import alarm_signature, attribute
from fdcontrol.runtime import Cusum
from fdcontrol.systems.simulation import simulate
from fdcontrol_railway import track
from fdcontrol_railway.studies import isolation as iso


def replay_check(m: iso.Monitor, cal, out: Path, runs: iso.Runs, fault: int, size: float) -> dict:
    """Save the controller with the bank and the calibrated CUSUM, simulate a run with fault
    ``fault`` of ``size``, replay its sensor CSV through ``fdcontrol replay`` and compare the
    residuals and the attribution with the in-process run."""
    dt = m.controller.dt
    names = [f"r{i + 1}" for i in range(m.controller.nr - m.bank.nr)] + list(m.bank.labels)
    path = save_controller(
        out / "controller_isolation.json",
        m.controller,
        signals={"y": list(m.sensors), "u": ["Ul", "Ur"], "r": names},
        cusum=cal.cusum_settings(),
        provenance={"isolation_bank": {"faults": list(m.fault_names), "rows": m.bank.nr}},
    )
    n = runs.samples(dt)
    onset = round(runs.onset / dt)
    f = np.zeros((n, m.plant.nf))
    f[onset:, fault] = size
    sim = simulate(
        m.plant, m.controller, iso.disturbance(m, n, dt, track.TRAIN_SPEED)(424242), f, dt
    )
    csv = out / "isolation_sensors.csv"
    header = "t," + ",".join(m.sensors)
    np.savetxt(csv, np.column_stack([sim.t, sim.y]), delimiter=",", header=header, comments="")
    replayed = out / "isolation_replayed.csv"
    status = _core.replay_main(
        [
            "fdcontrol-replay",
            "--controller",
            str(path),
            "--input",
            str(csv),
            "--output",
            str(replayed),
            "--quiet",
        ],
        (False, False, False),
    )
    r_replay = _columns(replayed, names)

    def decide(r: np.ndarray):
        alarms = Cusum(k=cal.k, h=cal.h, mu0=cal.mu0, sigma=cal.sigma, reset=True).run(r).alarms
        sig, first = alarm_signature(
            [(a.sample, a.channel) for a in alarms],
            m.channels,
            start=onset,
            window=round(iso.WINDOW / dt),
        )
        return attribute(sig, m.bank.structure, first).candidates

    return {
        "file": str(path),
        "status": int(status),
        "max_abs_difference": float(np.max(np.abs(r_replay - sim.r))),
        "max_abs_residual": float(np.max(np.abs(sim.r))),
        "fault": m.fault_names[fault],
        "attributed_in_process": [m.fault_names[j] for j in decide(sim.r)],
        "attributed_replayed": [m.fault_names[j] for j in decide(r_replay)],
    }


def _columns(path: Path, names: list[str]) -> np.ndarray:
    """The columns ``names`` of the replay's CSV output (it also writes the CUSUM statistics
    and an alarm column)."""
    import csv

    with open(path, newline="") as handle:
        rows = csv.reader(handle)
        header = next(rows)
        index = [header.index(name) for name in names]
        return np.array([[float(row[i]) for i in index] for row in rows])


def run(
    controller, out_dir, runs: iso.Runs, *, loads=iso.LOADS, speeds=iso.SPEEDS, progress=print
) -> dict:
    """The whole study for ``controller``; writes the files into ``out_dir``."""
    started = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    structures = iso.structures()
    progress(f"  structures in {time.perf_counter() - started:.0f} s")
    result: dict = {
        "runs": vars(runs),
        "band_rad_s": list(iso.BAND),
        "rate_rad_s": iso.RATE,
        "window_s": iso.WINDOW,
        "sigmas": iso.SIGMAS,
        "false_alarm_target": iso.FALSE_ALARM_RATE,
        "structures": {k: v.as_dict() for k, v in structures.items()},
        "delayed_track": iso.delayed_track_separation(),
        "configurations": {},
    }
    for name in iso.CONFIGURATIONS:
        found = iso.configuration_study(controller, name, runs, loads, speeds, progress)
        m, cal = found.pop("controller_with_bank"), found.pop("cal")
        if name != "paper":
            ul = m.fault_names.index("f_Ul")
            found["replay"] = replay_check(m, cal, out, runs, ul, found["sizes_nominal"][ul])
        result["configurations"][name] = found
    result["seconds"] = time.perf_counter() - started
    (out / "isolation.json").write_text(json.dumps(result, indent=2))
    (out / "isolation.md").write_text("\n".join(markdown(result)) + "\n")
    return result


def _matrix_table(s: dict, kind: str) -> list[str]:
    faults = s["faults"]
    lines = ["| residual blind to | " + " | ".join(faults) + " |", "|---" * (len(faults) + 1) + "|"]
    for p in s["patterns"]:
        row = p[kind]
        if not any(row):
            continue
        label = ", ".join(p["decoupled"]) or "(track only)"
        lines.append(f"| {label} | " + " | ".join(str(v) for v in row) + " |")
    return lines


def non_isolable(s: dict) -> tuple[list[list[str]], list[tuple[str, str]]]:
    """Of a structure (``StructureMatrix.as_dict()``): its groups of more than one fault, and
    the pairs of faults detectable at DC that are not isolable there."""
    f = s["faults"]
    pairs = [
        (f[i], f[j])
        for i in range(len(f))
        for j in range(i + 1, len(f))
        if s["detectable"][i] and s["detectable"][j] and not s["isolable_dc"][i][j]
    ]
    return [g for g in s["groups"] if len(g) > 1], pairs


def markdown(result: dict) -> list[str]:
    """The report section."""
    lines = ["## Fault isolation (`fdcontrol study isolation`)", ""]
    paper = result["structures"]["paper"]
    lines += ["### Structure with the paper's 4 sensors (generic = DC = band)", ""]
    lines += [*_matrix_table(paper, "generic"), ""]
    lines += [f"Non-isolable groups: {paper['groups']}", ""]
    lines += [
        "### With an extra sensor of the sensor study",
        "",
        "| extra | groups (generic and band) | pairs not isolable at DC |",
        "|---|---|---|",
    ]
    for name, s in result["structures"].items():
        if name == "paper":
            continue
        groups, pairs = non_isolable(s)
        dc = [f"{a}/{b}" for a, b in pairs]
        lines.append(f"| {name} | {groups or 'all isolable'} | {', '.join(dc) or '—'} |")
    d = result["delayed_track"]
    lines += [
        "",
        f"Delayed track (one input, {d['delay_s']:.4f} s): smallest relative singular "
        f"value of [G_yd g_Zl g_Ul] over the band {d['min_sv_delayed']:.3g} (independent "
        f"inputs: {d['max_sv_independent']:.2g}).",
        "",
    ]
    for name, c in result["configurations"].items():
        lines += [f"### Monte Carlo: {name} ({', '.join(c['sensors'])})", ""]
        faults = c["bank"]["faults"]
        lines += [
            "| load | speed | " + " | ".join(faults) + " | worst FA/h (95 % high) |",
            "|---" * (len(faults) + 3) + "|",
        ]
        for p in c["points"]:
            cells = []
            for a in p["attribution"]:
                cell = f"{a['right']:.2f}"
                if len(a["group"]) > 1:
                    cell = f"{a['right']:.2f} (group {a['right_group']:.2f})"
                cells.append(cell)
            worst = max(p["false_alarms"], key=lambda r: r["rate"])
            lines.append(
                f"| {p['load']:g} | {p['speed']:g} | "
                + " | ".join(cells)
                + f" | {worst['rate']:.1f} ({worst['high']:.1f}) |"
            )
        u = c["unscheduled_false_alarms"]
        worst = max(r["rate"] for r in u["rates"])
        lines += [
            "",
            f"Bank not scheduled (designed empty, run at load {u['load']:g}, "
            f"{u['speed']:g} m/s): worst false-alarm rate {worst:.1f} /h.",
            "",
        ]
        if "replay" in c:
            r = c["replay"]
            lines += [
                f"Replay of `{Path(r['file']).name}` on a {r['fault']} run: status "
                f"{r['status']}, largest residual difference {r['max_abs_difference']:.2g} "
                f"(residuals up to {r['max_abs_residual']:.3g}); attributed "
                f"{r['attributed_in_process']} in process, {r['attributed_replayed']} "
                "replayed.",
                "",
            ]
    lines.append(f"({result['seconds']:.0f} s)")
    return lines
