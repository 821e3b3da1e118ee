"""Small example plants for the documentation's examples and a first design.

:func:`mass_spring` is the plant of ``docs/own-plant.md``: a 1 kg mass on a spring (4 N/m)
and a damper (0.4 N s/m), a force ``u`` (N), a disturbance force ``d`` (N), position (m) and
velocity (m/s) sensors, the regulated outputs ``z = [position; 0.1 u]`` and a bias fault on
the position sensor.
"""

from __future__ import annotations

import numpy as np

from fdcontrol.systems.plant import Plant


def mass_spring(dt: float | None = None) -> Plant:
    """The mass-spring plant (module docstring); ``dt`` (s) set: its zero-order-hold
    discretisation.

    Examples
    --------
    >>> from fdcontrol.systems.examples import mass_spring
    >>> mass_spring()
    Plant('mass on a spring', n=2, nu=1, nd=1, nf=1, ny=2, nz=2)
    >>> mass_spring(dt=1e-3).dt
    0.001
    """
    plant = Plant(
        A=[[0.0, 1.0], [-4.0, -0.4]],
        B=[[0.0], [1.0]],
        Bd=[[0.0], [1.0]],
        Bf=np.zeros((2, 0)),
        C=np.eye(2),
        Cz=[[1.0, 0.0], [0.0, 0.0]],
        Dz=[[0.0], [0.1]],
        name="mass on a spring",
        input_names=["u"],
        input_units=["N"],
        disturbance_names=["d"],
        disturbance_units=["N"],
        output_names=["position", "velocity"],
        output_units=["m", "m/s"],
    ).with_sensor_faults(["position"])
    return plant if dt is None else plant.discretize(dt)
