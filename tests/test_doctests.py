"""The examples of the documentation run: every public function of the top-level API has an
``Examples`` section, and its examples and those of ``docs/own-plant.md`` pass as doctests."""

from __future__ import annotations

import doctest
import inspect
import sys
from pathlib import Path

import pytest

import fdcontrol
from fdcontrol.systems import examples

ROOT = Path(__file__).resolve().parent.parent


def public_functions():
    """``(name, function)`` of every function among ``fdcontrol.__all__``."""
    out = []
    for name in fdcontrol.__all__:
        value = getattr(fdcontrol, name)
        if inspect.isfunction(value):
            out.append((name, value))
    return out


def test_there_are_public_functions_to_check():
    names = {name for name, _ in public_functions()}
    assert {"synthesize", "closed_loop", "hinf_norm", "simulate", "c2d_zoh"} <= names


@pytest.mark.parametrize(("name", "function"), public_functions())
def test_every_public_function_has_examples_that_pass(name, function):
    doc = inspect.getdoc(function) or ""
    assert "Examples\n--------" in doc, f"fdcontrol.{name} has no Examples section"
    finder = doctest.DocTestFinder(recurse=False)
    module = sys.modules[function.__module__]
    tests = finder.find(function, name, module=module, globs={})
    assert tests and tests[0].examples, f"fdcontrol.{name}: no doctest examples"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in tests:
        runner.run(test)
    assert runner.failures == 0, f"fdcontrol.{name}: {runner.failures} example(s) failed"


def test_the_example_plants_docstrings_pass():
    result = doctest.testmod(examples, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_the_design_for_your_own_plant_page_runs():
    page = ROOT / "docs" / "own-plant.md"
    result = doctest.testfile(str(page), module_relative=False, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 30 and result.failed == 0


def test_a_failing_example_is_reported(tmp_path):
    """The doctest checks above can fail: a wrong expected output is counted."""
    page = tmp_path / "wrong.md"
    page.write_text("```python\n>>> 1 + 1\n3\n\n```\n")
    result = doctest.testfile(str(page), module_relative=False, report=False)
    assert result.failed == 1
