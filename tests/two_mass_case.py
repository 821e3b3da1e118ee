"""Two masses joined by a spring and a damper (issue 30, item 2): a force ``u`` on mass 1, a
force disturbance on mass 2 and noise on the velocity sensor; a bias fault on the only
absolute-position sensor. Certified (γ ≈ 1.42), yet no residual sees the bias at DC: an
offset of both masses reads exactly like it."""

from __future__ import annotations

import numpy as np

from fdcontrol.systems.plant import Plant


def two_mass(second_position_sensor: bool = False) -> Plant:
    """``x = [x1, x2, v1, v2]`` (m, m/s), spring 1 N/m, damper 0.2 N s/m, unit masses;
    ``y = [x1, v2]`` (with ``second_position_sensor``, ``[x1, v2, x2]``); the fault is a bias
    on ``x1``; ``z = [x2, 0.1 u]``; ``d = [force on mass 2, noise on v2]``."""
    k, c = 1.0, 0.2
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-k, k, -c, c], [k, -k, c, -c]], dtype=float)
    rows = [[1, 0, 0, 0], [0, 0, 0, 1]] + ([[0, 1, 0, 0]] if second_position_sensor else [])
    ny = len(rows)
    dd = np.zeros((ny, 2))
    dd[1, 1] = 0.1
    df = np.zeros((ny, 1))
    df[0, 0] = 1.0
    return Plant(
        A=a,
        B=[[0.0], [0.0], [1.0], [0.0]],
        Bd=[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]],
        C=np.array(rows, dtype=float),
        Dd=dd,
        Df=df,
        Cz=[[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]],
        Dz=[[0.0], [0.1]],
        name="two-mass",
        fault_names=("bias_x1",),
        output_names=("x1", "v2", "x2")[:ny],
        disturbance_names=("force2", "noise_v2"),
    )
