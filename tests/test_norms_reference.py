"""The continuous H∞ norm against outside references: SLICOT AB13DD on 200 random systems
with damping down to 1e-5, exact modal forms of sharp peaks in non-normal realisations, and
AB13DD on the certificates of COMPleib designs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from fdcontrol import synthesize
from fdcontrol.analysis.certify import BLOCKS, certify
from fdcontrol.analysis.norms import hinf_norm, hinf_peak
from fdcontrol.systems.closed_loop import closed_loop
from reference_hinf import modal_system, sharp_peak_system, sweep_peak

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import compleib

#: Damping classes of the random systems' lightly damped pairs (40 systems each).
DAMPING_CLASSES = [(1e-1, 1.0), (1e-2, 1e-1), (1e-3, 1e-2), (1e-4, 1e-3), (1e-5, 1e-4)]


def ab13dd(A, B, C, D) -> float:
    """SLICOT AB13DD's L∞ norm (the H∞ norm for a stable ``A``), tolerance 1e-10."""
    slycot = pytest.importorskip("slycot")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    gpeak, _ = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D, 1e-10)
    return float(gpeak)


@pytest.mark.parametrize("zeta", DAMPING_CLASSES, ids=lambda z: f"zeta{z[0]:g}")
def test_matches_ab13dd_on_random_systems_by_damping(zeta):
    """40 random systems per damping class (200 in all), 2-12 states, 1-3 inputs and
    outputs, with and without feedthrough: the norm agrees with AB13DD to 1e-6."""
    pytest.importorskip("slycot")
    rng = np.random.default_rng(round(-np.log10(zeta[0])))
    worst = 0.0
    for _ in range(40):
        n, m, p = rng.integers(2, 13), rng.integers(1, 4), rng.integers(1, 4)
        A, B, C, D = modal_system(rng, n, m, p, zeta, feedthrough=bool(rng.random() < 0.6))
        ours = hinf_norm(A, B, C, D)
        worst = max(worst, abs(ours / ab13dd(A, B, C, D) - 1))
    assert worst <= 1e-6


@pytest.mark.parametrize(("fast", "coupling"), [(10, 2), (12, 2), (14, 2), (12, 4), (14, 4)])
def test_sharp_peak_of_a_non_normal_realisation_matches_its_modal_form(fast, coupling):
    """A damping of 1.5e-5 at 0.0156 rad/s beside poles at -2^fast, coupled non-normally:
    double-precision evaluations of ``G(jω)`` from ``A`` are off by more than 1e-6 at the
    peak (the result's ``uncertainty``; main's norm was off by 2e-6 to 3e-4 here, AB13DD by
    5e-6 to 3e-3). The norm, whose peak is evaluated by iterative refinement, equals that of
    the exact modal form to 1e-9."""
    system, modal = sharp_peak_system(fast, coupling)
    reference = hinf_peak(*modal)
    omega = reference.frequency * (1 + np.linspace(-1e-6, 1e-6, 2001))
    assert sweep_peak(*modal, omega) == pytest.approx(reference.norm, rel=1e-8)
    ours = hinf_peak(*system)
    assert ours.uncertainty > 1e-6
    assert ours.norm == pytest.approx(reference.norm, rel=1e-9)


@pytest.mark.parametrize("coupling", [16, 64])
def test_a_realisation_beyond_double_precision_is_reported(coupling):
    """Couplings of 16 and 64 with poles at -4096: plain evaluations at the peak are off by
    tens of percent, and the result says so (``uncertainty`` above 0.1), so that no
    certificate rests on it; the modal form of the same ``G`` is accurate."""
    system, modal = sharp_peak_system(12, coupling)
    assert hinf_peak(*system).uncertainty > 0.1
    assert hinf_peak(*modal).uncertainty < 1e-12


#: COMPleib problems whose default design takes well under a second (the benchmark
#: ``bench_norms_reference.py`` checks all of them).
FAST_COMPLEIB = ("DIS2", "AC4", "DIS5", "REA2")


@pytest.mark.parametrize("name", FAST_COMPLEIB)
def test_compleib_certificates_match_ab13dd(name):
    """Each norm of the certificate of fdcontrol's design agrees with AB13DD on the same
    closed-loop block to 1e-6 (blocks without inputs or outputs have norm 0)."""
    pytest.importorskip("slycot")
    plant = compleib.load_plant(name)
    design = synthesize(plant)
    cert = certify(plant, design.controller)
    loop = closed_loop(plant, design.controller)
    norms = [cert.gamma_verified, cert.hinf_zd, cert.hinf_zf, cert.hinf_e]
    for (outputs, inputs), norm in zip(BLOCKS, norms, strict=True):
        A, B, C, D = loop.block(outputs, inputs)
        if B.shape[1] == 0 or C.shape[0] == 0:
            assert norm == 0.0
            continue
        assert norm == pytest.approx(ab13dd(A, B, C, D), rel=1e-6)
