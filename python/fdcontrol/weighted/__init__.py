"""Weighted designs: frequency weights, the weighted generalized plant, its synthesis, and
one controller for several plants (multi-model, small-gain segment).

- :mod:`~fdcontrol.weighted.weights`: ``makeweight`` and other frequency weights;
- :mod:`~fdcontrol.weighted.plant`: the weighted generalized plant (:func:`weighted_plant`);
- :mod:`~fdcontrol.weighted.design`: its synthesis and certificate (:func:`synthesize_weighted`);
- :mod:`~fdcontrol.weighted.multimodel`: one controller minimising the worst vertex norm;
- :mod:`~fdcontrol.weighted.small_gain`: the small-gain segment design.
"""

import importlib

__all__ = [
    "Weight",
    "makeweight",
    "synthesize_multimodel",
    "synthesize_weighted",
    "weighted_plant",
]

_LAZY = {
    "Weight": "fdcontrol.weighted.weights",
    "makeweight": "fdcontrol.weighted.weights",
    "weighted_plant": "fdcontrol.weighted.plant",
    "synthesize_weighted": "fdcontrol.weighted.design",
    "synthesize_multimodel": "fdcontrol.weighted.multimodel",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fdcontrol.weighted' has no attribute {name!r}")
