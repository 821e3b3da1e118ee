"""Fleet logs: a whole fleet's recorded sensor data, as Parquet partitioned by vehicle and day,
replayed through a controller file on Dask (``fdcontrol fleet replay``; ``docs/fleet.md``).

- :mod:`~fdcontrol.fleet.schema`: the layout and the columns, and their checks;
- :mod:`~fdcontrol.fleet.partition`: one partition streamed through the Rust row loop of
  ``fdcontrol-replay`` on a worker;
- :mod:`~fdcontrol.fleet.replay`: every partition on Dask, resumable, and the fleet's tables;
- :mod:`~fdcontrol.fleet.findings`: the alarm bursts (findings) and the false-alarm rates with
  their intervals, for the fleet and per vehicle;
- :mod:`~fdcontrol.fleet.attribution`: the faults (input and sensor) the findings point at,
  and their comparison with a truth table;
- :mod:`~fdcontrol.fleet.report`: the fleet report (Markdown and figures).

Needs the ``fleet`` extra (pyarrow, distributed; matplotlib for the figures); this package
imports without them, and each function says what to install when one is missing.
"""
