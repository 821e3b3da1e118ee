"""A design from a spec file: ``fdcontrol design SPEC.toml --out DIR`` (``docs/design-spec.md``).

The spec (TOML, read by :func:`~fdcontrol.spec_file.load_spec`) names the plant (a builder
function ``"module:function"`` returning a :class:`~fdcontrol.systems.plant.Plant`, or an
``.npz`` / ``.mat`` file of its matrices), the operating points (one plant, or breakpoints of
a measured parameter the builder takes as a keyword: a scheduled design), the sample rate,
the weights of the weighted H∞ design (:func:`~fdcontrol.weighted.plant.weighted_plant`) and
the goals (:mod:`fdcontrol.goals`) every operating point must meet. :func:`run_spec` designs
one controller per point (:func:`~fdcontrol.spec_tuning.design_with_tuning`: a weighted
design, in the plant's state coordinates when scheduled, tuned with ``[tune]``), certifies
every goal on every point and on the check points between them
(:class:`~fdcontrol.tuning.evaluate.GoalOnPlant`, the tuner's independent certificate), and
writes ``controller.json``, ``design.json``, ``REPORT.md`` and ``poles.png`` (matplotlib,
when installed).
"""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol.controller_file import save_controller
from fdcontrol.spec_file import Spec, SpecError, build_plant, goals_of, load_spec
from fdcontrol.spec_tuning import PointTuning, design_with_tuning, tuning_table
from fdcontrol.synthesis.delivery import signals
from fdcontrol.synthesis.problem import Problem
from fdcontrol.tuning import Poles
from fdcontrol.tuning.evaluate import GoalOnPlant, SignalNames
from fdcontrol.tuning.loops import ControllerMatrices, close
from fdcontrol.tuning.schedule import ScheduledController


@dataclass(frozen=True)
class PointCertificate:
    """Every goal at one operating point: ``(label, value, bound, holds)``; the loop's poles."""

    theta: float | None
    check: bool
    rows: list[tuple[str, float, float | None, bool]]
    poles: np.ndarray


def certify_point(spec: Spec, controller, theta: float | None, check: bool) -> PointCertificate:
    """The goals' certificates on the plant at ``theta`` (discretised at the spec's ``dt``)."""
    if isinstance(controller, ScheduledController):
        if theta is None:
            raise SpecError(f"{spec.name}: a scheduled controller is certified at a parameter")
        k = controller.at(theta)
    else:
        k = controller
    matrices = ControllerMatrices(*k.io_matrices())
    plant = build_plant(spec, theta)
    if spec.dt is not None:
        plant = plant.discretize(spec.dt)
    problem, names = Problem.from_plant(plant), SignalNames.of(plant)
    rows = []
    for goal in goals_of(spec):
        cert = GoalOnPlant(goal, problem, names, matrices.n).certify(matrices)
        rows.append((goal.label, float(cert.value), cert.bound, bool(cert.ok)))
    loop = close(GoalOnPlant(Poles(alpha=0.0), problem, names, matrices.n).map, matrices)
    return PointCertificate(theta, check, rows, np.linalg.eigvals(loop.A))


@dataclass(frozen=True)
class SpecResult:
    """The controller of a spec, its certificates and the files written."""

    controller: Any
    certificates: list[PointCertificate]
    seconds: float
    files: dict[str, Path]
    tuning: list[PointTuning] = field(default_factory=list)

    @property
    def all_hold(self) -> bool:
        return all(row[3] for c in self.certificates for row in c.rows)


def check_points(spec: Spec) -> list[tuple[float | None, bool]]:
    """``(θ, is_check)``: the breakpoints, then the spec's ``check`` points (default: midway
    between breakpoints)."""
    if spec.operating is None:
        return [(None, False)]
    points = [float(p) for p in spec.operating["breakpoints"]]
    check = spec.operating.get("check", [(a + b) / 2 for a, b in itertools.pairwise(points)])
    out: list[tuple[float | None, bool]] = [(p, False) for p in points]
    return out + [(float(c), True) for c in check]


