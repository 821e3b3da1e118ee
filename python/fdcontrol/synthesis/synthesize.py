"""Integrated synthesis of the generic dynamic observer (Lemma 3.1) with certification.

:func:`synthesize` takes a plant (1)-(3) and returns a :class:`Design`: the observer-controller
(4) for the true plant, the LMI bound γ, and an independent certificate of the closed loop.
It is a sequence of steps, each a function of this module that can be run and tested alone:

1. **Check** (:func:`check`): the options, and the plant must be stabilisable from ``u`` and
   detectable from ``y`` (PBH). The result is the :class:`SynthesisOptions` of the design.
2. **Scale** (:func:`initial_scaling`, :func:`scaled_lmi_plant`): the loop shift (for
   ``D != 0``) designs for the measurement ``y₀ = y - D u``, i.e. the plant with ``D = 0``;
   a diagonal state similarity (balancing of ``A``) and diagonal scalings of ``u`` and ``y₀``,
   none of which changes T_inf (9), bring the LMI data to unit scale.
3. **Rebalance** (:func:`rebalance`): a first solve of LMI (12) without pole region, and a
   further diagonal state scaling in which its ``X`` and ``Y`` are balanced.
4. **Solve** (:func:`minimise_gamma`): minimise γ in (12), subject to the closed-loop pole
   region (:class:`~fdcontrol.synthesis.lmi.PoleRegion`) if one is asked for.
5. **Back off** (:func:`back_off`): with ``backoff = δ > 0`` (or γ given) a last solve fixes
   ``γ = (1 + δ) γ_min`` and minimises ``t`` with ``X, Y <= t I``, which keeps the Lyapunov
   matrix and the reconstruction well conditioned.
6. **Reconstruct** (:func:`reconstruct_shifted`): the controller (13) in the scaled
   coordinates, then unscaled and balanced: the controller for ``y₀``.
7. **Map back** (:func:`map_back`): the loop shift back, with ``u = Ĉ₀ x̂ + D̂₀ y₀`` and
   ``y₀ = y - D u``: ``u = (I + D̂₀ D)⁻¹ (Ĉ₀ x̂ + D̂₀ y)``, and the observer and residual see
   ``y - D u``. The free gains ``B̂u``, ``D̂ru`` (Lemma 3.2) are then applied.
8. **Certify** (:func:`certify_design`): closed loop of the *true* plant and the final
   controller, its stability and ``‖T_inf‖∞`` computed independently
   (:mod:`fdcontrol.analysis.certify`).

A discrete-time plant (``plant.dt`` set) takes the same steps with the discrete analogue of
(12) in delta form (:mod:`fdcontrol.synthesis.time_base`): the LMI data are the delta plant
(:func:`~fdcontrol.synthesis.time_base.lmi_view`), the reconstruction gives the discrete
controller of eq. (4), certified by the discrete H∞ norm, and the design is a
:class:`~fdcontrol.runtime.DiscreteController` (``Design.dt`` set).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import scipy.linalg

from fdcontrol._arrays import as_matrix
from fdcontrol.analysis.certify import Certificate, certify
from fdcontrol.errors import InputError, ParameterError, SynthesisError
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis import conic, riccati
from fdcontrol.synthesis import time_base as discrete
from fdcontrol.synthesis.lmi import LmiPlant, LmiSolution, PoleRegion
from fdcontrol.synthesis.reconstruct import IoController, ReconstructionReport, reconstruct
from fdcontrol.synthesis.recovery import RECOVERY, Attempt, SolveRequest, solve

#: Values of ``method`` and ``backend`` (see :func:`synthesize`).
METHODS = ("auto", "lmi", "riccati", "riccati-regularized")
BACKENDS = ("conic", "cvxpy")
#: The back-offs ``δ`` that ``backoff="auto"`` tries, smallest first: the delivered γ is
#: within ``δ`` of γ_min, so the first entry keeps it within 0.2 % when it works.
AUTO_BACKOFFS = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
#: Largest ``cond(I - XY)`` accepted by ``backoff="auto"``: beyond it, (13) loses more than
#: half the digits of a double and the controller is an artefact of rounding.
COND_LIMIT = 1e8
#: Suffix of the step name of an xy-bound conditioning solve (once one fails in a design,
#: the larger back-offs go straight to the feasibility solve).
XY_STEP = " (xy-bound)"
#: Largest state dimension for which a failed Riccati path falls back to LMI (12) without
#: being asked (the LMI's interior-point cost grows like n^6; at n = 40 a solve takes minutes).
LMI_FALLBACK_MAX_N = 30
#: Regularisations ε tried on a singular problem (:func:`regularized`), largest first.
REGULARIZATIONS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
#: The ε ladder stops once γ improves by less than this (relative) from one ε to the next.
REGULARIZATION_RTOL = 2e-3
#: Back-offs of the Riccati central controller from γ_opt with ``backoff="auto"``, tried from
#: the smallest until the controller certifies (at γ_opt itself I - γ⁻²Y∞X∞ is singular).
RICCATI_BACKOFFS = (1e-4, 1e-3, 1e-2)

#: A free gain as recorded in :class:`SynthesisOptions`: rows of floats (exact and hashable).
Rows = tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class SynthesisOptions:
    """Every option of :func:`synthesize`, as checked: the record that repeats a design.

    The fields are the keywords of :func:`synthesize`, with the same names and meanings, so
    ``synthesize(plant, **dataclasses.asdict(design.options))`` makes the same design again
    (same solves, same numbers). Numbers are floats; a free gain ``b_u`` or ``d_ru`` given as a
    matrix is kept as a tuple of rows of floats (exact), ``b_u`` may also be ``"stabilizing"``,
    and ``None`` stands for the zero default. ``solver_options`` is a copy of the dict given
    (compared, not hashed).
    """

    gamma: float | None = None
    backoff: float | str = "auto"
    alpha: float | None = None
    rho: float | None = None
    min_damping: float | None = None
    strictly_proper: bool = False
    b_u: str | Rows | None = None
    d_ru: Rows | None = None
    scale: bool = True
    margin: float = 1e-7
    separation: float = 1.1
    conditioning: str = "xy-bound"
    solver: str = "CLARABEL"
    solver_options: dict | None = field(default=None, hash=False)
    require_certified: bool = True
    method: str = "auto"
    backend: str = "conic"
    max_speed: float | None = None
    radius: float | None = None
    discrete_form: str = "auto"

    @property
    def region(self) -> PoleRegion:
        """The closed-loop pole region of ``alpha`` (1/s), ``rho`` (rad/s), ``min_damping``
        and, in discrete time, ``radius``."""
        return PoleRegion(
            alpha=self.alpha, rho=self.rho, min_damping=self.min_damping, radius=self.radius
        )


#: The keywords of :func:`synthesize` (all of them are recorded in :class:`SynthesisOptions`).
OPTION_NAMES = tuple(f.name for f in fields(SynthesisOptions))


@dataclass(frozen=True)
class Design:
    """Result of :func:`synthesize`.

    Attributes
    ----------
    controller
        Observer-controller (4) for the true plant (after the loop shift), SI units.
    gamma
        The LMI bound: the plant's ``‖T_inf‖∞ < gamma`` is what the LMI solution proves.
    gamma_min
        The minimum γ of LMI (12) under the options' pole region (equal to ``gamma`` without
        back-off, ``None`` when γ was given).
    gamma_verified
        ``‖T_inf‖∞`` of the true closed loop, computed independently of the LMI.
    certified
        True only when the closed loop is stable and ``gamma_verified <= gamma (1 + 1e-3)``.
    certificate
        Stability, poles, and the norms of each block of T_inf.
    reconstruction
        Condition numbers met in (13).
    options
        Every option the design was made with:
        ``synthesize(plant, **dataclasses.asdict(design.options))`` repeats the design.
    status, iterations
        Solver status of each solve, and interior-point iterations summed over them.
    timings
        Seconds spent in ``"setup"`` (cvxpy canonicalisation), ``"solve"``,
        ``"reconstruct"``, ``"certify"`` and ``"total"``.
    conditioning
        How the final solve chose among feasible points: ``"none"`` (the γ-optimal point),
        ``"xy-bound ..."`` or ``"feasibility ..."`` (see ``conditioning`` in
        :func:`synthesize`).
    shifted_controller
        The controller designed for the loop-shifted measurement ``y₀ = y - D u``, i.e. for
        the plant with ``D = 0``, with the same free gains ``B̂u``, ``D̂ru`` as ``controller``
        (with ``b_u="stabilizing"`` that ``B̂u`` was computed for ``controller``). It equals
        ``controller`` when ``D = 0``.
    signals
        ``{"y": [(name, unit), ...], "u": [...], "r": [...]}`` from the plant's measurement,
        input and fault names (residual ``r_<fault>`` estimates fault ``<fault>``), used by
        :meth:`save`.
    loop_shift_margin
        Smallest singular value of ``I + D̂₀ D`` (1 when ``D = 0``); see
        :func:`loop_shift_margin`. Well below 1, the loop shift makes the controller much
        faster than ``shifted_controller``.
    method
        ``"riccati"`` (γ-iteration, :mod:`fdcontrol.synthesis.riccati`) or ``"lmi"`` (LMI (12)),
        and why that method: ``method_reason``.
    backoff_used, backoff_reason
        The back-off ``δ`` of the delivered controller (``γ = (1 + δ) γ_min``; ``None`` with γ
        given) and why it was chosen (with ``backoff="auto"``: the smallest of
        :data:`AUTO_BACKOFFS` whose controller is well conditioned and certified).
    attempts
        Every solve tried, in order (:class:`fdcontrol.synthesis.recovery.Attempt`): what was tried
        and how it ended, recovery included.
    tradeoff
        Riccati paths: ``(ε, γ, controller fastest mode in rad/s)`` for each regularisation
        tried (``ε = None``: none). On a singular problem γ falls toward the infimum only as
        the controller gets faster: this is that trade-off, and ``max_speed`` bounds it.
    dt
        The time domain: ``None`` for a continuous-time design; the sample time (s) of a
        design made for a discrete plant, whose ``controller`` and ``shifted_controller`` are
        then :class:`~fdcontrol.runtime.DiscreteController` objects (the discrete recursion
        (4)), whose γ and certificate are discrete-time H∞ norms.
    """

    plant_name: str
    controller: ObserverController
    gamma: float
    gamma_min: float | None
    gamma_verified: float
    certified: bool
    certificate: Certificate
    reconstruction: ReconstructionReport
    options: SynthesisOptions
    status: str
    iterations: int
    timings: dict[str, float]
    conditioning: str
    shifted_controller: ObserverController
    signals: dict[str, list[tuple[str, str]]]
    loop_shift_margin: float
    method: str = "lmi"
    method_reason: str = ""
    backoff_used: float | None = None
    backoff_reason: str = ""
    attempts: tuple[Attempt, ...] = ()
    tradeoff: tuple[tuple[float | None, float, float], ...] = ()
    dt: float | None = None

    @property
    def time_domain(self) -> str:
        """``"continuous"`` or ``"discrete"`` (see ``dt``)."""
        return "continuous" if self.dt is None else "discrete"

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
        """A few lines for a terminal: γ, its certificate, the norms per block, timings."""
        c = self.certificate
        verdict = "certified" if self.certified else "NOT CERTIFIED"
        domain = "" if self.dt is None else f" (discrete time, dt = {self.dt:g} s)"
        lines = [
            f"design for {self.plant_name}{domain}: {verdict}",
            f"  gamma (LMI bound)    {self.gamma:.6g}",
            f"  gamma verified       {self.gamma_verified:.6g}  (stable: {c.stable}, "
            f"max Re pole {c.max_real_part:.4g} 1/s)",
            f"  ||T_zd||, ||T_zf||, ||[T_ed T_ef]||  "
            f"{c.hinf_zd:.4g}, {c.hinf_zf:.4g}, {c.hinf_e:.4g}",
            f"  controller fastest mode {self.fastest_mode:.4g} rad/s; "
            f"cond(I - XY) {self.reconstruction.cond_i_minus_xy:.3g}",
            f"  method {self.method} ({self.method_reason}); back-off "
            f"{'none' if self.backoff_used is None else f'{self.backoff_used:g}'}: "
            f"{self.backoff_reason}",
            f"  solver {self._solver_name()}: {self.status}, {self.iterations} iterations, "
            f"{len(self.attempts)} solve attempts, {self.timings['total']:.3f} s total",
        ]
        return "\n".join(lines)

    def _solver_name(self) -> str:
        if self.method == "riccati":
            return "Riccati γ-iteration"
        if self.options.backend == "conic":
            return "Clarabel (direct conic)"
        return f"cvxpy {self.options.solver}"


@dataclass(frozen=True)
class Scaling:
    """``x = T x̃``, ``u = Su ũ``, ``y₀ = Sy ỹ`` (all diagonal, powers of two)."""

    T: np.ndarray
    Su: np.ndarray
    Sy: np.ndarray


def synthesize(
    plant,
    *,
    gamma: float | None = None,
    backoff: float | str = "auto",
    alpha: float | None = None,
    rho: float | None = None,
    min_damping: float | None = None,
    strictly_proper: bool = False,
    b_u=None,
    d_ru=None,
    scale: bool = True,
    margin: float = 1e-7,
    separation: float = 1.1,
    conditioning: str = "xy-bound",
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    require_certified: bool = True,
    method: str = "auto",
    backend: str = "conic",
    max_speed: float | None = None,
    radius: float | None = None,
    discrete_form: str = "auto",
) -> Design:
    """Design the generic dynamic observer (4) for ``plant`` by Lemma 3.1.

    Parameters
    ----------
    plant
        A :class:`fdcontrol.Plant` (any object with the matrices ``A, B, Bd, Bf, C, D,
        Dd, Df, Cz, Dz, Dzd``). The residual has one channel per fault, ``e = r - f``.
    gamma
        ``None`` minimises γ; a number asks for a controller with ``‖T_inf‖∞ < gamma``.
    backoff
        ``δ >= 0``: after minimising, settle for ``γ = (1 + δ) γ_min`` and use the slack to
        bound ``X`` and ``Y`` (better conditioned, slower controller). Needed because the
        γ-optimal point itself often has ``I - XY`` singular (the coupling condition
        ``ρ(XY) = γ²`` of the Riccati theory is active), and then (13) fails; ``backoff=0``
        asks for it anyway. ``"auto"`` (default) tries the back-offs of
        :data:`AUTO_BACKOFFS` from the smallest and delivers the first whose controller is
        certified and reconstructed with ``cond(I - XY) <= COND_LIMIT``; the choice and its
        reason are in ``Design.backoff_used`` and ``Design.backoff_reason``. With ``gamma``
        given, the conditioning objective is always used.
    alpha, rho, min_damping
        Closed-loop pole region: ``Re λ <= -alpha`` (1/s), ``|λ| <= rho`` (rad/s), damping
        ratio ``>= min_damping``. For a discrete plant (poles ``z``, ``δ = (z - 1)/dt``):
        ``alpha`` is ``|z| <= e^{-alpha dt}``, ``rho`` is ``|δ| <= rho``, i.e.
        ``|z - 1| <= rho dt``, and ``min_damping`` is the sector ``|Im δ| <= tan(acos ζ)
        (-Re δ)``, a cone with apex ``z = 1`` (each the continuous region as ``dt → 0``).
    radius
        Discrete plants only: closed-loop poles ``|z| <= radius``, ``0 < radius <= 1``.
    discrete_form
        Discrete plants only: ``"tustin"`` solves the problem exactly as a continuous one on
        its bilinear (Tustin) image, with the continuous γ search (eliminated form or
        Riccati) and the regions as discs in ``s``; ``"delta"`` solves the discrete LMI in
        delta form (:mod:`fdcontrol.synthesis.time_base`). ``"auto"`` (default, recorded as
        resolved) takes ``"tustin"`` unless ``min_damping``, ``strictly_proper`` or
        ``rho dt >= 2`` asks for ``"delta"``.
    strictly_proper
        ``D̂ = 0``: no direct feedthrough from ``y`` to ``u``. (The residual keeps its
        feedthrough ``D̂ry``; without it ``T_ef(∞) = -I`` and γ could not go below 1.)
    b_u, d_ru
        The free gains ``B̂u`` (n x nu) and ``D̂ru`` (nf x nu) of Lemma 3.2, default zero.
        They leave the closed loop unchanged, but ``Â`` is the dynamics of the observer when it
        is driven by *measured* ``(u, y)`` (a residual generator run on recorded data, or
        beside another controller). ``b_u="stabilizing"`` chooses ``B̂u`` so that ``Â`` is
        Hurwitz: ``B̂u = P Ĉᵀ`` from the filter Riccati equation of ``(Ā, Ĉ)`` with a tiny
        state weight, which mirrors the unstable poles of ``Ā`` into the left half-plane and
        barely moves the stable ones (``B̂u = 0`` when ``Ā`` is already Hurwitz). For a
        discrete plant the same with the discrete Riccati equation: ``Â`` Schur.
    scale
        Scale states, inputs and outputs before solving, and solve a second time in state
        coordinates where ``X`` and ``Y`` are balanced (recommended: this problem class is
        badly scaled and the first pass alone often leaves the conditioning solve unsolvable).
    margin
        Strictness margin of the LMIs, in the scaled coordinates.
    separation
        ``κ`` of the conditioning solve (back-off or given γ): ``[[X, κI], [κI, Y]] >= 0``
        keeps ``I - XY`` away from singular.
    conditioning
        How the final solve (back-off or given γ) picks its point: ``"xy-bound"`` minimises
        the bound ``t`` on ``X`` and ``Y`` with the separation above; should that solve fail,
        a plain feasibility solve at the same γ is used instead (an interior-point method then
        returns a point well inside the feasible set). ``"feasibility"`` goes straight to the
        latter; with a pole region Clarabel often fails the xy-bound solve, so this saves a
        solve. What was done is reported in ``Design.conditioning``.
    solver, solver_options
        Solver of the cvxpy formulation (default Clarabel) and its keyword options (with
        ``backend="conic"``: Clarabel settings).
    method
        ``"auto"`` (default): without a pole region or a strictly proper controller, the
        Riccati γ-iteration (:mod:`fdcontrol.synthesis.riccati`): on the problem itself when it
        is regular (``D12``, ``D21`` of full rank, no invariant zeros on the imaginary axis),
        as MATLAB's ``hinfsyn`` does, and on ε-regularised problems
        (:func:`regularized`, ``"riccati-regularized"``) when it is singular; else LMI (12).
        Should a Riccati path fail or its design not certify, LMI (12) is solved instead.
        ``"lmi"``, ``"riccati"`` or ``"riccati-regularized"`` forces one.
    max_speed
        Optional bound on the controller's fastest mode ``max |λ(Ā)|`` (rad/s). On a singular
        problem γ approaches its infimum only as the controller's gain and speed grow
        without bound (and the speed is what a sample rate must follow): the regularised
        Riccati path stops its ε ladder before the bound, and the LMI back-off ladder passes
        over faster controllers; with no controller within the bound,
        :class:`SynthesisError` says so. ``Design.tradeoff`` shows the trade-off.
    backend
        Formulation of LMI (12): ``"conic"`` (default, built straight for Clarabel,
        :mod:`fdcontrol.synthesis.conic`) or ``"cvxpy"`` (the readable reference,
        :mod:`fdcontrol.synthesis.lmi`). Either way a failed solve goes through the recovery
        sequence of :mod:`fdcontrol.synthesis.recovery`, recorded in ``Design.attempts``.
    require_certified
        Raise :class:`SynthesisError` when the certificate fails (default). With ``False`` the
        uncertified design is returned, ``certified`` set to ``False``.

    Returns
    -------
    Design
        Its ``options`` record every keyword above, checked:
        ``synthesize(plant, **dataclasses.asdict(design.options))`` makes the same design.
        The steps are the functions :func:`check`, :func:`initial_scaling`,
        :func:`rebalance`, :func:`minimise_gamma`, :func:`back_off`,
        :func:`reconstruct_shifted`, :func:`map_back` and :func:`certify_design`.

    Raises
    ------
    SynthesisError
        Unstabilisable/undetectable plant, solver failure or infeasibility, singular
        reconstruction, or (with ``require_certified``) a failed certificate.
    """
    t_start = time.perf_counter()
    options = check(plant, **{k: v for k, v in locals().items() if k in OPTION_NAMES})
    attempts: list[Attempt] = []
    scaling = initial_scaling(plant, options.scale)
    path, reason = choose_method(scaled_lmi_plant(plant, scaling, options.discrete_form), options)
    delivered = None
    if path.startswith("riccati"):
        delivered = riccati_design(plant, scaling, options, attempts, path)
    if delivered is None:
        if path.startswith("riccati"):
            if options.method != "auto":
                raise _attempts_error(f"the {path} path failed", attempts)
            if plant.A.shape[0] > LMI_FALLBACK_MAX_N:
                raise _attempts_error(
                    f"the {path} path failed, and LMI (12) is not tried as a fallback for "
                    f"n = {plant.A.shape[0]} > {LMI_FALLBACK_MAX_N} states (minutes to hours "
                    "of interior-point work); pass method='lmi' to run it anyway",
                    attempts,
                )
            reason = f"{reason}, but the {path} path failed (see attempts): LMI (12) instead"
        path = "lmi"
        try:
            delivered = lmi_design(plant, scaling, options, attempts)
        except SynthesisError as exc:
            if exc.attempts == tuple(attempts):
                raise
            first = str(exc).splitlines()[0]
            raise _attempts_error(first, attempts, type(exc)) from exc
    return assemble(plant, delivered, options, attempts, (path, reason), t_start)


@dataclass(frozen=True)
class Delivered:
    """What a method (Riccati or LMI) delivers to :func:`assemble`."""

    controller: ObserverController
    shifted_controller: ObserverController
    io_shifted: IoController
    certificate: Certificate
    report: ReconstructionReport
    gamma: float
    gamma_min: float | None
    solutions: list[LmiSolution]
    conditioning: str
    backoff_used: float | None
    backoff_reason: str
    reconstruct_seconds: float
    certify_seconds: float
    tradeoff: tuple = ()


def assemble(plant, d: Delivered, options, attempts, method: tuple[str, str], t_start) -> Design:
    """The :class:`Design` of a delivered controller, with its record of attempts."""
    total = time.perf_counter() - t_start
    return Design(
        plant_name=str(getattr(plant, "name", "plant")),
        controller=d.controller,
        gamma=d.gamma,
        gamma_min=d.gamma_min,
        gamma_verified=d.certificate.gamma_verified,
        certified=d.certificate.within(d.gamma),
        certificate=d.certificate,
        reconstruction=d.report,
        options=options,
        status=", ".join(s.status for s in d.solutions) or "riccati",
        iterations=sum(s.iterations for s in d.solutions),
        timings=_timings(d.solutions, total, d.reconstruct_seconds, d.certify_seconds),
        conditioning=d.conditioning,
        shifted_controller=d.shifted_controller,
        signals=_signals(plant),
        loop_shift_margin=loop_shift_margin(d.io_shifted.d, plant.D),
        method=method[0],
        method_reason=method[1],
        backoff_used=d.backoff_used,
        backoff_reason=d.backoff_reason,
        attempts=tuple(attempts),
        tradeoff=d.tradeoff,
        dt=getattr(plant, "dt", None),
    )


def _attempts_error(what: str, attempts: list[Attempt], kind=SynthesisError) -> SynthesisError:
    """``kind`` (a :class:`SynthesisError` class) saying ``what``, listing every attempt."""
    lines = "\n  ".join(a.line() for a in attempts)
    err = kind(f"{what}; attempts:\n  {lines}")
    err.attempts = tuple(attempts)
    return err


def check(plant, **options) -> SynthesisOptions:
    """Step 1: check the keywords of :func:`synthesize` and the plant; record them.

    Scalars must be finite (``backoff, margin >= 0``, ``separation = κ >= 1``, ``gamma > 0``,
    ``alpha >= 0`` in 1/s, ``rho > 0`` in rad/s, ``0 < min_damping < 1``); the plant must be
    stabilisable from ``u`` and detectable from ``y`` (PBH); ``b_u`` must be ``n x nu`` or
    ``"stabilizing"`` and ``d_ru`` ``nf x nu`` (the free gains of Lemma 3.2). Keywords not
    given take the defaults of :class:`SynthesisOptions`.

    Raises
    ------
    ParameterError
        An option is out of range (the message names it).
    SynthesisError
        The plant is not stabilisable or not detectable (the message names the modes).
    """
    o = {**{f.name: f.default for f in fields(SynthesisOptions)}, **options}
    if o["backoff"] != "auto":
        o["backoff"] = _scalar(
            "backoff", o["backoff"], lambda v: v >= 0, "need 'auto' or a finite number >= 0"
        )
    if o["max_speed"] is not None:
        o["max_speed"] = _scalar(
            "max_speed", o["max_speed"], lambda v: v > 0, "need a number > 0 (rad/s)"
        )
    for name, allowed in (("method", METHODS), ("backend", BACKENDS)):
        if o[name] not in allowed:
            raise ParameterError(f"`{name}` must be one of {allowed}, got {o[name]!r}")
    riccati_asked = str(o["method"]).startswith("riccati")
    has_region = any(o[k] is not None for k in ("alpha", "rho", "min_damping"))
    if riccati_asked and (has_region or o["strictly_proper"]):
        raise ParameterError(
            f"`method` = {o['method']!r} imposes neither a pole region nor a strictly proper "
            "controller: use method='lmi' (or 'auto') with alpha, rho, min_damping or "
            "strictly_proper"
        )
    o["margin"] = _scalar("margin", o["margin"], lambda v: v >= 0, "need a finite number >= 0")
    o["separation"] = _scalar(
        "separation", o["separation"], lambda v: v >= 1, "need a finite κ >= 1"
    )
    if o["conditioning"] not in ("xy-bound", "feasibility"):
        raise ParameterError(
            f"`conditioning` must be 'xy-bound' or 'feasibility', got {o['conditioning']!r}"
        )
    if o["gamma"] is not None:
        o["gamma"] = _scalar("gamma", o["gamma"], lambda v: v > 0, "need a finite number > 0")
    region = _pole_region(o["alpha"], o["rho"], o["min_damping"], o["radius"])
    o.update(
        alpha=region.alpha, rho=region.rho, min_damping=region.min_damping, radius=region.radius
    )
    _check_domain(plant, o)
    if getattr(plant, "dt", None) is not None:
        o["discrete_form"] = discrete.resolve_form(
            plant, o["discrete_form"], region, o["strictly_proper"]
        )
    _check_plant(plant)
    n, nu, nf = plant.A.shape[0], plant.B.shape[1], plant.Bf.shape[1]
    if isinstance(o["b_u"], str) and o["b_u"] != "stabilizing":
        raise ParameterError(f"`b_u` must be a matrix or 'stabilizing', got {o['b_u']!r}")
    if o["b_u"] is not None and not isinstance(o["b_u"], str):
        o["b_u"] = _rows(as_matrix("b_u", o["b_u"], n, nu, f"(n, nu) = ({n}, {nu})"))
    if o["d_ru"] is not None:
        o["d_ru"] = _rows(as_matrix("d_ru", o["d_ru"], nf, nu, f"(nf, nu) = ({nf}, {nu})"))
    if o["solver_options"] is not None:
        o["solver_options"] = dict(o["solver_options"])
    return SynthesisOptions(**o)


def _rows(m: np.ndarray) -> Rows:
    return tuple(tuple(row) for row in m.tolist())


def _matrix(rows: Rows | None, shape: tuple[int, int]) -> np.ndarray:
    """A recorded free gain as an array (``None``: zeros)."""
    if rows is None:
        return np.zeros(shape)
    return np.array(rows, dtype=np.float64).reshape(shape)


def _request(
    options: SynthesisOptions, region: bool = True, lmi_plant: LmiPlant | None = None, **changes
) -> SolveRequest:
    """The parts of a solve of (12) common to every solve of a design, with ``changes``; the
    pole region as ``lmi_plant`` poses it (discs in ``s`` for the Tustin form)."""
    pole_region = options.region
    if lmi_plant is not None and lmi_plant.tustin is not None:
        pole_region = PoleRegion(**discrete.tustin_region(options.region, lmi_plant.tustin))
    base = SolveRequest(
        region=pole_region if region else None,
        strictly_proper=options.strictly_proper,
        margin=options.margin,
    )
    return replace(base, **changes)


#: Clarabel settings of every solve of a Tustin-form problem (before the user's
#: ``solver_options``): Ruiz equilibration off. The Tustin data have entries of order
#: ``dt²`` beside entries of order 1 (the feedthroughs the map creates), and with
#: equilibration Clarabel's first KKT factorisation fails (``NumericalError``) on the paper
#: plant at every rate tried; without it the same problems solve to full accuracy.
TUSTIN_SOLVER_OPTIONS = {"equilibrate_enable": False}


def _solver_options(options: SynthesisOptions, lmi_plant: LmiPlant) -> dict | None:
    """The solver settings of a solve on ``lmi_plant``: :data:`TUSTIN_SOLVER_OPTIONS` for the
    Tustin form when the solver is Clarabel (the conic backend, or cvxpy with
    ``solver="CLARABEL"``), then ``options.solver_options``."""
    clarabel = options.backend == "conic" or str(options.solver).upper() == "CLARABEL"
    if lmi_plant.tustin is None or not clarabel:
        return options.solver_options
    return {**TUSTIN_SOLVER_OPTIONS, **(options.solver_options or {})}


def _solve(lmi_plant, request, options, attempts, step, recovery=RECOVERY) -> LmiSolution:
    """One solve of (12) through the recovery sequence of :mod:`fdcontrol.synthesis.recovery`."""
    return solve(
        lmi_plant,
        request,
        step=step,
        backend=options.backend,
        solver=options.solver,
        solver_options=_solver_options(options, lmi_plant),
        attempts=attempts,
        recovery=recovery,
    )


def choose_method(lmi_plant: LmiPlant, options: SynthesisOptions) -> tuple[str, str]:
    """``("riccati" | "lmi", why)`` for ``options.method`` (see :func:`synthesize`)."""
    if lmi_plant.dt is not None:
        return "lmi", "discrete-time plant: the discrete analogue of LMI (12) in delta form"
    tag = "" if lmi_plant.tustin is None else "discrete-time plant in Tustin form: "
    if options.method != "auto":
        return options.method, tag + "asked for"
    if not options.region.is_empty_constraint():
        return "lmi", tag + "a pole region is asked for (only LMI (12) imposes one)"
    if options.strictly_proper:
        return "lmi", "a strictly proper controller is asked for"
    regular, why = riccati.is_regular(lmi_plant)
    if regular:
        return "riccati", tag + "the problem is regular"
    return "riccati-regularized", f"{tag}the problem is singular ({why})"


def regularized(p: LmiPlant, eps: float) -> LmiPlant:
    """The plant ``p`` with ε-regularisation: it makes a singular problem regular.

    New disturbances ``ε I`` on every measurement and every state, new regulated outputs
    ``ε x`` and ``ε u`` (ε relative to the unit-scaled data of :func:`scaled_lmi_plant`). The
    true ``T_inf`` is a sub-block of the regularised one, so a controller with regularised
    norm below γ has true ``‖T_inf‖∞ < γ`` too (the certificate computes the true value).
    """
    n, nu = p.B.shape
    ny, nz, nd = p.C.shape[0], p.Cz.shape[0], p.Bd.shape[1]
    return LmiPlant(
        A=p.A,
        B=p.B,
        Bf=p.Bf,
        C=p.C,
        Df=p.Df,
        Bd=np.hstack([p.Bd, np.zeros((n, ny)), eps * np.eye(n)]),
        Dd=np.hstack([p.Dd, eps * np.eye(ny), np.zeros((ny, n))]),
        Cz=np.vstack([p.Cz, eps * np.eye(n), np.zeros((nu, n))]),
        Dz=np.vstack([p.Dz, np.zeros((n, nu)), eps * np.eye(nu)]),
        Dzd=np.block([[p.Dzd, np.zeros((nz, ny + n))], [np.zeros((n + nu, nd + ny + n))]]),
        Dzf=np.vstack([p.dzf, np.zeros((n + nu, p.Bf.shape[1]))]),
        tustin=p.tustin,
        D_shift=p.D_shift,
    )


def riccati_design(plant, scaling: Scaling, options, attempts, path="riccati"):
    """The Riccati path: γ-iteration and central controller, certified; ``None`` on failure.

    ``path="riccati"`` solves the problem as it is (it must be regular);
    ``"riccati-regularized"`` solves :func:`regularized` problems for ε in
    :data:`REGULARIZATIONS`, largest ε first, while each ε improves γ by at least
    :data:`REGULARIZATION_RTOL` (and ``max_speed`` is not exceeded), and delivers the last
    certified one: γ approaches the infimum of a singular problem only as the controller's
    gain grows (``Design.tradeoff`` lists each ε). The central controller is formed at
    ``(1 + δ) γ_opt``, ``δ`` the first of :data:`RICCATI_BACKOFFS` whose controller certifies
    (``backoff="auto"``) or the given ``backoff``. Each solve is recorded in ``attempts``.
    """
    ladder = RICCATI_BACKOFFS if options.backoff == "auto" else (options.backoff,)
    lmi_plant = scaled_lmi_plant(plant, scaling, options.discrete_form)
    eps_list = (None,) if path == "riccati" else REGULARIZATIONS
    candidates = _riccati_candidates(
        plant, lmi_plant, eps_list, options, ladder[0], attempts, scaling
    )
    table = tuple((c.eps, c.solution.gamma, c.speed) for c in candidates)
    for c in reversed(candidates):
        for backoff in ladder if options.gamma is None else ladder[:1]:
            formed = c.solution if backoff == ladder[0] else _reformed(c, backoff, attempts)
            if formed is None:
                continue
            d = _riccati_delivered(plant, scaling, options, formed, attempts, c.eps)
            if d is not None:
                used = None if options.gamma is not None else backoff
                return replace(d, backoff_used=used, tradeoff=table)
    return None


@dataclass(frozen=True)
class _Candidate:
    """One γ-iteration of the Riccati path: ε (``None``: not regularised), the problem solved,
    its solution, and the fastest mode (rad/s) of its controller for the true plant."""

    eps: float | None
    problem: LmiPlant
    solution: riccati.RiccatiSolution
    speed: float

    @property
    def step(self) -> str:
        """Name of the step in ``Design.attempts``."""
        return "Riccati" if self.eps is None else f"Riccati ε = {self.eps:g}"


def _reformed(c: _Candidate, backoff: float, attempts) -> riccati.RiccatiSolution | None:
    """The central controller of ``c.problem`` re-formed at ``(1 + backoff) γ_opt`` (no
    γ-iteration: one level test), or ``None`` if that fails."""
    t0 = time.perf_counter()
    target = (1.0 + backoff) * c.solution.gamma_opt
    try:
        again = riccati.solve_riccati(c.problem, gamma=target, check_regular=False)
    except SynthesisError as exc:
        attempts.append(Attempt(c.step, f"back-off {backoff:g}", "failed", str(exc), _since(t0)))
        return None
    attempts.append(
        Attempt(c.step, f"back-off {backoff:g}", "solved", f"γ = {target:.6g}", _since(t0))
    )
    return replace(again, gamma_opt=c.solution.gamma_opt)


def _riccati_candidates(plant, lmi_plant, eps_list, options, backoff, attempts, scaling):
    """A :class:`_Candidate` per ε of ``eps_list``, stopping once γ stops improving."""
    out: list[_Candidate] = []
    for eps in eps_list:
        t0 = time.perf_counter()
        problem = lmi_plant if eps is None else regularized(lmi_plant, eps)
        step = "Riccati" if eps is None else f"Riccati ε = {eps:g}"
        try:
            sol = riccati.solve_riccati(problem, gamma=options.gamma, backoff=backoff)
        except SynthesisError as exc:
            attempts.append(Attempt(step, "γ-iteration", "failed", str(exc), _since(t0)))
            break
        speed = _speed(_continuous_io(sol.controller, lmi_plant, scaling, plant.D))
        message = f"γ = {sol.gamma:.6g}, controller fastest mode {speed:.3g} rad/s"
        attempts.append(Attempt(step, "γ-iteration", "solved", message, _since(t0)))
        if options.max_speed is not None and speed > options.max_speed:
            break
        if out and sol.gamma >= out[-1].solution.gamma * (1 - REGULARIZATION_RTOL):
            break  # less than REGULARIZATION_RTOL better, for a faster controller: stop here
        out.append(_Candidate(eps, problem, sol, speed))
    return out


def _speed(k: IoController) -> float:
    """Fastest mode ``max |λ(Ā)|`` of a controller (rad/s; 0 for a static gain)."""
    return float(np.max(np.abs(np.linalg.eigvals(k.a)))) if k.a.size else 0.0


def _riccati_delivered(plant, scaling, options, sol, attempts, eps) -> Delivered | None:
    """Unscale, map back and certify one Riccati controller; ``None`` unless certified."""
    t_rec = time.perf_counter()
    io_shifted = to_plant_time(
        sol.controller, scaled_lmi_plant(plant, scaling, options.discrete_form), scaling
    )
    controller, shifted = map_back(io_shifted, plant, options)
    t_cert = time.perf_counter()
    certificate = certify(plant, controller)
    ok = certificate.within(sol.gamma)
    step = "Riccati" if eps is None else f"Riccati ε = {eps:g}"
    message = (
        f"certified ‖T_inf‖∞ = {certificate.gamma_verified:.6g} against γ = {sol.gamma:.6g} "
        f"(stable: {certificate.stable})"
    )
    attempts.append(
        Attempt(step, "certificate", "solved" if ok else "failed", message, _since(t_cert))
    )
    if not ok:
        return None
    nan = float("nan")
    reason = "central controller at (1 + δ) γ_opt: at γ_opt itself I - γ⁻²Y∞X∞ is singular"
    if eps is not None:
        reason += f"; regularisation ε = {eps:g}"
    return Delivered(
        controller=controller,
        shifted_controller=shifted,
        io_shifted=io_shifted,
        certificate=certificate,
        report=ReconstructionReport(nan, nan, nan, nan, nan),
        gamma=sol.gamma,
        gamma_min=sol.gamma_opt,
        solutions=[],
        conditioning="none (Riccati central controller)",
        backoff_used=None,
        backoff_reason=reason,
        reconstruct_seconds=t_cert - t_rec,
        certify_seconds=time.perf_counter() - t_cert,
    )


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _eliminated(options: SynthesisOptions, region: bool) -> bool:
    """Whether a γ minimisation may use the eliminated form (X, Y only; no controller)."""
    no_region = not region or options.region.is_empty_constraint()
    return (
        options.backend == "conic"
        and options.gamma is None
        and no_region
        and (not options.strictly_proper or not region)
    )


def _gamma_min(lmi_plant, options, attempts, step: str, region: bool) -> LmiSolution:
    """Minimum γ of (12): the eliminated form when it applies (:func:`_eliminated`), else
    (or if it fails) the full form through the recovery sequence."""
    if lmi_plant.dt is None and _eliminated(options, region):
        t0 = time.perf_counter()
        try:
            g, x, y, info = conic.gamma_min_eliminated(
                lmi_plant,
                margin=options.margin,
                solver_options=_solver_options(options, lmi_plant),
            )
        except SynthesisError as exc:
            attempts.append(Attempt(step, "eliminated form", "failed", str(exc), _since(t0)))
        else:
            attempts.append(Attempt(step, "eliminated form", "solved", info["status"], _since(t0)))
            empty = np.empty((0, 0))
            return LmiSolution(
                X=x,
                Y=y,
                A_t=empty,
                By_t=empty,
                C_t=empty,
                Cr_t=empty,
                D_hat=empty,
                Dry_t=empty,
                gamma=g,
                status=f"{info['status']} (eliminated)",
                iterations=info["iterations"],
                setup_seconds=info["setup_seconds"],
                solve_seconds=info["solve_seconds"],
            )
    return _solve(lmi_plant, _request(options, region, lmi_plant), options, attempts, step)


def rebalance(plant, scaling: Scaling, options: SynthesisOptions, attempts: list | None = None):
    """Step 3: a first solve of (12), then state coordinates where ``X`` and ``Y`` balance.

    Only with ``options.scale``: the first pass leaves out the (costly) pole region and is at
    the given γ if any, else minimises γ (by the eliminated form when it applies). Returns
    ``([first solution], rebalanced scaling)``, or ``([], scaling)`` unchanged without
    scaling. See :func:`rebalanced` for the scaling.
    """
    if not options.scale:
        return [], scaling
    attempts = [] if attempts is None else attempts
    lmi_plant = scaled_lmi_plant(plant, scaling, options.discrete_form)
    if options.gamma is None:
        first = _gamma_min(lmi_plant, options, attempts, "rebalance", region=False)
    else:
        request = _request(options, False, gamma=options.gamma)
        first = _solve(lmi_plant, request, options, attempts, "rebalance")
    return [first], rebalanced(scaling, first)


def minimise_gamma(
    lmi_plant: LmiPlant, options: SynthesisOptions, attempts: list | None = None
) -> list[LmiSolution]:
    """Step 4: minimise γ (the bound on ``‖T_inf‖∞`` (8)-(9)) in LMI (12), in the pole region.

    Returns ``[solution]``, or ``[]`` when γ is given (nothing to minimise). With a back-off
    to follow and no pole region, the eliminated form gives γ_min (the controller comes from
    the back-off solve); with ``backoff=0`` the full form is solved, since its point is the
    one reconstructed.
    """
    if options.gamma is not None:
        return []
    attempts = [] if attempts is None else attempts
    if options.backoff == 0:
        request = _request(options, lmi_plant=lmi_plant)
        return [_solve(lmi_plant, request, options, attempts, "minimise γ")]
    return [_gamma_min(lmi_plant, options, attempts, "minimise γ", region=True)]


def back_off(
    lmi_plant: LmiPlant,
    gamma_min: float | None,
    options: SynthesisOptions,
    attempts: list | None = None,
    backoff: float | None = None,
    recovery: tuple[str, ...] = RECOVERY,
) -> tuple[list[LmiSolution], str]:
    """Step 5: the conditioning solve at ``γ = (1 + δ) γ_min`` (``δ = backoff``, default
    ``options.backoff``, the first of :data:`AUTO_BACKOFFS` for ``"auto"``) or at the given
    γ; returns ``([solution], how)``, or ``([], "none")`` with ``δ = 0`` and no γ.

    ``options.conditioning == "xy-bound"`` minimises ``t`` with ``X, Y <= t I`` and
    ``[[X, κI], [κI, Y]] >= 0`` (κ = ``options.separation``), falling back to a feasibility
    solve at the same γ (through ``recovery``) if that fails; ``"feasibility"`` does the
    latter only.
    """
    attempts = [] if attempts is None else attempts
    delta = options.backoff if backoff is None else backoff
    if delta == "auto":
        delta = AUTO_BACKOFFS[0]
    if options.gamma is None and delta <= 0:
        return [], "none"
    target = options.gamma if options.gamma is not None else (1.0 + delta) * gamma_min
    step = "conditioning at γ" if options.gamma is not None else f"back off δ = {delta:g}"
    xy_failed = any(a.step.endswith(XY_STEP) and a.outcome != "solved" for a in attempts)
    if options.conditioning == "xy-bound" and not xy_failed:
        request = _request(
            options, True, lmi_plant, gamma=target, xy_bound=True, separation=options.separation
        )
        try:
            sol = _solve(lmi_plant, request, options, attempts, step + XY_STEP, RECOVERY[:1])
            return [sol], f"xy-bound (separation {options.separation:g})"
        except SynthesisError:
            chosen = "feasibility (xy-bound solve failed)"
    elif options.conditioning == "xy-bound":
        chosen = "feasibility (xy-bound solve failed at a smaller back-off)"
    else:
        chosen = "feasibility"
    request = _request(options, True, lmi_plant, gamma=target)
    return [_solve(lmi_plant, request, options, attempts, step, recovery=recovery)], chosen


def lmi_design(plant, scaling: Scaling, options: SynthesisOptions, attempts) -> Delivered:
    """The LMI path: rebalance, minimise γ, then back off and deliver (steps 3-8).

    With ``backoff="auto"`` the back-offs of :data:`AUTO_BACKOFFS` are tried from the
    smallest; the first whose controller is certified with ``cond(I - XY) <= COND_LIMIT`` is
    delivered (a failed solve or reconstruction, an uncertified or unstable loop moves on to
    the next). Otherwise the one back-off asked for (or the given γ) is delivered.
    """
    solutions, scaling = rebalance(plant, scaling, options, attempts)
    lmi_plant = scaled_lmi_plant(plant, scaling, options.discrete_form)
    solutions += minimise_gamma(lmi_plant, options, attempts)
    gamma_min = solutions[-1].gamma if options.gamma is None else None
    ladder = _ladder(options)
    rejected: list[str] = []
    for backoff in ladder[:-1]:
        try:
            d = deliver(
                plant,
                lmi_plant,
                scaling,
                gamma_min,
                options,
                attempts,
                backoff,
                RECOVERY[:2],
                require_certified=False,
            )
        except SynthesisError as exc:
            rejected.append(f"{_delta(backoff)}: {str(exc).splitlines()[0]}")
            continue
        why_not = _rejection(d, options.max_speed)
        if why_not is None:
            reason = _backoff_reason(options, backoff, rejected, None)
            return replace(d, solutions=solutions + d.solutions, backoff_reason=reason)
        rejected.append(f"{_delta(backoff)}: {why_not}")
    last = ladder[-1]
    minimum = solutions[-1] if options.gamma is None and solutions else None
    try:
        d = deliver(
            plant,
            lmi_plant,
            scaling,
            gamma_min,
            options,
            attempts,
            last,
            RECOVERY,
            require_certified=options.require_certified,
            minimum=minimum,
        )
    except SynthesisError as exc:
        rejected.append(f"{_delta(last)}: {str(exc).splitlines()[0]}")
        raise _attempts_error(_ladder_failure(rejected), attempts, type(exc)) from exc
    why_not = _rejection(d, options.max_speed) if len(ladder) > 1 else None
    if options.max_speed is not None and (speed := d.controller.fastest_mode()) > options.max_speed:
        rejected.append(f"{_delta(last)}: controller fastest mode {speed:.3g} rad/s")
        raise _attempts_error(
            f"no controller within max_speed = {options.max_speed:g} rad/s: " + "; ".join(rejected),
            attempts,
        )
    reason = _backoff_reason(options, last, rejected, why_not)
    return replace(d, solutions=solutions + d.solutions, backoff_reason=reason)


def _delta(backoff) -> str:
    return "γ given" if backoff is None else f"δ = {backoff:g}"


def _ladder(options: SynthesisOptions) -> tuple:
    """Back-offs to try: :data:`AUTO_BACKOFFS`, the one asked for, or ``(None,)`` with γ."""
    if options.gamma is not None:
        return (None,)
    if options.backoff == "auto":
        return AUTO_BACKOFFS
    return (options.backoff,)


def _rejection(d: Delivered, max_speed: float | None = None) -> str | None:
    """Why ``backoff="auto"`` passes over a delivered controller, or ``None`` to accept it."""
    if not d.certificate.within(d.gamma):
        return (
            f"not certified (‖T_inf‖∞ = {d.certificate.gamma_verified:.6g}, stable: "
            f"{d.certificate.stable})"
        )
    if not d.report.cond_i_minus_xy <= COND_LIMIT:
        return f"cond(I - XY) = {d.report.cond_i_minus_xy:.3g} > {COND_LIMIT:g}"
    if max_speed is not None and (speed := d.controller.fastest_mode()) > max_speed:
        return f"controller fastest mode {speed:.3g} rad/s > max_speed = {max_speed:g}"
    return None


def _backoff_reason(options, backoff, rejected: list[str], why_not: str | None) -> str:
    if options.gamma is not None:
        return "γ given: no back-off"
    if options.backoff != "auto":
        return "asked for"
    head = (
        f"smallest of {AUTO_BACKOFFS} with a certified controller and cond(I - XY) <= "
        f"{COND_LIMIT:g}"
        if why_not is None
        else f"largest of {AUTO_BACKOFFS}, delivered although {why_not}"
    )
    return head + ("" if not rejected else "; passed over: " + "; ".join(rejected))


def _ladder_failure(rejected: list[str]) -> str:
    return "no back-off gave a controller: " + "; ".join(rejected)


def deliver(
    plant,
    lmi_plant,
    scaling,
    gamma_min,
    options,
    attempts,
    backoff,
    recovery=RECOVERY,
    require_certified: bool = True,
    minimum: LmiSolution | None = None,
) -> Delivered:
    """Steps 5-8 at one back-off: solve, reconstruct, map back, certify (raising with
    ``require_certified`` when the certificate fails). ``minimum``: the full-form solution of
    the γ minimisation, reconstructed itself when ``backoff = 0``."""
    final, chosen = back_off(lmi_plant, gamma_min, options, attempts, backoff, recovery)
    if not final:
        # δ = 0: the γ-optimal point of the (full-form) minimisation is reconstructed.
        final = [minimum] if minimum is not None else []
    if not final:
        raise SynthesisError("backoff = 0 needs the full γ-minimisation's solution")
    t_rec = time.perf_counter()
    io_shifted, report = reconstruct_shifted(lmi_plant, final[-1], scaling)
    controller, shifted = map_back(io_shifted, plant, options)
    t_cert = time.perf_counter()
    gamma = final[-1].gamma
    certificate = certify_design(plant, controller, gamma, report, require_certified)
    return Delivered(
        controller=controller,
        shifted_controller=shifted,
        io_shifted=io_shifted,
        certificate=certificate,
        report=report,
        gamma=gamma,
        gamma_min=gamma_min,
        solutions=[] if final[-1] is minimum else final,
        conditioning=chosen,
        backoff_used=backoff,
        backoff_reason="",
        reconstruct_seconds=t_cert - t_rec,
        certify_seconds=time.perf_counter() - t_cert,
    )


def reconstruct_shifted(
    lmi_plant: LmiPlant, solution: LmiSolution, scaling: Scaling
) -> tuple[IoController, ReconstructionReport]:
    """Step 6: the controller (13) from ``y₀ = y - D u`` to ``[u; r]``, in the plant's units.

    Reconstruction (13) in the scaled coordinates (``M Nᵀ = I - XY``), then the scaling undone
    (``u = Su ũ``, ``ỹ = Sy⁻¹ y₀``) and the controller state balanced; I/O unchanged. In
    discrete time (:func:`to_plant_time`) the controller is then mapped to ``z``: from the
    delta form by ``Ā = I + dt Ā_δ``, ``B̄y = dt B̄y_δ``; from the Tustin form by
    ``K(z) = K_c(s)`` (:func:`fdcontrol.synthesis.time_base.from_tustin`).
    """
    io_scaled, report = reconstruct(lmi_plant, solution)
    return to_plant_time(io_scaled, lmi_plant, scaling), report


def _continuous_io(io_scaled: IoController, lmi_plant: LmiPlant, scaling: Scaling, D=None):
    """A controller of ``lmi_plant``'s LMI in the plant's units, balanced, in continuous time
    (for the Tustin form: with ``D_shift`` put back, the controller of the Tustin plant);
    ``D`` given: loop-shifted back to it too."""
    if lmi_plant.tustin is not None:
        io_scaled = loop_shift_back(io_scaled, lmi_plant.D_shift)
    io = _balance(unscale(io_scaled, scaling))
    return io if D is None else loop_shift_back(io, D)


def to_plant_time(io_scaled: IoController, lmi_plant: LmiPlant, scaling: Scaling) -> IoController:
    """The controller for ``y₀ = y - D u`` in the plant's units and time domain from one of
    ``lmi_plant``'s (scaled) LMI: unscaled and balanced; in delta form then sampled
    (``Ā = I + dt Ā_δ``, ``B̄y = dt B̄y_δ``); in Tustin form the ``u → y`` feedthrough of the
    Tustin plant put back (loop shift) and mapped by ``K(z) = K_c(s)``
    (:func:`fdcontrol.synthesis.time_base.from_tustin`)."""
    io = _continuous_io(io_scaled, lmi_plant, scaling)
    if lmi_plant.tustin is not None:
        return IoController(**discrete.from_tustin(io, lmi_plant.tustin))
    if lmi_plant.dt is not None:
        a, b_y = discrete.from_delta(io.a, io.b_y, lmi_plant.dt)
        return replace(io, a=a, b_y=b_y)
    return io


def map_back(
    io_shifted: IoController, plant, options: SynthesisOptions
) -> tuple[ObserverController, ObserverController]:
    """Step 7: loop shift back to the true ``D``, then the free gains of Lemma 3.2.

    Returns ``(controller, shifted_controller)``: the observer-controller (4) for the true
    plant, and the one for the plant with ``D = 0`` (measurement ``y₀``) with the same
    ``B̂u`` (n x nu) and ``D̂ru`` (nf x nu). ``b_u="stabilizing"`` computes ``B̂u`` for the
    true controller (:func:`stabilizing_b_u`). For a discrete plant the algebra is the same
    (the signal equations hold at each sample) and both are
    :class:`~fdcontrol.runtime.DiscreteController` objects at ``plant.dt``.
    """
    n, nu, nf = plant.A.shape[0], plant.B.shape[1], plant.Bf.shape[1]
    io_true = loop_shift_back(io_shifted, plant.D)
    dt = getattr(plant, "dt", None)
    if options.b_u == "stabilizing":
        b_u = stabilizing_b_u(io_true.a, io_true.c, discrete=dt is not None)
    else:
        b_u = _matrix(options.b_u, (n, nu))
    d_ru = _matrix(options.d_ru, (nf, nu))
    pair = (with_free_gains(io_true, b_u, d_ru), with_free_gains(io_shifted, b_u, d_ru))
    if dt is None:
        return pair
    return tuple(discrete.as_discrete_controller(k, dt) for k in pair)


def certify_design(
    plant,
    controller: ObserverController,
    gamma: float,
    report: ReconstructionReport,
    require_certified: bool = True,
) -> Certificate:
    """Step 8: the independent certificate of the true closed loop (5), (9).

    With ``require_certified``, raise :class:`SynthesisError` unless the loop is stable and
    ``‖T_inf‖∞ <= γ (1 + 1e-3)`` (:meth:`Certificate.within`).
    """
    certificate = certify(plant, controller)
    if require_certified and not certificate.within(gamma):
        raise SynthesisError(
            f"design failed certification: LMI bound γ = {gamma:.6g}, but the closed "
            f"loop has ‖T_inf‖∞ = {certificate.gamma_verified:.6g} (stable: "
            f"{certificate.stable}); cond(I - XY) = {report.cond_i_minus_xy:.3g}. "
            "Try backoff > 0 or a pole region."
        )
    return certificate


def _timings(solutions, total: float, reconstruct_s: float, certify_s: float) -> dict:
    """``Design.timings`` (seconds): solver setup and solve summed over the solves."""
    return {
        "setup": sum(s.setup_seconds for s in solutions),
        "solve": sum(s.solve_seconds for s in solutions),
        "reconstruct": reconstruct_s,
        "certify": certify_s,
        "total": total,
    }


def _signals(plant) -> dict[str, list[tuple[str, str]]]:
    """Names and units of ``y``, ``u`` and ``r`` (one residual per fault) from the plant."""
    ny, nu, nf = plant.C.shape[0], plant.B.shape[1], plant.Bf.shape[1]

    def pairs(kind, count, prefix):
        names = getattr(plant, f"{kind}_names", None) or [f"{prefix}{i + 1}" for i in range(count)]
        units = getattr(plant, f"{kind}_units", None) or [""] * count
        return list(zip(names, units, strict=True))

    return {
        "y": pairs("output", ny, "y"),
        "u": pairs("input", nu, "u"),
        "r": [(f"r_{name}", unit) for name, unit in pairs("fault", nf, "f")],
    }


def _scalar(name: str, value, ok, words: str) -> float:
    """``value`` as a float, or a :class:`ParameterError` naming ``name`` and ``words``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"`{name}` = {value!r} is invalid: {words}")
    value = float(value)
    if not (np.isfinite(value) and ok(value)):
        raise ParameterError(f"`{name}` = {value!r} is invalid: {words}")
    return value


