"""``fdcontrol.tune``: one controller (or a schedule of them) meeting goals on several plants.

Method: sequential convex programming on the nonsmooth goals (the local model of Apkarian &
Noll, "Nonsmooth H∞ synthesis", IEEE TAC 51(1), 2006, as in
:mod:`fdcontrol.weighted.multimodel`, generalised to several channels, H2 goals and pole
constraints). The variables are the entries of the stacked controller ``K = [[D, C], [B,
A]]`` (from ``y`` to ``[u; r]``, the free gains folded in) at each breakpoint of the schedule,
as relative changes (an entry that is zero stays zero). At the iterate, every goal on every
plant gives cuts (:mod:`fdcontrol.tuning.evaluate`); the step solves the QP

.. math::

    \\min_{Δ, t, s} \\; t + μ\\, s + ε \\|Δ\\|^2 \\quad\\text{s.t.}\\quad \\|Δ\\|_∞ \\le r,
    (v_j + g_j^T Δ)/v_{o} \\le t \\;\\text{(objective cuts)}, \\qquad
    v_j + g_j^T Δ \\le b_j (1 + s) \\;\\text{(hard cuts)},\\qquad s \\ge 0,

``v_o`` each objective's value at the start, ``b_j`` the bound (pole goals: ``c_j + g_jᵀΔ <=
s``), ``r`` the trust radius (a relative change of every entry), ``ε`` a small proximal
weight. A step is accepted when the merit ``max objective / v_o + μ ·
violation`` decreases by a tenth of the model's prediction, evaluated on the goals' refined
frequency grids; otherwise ``r`` shrinks. The result is then certified on every plant, goal
by goal, by independent computations (:meth:`~fdcontrol.tuning.evaluate.GoalOnPlant.certify`)
and, for a family, also on its check points between the design points.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fdcontrol.errors import FdcontrolError, InputError, ParameterError, SynthesisError
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.runtime.observer import continuous
from fdcontrol.synthesis.conic import QP_SETTINGS
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning.evaluate import Certified, Cut, GoalOnPlant
from fdcontrol.tuning.goals import Goal, Poles, applies, is_objective
from fdcontrol.tuning.loops import ControllerMatrices
from fdcontrol.tuning.plants import DesignPlant, Family, at_point, design_plants
from fdcontrol.tuning.schedule import Schedule, ScheduledController
from fdcontrol.weighted.design import synthesize_weighted
from fdcontrol.weighted.plant import WeightedPlant

#: Weight ``μ`` of the constraint violation in the merit and the QP.
PENALTY = 100.0
#: A step is accepted when the merit falls by this fraction of the predicted decrease.
ACCEPT_RATIO = 0.1
#: The iteration stops when the predicted decrease is below this (relative to the merit).
STATIONARY_RTOL = 1e-4
#: Trust region: the largest change of any controller entry, relative to its scale
#: (:meth:`~fdcontrol.tuning.schedule.Schedule.scales`), at the first step, at most, and the
#: floor below which the iteration stops.
FIRST_STEP = 0.05
MAX_RADIUS = 0.5
MIN_RADIUS = 1e-7
#: Proximal weight of the step (relative to the trust radius²): keeps the QP strictly convex
#: and the step the shortest among equally good ones.
PROXIMAL = 1e-3


class TuningError(SynthesisError):
    """Hard goals not met: ``best`` is the best point found (a :class:`Tuned`), ``binding``
    the goal and plant that bind."""

    best: Tuned | None = None
    binding: str = ""


@dataclass(frozen=True)
class GoalReport:
    """A goal's certified value on one plant (``plant`` the index, ``theta`` its parameter)."""

    goal: str
    plant: int
    theta: float | None
    value: float
    bound: float | None
    certified: bool
    design_point: bool = True


@dataclass(frozen=True)
class Iteration:
    """One SCP iteration: merit after it, trust radius, accepted, cuts in the model."""

    merit: float
    radius: float
    accepted: bool
    cuts: int


