"""fdcontrol: observer-based H∞ controllers that detect their own faults.

Design side (Python): plant models (:class:`Plant`, :mod:`fdcontrol.railway`), the LMI
synthesis of Li, Zolotas, Jaimoukha & Grigoriadis (Lemma 3.1, :func:`synthesize`) and its
independent certification (:mod:`fdcontrol.certify`, :func:`hinf_norm`). Runtime (Rust,
``fdcontrol._core``): discretisation and stepping of the controller and the residual evaluator.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from fdcontrol import errors
from fdcontrol._core import __version__, c2d_zoh
from fdcontrol.controller import ObserverController
from fdcontrol.norms import hinf_norm
from fdcontrol.plant import Plant
from fdcontrol.runtime import Alarm, Cusum, DiscreteController
from fdcontrol.simulation import simulate, simulate_open_loop

if TYPE_CHECKING:
    from fdcontrol.synthesis import Design, synthesize

__all__ = [
    "Alarm",
    "Cusum",
    "Design",
    "DiscreteController",
    "ObserverController",
    "Plant",
    "__version__",
    "c2d_zoh",
    "errors",
    "hinf_norm",
    "simulate",
    "simulate_open_loop",
    "synthesize",
]

# The synthesis pulls in cvxpy (about a second to import); load it on first use.
_LAZY = {"synthesize": "fdcontrol.synthesis", "Design": "fdcontrol.synthesis"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol' has no attribute {name!r}")