def _check_domain(plant, o: dict) -> None:
    """Options that exist in one time domain only (see :func:`synthesize`)."""
    if getattr(plant, "dt", None) is None:
        if o["radius"] is not None:
            raise ParameterError("`radius` (|z| <= radius) is for discrete-time plants only")
        if o["discrete_form"] != "auto":
            raise ParameterError("`discrete_form` is for discrete-time plants only")
        return
    unsupported = {
        "max_speed": o["max_speed"] is not None,
        f"method={o['method']!r}": o["method"] not in ("auto", "lmi"),
    }
    bad = [name for name, given in unsupported.items() if given]
    if bad:
        raise ParameterError(
            f"discrete-time plant (dt = {plant.dt!r} s): {', '.join(bad)} not supported; the "
            "discrete synthesis is LMI (12) with the regions alpha, radius, rho, min_damping"
        )


def _pole_region(alpha, rho, min_damping, radius=None) -> PoleRegion:
    if alpha is not None:
        alpha = _scalar("alpha", alpha, lambda v: v >= 0, "need a finite number >= 0 (1/s)")
    if rho is not None:
        rho = _scalar("rho", rho, lambda v: v > 0, "need a finite number > 0 (rad/s)")
    if min_damping is not None:
        # ζ = 1 is the negative real axis: the sector LMI degenerates and is never strict.
        min_damping = _scalar("min_damping", min_damping, lambda v: 0 < v < 1, "need 0 < ζ < 1")
    if radius is not None:
        radius = _scalar("radius", radius, lambda v: 0 < v <= 1, "need 0 < radius <= 1")
    return PoleRegion(alpha=alpha, rho=rho, min_damping=min_damping, radius=radius)


