"""The controllers and the residual evaluator as they run: thin Python over ``fdcontrol._core``.

- :class:`ObserverController`: the continuous observer-controller of eq. (4);
- :class:`DiscreteController`: its sampled form, stepped by the Rust core;
- :class:`Cusum`, :class:`CusumResult`, :class:`Alarm`: the two-sided CUSUM on the residual.
"""

from fdcontrol.runtime.cusum import Alarm, Cusum, CusumResult
from fdcontrol.runtime.discrete_controller import DiscreteController
from fdcontrol.runtime.observer import ObserverController

__all__ = ["Alarm", "Cusum", "CusumResult", "DiscreteController", "ObserverController"]
