"""hinf_norm against closed forms, a dense frequency sweep and instability."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.analysis.norms import (
    BLAS_THREAD_VARIABLES,
    freqresp,
    hinf_norm,
    hinf_peak,
    hinf_peaks,
    is_stable,
    single_threaded_blas,
    stability_margin,
)
from reference_hinf import sweep_peak


@pytest.mark.parametrize("a", [0.01, 1.0, 250.0])
@pytest.mark.parametrize("bc", [-3.0, 0.5])
def test_first_order_closed_form(a, bc):
    # G(s) = bc / (s + a): peak |bc| / a at ω = 0.
    norm = hinf_norm([[-a]], [[bc]], [[1.0]], [[0.0]])
    assert norm == pytest.approx(abs(bc) / a, rel=3e-9)


@pytest.mark.parametrize("zeta", [0.6, 0.3, 0.05, 1e-3])
@pytest.mark.parametrize("wn", [0.2, 3.0, 400.0])
def test_second_order_resonance_closed_form(zeta, wn):
    # G(s) = wn² / (s² + 2ζ wn s + wn²): peak 1/(2ζ√(1-ζ²)) at wn √(1 - 2ζ²).
    A = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    result = hinf_peak(A, [[0.0], [wn**2]], [[1.0, 0.0]], [[0.0]])
    assert result.norm == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2)), rel=1e-8)
    assert result.frequency == pytest.approx(wn * np.sqrt(1 - 2 * zeta**2), rel=1e-4)


def test_feedthrough_dominates_at_infinite_frequency():
    # G(s) = 2 + 1/(s + 10): |G| decreases from 2.1 at ω = 0 to 2; with D = -2 the peak is
    # |-2 + 0.1| at ω = 0 vs 2 at ω = ∞.
    assert hinf_norm([[-10.0]], [[1.0]], [[1.0]], [[2.0]]) == pytest.approx(2.1, rel=3e-9)
    result = hinf_peak([[-10.0]], [[1.0]], [[1.0]], [[-2.0]])
    assert result.norm == pytest.approx(2.0, rel=1e-8)


def test_unstable_and_marginal_systems_are_infinite():
    assert hinf_norm([[0.5]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    oscillator = np.array([[0.0, 1.0], [-4.0, 0.0]])
    assert hinf_norm(oscillator, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]) == np.inf
    assert not is_stable(oscillator)


def _random_stable(rng, n, m, p, damping_floor):
    """A random stable system with some lightly damped modes (damping down to the floor)."""
    blocks = []
    k = 0
    while k < n:
        if n - k >= 2 and rng.random() < 0.6:
            wn = 10 ** rng.uniform(-1, 2)
            zeta = 10 ** rng.uniform(np.log10(damping_floor), 0)
            blocks.append(np.array([[-zeta * wn, wn], [-wn, -zeta * wn]]))
            k += 2
        else:
            blocks.append(np.array([[-(10 ** rng.uniform(-1, 2))]]))
            k += 1
    a = np.zeros((n, n))
    i = 0
    for b in blocks:
        a[i : i + len(b), i : i + len(b)] = b
        i += len(b)
    t = rng.standard_normal((n, n)) + 3 * np.eye(n)
    a = t @ a @ np.linalg.inv(t)
    return a, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 8),
    m=st.integers(1, 3),
    p=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    light=st.booleans(),
)
def test_matches_dense_sweep_on_random_stable_systems(n, m, p, seed, light):
    rng = np.random.default_rng(seed)
    A, B, C, D = _random_stable(rng, n, m, p, 1e-3 if light else 0.1)
    result = hinf_peak(A, B, C, D)
    # The sweep is a lower bound; it comes within 1e-6 around the reported peak frequency.
    omega = np.concatenate([np.logspace(-3, 4, 4000), [0.0]])
    coarse = sweep_peak(A, B, C, D, omega)
    assert coarse <= result.norm * (1 + 1e-8)
    if np.isfinite(result.frequency):
        w0 = result.frequency
        fine = sweep_peak(A, B, C, D, w0 * (1 + np.linspace(-1e-3, 1e-3, 2001)))
        assert fine == pytest.approx(result.norm, rel=1e-6)
    else:
        assert result.norm == pytest.approx(np.linalg.norm(D, 2), rel=1e-8)


def test_freqresp_shape_and_value():
    g = freqresp([[-1.0]], [[2.0]], [[3.0]], [[0.5]], [0.0, 1.0])
    assert g.shape == (2, 1, 1)
    assert g[1, 0, 0] == pytest.approx(6.0 / (1j + 1.0) + 0.5)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(0, 8), m=st.integers(1, 3), p=st.integers(1, 3), seed=st.integers(0, 2**31))
def test_batched_freqresp_equals_per_frequency_solves_and_scipy(n, m, p, seed):
    """Over more frequencies than one batch, with 0 and ∞ among them: each ``G(jω)`` equals
    a separate ``scipy.linalg.solve`` and scipy.signal's response of each SISO channel."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 3.0 * np.eye(n)
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    omega = np.concatenate([[0.0, np.inf], np.geomspace(1e-2, 1e3, 300), [np.inf]])
    got = freqresp(A, B, C, D, omega)
    for k in (0, 1, 7, 150, 301, 302):
        want = (
            D
            if not np.isfinite(omega[k]) or n == 0
            else (C @ scipy.linalg.solve(1j * omega[k] * np.eye(n) - A, B) + D)
        )
        np.testing.assert_allclose(got[k], want, rtol=1e-12, atol=1e-12)
    finite = np.isfinite(omega)
    for i in range(p):
        for j in range(m):
            channel = scipy.signal.StateSpace(A, B[:, [j]], C[[i]], D[[i]][:, [j]])
            _, h = scipy.signal.freqresp(channel, w=omega[finite])
            np.testing.assert_allclose(got[finite, i, j], h, rtol=1e-7, atol=1e-9)


