"""fdcontrol: observer-based H∞ controllers that detect their own faults.

Design side (Python): plant models, the LMI synthesis of Li, Zolotas, Jaimoukha &
Grigoriadis (Lemma 3.1), and independent certification. Runtime (Rust, ``fdcontrol._core``):
discretisation and stepping of the controller and the residual evaluator.
"""

from __future__ import annotations

from fdcontrol import errors
from fdcontrol._core import __version__, c2d_zoh

__all__ = ["__version__", "c2d_zoh", "errors"]
