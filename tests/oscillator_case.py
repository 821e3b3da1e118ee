"""A small continuous plant shared by the discrete-time tests: a lightly damped oscillator
(ω = 2 rad/s) with a force input, a force disturbance and an actuator-side fault."""

from __future__ import annotations

import numpy as np

from fdcontrol.systems.plant import Plant


def oscillator(position_weight: float = 3.0, control_weight: float = 0.3, **names) -> Plant:
    """``x = [position, velocity]``, both measured; ``z = [position_weight · position,
    control_weight · u]``."""
    return Plant(
        [[0.0, 1.0], [-4.0, -0.4]],
        [[0.0], [1.0]],
        [[0.0], [1.0]],
        [[0.0], [0.5]],
        [[1.0, 0.0], [0.0, 1.0]],
        np.zeros((2, 1)),
        np.zeros((2, 1)),
        [[0.0], [0.0]],
        [[position_weight, 0.0], [0.0, 0.0]],
        [[0.0], [control_weight]],
        [[0.0], [0.0]],
        name="oscillator",
        **names,
    )
