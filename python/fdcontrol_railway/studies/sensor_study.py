"""Which sensors? The sensor-configuration study of the railway vehicle (Sections I and IV).

For each sensor subset (all subsets of :data:`~fdcontrol_railway.sensors.CANDIDATES` up to a
size, or a given list; the paper's four sensors always included) and each fault hypothesis
(``"deflection"``: the paper's two deflection sensors may fail; ``"sensor:<name>"``: that
sensor of the subset may fail, each in turn):

1. **plan** (:func:`plan`): the subset's plant (:func:`~fdcontrol_railway.sensors.
   subset_plant`) and its structural check (:func:`~fdcontrol.detection.structure.
   fault_structure`, against the track inputs): a row that cannot work is reported with the
   reason and no LMI is solved;
2. **design** (:func:`design_task`, one sweep task per row that can work, on Dask through
   :func:`~fdcontrol.sweep.run_sweep`): :func:`~fdcontrol.synthesis.synthesize.
   synthesize`, its certificate (γ, ‖T_zd‖, ‖T_zf‖, ‖[T_ed T_ef]‖), and a fault-free
   simulation on the stochastic track with sensor noise for the ride comfort (RMS ``z``,
   m/s²) and the actuator forces (RMS ``u``, N);
3. **answer** (:func:`summarise`): per subset and hypothesis family, the Pareto front of cost
   against γ and against the fault-estimation error, and the cheapest subsets that reach given
   control and diagnosis levels.

Files: :func:`run_study` writes ``results.jsonl`` (the sweep's store: an interrupted study
resumes without recomputing a finished design; a line that is corrupted, or whose summary
:func:`check_design_summary` refuses, is skipped with a warning and designed again), and
:mod:`fdcontrol_railway.studies.sensor_study_report` writes ``study.json``, ``study.md`` and the
figures.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol.detection.structure import Structure, fault_structure
from fdcontrol.errors import InputError, ParameterError
from fdcontrol.sweep import (
    ResultStore,
    SweepTask,
    TaskResult,
    check_scheduler,
    run_sweep,
)
from fdcontrol.systems.plant import Plant
from fdcontrol_railway import track
from fdcontrol_railway.sensors import (
    CANDIDATES,
    PAPER_FAULTS,
    PAPER_SENSORS,
    CandidateSensor,
    subset_plant,
)
from fdcontrol_railway.vehicle import VehicleParams

#: The fault hypotheses: the paper's (both deflection sensors may fail), each sensor in turn.
HYPOTHESES = ("deflection", "each")
#: Sample time of the ride-comfort runs (s): the track input is held over each step.
RIDE_DT = 1e-3
#: Number of track disturbance channels (front and rear): the faults are judged against them.
TRACK_CHANNELS = 2


@dataclass(frozen=True)
class StudyConfig:
    """What the study sweeps.

    Attributes
    ----------
    max_size
        All subsets of the candidates with 1 to ``max_size`` sensors (ignored with
        ``subsets``).
    subsets
        An explicit list of subsets (sensor names), instead of ``max_size``.
    hypotheses
        A subset of :data:`HYPOTHESES`.
    catalogue
        The candidate sensors (noise densities, costs): :func:`~fdcontrol_railway.sensors.
        candidates` makes one with overrides.
    params
        Vehicle parameters (default: solved from the print).
    noise
        Model the sensors' noise (default) or take them perfect, as the paper does.
    synthesis
        Keywords of :func:`~fdcontrol.synthesis.synthesize.synthesize` (default: its defaults).
    duration, seed
        Simulated seconds of each ride-comfort run, and the seed of its track and noise.
    include_paper
        Add the paper's four sensors when the subsets do not contain them (the reference of
        the answer's levels).
    """

    max_size: int = 3
    subsets: tuple[tuple[str, ...], ...] | None = None
    hypotheses: tuple[str, ...] = HYPOTHESES
    catalogue: tuple[CandidateSensor, ...] = CANDIDATES
    params: VehicleParams | None = None
    noise: bool = True
    synthesis: dict = field(default_factory=dict)
    duration: float = 5.0
    seed: int = 0
    include_paper: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.max_size, bool) or not isinstance(self.max_size, int):
            raise ParameterError(f"`max_size` must be an integer, got {self.max_size!r}")
        if not 1 <= self.max_size <= len(self.catalogue):
            raise ParameterError(
                f"`max_size` must be in [1, {len(self.catalogue)}], got {self.max_size}"
            )
        unknown = sorted(set(self.hypotheses) - set(HYPOTHESES))
        if unknown or not self.hypotheses:
            raise ParameterError(f"`hypotheses` must be among {HYPOTHESES}, got {unknown}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(f"`duration` must be finite and > 0 s, got {self.duration!r}")


@dataclass(frozen=True)
class PlannedRow:
    """One (subset, hypothesis) of the study before any design: its plant and structure."""

    sensors: tuple[str, ...]
    hypothesis: str
    faults: tuple[str, ...]
    cost: float
    plant: object
    structure: Structure

    @property
    def label(self) -> dict:
        """The sweep label: sensors, hypothesis, faults, cost, size."""
        return {
            "sensors": list(self.sensors),
            "hypothesis": self.hypothesis,
            "faults": list(self.faults),
            "cost": self.cost,
            "size": len(self.sensors),
        }


def subsets_of(config: StudyConfig) -> list[tuple[str, ...]]:
    """The subsets to study, in catalogue order, the paper's four sensors included."""
    names = [s.name for s in config.catalogue]
    if config.subsets is not None:
        chosen = [tuple(s) for s in config.subsets]
        for subset in chosen:
            bad = sorted(set(subset) - set(names))
            if bad or len(set(subset)) != len(subset) or not subset:
                raise InputError(f"subset {list(subset)}: unknown or repeated sensors {bad}")
    else:
        chosen = [
            c for k in range(1, config.max_size + 1) for c in itertools.combinations(names, k)
        ]
    if config.include_paper and all(set(s) != set(PAPER_SENSORS) for s in chosen):
        chosen.append(PAPER_SENSORS)
    return list(dict.fromkeys(chosen))