def test_bad_input_names_the_matrix():
    with pytest.raises(errors.ShapeError, match="`B`"):
        hinf_norm(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))
    with pytest.raises(errors.ShapeError, match="`D`"):
        hinf_norm(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((2, 1)))
    with pytest.raises(errors.NonFiniteError, match="`C`"):
        hinf_norm(-np.eye(1), [[1.0]], [[np.nan]], [[0.0]])
    with pytest.raises(errors.ParameterError, match="rtol"):
        hinf_norm(-np.eye(1), [[1.0]], [[1.0]], [[0.0]], rtol=0)


@pytest.mark.parametrize(
    ("seed", "n", "m", "p", "floor"),
    [
        (9738, 5, 1, 1, 0.1),
        (9738, 5, 1, 2, 1e-3),
        (2274771062, 4, 2, 2, 0.1),
        (1506947574, 8, 1, 2, 0.1),
        (3277428663, 2, 2, 2, 1e-3),
    ],
)
def test_regressions_near_sigma_d_and_at_sharp_peaks(seed, n, m, p, floor):
    # Cases hypothesis found: a level near σ̄(D) (ill-conditioned Hamiltonian), an odd
    # number of crossings, and a sharp peak between nearly coalescing crossings.
    A, B, C, D = _random_stable(np.random.default_rng(seed), n, m, p, floor)
    result = hinf_peak(A, B, C, D)
    omega = np.concatenate([np.logspace(-3, 4, 20000), [0.0]])
    assert sweep_peak(A, B, C, D, omega) <= result.norm * (1 + 1e-8)
    w0 = result.frequency
    fine = sweep_peak(A, B, C, D, w0 * (1 + np.linspace(-1e-3, 1e-3, 4001)))
    assert fine == pytest.approx(result.norm, rel=1e-6)


def test_iteration_limit_is_reported_and_validated():
    A = np.array([[-1.0, 1.0], [-1.0, -0.01]])
    B, C, D = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    assert hinf_peak(A, B, C, D).converged
    assert not hinf_peak(A, B, C, D, max_iterations=1).converged
    for bad in (0, -3, 2.5):
        with pytest.raises(errors.ParameterError, match="max_iterations"):
            hinf_peak(A, B, C, D, max_iterations=bad)


def test_stability_margin_is_stated_and_scales_with_a():
    """The margin is ``100 ε ‖A_b‖_F``: for a diagonal ``A`` (already balanced) the closed
    form; it scales with ``A`` and does not change under a diagonal similarity."""
    A = np.diag([-1e-8, -1e4, -3.0])
    assert stability_margin(A) == pytest.approx(100 * np.finfo(float).eps * np.linalg.norm(A))
    assert stability_margin(8.0 * A) == pytest.approx(8.0 * stability_margin(A))
    rng = np.random.default_rng(3)
    B = rng.standard_normal((3, 3)) - 4 * np.eye(3)
    S = np.diag([2.0**10, 1.0, 2.0**-7])
    assert stability_margin(S @ B @ np.linalg.inv(S)) == pytest.approx(stability_margin(B))
    assert stability_margin(np.zeros((0, 0))) == 0.0


