"""Detection: sensor-fault models, CUSUM design rules and Monte-Carlo calibration, and the
structural question whether a sensor set can detect and isolate its faults at all.

- :mod:`~fdcontrol.detection.rules`: CUSUM design rules (ARL, thresholds);
- :mod:`~fdcontrol.detection.calibration`: thresholds calibrated on the loop's own residual;
- :mod:`~fdcontrol.detection.structure`: detectability and isolability of faults (generically,
  at DC and in the band);
- :mod:`~fdcontrol.detection.visibility`: whether a designed loop's residual sees each fault;
- :mod:`~fdcontrol.detection.sensor_faults`: bias, drift, stuck-at, gain, intermittent and
  noise-burst sensor faults run inside the closed loop.
"""

from fdcontrol.detection.rules import arl0_two_sided, correlation_time, threshold_for_arl0

__all__ = ["arl0_two_sided", "correlation_time", "threshold_for_arl0"]
