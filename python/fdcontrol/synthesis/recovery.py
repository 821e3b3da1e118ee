"""One solve of LMI (12) with a documented recovery sequence, every attempt recorded.

A solve is tried in this order, the first success wins (:data:`RECOVERY`):

1. the chosen formulation (``backend="conic"``: built straight for Clarabel,
   :mod:`fdcontrol.synthesis.conic`; ``"cvxpy"``: the readable reference,
   :mod:`fdcontrol.synthesis.lmi`) with the given solver settings;
2. the same formulation with relaxed tolerances and more iterations (:data:`RELAXED`);
3. the other formulation (cvxpy's canonicalisation scales the problem differently);
4. for a γ minimisation only: bisection over feasibility problems at fixed γ (each solve is
   easier than the minimisation: an interior point is all that is asked);
5. cvxpy with SCS, a first-order solver, as the last resort. What it returns is judged by the
   certificate like every other solution, never trusted on its own.

A fixed-γ solve that reports infeasibility is final only when a second formulation confirms it
(:class:`~fdcontrol.errors.InfeasibleError`). When every attempt fails,
:class:`~fdcontrol.errors.SynthesisError` says what was tried and why each attempt failed, and
carries the list as ``attempts``.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from fdcontrol.errors import InfeasibleError, SynthesisError
from fdcontrol.synthesis import conic
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.regions import PoleRegion
from fdcontrol.synthesis.solution import LmiSolution

#: Clarabel settings of recovery step 2 (looser optimality and feasibility tolerances, more
#: iterations and a stronger static regularisation of the KKT system).
RELAXED = {
    "max_iter": 400,
    "tol_gap_abs": 1e-6,
    "tol_gap_rel": 1e-6,
    "tol_feas": 1e-6,
    "tol_ktratio": 1e-5,
    "static_regularization_constant": 1e-7,
}
#: Relative width at which the feasibility bisection of step 4 stops.
BISECTION_RTOL = 1e-3
#: Largest γ the bisection of step 4 looks for a feasible point at (the upper end of its
#: bracket doubles from the first guess up to this).
BISECTION_GAMMA_MAX = 1e8
#: Below this γ the bisection of step 4 stops (every γ was feasible: γ_min is 0 to working
#: precision).
BISECTION_GAMMA_MIN = 1e-12
#: SCS settings of step 5.
SCS_OPTIONS = {"max_iters": 50_000, "eps": 1e-8}
#: The recovery sequence, in order: names recorded in each :class:`Attempt`.
RECOVERY = ("primary", "relaxed tolerances", "other formulation", "bisection", "SCS")


@dataclass(frozen=True)
class Attempt:
    """One try at one solve of the synthesis."""

    #: Which solve of the pipeline (``"rebalance"``, ``"minimise γ"``, ``"back off"``, ...).
    step: str
    #: What was tried: formulation, solver and settings (an entry of :data:`RECOVERY`).
    method: str
    #: ``"solved"``, ``"infeasible"`` or ``"failed"``.
    outcome: str
    #: The solver's status or error message.
    message: str
    #: Wall time of the attempt (s).
    seconds: float

    def line(self) -> str:
        """One line for a report or an error message."""
        return f"{self.step} / {self.method}: {self.outcome} ({self.message}; {self.seconds:.2f} s)"


@dataclass(frozen=True)
class SolveRequest:
    """What one solve asks for: the keywords of ``solve_lmi12`` common to both formulations."""

    gamma: float | None = None
    region: PoleRegion | None = None
    strictly_proper: bool = False
    margin: float = 1e-7
    xy_bound: bool = False
    separation: float = 1.0

    def keywords(self) -> dict:
        """The request as keywords of :func:`fdcontrol.synthesis.lmi.solve_lmi12`."""
        return dict(
            gamma=self.gamma,
            region=self.region,
            strictly_proper=self.strictly_proper,
            margin=self.margin,
            xy_bound=self.xy_bound,
            separation=self.separation,
        )


def _formulation(backend: str, solver: str, solver_options: dict | None):
    """``(name, solve)`` for a backend: ``solve(p, request)`` returns an :class:`LmiSolution`."""
    if backend == "conic":
        return "conic Clarabel", lambda p, r: conic.solve_lmi12(
            p, **r.keywords(), solver=solver, solver_options=solver_options
        )
    from fdcontrol.synthesis import lmi  # cvxpy: imported only when this formulation runs

    return f"cvxpy {solver}", lambda p, r: lmi.solve_lmi12(
        p, **r.keywords(), solver=solver, solver_options=solver_options
    )


def _other(backend: str) -> str:
    return "cvxpy" if backend == "conic" else "conic"


def _try(
    attempts: list[Attempt], step: str, method: str, run: Callable[[], LmiSolution]
) -> LmiSolution | None:
    """Run one attempt, record it; the solution, or ``None`` (an infeasibility is re-raised
    only by the caller, which decides whether it is confirmed)."""
    t0 = time.perf_counter()
    try:
        sol = run()
    except InfeasibleError as exc:
        attempts.append(Attempt(step, method, "infeasible", str(exc), time.perf_counter() - t0))
        return None
    except SynthesisError as exc:
        attempts.append(Attempt(step, method, "failed", str(exc), time.perf_counter() - t0))
        return None
    if method.endswith("SCS") and sol.status.endswith("inaccurate"):
        # A first-order solver's inaccurate point is no evidence of feasibility.
        attempts.append(Attempt(step, method, "failed", sol.status, time.perf_counter() - t0))
        return None
    attempts.append(Attempt(step, method, "solved", sol.status, time.perf_counter() - t0))
    return sol


def solve(
    p: Problem,
    request: SolveRequest,
    *,
    step: str,
    backend: str = "conic",
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    attempts: list[Attempt],
    recovery: tuple[str, ...] = RECOVERY,
) -> LmiSolution:
    """Solve LMI (12) for ``request`` by the recovery sequence of this module.

    ``attempts`` is appended with one :class:`Attempt` per try. ``solver`` and
    ``solver_options`` apply to the primary attempt (the conic formulation is Clarabel's).
    ``recovery`` selects which entries of :data:`RECOVERY` are tried (in that order), for a
    solve whose failure has a cheaper way out than the whole sequence.

    Raises
    ------
    InfeasibleError
        A fixed-γ request that two formulations certify infeasible.
    SynthesisError
        Every attempt failed; the message lists them.
    """
    first = len(attempts)
    primary = backend if backend in ("conic", "cvxpy") else "conic"
    for method, run in _sequence(p, request, primary, solver, solver_options, attempts, step):
        if method.split(": ", 1)[0] not in recovery:
            continue
        sol = _try(attempts, step, method, run)
        if sol is not None:
            return sol
        if request.gamma is not None and _confirmed_infeasible(attempts[first:]):
            raise _error(InfeasibleError, step, request, attempts[first:])
    raise _error(SynthesisError, step, request, attempts[first:])


def _sequence(p, request, backend, solver, solver_options, attempts, step):
    """The attempts of :data:`RECOVERY` as ``(name, thunk)`` pairs, built lazily."""
    name, run = _formulation(backend, solver, solver_options)
    yield f"{RECOVERY[0]}: {name}", lambda: run(p, request)
    if backend == "conic" or str(solver).upper() == "CLARABEL":
        _, run_relaxed = _formulation(backend, solver, {**(solver_options or {}), **RELAXED})
        yield f"{RECOVERY[1]}: {name}", lambda: run_relaxed(p, request)
    other_name, run_other = _formulation(_other(backend), "CLARABEL", None)
    yield f"{RECOVERY[2]}: {other_name}", lambda: run_other(p, request)
    if request.gamma is None:
        yield f"{RECOVERY[3]}: {name}", lambda: bisect(p, request, run)
    if importlib.util.find_spec("scs") is not None:
        _, run_scs = _formulation("cvxpy", "SCS", SCS_OPTIONS)
        yield f"{RECOVERY[4]}: cvxpy SCS", lambda: run_scs(p, request)


def attempts_error(what: str, attempts: list[Attempt], kind=SynthesisError) -> SynthesisError:
    """``kind`` (a :class:`SynthesisError` class) saying ``what``, listing every attempt (also
    kept as its ``attempts`` attribute)."""
    lines = "\n  ".join(a.line() for a in attempts)
    err = kind(f"{what}; attempts:\n  {lines}")
    err.attempts = tuple(attempts)
    return err


def _confirmed_infeasible(tried: list[Attempt]) -> bool:
    """Two different formulations reported infeasibility."""
    formulations = {a.method.split(": ", 1)[-1] for a in tried if a.outcome == "infeasible"}
    return len(formulations) >= 2


def _error(kind, step: str, request: SolveRequest, tried: list[Attempt]):
    what = f"γ = {request.gamma:.6g}" if request.gamma is not None else "minimum γ"
    verdict = (
        "infeasible (confirmed by two formulations)"
        if kind is InfeasibleError
        else ("every attempt failed")
    )
    lines = "\n  ".join(a.line() for a in tried)
    err = kind(f"LMI (12), {step}, {what}: {verdict}:\n  {lines}")
    err.attempts = tuple(tried)
    return err


def bisect(
    p: Problem,
    request: SolveRequest,
    run: Callable[[Problem, SolveRequest], LmiSolution],
) -> LmiSolution:
    """The smallest feasible γ of (12) to :data:`BISECTION_RTOL`, by fixed-γ solves.

    The upper end of the bracket starts at 1 and doubles until a solve succeeds (up to
    :data:`BISECTION_GAMMA_MAX`); the lower end starts at 0, and the search stops below
    :data:`BISECTION_GAMMA_MIN`. Returns the solution at the upper end, whose ``gamma`` is that
    γ and whose ``status`` counts the solves (the caller records the whole bisection as one
    attempt).

    Raises
    ------
    SynthesisError
        No feasible γ up to the largest tried.
    """
    hi, best, solves = 1.0, None, 0
    while best is None and hi <= BISECTION_GAMMA_MAX:
        best, solves = _feasible(p, request, run, hi), solves + 1
        if best is None:
            hi *= 2.0
    if best is None:
        raise SynthesisError(f"no feasible γ up to {BISECTION_GAMMA_MAX:g} in {solves} solves")
    lo = hi / 2.0 if solves > 1 else 0.0
    while hi - lo > BISECTION_RTOL * hi and hi > BISECTION_GAMMA_MIN:
        mid = 0.5 * (lo + hi)
        sol, solves = _feasible(p, request, run, mid), solves + 1
        if sol is None:
            lo = mid
        else:
            hi, best = mid, sol
    return replace(best, status=f"{best.status} (bisection, {solves} solves)")


def _feasible(p, request, run, gamma: float) -> LmiSolution | None:
    try:
        return run(p, replace(request, gamma=gamma, xy_bound=False))
    except SynthesisError:
        return None
