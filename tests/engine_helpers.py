"""Problems for the engine's tests: a plant's blocks as a Problem, and the solver's problem.

:func:`problem_of` builds the problem (9) of a plant with ``D = 0`` from its blocks (what the
tests of the LMI formulations and the Riccati path feed them); :func:`solver_problem` is the
problem :func:`fdcontrol.synthesis.synthesize.synthesize` hands its solver for a plant and
settings, with the chain of transforms that made it.
"""

from __future__ import annotations

import numpy as np

from fdcontrol.synthesis.options import check
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.synthesize import base_chain
from fdcontrol.synthesis.transforms import Chain
from fdcontrol.systems.plant import Plant


def problem_of(*, A, B, Bd, Bf, C, Dd, Df, Cz, Dz, Dzd, dzf=None, dt=None) -> Problem:
    """The problem (9) of the plant with these blocks and ``D = 0``; ``dt`` set: discrete."""
    plant = Plant(
        A=A,
        B=B,
        Bd=Bd,
        Bf=Bf,
        C=C,
        D=np.zeros((np.shape(C)[0], np.shape(B)[1])),
        Dd=Dd,
        Df=Df,
        Cz=Cz,
        Dz=Dz,
        Dzd=Dzd,
        dt=dt,
    )
    return Problem.from_plant(plant, dzf=None if dzf is None else np.asarray(dzf, dtype=float))


def plant_of(p: Problem) -> Plant:
    """A continuous problem of the form (9) with ``D22 = 0`` as a :class:`Plant` (``D = 0``),
    for the closed-loop code; its ``f → z`` feedthrough must be zero (eq. (2))."""
    assert p.observer_structure() is None and not np.any(p.dzf) and not np.any(p.D22)
    return Plant(
        A=p.A,
        B=p.B,
        Bd=p.Bd,
        Bf=p.Bf,
        C=p.C,
        D=np.zeros((p.C.shape[0], p.nu)),
        Dd=p.Dd,
        Df=p.Df,
        Cz=p.Cz,
        Dz=p.Dz,
        Dzd=p.Dzd,
    )


def solver_problem(plant, **settings) -> tuple[Chain, Problem]:
    """``(chain, problem)``: the transforms :func:`synthesize` applies to ``plant`` with these
    settings (before the LMI path's rebalancing) and the problem they give."""
    options = check(plant, **settings)
    chain = base_chain(Problem.from_plant(plant), options)
    return chain, chain.forward(Problem.from_plant(plant))
