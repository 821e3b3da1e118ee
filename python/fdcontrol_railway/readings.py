"""Readings of the paper's Section IV example, and the γ each one gives.

The print leaves three choices open, and γ depends on them:

* **C rows**: the acceleration rows of ``C`` (and ``D``) as printed (rounded to 4 and 2
  digits), or the exact kinematic relation ``Z3l'' = Z3c'' − l θ''`` (:func:`paper_plant`).
* **D**: kept, and handled exactly by the loop shift; or set to zero as the paper's
  "without loss of generality, D = 0" suggests, either in the measurement equation (3) only
  (``z`` keeps its physical ``Dz``), or also in the two regulated rows that were taken from
  the output equation (``Dz`` rows 2-3).
* **Controller**: proper (``D̂`` free) or strictly proper (``D̂ = 0``; the residual keeps its
  feedthrough, see :func:`fdcontrol.synthesis.synthesize.synthesize`).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fdcontrol.errors import ParameterError, SynthesisError
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import paper_plant

#: γ0 reported in Section IV of the paper.
PAPER_GAMMA0 = 0.2155


@dataclass(frozen=True)
class Reading:
    """One reading of the example: which ``C`` rows, whether ``D`` is kept, controller type."""

    c_rows: str
    d: str
    strictly_proper: bool

    def __post_init__(self) -> None:
        if self.d not in _D_LABELS:
            raise ParameterError(f"`d` must be one of {sorted(_D_LABELS)}, got {self.d!r}")

    @property
    def label(self) -> str:
        """Short description, e.g. ``"printed C, D kept (loop shift), proper"``."""
        k = "strictly proper" if self.strictly_proper else "proper"
        return f"{self.c_rows} C, {_D_LABELS[self.d]}, {k}"

    def plant(self) -> Plant:
        """The plant of this reading."""
        plant = paper_plant(self.c_rows)
        if self.d == "kept":
            return plant
        dz = plant.Dz.copy()
        if self.d == "zero":
            dz[1:] = 0.0  # the rows of z taken from the output equation carry D
        return plant.replace(
            D=np.zeros_like(plant.D), Dz=dz, name=f"{plant.name}, {_D_LABELS[self.d]}"
        )


_D_LABELS = {"kept": "D kept (loop shift)", "zero_y": "D = 0 in y", "zero": "D = 0 in y and z"}

#: The literal reading (printed matrices, D kept, proper controller) first.
READINGS = tuple(
    Reading(c, d, sp)
    for c, d, sp in itertools.product(("printed", "kinematic"), _D_LABELS, (False, True))
)


@dataclass(frozen=True)
class GammaRow:
    """The outcome of one reading: γ from the LMI and its independent verification.

    ``gamma_min`` is the minimum of LMI (12); ``gamma`` the bound of the delivered design
    (the default 1 % back-off); ``gamma_verified`` the H∞ norm of its true closed loop. Only a
    ``certified`` row carries a γ that a controller achieves; otherwise ``error`` says why.
    """

    reading: str
    gamma_min: float | None
    gamma: float | None
    gamma_verified: float | None
    certified: bool
    hinf_zd: float | None
    hinf_zf: float | None
    hinf_e: float | None
    controller_fastest_mode: float | None
    closed_loop_max_real_pole: float | None
    shifted_fastest_mode: float | None
    loop_shift_margin: float | None
    solver: str
    seconds: float
    error: str | None = None

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        return asdict(self)

    def number(self, name: str) -> float:
        """``gamma_min``, ``gamma`` or ``gamma_verified`` of a row that has it (a certified
        one); ``ValueError`` naming it otherwise."""
        values = {
            "gamma_min": self.gamma_min,
            "gamma": self.gamma,
            "gamma_verified": self.gamma_verified,
        }
        value = values[name]
        if value is None:
            raise ValueError(f"reading {self.reading!r} has no {name}")
        return value


#: How the readings are designed: Lemma 3.1's LMI (12) (the paper's method, not the default
#: Riccati paths), by the reference cvxpy formulation with the 1 % back-off that the numbers
#: in ``docs/reproduction.md`` were made with.
LMI_OPTIONS: dict[str, Any] = {"method": "lmi", "backend": "cvxpy", "backoff": 0.01}


def gamma_row(reading: Reading, *, solver: str = "CLARABEL", **options) -> GammaRow:
    """Synthesise and certify one reading by :data:`LMI_OPTIONS` (overridden by ``options``);
    a failed synthesis becomes a row with ``error``."""
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.synthesize import synthesize

    t0 = time.perf_counter()
    settings = {**LMI_OPTIONS, "strictly_proper": reading.strictly_proper, "solver": solver}
    try:
        d = synthesize(reading.plant(), options=SynthesisOptions(**{**settings, **options}))
    except SynthesisError as exc:
        return GammaRow(
            reading.label,
            None,
            None,
            None,
            False,
            None,
            None,
            None,
            None,
            None,
            None,
            None,
            solver,
            time.perf_counter() - t0,
            str(exc),
        )
    c = d.certificate
    return GammaRow(
        reading=reading.label,
        gamma_min=d.gamma_min,
        gamma=d.gamma,
        gamma_verified=d.gamma_verified,
        certified=d.certified,
        hinf_zd=c.hinf_zd,
        hinf_zf=c.hinf_zf,
        hinf_e=c.hinf_e,
        controller_fastest_mode=d.fastest_mode,
        closed_loop_max_real_pole=c.max_real_part,
        shifted_fastest_mode=d.diagnostics.shifted_controller.fastest_mode(),
        loop_shift_margin=d.diagnostics.loop_shift_margin,
        solver=solver,
        seconds=time.perf_counter() - t0,
    )


def gamma_table(
    readings=READINGS,
    *,
    solver: str = "CLARABEL",
    on_row: Callable[[int, int, GammaRow], None] | None = None,
    **options,
) -> list[GammaRow]:
    """One :class:`GammaRow` per reading; ``on_row(i, count, row)`` (1-based ``i``) is called
    as soon as each row is computed, so that a caller can show progress."""
    readings = list(readings)
    rows = []
    for index, reading in enumerate(readings, start=1):
        rows.append(gamma_row(reading, solver=solver, **options))
        if on_row is not None:
            on_row(index, len(readings), rows[-1])
    return rows


def markdown_table(rows: list[GammaRow]) -> str:
    """The rows as a Markdown table (γ to 4 significant digits, time in seconds)."""

    def fmt(v):
        return "—" if v is None else f"{v:.4g}"

    lines = [
        "| reading | γ_min (LMI) | γ (bound) | γ verified | certified | ‖T_zd‖∞ | ‖T_zf‖∞ "
        "| ‖[T_ed T_ef]‖∞ | max Re λ_cl (1/s) | solver | time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cert = "yes" if r.certified else ("no: " + (r.error or "")[:60])
        lines.append(
            f"| {r.reading} | {fmt(r.gamma_min)} | {fmt(r.gamma)} | {fmt(r.gamma_verified)} "
            f"| {cert} | {fmt(r.hinf_zd)} | {fmt(r.hinf_zf)} | {fmt(r.hinf_e)} "
            f"| {fmt(r.closed_loop_max_real_pole)} | {r.solver} | {r.seconds:.2f} |"
        )
    return "\n".join(lines)
