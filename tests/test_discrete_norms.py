"""The discrete H∞ norm against a dense unit-circle sweep, SLICOT's AB13DD and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from fdcontrol import errors
from fdcontrol.analysis.discrete_norms import (
    bilinear_to_continuous,
    dfreqresp,
    dhinf_norm,
    dhinf_peak,
    dhinf_peaks,
    is_schur_stable,
)
from fdcontrol.analysis.norms import freqresp


def _sweep(A, B, C, D, points: int = 20001) -> float:
    """Largest σ̄ of ``C (e^{jθ} I - A)^{-1} B + D`` over a dense grid of θ in [0, π]
    (diagonalised ``A``: ``C V (zI - Λ)^{-1} V^{-1} B``)."""
    lam, v = np.linalg.eig(A)
    cv, vb = C @ v, np.linalg.solve(v, B)
    z = np.exp(1j * np.linspace(0.0, np.pi, points))
    g = np.einsum("pi,ki,im->kpm", cv, 1.0 / (z[:, None] - lam[None, :]), vb) + D
    return float(np.max(np.linalg.svd(g, compute_uv=False)[:, 0]))


def _random_schur(rng, n, m, p, radius_max=0.99):
    """A random stable discrete system: eigenvalues inside the disc, some near z = ±1."""
    blocks, k = [], 0
    while k < n:
        r = rng.uniform(0.2, radius_max)
        if n - k >= 2 and rng.random() < 0.6:
            t = rng.uniform(0.01, 3.1)
            blocks.append(r * np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]]))
            k += 2
        else:
            blocks.append(np.array([[r * rng.choice([-1.0, 1.0])]]))
            k += 1
    t = rng.standard_normal((n, n))
    a = t @ scipy.linalg.block_diag(*blocks) @ np.linalg.inv(t)
    return a, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def test_first_order_closed_form():
    # G(z) = b / (z - a): peak |b| / (1 - |a|), at θ = 0 for a > 0 and θ = π for a < 0.
    for a, theta in ((0.9, 0.0), (-0.95, np.pi), (0.999, 0.0)):
        result = dhinf_peak([[a]], [[2.0]], [[1.0]], [[0.0]])
        assert result.norm == pytest.approx(2.0 / (1 - abs(a)), rel=1e-8)
        assert result.frequency == pytest.approx(theta, abs=1e-6)


@pytest.mark.parametrize("seed", range(12))
def test_random_systems_against_a_dense_unit_circle_sweep(seed):
    rng = np.random.default_rng(seed)
    n, m, p = rng.integers(1, 7), rng.integers(1, 4), rng.integers(1, 4)
    A, B, C, D = _random_schur(rng, n, m, p)
    norm = dhinf_norm(A, B, C, D)
    sweep = _sweep(A, B, C, D)
    # The sweep is a lower bound; a dense grid gets within a little of the peak.
    assert sweep <= norm * (1 + 1e-8)
    assert norm <= sweep * (1 + 2e-3)


@pytest.mark.parametrize("seed", range(8))
def test_against_slicot_ab13dd(seed):
    slycot = pytest.importorskip("slycot")
    rng = np.random.default_rng(100 + seed)
    n, m, p = rng.integers(2, 8), rng.integers(1, 4), rng.integers(1, 4)
    A, B, C, D = _random_schur(rng, n, m, p, radius_max=0.999)
    gpeak, _ = slycot.ab13dd("D", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D)
    assert dhinf_norm(A, B, C, D) == pytest.approx(float(gpeak), rel=1e-6)


def test_peak_frequency_is_in_rad_per_second_with_dt():
    rng = np.random.default_rng(7)
    A, B, C, D = _random_schur(rng, 4, 2, 2)
    per_sample = dhinf_peak(A, B, C, D)
    dt = 1e-3
    timed = dhinf_peak(A, B, C, D, dt=dt)
    assert timed.norm == per_sample.norm
    assert timed.frequency == pytest.approx(per_sample.frequency / dt)
    sigma = np.linalg.norm(dfreqresp(A, B, C, D, per_sample.frequency)[0], 2)
    assert sigma == pytest.approx(per_sample.norm, rel=1e-6)


def test_eigenvalues_near_minus_one_use_the_turned_map():
    # A pole at z = -0.9999: I + A is nearly singular, the peak is at θ = π.
    A = np.diag([-0.9999, 0.5])
    B = np.array([[1.0], [1.0]])
    C = np.array([[1e-3, 1.0]])
    expected = abs(1e-3 / (-1 + 0.9999) + 1.0 / (-1 - 0.5))
    assert dhinf_norm(A, B, C, np.zeros((1, 1))) == pytest.approx(expected, rel=1e-7)


def test_unstable_and_marginal_systems_are_infinite():
    assert dhinf_norm([[1.01]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    assert dhinf_norm([[1.0]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    rotation = np.array([[0.0, 1.0], [-1.0, 0.0]])  # poles ±j on the unit circle
    assert dhinf_norm(rotation, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]) == np.inf
    assert not is_schur_stable(rotation)
    assert is_schur_stable(0.5 * rotation)


def test_cayley_map_preserves_the_frequency_response():
    rng = np.random.default_rng(3)
    A, B, C, D = _random_schur(rng, 5, 2, 3)
    ac, bc, cc, dc = bilinear_to_continuous(A, B, C, D)
    nu = np.array([0.0, 0.3, 2.0, 40.0])
    theta = 2 * np.arctan(nu)
    np.testing.assert_allclose(
        freqresp(ac, bc, cc, dc, nu), dfreqresp(A, B, C, D, theta), rtol=1e-9, atol=1e-12
    )
    assert np.max(np.linalg.eigvals(ac).real) < 0


def test_bad_arguments_are_typed_errors():
    with pytest.raises(errors.ShapeError, match="B"):
        dhinf_norm(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    with pytest.raises(errors.ParameterError, match="dt"):
        dhinf_peak([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.0)
    with pytest.raises(errors.ParameterError, match="-1"):
        bilinear_to_continuous([[-1.0]], [[1.0]], [[1.0]], [[0.0]])


@pytest.mark.parametrize("seed", range(6))
def test_blocks_on_one_a_against_the_sweep_and_one_at_a_time(seed):
    """:func:`dhinf_peaks` maps ``A`` once for all blocks: each norm is that of the block
    alone and within the dense sweep's bracket; static and empty blocks are ``σ̄(D)``."""
    rng = np.random.default_rng(200 + seed)
    n = int(rng.integers(2, 8))
    A, B, C, D = _random_schur(rng, n, 3, 3)
    if seed % 2:  # a pole at z = -0.999: I + A nearly singular, the turned map G(-z)
        A = scipy.linalg.block_diag(A, [[-0.999]])
        B, C = np.vstack([B, rng.standard_normal((1, 3))]), np.hstack([C, np.ones((3, 1))])
    blocks = [(B, C, D), (B[:, :1], C[1:], D[1:, :1]), (B[:, :0], C, D[:, :0]), (B, C[:0], D[:0])]
    results = dhinf_peaks(A, blocks, dt=1e-3)
    for (b, c, d), result in zip(blocks[:2], results[:2], strict=True):
        assert result.norm == dhinf_peak(A, b, c, d, dt=1e-3).norm
        sweep = _sweep(A, b, c, d)
        assert sweep <= result.norm * (1 + 1e-8)
        assert result.norm <= sweep * (1 + 2e-3)
    assert [r.norm for r in results[2:]] == [0.0, 0.0]
    unstable = dhinf_peaks(
        np.diag([1.5, 0.2]), [(np.ones((2, 1)), np.ones((1, 2)), np.ones((1, 1)))]
    )
    assert unstable[0].norm == np.inf


