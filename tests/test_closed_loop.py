"""The closed-loop interconnection against the paper's formulas (5) and a frequency-domain solve."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.analysis.norms import freqresp
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant


def _random_pair(rng, n=4, nk=3, nu=2, ny=3, nd=2, nf=2, nz=2, with_d=True):
    r = rng.standard_normal
    plant = Plant(
        A=r((n, n)),
        B=r((n, nu)),
        Bd=r((n, nd)),
        Bf=r((n, nf)),
        C=r((ny, n)),
        D=0.3 * r((ny, nu)) if with_d else np.zeros((ny, nu)),
        Dd=r((ny, nd)),
        Df=r((ny, nf)),
        Cz=r((nz, n)),
        Dz=r((nz, nu)),
        Dzd=r((nz, nd)),
    )
    controller = ObserverController(
        a=r((nk, nk)),
        b_u=r((nk, nu)),
        b_y=r((nk, ny)),
        c=r((nu, nk)),
        d=0.3 * r((nu, ny)),
        c_r=r((nf, nk)),
        d_ru=r((nf, nu)),
        d_ry=r((nf, ny)),
    )
    return plant, controller


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_matches_paper_closed_loop_formulas_for_d_zero(seed):
    p, k = _random_pair(np.random.default_rng(seed), with_d=False)
    # Eq. (5) as printed, with D = 0.
    a_cl = np.block(
        [
            [p.A + p.B @ k.d @ p.C, p.B @ k.c],
            [k.b_u @ k.d @ p.C + k.b_y @ p.C, k.a + k.b_u @ k.c],
        ]
    )
    b_cl = np.vstack([p.Bd + p.B @ k.d @ p.Dd, k.b_u @ k.d @ p.Dd + k.b_y @ p.Dd])
    f_cl = np.vstack([p.Bf + p.B @ k.d @ p.Df, k.b_u @ k.d @ p.Df + k.b_y @ p.Df])
    c_z = np.hstack([p.Cz + p.Dz @ k.d @ p.C, p.Dz @ k.c])
    c_r = np.hstack([k.d_ru @ k.d @ p.C + k.d_ry @ p.C, k.c_r + k.d_ru @ k.c])
    d_z = np.hstack([p.Dzd + p.Dz @ k.d @ p.Dd, p.Dz @ k.d @ p.Df])
    d_r = np.hstack([k.d_ru @ k.d @ p.Dd + k.d_ry @ p.Dd, k.d_ru @ k.d @ p.Df + k.d_ry @ p.Df])
    d_r[:, p.nd :] -= np.eye(p.nf)  # e = r - f, eq. (7)
    loop = closed_loop(p, k)
    np.testing.assert_allclose(loop.A, a_cl, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loop.B, np.hstack([b_cl, f_cl]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loop.C, np.vstack([c_z, c_r]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loop.D, np.vstack([d_z, d_r]), rtol=1e-12, atol=1e-12)


def _signal_solve(p, k, s: complex) -> np.ndarray:
    """T_inf(s) by solving the Laplace-domain signal equations (1)-(4) for (x, x̂, u, y, r)."""
    n, nk, nu, ny, nf, nd = p.n, k.n, p.nu, p.ny, p.nf, p.nd
    nw = nd + nf
    size = n + nk + nu + ny + nf
    ix, ik = slice(0, n), slice(n, n + nk)
    iu, iy = slice(n + nk, n + nk + nu), slice(n + nk + nu, n + nk + nu + ny)
    ir = slice(n + nk + nu + ny, size)
    lhs = np.zeros((size, size), dtype=complex)
    rhs = np.zeros((size, nw), dtype=complex)
    bw = np.hstack([p.Bd, p.Bf])
    dw = np.hstack([p.Dd, p.Df])
    lhs[ix, ix] = s * np.eye(n) - p.A
    lhs[ix, iu] = -p.B
    rhs[ix] = bw
    lhs[ik, ik] = s * np.eye(nk) - k.a
    lhs[ik, iu] = -k.b_u
    lhs[ik, iy] = -k.b_y
    lhs[iu, iu] = np.eye(nu)
    lhs[iu, ik] = -k.c
    lhs[iu, iy] = -k.d
    lhs[iy, iy] = np.eye(ny)
    lhs[iy, ix] = -p.C
    lhs[iy, iu] = -p.D
    rhs[iy] = dw
    lhs[ir, ir] = np.eye(nf)
    lhs[ir, ik] = -k.c_r
    lhs[ir, iu] = -k.d_ru
    lhs[ir, iy] = -k.d_ry
    sig = np.linalg.solve(lhs, rhs)
    z = p.Cz @ sig[ix] + p.Dz @ sig[iu] + np.hstack([p.Dzd, np.zeros((p.nz, nf))])
    e = sig[ir] - np.hstack([np.zeros((nf, nd)), np.eye(nf)])
    return np.vstack([z, e])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_matches_frequency_domain_signal_solve_with_d_nonzero(seed):
    p, k = _random_pair(np.random.default_rng(seed))
    loop = closed_loop(p, k)
    for w in (0.0, 0.37, 4.1, 90.0):
        want = _signal_solve(p, k, 1j * w)
        got = freqresp(loop.A, loop.B, loop.C, loop.D, [w])[0]
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


def test_blocks_partition_inputs_and_outputs():
    p, k = _random_pair(np.random.default_rng(1), nd=3, nf=2, nz=4)
    loop = closed_loop(p, k)
    assert loop.block("z", "d")[1].shape == (p.n + k.n, 3)
    assert loop.block("z", "f")[2].shape == (4, p.n + k.n)
    assert loop.block("e", "df")[3].shape == (2, 5)


def test_singular_algebraic_loop_is_an_error():
    p, k = _random_pair(np.random.default_rng(2), nu=1, ny=1)
    # I - d D = 0 when d = 1 / D.
    k = k.replace(d=np.array([[1.0 / p.D[0, 0]]]))
    with pytest.raises(errors.SingularMatrixError, match="I - d D"):
        closed_loop(p, k)


def test_dimension_mismatch_names_the_dimension():
    p, k = _random_pair(np.random.default_rng(3))
    wrong = k.replace(
        b_y=np.zeros((k.n, p.ny + 1)), d=np.zeros((p.nu, p.ny + 1)), d_ry=np.zeros((k.nr, p.ny + 1))
    )
    with pytest.raises(errors.ShapeError, match="ny"):
        closed_loop(p, wrong)
