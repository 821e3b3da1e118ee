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
