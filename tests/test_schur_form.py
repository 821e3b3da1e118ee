"""The Schur-form frequency response and its accurate evaluation, against exact arithmetic
(fractions), dense solves and exact modal forms."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol.analysis.norms import freqresp
from fdcontrol.analysis.schur_form import EPS, SchurForm, compensated_matmul
from reference_hinf import sharp_peak_system


def _exact_matmul(a, x):
    """``a @ x`` in exact rational arithmetic, rounded once to float64."""
    rows, inner = a.shape
    out = np.empty((rows, x.shape[1]))
    for i in range(rows):
        for j in range(x.shape[1]):
            total = sum(Fraction(a[i, k]) * Fraction(x[k, j]) for k in range(inner))
            out[i, j] = float(total)
    return out


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), inner=st.integers(1, 40), spread=st.integers(0, 40))
def test_compensated_matmul_is_the_exact_product_rounded(seed, inner, spread):
    """Products of entries spread over ``2^±spread``, row 0 of column 1 arranged to cancel to
    rounding level: the compensated product is within ``2ε |a x| + (Nε)² |a| |x|`` of the
    exact rational one (Ogita, Rump & Oishi's bound for Dot2), where plain float64 is off by
    ``Nε |a| |x|``."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((3, inner)) * 2.0 ** rng.integers(-spread, spread + 1, (3, inner))
    x = rng.standard_normal((inner, 2))
    if inner > 1:
        x[-1, 1] = -(a[0, :-1] @ x[:-1, 1]) / a[0, -1]  # row 0 of column 1 nearly cancels
    exact = _exact_matmul(a, x)
    bound = 2 * EPS * np.abs(exact) + (inner * EPS) ** 2 * (np.abs(a) @ np.abs(x))
    assert np.all(np.abs(compensated_matmul(a, x) - exact) <= bound)


def test_compensated_matmul_adds_a_term_exactly():
    a = np.array([[1.0, 1e-17]])
    x = np.array([[1.0], [1.0]])
    assert compensated_matmul(a, x, add=np.array([[-1.0]]))[0, 0] == 1e-17


def _random(seed, n, m, p):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@pytest.mark.parametrize("seed", range(5))
def test_schur_responses_equal_dense_solves(seed):
    """(1) on one Schur form gives the dense ``C (jωI - A)⁻¹ B + D`` of :func:`freqresp`
    (LU per frequency), at 0, ∞ and across five decades."""
    A, B, C, D = _random(seed, 12, 3, 2)
    A[0] *= 1e3  # badly scaled: the balancing must be undone exactly
    omega = np.concatenate([[0.0, np.inf], np.geomspace(1e-2, 1e3, 60)])
    got = SchurForm(A).block(B, C, D).responses(omega)
    np.testing.assert_allclose(got, freqresp(A, B, C, D, omega), rtol=1e-10, atol=1e-12)


def test_blocks_share_the_form():
    A, B, C, D = _random(7, 9, 3, 3)
    form = SchurForm(A)
    whole = form.block(B, C, D).responses([0.5, 3.0])
    part = form.block(B[:, 1:], C[:2], D[:2, 1:]).responses([0.5, 3.0])
    np.testing.assert_allclose(part, whole[:, :2, 1:], rtol=1e-13, atol=1e-14)
    distance = np.abs(form.poles[:, None] - np.linalg.eigvals(A)[None, :]).min(axis=1)
    assert np.max(distance) <= 1e-10 * np.max(np.abs(form.poles))


@pytest.mark.parametrize(("fast", "coupling"), [(10, 2), (12, 4), (14, 4), (12, 16)])
def test_accurate_evaluation_equals_the_exact_modal_form(fast, coupling):
    """Near the sharp peak of :func:`sharp_peak_system` the plain evaluation from ``A`` is off
    by 1e-6 to 1e-1; the refined one equals the modal form's (accurate there: its ``A`` is
    block diagonal) to a few units of ε, and ``plain_error`` measures the plain one's error."""
    system, modal = sharp_peak_system(fast, coupling)
    block = SchurForm(system[0]).block(*system[1:])
    reference = SchurForm(modal[0]).block(*modal[1:])
    for omega in 2.0**-6 * (1 + np.array([-3e-5, -1e-6, 0.0, 2e-7, 4e-5])):
        acc, ref = block.accurate(omega), reference.accurate(omega)
        assert acc.converged and ref.converged
        assert acc.sigma == pytest.approx(ref.sigma, rel=1e-14)
        plain = block.sigma_max(omega)
        assert acc.plain == plain
        assert acc.plain_error == pytest.approx(abs(plain / ref.sigma - 1), rel=1e-6)
    assert block.accurate(2.0**-6).plain_error > 1e-6


def test_refinement_that_cannot_converge_says_so():
    """``jωI - A`` singular to working precision at the peak of a coupling-256 realisation
    (cond(T) 1e9): the refinement does not converge, and :class:`Accurate` says so."""
    system, _ = sharp_peak_system(12, 256)
    acc = SchurForm(system[0]).block(*system[1:]).accurate(2.0**-6)
    assert not acc.converged


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), omega=st.floats(0.05, 20.0))
def test_condition_number_bounds_first_order_perturbations(seed, n, omega):
    """A relative change ``δ`` of ``A`` (in Frobenius norm) changes ``σ̄(G(jω))`` by at most
    about ``condition · δ`` (relative), to first order."""
    A, B, C, D = _random(seed, n, 2, 2)
    rng = np.random.default_rng(seed + 1)
    block = SchurForm(A).block(B, C, D)
    acc = block.accurate(omega)
    delta = 1e-7
    e = rng.standard_normal(A.shape)
    e *= delta * np.linalg.norm(block.form.a) / np.linalg.norm(e)
    a_b = block.form.a + e
    g = block.c @ scipy.linalg.solve(1j * omega * np.eye(n) - a_b, block.b) + block.d
    change = abs(np.linalg.norm(g, 2) / acc.sigma - 1)
    assert change <= 1.01 * acc.condition * delta + 1e-12