def _hypotheses(subset: Sequence[str], config: StudyConfig) -> list[tuple[str, tuple]]:
    out: list[tuple[str, tuple]] = []
    if "deflection" in config.hypotheses:
        out.append(("deflection", PAPER_FAULTS))
    if "each" in config.hypotheses:
        out += [(f"sensor:{s}", (s,)) for s in subset]
    return out


def plan(config: StudyConfig) -> list[PlannedRow]:
    """Every (subset, hypothesis) row with its plant and structural verdict."""
    costs = {s.name: s.cost for s in config.catalogue}
    rows = []
    for subset in subsets_of(config):
        for hypothesis, faults in _hypotheses(subset, config):
            plant = subset_plant(
                subset, faults, catalogue=config.catalogue, params=config.params, noise=config.noise
            )
            structure = fault_structure(plant, disturbances=range(TRACK_CHANNELS))
            cost = float(sum(costs[s] for s in subset))
            rows.append(
                PlannedRow(tuple(subset), hypothesis, tuple(faults), cost, plant, structure)
            )
    return rows


# --------------------------------------------------------------------------- the task


def design_task(plant, options: dict, duration: float, seed: int) -> dict:
    """One design of the study: pure (plant and options in, JSON summary out).

    ``synthesize(plant, options=SynthesisOptions(**options))``, its certificate and
    :func:`ride_comfort` over ``duration`` seconds. Raises what synthesis raises (the sweep
    reports it).
    """
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.synthesize import synthesize

    t0 = time.perf_counter()
    design = synthesize(plant, options=SynthesisOptions(**options))
    seconds = time.perf_counter() - t0
    c = design.certificate
    return {
        "gamma": design.gamma,
        "gamma_min": design.gamma_min,
        "gamma_verified": design.gamma_verified,
        "certified": design.certified,
        "hinf_zd": c.hinf_zd,
        "hinf_zf": c.hinf_zf,
        "hinf_e": c.hinf_e,
        "method": design.diagnostics.method,
        "controller_fastest_mode": design.fastest_mode,
        "design_seconds": seconds,
        "ride": ride_comfort(plant, design, duration, seed),
    }