@dataclass(frozen=True)
class Tuned:
    """Result of :func:`tune`: the controller (a :class:`ScheduledController` for a family),
    every goal's certificate on every plant (and at the start), the history, seconds, and
    why the iteration stopped."""

    controller: Controller | ScheduledController
    goals: tuple[Goal, ...]
    reports: tuple[GoalReport, ...]
    history: tuple[Iteration, ...]
    start_reports: tuple[GoalReport, ...]
    seconds: float
    dt: float | None
    stop_reason: str = ""

    @property
    def certified(self) -> bool:
        """Every hard goal met on every plant (design and check points)."""
        return all(r.certified for r in self.reports)

    def worst(self, goal: int | str) -> float:
        """The largest certified value of one goal (index or label) over the plants."""
        label = self.goals[goal].label if isinstance(goal, int) else goal
        return max(r.value for r in self.reports if r.goal == label)

    def table(self) -> str:
        """A Markdown table: goal, plant (θ), value, bound, certified."""
        lines = ["| goal | plant | θ | value | bound | certified |", "|---|---|---|---|---|---|"]
        for r in self.reports:
            theta = "" if r.theta is None else f"{r.theta:g}"
            bound = "objective" if r.bound is None else f"{r.bound:.4g}"
            tag = "" if r.design_point else " (check)"
            lines.append(
                f"| {r.goal} | {r.plant}{tag} | {theta} | {r.value:.5g} | {bound} | "
                f"{'yes' if r.certified else 'NO'} |"
            )
        return "\n".join(lines)


@dataclass
class _Setup:
    """Everything the iteration needs: compiled goals per plant, the schedule, sizes."""

    #: Per plant, per goal: the compiled goal, ``None`` where the goal's ``plants`` leave it out.
    evaluators: list[list[GoalOnPlant | None]]
    thetas: list[float | None]
    schedule: Schedule
    nv: int
    ny: int
    nu: int
    dt: float | None
    objective_scale: dict[int, float] = field(default_factory=dict)


