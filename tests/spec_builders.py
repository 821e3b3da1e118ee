"""Plant builders that the spec tests name as ``"spec_builders:..."`` (``tests`` is on
pytest's import path, and so on the tuning worker processes')."""

from __future__ import annotations

import numpy as np

from fdcontrol.systems.examples import mass_spring
from fdcontrol.systems.plant import Plant


def spring(stiffness: float = 4.0) -> Plant:
    """:func:`~fdcontrol.systems.examples.mass_spring` with spring constant ``stiffness``."""
    p = mass_spring()
    a = np.array(p.A, dtype=float)
    a[1, 0] = -stiffness
    return p.replace(A=a, name=f"spring {stiffness:g}")


def noisy_spring(stiffness: float = 4.0) -> Plant:
    """:func:`spring`, printing to standard output and to its file descriptor as it builds."""
    import os
    import sys

    print(f"building spring {stiffness}")
    sys.stdout.flush()
    os.write(1, b"a native library's line\n")
    return spring(stiffness)


def sleepy_spring(stiffness: float = 4.0, ready: str = "") -> Plant:
    """:func:`spring` after an hour's sleep (a hung builder); first writes its process id to
    the file ``ready`` (when given)."""
    import os
    import time

    if ready:
        with open(ready, "w") as out:
            out.write(str(os.getpid()))
    time.sleep(3600.0)
    return spring(stiffness)


def broken_spring(stiffness: float = 4.0) -> Plant:
    """A builder that fails, two calls deep."""
    return _break(stiffness)


def _break(stiffness: float) -> Plant:
    raise RuntimeError(f"the spring broke at stiffness {stiffness:g}")
