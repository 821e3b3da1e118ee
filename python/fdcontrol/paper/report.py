"""``REPORT.md`` of ``fdcontrol reproduce``: each number beside the paper's, and why they differ."""

from __future__ import annotations

from pathlib import Path

from fdcontrol.paper.readings import GammaRow, markdown_table


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _gamma_discussion(rows: list[GammaRow], paper: float, plant: dict) -> list[str]:
    """The paragraph under the γ0 table, from this run's numbers."""
    literal = rows[0]
    lines = []
    if literal.certified and abs(literal.gamma_min - paper) > 0.01 * paper:
        lines.append(
            f"**Not reproduced.** On the matrices exactly as printed, LMI (12) has minimum "
            f"γ ≈ {_g(literal.gamma_min)}, and the reconstructed controller's independently "
            f"computed ‖T_inf‖∞ on the true plant is {_g(literal.gamma_verified)}, against the "
            f"paper's {paper}. We did not tune anything toward the paper's number."
        )
    elif literal.certified:
        lines.append(
            f"Reproduced within 1 %: γ_min = {_g(literal.gamma_min)}, certified controller "
            f"{_g(literal.gamma_verified)}."
        )
    else:
        lines.append(f"The literal reading gave no certified design: {literal.error}")
    certified = [r for r in rows if r.certified]
    if len(certified) > 1:
        low = min(certified, key=lambda r: r.gamma_verified)
        high = max(certified, key=lambda r: r.gamma_verified)
        lines.append("")
        lines.append(
            f"Across the readings below the certified γ ranges from {_g(low.gamma_verified)} "
            f"({low.reading}) to {_g(high.gamma_verified)} ({high.reading}), a factor "
            f"{high.gamma_verified / low.gamma_verified:.3g}. The problem is singular: "
            f"D_21 = [D_d D_f] has rank {plant['rank_d21']} for {plant['ny']} sensors (no "
            f"measurement noise on the others), and z = [{', '.join(plant['regulated_names'])}] "
            "has no control-effort or deflection channel, so γ0 hinges on details below the "
            "print's precision (how consistent the rounded acceleration rows are with the rigid "
            "body, whether D enters z)."
        )
    by_label = {r.reading: r for r in certified}
    pairs = [
        (r, by_label.get(r.reading.replace("D kept (loop shift)", "D = 0 in y")))
        for r in certified
        if "D kept" in r.reading
    ]
    pairs = [(a, b) for a, b in pairs if b is not None]
    if pairs:
        same_min = all(a.gamma_min == b.gamma_min for a, b in pairs)
        worst = max(abs(a.gamma_verified - b.gamma_verified) / a.gamma_verified for a, b in pairs)
        if same_min and worst < 1e-6:
            lines.append("")
            lines.append(
                "The rows 'D kept (loop shift)' and 'D = 0 in y' agree, as they must: the loop "
                "shift designs for exactly the plant with D = 0 in y (identical γ_min) and maps "
                "the controller back exactly, so the true closed loop is the designed one "
                f"(verified norms equal to {worst:.1g} relative)."
            )
    below = [
        r
        for r in certified
        if r.gamma_min is not None and r.gamma_verified < r.gamma_min * (1 - 1e-3)
    ]
    if below:
        lines.append("")
        lines.append(
            "In " + "; ".join(r.reading for r in below) + " the verified norm of the delivered "
            "controller lies below the solver's γ_min: there the LMI minimum is ill-determined "
            "(only an infimum approached along ill-conditioned solutions), and the certified "
            "value is the trustworthy one."
        )
    return lines


def _backoff(rows: list[GammaRow]) -> str:
    ratios = {round(r.gamma / r.gamma_min - 1, 6) for r in rows if r.certified and r.gamma_min}
    return ", ".join(f"{100 * x:g} %" for x in sorted(ratios)) or "no"


def _runtime_intro(literal: GammaRow, design: dict) -> list[str]:
    """Why the simulated controller is not the literal one, and what its free gain did."""
    lines = []
    if literal.certified:
        lines.append(
            f"The literal reading's design has its fastest controller mode at "
            f"{_g(literal.controller_fastest_mode, 3)} rad/s and its slowest closed-loop pole "
            f"at Re λ = {_g(literal.closed_loop_max_real_pole, 3)} 1/s. Before the loop shift "
            f"(the controller for y₀ = y − D u) its fastest mode is "
            f"{_g(literal.shifted_fastest_mode, 3)} rad/s: the smallest singular value of "
            f"I + D̂₀ D is {_g(literal.loop_shift_margin, 3)}, and the nearly ill-posed "
            "algebraic loop between the controller's feedthrough and the actuators' direct "
            "effect on the accelerometers is what speeds the true controller up."
        )
        lines.append("")
    if design["b_u_max_abs"] == 0.0:
        gain = (
            "B̂u = 0 was kept: Ā is already Hurwitz (max Re λ = "
            f"{_g(design['controller_max_real_pole'], 3)} 1/s), so the observer is stable "
            "on measured data as it is."
        )
    else:
        gain = (
            f"The free gain B̂u of Lemma 3.2 moves the observer's slowest pole from Re λ = "
            f"{_g(design['controller_max_real_pole'], 3)} to "
            f"{_g(design['observer_max_real_pole'], 3)} 1/s, so that it is stable on measured "
            "data without changing the closed loop."
        )
    lines.append(
        f"The simulated controller confines the closed-loop poles to Re λ ≤ "
        f"−{design['alpha']} 1/s and |λ| ≤ {design['rho']:g} rad/s (Chilali–Gahinet regions "
        f"in the same LMI). {gain}"
    )
    return lines