def test_poles_inside_the_margin_are_unstable():
    """A pole at -1e-8 beside one at -1e4 clears the margin (2.2e-10): the norm is the
    closed form ``1/1e-8 + 1/1e4`` at ω = 0. A pole at -1e-14 does not: its sign is below
    the rounding of the eigenvalues, and the norm is infinite (main reported 1e14)."""
    B, C, D = np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))
    slow = np.diag([-1e-8, -1e4])
    assert is_stable(slow)
    assert hinf_norm(slow, B, C, D) == pytest.approx(1e8 + 1e-4, rel=3e-9)
    marginal = np.diag([-1e-14, -1e4])
    assert not is_stable(marginal)
    assert is_stable(marginal, margin=0.0)
    assert hinf_norm(marginal, B, C, D) == np.inf


def test_hinf_peaks_equals_hinf_peak_block_by_block():
    rng = np.random.default_rng(11)
    A, B, C, D = _random_stable(rng, 7, 3, 3, 1e-3)
    blocks = [(B, C, D), (B[:, :1], C[1:], D[1:, :1]), (B[:, 1:], C[:1], D[:1, 1:])]
    for result, block in zip(hinf_peaks(A, blocks), blocks, strict=True):
        assert result == hinf_peak(A, *block)
    assert hinf_peaks(A, []) == []


def test_well_conditioned_results_carry_a_small_uncertainty():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    result = hinf_peak(A, [[0.0], [4.0]], [[1.0, 0.0]], [[0.0]])
    assert 0.0 <= result.uncertainty < 1e-13


@pytest.mark.skipif(
    any(v in os.environ for v in BLAS_THREAD_VARIABLES), reason="the user set a BLAS thread count"
)
def test_single_threaded_blas_limits_and_restores():
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas_threads():
        return [
            i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"
        ]

    before = blas_threads()
    with single_threaded_blas():
        assert all(t == 1 for t in blas_threads())
    assert blas_threads() == before


def _fresh_env() -> dict[str, str]:
    """This process's environment without the BLAS thread variables, for a fresh process in
    which the user set none: they may have been written here since pytest started
    (distributed's Nanny sets ``OPENBLAS_NUM_THREADS=1`` before it spawns a worker)."""
    return {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}


@pytest.mark.skipif(
    any(v in os.environ for v in BLAS_THREAD_VARIABLES), reason="the user set a BLAS thread count"
)
def test_single_threaded_blas_limits_a_blas_loaded_after_its_first_use():
    """slycot loads its own OpenBLAS: a limit taken after importing it must cover that one
    too (a controller cached at the first use did not; in a fresh process, so that slycot
    is not loaded yet)."""
    pytest.importorskip("threadpoolctl")
    pytest.importorskip("slycot")
    script = """
import threadpoolctl
from fdcontrol.analysis.norms import single_threaded_blas
with single_threaded_blas():
    pass
import slycot
with single_threaded_blas():
    info = threadpoolctl.threadpool_info()
print(sorted({i["filepath"] for i in info if i["user_api"] == "blas" and i["num_threads"] != 1}))
"""
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=_fresh_env()
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.skipif(
    any(v in os.environ for v in BLAS_THREAD_VARIABLES), reason="the user set a BLAS thread count"
)
def test_single_threaded_blas_ignores_a_thread_variable_set_after_import():
    """A BLAS thread variable set after the BLAS was loaded does not change its count
    (distributed's Nanny writes ``OPENBLAS_NUM_THREADS=1`` into the parent's environment
    before it spawns a worker: after a LocalCluster, the limit was skipped and the BLAS ran
    on two threads); the limit still applies. In a fresh process, the count set to 2 first."""
    pytest.importorskip("threadpoolctl")
    script = """
import os, threadpoolctl
from fdcontrol.analysis.norms import single_threaded_blas
threadpoolctl.threadpool_limits(limits=2, user_api="blas")
os.environ["OPENBLAS_NUM_THREADS"] = "1"
with single_threaded_blas():
    info = threadpoolctl.threadpool_info()
print(sorted({i["filepath"] for i in info if i["user_api"] == "blas" and i["num_threads"] != 1}))
"""
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=_fresh_env()
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_stability_margin_of_huge_entries_is_finite():
    """‖diag(-1e160, -2e160)‖_F = √5 · 1e160 (closed form), whose square overflows."""
    A = np.diag([-1e160, -2e160])
    assert stability_margin(A) == pytest.approx(100 * np.finfo(float).eps * np.sqrt(5) * 1e160)
    assert is_stable(A)