def tune(
    plants,
    goals: Sequence[Goal],
    *,
    dt: float | None = None,
    order: int | None = None,
    start: Controller
    | ScheduledController
    | Sequence[Controller | ScheduledController]
    | None = None,
    max_iterations: int = 60,
    require_certified: bool = True,
) -> Tuned:
    """Tune one controller for ``plants`` against ``goals`` (module docstring).

    Parameters
    ----------
    plants
        A :class:`~fdcontrol.systems.plant.Plant`, a sequence of them (operating points: one
        controller for all), or a :class:`Family` (a controller scheduled on its parameter).
    goals
        :mod:`fdcontrol.tuning.goals` objects; at least one.
    dt
        ``None``: continuous design (continuous plants). A sample time (s): a discrete
        controller at ``dt``, every goal certified by the discrete norms; continuous plants
        are discretised (zero-order hold), discrete ones must be at ``dt``.
    order
        Controller states; ``None``: the start's (full order). A smaller order truncates the
        start by balanced truncation of its stable part.
    start
        The initial controller, or several (the one with the best merit is used); default the
        design of :func:`fdcontrol.synthesize` on the first plant (Riccati or LMI (12),
        certified) and, for a discrete design of a continuous plant, the zero-order hold of
        its continuous design.
    max_iterations
        SCP iterations.
    require_certified
        Raise :class:`TuningError` when a hard goal is not met on some plant (default).

    Raises
    ------
    TuningError
        A hard goal fails on some plant at the best point found (the message names it; the
        error's ``best`` holds the result).
    InputError
        A goal names a signal the plants do not have, the plants differ in structure, a
        discrete plant is not at ``dt``.

    Examples
    --------
    A stable compensator that keeps the closed loop's decay rate, with the residual channel
    bounded:

    >>> import numpy as np
    >>> import fdcontrol
    >>> from fdcontrol.goals import ControllerPoles, Gain
    >>> from fdcontrol.systems.examples import mass_spring
    >>> tuned = fdcontrol.tune(mass_spring(), [
    ...     Gain(("d", "f"), ("z", "e")),                   # the objective
    ...     Gain(("d", "f"), ("e",), bound=0.45),          # a hard bound on the residual
    ...     ControllerPoles(max_real=-20.0),               # a stable, fast compensator
    ... ])
    >>> tuned.certified
    True
    >>> bool(np.max(np.linalg.eigvals(tuned.controller.io_matrices()[0]).real) < -20)
    True
    """
    t0 = time.perf_counter()
    goals = tuple(goals)
    if not goals:
        raise ParameterError("`goals`: give at least one goal")
    plants_, family = design_plants(plants, dt)
    starts = _starts(plants_, start, dt, order, family)
    first = starts[0][0] if isinstance(starts[0], tuple) else starts[0]
    setup = _compile(plants_, goals, first, family, dt)
    candidates = []
    for k in starts:
        x = setup.schedule.pack(k)
        try:
            candidates.append((_merit(setup, x), x))
        except (FdcontrolError, ArithmeticError, np.linalg.LinAlgError):
            continue
    if not candidates:
        raise SynthesisError("tune: no start controller gives a well-posed loop on every plant")
    (merit, models), x = min(candidates, key=lambda c: c[0][0].total)
    history: list[Iteration] = []
    start_reports = _certify(setup, x, goals, design=True)
    radius = FIRST_STEP
    stop = f"the iteration budget ({max_iterations})"
    for _ in range(max_iterations):
        cuts = _cuts(setup, models, merit)
        if not cuts[0] and not cuts[1]:
            stop = "no goal is active"
            break
        scales = setup.schedule.scales(x)
        delta, predicted_merit = _qp(cuts, scales, radius, setup)
        predicted = merit.total - predicted_merit
        if predicted < STATIONARY_RTOL * max(abs(merit.total), 1e-12) and radius >= FIRST_STEP:
            stop = "stationary: the model predicts no decrease at the first step size"
            break
        if radius < MIN_RADIUS:
            stop = "no progress: the trust region shrank below its floor"
            break
        trial = x + scales * delta
        try:
            new_merit, new_models = _merit(setup, trial)
        except (FdcontrolError, ArithmeticError, np.linalg.LinAlgError):
            new_merit, new_models = None, None
        ok = (
            new_merit is not None
            and predicted > 0
            and new_merit.total <= merit.total - ACCEPT_RATIO * predicted
            # once every hard goal holds, a step must keep them: no trading a small violation
            # for a better objective (the merit's penalty is exact only in the limit)
            and (merit.violation > 0 or new_merit.violation == 0)
        )
        if ok and new_merit is not None and new_models is not None:
            if merit.total - new_merit.total >= 0.5 * predicted:
                radius = min(2.0 * radius, MAX_RADIUS)
            x, merit, models = trial, new_merit, new_models
        else:
            radius /= 4.0
        history.append(Iteration(merit.total, radius, ok, len(cuts[0]) + len(cuts[1])))
    reports = _certify(setup, x, goals, design=True)
    if family is not None and family.check:
        reports += _check_points(setup, x, goals, family, dt)
    controller = setup.schedule.controller(x, setup.nu, dt, family)
    result = Tuned(
        controller=controller,
        goals=goals,
        reports=tuple(reports),
        history=tuple(history),
        start_reports=tuple(start_reports),
        seconds=time.perf_counter() - t0,
        dt=dt,
        stop_reason=stop,
    )
    failed = [r for r in reports if not r.certified]
    if failed and require_certified:
        worst = max(
            failed, key=lambda r: (r.value - (r.bound or 0)) / max(abs(r.bound or 1), 1e-12)
        )
        err = TuningError(
            f"hard goal not met: {worst.goal} on plant {worst.plant}"
            + ("" if worst.theta is None else f" (θ = {worst.theta:g})")
            + f": {worst.value:.6g} against {worst.bound}; {len(failed)} of {len(reports)} "
            "certificates fail (the error's `best` holds the best point found)"
        )
        err.best, err.binding = result, worst.goal
        raise err
    return result


