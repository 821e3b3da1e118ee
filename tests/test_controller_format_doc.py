"""docs/controller-format.md names every ``discrete.method`` the reader accepts (issue 30,
item 17: it omitted ``"discrete-design"``). The accepted values come from the Rust reader's
own refusal of an unknown one, so a method added there without the page fails here."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from fdcontrol.controller_file import parse_controller, save_controller
from fdcontrol.errors import ControllerFileError
from random_systems import random_controller

PAGE = Path(__file__).resolve().parent.parent / "docs" / "controller-format.md"


def _accepted_methods(tmp_path) -> set[str]:
    path = save_controller(tmp_path / "c.json", random_controller(2, (2, 1, 2, 1)), discrete_dt=0.1)
    doc = json.loads(path.read_text())
    doc["discrete"]["method"] = "no-such-method"
    with pytest.raises(ControllerFileError) as info:
        parse_controller(json.dumps(doc))
    listed = re.search(r"unknown variant `no-such-method`, expected one of (.*)", str(info.value))
    assert listed, str(info.value)
    return set(re.findall(r"`([^`]+)`", listed.group(1)))


def test_every_method_row_of_the_page_lists_every_method_the_reader_accepts(tmp_path):
    accepted = _accepted_methods(tmp_path)
    assert {"zoh", "rk4", "discrete-design"} <= accepted
    rows = [line for line in PAGE.read_text().splitlines() if line.startswith("| `method` |")]
    assert rows
    for row in rows:
        type_cell = row.split("|")[2]
        assert set(re.findall(r'`"([^"`]+)"`', type_cell)) == accepted, row
    assert len(rows) == 2, rows  # the discrete form and the scheduled file's forms
