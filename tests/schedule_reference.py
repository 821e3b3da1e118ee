"""An independent reference of the scheduled controller: the hat weights by ``np.interp`` of
the unit vectors (clamped at the ends), the matrices mixed in numpy, eq. (4) stepped row by
row. Shared by the runtime, file and replay tests."""

from __future__ import annotations

import numpy as np

from fdcontrol.runtime import DiscreteController, ScheduledDiscreteController
from random_systems import random_controller

NAMES = ("a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry")


def weights(breakpoints, theta: float) -> np.ndarray:
    """``φ_j(θ)``: piecewise linear, 1 at breakpoint ``j``, clamped outside the range."""
    b = np.asarray(breakpoints, dtype=float)
    return np.array([np.interp(theta, b, np.eye(b.size)[j]) for j in range(b.size)])


def step_reference(matrices: list[dict], breakpoints, y: np.ndarray, theta: np.ndarray, u_in=None):
    """``(u, r)`` of eq. (4) with the matrices interpolated at each ``θ[k]``, state from 0;
    with ``u_in`` (``(N, nu)``) open loop: ``u_in`` drives the observer and the residual, ``u``
    is the controller's own."""
    n = matrices[0]["a"].shape[0]
    x = np.zeros(n)
    us, rs = [], []
    applied = [None] * len(y) if u_in is None else np.asarray(u_in)
    for yk, uk, th in zip(np.asarray(y), applied, np.asarray(theta), strict=True):
        phi = weights(breakpoints, th)
        m = {name: sum(p * k[name] for p, k in zip(phi, matrices, strict=True)) for name in NAMES}
        u = m["c"] @ x + m["d"] @ yk
        drive = u if uk is None else uk
        r = m["c_r"] @ x + m["d_ru"] @ drive + m["d_ry"] @ yk
        x = m["a"] @ x + m["b_u"] @ drive + m["b_y"] @ yk
        us.append(u)
        rs.append(r)
    return np.array(us), np.array(rs)


def scheduled(
    breakpoints, dims=(3, 1, 2, 1), dt: float = 0.01, seed: int = 0, **names
) -> ScheduledDiscreteController:
    """A schedule of stable random discrete controllers (ZOH at ``dt``), one per breakpoint."""
    controllers: list[DiscreteController] = [
        random_controller(seed + j, dims, a_scale=0.3, shift=1.0).discretize(dt)
        for j in range(len(breakpoints))
    ]
    return ScheduledDiscreteController(breakpoints, controllers, **names)
