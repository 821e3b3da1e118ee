"""Integrated synthesis of the generic dynamic observer (Lemma 3.1) with certification.

:func:`synthesize` takes a plant (1)-(3) and returns a :class:`~fdcontrol.synthesis.design.
Design`: the observer-controller (4) for the true plant, the bound γ, and an independent
certificate of the closed loop. A plant goes through:

1. **check** (:func:`~fdcontrol.synthesis.options.check`): the settings, and the plant must be
   stabilisable from ``u`` and detectable from ``y`` (PBH);
2. **the problem** (:meth:`Problem.from_plant <fdcontrol.synthesis.problem.Problem.from_plant>`):
   T_inf (9) as a partitioned generalized plant;
3. **transforms** (:func:`base_chain`, :mod:`fdcontrol.synthesis.transforms`): the loop shift
   of ``D``; for a discrete plant its delta form or its Tustin image; the scaling to unit
   scale; in Tustin form a second loop shift of the ``u → y`` feedthrough the map creates;
4. **a solver path** (:func:`choose_method`): Riccati γ-iteration
   (:mod:`~fdcontrol.synthesis.riccati_path`) on regular problems or ε-regularised singular
   ones, else LMI (12) (:mod:`~fdcontrol.synthesis.lmi_path`, which rebalances the state
   scaling, minimises γ in the pole region and backs off), each candidate controller
   **delivered** (:class:`~fdcontrol.synthesis.delivery.Delivery`: the transforms undone in
   reverse, the free gains of Lemma 3.2) and **certified on the user's plant**
   (:func:`fdcontrol.analysis.certify.certify`).
"""

from __future__ import annotations

import time

from fdcontrol.detection.visibility import fault_visibility
from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis import riccati
from fdcontrol.synthesis.delivery import Delivered, Delivery, signals
from fdcontrol.synthesis.design import Design, Diagnostics
from fdcontrol.synthesis.lmi_path import lmi_path
from fdcontrol.synthesis.options import (
    COMMON_NAMES,
    OPTION_NAMES,
    SynthesisOptions,
    check,
    check_budget,
)
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.recovery import Attempt, attempts_error
from fdcontrol.synthesis.riccati_path import riccati_path
from fdcontrol.synthesis.transforms import Chain, Delta, LoopShift, Scale, Tustin
from fdcontrol.systems.plant import Plant

#: Largest state dimension for which a failed Riccati path falls back to LMI (12) without
#: being asked (the LMI's interior-point cost grows like n^6; at n = 40 a solve takes minutes).
LMI_FALLBACK_MAX_N = 30
#: Largest state dimension for which a regularised Riccati design whose ε ladder was cut short
#: by numerics is compared with LMI (12) (:func:`_lmi_beside`). Measured on COMPleib: the LMI
#: design takes 21 s at n = 16 (NN11) and 10 minutes at n = 21 (IH, where every γ
#: minimisation fails and the bisection runs 25 solves).
LMI_BESIDE_MAX_N = 16


def synthesize(
    plant: Plant,
    *,
    gamma: float | None = None,
    backoff: float | str | None = None,
    alpha: float | None = None,
    rho: float | None = None,
    min_damping: float | None = None,
    radius: float | None = None,
    strictly_proper: bool | None = None,
    b_u=None,
    d_ru=None,
    method: str | None = None,
    require_certified: bool | None = None,
    options: SynthesisOptions | None = None,
) -> Design:
    """Design the generic dynamic observer (4) for ``plant`` by Lemma 3.1.

    Parameters
    ----------
    plant
        A :class:`fdcontrol.Plant`. The residual has one channel per fault, ``e = r - f``.
    options
        A :class:`~fdcontrol.synthesis.options.SynthesisOptions` with every setting, the rare
        ones below (``scale`` ... ``max_states``) only there; a keyword given here overrides
        its field. ``synthesize(plant, options=design.options)`` repeats a design. Each
        keyword below that ``synthesize`` takes defaults to ``None``: "as in ``options``"
        (whose defaults are those documented here).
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
    max_states
        (``options`` only) The size budget in plant states: beyond
        :data:`~fdcontrol.synthesis.options.MAX_STATES_LMI` (LMI path) or
        :data:`~fdcontrol.synthesis.options.MAX_STATES_RICCATI` (Riccati paths) the design is
        refused before any work, with the estimated cost; a larger value runs it anyway.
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
        Its ``options`` record every setting, checked:
        ``synthesize(plant, options=design.options)`` makes the same design; its
        ``diagnostics`` say how it was found.

    Raises
    ------
    ParameterError
        A setting is out of range, or the plant is beyond the size budget.
    SynthesisError
        Unstabilisable/undetectable plant, solver failure or infeasibility, singular
        reconstruction, or (with ``require_certified``) a failed certificate.

    Examples
    --------
    >>> import fdcontrol
    >>> from fdcontrol.systems.examples import mass_spring
    >>> design = fdcontrol.synthesize(mass_spring(), alpha=0.2)
    >>> design.certified, design.diagnostics.method
    (True, 'lmi')
    >>> print(f"{design.gamma_verified:.3f}")
    0.343
    >>> again = fdcontrol.synthesize(mass_spring(), options=design.options)
    >>> again.gamma == design.gamma
    True
    """
    t_start = time.perf_counter()
    given = {k: v for k, v in locals().items() if k in COMMON_NAMES and v is not None}
    base = SynthesisOptions() if options is None else options
    options = check(plant, **{**{k: getattr(base, k) for k in OPTION_NAMES}, **given})
    attempts: list[Attempt] = []
    problem0 = Problem.from_plant(plant)
    chain = base_chain(problem0, options)
    problem = chain.forward(problem0)
    path, reason = choose_method(problem, options)
    check_budget(problem.n, "lmi" if path == "lmi" else path, options.max_states)
    delivery = Delivery(plant, chain, options)
    delivered = None
    if path.startswith("riccati"):
        delivered = riccati_path(problem, delivery, options, attempts, path)
    if delivered is not None and delivered.cut_short and _lmi_beside(problem, options):
        # The regularised ladder was stopped by numerics, not by a plateau: LMI (12) too, and
        # the smaller certified norm delivered (both certified on the user's plant).
        try:
            other = lmi_path(problem, delivery, options, attempts)
        except SynthesisError:
            other = None
        if other is not None and other.certified:
            if other.certificate.gamma_verified < delivered.certificate.gamma_verified:
                reason = (
                    f"{reason}; the {path} ladder was cut short by numerics (see attempts) and "
                    "LMI (12) certified a smaller norm"
                )
                delivered, path = other, "lmi"
    if delivered is None:
        if path.startswith("riccati"):
            if options.method != "auto":
                raise attempts_error(f"the {path} path failed", attempts)
            if problem.n > LMI_FALLBACK_MAX_N:
                raise attempts_error(
                    f"the {path} path failed, and LMI (12) is not tried as a fallback for "
                    f"n = {problem.n} > {LMI_FALLBACK_MAX_N} states (minutes to hours "
                    "of interior-point work); pass method='lmi' to run it anyway",
                    attempts,
                )
            reason = f"{reason}, but the {path} path failed (see attempts): LMI (12) instead"
        path = "lmi"
        try:
            delivered = lmi_path(problem, delivery, options, attempts)
        except SynthesisError as exc:
            if getattr(exc, "attempts", None) == tuple(attempts):
                raise
            first = str(exc).splitlines()[0]
            raise attempts_error(first, attempts, type(exc)) from exc
    return assemble(plant, delivered, options, attempts, (path, reason), chain, t_start)