#: What :func:`synthesize` reads from its ``plant``: the matrices of eqs. (1)-(3) and the PBH tests.
PLANT_ATTRIBUTES = (
    "A",
    "B",
    "Bd",
    "Bf",
    "C",
    "D",
    "Dd",
    "Df",
    "Cz",
    "Dz",
    "Dzd",
    "unstabilizable_modes",
    "undetectable_modes",
)


def _check_plant(plant) -> None:
    """Reject a non-plant (:class:`~fdcontrol.errors.InputError`) and plants no controller can
    stabilise, naming the failing modes (PBH)."""
    missing = [name for name in PLANT_ATTRIBUTES if not hasattr(plant, name)]
    if missing:
        raise InputError(
            f"`plant` must be a fdcontrol.Plant; got {type(plant).__name__}, which lacks "
            f"{', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}"
        )
    bad_u = plant.unstabilizable_modes()
    if len(bad_u):
        raise SynthesisError(
            f"plant {getattr(plant, 'name', '')!r} is not stabilisable from u: "
            f"uncontrollable modes with Re λ >= 0: {_modes(bad_u)}"
        )
    bad_y = plant.undetectable_modes()
    if len(bad_y):
        raise SynthesisError(
            f"plant {getattr(plant, 'name', '')!r} is not detectable from y: "
            f"unobservable modes with Re λ >= 0: {_modes(bad_y)}"
        )


