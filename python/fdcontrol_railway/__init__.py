"""The railway application: the paper's Section IV vehicle and everything built on it.

The vehicle, the track, the candidate sensors and the railway weights; ``fdcontrol
reproduce`` (the reproduction, its readings of the print, the report and figures); the
studies (sample rates, operating range, front-rear delay, detection evaluation, sensor
configuration) in :mod:`fdcontrol_railway.studies`. It uses the library :mod:`fdcontrol`
through its public modules and needs the ``railway`` extra (matplotlib, Dask):
``pip install 'fdcontrol[railway]'``.

- :mod:`~fdcontrol_railway.vehicle`: the vehicle, as printed and from physical parameters;
- :mod:`~fdcontrol_railway.track`: the stochastic track input;
- :mod:`~fdcontrol_railway.sensors`: candidate sensors derived from the vehicle model;
- :mod:`~fdcontrol_railway.weighting`: sensor noise, effort and comfort weights of the vehicle;
- :mod:`~fdcontrol_railway.practical`: force, stroke and comfort RMS of a loop on the track;
- :mod:`~fdcontrol_railway.readings`: the readings of the printed matrices and their γ;
- :mod:`~fdcontrol_railway.rate_design`: the controller designed for the ECU's rate;
- :mod:`~fdcontrol_railway.reproduce`: ``fdcontrol reproduce``, step by step;
- :mod:`~fdcontrol_railway.report`, :mod:`~fdcontrol_railway.figures`: ``REPORT.md`` and the
  figures.
"""

from fdcontrol_railway.vehicle import VehicleParams, paper_plant, vehicle_plant

__all__ = ["VehicleParams", "paper_plant", "vehicle_plant"]
