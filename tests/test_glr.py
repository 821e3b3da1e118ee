"""The windowed GLR (fdcontrol.detection.glr) against a direct evaluation of (G1)."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.detection.glr import GlrChannel, glr_alarms, glr_statistics, prefix_maxima
from fdcontrol.errors import ParameterError, ShapeError


def _direct(rho, eps, start=0):
    """(G1) by its definition: every onset of the window, sums written out."""
    rho, out = np.asarray(rho), np.full(len(eps), -np.inf)
    for k in range(start, len(eps)):
        for m in range(1, min(len(rho), k - start + 1) + 1):
            theta = k - m + 1
            c = sum(rho[j] * eps[theta + j] for j in range(m))
            e = sum(rho[j] ** 2 for j in range(m))
            out[k] = max(out[k], c * c / (2 * e))
    return out


def _direct_alarms(rho, eps, h):
    """Alarms with the restart after each, by recomputing (G1) from the sample after it."""
    alarms, s = [], 0
    while s < len(eps):
        g = _direct(rho, eps, s)
        above = [k for k in range(s, len(eps)) if g[k] > h]
        if not above:
            break
        alarms.append(above[0])
        s = above[0] + 1
    return alarms


@pytest.mark.parametrize("window", [1, 3, 7])
def test_statistic_is_the_direct_formula(window):
    rng = np.random.default_rng(window)
    rho = rng.uniform(0.2, 2.0, window) * rng.choice([-1, 1], window)
    eps = rng.standard_normal(40)
    np.testing.assert_allclose(glr_statistics(GlrChannel(rho), eps), _direct(rho, eps), rtol=1e-12)


def test_constant_signature_is_the_mean_shift_glr():
    """ρ = 1: g = max over the last m samples of (their sum)² / (2m) (B&N eq. (2.4.40))."""
    rng = np.random.default_rng(5)
    eps, window = rng.standard_normal(60), 10
    s = np.concatenate([[0.0], np.cumsum(eps)])
    expected = [
        max((s[k + 1] - s[k + 1 - m]) ** 2 / (2 * m) for m in range(1, min(window, k + 1) + 1))
        for k in range(60)
    ]
    got = glr_statistics(GlrChannel(np.ones(window)), eps)
    np.testing.assert_allclose(got, expected, rtol=1e-12)


@pytest.mark.parametrize("h", [0.5, 1.5, 3.0])
def test_alarms_restart_as_the_direct_recursion(h):
    rng = np.random.default_rng(7)
    rho = np.array([2.0, 1.0, 0.5, 0.25])
    eps = rng.standard_normal(80)
    eps[30:] += 1.5 * np.resize(rho, 50)
    got = glr_alarms(GlrChannel(rho), eps, h)
    assert got == _direct_alarms(rho, eps, h)
    assert got  # the thresholds are low enough to alarm


def test_a_step_with_the_signature_is_found_at_its_onset():
    rho = np.array([5.0, 3.0, 2.0, 1.5, 1.0])
    eps = np.zeros(50)
    eps[20:] = 2.0 * np.resize(rho, 30)  # a step of size 2 at sample 20, no noise
    channel = GlrChannel(rho)
    g = glr_statistics(channel, eps)
    assert np.all(g[:20] == 0) and g[20] == pytest.approx((2 * 25.0) ** 2 / 50)
    assert glr_alarms(channel, eps, 10.0)[0] == 20


def test_prefix_maxima_give_the_same_alarms():
    rng = np.random.default_rng(9)
    channel = GlrChannel(rng.uniform(0.5, 1.5, 6))
    eps = rng.standard_normal(500)
    prefix = prefix_maxima(channel, eps)
    assert prefix.shape == (6, 500)
    assert glr_alarms(channel, None, 4.0, prefix=prefix) == glr_alarms(channel, eps, 4.0)


def test_bad_settings_are_typed_errors():
    with pytest.raises(ShapeError):
        GlrChannel([])
    with pytest.raises(ShapeError):
        GlrChannel([[1.0]])
    with pytest.raises(ParameterError, match="rho\\[0\\]"):
        GlrChannel([0.0, 1.0])
    with pytest.raises(ParameterError, match="non-finite"):
        GlrChannel([1.0, np.nan])
    with pytest.raises(ParameterError, match="at most"):
        GlrChannel(np.ones(401))
    with pytest.raises(ParameterError, match="`h`"):
        glr_alarms(GlrChannel([1.0]), np.zeros(3), 0.0)
    with pytest.raises(ShapeError):
        glr_statistics(GlrChannel([1.0]), np.zeros((3, 2)))
