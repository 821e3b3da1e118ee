"""The tuning goals of :func:`fdcontrol.tune` (see :mod:`fdcontrol.tuning.goals`)."""

from fdcontrol.tuning.goals import ControllerPoles, Gain, Poles, Variance

__all__ = ["ControllerPoles", "Gain", "Poles", "Variance"]
