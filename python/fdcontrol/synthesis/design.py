"""The result of :func:`~fdcontrol.synthesis.synthesize.synthesize`: a certified design.

:class:`Design` holds what a user acts on — the controller, the bound γ, the certificate, the
settings that repeat the design, the signal names — and :class:`Diagnostics` how it was
found: the method and why, the back-off and why, every solve attempted, timings, the
reconstruction's conditioning, the transforms the problem went through.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdcontrol.analysis.certify import Certificate
from fdcontrol.detection.visibility import FaultVisibility
from fdcontrol.errors import ParameterError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.reconstruct import ReconstructionReport
from fdcontrol.synthesis.recovery import Attempt


@dataclass(frozen=True)
class Diagnostics:
    """How a design was found.

    Attributes
    ----------
    method, method_reason
        ``"riccati"``, ``"riccati-regularized"`` (γ-iteration,
        :mod:`fdcontrol.synthesis.riccati`) or ``"lmi"`` (LMI (12)), and why that method.
    backoff_used, backoff_reason
        The back-off ``δ`` of the delivered controller (``γ = (1 + δ) γ_min``; ``None`` with γ
        given) and why it was chosen (with ``backoff="auto"``: the smallest whose controller is
        well conditioned and certified).
    conditioning
        How the final solve chose among feasible points: ``"none"`` (the γ-optimal point),
        ``"xy-bound ..."`` or ``"feasibility ..."``.
    status, iterations
        Solver status of each LMI solve, and interior-point iterations summed over them.
    timings
        Seconds spent in ``"setup"`` (canonicalisation), ``"solve"``, ``"reconstruct"``,
        ``"certify"`` and ``"total"``.
    attempts
        Every solve tried, in order (:class:`fdcontrol.synthesis.recovery.Attempt`), recovery
        included.
    tradeoff
        Riccati paths: ``(ε, γ, controller fastest mode in rad/s)`` for each regularisation
        tried (``ε = None``: none). On a singular problem γ falls toward the infimum only as
        the controller gets faster: this is that trade-off, and ``max_speed`` bounds it.
    reconstruction
        Condition numbers met in (13) (NaN for a Riccati controller).
    loop_shift_margin
        Smallest singular value of ``I + D̂₀ D`` (1 when ``D = 0``): well below 1 the loop
        shift makes the controller much faster than ``shifted_controller``.
    shifted_controller
        The controller designed for the loop-shifted measurement ``y₀ = y - D u`` (the plant
        with ``D = 0``), with the same free gains ``B̂u``, ``D̂ru``; equal to the design's
        controller when ``D = 0``.
    transforms
        The transforms the plant's problem went through before the solver, in order
        (:mod:`fdcontrol.synthesis.transforms`).
    """

    method: str
    method_reason: str
    backoff_used: float | None
    backoff_reason: str
    conditioning: str
    status: str
    iterations: int
    timings: dict[str, float]
    attempts: tuple[Attempt, ...]
    tradeoff: tuple[tuple[float | None, float, float], ...]
    reconstruction: ReconstructionReport
    loop_shift_margin: float
    shifted_controller: Controller
    transforms: tuple[str, ...] = ()


@dataclass(frozen=True)
class Design:
    """Result of :func:`~fdcontrol.synthesis.synthesize.synthesize`.

    Attributes
    ----------
    plant_name
        The name of the plant designed for.
    controller
        Observer-controller (4) for the true plant (after the loop shift), SI units: an
        :class:`~fdcontrol.runtime.ObserverController` for a continuous plant, a
        :class:`~fdcontrol.runtime.DiscreteController` (the discrete recursion (4), designed in
        discrete time) for a discrete one.
    gamma
        The bound: the plant's ``‖T_inf‖∞ < gamma`` is what the solver proves.
    gamma_min
        The minimum γ found (equal to ``gamma`` without back-off, ``None`` when γ was given).
    certificate
        Stability, poles and the norms of each block of T_inf, computed independently of the
        solver on the user's plant (:func:`fdcontrol.analysis.certify.certify`).
    options
        Every setting the design was made with:
        ``synthesize(plant, options=design.options)`` repeats it.
    signals
        ``{"y": [(name, unit), ...], "u": [...], "r": [...]}`` from the plant's measurement,
        input and fault names (residual ``r_<fault>`` estimates fault ``<fault>``), used by
        :meth:`save`.
    diagnostics
        How the design was found (:class:`Diagnostics`).
    visibility
        Per fault, whether the residual sees it at DC (``z = 1`` in discrete time): the
        verdicts of :func:`fdcontrol.detection.visibility.fault_visibility` at the default
        floor; a certified design can still be blind to a fault, and :meth:`summary` says so.
    """

    plant_name: str
    controller: Controller
    gamma: float
    gamma_min: float | None
    certificate: Certificate
    options: SynthesisOptions
    signals: dict[str, list[tuple[str, str]]]
    diagnostics: Diagnostics
    visibility: tuple[FaultVisibility, ...] = ()

    @property
    def gamma_verified(self) -> float:
        """``‖T_inf‖∞`` of the true closed loop, computed independently of the solver."""
        return self.certificate.gamma_verified

    @property
    def certified(self) -> bool:
        """True only when the closed loop is stable and ``gamma_verified <= gamma (1 + 1e-3)``."""
        return self.certificate.within(self.gamma)

    @property
    def dt(self) -> float | None:
        """``None`` for a continuous-time design; the sample time (s) of a design made for a
        discrete plant, whose γ and certificate are discrete-time H∞ norms."""
        return self.controller.dt

    @property
    def time_domain(self) -> str:
        """``"continuous"`` or ``"discrete"`` (see :attr:`dt`)."""
        return self.controller.time_domain

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the true closed loop (rad/s; ``z``-plane poles in discrete time)."""
        return self.certificate.poles

    @property
    def controller_poles(self) -> np.ndarray:
        """Poles of the controller from ``y`` to ``[u; r]`` (rad/s; ``z`` in discrete time)."""
        return self.controller.poles()

    @property
    def fastest_mode(self) -> float:
        """Largest controller pole magnitude (rad/s; in discrete time ``max |log z| / dt``)."""
        return self.controller.fastest_mode()

    def save(
        self, path, *, discrete_dt: float | None = None, method: str = "zoh", cusum=None
    ) -> Path:
        """Write the controller file of this design (``docs/controller-format.md``).

        The signals' names and units come from the plant, and the provenance records γ,
        γ verified, the certificate and the plant name. ``discrete_dt`` (seconds) adds the
        discretised form, ``cusum`` the residual evaluator settings (see
        :func:`fdcontrol.controller_file.save_controller`). Returns the path. A design made
        in discrete time is saved by its discrete form only (``method``
        ``"discrete-design"``, at ``Design.dt``); ``discrete_dt`` must then be unset.
        """
        from fdcontrol.controller_file import design_provenance, save_controller

        if self.dt is not None and discrete_dt is not None:
            raise ParameterError(
                f"a design made in discrete time is saved at its own dt = {self.dt!r} s: "
                "leave discrete_dt unset"
            )
        return save_controller(
            path,
            self.controller,
            discrete_dt=discrete_dt,
            method=method,
            signals=self.signals,
            cusum=cusum,
            provenance=design_provenance(self),
        )

    def summary(self) -> str:
        """A few lines for a terminal: γ, its certificate, the norms per block, timings, and
        per fault whether the residual sees it (a ``WARNING`` line when it does not)."""
        c, diag = self.certificate, self.diagnostics
        verdict = "certified" if self.certified else "NOT CERTIFIED"
        domain = "" if self.dt is None else f" (discrete time, dt = {self.dt:g} s)"
        backoff = "none" if diag.backoff_used is None else f"{diag.backoff_used:g}"
        lines = [
            f"design for {self.plant_name}{domain}: {verdict}",
            f"  gamma (bound)        {self.gamma:.6g}",
            f"  gamma verified       {self.gamma_verified:.6g}  (stable: {c.stable}, "
            f"max Re pole {c.max_real_part:.4g} 1/s)",
            f"  ||T_zd||, ||T_zf||, ||[T_ed T_ef]||  "
            f"{c.hinf_zd:.4g}, {c.hinf_zf:.4g}, {c.hinf_e:.4g}",
            f"  controller fastest mode {self.fastest_mode:.4g} rad/s; "
            f"cond(I - XY) {diag.reconstruction.cond_i_minus_xy:.3g}",
            f"  method {diag.method} ({diag.method_reason}); back-off {backoff}: "
            f"{diag.backoff_reason}",
            f"  solver {self._solver_name()}: {diag.status}, {diag.iterations} iterations, "
            f"{len(diag.attempts)} solve attempts, {diag.timings['total']:.3f} s total",
        ]
        lines += [f"  {'' if v.seen else 'WARNING: '}{v.reason}" for v in self.visibility]
        return "\n".join(lines)

    def _solver_name(self) -> str:
        if self.diagnostics.method.startswith("riccati"):
            return "Riccati γ-iteration"
        if self.options.backend == "conic":
            return "Clarabel (direct conic)"
        return f"cvxpy {self.options.solver}"
