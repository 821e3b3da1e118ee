"""Issue 18, CLI conventions on the Python side: the γ table reports each row as it is
computed, library code logs through :mod:`logging` (never ``print``), and the CLI shows the
INFO records on stderr."""

from __future__ import annotations

import ast
import io
import logging
from pathlib import Path

import fdcontrol
from fdcontrol import cli
from fdcontrol_railway import readings

PACKAGE = Path(fdcontrol.__file__).resolve().parent


def test_gamma_table_reports_each_row_before_computing_the_next(monkeypatch):
    events = []

    def fake_row(reading, **_):
        events.append(("computed", reading))
        return f"row of {reading}"

    monkeypatch.setattr(readings, "gamma_row", fake_row)
    rows = readings.gamma_table(
        ["a", "b", "c"], on_row=lambda i, n, row: events.append(("reported", i, n, row))
    )
    assert rows == ["row of a", "row of b", "row of c"]
    assert events == [
        ("computed", "a"),
        ("reported", 1, 3, "row of a"),
        ("computed", "b"),
        ("reported", 2, 3, "row of b"),
        ("computed", "c"),
        ("reported", 3, 3, "row of c"),
    ]


def _print_calls(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "print"
    ]


def test_library_code_does_not_print():
    found = {
        str(path.relative_to(PACKAGE)): lines
        for path in sorted(PACKAGE.rglob("*.py"))
        if path.name != "cli.py" and (lines := _print_calls(path))
    }
    assert found == {}


def test_cli_shows_library_info_records_once(capsys):
    stream = io.StringIO()
    cli.configure_logging(stream)
    cli.configure_logging(stream)  # a second call replaces the handler
    logging.getLogger("fdcontrol_railway.reproduce").info("[2] γ table ...")
    logging.getLogger("fdcontrol_railway.reproduce").debug("not shown")
    assert stream.getvalue() == "[2] γ table ...\n"
    cli.configure_logging()  # back to stderr for the other tests


def test_reproduce_progress_defaults_to_the_logger(caplog):
    from fdcontrol_railway import reproduce

    with caplog.at_level(logging.INFO, logger="fdcontrol_railway.reproduce"):
        reproduce._log_progress("    reading 1/12 literal: γ verified 0.2155 (3.0 s)")
    assert [r.name for r in caplog.records] == ["fdcontrol_railway.reproduce"]
    assert caplog.records[0].getMessage().startswith("    reading 1/12")
