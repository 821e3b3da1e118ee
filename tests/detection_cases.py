"""A quick detection controller for the railway plant in tests: a steady-state Kalman
observer of the passive vehicle (``u = 0``) whose residuals are the deflection sensors'
output errors, ``r = y[2:4] − C[2:4] x̂`` (the shipped design takes a minute to make)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from fdcontrol.runtime import DiscreteController


def observer_controller(plant, dt: float, rows=(2, 3)) -> DiscreteController:
    """The observer of the module docstring at ``dt`` for a plant with white inputs of unit
    density (sensor noise included, so that ``R`` is positive definite)."""
    p = plant.discretize(dt)
    q = 1.0 / (2.0 * dt)
    big_q, big_r, big_s = q * p.Bd @ p.Bd.T, q * p.Dd @ p.Dd.T, q * p.Bd @ p.Dd.T
    cov = scipy.linalg.solve_discrete_are(p.A.T, p.C.T, big_q, big_r, s=big_s)
    gain = np.linalg.solve(p.C @ cov @ p.C.T + big_r, (p.A @ cov @ p.C.T + big_s).T).T
    rows = list(rows)
    return DiscreteController(
        a=p.A - gain @ p.C,
        b_u=p.B - gain @ p.D,
        b_y=gain,
        c=np.zeros((p.nu, p.n)),
        d=np.zeros((p.nu, p.ny)),
        c_r=-p.C[rows],
        d_ru=-p.D[rows],
        d_ry=np.eye(p.ny)[rows],
        dt=dt,
    )
