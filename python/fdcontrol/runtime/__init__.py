"""The controllers and the residual evaluator as they run: thin Python over ``fdcontrol._core``.

- :class:`ObserverController`: the continuous observer-controller of eq. (4);
- :class:`DiscreteController`: its sampled form, stepped by the Rust core;
- :class:`ScheduledDiscreteController`: sampled controllers at breakpoints of a measured
  parameter, interpolated at each sample's parameter;
- :class:`Cusum`, :class:`CusumResult`, :class:`Alarm`: the two-sided CUSUM on the residual.
"""

from fdcontrol.runtime.cusum import Alarm, Cusum, CusumResult
from fdcontrol.runtime.discrete_controller import DiscreteController
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.runtime.scheduled import ScheduledDiscreteController

__all__ = [
    "Alarm",
    "Cusum",
    "CusumResult",
    "DiscreteController",
    "ObserverController",
    "ScheduledDiscreteController",
]
