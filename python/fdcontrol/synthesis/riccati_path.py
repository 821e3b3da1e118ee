"""The Riccati path of :func:`~fdcontrol.synthesis.synthesize.synthesize`: γ-iteration and
the central controller (:mod:`fdcontrol.synthesis.riccati`), on the problem as it is or on
ε-regularised problems (:class:`~fdcontrol.synthesis.transforms.Regularize`), each candidate
delivered and certified on the user's plant (:class:`~fdcontrol.synthesis.delivery.Delivery`).

``path="riccati"`` solves the problem as it is (it must be regular);
``"riccati-regularized"`` solves regularised problems for ε in :data:`REGULARIZATIONS`,
largest first, while each ε improves γ by at least :data:`REGULARIZATION_RTOL` (and
``max_speed`` is not exceeded), and delivers the last certified one: γ approaches the infimum
of a singular problem only as the controller's gain grows (``Design.diagnostics.tradeoff``
lists each ε). The central controller is formed at ``(1 + δ) γ_opt``, ``δ`` the first of
:data:`RICCATI_BACKOFFS` whose controller certifies (``backoff="auto"``) or the given
``backoff``. Each solve is recorded in ``attempts``.

A ladder is *cut short* when a γ-iteration fails, γ gets worse at a smaller ε, or a
certificate fails: its γ then says where double precision gave out, not where the problem's
infimum is. The ladder is then run again on the minimal regularisation
(:class:`~fdcontrol.synthesis.transforms.Regularize` with ``minimal=True``: only the
measurement noise or control weight that rank needs) and the better certified controller is
delivered; :func:`~fdcontrol.synthesis.synthesize.synthesize` compares it with LMI (12) too
(:attr:`RiccatiOutcome.cut_short`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis import riccati
from fdcontrol.synthesis.delivery import Delivered, Delivery
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.recovery import Attempt
from fdcontrol.synthesis.transforms import Delta, Regularize, Tustin

#: Regularisations ε tried on a singular problem, largest first.
REGULARIZATIONS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
#: The ε ladder stops once γ improves by less than this (relative) from one ε to the next.
REGULARIZATION_RTOL = 2e-3
#: Back-offs of the central controller from γ_opt with ``backoff="auto"``, tried from the
#: smallest until the controller certifies (at γ_opt itself I - γ⁻²Y∞X∞ is singular).
RICCATI_BACKOFFS = (1e-4, 1e-3, 1e-2)


@dataclass(frozen=True)
class Candidate:
    """One γ-iteration: ε (``None``: not regularised), the problem solved, its solution, and
    the fastest mode (rad/s) of its controller in the problem's continuous time."""

    eps: float | None
    problem: Problem
    solution: riccati.RiccatiSolution
    speed: float
    minimal: bool = False

    @property
    def step(self) -> str:
        """Name of the step in the design's attempts."""
        return step_name(self.eps, self.minimal)


def step_name(eps: float | None, minimal: bool = False) -> str:
    """``"Riccati"``, ``"Riccati ε = ..."`` or ``"Riccati ε = ... (minimal)"``."""
    if eps is None:
        return "Riccati"
    return f"Riccati ε = {eps:g}" + (" (minimal)" if minimal else "")


@dataclass(frozen=True)
class Ladder:
    """The candidates of one ε ladder and whether it was cut short (module docstring)."""

    candidates: list[Candidate]
    cut_short: bool


def riccati_path(
    problem: Problem,
    delivery: Delivery,
    options: SynthesisOptions,
    attempts: list[Attempt],
    path: str = "riccati",
) -> Delivered | None:
    """The Riccati path (module docstring): the first certified controller, ``None`` if none
    certifies. A regularised ladder cut short is run again on the minimal regularisation and
    the smaller certified ``‖T_inf‖∞`` of the two delivered; the result's ``cut_short`` says
    whether the ladder delivered was cut short."""
    if path == "riccati":
        return ladder_delivery(problem, delivery, options, attempts, (None,), False)
    full = ladder_delivery(problem, delivery, options, attempts, REGULARIZATIONS, False)
    if full is not None and not full.cut_short:
        return full
    if not riccati.is_regular(Regularize(REGULARIZATIONS[0], minimal=True).forward(problem))[0]:
        return full  # the minimal regularisation leaves it singular: nothing to try
    minimal = ladder_delivery(problem, delivery, options, attempts, REGULARIZATIONS, True)
    return better(full, minimal)


def better(a: Delivered | None, b: Delivered | None) -> Delivered | None:
    """The delivery with the smaller certified ``‖T_inf‖∞`` (``a`` on a tie; either if the
    other is ``None``)."""
    if a is None or b is None:
        return a if b is None else b
    return b if b.certificate.gamma_verified < a.certificate.gamma_verified else a


