"""pytest setup: the tests run against the installed fdcontrol, never the source tree."""

from __future__ import annotations

import os
from pathlib import Path

import fdcontrol

SOURCE_TREE = Path(__file__).resolve().parent.parent / "python"


def pytest_report_header(config):
    return f"fdcontrol {fdcontrol.__version__} from {Path(fdcontrol.__file__).parent}"


def pytest_sessionstart(session):
    """With FDCONTROL_REQUIRE_INSTALLED=1 (set by .ci/run), refuse to test the source tree."""
    location = Path(fdcontrol.__file__).resolve()
    if os.environ.get("FDCONTROL_REQUIRE_INSTALLED") == "1" and SOURCE_TREE in location.parents:
        raise RuntimeError(
            f"fdcontrol was imported from the source tree ({location}), not installed"
        )
