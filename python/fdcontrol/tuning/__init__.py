"""Tuning: controllers that meet goals on several plants (``fdcontrol.tune``).

- :mod:`~fdcontrol.tuning.goals`: the goals (:class:`Gain`, :class:`Variance`,
  :class:`Poles`, :class:`ControllerPoles`), also as :mod:`fdcontrol.goals`;
- :mod:`~fdcontrol.tuning.tuner`: :func:`tune`, the sequential convex programming driver, and
  :class:`Family` (plants along a scheduling parameter);
- :mod:`~fdcontrol.tuning.tradeoff`: :func:`tradeoff`, one goal's bound swept against the
  objectives (each bound started from the last one's controller);
- :mod:`~fdcontrol.tuning.schedule`: scheduled controllers;
- :mod:`~fdcontrol.tuning.loops`, :mod:`~fdcontrol.tuning.evaluate`: the closed loop as a map
  of the controller, the goals' local models and certificates;
- :mod:`~fdcontrol.tuning.reduce`: reduced-order starts.
"""

from fdcontrol.tuning.goals import ControllerPoles, Gain, Poles, Variance
from fdcontrol.tuning.plants import Family
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol.tuning.tradeoff import TradeoffPoint, tradeoff
from fdcontrol.tuning.tuner import Tuned, TuningError, tune

__all__ = [
    "ControllerPoles",
    "Family",
    "Gain",
    "Poles",
    "ScheduledController",
    "TradeoffPoint",
    "Tuned",
    "TuningError",
    "Variance",
    "tradeoff",
    "tune",
]
