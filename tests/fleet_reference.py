"""Helpers of the fleet tests: ``fdcontrol-replay`` on a CSV, and a fleet partition's
replayed rows compared with its output bit for bit."""

from __future__ import annotations

import subprocess

import numpy as np


def replay_csv(binary, ctl, csv, options=()):
    """``fdcontrol-replay -c ctl -i csv -o csv.out.csv options``: ``(process, output path)``."""
    out = csv.with_suffix(".out.csv")
    proc = subprocess.run(
        [str(binary), "-c", str(ctl), "-i", str(csv), "-o", str(out), *options],
        capture_output=True,
        text=True,
    )
    return proc, out


def assert_rows_equal_csv(rows, out_csv) -> np.ndarray:
    """The Arrow table ``rows`` has the columns of the replay CSV ``out_csv``, each equal to
    its column bit for bit; returns the CSV's values."""
    header = out_csv.read_text().splitlines()[0].split(",")
    expected = np.loadtxt(out_csv, delimiter=",", skiprows=1, ndmin=2)
    assert rows.column_names == header
    for j, name in enumerate(header):
        got = rows.column(name).to_numpy().astype(np.float64)
        assert np.array_equal(got.view(np.uint64), expected[:, j].view(np.uint64)), name
    return expected