def _modes(modes) -> str:
    return ", ".join(f"{complex(m):.6g}" for m in modes)


def initial_scaling(plant, scale: bool = True) -> Scaling:
    """Step 2: the diagonal scalings ``x = T x̃``, ``u = Su ũ``, ``y₀ = Sy ỹ`` of the LMI data.

    Balancing of ``A`` for the states, then unit column norms of ``[B; Dz]`` for ``u`` and
    unit row norms of ``[C, Dd, Df]`` for ``y₀`` (powers of two, so scaling is exact). Each is
    a change of units of a state, input or measurement, so T_inf (9) is unchanged. With
    ``scale=False``, identities.
    """
    plant, _ = discrete.lmi_view(plant)
    if not scale:
        return Scaling(
            T=np.eye(plant.A.shape[0]), Su=np.eye(plant.B.shape[1]), Sy=np.eye(plant.C.shape[0])
        )
    _, T = scipy.linalg.matrix_balance(plant.A, permute=False)
    t = np.diag(T)
    b = np.vstack([plant.B / t[:, None], plant.Dz])
    c = np.hstack([plant.C * t[None, :], plant.Dd, plant.Df])
    su = _power_of_two(1.0 / _nonzero(np.linalg.norm(b, axis=0)))
    sy = _power_of_two(_nonzero(np.linalg.norm(c, axis=1)))
    return Scaling(T=np.diag(t), Su=np.diag(su), Sy=np.diag(sy))


