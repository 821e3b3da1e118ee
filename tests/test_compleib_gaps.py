"""Issue 27 item 6: the COMPleib problems IH, TF1-TF3 against independent computations.

Every delivered loop is formed here from the plant's and the controller's matrices and its
norm computed by SLICOT ``AB13DD`` (no fdcontrol code); the peers are SLICOT ``SB10AD``
(python-control ``hinfsyn``) on an ε-regularised problem, its loop's norm again by AB13DD on
the original plant, and for IH a static gain found by hand that makes ``T_zw = 0``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import compleib
from fdcontrol import synthesize
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.riccati import is_regular
from fdcontrol.synthesis.transforms import Regularize, Scale, system_balance

slycot = pytest.importorskip("slycot")
control = pytest.importorskip("control")


def _loop(name: str, ak, bk, ck, dk):
    m = compleib.matrices(name)
    a, b1, b2, c1, c2 = m["A"], m["B1"], m["B"], m["C1"], m["C"]
    d11, d12, d21 = m["D11"], m["D12"], m["D21"]
    acl = np.block([[a + b2 @ dk @ c2, b2 @ ck], [bk @ c2, ak]])
    bcl = np.vstack([b1 + b2 @ dk @ d21, bk @ d21])
    ccl = np.hstack([c1 + d12 @ dk @ c2, d12 @ ck])
    return acl, bcl, ccl, d11 + d12 @ dk @ d21


def _ab13dd(acl, bcl, ccl, dcl) -> float:
    """``‖T‖∞`` by SLICOT AB13DD, ``inf`` for an unstable loop."""
    if acl.size and np.max(np.linalg.eigvals(acl).real) >= 0:
        return float("inf")
    n = acl.shape[0]
    out = slycot.ab13dd(
        "C", "I", "N", "D", n, bcl.shape[1], ccl.shape[0], acl, np.eye(n), bcl, ccl, dcl
    )
    return float(out[0])


def _design_norm(name: str, design) -> float:
    """AB13DD of the plant with the design's controller (4), formed from matrices here."""
    k = design.controller.matrices()
    ak, bk = k["a"] + k["b_u"] @ k["c"], k["b_y"] + k["b_u"] @ k["d"]
    return _ab13dd(*_loop(name, ak, bk, k["c"], k["d"]))


def _sb10ad_peer(name: str, eps: float) -> float:
    """AB13DD norm on the original plant of SB10AD's controller for the full
    ε-regularisation (ε I noise on every state and measurement, ε x and ε u outputs)."""
    m = compleib.matrices(name)
    a, b1, b2, c1, c2 = m["A"], m["B1"], m["B"], m["C1"], m["C"]
    n, nu, ny = a.shape[0], b2.shape[1], c2.shape[0]
    b1r = np.hstack([b1, eps * np.eye(n), np.zeros((n, ny))])
    d21r = np.hstack([m["D21"], np.zeros((ny, n)), eps * np.eye(ny)])
    c1r = np.vstack([c1, eps * np.eye(n), np.zeros((nu, n))])
    d12r = np.vstack([m["D12"], np.zeros((n, nu)), eps * np.eye(nu)])
    d11r = np.zeros((c1r.shape[0], b1r.shape[1]))
    d11r[: m["D11"].shape[0], : m["D11"].shape[1]] = m["D11"]
    plant = control.ss(
        a,
        np.hstack([b1r, b2]),
        np.vstack([c1r, c2]),
        np.block([[d11r, d12r], [d21r, np.zeros((ny, nu))]]),
    )
    k, _, _, _ = control.hinfsyn(plant, ny, nu)
    return _ab13dd(*_loop(name, k.A, k.B, k.C, k.D))


