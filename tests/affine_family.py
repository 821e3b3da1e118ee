"""A small family of plants affine in a parameter θ, for the multi-model and small-gain tests."""

from __future__ import annotations

import numpy as np

from fdcontrol.systems.plant import Plant


def member(theta: float, seed: int = 5, feedthrough: float = 0.0) -> Plant:
    """A stable random plant whose A, B, C depend affinely on θ (a 'mass' in three rows);
    with ``feedthrough`` the u → y feedthrough is ``feedthrough · θ`` times a random matrix."""
    g = np.random.default_rng(seed).standard_normal
    a, b, c = g((4, 4)) - 3.0 * np.eye(4), g((4, 2)), g((3, 4))
    c[0] = c[0] + 0.5 * theta * a[0]
    scale = 1.0 + 0.3 * theta
    a[:2] *= scale
    b[:2] *= scale
    matrices = dict(
        A=a,
        B=b,
        Bd=g((4, 2)),
        Bf=g((4, 1)),
        C=c,
        Dd=g((3, 2)),
        Df=g((3, 1)),
        Cz=g((2, 4)),
        Dz=g((2, 2)),
    )
    if feedthrough:
        matrices["D"] = feedthrough * theta * g((3, 2))
    return Plant(**matrices, name=f"member {theta:g}")
