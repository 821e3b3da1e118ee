"""Synthesis of the observer-controller (4): the problem, its transforms, the solvers.

- :mod:`~fdcontrol.synthesis.synthesize`: :func:`synthesize`, the whole pipeline;
- :mod:`~fdcontrol.synthesis.riccati`: Riccati γ-iteration (regular problems);
- :mod:`~fdcontrol.synthesis.lmi`: LMI (12) of Lemma 3.1 through cvxpy (the reference);
- :mod:`~fdcontrol.synthesis.conic`: LMI (12) built straight for Clarabel;
- :mod:`~fdcontrol.synthesis.recovery`: the recovery sequence of a failed solve;
- :mod:`~fdcontrol.synthesis.reconstruct`: the controller from the LMI variables, eq. (13);
- :mod:`~fdcontrol.synthesis.time_base`: discrete plants in delta and Tustin form.

The LMI modules import cvxpy (about a second); they load on first use.
"""

import importlib

__all__ = ["Design", "Diagnostics", "PoleRegion", "Problem", "SynthesisOptions", "synthesize"]

_LAZY = {
    "Design": "fdcontrol.synthesis.design",
    "Diagnostics": "fdcontrol.synthesis.design",
    "Problem": "fdcontrol.synthesis.problem",
    "SynthesisOptions": "fdcontrol.synthesis.options",
    "synthesize": "fdcontrol.synthesis.synthesize",
    "PoleRegion": "fdcontrol.synthesis.regions",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol.synthesis' has no attribute {name!r}")
