"""pytest setup: the tests run against the installed fdcontrol, never the source tree."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from hypothesis import settings

import fdcontrol

# CI runs a fixed set of examples (reproducible landings); elsewhere hypothesis explores.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("FDCONTROL_CI") == "1":
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parent.parent
SOURCE_TREE = ROOT / "python"


def pytest_report_header(config):
    return f"fdcontrol {fdcontrol.__version__} from {Path(fdcontrol.__file__).parent}"


def pytest_sessionstart(session):
    """With FDCONTROL_REQUIRE_INSTALLED=1 (set by .ci/run), refuse to test the source tree."""
    location = Path(fdcontrol.__file__).resolve()
    if os.environ.get("FDCONTROL_REQUIRE_INSTALLED") == "1" and SOURCE_TREE in location.parents:
        raise RuntimeError(
            f"fdcontrol was imported from the source tree ({location}), not installed"
        )


@pytest.fixture(scope="session")
def replay_binary() -> Path:
    """The debug build of fdcontrol-replay, built now (a no-op when up to date).

    Tests that need the binary never skip silently: without cargo and without a build they fail.
    """
    binary = ROOT / "target" / "debug" / "fdcontrol-replay"
    if shutil.which("cargo"):
        subprocess.run(["cargo", "build", "--quiet", "-p", "fdcontrol-cli"], cwd=ROOT, check=True)
    if not binary.exists():
        pytest.fail(f"{binary} is missing and cargo is not available to build it")
    return binary