def rebalanced(s: Scaling, sol: LmiSolution) -> Scaling:
    """Extra diagonal state scaling ``x̃ = D x̄`` with ``D_ii = (X_ii / Y_ii)^¼`` (powers of two).

    Under ``x̃ = D x̄`` the LMI variables become ``X̄ = D⁻¹ X D⁻¹`` and ``Ȳ = D Y D``, so this
    choice makes ``diag(X̄) ≈ diag(Ȳ)``: neither block is much larger than the other.
    """
    ratio = np.diag(sol.X) / np.diag(sol.Y)
    extra = np.where(np.isfinite(ratio) & (ratio > 0), ratio, 1.0) ** 0.25
    return Scaling(T=s.T @ np.diag(_power_of_two(extra)), Su=s.Su, Sy=s.Sy)


def _nonzero(v: np.ndarray) -> np.ndarray:
    return np.where(v > 0, v, 1.0)


def _power_of_two(v: np.ndarray) -> np.ndarray:
    return 2.0 ** np.round(np.log2(v))


def scaled_lmi_plant(plant, s: Scaling, form: str = "delta") -> LmiPlant:
    """Step 2: the plant with ``D = 0`` (loop shift, ``y₀ = y - D u``) in the coordinates
    ``x̃ = T⁻¹ x``, ``ũ = Su⁻¹ u``, ``ỹ = Sy⁻¹ y₀``: the data of LMI (12). For a discrete
    plant, ``form`` ``"delta"``: of its delta form, with ``dt`` set; ``"tustin"``: of its
    Tustin form (:func:`fdcontrol.synthesis.time_base.tustin_view`, ``tustin`` set), whose own
    ``u → y`` feedthrough is left out too (a second loop shift) and kept as ``D_shift``."""
    dt = getattr(plant, "dt", None)
    if form == "tustin" and dt is not None:
        return _scaled_tustin(discrete.tustin_view(plant), s, float(dt))
    plant, dt = discrete.lmi_view(plant)
    t = np.diag(s.T)
    su, sy = np.diag(s.Su), np.diag(s.Sy)
    return LmiPlant(
        A=plant.A * t[None, :] / t[:, None],
        B=plant.B * su[None, :] / t[:, None],
        Bd=plant.Bd / t[:, None],
        Bf=plant.Bf / t[:, None],
        C=plant.C * t[None, :] / sy[:, None],
        Dd=plant.Dd / sy[:, None],
        Df=plant.Df / sy[:, None],
        Cz=plant.Cz * t[None, :],
        Dz=plant.Dz * su[None, :],
        Dzd=plant.Dzd,
        dt=dt,
    )