def _cusum_paragraph(det: dict) -> list[str]:
    """How the CUSUM was tuned, with the comparison against the textbook tuning."""
    tau = det["correlation_time_seconds"]
    floored = [h == det["h_floor"] for h in det["h"]]
    h_words = (
        f"(floored at {det['h_floor']:g}, where Siegmund's ARL at h = {det['h_floor']:g} "
        "already exceeds the target)"
        if any(floored)
        else ""
    )
    return [
        "The runtime's two-sided CUSUM runs on every sample of each residual, standardised "
        "by mu0, sigma from an independent fault-free run (different track seed): "
        f"sigma = {', '.join(_g(v, 3) for v in det['sigma'])} m. Drift "
        f"k = MIN_FAULT / (2 sigma) = {', '.join(_g(v, 3) for v in det['k'])} (tuned to a "
        f"{det['min_fault'] * 100:g} cm sensor fault); threshold "
        f"h = {', '.join(_g(v, 3) for v in det['h'])} from a false-alarm target of one per "
        f"{det['false_alarm_target_seconds']:g} s per channel by Siegmund's approximation "
        f"{h_words}. No reset: one alarm per upward crossing of h.",
        "",
        "Siegmund's approximation assumes independent samples; the fault-free residual "
        f"decorrelates in about {tau * 1e3:.3g} ms = {tau / det['dt']:.0f} samples. With the "
        f"textbook k = {det['textbook_k']} (and h = {_g(det['textbook_h'], 3)} from the same "
        "target) the fault-free run raises "
        f"{det['textbook_false_alarms_fault_free']} false alarms (with reset).",
    ]


