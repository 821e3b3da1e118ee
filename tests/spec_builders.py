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
