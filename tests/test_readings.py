"""The readings of Section IV build the plants they describe."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol_railway.readings import READINGS, Reading, gamma_row, markdown_table
from fdcontrol_railway.vehicle import paper_plant


def test_twelve_distinct_readings_literal_first():
    assert len(set(READINGS)) == 12
    assert READINGS[0] == Reading("printed", "kept", False)


@pytest.mark.parametrize("reading", READINGS, ids=lambda r: r.label)
def test_plant_of_each_reading(reading):
    plant = reading.plant()
    base = paper_plant(reading.c_rows)
    np.testing.assert_array_equal(plant.A, base.A)
    np.testing.assert_array_equal(plant.C, base.C)
    np.testing.assert_array_equal(plant.Dz[0], base.Dz[0])  # Z3c'' keeps B's first row
    if reading.d == "kept":
        np.testing.assert_array_equal(plant.D, base.D)
        np.testing.assert_array_equal(plant.Dz, base.Dz)
    else:
        assert not plant.D.any()
        if reading.d == "zero":
            assert not plant.Dz[1:].any()
        else:
            np.testing.assert_array_equal(plant.Dz, base.Dz)


def test_bad_reading_names_the_field():
    with pytest.raises(errors.ParameterError, match="`d`"):
        Reading("printed", "dropped", False)


def test_failed_synthesis_becomes_a_row_with_the_reason():
    row = gamma_row(READINGS[0], gamma=1e-6)
    assert not row.certified and row.gamma is None and "LMI (12)" in row.error
    assert "no: " in markdown_table([row])
