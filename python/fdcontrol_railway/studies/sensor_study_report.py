"""The sensor study's answer and files: scores per subset, Pareto fronts, the cheapest sets
that reach given levels, ``study.json``, ``study.md`` and ``pareto.png``.

A subset is scored per hypothesis family:

- ``"deflection"``: its design for the paper's hypothesis (both deflection sensors may fail);
- ``"each sensor in turn"``: the worst, over its sensors, of the designs where that sensor
  may fail (a subset counts only when every one of them was designed).

The control level is ``‖T_zd‖∞`` (track and noise to the body accelerations), the diagnosis
level ``‖[T_ed T_ef]‖∞`` (the fault-estimation error), both certified on the true loop.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from fdcontrol_railway.figures import _pyplot, write_figure
from fdcontrol_railway.sensors import PAPER_SENSORS
from fdcontrol_railway.studies.sensor_study import StudyConfig, StudyRow

FAMILIES = ("deflection", "each sensor in turn")
#: Default levels, as multiples of the paper's four sensors' ‖T_zd‖ and ‖[T_ed T_ef]‖ in
#: the same family: as good as the paper's set (within 5 %), within 50 %, within 2x.
LEVEL_FACTORS = ((1.05, 1.05), (1.5, 1.5), (2.0, 2.0))


@dataclass(frozen=True)
class SubsetScore:
    """A subset's numbers in one hypothesis family (worst case over its rows)."""

    sensors: tuple[str, ...]
    family: str
    cost: float
    gamma: float
    hinf_zd: float
    hinf_e: float
    rms_z: float
    rms_u: float

    @property
    def is_paper(self) -> bool:
        """The paper's four sensors."""
        return set(self.sensors) == set(PAPER_SENSORS)


def scores(rows: Sequence[StudyRow]) -> list[SubsetScore]:
    """Every subset's score in each family where all its rows were designed."""
    groups: dict[tuple, list[StudyRow]] = {}
    for row in rows:
        p = row.planned
        family = FAMILIES[0] if p.hypothesis == "deflection" else FAMILIES[1]
        groups.setdefault((p.sensors, family), []).append(row)
    out = []
    for (sensors, family), members in groups.items():
        if any(r.status != "designed" for r in members):
            continue
        d = [r.design() for r in members]
        out.append(
            SubsetScore(
                sensors,
                family,
                members[0].planned.cost,
                gamma=max(v["gamma_verified"] for v in d),
                hinf_zd=max(v["hinf_zd"] for v in d),
                hinf_e=max(v["hinf_e"] for v in d),
                rms_z=max(max(v["ride"]["rms_z"]) for v in d),
                rms_u=max(max(v["ride"]["rms_u"]) for v in d),
            )
        )
    return out


def pareto(items: Sequence[SubsetScore], metric: str) -> list[SubsetScore]:
    """The subsets no other beats in both cost and ``metric`` (lower is better), by cost."""
    front, best = [], math.inf
    for s in sorted(items, key=lambda s: (s.cost, getattr(s, metric), len(s.sensors))):
        if getattr(s, metric) < best:
            front.append(s)
            best = getattr(s, metric)
    return front


def cheapest(items: Sequence[SubsetScore], control: float, diagnosis: float) -> list[SubsetScore]:
    """The least-cost subsets with ``‖T_zd‖ <= control`` and ``‖[T_ed T_ef]‖ <= diagnosis``."""
    ok = [s for s in items if s.hinf_zd <= control and s.hinf_e <= diagnosis]
    if not ok:
        return []
    low = min(s.cost for s in ok)
    return sorted((s for s in ok if s.cost <= low), key=lambda s: (s.hinf_zd, s.hinf_e))


def answer(rows: Sequence[StudyRow]) -> list[dict]:
    """Per family and level (:data:`LEVEL_FACTORS` times the paper set's): cheapest sets."""
    found: list[dict[str, Any]] = []
    all_scores = scores(rows)
    for family in FAMILIES:
        items = [s for s in all_scores if s.family == family]
        ref = next((s for s in items if s.is_paper), None)
        if ref is None:
            found.append({"family": family, "reason": "the paper's four sensors were not designed"})
            continue
        for fc, fd in LEVEL_FACTORS:
            control, diagnosis = fc * ref.hinf_zd, fd * ref.hinf_e
            best = cheapest(items, control, diagnosis)
            found.append(
                {
                    "family": family,
                    "control_level": control,
                    "diagnosis_level": diagnosis,
                    "factors": [fc, fd],
                    "reference_cost": ref.cost,
                    "cheapest": [asdict(s) for s in best],
                }
            )
    return found


# --------------------------------------------------------------------------- files


