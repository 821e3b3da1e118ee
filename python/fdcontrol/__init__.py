"""fdcontrol: observer-based H∞ controllers that detect their own faults.

Design side (Python): plant models (:class:`Plant`), the synthesis of Li, Zolotas, Jaimoukha &
Grigoriadis (Lemma 3.1, :func:`synthesize`) and its independent certification
(:mod:`fdcontrol.analysis.certify`, :func:`hinf_norm`). Runtime (Rust, ``fdcontrol._core``):
discretisation and stepping of the controller and the residual evaluator.

Subpackages by job, imports running one way (lowest last): :mod:`fdcontrol.weighted` →
:mod:`fdcontrol.synthesis` → :mod:`fdcontrol.detection` → :mod:`fdcontrol.controller_file` →
:mod:`fdcontrol.analysis` → :mod:`fdcontrol.systems` → :mod:`fdcontrol.runtime` →
``fdcontrol._core``. The railway application is the package :mod:`fdcontrol_railway` beside
this one.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from fdcontrol import errors
from fdcontrol._core import __version__
from fdcontrol.analysis.norms import hinf_norm
from fdcontrol.controller_file import ControllerFile, load_controller, save_controller
from fdcontrol.runtime import Alarm, Cusum, CusumResult, DiscreteController, ObserverController
from fdcontrol.runtime.zoh import c2d_zoh
from fdcontrol.systems import (
    ClosedLoop,
    OpenLoopSimulation,
    Plant,
    Simulation,
    closed_loop,
    simulate,
    simulate_open_loop,
)

if TYPE_CHECKING:
    from fdcontrol.synthesis.design import Design
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.regions import PoleRegion
    from fdcontrol.synthesis.synthesize import synthesize
    from fdcontrol.tuning.tuner import tune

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
    "tune",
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
    "synthesize": "fdcontrol.synthesis.synthesize",
    "Design": "fdcontrol.synthesis.design",
    "SynthesisOptions": "fdcontrol.synthesis.options",
    "PoleRegion": "fdcontrol.synthesis.regions",
    "tune": "fdcontrol.tuning.tuner",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol' has no attribute {name!r}")
