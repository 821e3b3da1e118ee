"""Which single faults the deployable controller's sensors can tell apart: the structure of
the 6 faults (4 sensors, 2 actuators) on the ECU plant, for ``fdcontrol reproduce``'s report.

The ECU plant (:func:`fdcontrol_railway.ecu.ecu_plant`) drives the vehicle through first-order
actuators: the force is ``F = u_lag`` with ``τ Ḟ = u − F``. An actuator fault ``f_U`` is a bias
on the command, so it enters *behind the lag* (the plant's ``B`` columns, which act on the
actuator states), not on the force as in the plant without actuators of
:mod:`fdcontrol_railway.studies.isolation`. :func:`ecu_fault_plant` builds that plant for any
sensor set of the sensor study (:mod:`fdcontrol_railway.sensors`), and :func:`ecu_sim_plant`
the simulated one (track at a speed, sensor noise), equal to ``ecu_plant`` on the paper's
sensors. :func:`isolation_statement` computes the structure matrix
(:func:`fdcontrol.detection.isolation.structure_matrix`, track inputs decoupled) on the plant
without actuators (the paper controller's), on the ECU plant with the paper's 4 sensors, and
on the ECU plant with the two bogie accelerometers, and gives the non-isolable groups.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.detection.isolation import StructureMatrix, structure_matrix
from fdcontrol.systems.plant import Plant
from fdcontrol_railway import track
from fdcontrol_railway.ecu import ACTUATOR_TAU, with_actuators
from fdcontrol_railway.practical import with_sensor_noise
from fdcontrol_railway.report import Section
from fdcontrol_railway.sensors import PAPER_SENSORS, subset_plant
from fdcontrol_railway.studies import isolation as iso
from fdcontrol_railway.vehicle import INPUT_NAMES

#: The extra sensors that make every fault isolable (``docs/isolation.md``, section 1).
BOGIE_ACCELEROMETERS = ("Z1l''", "Z1r''")
#: The paper's sensors and the bogie accelerometers.
BOGIE_SENSORS = (*PAPER_SENSORS, *BOGIE_ACCELEROMETERS)
#: Load cells on the two actuators (the force each applies, N): not a candidate of the sensor
#: study, the sensor with DC content on the force path that separates an actuator bias from
#: the deflection-sensor bias at its end.
LOAD_CELLS = ("F_l", "F_r")
#: The six faults of issue 26 (4 sensors, 2 actuators).
SIX_FAULTS = ("f_Z3l''", "f_Z3r''", "f_Zl", "f_Zr", "f_Ul", "f_Ur")
#: Loads (fraction of tare) the structure is computed at: the ends of the operating range.
STRUCTURE_LOADS = (0.0, 0.4)


def ecu_fault_plant(
    sensors: Sequence[str] = PAPER_SENSORS, load: float = 0.0, tau: float = ACTUATOR_TAU
) -> Plant:
    """The vehicle at ``load`` with ``sensors``, behind actuators of lag ``tau`` (s), a bias
    fault on every sensor (``f_<sensor>``) and on both force commands (``f_Ul``, ``f_Ur``:
    added to the command, before the lag), the two physical track velocities as ``d`` (no
    noise channels)."""
    plant = subset_plant(sensors, sensors, params=iso.loaded_params(load), noise=False)
    return with_actuators(plant, tau).with_actuator_faults(list(INPUT_NAMES), append=True)


def with_load_cells(plant: Plant) -> Plant:
    """``plant`` (an :func:`ecu_fault_plant`) with :data:`LOAD_CELLS` measuring its actuator
    states (the forces), each with a bias fault of its own (``f_F_l``, ``f_F_r``, N)."""
    forces = [plant.state_names.index(f"F_{u}") for u in plant.input_names]
    rows = np.eye(plant.n)[forces]
    k, nf = len(forces), plant.nf
    return plant.replace(
        C=np.vstack([plant.C, rows]),
        D=np.vstack([plant.D, np.zeros((k, plant.nu))]),
        Dd=np.vstack([plant.Dd, np.zeros((k, plant.nd))]),
        Bf=np.hstack([plant.Bf, np.zeros((plant.n, k))]),
        Df=np.block([[plant.Df, np.zeros((plant.ny, k))], [np.zeros((k, nf)), np.eye(k)]]),
        output_names=(*plant.output_names, *LOAD_CELLS),
        output_units=(*plant.output_units, *("N",) * k),
        fault_names=(*plant.fault_names, *(f"f_{c}" for c in LOAD_CELLS)),
        fault_units=(*plant.fault_units, *("N",) * k),
    )


def ecu_load_cell_plant(
    sensors: Sequence[str] = PAPER_SENSORS, load: float = 0.0, tau: float = ACTUATOR_TAU
) -> Plant:
    """:func:`ecu_fault_plant` with a load cell on each actuator (:func:`with_load_cells`)."""
    return with_load_cells(ecu_fault_plant(sensors, load, tau))


def ecu_sim_plant(
    sensors: Sequence[str], load: float, speed: float, tau: float = ACTUATOR_TAU
) -> Plant:
    """:func:`ecu_fault_plant` as simulated: the track inputs of unit density at ``speed``
    (scaled by ``√S₁(v)``, as :func:`~fdcontrol_railway.ecu.ecu_plant`), a unit-density noise
    input per sensor (the sensor study's densities) after them. On the paper's sensors its
    ``A, B, Bd, C, D, Dd`` are ``ecu_plant(load, speed, tau)``'s."""
    plant = subset_plant(sensors, sensors, params=iso.loaded_params(load), noise=False)
    scale = math.sqrt(track.velocity_density(speed))
    plant = plant.replace(Bd=plant.Bd * scale, Dd=plant.Dd * scale, Dzd=plant.Dzd * scale)
    plant = with_sensor_noise(plant, iso.noise_densities(sensors))
    return with_actuators(plant, tau).with_actuator_faults(list(INPUT_NAMES), append=True)


def structure_of(plant: Plant) -> StructureMatrix:
    """The structure matrix of ``plant``'s faults against its two track inputs over
    :data:`fdcontrol_railway.studies.isolation.BAND`."""
    return structure_matrix(plant, [0, 1], band=iso.BAND)


def _dc_pairs(s: StructureMatrix) -> list[list[str]]:
    """Pairs separated generically but not at DC (by name)."""
    names = s.fault_names
    return [
        [names[i], names[j]]
        for i, j in itertools.combinations(range(len(names)), 2)
        if s.isolable[i, j] and not s.isolable_dc[i, j]
    ]


@dataclass
class StructureCase(Section):
    """One plant's structure: the non-isolable groups (each a list of fault names) at every
    load of :data:`STRUCTURE_LOADS` (one entry per load when they differ), and the pairs
    isolable generically but not at DC."""

    plant: str
    sensors: list[str]
    loads: list[float]
    groups: list[list[list[str]]]
    dc_pairs: list[list[list[str]]]

    @property
    def same_at_every_load(self) -> bool:
        return all(g == self.groups[0] for g in self.groups) and all(
            p == self.dc_pairs[0] for p in self.dc_pairs
        )

    def tied(self, faults: Sequence[str] = SIX_FAULTS) -> list[list[str]]:
        """The groups of more than one fault that contain one of ``faults``, at any load."""
        out: list[list[str]] = []
        for groups in self.groups:
            for g in groups:
                if len(g) > 1 and any(f in faults for f in g) and g not in out:
                    out.append(g)
        return out

    def summary(self) -> str:
        """The groups in words, e.g. ``{f_Zl, f_Ul}, {f_Zr, f_Ur} not isolable``."""
        tied = self.tied()
        where = "" if self.same_at_every_load else " (at some load)"
        text = (
            ", ".join("{" + ", ".join(g) + "}" for g in tied) + f" not isolable{where}"
            if tied
            else f"all {len(self.groups[0])} faults isolable"
        )
        pairs = {tuple(p) for ps in self.dc_pairs for p in ps}
        if pairs:
            text += "; not at DC: " + ", ".join("/".join(p) for p in sorted(pairs))
        return text


@dataclass
class IsolationStatement(Section):
    """The structural statement of issue 26 item 4 for the report: the paper controller's
    plant (no actuators, its 4 sensors), the ECU plant with the 4 sensors, with the bogie
    accelerometers, and with load cells on the actuators (:func:`isolation_statement`)."""

    paper: StructureCase
    ecu: StructureCase
    ecu_bogie: StructureCase
    ecu_load_cells: StructureCase

    def paper_cell(self) -> str:
        return f"structure, plant without actuators, 4 sensors: {self.paper.summary()}"

    def deployable_cell(self) -> str:
        extra = ", ".join(BOGIE_ACCELEROMETERS)
        cells = ", ".join(LOAD_CELLS)
        return (
            f"structure, ECU plant (actuator fault at the command, behind the lag), 4 sensors: "
            f"{self.ecu.summary()}; with the bogie accelerometers {extra}: "
            f"{self.ecu_bogie.summary()}; with a load cell on each actuator ({cells}, faults "
            f"of their own; not a sensor-study candidate): {self.ecu_load_cells.summary()}"
        )


def _case(name: str, build, sensors: Sequence[str], loads: Sequence[float]) -> StructureCase:
    structures = [structure_of(build(sensors, load)) for load in loads]
    return StructureCase(
        plant=name,
        sensors=list(sensors),
        loads=[float(v) for v in loads],
        groups=[s.group_names() for s in structures],
        dc_pairs=[_dc_pairs(s) for s in structures],
    )


def isolation_statement(loads: Sequence[float] = STRUCTURE_LOADS) -> IsolationStatement:
    """The four structures of :class:`IsolationStatement` at ``loads`` (a few seconds)."""
    return IsolationStatement(
        paper=_case("vehicle without actuators", iso.fault_plant, PAPER_SENSORS, loads),
        ecu=_case("ECU plant", ecu_fault_plant, PAPER_SENSORS, loads),
        ecu_bogie=_case("ECU plant", ecu_fault_plant, BOGIE_SENSORS, loads),
        ecu_load_cells=_case("ECU plant, load cells", ecu_load_cell_plant, PAPER_SENSORS, loads),
    )


__all__ = [
    "BOGIE_SENSORS",
    "LOAD_CELLS",
    "IsolationStatement",
    "StructureCase",
    "ecu_fault_plant",
    "ecu_load_cell_plant",
    "ecu_sim_plant",
    "isolation_statement",
]
