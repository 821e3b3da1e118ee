"""Sensor fault models in the Rust closed loop against hand computations and an independent
numpy simulation of the sampled-data loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.detection import sensor_faults as sf
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.plant import Plant
from reference_zoh import expm_zoh

DT = 0.01
N = 60


def make_pair(seed: int = 0):
    """A stable loop with feedthrough D and d, so that I - G D d changes with the gains."""
    rng = np.random.default_rng(seed)
    n, nu, nd, nf, ny, nz, nk, nr = 3, 1, 2, 1, 3, 2, 2, 2
    plant = Plant(
        A=rng.standard_normal((n, n)) - 3 * np.eye(n),
        B=rng.standard_normal((n, nu)),
        Bd=rng.standard_normal((n, nd)),
        Bf=rng.standard_normal((n, nf)),
        C=rng.standard_normal((ny, n)),
        D=0.4 * rng.standard_normal((ny, nu)),
        Dd=0.1 * rng.standard_normal((ny, nd)),
        Df=rng.standard_normal((ny, nf)),
        Cz=rng.standard_normal((nz, n)),
        Dz=rng.standard_normal((nz, nu)),
        Dzd=rng.standard_normal((nz, nd)),
    )
    controller = ObserverController(
        a=rng.standard_normal((nk, nk)) - 2 * np.eye(nk),
        b_u=rng.standard_normal((nk, nu)),
        b_y=0.3 * rng.standard_normal((nk, ny)),
        c=0.3 * rng.standard_normal((nu, nk)),
        d=0.5 * rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, nk)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
    )
    d = rng.standard_normal((N, nd))
    return plant, controller, d


def reference(p, k, d, gains, offsets):
    """Numpy sampled-data loop; sensor j reports gains[t][j] * y_j + offsets[t][j], where
    offsets may be a callable of the reports so far (stuck-at)."""
    phi, gam = expm_zoh(p.A, np.hstack([p.Bd, p.B, p.Bf]), DT)
    ad, bk = expm_zoh(k.a, np.hstack([k.b_u, k.b_y]), DT)
    x, xh = np.zeros(p.n), np.zeros(k.a.shape[0])
    ys, trues, rs = [], [], []
    for t, dk in enumerate(d):
        g = np.diag(gains[t])
        b = offsets(t, ys) if callable(offsets) else offsets[t]
        e = p.Dd @ dk
        y = np.linalg.solve(np.eye(p.ny) - g @ p.D @ k.d, g @ (p.C @ x + p.D @ k.c @ xh + e) + b)
        u = k.c @ xh + k.d @ y
        ys.append(y)
        trues.append(p.C @ x + p.D @ u + e)
        rs.append(k.c_r @ xh + k.d_ru @ u + k.d_ry @ y)
        x = phi @ x + gam @ np.concatenate([dk, u, np.zeros(p.nf)])
        xh = ad @ xh + bk @ np.concatenate([u, y])
    return np.array(ys), np.array(trues), np.array(rs)


def run(faults, seed=0):
    p, k, d = make_pair(seed)
    return sf.simulate_sensor_faults(p, k, d, DT, faults)


def test_additive_models_by_hand():
    out = run(
        [
            sf.bias(0, 0.3, 0.1, until=0.2),
            sf.drift(1, 2.0, 0.15, direction=-1),
            sf.intermittent(2, 0.5, 0.05, period=0.04, width=0.02, until=0.3),
        ]
    )
    t = np.arange(N) * DT
    fault = out.sensor_fault
    np.testing.assert_allclose(
        fault[:, 0], np.where((t >= 0.1 - 1e-12) & (t < 0.2 - 1e-12), 0.3, 0), atol=1e-12
    )
    k0 = 15
    ramp = np.where(np.arange(N) >= k0, -2.0 * (np.arange(N) - k0) * DT, 0.0)
    np.testing.assert_allclose(fault[:, 1], ramp, atol=1e-12)
    on = [(5 <= i < 30) and (i - 5) % 4 < 2 for i in range(N)]
    np.testing.assert_allclose(fault[:, 2], np.where(on, 0.5, 0.0), atol=1e-12)


def _splitmix_normals(seed: int, count: int) -> list[float]:
    """splitmix64 + Box-Muller as documented in the runtime, written out independently."""
    mask, state, out = 2**64 - 1, seed, []

    def nxt():
        nonlocal state
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)

    for _ in range(count):
        u1 = ((nxt() >> 11) + 1) / 2.0**53
        u2 = (nxt() >> 11) / 2.0**53
        out.append(math.sqrt(-2.0 * math.log(u1)) * math.cos(2 * math.pi * u2))
    return out


def test_noise_burst_is_the_documented_seeded_stream():
    out = run([sf.noise_burst(1, 0.2, 0.1, 0.4, seed=12345)])
    expected = np.zeros(N)
    expected[10:40] = 0.2 * np.array(_splitmix_normals(12345, 30))
    np.testing.assert_allclose(out.sensor_fault[:, 1], expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.sensor_fault[:, [0, 2]], 0.0, atol=1e-12)


def test_gain_error_in_closed_loop_equals_reference():
    p, k, d = make_pair()
    out = sf.simulate_sensor_faults(p, k, d, DT, [sf.gain_error(2, 1.7, 0.2, until=0.45)])
    gains = np.ones((N, p.ny))
    gains[20:45, 2] = 1.7
    y, true, r = reference(p, k, d, gains, np.zeros((N, p.ny)))
    np.testing.assert_allclose(out.sim.y, y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out.reading, true, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out.sim.r, r, rtol=1e-10, atol=1e-12)
    # The additive fault is (g - 1) y.
    np.testing.assert_allclose(out.sensor_fault[:, 2], (gains[:, 2] - 1) * true[:, 2], atol=1e-12)


def test_stuck_at_in_closed_loop_equals_reference():
    p, k, d = make_pair(1)
    out = sf.simulate_sensor_faults(p, k, d, DT, [sf.stuck_at(p.output_names[1], 0.25)])
    gains = np.ones((N, p.ny))
    gains[25:, 1] = 0.0

    def offsets(t, ys):
        b = np.zeros(p.ny)
        if t >= 25:
            b[1] = ys[24][1]
        return b

    y, true, r = reference(p, k, d, gains, offsets)
    np.testing.assert_allclose(out.sim.y, y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out.sim.r, r, rtol=1e-10, atol=1e-12)
    assert np.all(out.sim.y[25:, 1] == out.sim.y[24, 1])
    np.testing.assert_allclose(
        out.sensor_fault[:, 1], np.where(np.arange(N) >= 25, y[24, 1] - true[:, 1], 0), atol=1e-12
    )


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: sf.bias(0, -1.0, 0.1), "`size`"),
        (lambda: sf.bias(0, float("nan"), 0.1), "`size`"),
        (lambda: sf.drift(0, -0.5, 0.1), "`rate`"),
        (lambda: sf.bias(0, 1.0, -0.1), "`onset`"),
        (lambda: sf.bias(0, 1.0, float("nan")), "`onset`"),
        (lambda: sf.bias(0, 1.0, 0.2, until=0.1), "`until`"),
        (lambda: sf.gain_error(0, -1.0, 0.1), "`gain`"),
        (lambda: sf.noise_burst(0, -1.0, 0.1, 0.2), "`std`"),
        (lambda: sf.intermittent(0, 1.0, 0.1, period=0.01, width=0.02), "`width`"),
        (lambda: sf.bias(-1, 1.0, 0.1), "`sensor`"),
        (lambda: sf.bias(0, 1.0, 0.1, direction=2), "`direction`"),
    ],
)
def test_bad_constructor_arguments_are_named(build, name):
    with pytest.raises(errors.ParameterError, match=name):
        build()


@pytest.mark.parametrize(
    ("fault", "name"),
    [
        (sf.bias(3, 1.0, 0.1), r"faults\[0\]\.sensor"),
        (sf.bias("nope", 1.0, 0.1), r"faults\[0\]\.sensor"),
        (sf.bias(0, 1.0, N * DT), r"faults\[0\]\.onset"),
        (sf.stuck_at(0, 0.0), r"faults\[0\]\.onset"),
    ],
)
def test_faults_checked_against_plant_and_run_before_simulating(fault, name):
    with pytest.raises(errors.ParameterError, match=name):
        run([fault])