# ------------------------------------------------------------------------- setup
def _default_starts(first: DesignPlant, dt: float | None) -> list[Controller]:
    """The design of :func:`fdcontrol.synthesize` on the first plant (its discretisation for
    a discrete design) and, for a discrete design of a continuous plant, also the
    zero-order hold of its continuous design (often a stable compensator where the design for
    the rate is not); a weighted plant's Riccati design
    (:func:`~fdcontrol.weighted.design.synthesize_weighted`), held for a discrete design."""
    source = first.source
    if isinstance(source, WeightedPlant):
        k = continuous(synthesize_weighted(source).controller, "a weighted start")
        return [k if dt is None else k.discretize(float(dt))]
    if isinstance(source, Problem):
        raise InputError("a Problem given as a plant needs a `start` controller")
    if not isinstance(source, Plant):
        raise InputError(f"a {type(source).__name__} given as a plant needs a `start` controller")
    is_continuous = source.dt is None
    plant = source if dt is None or not is_continuous else source.discretize(float(dt))
    starts = [synthesize(plant).controller]
    if dt is not None and is_continuous:
        held = continuous(synthesize(source).controller, "the held start").discretize(float(dt))
        starts.append(held)
    return starts


def _starts(
    plants: list[DesignPlant], start, dt, order, family
) -> list[ControllerMatrices | tuple[ControllerMatrices, ...]]:
    """The start controllers' matrices (from ``y`` to ``[u; r]``): ``start`` (one or a
    sequence) or :func:`_default_starts`."""
    thetas = [p.theta for p in plants]
    starts: list[Controller | ScheduledController]
    if start is None:
        starts = list(_default_starts(plants[0], dt))
    elif isinstance(start, Controller | ScheduledController):
        starts = [start]
    else:
        starts = list(start)
    out: list[ControllerMatrices | tuple[ControllerMatrices, ...]] = []
    for s in starts:
        if isinstance(s, ScheduledController) and family is not None and order is None:
            # every breakpoint of the tuner's schedule starts from the start's controller there
            points = family.breakpoints if family.breakpoints is not None else family.design
            ks = [s.at(float(b)) for b in np.unique(np.asarray(points, dtype=float))]
            _check_start_rate(ks[0], dt)
            out.append(tuple(ControllerMatrices(*k.io_matrices()) for k in ks))
            continue
        if isinstance(s, ScheduledController):
            middle = float(np.median([t for t in thetas if t is not None])) if family else 0.0
            s = s.at(middle)
        if not isinstance(s, Controller):
            raise InputError(f"`start` must be a controller, got {type(s).__name__}")
        _check_start_rate(s, dt)
        a, b, c, d = s.io_matrices()
        k = ControllerMatrices(A=a, B=b, C=c, D=d)
        if order is not None and order < k.n:
            from fdcontrol.tuning.reduce import balanced_truncation

            k = balanced_truncation(k, order, dt)
        out.append(k)
    orders = [(k[0] if isinstance(k, tuple) else k).n for k in out]
    if len(set(orders)) != 1:
        raise InputError(f"the start controllers differ in order: {orders}")
    return out


def _check_start_rate(s: Controller, dt: float | None) -> None:
    if s.dt is None and dt is None:
        return
    if s.dt is None or dt is None or abs(s.dt - dt) > 1e-12 * dt:
        raise InputError(f"`start` is at dt = {s.dt}, the design at dt = {dt}")