#: Fields of :func:`design_task`'s summary that must be finite numbers ``>= 0`` (``gamma``
#: also ``> 0``), and the norms: ``>= 0``, not NaN, finite when the design is certified.
FINITE_FIELDS = ("gamma", "gamma_min", "controller_fastest_mode", "design_seconds")
NORM_FIELDS = ("gamma_verified", "hinf_zd", "hinf_zf", "hinf_e")
RIDE_FIELDS = ("dt", "closed_loop_fastest_pole", "seconds")


def check_design_summary(value: object) -> str | None:
    """Why ``value`` is not a summary :func:`design_task` could have returned (``None``: it
    is one): the store's ``check_value``, so a corrupted line of ``results.jsonl`` is
    designed again instead of being used."""
    if not isinstance(value, dict):
        return f"the design summary must be an object, got {type(value).__name__}"
    if not isinstance(value.get("certified"), bool):
        return f"'certified' must be true or false, got {value.get('certified')!r}"
    if not isinstance(value.get("method"), str):
        return f"'method' must be a string, got {value.get('method')!r}"
    for key in (*FINITE_FIELDS, *NORM_FIELDS):
        finite = key in FINITE_FIELDS or value["certified"]
        problem = _number_problem(key, value.get(key, "missing"), finite)
        if problem:
            return problem
    if not value["gamma"] > 0:
        return f"'gamma' must be > 0, got {value['gamma']!r}"
    ride = value.get("ride")
    if not isinstance(ride, dict):
        return f"'ride' must be an object, got {type(ride).__name__}"
    for key in RIDE_FIELDS:
        problem = _number_problem(f"ride.{key}", ride.get(key, "missing"), True)
        if problem:
            return problem
    samples = ride.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        return f"'ride.samples' must be an integer >= 0, got {samples!r}"
    for key in ("rms_z", "rms_u"):
        values = ride.get(key)
        if not isinstance(values, list) or not values:
            return f"'ride.{key}' must be a non-empty list, got {values!r}"
        for i, v in enumerate(values):
            problem = _number_problem(f"ride.{key}[{i}]", v, True)
            if problem:
                return problem
    return None


