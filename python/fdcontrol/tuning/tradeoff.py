"""A trade-off sweep: one goal's bound against the objectives, in one call.

:func:`tradeoff` tunes once per bound of one hard-able goal (a :class:`Gain` or
:class:`Variance`), in the order the bounds are given, each tuning started from the
controller the previous bound gave (and from ``start``): a continuation. Given loosening
bounds from a ``start`` that meets the first, every tuning starts from a controller that
meets its bound, and the points trace how much the objectives gain as the bound is relaxed.
(Tightening from a start that misses the bounds by orders of magnitude works less well: while
a hard goal is violated the merit trades the objectives for the violation; ``python
benchmarks/bench_tune.py --only tradeoff [--tradeoff-from multimodel]`` measures both on the
railway grid.) Every point is certified by :func:`~fdcontrol.tuning.tuner.tune`'s independent
certificates; a bound that is not met is a point with ``certified = False`` and the best
controller found, and the sweep goes on from it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fdcontrol.errors import ParameterError
from fdcontrol.tuning.goals import Gain, Goal, Variance, is_objective
from fdcontrol.tuning.tuner import Tuned, TuningError, tune


@dataclass(frozen=True)
class TradeoffPoint:
    """One bound of the sweep: the tuning result (the best point found when ``certified`` is
    false), and per objective goal (by label) its worst certified value over the plants."""

    bound: float
    tuned: Tuned
    objectives: dict[str, float]
    #: The swept goal's worst certified value over the plants it applies to.
    value: float

    @property
    def certified(self) -> bool:
        """Every hard goal (the swept one at ``bound`` among them) met on every plant."""
        return self.tuned.certified


def tradeoff(
    plants,
    goals: Sequence[Goal],
    goal: int,
    bounds: Sequence[float],
    *,
    start=None,
    dt: float | None = None,
    order: int | None = None,
    max_iterations: int = 30,
) -> list[TradeoffPoint]:
    """Tune ``plants`` against ``goals`` once per entry of ``bounds``, the bound of
    ``goals[goal]`` replaced by it (module docstring); ``plants``, ``start``, ``dt``,
    ``order`` and ``max_iterations`` (per bound) as for :func:`fdcontrol.tune`.

    Raises
    ------
    ParameterError
        ``goal`` is not the index of a :class:`Gain` or :class:`Variance` goal, no bounds, a
        bound not finite and > 0, or no objective left among the other goals.
    """
    goals = tuple(goals)
    if not (isinstance(goal, int) and not isinstance(goal, bool) and 0 <= goal < len(goals)):
        raise ParameterError(f"`goal` must be an index into the {len(goals)} goals, got {goal!r}")
    swept = goals[goal]
    if not isinstance(swept, Gain | Variance):
        raise ParameterError(f"`goal`: {swept.label} has no bound to sweep (Gain or Variance)")
    values = [float(b) for b in bounds]
    if not values or not all(np.isfinite(b) and b > 0 for b in values):
        raise ParameterError(f"`bounds` must be finite numbers > 0, at least one: {bounds!r}")
    objectives = [g for i, g in enumerate(goals) if i != goal and is_objective(g)]
    if not objectives:
        raise ParameterError("`goals`: the sweep needs an objective besides the swept goal")
    starts = [] if start is None else list(start) if isinstance(start, list | tuple) else [start]
    out: list[TradeoffPoint] = []
    for bound in values:
        trial = (*goals[:goal], replace(swept, bound=bound), *goals[goal + 1 :])
        previous = [out[-1].tuned.controller] if out else []
        try:
            tuned = tune(
                plants,
                trial,
                dt=dt,
                order=order,
                start=(previous + starts) or None,
                max_iterations=max_iterations,
            )
        except TuningError as exc:
            if exc.best is None:
                raise
            tuned = exc.best
        out.append(
            TradeoffPoint(
                bound=bound,
                tuned=tuned,
                objectives={g.label: tuned.worst(g.label) for g in objectives},
                value=tuned.worst(swept.label),
            )
        )
    return out
