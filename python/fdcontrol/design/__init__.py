"""Design of the observer-controller (4): LMI (12), reconstruction (13), certification, rules.

- :mod:`~fdcontrol.design.lmi`: LMI (12) of Lemma 3.1, with pole regions;
- :mod:`~fdcontrol.design.reconstruct`: the controller from the LMI variables, eq. (13);
- :mod:`~fdcontrol.design.synthesis`: :func:`synthesize`, the whole pipeline;
- :mod:`~fdcontrol.design.certify`: independent certificate of a closed loop;
- :mod:`~fdcontrol.design.detection`: CUSUM design rules (ARL, thresholds);
- :mod:`~fdcontrol.design.structure`: can a sensor set detect and isolate its faults at all;
- :mod:`~fdcontrol.design.sweep`: grids of independent tasks on Dask, resumable
  (:func:`~fdcontrol.design.sweep.run_sweep`, ``docs/study.md``);
- :mod:`~fdcontrol.design.weights`, :mod:`~fdcontrol.design.weighted`,
  :mod:`~fdcontrol.design.weighted_design`: frequency weights, the weighted generalized plant
  and its synthesis (:func:`synthesize_weighted`);
- :mod:`~fdcontrol.design.multimodel`: one controller for several weighted plants, minimising
  the worst vertex norm (:func:`~fdcontrol.design.multimodel.synthesize_multimodel`);
  :mod:`~fdcontrol.design.small_gain`: the small-gain segment design.

The LMI modules import cvxpy (about a second); they load on first use.
"""

import importlib

from fdcontrol.design.certify import Certificate, certify
from fdcontrol.design.detection import arl0_two_sided, correlation_time, threshold_for_arl0

__all__ = [
    "Certificate",
    "Design",
    "PoleRegion",
    "SynthesisOptions",
    "Weight",
    "arl0_two_sided",
    "certify",
    "correlation_time",
    "makeweight",
    "synthesize",
    "synthesize_multimodel",
    "synthesize_weighted",
    "threshold_for_arl0",
    "weighted_plant",
]

_LAZY = {
    "Design": "fdcontrol.design.synthesis",
    "SynthesisOptions": "fdcontrol.design.synthesis",
    "synthesize": "fdcontrol.design.synthesis",
    "PoleRegion": "fdcontrol.design.lmi",
    "Weight": "fdcontrol.design.weights",
    "makeweight": "fdcontrol.design.weights",
    "weighted_plant": "fdcontrol.design.weighted",
    "synthesize_weighted": "fdcontrol.design.weighted_design",
    "synthesize_multimodel": "fdcontrol.design.multimodel",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol.design' has no attribute {name!r}")