def _compile(plants: list[DesignPlant], goals, k0: ControllerMatrices, family, dt) -> _Setup:
    thetas = [p.theta for p in plants]
    problems = [p.problem for p in plants]
    names = [p.names for p in plants]
    nv, ny = k0.shape
    q = problems[0]
    if (nv, ny) != (q.B2.shape[1], q.C2.shape[0]):
        raise InputError(
            f"the start controller maps {ny} measurements to {nv} outputs; the plants have "
            f"{q.C2.shape[0]} and {q.B2.shape[1]}"
        )
    for g in goals:
        outside = [i for i in g.plants or () if i >= len(problems)]
        if outside:
            raise InputError(
                f"goal {g.label!r}: `plants` {list(outside)} out of range (there are "
                f"{len(problems)} plants, indices 0 to {len(problems) - 1})"
            )
    evaluators = [
        [GoalOnPlant(g, p, nm, k0.n) if applies(g, i) else None for g in goals]
        for i, (p, nm) in enumerate(zip(problems, names, strict=True))
    ]
    schedule = Schedule.of(family, k0, discrete=dt is not None)
    return _Setup(evaluators, list(thetas), schedule, nv, ny, q.nu, dt)


# ------------------------------------------------------------------------- merit and model
@dataclass(frozen=True)
class _Merit:
    total: float
    objective: float
    violation: float


@dataclass(frozen=True)
class _Model:
    goal: int
    plant: int
    compiled: GoalOnPlant
    value: float
    cuts: list[Cut]
    weights: np.ndarray


def _merit(setup: _Setup, x: np.ndarray) -> tuple[_Merit, list[_Model]]:
    models = []
    objective, violation = -np.inf, 0.0
    for i, (evs, theta) in enumerate(zip(setup.evaluators, setup.thetas, strict=True)):
        k, weights = setup.schedule.at(x, theta)
        for j, ev in enumerate(evs):
            if ev is None:
                continue
            level = ev.goal.bound if ev.goal.bound is not None else np.inf
            value, cuts = ev.model(k, level)
            models.append(_Model(j, i, ev, value, cuts, weights))
            if is_objective(ev.goal):
                scale = setup.objective_scale.setdefault(
                    j, value if np.isfinite(value) and value > 0 else 1.0
                )
                objective = max(objective, value / scale)
            else:
                violation = max(violation, _violation(ev.goal, value))
    if not np.isfinite(objective):
        objective = 0.0 if objective == -np.inf else objective
    total = objective + PENALTY * violation
    return _Merit(float(total), float(objective), float(violation)), models


def _violation(goal: Goal, value: float) -> float:
    if not np.isfinite(value):
        return np.inf if value > 0 else 0.0
    if isinstance(goal, Poles) or goal.bound == 0.0:
        return max(0.0, value)
    return max(0.0, value / _bound(goal) - 1.0)


def _bound(goal: Goal) -> float:
    """The bound of a hard goal (an objective, which has none, is never asked)."""
    if goal.bound is None:
        raise InputError(f"{goal.label} is an objective: it has no bound")
    return float(goal.bound)


@dataclass(frozen=True)
class _QpCut:
    """A cut on the packed variable: ``value + slope_vec · (scales ⊙ Δ)``; ``scale`` divides
    objective cuts; ``bound`` of a hard cut (``None``: objective)."""

    value: float
    slope_vec: np.ndarray
    scale: float
    bound: float | None
    aim: float = 0.0


def _cuts(setup: _Setup, models: list[_Model], merit: _Merit):
    objective, hard = [], []
    for m in models:
        ev = m.compiled
        for c in m.cuts:
            vec = setup.schedule.slope(c.slope, m.weights)
            if is_objective(ev.goal):
                scale = setup.objective_scale[m.goal]
                objective.append(_QpCut(c.value, vec, scale, None))
            else:
                hard.append(_QpCut(c.value, vec, 1.0, _bound(ev.goal), ev.aim))
    return objective, hard