def _scaled_tustin(data, s: Scaling, dt: float) -> LmiPlant:
    """:func:`scaled_lmi_plant` of the Tustin data ``data`` (continuous, ``tustin = dt``)."""
    t = np.diag(s.T)
    su, sy = np.diag(s.Su), np.diag(s.Sy)
    return LmiPlant(
        A=data.A * t[None, :] / t[:, None],
        B=data.B * su[None, :] / t[:, None],
        Bd=data.Bd / t[:, None],
        Bf=data.Bf / t[:, None],
        C=data.C * t[None, :] / sy[:, None],
        Dd=data.Dd / sy[:, None],
        Df=data.Df / sy[:, None],
        Cz=data.Cz * t[None, :],
        Dz=data.Dz * su[None, :],
        Dzd=data.Dzd,
        Dzf=data.Dzf,
        tustin=dt,
        D_shift=data.D * su[None, :] / sy[:, None],
    )


def unscale(k: IoController, s: Scaling) -> IoController:
    """Controller in the plant's units: ``u = Su ũ`` and ``ỹ = Sy⁻¹ y₀``."""
    su, sy = np.diag(s.Su), np.diag(s.Sy)
    return IoController(
        a=k.a,
        b_y=k.b_y / sy[None, :],
        c=k.c * su[:, None],
        d=k.d * su[:, None] / sy[None, :],
        c_r=k.c_r,
        d_ry=k.d_ry / sy[None, :],
    )


