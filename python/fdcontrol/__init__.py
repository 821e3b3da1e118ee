"""fdcontrol: observer-based H∞ controllers that detect their own faults.

Design side (Python): plant models (:class:`Plant`, :mod:`fdcontrol.paper.railway`), the LMI
synthesis of Li, Zolotas, Jaimoukha & Grigoriadis (Lemma 3.1, :func:`synthesize`) and its
independent certification (:mod:`fdcontrol.design.certify`, :func:`hinf_norm`). Runtime (Rust,
``fdcontrol._core``): discretisation and stepping of the controller and the residual evaluator.

Subpackages by job, imports running one way (paper → design → model → runtime → ``_core``):
:mod:`fdcontrol.paper`, :mod:`fdcontrol.design`, :mod:`fdcontrol.model`,
:mod:`fdcontrol.runtime`; with :mod:`fdcontrol.controller_file`, :mod:`fdcontrol.errors` and
:mod:`fdcontrol.cli` at the top.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from fdcontrol import errors
from fdcontrol._core import __version__, c2d_zoh
from fdcontrol.controller_file import ControllerFile, load_controller, save_controller
from fdcontrol.model import (
    ClosedLoop,
    OpenLoopSimulation,
    Plant,
    Simulation,
    closed_loop,
    hinf_norm,
    simulate,
    simulate_open_loop,
)
from fdcontrol.runtime import Alarm, Cusum, CusumResult, DiscreteController, ObserverController

if TYPE_CHECKING:
    from fdcontrol.design.lmi import PoleRegion
    from fdcontrol.design.synthesis import Design, SynthesisOptions, synthesize

__all__ = [  # noqa: RUF022 (grouped by job, not sorted)
    # modelling and analysis
    "ClosedLoop",
    "OpenLoopSimulation",
    "Plant",
    "Simulation",
    "closed_loop",
    "hinf_norm",
    "simulate",
    "simulate_open_loop",
    # design
    "Design",
    "PoleRegion",
    "SynthesisOptions",
    "synthesize",
    # runtime
    "Alarm",
    "Cusum",
    "CusumResult",
    "DiscreteController",
    "ObserverController",
    "c2d_zoh",
    # the controller file
    "ControllerFile",
    "load_controller",
    "save_controller",
    # errors and version
    "__version__",
    "errors",
]

# The synthesis pulls in cvxpy (about a second to import); load it on first use.
_LAZY = {
    "synthesize": "fdcontrol.design.synthesis",
    "Design": "fdcontrol.design.synthesis",
    "SynthesisOptions": "fdcontrol.design.synthesis",
    "PoleRegion": "fdcontrol.design.lmi",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol' has no attribute {name!r}")