def _qp(cuts, scales: np.ndarray, radius: float, setup: _Setup) -> tuple[np.ndarray, float]:
    """The convex step (module docstring) in the trust region ``|Δ_i| <= radius``, by cvxpy +
    Clarabel; ``(Δ, model merit)``."""
    import cvxpy as cp

    objective, hard = cuts
    nx = scales.size
    z = cp.Variable(nx)
    s = cp.Variable(nonneg=True)
    t = cp.Variable()
    cons = [cp.abs(z) <= radius]
    if objective:
        g = np.array([c.slope_vec * scales for c in objective])
        v = np.array([c.value for c in objective])
        sc = np.array([c.scale for c in objective])
        cons.append((v + g @ z) / sc <= t)
    else:
        cons.append(t == 0)
    if hard:
        g = np.array([c.slope_vec * scales for c in hard])
        v = np.array([c.value for c in hard])
        b = np.array([c.bound for c in hard])
        aim = np.array([c.aim for c in hard])
        denom = np.where(b > 0, b, 1.0)
        cons.append((v + g @ z - b) / denom + aim <= s)
    weight = PROXIMAL / (2.0 * radius * radius * nx)
    problem = cp.Problem(cp.Minimize(t + PENALTY * s + weight * cp.sum_squares(z)), cons)
    try:
        problem.solve(solver=cp.CLARABEL, **QP_SETTINGS)
    except cp.error.SolverError as exc:
        raise SynthesisError(f"tune: the convex step failed ({exc})") from exc
    if z.value is None:
        raise SynthesisError(f"tune: the convex step failed ({problem.status})")
    delta = np.asarray(z.value, dtype=float)
    return delta, _model_merit(cuts, scales, delta)


def _model_merit(cuts, scales: np.ndarray, delta: np.ndarray) -> float:
    """The merit the linear model predicts at ``delta``: the largest objective cut plus the
    penalty on the largest hard-cut violation of the bound itself (not of the aim inside it)."""
    objective, hard = cuts
    step = scales * delta
    obj = max(((c.value + c.slope_vec @ step) / c.scale for c in objective), default=0.0)
    viol = 0.0
    for c in hard:
        denom = c.bound if c.bound > 0 else 1.0
        viol = max(viol, (c.value + c.slope_vec @ step - c.bound) / denom)
    return float(obj + PENALTY * viol)


# ------------------------------------------------------------------------- certificates
def _certify(setup: _Setup, x: np.ndarray, goals, design: bool) -> list[GoalReport]:
    out = []
    for i, (evs, theta) in enumerate(zip(setup.evaluators, setup.thetas, strict=True)):
        k, _ = setup.schedule.at(x, theta)
        for ev in evs:
            if ev is None:
                continue
            c: Certified = ev.certify(k)
            out.append(GoalReport(ev.goal.label, i, theta, c.value, c.bound, c.ok, design))
    return out


def _check_points(setup: _Setup, x: np.ndarray, goals, family: Family, dt) -> list[GoalReport]:
    out: list[GoalReport] = []
    index = 0
    for theta in family.check:
        k, _ = setup.schedule.at(x, float(theta))
        for plant in at_point(family, float(theta), dt, index):
            for g in goals:
                if g.plants is not None:
                    continue  # a goal on chosen design plants is not checked between them
                c = GoalOnPlant(g, plant.problem, plant.names, k.n).certify(k)
                out.append(GoalReport(g.label, index, float(theta), c.value, c.bound, c.ok, False))
            index += 1
    return out


def as_controller(k: ControllerMatrices, nu: int, dt: float | None) -> Controller:
    """The controller (4) of stacked matrices, free gains zero (the first ``nu`` outputs
    are ``u``)."""
    return io_controller(a=k.A, b_y=k.B, c=k.C[:nu], d=k.D[:nu], c_r=k.C[nu:], d_ry=k.D[nu:], dt=dt)