def ladder_delivery(
    problem: Problem,
    delivery: Delivery,
    options: SynthesisOptions,
    attempts: list[Attempt],
    eps_list: tuple,
    minimal: bool,
) -> Delivered | None:
    """One ε ladder (``(None,)``: the problem as it is) and its first certified controller,
    smallest ε first, with ``cut_short`` set (module docstring)."""
    # "auto" is the one string `check` accepts for the backoff
    backoffs = RICCATI_BACKOFFS if isinstance(options.backoff, str) else (options.backoff,)
    ladder = gamma_iterations(problem, delivery, eps_list, options, backoffs[0], attempts, minimal)
    candidates = ladder.candidates
    table = tuple((c.eps, c.solution.gamma, c.speed) for c in candidates)
    failed = False
    for c in reversed(candidates):
        for backoff in backoffs if options.gamma is None else backoffs[:1]:
            formed = c.solution if backoff == backoffs[0] else reformed(c, backoff, attempts)
            if formed is None:
                continue
            d = delivered(delivery, formed, attempts, c.eps, minimal)
            if d is not None:
                used = None if options.gamma is not None else backoff
                cut = ladder.cut_short or failed
                return replace(d, backoff_used=used, tradeoff=table, cut_short=cut)
        failed = True  # no back-off of this ε certified: a smaller ε than the one delivered
    return None


def gamma_iterations(
    problem, delivery, eps_list, options, backoff, attempts, minimal: bool = False
) -> Ladder:
    """A :class:`Candidate` per ε of ``eps_list``, stopping once γ stops improving; the ladder
    is cut short when a γ-iteration fails or γ gets worse (not merely less than
    :data:`REGULARIZATION_RTOL` better)."""
    out: list[Candidate] = []
    cut_short = False
    for eps in eps_list:
        t0 = time.perf_counter()
        solved = problem if eps is None else Regularize(eps, minimal=minimal).forward(problem)
        step = step_name(eps, minimal)
        try:
            sol = riccati.solve_riccati(solved, gamma=options.gamma, backoff=backoff)
        except SynthesisError as exc:
            attempts.append(Attempt(step, "γ-iteration", "failed", str(exc), _since(t0)))
            cut_short = bool(out)
            break
        speed = continuous_speed(delivery, sol.controller)
        message = f"γ = {sol.gamma:.6g}, controller fastest mode {speed:.3g} rad/s"
        attempts.append(Attempt(step, "γ-iteration", "solved", message, _since(t0)))
        if options.max_speed is not None and speed > options.max_speed:
            break
        if out and sol.gamma >= out[-1].solution.gamma * (1 - REGULARIZATION_RTOL):
            cut_short = sol.gamma > out[-1].solution.gamma
            break  # less than REGULARIZATION_RTOL better, for a faster controller: stop here
        out.append(Candidate(eps, solved, sol, speed, minimal))
    return Ladder(out, cut_short)


def continuous_speed(delivery: Delivery, k: Controller) -> float:
    """Fastest mode (rad/s) of a solver controller in the solver problem's continuous time:
    mapped back through the transforms after the time base (for a continuous plant, the whole
    chain, down to the controller for the plant)."""
    steps = delivery.chain.steps
    time_base = [i for i, s in enumerate(steps) if isinstance(s, Tustin | Delta)]
    mapped = delivery.chain.back(k, stop=time_base[-1] + 1 if time_base else 0)
    return mapped.fastest_mode()


def reformed(c: Candidate, backoff: float, attempts) -> riccati.RiccatiSolution | None:
    """The central controller of ``c.problem`` re-formed at ``(1 + backoff) γ_opt`` (no
    γ-iteration: one level test), or ``None`` if that fails."""
    t0 = time.perf_counter()
    gamma_opt = c.solution.gamma_opt
    if gamma_opt is None:
        raise SynthesisError("a back-off re-forms a γ-iteration's controller: γ_opt is unknown")
    target = (1.0 + backoff) * gamma_opt
    try:
        again = riccati.solve_riccati(c.problem, gamma=target, check_regular=False)
    except SynthesisError as exc:
        attempts.append(Attempt(c.step, f"back-off {backoff:g}", "failed", str(exc), _since(t0)))
        return None
    attempts.append(
        Attempt(c.step, f"back-off {backoff:g}", "solved", f"γ = {target:.6g}", _since(t0))
    )
    return replace(again, gamma_opt=gamma_opt)


def delivered(delivery: Delivery, sol, attempts, eps, minimal: bool = False) -> Delivered | None:
    """Deliver and certify one Riccati controller; ``None`` unless certified."""
    d = delivery.deliver(sol.controller, sol.gamma, require_certified=False)
    certificate = d.certificate
    ok = certificate.within(sol.gamma)
    message = (
        f"certified ‖T_inf‖∞ = {certificate.gamma_verified:.6g} against γ = {sol.gamma:.6g} "
        f"(stable: {certificate.stable})"
    )
    attempts.append(
        Attempt(
            step_name(eps, minimal),
            "certificate",
            "solved" if ok else "failed",
            message,
            d.certify_seconds,
        )
    )
    if not ok:
        return None
    reason = "central controller at (1 + δ) γ_opt: at γ_opt itself I - γ⁻²Y∞X∞ is singular"
    if eps is not None:
        reason += f"; regularisation ε = {eps:g}" + (" (minimal)" if minimal else "")
    return replace(
        d,
        gamma_min=sol.gamma_opt,
        conditioning="none (Riccati central controller)",
        backoff_reason=reason,
    )


def _since(t0: float) -> float:
    return time.perf_counter() - t0
