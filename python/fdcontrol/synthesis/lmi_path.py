"""The LMI path of :func:`~fdcontrol.synthesis.synthesize.synthesize`: LMI (12) of Lemma 3.1.

Steps, each a function:

1. **Rebalance** (:func:`rebalance`, with ``scale``): a first solve without pole region (the
   eliminated form when it applies), then a further state scaling in which its ``X`` and
   ``Y`` are balanced (:class:`~fdcontrol.synthesis.transforms.StateScale`, appended to the
   chain).
2. **Minimise** γ (:func:`minimise_gamma`) in the pole region, if one is asked for.
3. **Back off** (:func:`back_off`): with ``backoff = δ > 0`` (or γ given) a last solve fixes
   ``γ = (1 + δ) γ_min`` and minimises ``t`` with ``X, Y <= t I`` (or finds an interior
   point), which keeps the Lyapunov matrix and the reconstruction well conditioned.
4. **Reconstruct** (13) (:func:`~fdcontrol.synthesis.reconstruct.reconstruct`) and
   **deliver** (:class:`~fdcontrol.synthesis.delivery.Delivery`: the chain undone, the free
   gains, the certificate on the user's plant).

With ``backoff="auto"`` the back-offs of :data:`AUTO_BACKOFFS` are tried from the smallest;
the first whose controller is certified with ``cond(I - XY) <= COND_LIMIT`` is delivered.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis import conic
from fdcontrol.synthesis.delivery import Delivered, Delivery
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.reconstruct import reconstruct
from fdcontrol.synthesis.recovery import RECOVERY, Attempt, SolveRequest, attempts_error, solve
from fdcontrol.synthesis.regions import PoleRegion, tustin_region
from fdcontrol.synthesis.solution import LmiSolution
from fdcontrol.synthesis.transforms import StateScale

#: The back-offs ``δ`` that ``backoff="auto"`` tries, smallest first: the delivered γ is
#: within ``δ`` of γ_min, so the first entry keeps it within 0.2 % when it works.
AUTO_BACKOFFS = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
#: Largest ``cond(I - XY)`` accepted by ``backoff="auto"``: beyond it, (13) loses more than
#: half the digits of a double and the controller is an artefact of rounding.
COND_LIMIT = 1e8
#: Suffix of the step name of an xy-bound conditioning solve (once one fails in a design,
#: the larger back-offs go straight to the feasibility solve).
XY_STEP = " (xy-bound)"
#: Clarabel settings of every solve of a Tustin-form problem (before the user's
#: ``solver_options``): Ruiz equilibration off. The Tustin data have entries of order
#: ``dt²`` beside entries of order 1 (the feedthroughs the map creates), and with
#: equilibration Clarabel's first KKT factorisation fails (``NumericalError``) on the paper
#: plant at every rate tried; without it the same problems solve to full accuracy.
TUSTIN_SOLVER_OPTIONS = {"equilibrate_enable": False}


def lmi_path(
    problem: Problem, delivery: Delivery, options: SynthesisOptions, attempts: list[Attempt]
) -> Delivered:
    """The LMI path, steps 1-4 (module docstring).

    A failed solve or reconstruction, an uncertified or unstable loop moves ``backoff="auto"``
    on to the next back-off; otherwise the one back-off asked for (or the given γ) is
    delivered.
    """
    solutions, problem, delivery = rebalance(problem, delivery, options, attempts)
    solutions += minimise_gamma(problem, options, attempts)
    gamma_min = solutions[-1].gamma if options.gamma is None else None
    ladder = backoff_ladder(options)
    rejected: list[str] = []
    for backoff in ladder[:-1]:
        try:
            d = deliver(
                problem,
                delivery,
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
        why_not = rejection(d, options.max_speed)
        if why_not is None:
            reason = backoff_reason(options, backoff, rejected, None)
            return replace(d, solutions=solutions + d.solutions, backoff_reason=reason)
        rejected.append(f"{_delta(backoff)}: {why_not}")
    last = ladder[-1]
    minimum = solutions[-1] if options.gamma is None and solutions else None
    try:
        d = deliver(
            problem,
            delivery,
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
        raise attempts_error(_ladder_failure(rejected), attempts, type(exc)) from exc
    why_not = rejection(d, options.max_speed) if len(ladder) > 1 else None
    if options.max_speed is not None and (speed := d.controller.fastest_mode()) > options.max_speed:
        rejected.append(f"{_delta(last)}: controller fastest mode {speed:.3g} rad/s")
        raise attempts_error(
            f"no controller within max_speed = {options.max_speed:g} rad/s: " + "; ".join(rejected),
            attempts,
        )
    reason = backoff_reason(options, last, rejected, why_not)
    return replace(d, solutions=solutions + d.solutions, backoff_reason=reason)


# ------------------------------------------------------------------------- one solve
def request(
    options: SynthesisOptions, problem: Problem | None = None, region: bool = True, **changes
) -> SolveRequest:
    """The parts of a solve of (12) common to every solve of a design, with ``changes``; the
    pole region as ``problem`` poses it (discs in ``s`` for the Tustin form)."""
    pole_region = options.region
    if problem is not None and problem.form == "tustin":
        pole_region = PoleRegion(**tustin_region(options.region, problem.sample_time()))
    base = SolveRequest(
        region=pole_region if region else None,
        strictly_proper=options.strictly_proper,
        margin=options.margin,
    )
    return replace(base, **changes)


def solver_options(options: SynthesisOptions, problem: Problem) -> dict | None:
    """The solver settings of a solve on ``problem``: :data:`TUSTIN_SOLVER_OPTIONS` for the
    Tustin form when the solver is Clarabel (the conic backend, or cvxpy with
    ``solver="CLARABEL"``), then ``options.solver_options``."""
    clarabel = options.backend == "conic" or str(options.solver).upper() == "CLARABEL"
    if problem.form != "tustin" or not clarabel:
        return options.solver_options
    return {**TUSTIN_SOLVER_OPTIONS, **(options.solver_options or {})}


def solve_once(problem, req, options, attempts, step, recovery=RECOVERY) -> LmiSolution:
    """One solve of (12) through the recovery sequence of :mod:`fdcontrol.synthesis.recovery`."""
    return solve(
        problem,
        req,
        step=step,
        backend=options.backend,
        solver=options.solver,
        solver_options=solver_options(options, problem),
        attempts=attempts,
        recovery=recovery,
    )


def _eliminated(options: SynthesisOptions, region: bool) -> bool:
    """Whether a γ minimisation may use the eliminated form (X, Y only; no controller)."""
    no_region = not region or options.region.is_empty_constraint()
    return (
        options.backend == "conic"
        and options.gamma is None
        and no_region
        and (not options.strictly_proper or not region)
    )


def gamma_min(problem, options, attempts, step: str, region: bool) -> LmiSolution:
    """Minimum γ of (12): the eliminated form when it applies (:func:`_eliminated`), else
    (or if it fails) the full form through the recovery sequence."""
    if problem.form != "delta" and _eliminated(options, region):
        t0 = time.perf_counter()
        try:
            g, x, y, info = conic.gamma_min_eliminated(
                problem, margin=options.margin, solver_options=solver_options(options, problem)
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
    return solve_once(problem, request(options, problem, region), options, attempts, step)


# ------------------------------------------------------------------------- steps 1-3
def rebalance(problem: Problem, delivery: Delivery, options, attempts):
    """Step 1: a first solve of (12), then state coordinates where ``X`` and ``Y`` balance.

    Only with ``options.scale``: the first pass leaves out the (costly) pole region and is at
    the given γ if any, else minimises γ (by the eliminated form when it applies). Returns
    ``([first solution], rebalanced problem, delivery through the rebalanced chain)``, or
    ``([], problem, delivery)`` unchanged without scaling.
    """
    if not options.scale:
        return [], problem, delivery
    if options.gamma is None:
        first = gamma_min(problem, options, attempts, "rebalance", region=False)
    else:
        req = request(options, region=False, gamma=options.gamma)
        first = solve_once(problem, req, options, attempts, "rebalance")
    step = StateScale.balancing(first.X, first.Y)
    return [first], step.forward(problem), delivery.with_chain(delivery.chain.then(step))


def minimise_gamma(problem: Problem, options: SynthesisOptions, attempts) -> list[LmiSolution]:
    """Step 2: minimise γ (the bound on ``‖T_inf‖∞`` (8)-(9)) in LMI (12), in the pole region.

    Returns ``[solution]``, or ``[]`` when γ is given (nothing to minimise). With a back-off
    to follow and no pole region, the eliminated form gives γ_min (the controller comes from
    the back-off solve); with ``backoff=0`` the full form is solved, since its point is the
    one reconstructed.
    """
    if options.gamma is not None:
        return []
    if options.backoff == 0:
        return [solve_once(problem, request(options, problem), options, attempts, "minimise γ")]
    return [gamma_min(problem, options, attempts, "minimise γ", region=True)]


def back_off(problem, gamma_min_value, options, attempts, backoff=None, recovery=RECOVERY):
    """Step 3: the conditioning solve at ``γ = (1 + δ) γ_min`` (``δ = backoff``, default
    ``options.backoff``, the first of :data:`AUTO_BACKOFFS` for ``"auto"``) or at the given
    γ; returns ``([solution], how)``, or ``([], "none")`` with ``δ = 0`` and no γ.

    ``options.conditioning == "xy-bound"`` minimises ``t`` with ``X, Y <= t I`` and
    ``[[X, κI], [κI, Y]] >= 0`` (κ = ``options.separation``), falling back to a feasibility
    solve at the same γ (through ``recovery``) if that fails; ``"feasibility"`` does the
    latter only.
    """
    delta = options.backoff if backoff is None else backoff
    if delta == "auto":
        delta = AUTO_BACKOFFS[0]
    if options.gamma is None and delta <= 0:
        return [], "none"
    target = options.gamma if options.gamma is not None else (1.0 + delta) * gamma_min_value
    step = "conditioning at γ" if options.gamma is not None else f"back off δ = {delta:g}"
    xy_failed = any(a.step.endswith(XY_STEP) and a.outcome != "solved" for a in attempts)
    if options.conditioning == "xy-bound" and not xy_failed:
        req = request(options, problem, gamma=target, xy_bound=True, separation=options.separation)
        try:
            sol = solve_once(problem, req, options, attempts, step + XY_STEP, RECOVERY[:1])
            return [sol], f"xy-bound (separation {options.separation:g})"
        except SynthesisError:
            chosen = "feasibility (xy-bound solve failed)"
    elif options.conditioning == "xy-bound":
        chosen = "feasibility (xy-bound solve failed at a smaller back-off)"
    else:
        chosen = "feasibility"
    req = request(options, problem, gamma=target)
    return [solve_once(problem, req, options, attempts, step, recovery=recovery)], chosen


def deliver(
    problem: Problem,
    delivery: Delivery,
    gamma_min_value: float | None,
    options: SynthesisOptions,
    attempts,
    backoff,
    recovery=RECOVERY,
    require_certified: bool = True,
    minimum: LmiSolution | None = None,
) -> Delivered:
    """Steps 3-4 at one back-off: solve, reconstruct, deliver, certify (raising with
    ``require_certified`` when the certificate fails). ``minimum``: the full-form solution of
    the γ minimisation, reconstructed itself when ``backoff = 0``."""
    final, chosen = back_off(problem, gamma_min_value, options, attempts, backoff, recovery)
    if not final:
        # δ = 0: the γ-optimal point of the (full-form) minimisation is reconstructed.
        final = [minimum] if minimum is not None else []
    if not final:
        raise SynthesisError("backoff = 0 needs the full γ-minimisation's solution")
    t_rec = time.perf_counter()
    io_problem, report = reconstruct(problem, final[-1])
    reconstructed = time.perf_counter() - t_rec
    d = delivery.deliver(io_problem, final[-1].gamma, require_certified, report)
    return replace(
        d,
        gamma_min=gamma_min_value,
        solutions=[] if final[-1] is minimum else final,
        conditioning=chosen,
        backoff_used=backoff,
        reconstruct_seconds=reconstructed + d.reconstruct_seconds,
    )


# ------------------------------------------------------------------------- the ladder
def backoff_ladder(options: SynthesisOptions) -> tuple:
    """Back-offs to try: :data:`AUTO_BACKOFFS`, the one asked for, or ``(None,)`` with γ."""
    if options.gamma is not None:
        return (None,)
    if options.backoff == "auto":
        return AUTO_BACKOFFS
    return (options.backoff,)


def rejection(d: Delivered, max_speed: float | None = None) -> str | None:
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


def backoff_reason(options, backoff, rejected: list[str], why_not: str | None) -> str:
    """Why the delivered back-off was chosen (``Design.diagnostics.backoff_reason``)."""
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


def _delta(backoff) -> str:
    return "γ given" if backoff is None else f"δ = {backoff:g}"


def _ladder_failure(rejected: list[str]) -> str:
    return "no back-off gave a controller: " + "; ".join(rejected)


def _since(t0: float) -> float:
    return time.perf_counter() - t0
