"""REPORT.md part and heat map of the operating-range study (:mod:`~.operating_range`).

Takes the section by its fields (no import of the study, so the study may import this)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _matrix(design, loads, speeds, value) -> np.ndarray:
    out = np.full((len(loads), len(speeds)), np.nan)
    for p in design.points:
        out[loads.index(p.load), speeds.index(p.speed)] = value(p)
    return out


def heat_map(path: Path, section) -> Path:
    """γ and centre comfort over (load, speed) for every design: one row of two maps each."""
    from fdcontrol_railway.figures import _pyplot, write_figure

    plt = _pyplot()
    loads, speeds = section.loads, section.speeds
    designs = _designs(section)
    quantities = (
        ("certified γ (weighted loop)", lambda p: p.gamma),
        ("comfort a_w, body centre (m/s²)", lambda p: p.comfort_wk_rms[0]),
    )
    fig, axes = plt.subplots(len(designs), 2, figsize=(10, 3.4 * len(designs)), squeeze=False)
    for col, (label, value) in enumerate(quantities):
        grids = [_matrix(d, loads, speeds, value) for d in designs]
        low, high = min(np.nanmin(g) for g in grids), max(np.nanmax(g) for g in grids)
        for row, (design, grid) in enumerate(zip(designs, grids, strict=True)):
            ax = axes[row, col]
            image = ax.imshow(
                grid, origin="lower", aspect="auto", vmin=low, vmax=high, cmap="viridis"
            )
            for (i, j), v in np.ndenumerate(grid):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", color="w", fontsize=8)
            ax.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds])
            ax.set_yticks(range(len(loads)), [f"+{100 * x:.0f} %" for x in loads])
            ax.set_xlabel("speed (m/s)")
            ax.set_ylabel("body load")
            ax.set_title(f"{design.name}: {label}", fontsize=9)
            fig.colorbar(image, ax=ax)
    return write_figure(fig, path, dpi=110)


def _designs(section) -> tuple:
    return (section.nominal, section.multimodel, section.tradeoff)


def _g(v, digits: int = 4) -> str:
    return f"{v:.{digits}g}"


def operating_markdown(s) -> list[str]:
    """``## Operating range``: the grid table and the nominal-vs-worst summary."""
    lines = [
        "## Robustness over load and speed",
        "",
        "Body mass +0 to +40 % (empty to crush-laden, pitch inertia alike), speed "
        f"{', '.join(f'{v:g}' for v in s.speeds)} m/s (track density and front-rear delay). "
        "γ: the certified norm of the weighted loop at that point with front and rear track "
        "inputs independent; γ delayed: the norm of the same loop with the rear input the "
        "front one delayed by 2l/v (the vehicle's real, single track input; a refined sweep, "
        "up to √2 × γ); comfort: Wk-weighted RMS "
        "at centre / front / rear; residual: fault-free RMS error (mm), static tracking "
        "error max |T_rf(0) − I|.",
        "",
        "| design | γ bound of the design | γ nominal (empty, 55 m/s) | γ worst (at) | comfort "
        "nominal | comfort worst | stable everywhere | design s | γ delayed nominal | "
        "γ delayed worst (at) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for d in _designs(s):
        lines.append(
            f"| {d.name} | {_g(d.design_gamma)} | {_g(d.nominal_gamma)} | {_g(d.worst_gamma)} "
            f"(+{100 * d.worst_point[0]:.0f} %, {d.worst_point[1]:g} m/s) | "
            f"{_g(d.nominal_comfort, 3)} | {_g(d.worst_comfort, 3)} | "
            f"{'yes' if d.all_stable else 'NO'} | {d.seconds:.1f} | "
            f"{_g(d.nominal_gamma_delayed)} | {_g(d.worst_gamma_delayed)} "
            f"(+{100 * d.worst_point_delayed[0]:.0f} %, {d.worst_point_delayed[1]:g} m/s) |"
        )
    lines += [
        "",
        "The multi-model designs are one controller each for the vertices (the nominal point "
        f"and every load at {max(s.speeds):g} m/s), by sequential convex programming on the "
        "worst vertex norm (`fdcontrol.weighted.multimodel`): started from the best of the "
        "vertices' own designs and of design models between two vertices, every accepted "
        "step certified at every vertex by the independent H∞ norm, so the worst vertex γ "
        "never increases. The first minimises "
        "the worst vertex alone; the second keeps the nominal γ within "
        f"{100 * s.tradeoff_slack:.0f} % of its optimum. The guarantee is at the vertices; "
        "the grid above checks the other speeds. Worst / nominal γ of the accepted "
        "iterates of the first: "
        + (", ".join(f"{w:.4g} / {n:.4g}" for w, n in s.multimodel_history[:12]) or "none")
        + (" ..." if len(s.multimodel_history) > 12 else "")
        + ".",
        "",
        "| design | load | speed (m/s) | stable | γ | γ delayed | comfort (m/s²) | "
        "residual RMS (mm) | static tracking error |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for d in _designs(s):
        for p in d.points:
            lines.append(
                f"| {d.name} | +{100 * p.load:.0f} % | {p.speed:g} | "
                f"{'yes' if p.stable else 'NO'} | {_g(p.gamma)} | {_g(p.gamma_delayed)} | "
                f"{' / '.join(_g(v, 3) for v in p.comfort_wk_rms)} | "
                f"{' / '.join(_g(1e3 * v, 3) for v in p.residual_error_rms)} | "
                f"{p.static_tracking_error:.2g} |"
            )
    lines += ["", f"![operating range]({Path(s.figure).name if s.figure else ''})", ""]
    return lines
