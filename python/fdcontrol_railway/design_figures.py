"""The reproduction's design plots (:mod:`fdcontrol.plots`) of the runtime design.

One step of ``fdcontrol reproduce`` (:func:`plots_step`): the singular values of the
closed-loop blocks ``T_zd``, ``T_zf``, ``T_ed``, ``T_ef`` against the design's γ, the
controller's Bode magnitude with the plant's signal names, and the closed-loop pole map with
the pole region (α, ρ) asked of the design; with the peak of each block for the report
(:class:`PlotsSection`, key ``design_plots``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdcontrol import plots
from fdcontrol._statespace import controller_signals
from fdcontrol.analysis.norms import hinf_peak
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol_railway.figures import _pyplot
from fdcontrol_railway.report import DesignSection, PlantsSection, Section

#: The files written, by report name.
FILES = {
    "singular_values": "design_singular_values.png",
    "controller_magnitude": "design_controller_magnitude.png",
    "pole_map": "design_pole_map.png",
}


@dataclass
class BlockPeak(Section):
    """``‖T‖∞`` of one closed-loop block and the frequency (rad/s) of its peak."""

    norm: float
    frequency: float


@dataclass
class PlotsSection(Section):
    """The design plots (key ``design_plots``): the files, γ, the peak of each block
    ``T_zd, T_zf, T_ed, T_ef`` and whether the closed-loop poles lie in the region
    ``Re λ <= -alpha`` (1/s), ``|λ| <= rho`` (rad/s)."""

    files: dict[str, Path]
    gamma: float
    peaks: dict[str, BlockPeak]
    alpha: float
    rho: float
    poles_inside: bool

    def markdown(self) -> list[str]:
        """``## Design plots``: the three figures and the peak of each closed-loop block."""
        rows = [
            f"| {label} | {p.norm:.4g} | {p.frequency:.4g} |" for label, p in self.peaks.items()
        ]
        inside = "inside" if self.poles_inside else "NOT all inside"
        return [
            "## Design plots",
            "",
            f"Largest singular value of each block of T_inf against γ = {self.gamma:.4g} "
            "(runtime design), the controller's magnitude per channel, and the closed-loop "
            f"poles, {inside} the region Re λ <= -{self.alpha:g} 1/s, |λ| <= {self.rho:g} "
            "rad/s.",
            "",
            "| block | ‖T‖∞ | peak frequency (rad/s) |",
            "|---|---|---|",
            *rows,
            "",
            *[f"![{key}]({path.name})" for key, path in self.files.items()],
            "",
        ]


def plots_step(out: Path, plants: PlantsSection, design: DesignSection) -> PlotsSection:
    """Draw the three design plots of the runtime design into ``out`` (PNG, 120 dpi)."""
    plt = _pyplot()
    plant, d = plants.plant, design.design
    loop = closed_loop(plant, d.controller)
    signals = controller_signals(d.controller.n, plant.nu, plant.ny, plant.nf, plant)
    figures = {
        "singular_values": plots.singular_values(loop, gamma=d.gamma),
        "controller_magnitude": plots.controller_magnitude(
            d.controller, names=(signals.inputs, signals.outputs)
        ),
        "pole_map": plots.pole_map(loop, region=d.options),
    }
    files = {}
    for key, figure in figures.items():
        files[key] = out / FILES[key]
        figure.savefig(files[key], dpi=120, bbox_inches="tight")
        plt.close(figure)
    peaks = {}
    for label, (outputs, inputs) in plots.BLOCKS.items():
        peak = hinf_peak(*loop.block(outputs, inputs))
        peaks[label] = BlockPeak(norm=peak.norm, frequency=peak.frequency)
    alpha, rho, poles = d.options.alpha or 0.0, d.options.rho or np.inf, loop.poles()
    return PlotsSection(
        files=files,
        gamma=d.gamma,
        peaks=peaks,
        alpha=alpha,
        rho=rho,
        poles_inside=bool(np.all(poles.real <= -alpha) and np.all(np.abs(poles) <= rho)),
    )
