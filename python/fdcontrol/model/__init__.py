"""Models and analysis of the plant (1)-(3) and its loop with the controller (4).

- :mod:`~fdcontrol.model.plant`: the generic plant of eqs. (1)-(3);
- :mod:`~fdcontrol.model.faults`: fault signals ``f(t)``;
- :mod:`~fdcontrol.model.closed_loop`: the closed loop (5) and ``T_inf`` (9);
- :mod:`~fdcontrol.model.sampled`: the sampled-data loop that the runtime executes;
- :mod:`~fdcontrol.model.norms`: H∞ norms and frequency responses;
- :mod:`~fdcontrol.model.discrete_norms`: the discrete-time H∞ norm;
- :mod:`~fdcontrol.model.lifting`: the sampled-data norm of the loop that runs (fast sampling);
- :mod:`~fdcontrol.model.simulation`: closed- and open-loop simulation through the Rust runtime.
"""

from fdcontrol.model.closed_loop import ClosedLoop, LoopSignals, closed_loop, loop_signals
from fdcontrol.model.discrete_norms import (
    bilinear_to_continuous,
    dfreqresp,
    dhinf_norm,
    dhinf_peak,
    is_schur_stable,
)
from fdcontrol.model.lifting import SampledDataNorm, sampled_data_convergence, sampled_data_norm
from fdcontrol.model.norms import HinfResult, freqresp, hinf_norm, hinf_peak, is_stable
from fdcontrol.model.plant import Plant
from fdcontrol.model.sampled import (
    SAMPLES_RULE,
    choose_sample_time,
    discrete_controller,
    sampled_loop_matrix,
    spectral_radius,
)
from fdcontrol.model.simulation import (
    OpenLoopSimulation,
    Simulation,
    simulate,
    simulate_open_loop,
    time_rms,
)

__all__ = [
    "SAMPLES_RULE",
    "ClosedLoop",
    "HinfResult",
    "LoopSignals",
    "OpenLoopSimulation",
    "Plant",
    "SampledDataNorm",
    "Simulation",
    "bilinear_to_continuous",
    "choose_sample_time",
    "closed_loop",
    "dfreqresp",
    "dhinf_norm",
    "dhinf_peak",
    "discrete_controller",
    "freqresp",
    "hinf_norm",
    "hinf_peak",
    "is_schur_stable",
    "is_stable",
    "loop_signals",
    "sampled_data_convergence",
    "sampled_data_norm",
    "sampled_loop_matrix",
    "simulate",
    "simulate_open_loop",
    "spectral_radius",
    "time_rms",
]