def write_markdown(path: Path, report: dict, files: dict[str, Path]) -> Path:
    """Write the Markdown report for ``report`` (the content of ``report.json``)."""
    rows = [GammaRow(**row) for row in report["gamma_table"]]
    literal = rows[0]
    design = report["design"]
    sim = report["simulation"]
    ride = report["ride"]
    det = report["detection"]
    track = report["residual_tracking"]
    names = ride["names"]

    lines = [
        "# Reproduction of Section IV (Li, Zolotas, Jaimoukha, Grigoriadis)",
        "",
        f"fdcontrol {report['fdcontrol_version']}, seed {report['seed']}. Every number here was "
        "computed by this run; `report.json` holds them all.",
        "",
        "## γ0",
        "",
        "| quantity | paper | fdcontrol |",
        "|---|---|---|",
        f"| γ0, literal reading (printed matrices, D by loop shift, proper controller) "
        f"| {report['gamma_paper']} | LMI minimum {_g(literal.gamma_min)}; certified "
        f"controller {_g(literal.gamma_verified)} |",
        "",
        *_gamma_discussion(rows, report["gamma_paper"], report["plant"]),
        "",
        markdown_table(rows),
        "",
        f"Physical-parameter vehicle (`vehicle_plant()`): γ_min "
        f"{_g(report['vehicle_plant']['gamma_min'])}, certified "
        f"{_g(report['vehicle_plant']['gamma_verified'])}.",
        "",
        f"γ_min: minimum of LMI (12) from {literal.solver}; γ (bound): the delivered design "
        f"({_backoff(rows)} back-off); γ verified: H∞ norm of T_inf (9) of the closed loop of "
        "the true plant and the reconstructed controller, by the Hamiltonian level-set method. "
        "Only certified rows are results.",
        "",
        "## The runtime design",
        "",
        *_runtime_intro(literal, design),
        "",
        "| quantity | value |",
        "|---|---|",
        f"| γ_min with the pole region | {_g(design['gamma_min'])} |",
        f"| γ (bound) / γ verified | {_g(design['gamma'])} / {_g(design['gamma_verified'])} |",
        f"| ‖T_zd‖∞, ‖T_zf‖∞, ‖[T_ed T_ef]‖∞ | {_g(design['hinf_zd'])}, "
        f"{_g(design['hinf_zf'])}, {_g(design['hinf_e'])} |",
        f"| closed loop: max Re λ, max abs(λ) | {_g(design['closed_loop_max_real_pole'])} 1/s, "
        f"{_g(design['closed_loop_fastest_pole'])} rad/s |",
        f"| controller: fastest mode, max Re λ | {_g(design['controller_fastest_mode'])} rad/s, "
        f"{_g(design['controller_max_real_pole'])} 1/s |",
        f"| observer Â (with B̂u): max Re λ | {_g(design['observer_max_real_pole'])} 1/s |",
        f"| cond(I − XY) | {_g(design['cond_i_minus_xy'], 3)} |",
        f"| synthesis time | {design['seconds']:.1f} s ({design['solver']}) |",
        "",
        "## Simulation (Figure 3)",
        "",
        f"Sampled-data loop through the Rust runtime at dt = {sim['dt']:g} s (rule: "
        f"{sim['rule']}; fastest mode {_g(sim['fastest_mode'])} rad/s), spectral radius "
        f"{sim['sampled_loop_spectral_radius']:.9f} (stable; at 1 kHz it would be "
        f"{sim['sampled_loop_spectral_radius_1khz']:.6f}), {sim['duration']:g} s. Track: "
        f"white vertical velocity of one-sided density 2π²·Ar·v = "
        f"{_g(sim['track']['density'])} (m/s)²/Hz (v = {sim['track']['speed']} m/s, "
        f"Ar = {sim['track']['roughness']} m), i.e. sample standard deviation "
        f"{_g(sim['track']['sample_std'])} m/s at this dt; rear input delayed by "
        f"{sim['track']['rear_delay']:.6g} s. Faults: f3 = "
        f"{sim['faults']['f3']['magnitude']:+g} m from {sim['faults']['f3']['time']} s, "
        f"f4 = {sim['faults']['f4']['magnitude']:+g} m from {sim['faults']['f4']['time']} s "
        "(the paper calls f4 a negative unit step and gives no magnitude for the f3 jump"
        + ("; a unit jump is assumed)." if abs(sim["faults"]["f3"]["magnitude"]) == 1 else ")."),
        "",
        "| RMS (m/s²) | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
        "| passive (u = 0) | " + " | ".join(_g(v) for v in ride["rms_passive"]) + " |",
        "| active, no faults | " + " | ".join(_g(v) for v in ride["rms_active_fault_free"]) + " |",
        "| active, faults f3, f4 | " + " | ".join(_g(v) for v in ride["rms_active_faulty"]) + " |",
        "",
        "The paper states that the design 'does not significantly lose acceptable control "
        "performance when faults occur'; compare the last two rows (the paper gives no "
        "numbers). ![Figure 3](fig3_regulated_outputs.png)",
        "",
        "## Residuals and detection (Figure 4)",
        "",
        f"Residual minus fault, after {track['settling']} s of settling after each event "
        "(m; channels f3, f4):",
        "",
        "| interval (s) | max abs error | RMS error |",
        "|---|---|---|",
    ]
    for item in track["intervals"]:
        lines.append(
            f"| {item['from']:.2f} – {item['to']:.2f} | "
            + ", ".join(_g(v, 3) for v in item["max_abs_error"])
            + " | "
            + ", ".join(_g(v, 3) for v in item["rms_error"])
            + " |"
        )
    lines += [
        "",
        *_cusum_paragraph(det),
        "",
        "| event | alarm channel, direction | alarm time (s) | detection delay (s) |",
        "|---|---|---|---|",
    ]
    for event, hit in det["first_alarm_after"].items():
        if hit is None:
            lines.append(f"| {event} | none | — | — |")
        else:
            lines.append(
                f"| {event} | {hit['channel']} ({hit['direction']}, expected "
                f"{hit['expected_direction']}) | {hit['alarm_time']:.4f} | {hit['delay']:.4f} |"
            )
    lines += [
        "",
        f"False alarms: {det['false_alarms_fault_free']} in the fault-free run, "
        f"{det['alarms_before_first_fault']} before the first fault "
        f"({sim['faults']['f3']['time']} s) in the faulty run, "
        f"{det['alarms_before_own_fault']} on a channel before its own fault (isolation). "
        "The paper says the "
        "residual 'can perfectly indicate occurring faults'. ![Figure 4](fig4_residuals.png)",
        "",
        "## Replay",
        "",
        "The saved controller replayed on the simulated sensor stream:",
        "",
        "```sh",
        "cargo build --release -p fdcontrol-cli",
        f"target/release/fdcontrol-replay --controller {files['controller']} "
        f"--input {files['sensors']} --output replay.csv",
        "```",
        "",
    ]
    replay = report.get("replay")
    if replay:
        lines.append(replay["summary"])
        lines.append("")
    lines += [
        "## Timings",
        "",
        "| step | seconds |",
        "|---|---|",
        *[f"| {s['name']} | {s['seconds']:.1f} |" for s in report.get("steps", [])],
        "",
        "## Files",
        "",
        *[f"- `{name}`: {p}" for name, p in files.items()],
        "",
    ]
    path.write_text("\n".join(lines))
    return path