#: Smallest singular value of ``I + D̂₀ D`` accepted by the loop shift (the identity sets the
#: scale, so the test is absolute).
LOOP_SHIFT_TOL = 1e-9


def loop_shift_margin(d_hat: np.ndarray, D: np.ndarray) -> float:
    """Smallest singular value of ``I + D̂₀ D``: how far the true loop is from ill-posed.

    A small value (not only a singular one) matters: ``u = (I + D̂₀ D)⁻¹ (Ĉ₀ x̂ + D̂₀ y)``
    amplifies by its inverse, and the controller's modes speed up accordingly.
    """
    if d_hat.size == 0 or not np.any(D):
        return 1.0
    return float(np.linalg.svd(np.eye(d_hat.shape[0]) + d_hat @ D, compute_uv=False)[-1])


def loop_shift_back(k: IoController, D: np.ndarray) -> IoController:
    """Controller for the true plant from the one designed for ``y₀ = y - D u`` (step 7).

    ``u = (I + D̂₀ D)⁻¹ (Ĉ₀ x̂ + D̂₀ y)``; the state and residual equations see ``y₀ = y - D u``.

    Raises
    ------
    SynthesisError
        ``I + D̂₀ D`` is singular (smallest singular value below :data:`LOOP_SHIFT_TOL`).
    """
    if not np.any(D):
        return k
    lhs = np.eye(k.d.shape[0]) + k.d @ D
    sigma_min = loop_shift_margin(k.d, D)
    if sigma_min < LOOP_SHIFT_TOL:
        raise SynthesisError(
            f"loop shift: I + D̂₀ D is singular (smallest singular value {sigma_min:.3g} < "
            f"{LOOP_SHIFT_TOL:g}), so the loop with the true D is ill-posed"
        )
    c = np.linalg.solve(lhs, k.c)
    d = np.linalg.solve(lhs, k.d)
    return IoController(
        a=k.a - k.b_y @ D @ c,
        b_y=k.b_y - k.b_y @ D @ d,
        c=c,
        d=d,
        c_r=k.c_r - k.d_ry @ D @ c,
        d_ry=k.d_ry - k.d_ry @ D @ d,
    )


