"""ISO 2631-1 Wk against the standard's table, and the weighted-RMS integrals against
Lyapunov (Gramian) closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from fdcontrol.analysis.comfort import (
    delayed_pair_rms,
    spectral_rms,
    wk_comfort_band,
    wk_gain,
    wk_state_space,
)
from fdcontrol.errors import ParameterError

# ISO 2631-1:1997, Table 3, weighting factors of Wk (× 1000) at the nominal one-third-octave
# band centre frequencies 0.1 ... 400 Hz (bands -10 ... 26), as printed.
ISO_2631_WK_TABLE = [
    (0.1, "31.2"),
    (0.125, "48.6"),
    (0.16, "79.0"),
    (0.2, "121"),
    (0.25, "182"),
    (0.315, "263"),
    (0.4, "352"),
    (0.5, "418"),
    (0.63, "459"),
    (0.8, "477"),
    (1.0, "482"),
    (1.25, "484"),
    (1.6, "494"),
    (2.0, "531"),
    (2.5, "631"),
    (3.15, "804"),
    (4.0, "967"),
    (5.0, "1039"),
    (6.3, "1054"),
    (8.0, "1036"),
    (10.0, "988"),
    (12.5, "902"),
    (16.0, "768"),
    (20.0, "636"),
    (25.0, "513"),
    (31.5, "405"),
    (40.0, "314"),
    (50.0, "246"),
    (63.0, "186"),
    (80.0, "132"),
    (100.0, "88.7"),
    (125.0, "54.0"),
    (160.0, "28.5"),
    (200.0, "15.2"),
    (250.0, "7.9"),
    (315.0, "3.98"),
    (400.0, "1.95"),
]


def half_unit(printed: str) -> float:
    """Half a unit of the last printed digit (the rounding of the table)."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return 0.5 * 10.0**-decimals


@pytest.mark.parametrize(("f", "printed"), ISO_2631_WK_TABLE)
def test_wk_matches_the_standards_table(f, printed):
    """35 of the 37 factors agree to the printed rounding; at 1.25 Hz (484.55 vs 484) and
    16 Hz (768.70 vs 768) the transfer function is 0.1 % above the print, so the tolerance
    is the rounding plus 0.1 % of the value."""
    value = float(printed)
    assert 1000 * wk_gain(f) == pytest.approx(value, abs=half_unit(printed) + 1e-3 * value)


def test_wk_matches_the_table_to_its_rounding_at_all_but_two_bands():
    exact = [abs(1000 * wk_gain(f) - float(v)) <= half_unit(v) for f, v in ISO_2631_WK_TABLE]
    misses = [f for (f, _), ok in zip(ISO_2631_WK_TABLE, exact, strict=True) if not ok]
    assert misses == [1.25, 16.0]


def test_wk_realisation_is_the_transfer_function():
    ss = wk_state_space()
    assert ss.A.shape == (8, 8) and np.max(np.linalg.eigvals(ss.A).real) < 0
    f = np.geomspace(0.05, 500, 80)
    np.testing.assert_allclose(np.abs(siso(ss, f)), wk_gain(f), rtol=1e-8)


def siso(ss, f: np.ndarray) -> np.ndarray:
    n = ss.A.shape[0]
    return np.array(
        [
            (ss.C @ np.linalg.solve(2j * np.pi * x * np.eye(n) - ss.A, ss.B))[0, 0] + ss.D[0, 0]
            for x in f
        ]
    )


def test_comfort_band_part_stays_within_1_3_percent_of_wk_from_1_to_40_hz():
    f = np.geomspace(1.0, 40, 60)
    np.testing.assert_allclose(np.abs(siso(wk_comfort_band(), f)), wk_gain(f), rtol=1.3e-2)


def test_wk_refuses_non_positive_frequencies():
    with pytest.raises(ParameterError):
        wk_gain([1.0, 0.0])


def system(seed: int = 0):
    g = np.random.default_rng(seed).standard_normal
    a = g((4, 4)) - 4 * np.eye(4)
    return a, g((4, 2)), g((3, 4))


def respond(a, b, c):
    return lambda om: np.array([c @ np.linalg.solve(1j * w * np.eye(4) - a, b) for w in om])


OMEGA = np.concatenate([[0.0], np.geomspace(1e-4, 1e5, 40000)])


def test_spectral_rms_is_the_gramian_variance():
    a, b, c = system()
    s1 = 2.7e-4
    p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    want = np.sqrt(s1 / 2 * np.diag(c @ p @ c.T))
    np.testing.assert_allclose(spectral_rms(respond(a, b, c), s1, OMEGA), want, rtol=2e-3)


def test_delayed_pair_rms_is_the_lagged_covariance_closed_form():
    a, b, c = system(1)
    b = np.hstack([b[:, :1], b[:, :1]])  # the same path for both inputs
    s1, tau = 1.3, 0.35
    p = scipy.linalg.solve_continuous_lyapunov(a, -b[:, :1] @ b[:, :1].T)
    lag = scipy.linalg.expm(a * tau) @ p  # E[x(t+τ) x(t)ᵀ] per unit intensity
    want = np.sqrt(s1 / 2 * np.diag(2 * c @ p @ c.T + c @ (lag + lag.T) @ c.T))
    got = delayed_pair_rms(respond(a, b, c), s1, tau, OMEGA)
    np.testing.assert_allclose(got, want, rtol=2e-3)
