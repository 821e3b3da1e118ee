"""Analysis of a loop: H∞ norms (continuous, discrete, sampled-data, with a delay), the
sampled loop the runtime executes, ride comfort, and the independent certificate.

- :mod:`~fdcontrol.analysis.norms`: continuous H∞ norms and frequency responses;
- :mod:`~fdcontrol.analysis.schur_form`: frequency responses on one Schur form, and their
  accurate values by iterative refinement;
- :mod:`~fdcontrol.analysis.discrete_norms`: the discrete-time H∞ norm;
- :mod:`~fdcontrol.analysis.sampled_loop`: the sampled-data loop that the runtime executes;
- :mod:`~fdcontrol.analysis.sampled_data`: the sampled-data norm of the loop that runs
  (certified bounds by :mod:`~fdcontrol.analysis.sampled_lifting`, and fast sampling);
- :mod:`~fdcontrol.analysis.delayed_norm`: the norm with the front-rear track delay;
- :mod:`~fdcontrol.analysis.comfort`: the ISO 2631-1 weighting Wk and weighted RMS values;
- :mod:`~fdcontrol.analysis.certify`: the independent certificate of a closed loop.
"""

from fdcontrol.analysis.certify import Certificate, certify
from fdcontrol.analysis.discrete_norms import (
    bilinear_to_continuous,
    dfreqresp,
    dhinf_norm,
    dhinf_peak,
    is_schur_stable,
)
from fdcontrol.analysis.norms import (
    HinfResult,
    freqresp,
    hinf_norm,
    hinf_peak,
    hinf_peaks,
    is_stable,
    stability_margin,
)
from fdcontrol.analysis.sampled_data import (
    FastSamplingNorm,
    SampledDataNorm,
    fast_sampling_norm,
    sampled_data_convergence,
    sampled_data_norm,
)
from fdcontrol.analysis.sampled_loop import (
    SAMPLES_RULE,
    choose_sample_time,
    discrete_controller,
    sampled_loop_matrix,
    spectral_radius,
)

__all__ = [
    "SAMPLES_RULE",
    "Certificate",
    "FastSamplingNorm",
    "HinfResult",
    "SampledDataNorm",
    "bilinear_to_continuous",
    "certify",
    "choose_sample_time",
    "dfreqresp",
    "dhinf_norm",
    "dhinf_peak",
    "discrete_controller",
    "fast_sampling_norm",
    "freqresp",
    "hinf_norm",
    "hinf_peak",
    "hinf_peaks",
    "is_schur_stable",
    "is_stable",
    "sampled_data_convergence",
    "sampled_data_norm",
    "sampled_loop_matrix",
    "spectral_radius",
    "stability_margin",
]
