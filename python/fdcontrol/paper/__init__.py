"""The paper's Section IV: the railway vehicle, the track, the readings of the print, and
``fdcontrol reproduce`` with its report and figures.

- :mod:`~fdcontrol.paper.railway`: the vehicle, as printed and from physical parameters;
- :mod:`~fdcontrol.paper.track`: the stochastic track input;
- :mod:`~fdcontrol.paper.readings`: the readings of the printed matrices and their γ;
- :mod:`~fdcontrol.paper.reproduce`: the reproduction, step by step;
- :mod:`~fdcontrol.paper.report`: ``REPORT.md``;
- :mod:`~fdcontrol.paper.figures`: Figures 3 and 4 (matplotlib).
- :mod:`~fdcontrol.paper.sensors`: candidate sensors derived from the vehicle model;
- :mod:`~fdcontrol.paper.study`, :mod:`~fdcontrol.paper.study_report`: which sensors?
  (``fdcontrol study sensors``).
"""

from fdcontrol.paper.railway import VehicleParams, paper_plant, vehicle_plant

__all__ = ["VehicleParams", "paper_plant", "vehicle_plant"]
