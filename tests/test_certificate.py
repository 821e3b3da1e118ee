"""The certificate: its stability margin, the norms' uncertainty in ``within``, and the norms
of the four blocks computed on one Schur form equal to those computed block by block."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fdcontrol.analysis.certify import (
    BLOCKS,
    CERTIFY_RTOL,
    CERTIFY_UNCERTAINTY,
    Certificate,
    certify,
)
from fdcontrol.analysis.norms import hinf_peak, stability_margin
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from random_systems import random_controller


def _certificate(**changes) -> Certificate:
    base = Certificate(
        stable=True,
        max_real_part=-1.0,
        poles=np.array([-1.0]),
        gamma_verified=1.0,
        peak_frequency=1.0,
        hinf_zd=1.0,
        hinf_zf=0.5,
        hinf_e=0.1,
        converged=True,
    )
    return dataclasses.replace(base, **changes)


def test_within_accounts_for_the_uncertainty():
    """``within(γ)``: ``γ_verified (1 + uncertainty) <= γ (1 + rtol)`` and the uncertainty
    itself at most :data:`CERTIFY_UNCERTAINTY`."""
    assert _certificate().within(1.0)
    edge = 1.0 + CERTIFY_RTOL
    assert _certificate(gamma_verified=edge / (1 + 1e-5) * (1 - 1e-12), uncertainty=1e-5).within(1)
    assert not _certificate(gamma_verified=edge / (1 + 1e-5) * (1 + 1e-9), uncertainty=1e-5).within(
        1
    )
    assert not _certificate(gamma_verified=0.5, uncertainty=2 * CERTIFY_UNCERTAINTY).within(1.0)
    assert not _certificate(gamma_verified=0.5, uncertainty=np.inf).within(1.0)
    assert not _certificate(stable=False).within(1.0)
    assert not _certificate(converged=False).within(1.0)


def _plant(slow_pole: float) -> Plant:
    """A 3-state plant whose first mode, at ``slow_pole``, no input reaches and no output
    sees: every closed loop keeps it."""
    A = np.diag([slow_pole, -2.0, -3.0])
    A[1, 2] = 1.0
    return Plant(
        A=A,
        B=np.array([[0.0], [1.0], [1.0]]),
        Bd=np.array([[0.0], [1.0], [0.5]]),
        C=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        Dd=np.array([[0.1], [0.2]]),
        Cz=np.array([[0.0, 1.0, 1.0]]),
        Dz=np.array([[1.0]]),
        Df=np.zeros((2, 0)),
    )


def _controller() -> ObserverController:
    return random_controller(5, (3, 1, 2, 0), a_scale=0.3, shift=4.0)


def test_a_pole_inside_the_stated_margin_is_not_certified_stable():
    """A pole at -1e-15 1/s (below the 2e-13 margin of this loop) is not stable, though its
    computed real part is negative (main certified it stable); one at -1e-6 is."""
    k = _controller()
    inside = certify(_plant(-1e-15), k)
    assert inside.max_real_part < 0
    assert inside.stability_margin == pytest.approx(
        stability_margin(closed_loop(_plant(-1e-15), k).A)
    )
    assert inside.stability_margin > 1e-15
    assert not inside.stable
    outside = certify(_plant(-1e-6), k)
    assert outside.stable
    assert np.isfinite(outside.gamma_verified)


def test_norms_on_one_schur_form_equal_block_by_block():
    plant, k = _plant(-0.5), _controller()
    cert = certify(plant, k)
    loop = closed_loop(plant, k)
    separate = [hinf_peak(*loop.block(o, i)) for o, i in BLOCKS]
    ours = [cert.gamma_verified, cert.hinf_zd, cert.hinf_zf, cert.hinf_e]
    assert ours == [r.norm for r in separate]
    assert cert.uncertainty == max(r.uncertainty for r in separate)
    assert cert.uncertainty < 1e-12
