"""A module of fdcontrol as it is at another git revision, imported beside the installed one.

The benchmarks of the norms compare today's code with main's in the same process. Instead of
a vendored copy, :func:`module_at` reads the file from git (``git show REV:path``) into a
temporary folder and imports it under a private name; it imports the rest of fdcontrol from
the installed package, so it suits modules whose dependencies have not changed (for
``analysis/norms.py``: ``fdcontrol._arrays`` and ``fdcontrol.errors``).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parent.parent
#: The main branch before the norms work (issues 27.4 and 28.3): the default baseline.
BASELINE_REV = "2eb3a2f"


def module_at(path: str, rev: str = BASELINE_REV, name: str | None = None) -> ModuleType:
    """The module ``path`` (relative to the repository, e.g.
    ``"python/fdcontrol/analysis/norms.py"``) at revision ``rev``, imported as ``name``
    (default ``baseline_<stem>``).

    Raises
    ------
    RuntimeError
        ``git show`` failed (not a git checkout, or no such revision or file).
    """
    name = name or f"baseline_{Path(path).stem}"
    try:
        command = ["git", "-C", str(ROOT), "show", f"{rev}:{path}"]
        text = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        raise RuntimeError(f"cannot read {path} at {rev} from git: {detail.strip()}") from exc
    folder = Path(tempfile.mkdtemp(prefix="fdcontrol-baseline-"))
    file = folder / f"{name}.py"
    file.write_text(text)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module
