"""The weighted railway design's report: its sections, time-response figure and REPORT.md part."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fdcontrol.weighted.design import WeightedDesign
from fdcontrol_railway.practical import PracticalQuantities
from fdcontrol_railway.report import INTERNAL, Section

#: File name of the time-response figure.
FIGURE = "weighted_time_responses.png"


@dataclass
class WeightedRow(Section):
    """One weighted design (key ``weighted.designs[]``): γ, the per-block norms of the
    weighted loop (``"z<-d"``: ``W_z z`` from ``d₀``, ...), its controller, seconds."""

    c_rows: str
    states: int
    gamma: float
    gamma_opt: float
    gamma_verified: float
    certified: bool
    channel_norms: dict[str, float]
    controller_states: int
    controller_fastest_mode: float
    seconds: float
    practical: PracticalQuantities
    design: WeightedDesign = field(repr=False, metadata=INTERNAL)
    run: dict | None = field(default=None, repr=False, metadata=INTERNAL)


@dataclass
class WeightedSection(Section):
    """The weighted railway design against the literal design and passive (key
    ``weighted``): printed and kinematic acceleration rows, practical quantities."""

    noise: list[float]
    weights: dict[str, float]
    limits: dict[str, float]
    designs: list[WeightedRow]
    literal: PracticalQuantities | None
    passive: PracticalQuantities
    printed_vs_kinematic_gamma: float

    figure: str = ""
    runs: dict = field(default_factory=dict, repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        return weighted_markdown(self)


def time_figure(path: Path, runs: dict) -> Path:
    """Body-centre acceleration, front actuator force and front stroke against time."""
    from fdcontrol_railway.figures import _pyplot, write_figure

    plt = _pyplot()
    rows = (("z", 0, "Z3c'' (m/s²)"), ("u", 0, "Ul (N)"), ("stroke", 0, "Z3l - Z1l (m)"))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, (key, col, label) in zip(axes, rows, strict=True):
        for i, (name, run) in enumerate(runs.items()):
            if run is not None:
                ax.plot(run["t"], run[key][:, col], lw=0.6, color=f"C{i}", label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Track + sensor noise, no faults: passive, paper-literal, weighted")
    return write_figure(fig, path, dpi=110)


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _practical_rows(name: str, q: PracticalQuantities | None) -> list[str]:
    if q is None:
        return []
    cells = [
        " / ".join(_g(v, 3) for v in q.comfort_wk_rms),
        " / ".join(_g(v, 3) for v in q.force_rms),
        " / ".join(_g(v, 3) for v in q.force_peak) + ("" if q.force_within_limit else " ✗"),
        " / ".join(_g(1e3 * v, 3) for v in q.stroke_rms),
        " / ".join(_g(1e3 * v, 3) for v in q.stroke_peak) + ("" if q.stroke_within_limit else " ✗"),
        " / ".join(_g(1e3 * v, 3) for v in q.residual_error_rms) or "—",
    ]
    return [f"| {name} | " + " | ".join(cells) + " |"]


def weighted_markdown(s: WeightedSection) -> list[str]:
    """``## Weighted design``: weights, γ per row choice, per-block norms, practical table."""
    w = s.weights
    lines = [
        "## Weighted design (sensor noise, effort, ISO 2631-1 Wk, low-pass on e)",
        "",
        f"Sensor noise (one-sided amplitude densities): accelerometers {s.noise[0]:g} "
        f"(m/s²)/√Hz (25 µg/√Hz, a MEMS accelerometer of the ADXL355 class), deflection "
        f"sensors {s.noise[2]:g} m/√Hz (an LVDT resolving 10 µm rms over 10 Hz). Weights: "
        f"W_z = Wk (a-v transition and upward step) / {w['A_REF']} m/s² (ISO 2631-1 'not "
        f"uncomfortable'), W_u = 1/{w['F_REF']:g} N, W_e low-pass {1 / w['E_REF']:g}/m below "
        f"{w['E_BAND_HZ']} Hz to {1 / w['E_HF']:g}/m, W_f = {w['F_SIZE']} m, W_d = √S₁. "
        "Designed by the Riccati γ-iteration on the weighted plant, certified by the "
        "independent H∞ norm of the weighted loop.",
        "",
        "| C rows | states | γ | certified ‖loop‖∞ | W_z z←d | W_u u←d | W_u u←v | W_e e←f | "
        "W_e e←v | controller fastest mode (rad/s) | s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in s.designs:
        n = r.channel_norms
        lines.append(
            f"| {r.c_rows} | {r.states} | {_g(r.gamma, 6)} | {_g(r.gamma_verified, 6)} "
            f"{'✓' if r.certified else '✗'} | {_g(n['z<-d'])} | {_g(n['u<-d'])} | "
            f"{_g(n['u<-v'])} | {_g(n['e<-f'])} | {_g(n['e<-v'])} | "
            f"{_g(r.controller_fastest_mode)} | {r.seconds:.2f} |"
        )
    lines += [
        "",
        f"Printed against kinematic acceleration rows: certified γ differs by "
        f"{100 * s.printed_vs_kinematic_gamma:+.3f} % (once noise and effort make the problem "
        "regular the print's rounding no longer decides γ).",
        "",
        f"Practical quantities on the printed plant, track at 55 m/s plus sensor noise, no "
        f"faults (front / rear, or centre / front / rear for comfort; peaks over one 10 s "
        f"run; ✗ marks a peak above the limits {s.limits['force_N']:g} N, "
        f"{1e3 * s.limits['stroke_m']:g} mm):",
        "",
        "| design | comfort a_w (m/s², Wk) | force RMS (N) | force peak (N) | stroke RMS (mm) "
        "| stroke peak (mm) | residual error RMS (mm) |",
        "|---|---|---|---|---|---|---|",
        *_practical_rows("passive", s.passive),
        *_practical_rows("paper-literal (LMI (12), no noise, no weights)", s.literal),
        *[_practical_rows(f"weighted ({r.c_rows} rows)", r.practical)[0] for r in s.designs],
        "",
        f"![time responses]({FIGURE})",
        "",
    ]
    return lines