def _number_problem(name: str, v: object, finite: bool) -> str | None:
    """``None`` for a number ``>= 0`` (finite when ``finite``), else what is wrong."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return f"'{name}' must be a number, got {v!r}"
    if math.isnan(v) or v < 0 or (finite and math.isinf(v)):
        need = "finite and >= 0" if finite else ">= 0"
        return f"'{name}' must be {need}, got {v!r}"
    return None


def ride_comfort(plant, design, duration: float, seed: int, dt: float = RIDE_DT) -> dict:
    """RMS ``z`` (m/s²) and ``u`` (N) of the fault-free closed loop on the stochastic track.

    The continuous closed loop of ``plant`` and the design's controller (the loop the H∞
    numbers describe; :func:`fdcontrol_railway.practical.output_system`) is discretised
    exactly (ZOH, inputs held over ``dt``) and run by the Rust core for ``duration`` s. The
    track (:func:`fdcontrol_railway.track.track_velocity`) drives the first two disturbance
    channels; the sensor-noise channels get independent white sequences of the same sample
    variance (their weights carry the noise densities). The exact discretisation is stable
    however fast the loop; whether a sampled-data runtime could follow it is a separate
    question, answered by the fastest closed-loop pole (recorded beside).
    """
    from fdcontrol.systems.simulation import simulate_open_loop, time_rms
    from fdcontrol_railway.practical import output_system

    t0 = time.perf_counter()
    a, b, c, dmat = output_system(plant, design.controller)  # [d; f] -> [z; u; ...]
    nd, ncl, rows = plant.nd, a.shape[0], plant.nz + plant.nu
    outputs = Plant(
        A=a,
        B=np.zeros((ncl, 0)),
        Bd=b[:, :nd],
        Bf=np.zeros((ncl, 0)),
        C=np.zeros((0, ncl)),
        Cz=c[:rows],
        Dzd=dmat[:rows, :nd],
    )
    n = round(duration / dt)
    d = track.track_velocity(n, dt, seed=seed)
    if nd > d.shape[1]:
        sigma = math.sqrt(track.sample_variance(track.velocity_density(), dt))
        noise = np.random.default_rng([seed, 1]).standard_normal((n, nd - d.shape[1]))
        d = np.hstack([d, sigma * noise])
    zu = simulate_open_loop(outputs, d, None, None, dt).z
    rms = time_rms(zu)
    return {
        "dt": dt,
        "samples": n,
        "rms_z": [float(v) for v in rms[: plant.nz]],
        "rms_u": [float(v) for v in rms[plant.nz :]],
        "closed_loop_fastest_pole": float(np.max(np.abs(np.linalg.eigvals(a)))),
        "seconds": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- running


@dataclass(frozen=True)
class StudyRow:
    """A row of the study's table: the planned row and its design (or why there is none)."""

    planned: PlannedRow
    result: TaskResult | None

    @property
    def status(self) -> str:
        """``"designed"``, ``"failed"`` (the task raised) or ``"cannot work"`` (structure)."""
        if self.result is None:
            return "cannot work"
        return "designed" if self.result.ok else "failed"

    def design(self) -> dict[str, Any]:
        """The design summary (:func:`design_task`'s dict) of a ``"designed"`` row."""
        r = self.result
        if r is None or not r.ok or not isinstance(r.value, dict):
            raise ValueError(f"row {self.planned.label} has no design: {self.status}")
        return r.value

    def record(self) -> dict:
        """The row as JSON: label, status, structure, design summary or error."""
        r = self.result
        return {
            **self.planned.label,
            "status": self.status,
            "structure": self.planned.structure.as_dict(),
            "design": r.value if r is not None and r.ok else None,
            "error": r.error if r is not None else None,
            "seconds": r.seconds if r is not None else 0.0,
            "cached": bool(r is not None and r.cached),
        }


def run_study(
    config: StudyConfig,
    out_dir: str | Path | None = None,
    *,
    scheduler: object = "local",
    n_workers: int | None = None,
    retry_failed: bool = False,
    progress: Callable[[int, int, TaskResult], None] | None = None,
) -> list[StudyRow]:
    """Plan the study, run its designs on Dask (``scheduler`` as in
    :func:`~fdcontrol.sweep.run_sweep`), keep them in ``out_dir/results.jsonl``.

    Returns the table's rows in plan order.
    """
    check_scheduler(scheduler)
    rows = plan(config)
    runnable = [r for r in rows if r.structure.can_work]
    options, duration, seed = dict(config.synthesis), float(config.duration), int(config.seed)
    tasks = [SweepTask(args=(r.plant, options, duration, seed), label=r.label) for r in runnable]
    store = None
    if out_dir is not None:
        store = ResultStore(Path(out_dir) / "results.jsonl", check_value=check_design_summary)
    results = run_sweep(
        design_task,
        tasks,
        store=store,
        scheduler=scheduler,
        n_workers=n_workers,
        retry_failed=retry_failed,
        progress=progress,
    )
    by_row = {id(r): res for r, res in zip(runnable, results, strict=True)}
    return [StudyRow(r, by_row.get(id(r))) for r in rows]