def _lmi_beside(problem: Problem, options: SynthesisOptions) -> bool:
    """Whether a regularised Riccati design cut short is compared with LMI (12): ``method``
    ``"auto"`` and at most :data:`LMI_BESIDE_MAX_N` states."""
    return options.method == "auto" and problem.n <= LMI_BESIDE_MAX_N


def base_chain(problem: Problem, options: SynthesisOptions) -> Chain:
    """The transforms from the plant's problem to the solver's (before any rebalancing).

    Continuous: loop shift of ``D``, scaling. Discrete: loop shift, then the delta form and
    its scaling, or (``discrete_form="tustin"``) the Tustin image, the scaling fitted on the
    delta form, and a loop shift of the Tustin image's own ``u → y`` feedthrough. Without
    ``options.scale`` the scaling is the identity.
    """
    shift = LoopShift.of(problem)
    shifted = shift.forward(problem)
    if problem.form != "discrete":
        return Chain((shift, _scaling(shifted, options)))
    delta = Delta(problem.sample_time())
    scale = _scaling(delta.forward(shifted), options)
    if options.discrete_form != "tustin":
        return Chain((shift, delta, scale))
    tustin = Tustin(problem.sample_time())
    image = scale.forward(tustin.forward(shifted))
    return Chain((shift, tustin, scale, LoopShift.of(image, name="loop shift (Tustin u → y)")))


def _scaling(problem: Problem, options: SynthesisOptions) -> Scale:
    return Scale.fit(problem) if options.scale else Scale.identity(problem)


def choose_method(problem: Problem, options: SynthesisOptions) -> tuple[str, str]:
    """``("riccati" | "riccati-regularized" | "lmi", why)`` for ``options.method``."""
    if problem.form == "delta":
        return "lmi", "discrete-time plant: the discrete analogue of LMI (12) in delta form"
    tag = "discrete-time plant in Tustin form: " if problem.form == "tustin" else ""
    if options.method != "auto":
        return options.method, tag + "asked for"
    if not options.region.is_empty_constraint():
        return "lmi", tag + "a pole region is asked for (only LMI (12) imposes one)"
    if options.strictly_proper:
        return "lmi", "a strictly proper controller is asked for"
    regular, why = riccati.is_regular(problem)
    if regular:
        return "riccati", tag + "the problem is regular"
    return "riccati-regularized", f"{tag}the problem is singular ({why})"


def assemble(
    plant: Plant, d: Delivered, options, attempts, method, chain: Chain, t_start
) -> Design:
    """The :class:`Design` of a delivered controller, with its record of attempts."""
    total = time.perf_counter() - t_start
    solutions = d.solutions
    timings = {
        "setup": sum(s.setup_seconds for s in solutions),
        "solve": sum(s.solve_seconds for s in solutions),
        "reconstruct": d.reconstruct_seconds,
        "certify": d.certify_seconds,
        "total": total,
    }
    shift = chain.steps[0]
    assert isinstance(shift, LoopShift)
    diagnostics = Diagnostics(
        method=method[0],
        method_reason=method[1],
        backoff_used=d.backoff_used,
        backoff_reason=d.backoff_reason,
        conditioning=d.conditioning,
        status=", ".join(s.status for s in solutions) or "riccati",
        iterations=sum(s.iterations for s in solutions),
        timings=timings,
        attempts=tuple(attempts),
        tradeoff=d.tradeoff,
        reconstruction=d.report,
        loop_shift_margin=shift.margin(d.io_shifted.matrices()["d"]),
        shifted_controller=d.shifted_controller,
        transforms=(d.chain or chain).describe(),
    )
    return Design(
        plant_name=plant.name,
        controller=d.controller,
        gamma=d.gamma,
        gamma_min=d.gamma_min,
        certificate=d.certificate,
        options=options,
        signals=signals(plant),
        diagnostics=diagnostics,
        visibility=fault_visibility(plant, d.controller),
    )
