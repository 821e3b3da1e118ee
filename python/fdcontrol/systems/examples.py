"""Small example plants for the documentation's examples and a first design.

:func:`mass_spring` is the plant of ``docs/own-plant.md``: a 1 kg mass on a spring (4 N/m)
and a damper (0.4 N s/m), a force ``u`` (N), a disturbance force ``d`` (N), position (m) and
velocity (m/s) sensors, the regulated outputs ``z = [position; 0.1 u]`` and a bias fault on
the position sensor.

:func:`held_first_order` is the sampled-data example of ``docs/reproduction.md``: a first-order
plant under a held static gain, whose sampled-data norm has the closed form
:func:`held_first_order_norm`.
"""

from __future__ import annotations

import numpy as np

from fdcontrol.runtime.observer import ObserverController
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


def held_first_order(a: float, b: float, kappa: float) -> tuple[Plant, ObserverController]:
    """``ẋ = −a x + b u + w`` (``a`` in 1/s), ``y = x``, the static controller
    ``u[k] = −κ y[k]`` held over the period, and ``z = u`` (the held control): no faults."""
    plant = Plant(
        A=[[-a]],
        B=[[b]],
        Bd=[[1.0]],
        Bf=np.zeros((1, 0)),
        C=[[1.0]],
        D=[[0.0]],
        Dd=[[0.0]],
        Cz=[[0.0]],
        Dz=[[1.0]],
        Dzd=[[0.0]],
    )
    static = ObserverController(
        a=-np.eye(1),
        b_u=np.zeros((1, 1)),
        b_y=np.zeros((1, 1)),
        c=np.zeros((1, 1)),
        d=np.array([[-kappa]]),
        c_r=np.zeros((0, 1)),
        d_ru=np.zeros((0, 1)),
        d_ry=np.zeros((0, 1)),
    )
    return plant, static


def held_first_order_norm(a: float, b: float, kappa: float, h: float) -> float:
    """The sampled-data norm of :func:`held_first_order` held over ``h`` s, in closed form.
    Lifted, ``x[k+1] = â x[k] + B̂ w`` with ``â = e^{−ah} − κ b (1 − e^{−ah})/a`` and
    ``‖B̂‖² = ∫_0^h e^{−2a(h−s)} ds = (1 − e^{−2ah})/(2a)``; the output ``z = −κ x[k]`` over
    the period has L2 norm ``κ √h |x[k]|``; so ``G(z) = −κ √h B̂ / (z − â)`` and its norm is
    ``κ √h ‖B̂‖ / (1 − |â|)`` (at ``z = sign â``)."""
    a_hat = np.exp(-a * h) - kappa * b * (1 - np.exp(-a * h)) / a
    b_norm = np.sqrt((1 - np.exp(-2 * a * h)) / (2 * a))
    return float(kappa * np.sqrt(h) * b_norm / (1 - abs(a_hat)))
