"""Discrete-time Lemma 3.1: known answers (the Cayley transform of the problem, the limit
dt → 0), certification in discrete time, free gains, loop shift, disc pole regions."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.runtime import DiscreteController
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.systems.plant import Plant
from oscillator_case import oscillator


def _discrete_plant(seed: int, dt: float = 0.1, D: bool = False, sensor_fault=False) -> Plant:
    """A small random discrete plant (n = 3, nu = 1, nd = 1, nf = 1, ny = 2, nz = 2), one
    unstable mode; ``sensor_fault``: the fault enters the measurements only (``Bf = 0``)."""
    rng = np.random.default_rng(seed)
    r = rng.standard_normal
    q, _ = np.linalg.qr(r((3, 3)))
    A = q @ np.diag([1.2, 0.5, -0.3]) @ q.T
    return Plant(
        A,
        r((3, 1)),
        r((3, 1)),
        0 * r((3, 1)) if sensor_fault else r((3, 1)),
        r((2, 3)),
        0.3 * r((2, 1)) if D else np.zeros((2, 1)),
        0.2 * r((2, 1)),
        r((2, 1)),
        r((2, 3)),
        np.array([[0.0], [1.0]]),
        np.zeros((2, 1)),
        name=f"d{seed}",
        dt=dt,
    )


def _cayley_plant(p: Plant) -> Plant:
    """The continuous plant with G_c(s) = G_d((1 + s)/(1 - s)) on every channel (the bilinear
    transform, which preserves every H∞ norm and maps controllers one to one). Eq. (2) has no
    f → z feedthrough, and the transform would create one (``-Cz (I + A)⁻¹ Bf``) unless
    ``Bf = 0``: only sensor faults are transformed exactly."""
    assert not np.any(p.Bf)
    n = p.n
    b = np.hstack([p.B, p.Bd, p.Bf])
    c = np.vstack([p.C, p.Cz])
    d = np.block([[p.D, p.Dd, p.Df], [p.Dz, p.Dzd, np.zeros((p.nz, p.nf))]])
    plus = np.eye(n) + p.A
    ac = np.linalg.solve(plus, p.A - np.eye(n))
    bc = np.sqrt(2) * np.linalg.solve(plus, b)
    cc = np.sqrt(2) * np.linalg.solve(plus.T, c.T).T
    dc = d - c @ np.linalg.solve(plus, b)
    nu, nd, ny = p.nu, p.nd, p.ny
    cols = (slice(0, nu), slice(nu, nu + nd), slice(nu + nd, None))
    return Plant(
        ac,
        bc[:, cols[0]],
        bc[:, cols[1]],
        bc[:, cols[2]],
        cc[:ny],
        dc[:ny, cols[0]],
        dc[:ny, cols[1]],
        dc[:ny, cols[2]],
        cc[ny:],
        dc[ny:, cols[0]],
        dc[ny:, cols[1]],
        name="cayley",
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_gamma_min_equals_that_of_the_cayley_transformed_continuous_problem(seed):
    p = _discrete_plant(seed, sensor_fault=True)
    discrete = synthesize(p)
    continuous = synthesize(_cayley_plant(p), method="lmi")
    # and by a second algorithm: the Riccati γ-iteration (the problem is regular)
    riccati = synthesize(_cayley_plant(p), method="riccati")
    assert discrete.time_domain == "discrete" and discrete.dt == p.dt
    assert "discrete time, dt = 0.1 s" in discrete.summary()
    assert discrete.gamma_min == pytest.approx(continuous.gamma_min, rel=2e-3)
    assert discrete.gamma_min == pytest.approx(riccati.gamma_min, rel=2e-3)
    assert discrete.certified and discrete.certificate.dt == p.dt
    assert discrete.gamma_verified <= discrete.gamma * (1 + 1e-3)


def _closed_loop_sweep(p: Plant, k: DiscreteController) -> tuple[float, float]:
    """Spectral radius and peak σ̄ of T_inf over a dense unit-circle grid, the loop formed by
    explicit block formulas (D = 0, so u = Ĉ x̂ + D̂ C x + D̂ (Dd d + Df f))."""
    m = k.matrices()
    dh, c = m["d"], m["c"]
    a_cl = np.block(
        [
            [p.A + p.B @ dh @ p.C, p.B @ c],
            [m["b_u"] @ dh @ p.C + m["b_y"] @ p.C, m["a"] + m["b_u"] @ c],
        ]
    )
    w_y = np.hstack([p.Dd, p.Df])
    b_cl = np.vstack([np.hstack([p.Bd, p.Bf]) + p.B @ dh @ w_y, (m["b_u"] @ dh + m["b_y"]) @ w_y])
    r_x = np.hstack([(m["d_ry"] + m["d_ru"] @ dh) @ p.C, m["c_r"] + m["d_ru"] @ c])
    c_cl = np.vstack([np.hstack([p.Cz + p.Dz @ dh @ p.C, p.Dz @ c]), r_x])
    e_w = (m["d_ry"] + m["d_ru"] @ dh) @ w_y - np.hstack([np.zeros((p.nf, p.nd)), np.eye(p.nf)])
    d_cl = np.vstack([np.hstack([p.Dzd, np.zeros((p.nz, p.nf))]) + p.Dz @ dh @ w_y, e_w])
    radius = np.max(np.abs(np.linalg.eigvals(a_cl)))
    peak = 0.0
    for t in np.linspace(0, np.pi, 4001):
        g = c_cl @ np.linalg.solve(np.exp(1j * t) * np.eye(a_cl.shape[0]) - a_cl, b_cl) + d_cl
        peak = max(peak, np.linalg.norm(g, 2))
    return float(radius), float(peak)


def test_the_design_is_a_discrete_controller_certified_by_an_independent_sweep():
    p = _discrete_plant(2)
    design = synthesize(p)
    assert isinstance(design.controller, DiscreteController) and design.controller.dt == p.dt
    radius, peak = _closed_loop_sweep(p, design.controller)
    assert radius < 1
    assert peak <= design.gamma * (1 + 1e-6)
    assert design.gamma_verified == pytest.approx(peak, rel=2e-3)
    assert np.all(np.abs(design.closed_loop_poles) < 1)
    assert design.fastest_mode > 0


def test_free_gains_leave_the_closed_loop_unchanged():
    p = _discrete_plant(3)
    rng = np.random.default_rng(9)
    plain = synthesize(p, backoff=0.01)
    n = plain.controller.n
    b_u, d_ru = rng.standard_normal((n, 1)), rng.standard_normal((1, 1))
    gains = synthesize(p, backoff=0.01, b_u=b_u, d_ru=d_ru)
    np.testing.assert_allclose(gains.controller.b_u, b_u)
    np.testing.assert_allclose(gains.controller.d_ru, d_ru)
    assert not np.allclose(gains.controller.a, plain.controller.a)
    assert gains.gamma_verified == pytest.approx(plain.gamma_verified, rel=1e-6)
    assert _closed_loop_sweep(p, gains.controller)[1] == pytest.approx(
        _closed_loop_sweep(p, plain.controller)[1], rel=1e-6
    )


def test_loop_shift_for_a_measurement_feedthrough():
    p = _discrete_plant(4, D=True)
    design = synthesize(p)
    assert design.certified
    assert design.diagnostics.loop_shift_margin < 1
    # the shifted controller is certified on the plant with D = 0
    from fdcontrol.analysis.certify import certify

    shifted = certify(p.replace(D=np.zeros_like(p.D)), design.diagnostics.shifted_controller)
    assert shifted.gamma_verified == pytest.approx(design.gamma_verified, rel=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "bound"), [({"radius": 0.45}, 0.45), ({"alpha": 8.0}, np.exp(-0.8))]
)
def test_disc_pole_regions_are_respected(kwargs, bound):
    p = _discrete_plant(5)
    free = synthesize(p)
    assert np.max(np.abs(free.closed_loop_poles)) > bound  # the region is active
    design = synthesize(p, **kwargs)
    assert np.max(np.abs(design.closed_loop_poles)) <= bound * (1 + 1e-6)
    assert design.gamma_min >= free.gamma_min * (1 - 1e-4)
    assert design.certified


def test_gamma_tends_to_the_continuous_gamma_as_dt_tends_to_zero():
    # A continuous plant sampled fast: the per-sample problem approaches the continuous one.
    cont = oscillator(1.0, 0.1)
    gamma_c = synthesize(cont, method="lmi").gamma_min
    gaps = [abs(synthesize(cont.discretize(dt)).gamma_min - gamma_c) for dt in (0.1, 0.01, 1e-3)]
    assert gaps[2] < gaps[0]
    assert gaps[2] <= 0.01 * gamma_c


def _delta_poles(p: Plant, k: DiscreteController) -> np.ndarray:
    """``δ = (z - 1)/dt`` for the closed-loop poles ``z``, the loop formed by explicit block
    formulas (:func:`_closed_loop_sweep`'s), not by the certificate."""
    m = k.matrices()
    dh, c = m["d"], m["c"]
    a_cl = np.block(
        [
            [p.A + p.B @ dh @ p.C, p.B @ c],
            [m["b_u"] @ dh @ p.C + m["b_y"] @ p.C, m["a"] + m["b_u"] @ c],
        ]
    )
    return (np.linalg.eigvals(a_cl) - 1.0) / p.dt


def test_delta_disc_rho_is_respected():
    p = _discrete_plant(5)
    free = synthesize(p)
    rho = 4.0  # |z - 1| <= rho dt = 0.4
    assert np.max(np.abs(_delta_poles(p, free.controller))) > rho  # the region is active
    design = synthesize(p, rho=rho, alpha=0.5)
    delta = _delta_poles(p, design.controller)
    assert np.max(np.abs(delta)) <= rho * (1 + 1e-6)
    assert np.max(np.abs(1.0 + p.dt * delta)) <= np.exp(-0.5 * p.dt) * (1 + 1e-6)
    assert design.gamma_min >= free.gamma_min * (1 - 1e-4)
    assert design.certified


def test_delta_sector_min_damping_is_respected():
    p = _discrete_plant(6)
    zeta = 0.9
    slope = np.tan(np.arccos(zeta))
    free = synthesize(p)
    d_free = _delta_poles(p, free.controller)
    assert np.any(np.abs(d_free.imag) > slope * -d_free.real)  # the region is active
    design = synthesize(p, min_damping=zeta)
    delta = _delta_poles(p, design.controller)
    assert np.all(np.abs(delta.imag) <= slope * -delta.real + 1e-6 * np.abs(delta))
    assert design.certified


def test_gamma_with_alpha_and_rho_tends_to_the_continuous_gamma():
    # rho = 3 is active here: without it γ_min = 1 and the poles reach |λ| = 14
    cont = oscillator(10.0, 0.3)
    region = {"alpha": 0.5, "rho": 3.0}
    gamma_c = synthesize(cont, **region).gamma_min
    assert gamma_c > 1.1
    gaps = [
        abs(synthesize(cont.discretize(dt), **region).gamma_min - gamma_c)
        for dt in (0.1, 0.01, 1e-3)
    ]
    assert gaps[2] < gaps[0]
    assert gaps[2] <= 0.01 * gamma_c


def test_stabilizing_b_u_makes_the_observer_schur():
    p = _discrete_plant(7)
    design = synthesize(p, b_u="stabilizing")
    plain = synthesize(p)
    k = design.controller
    assert np.max(np.abs(np.linalg.eigvals(k.a))) < 1
    assert design.gamma_verified == pytest.approx(plain.gamma_verified, rel=1e-3)


def test_options_of_one_time_domain_are_refused_in_the_other():
    p = _discrete_plant(6)
    with pytest.raises(errors.ParameterError, match="discrete"):
        synthesize(p, method="riccati")
    with pytest.raises(errors.ParameterError, match="discrete"):
        synthesize(p, options=SynthesisOptions(max_speed=100.0))
    with pytest.raises(errors.ParameterError, match="radius"):
        synthesize(p.replace(dt=None), radius=0.5)
    with pytest.raises(errors.ParameterError, match="radius"):
        synthesize(p, radius=1.5)