def test_bilinear_map_of_an_empty_system_keeps_d():
    a_c, b_c, c_c, d_c = bilinear_to_continuous(
        np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2))
    )
    assert a_c.shape == (0, 0) and b_c.shape == (0, 2) and c_c.shape == (1, 0)
    np.testing.assert_array_equal(d_c, np.ones((1, 2)))


def test_badly_scaled_states_with_poles_near_both_ends_give_the_norm_of_the_sweep():
    # poles at z = ±(1 - 1e-5) and states scaled by 2^±30: cond(I ± A) is above 1e16 on
    # both sides of the Cayley map in these units (it was refused), not after balancing
    a0 = np.diag([1.0 - 1e-5, -(1.0 - 1e-5), 0.5, -0.3])
    a0[0, 2], a0[1, 3] = 0.2, 0.1
    t = 2.0 ** np.array([30.0, -30.0, 0.0, 0.0])
    A = a0 * t[:, None] / t[None, :]
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, -1.0]]) * t[:, None]
    C = np.array([[1e-5, 1e-5, 1.0, 0.0]]) / t[None, :]
    D = np.zeros((1, 2))
    ident = np.eye(4)
    assert min(np.linalg.cond(ident - A), np.linalg.cond(ident + A)) * np.finfo(float).eps > 1e-3
    result = dhinf_peak(A, B, C, D)
    reference = _sweep(a0, B / t[:, None], C * t[None, :], D, points=400001)
    assert result.converged
    assert reference <= result.norm * (1 + 1e-9)
    assert result.norm <= reference * (1 + 1e-4)