@pytest.mark.parametrize("name", ["TF1", "TF3"])
def test_tf1_tf3_within_one_percent_of_slicot(name):
    peer = _sb10ad_peer(name, 1e-4)
    d = synthesize(compleib.load_plant(name))
    ours = _design_norm(name, d)
    assert d.certified and np.isfinite(peer)
    assert ours == pytest.approx(d.gamma_verified, rel=1e-6)
    assert ours <= d.gamma * (1 + 1e-3)  # no γ the loop does not achieve
    assert ours <= 1.01 * peer


def test_tf2_is_certified():
    # SB10AD does not solve TF2 (it hangs or fails on every regularisation tried); the
    # issue's dkpy loops have ‖T‖∞ = 5200 by AB13DD.
    d = synthesize(compleib.load_plant("TF2"))
    ours = _design_norm("TF2", d)
    assert d.certified
    assert ours == pytest.approx(d.gamma_verified, rel=1e-6)
    assert ours <= d.gamma * (1 + 1e-3)
    assert ours <= 1.01 * 5200.0


def test_ih_reaches_below_the_peers():
    # The infimum is 0: u_i = -(√5/√0.5) y_i (i <= 10), u_11 = 0 makes z ≡ 0 with the loop
    # stable (poles of s² + s + √10 and -1), so any positive γ is achievable.
    m = compleib.matrices("IH")
    k = np.zeros((11, 10))
    k[:10] = -np.sqrt(5.0) / np.sqrt(0.5) * np.eye(10)
    acl, _, ccl, dcl = _loop("IH", np.zeros((0, 0)), np.zeros((0, 10)), np.zeros((11, 0)), k)
    assert np.max(np.linalg.eigvals(acl).real) < 0 and not np.any(ccl) and not np.any(dcl)
    assert np.allclose(m["C1"][:10], np.sqrt(5.0) * m["C"], atol=1e-3)
    d = synthesize(compleib.load_plant("IH"))
    ours = _design_norm("IH", d)
    assert d.certified
    assert ours <= d.gamma * (1 + 1e-3)
    assert ours <= 1.01 * 0.00019  # dkpy's single LMI, the best peer the issue quotes


def test_system_balance_matches_tb01id_on_tf1():
    m = compleib.matrices("TF1")
    b = np.hstack([m["B1"], m["B"]])
    c = np.vstack([m["C1"], m["C"]])
    t = system_balance(m["A"], b, c)
    _, a_s, b_s, c_s, _ = slycot.tb01id(7, b.shape[1], c.shape[0], 0.0, m["A"], b, c, job="A")

    def spread(a_, b_, c_):  # ‖off-diagonal of [[A, B], [C, 0]]‖_1, as TB01ID measures it
        off = np.abs(a_) - np.diag(np.abs(np.diag(a_)))
        return np.abs(np.block([[off, b_], [c_, np.zeros((c_.shape[0], b_.shape[1]))]])).sum()

    ours = spread(m["A"] * t[None, :] / t[:, None], b / t[:, None], c * t[None, :])
    assert ours <= 1.5 * spread(a_s, b_s, c_s)
    # and Scale.fit takes it: the A-only balancing spreads TF1's state scales over 3.4e10
    fit = Scale.fit(Problem.from_plant(compleib.load_plant("TF1")))
    assert np.max(fit.t) / np.min(fit.t) <= 16


def test_minimal_regularisation_adds_only_what_rank_needs():
    p = Problem.from_plant(compleib.load_plant("IH"))  # D12 square and invertible, D21 = 0
    full, minimal = Regularize(1e-3).forward(p), Regularize(1e-3, minimal=True).forward(p)
    assert full.B1.shape[1] == p.B1.shape[1] + 10 + 21 and full.C1.shape[0] == 11 + 21 + 11
    assert minimal.B1.shape[1] == p.B1.shape[1] + 10 and minimal.C1.shape[0] == p.C1.shape[0]
    assert np.array_equal(minimal.D21[:, p.B1.shape[1] :], 1e-3 * np.eye(10))
    assert is_regular(minimal)[0]