def _balance(k: IoController) -> IoController:
    """Diagonal similarity of the controller state (balancing of ``Ā``); I/O unchanged."""
    if k.a.size == 0:
        return k
    a, T = scipy.linalg.matrix_balance(k.a, permute=False)
    t = np.diag(T)
    return IoController(
        a=a,
        b_y=k.b_y / t[:, None],
        c=k.c * t[None, :],
        d=k.d,
        c_r=k.c_r * t[None, :],
        d_ry=k.d_ry,
    )


def stabilizing_b_u(a_bar: np.ndarray, c: np.ndarray, discrete: bool = False) -> np.ndarray:
    """A gain ``B̂u`` with ``Ā - B̂u Ĉ`` Hurwitz (see ``b_u`` in :func:`synthesize`); with
    ``discrete``, Schur (``|λ| < 1``): the Kalman gain ``Ā P Ĉᵀ (I + Ĉ P Ĉᵀ)⁻¹`` of the
    discrete filter Riccati equation with a tiny state weight, which mirrors the poles outside
    the unit circle to ``1/λ̄`` and barely moves the others.

    Raises
    ------
    SynthesisError
        ``(Ā, Ĉ)`` is not detectable, so no such gain exists.
    """
    n, nu = a_bar.shape[0], c.shape[0]

    def stable(a):
        lam = np.linalg.eigvals(a)
        return bool(np.max(np.abs(lam)) < 1) if discrete else bool(np.max(lam.real) < 0)

    if n == 0 or stable(a_bar):
        return np.zeros((n, nu))
    scale = np.linalg.norm(c, 2)
    c_n = c / scale if scale > 0 else c
    riccati_eq = scipy.linalg.solve_discrete_are if discrete else scipy.linalg.solve_continuous_are
    try:
        p = riccati_eq(a_bar.T, c_n.T, 1e-9 * np.eye(n), np.eye(nu))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"no stabilising B̂u: (Ā, Ĉ) is not detectable ({exc})") from exc
    if discrete:
        gain = a_bar @ p @ c_n.T @ np.linalg.inv(np.eye(nu) + c_n @ p @ c_n.T)
    else:
        gain = p @ c_n.T
    b_u = gain / (scale if scale > 0 else 1.0)
    if not stable(a_bar - b_u @ c):
        raise SynthesisError("no stabilising B̂u: (Ā, Ĉ) is not detectable")
    return b_u


def with_free_gains(k: IoController, b_u: np.ndarray, d_ru: np.ndarray) -> ObserverController:
    """Eq. (4) matrices from the I/O controller and the free gains (Lemma 3.2, (13))."""
    return ObserverController(
        a=k.a - b_u @ k.c,
        b_u=b_u,
        b_y=k.b_y - b_u @ k.d,
        c=k.c,
        d=k.d,
        c_r=k.c_r - d_ru @ k.c,
        d_ru=d_ru,
        d_ry=k.d_ry - d_ru @ k.d,
    )