def write_study(out_dir: str | Path, config: StudyConfig, rows: Sequence[StudyRow]) -> dict:
    """Write ``study.json``, ``study.md`` and ``pareto.png`` into ``out_dir``; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    items = scores(rows)
    doc = {
        "config": _config_record(config),
        "rows": [r.record() for r in rows],
        "pareto": {
            f: {
                m: [asdict(s) for s in pareto([s for s in items if s.family == f], m)]
                for m in ("gamma", "hinf_e")
            }
            for f in FAMILIES
        },
        "answer": answer(rows),
    }
    paths = {"json": out / "study.json", "markdown": out / "study.md", "figure": out / "pareto.png"}
    paths["json"].write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    paths["markdown"].write_text(markdown(doc), encoding="utf-8")
    pareto_figure(paths["figure"], items)
    return paths


def _config_record(config: StudyConfig) -> dict:
    return {
        "max_size": config.max_size,
        "subsets": None if config.subsets is None else [list(s) for s in config.subsets],
        "hypotheses": list(config.hypotheses),
        "sensors": [asdict(s) for s in config.catalogue],
        "params": None if config.params is None else asdict(config.params),
        "noise": config.noise,
        "synthesis": dict(config.synthesis),
        "duration": config.duration,
        "seed": config.seed,
    }


def _num(x) -> str:
    return "—" if x is None else f"{x:.4g}"


def _table(doc: dict) -> list[str]:
    lines = [
        "| sensors | hypothesis | cost | status | γ verified | ‖T_zd‖ | ‖T_zf‖ | ‖[T_ed T_ef]‖ "
        "| RMS z max (m/s²) | RMS u max (N) | s | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        d, st = r["design"], r["structure"]
        note = "; ".join(st["reasons"] + st["notes"]) if r["status"] != "failed" else r["error"]
        vals = (
            [d.get(k) for k in ("gamma_verified", "hinf_zd", "hinf_zf", "hinf_e")]
            if d
            else [None] * 4
        )
        ride = [max(d["ride"]["rms_z"]), max(d["ride"]["rms_u"])] if d else [None, None]
        lines.append(
            f"| {', '.join(r['sensors'])} | {r['hypothesis']} | {r['cost']:g} | {r['status']} | "
            + " | ".join(_num(v) for v in vals + ride)
            + f" | {r['seconds']:.2f} | {note} |"
        )
    return lines


def _answer_lines(doc: dict) -> list[str]:
    lines = []
    for a in doc["answer"]:
        if "reason" in a:
            lines.append(f"- {a['family']}: no answer ({a['reason']}).")
            continue
        head = (
            f"- {a['family']}, ‖T_zd‖ <= {a['control_level']:.4g} and ‖[T_ed T_ef]‖ <= "
            f"{a['diagnosis_level']:.4g} ({a['factors'][0]:g}x / {a['factors'][1]:g}x the "
            f"paper's set, cost {a['reference_cost']:g}): "
        )
        if not a["cheapest"]:
            lines.append(head + "no studied set reaches it.")
            continue
        sets = "; ".join(
            f"{{{', '.join(s['sensors'])}}} (‖T_zd‖ {s['hinf_zd']:.4g}, ‖e‖ {s['hinf_e']:.4g})"
            for s in a["cheapest"]
        )
        lines.append(head + f"cost {a['cheapest'][0]['cost']:g}: {sets}.")
    return lines


def markdown(doc: dict) -> str:
    """``study.md``: the answer, the Pareto fronts and the whole table."""
    c = doc["config"]
    counts: dict[str, int] = {}
    for r in doc["rows"]:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    lines = [
        "# Which sensors? The sensor-configuration study",
        "",
        f"{len(doc['rows'])} rows ({', '.join(f'{v} {k}' for k, v in sorted(counts.items()))}); "
        f"sensor noise {'modelled' if c['noise'] else 'off'}; synthesis options "
        f"{c['synthesis'] or 'defaults'}; ride comfort over {c['duration']:g} s, seed "
        f"{c['seed']}.",
        "",
        "## The cheapest sets that reach given levels",
        "",
        *_answer_lines(doc),
        "",
        "## Pareto fronts (cost against γ and against the fault-estimation error)",
        "",
    ]
    for family, fronts in doc["pareto"].items():
        for metric, front in fronts.items():
            pts = ", ".join(
                f"{{{', '.join(s['sensors'])}}} {s['cost']:g} → {s[metric]:.4g}" for s in front
            )
            lines.append(f"- {family}, {metric}: {pts or 'none'}")
    lines += ["", "![Pareto fronts](pareto.png)", "", "## All rows", "", *_table(doc), ""]
    return "\n".join(lines)


def pareto_figure(path: Path, items: Sequence[SubsetScore]) -> None:
    """Cost against γ and against ‖[T_ed T_ef]‖, each family, fronts drawn, paper set ringed."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    titles = ("certified γ = ‖T_inf‖∞", "‖[T_ed T_ef]‖∞")
    for ax, metric, title in zip(axes, ("gamma", "hinf_e"), titles, strict=True):
        for family, marker in zip(FAMILIES, ("o", "s"), strict=True):
            pts = [s for s in items if s.family == family]
            if not pts:
                continue
            dots = ax.scatter(
                [s.cost for s in pts],
                [getattr(s, metric) for s in pts],
                marker=marker,
                s=14,
                alpha=0.5,
                label=family,
            )
            front = pareto(pts, metric)
            ax.step(
                [s.cost for s in front],
                [getattr(s, metric) for s in front],
                where="post",
                color=dots.get_facecolor()[0][:3],
            )
            for s in pts:
                if s.is_paper:
                    ax.scatter(
                        [s.cost], [getattr(s, metric)], s=90, facecolors="none", edgecolors="k"
                    )
        ax.set(xlabel="indicative cost (body accelerometer = 1)", ylabel=title, yscale="log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Sensor subsets: Pareto fronts (ringed: the paper's four sensors)")
    write_figure(fig, path, dpi=110)
