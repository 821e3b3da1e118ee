"""The golden files of the replay's Python-equality test (``crates/fdcontrol-cli/tests/golden``,
read by ``cargo test`` without Python) are still what their generator writes: the sensor CSV
byte for byte, the controller files and the expected outputs to 1e-12, so that the goldens
cannot go stale against fdcontrol's ``save_controller`` and the reference recursion."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CLI = ROOT / "crates" / "fdcontrol-cli" / "tests"
GOLDEN = CLI / "golden"
SCRIPT = CLI / "support" / "reference.py"

#: Largest difference accepted between a regenerated number and the committed one, relative to
#: the largest magnitude of its matrix or column (the linear algebra may round differently on
#: another machine; the replay test's own tolerance is the same).
TOLERANCE = 1e-12


def _close(got: np.ndarray, want: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
    return got.shape == want.shape and bool(np.all(np.abs(got - want) <= TOLERANCE * scale))


def _matrices(doc: dict) -> dict[str, np.ndarray]:
    """Every matrix of a controller file by its path, e.g. ``discrete.a``."""
    found = {}
    for form in ("continuous", "discrete"):
        for key, value in (doc.get(form) or {}).items():
            if isinstance(value, dict) and "shape" in value:
                found[f"{form}.{key}"] = np.array(value["data"], float).reshape(value["shape"])
    return found


def _table(path: Path) -> tuple[list[str], np.ndarray]:
    header, *rows = path.read_text().splitlines()
    return header.split(","), np.array([[float(v) for v in r.split(",")] for r in rows])


def test_the_goldens_are_what_the_reference_script_writes(tmp_path):
    subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], check=True, timeout=300)
    names = sorted(p.name for p in GOLDEN.iterdir())
    assert names == sorted(p.name for p in tmp_path.iterdir())
    assert (tmp_path / "input.csv").read_bytes() == (GOLDEN / "input.csv").read_bytes()
    for name in names:
        if name.endswith(".json"):
            got, want = (json.loads((d / name).read_text()) for d in (tmp_path, GOLDEN))
            for doc in (got, want):
                doc.pop("provenance")  # the writer's version and the time of writing
            got_m, want_m = _matrices(got), _matrices(want)
            assert got_m.keys() == want_m.keys() and got_m, name
            for key in want_m:
                assert _close(got_m[key], want_m[key]), f"{name}: {key}"
            strip = ("continuous", "discrete")
            rest = [{k: v for k, v in d.items() if k not in strip} for d in (got, want)]
            assert rest[0] == rest[1], name
            assert (got.get("discrete") or {}).get("dt") == (want.get("discrete") or {}).get("dt")
        elif name.startswith("expected_"):
            (got_h, got_v), (want_h, want_v) = _table(tmp_path / name), _table(GOLDEN / name)
            assert got_h == want_h, name
            for j, column in enumerate(want_h):
                assert _close(got_v[:, j], want_v[:, j]), f"{name}: column {column}"
            assert want_v[:, want_h.index("alarm")].sum() > 0, "the data should raise alarms"


def test_the_comparison_sees_a_changed_golden(tmp_path):
    """The check is not vacuous: one number off by 1e-9 (relative) is seen."""
    _, want = _table(GOLDEN / "expected_zoh.csv")
    changed = want.copy()
    changed[500, 3] *= 1 + 1e-9
    assert _close(want[:, 3], want[:, 3])
    assert not _close(changed[:, 3], want[:, 3])
