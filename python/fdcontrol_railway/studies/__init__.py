"""Studies of the railway vehicle, each a step of ``fdcontrol reproduce`` or a command.

- :mod:`~fdcontrol_railway.studies.rates`: the sample-rate table;
- :mod:`~fdcontrol_railway.studies.operating_range`: load and speed, multi-model designs;
- :mod:`~fdcontrol_railway.studies.delay`: the front-rear delay in the H∞ model;
- :mod:`~fdcontrol_railway.studies.weighted_report`: the weighted design's section;
- :mod:`~fdcontrol_railway.studies.evaluation`: detection delay and false alarms
  (``fdcontrol evaluate``);
- :mod:`~fdcontrol_railway.studies.sensor_study`: which sensors? (``fdcontrol study sensors``).
"""
