"""Systems: the plant (1)-(3), fault signals, the closed loop (5)/(9), simulation, interop.

- :mod:`~fdcontrol.systems.plant`: the generic plant of eqs. (1)-(3) (:class:`Plant`);
- :mod:`~fdcontrol.systems.faults`: fault signals ``f(t)``;
- :mod:`~fdcontrol.systems.closed_loop`: the closed loop (5) and ``T_inf`` (9);
- :mod:`~fdcontrol.systems.simulation`: closed- and open-loop simulation through the Rust
  runtime;
- :mod:`~fdcontrol.systems.pade`: Padé models of a pure delay;
- :mod:`~fdcontrol.systems.interop`: the plant and the closed loop as named state-space
  systems (python-control, ``scipy.signal``, MATLAB).
"""

from fdcontrol.systems.closed_loop import ClosedLoop, LoopSignals, closed_loop, loop_signals
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import (
    OpenLoopSimulation,
    Simulation,
    simulate,
    simulate_open_loop,
    time_rms,
)

__all__ = [
    "ClosedLoop",
    "LoopSignals",
    "OpenLoopSimulation",
    "Plant",
    "Simulation",
    "closed_loop",
    "loop_signals",
    "simulate",
    "simulate_open_loop",
    "time_rms",
]