def run_spec(path: str | Path, out: str | Path) -> SpecResult:
    """Design, certify and write the outputs of the spec at ``path`` into ``out``."""
    spec = load_spec(path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    controller, tuning = design_with_tuning(spec)
    certificates = [certify_point(spec, controller, t, c) for t, c in check_points(spec)]
    seconds = time.perf_counter() - start
    plant = build_plant(spec, check_points(spec)[0][0])
    files = {"controller": out / "controller.json"}
    save_controller(
        files["controller"], controller, signals=signals(plant), provenance={"spec": str(path)}
    )
    result = SpecResult(controller, certificates, seconds, files, tuning)
    files["design"] = out / "design.json"
    files["design"].write_text(json.dumps(_as_json(spec, result), indent=2) + "\n")
    files["report"] = out / "REPORT.md"
    files["report"].write_text("\n".join(_markdown(spec, result)) + "\n")
    figure = _pole_figure(spec, result, out / "poles.png")
    if figure is not None:
        files["poles"] = figure
    return result


def _as_json(spec: Spec, result: SpecResult) -> dict:
    return {
        "name": spec.name,
        "dt": spec.dt,
        "seconds": result.seconds,
        "all_goals_hold": result.all_hold,
        "points": [
            {
                "theta": c.theta,
                "check": c.check,
                "goals": [
                    {"goal": g, "value": v if math.isfinite(v) else None, "bound": b, "holds": h}
                    for g, v, b, h in c.rows
                ],
            }
            for c in result.certificates
        ],
        "tuning": [
            {
                "theta": t.theta,
                "spread": t.spread,
                "iterations": t.iterations,
                "stop_reason": t.stop_reason,
                "seconds": t.seconds,
                "goals": [
                    {"goal": g, "start": a, "tuned": b, "bound": bound} for g, a, b, bound in t.rows
                ],
            }
            for t in result.tuning
        ],
    }


def _markdown(spec: Spec, result: SpecResult) -> list[str]:
    parameter = "—" if spec.operating is None else str(spec.operating["parameter"])
    lines = [
        f"# Design: {spec.name}",
        "",
        f"Sample time: {spec.dt if spec.dt is not None else 'continuous'}; "
        f"{len(result.certificates)} operating points; every goal "
        f"{'holds' if result.all_hold else 'does NOT hold'} at every point "
        f"({result.seconds:.1f} s). Certificates by independent norms on each plant "
        "(`fdcontrol.tuning.evaluate.GoalOnPlant`).",
        "",
        f"| {parameter} | point | goal | value | bound | holds |",
        "|---|---|---|---|---|---|",
    ]
    for c in result.certificates:
        theta = "—" if c.theta is None else f"{c.theta:g}"
        kind = "check" if c.check else "design"
        for goal, value, bound, holds in c.rows:
            b = "objective" if bound is None else f"{bound:.5g}"
            label = goal.replace("|", "\\|")  # a goal label may hold |z|
            verdict = "yes" if holds else "NO"
            lines.append(f"| {theta} | {kind} | {label} | {value:.5g} | {b} | {verdict} |")
    lines += _tuning_markdown(parameter, result.tuning)
    lines += ["", "Files: " + ", ".join(f"`{p.name}`" for p in result.files.values()), ""]
    return lines


def _tuning_markdown(parameter: str, tuning: list[PointTuning]) -> list[str]:
    """The ``[tune]`` records: each goal's worst value over θ and θ ± spread, before and
    after."""
    if not tuning:
        return []
    rows = [(t.theta, *row, t.iterations) for t in tuning for row in t.rows]
    return [
        "",
        f"Tuned (`fdcontrol.tune`, `[tune]`): each goal's worst value over the plants at the "
        f"breakpoint and ± {tuning[0].spread:g} of {parameter}, weighted design → tuned.",
        "",
        *tuning_table(parameter, rows),
    ]


def _pole_figure(spec: Spec, result: SpecResult, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(5, 5))
    for c in result.certificates:
        label = "single point" if c.theta is None else f"θ = {c.theta:g}"
        ax.plot(c.poles.real, c.poles.imag, "x", ms=4, label=label)
    if spec.dt is not None:
        angle = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(angle), np.sin(angle), "k--", lw=0.8)
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
    else:
        ax.axvline(0.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("Re s (1/s)")
        ax.set_ylabel("Im s (rad/s)")
    ax.set_title(f"closed-loop poles: {spec.name}")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
