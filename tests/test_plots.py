"""fdcontrol.plots: the drawn data equals independent frequency responses (read back from the
Axes), the pole region is drawn where the design asked for it, and every function returns the
Figure and draws into a given ``ax``."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import scipy.signal

import fdcontrol
from fdcontrol import plots


def _plant_and_controller(seed: int = 0):
    rng = np.random.default_rng(seed)
    n, nu, nd, nf, ny, nz, nk = 3, 1, 2, 2, 2, 1, 2
    plant = fdcontrol.Plant(
        A=rng.normal(size=(n, n)) - 3 * np.eye(n),
        B=rng.normal(size=(n, nu)),
        Bd=rng.normal(size=(n, nd)),
        Bf=rng.normal(size=(n, nf)),
        C=rng.normal(size=(ny, n)),
        Df=rng.normal(size=(ny, nf)),
        Cz=rng.normal(size=(nz, n)),
        Dzd=rng.normal(size=(nz, nd)),
        output_names=("acc", "defl"),
        input_names=("F",),
    )
    controller = fdcontrol.ObserverController(
        a=rng.normal(size=(nk, nk)) - 4 * np.eye(nk),
        b_u=rng.normal(size=(nk, nu)),
        b_y=rng.normal(size=(nk, ny)),
        c=0.05 * rng.normal(size=(nu, nk)),
        d=0.05 * rng.normal(size=(nu, ny)),
        c_r=rng.normal(size=(nf, nk)),
        d_ru=rng.normal(size=(nf, nu)),
        d_ry=rng.normal(size=(nf, ny)),
    )
    return plant, controller


def _lines(ax) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {line.get_label(): (line.get_xdata(), line.get_ydata()) for line in ax.get_lines()}


def _scipy_response(a, b, c, d, omega) -> np.ndarray:
    """``G(jω)`` by scipy.signal's frequency response of each SISO channel, (len, p, m)."""
    g = np.empty((omega.size, c.shape[0], b.shape[1]), dtype=complex)
    for i in range(c.shape[0]):
        for j in range(b.shape[1]):
            channel = scipy.signal.StateSpace(a, b[:, [j]], c[[i]], d[[i]][:, [j]])
            g[:, i, j] = scipy.signal.freqresp(channel, w=omega)[1]
    return g


def _control_sigma(a, b, c, d, omega) -> np.ndarray:
    """σ̄ of python-control's evaluation of the state space at each ``jω`` (scipy's goes
    through transfer functions, badly conditioned for these MIMO blocks)."""
    control = pytest.importorskip("control")
    system = control.ss(a, b, c, d)
    g = np.stack([np.atleast_2d(system(1j * w)) for w in omega])
    return np.linalg.svd(g, compute_uv=False)[:, 0]


def test_singular_value_lines_equal_scipy_and_gamma_is_drawn():
    plant, controller = _plant_and_controller()
    loop = fdcontrol.closed_loop(plant, controller)
    fig, ax = plt.subplots()
    returned = plots.singular_values(loop, gamma=2.5, ax=ax)
    assert returned is fig
    lines = _lines(ax)
    assert set(lines) == {"σ̄(T_zd)", "σ̄(T_zf)", "σ̄(T_ed)", "σ̄(T_ef)", "γ = 2.5"}
    for label, (outputs, inputs) in plots.BLOCKS.items():
        omega, sigma = lines[f"σ̄({label})"]
        np.testing.assert_allclose(
            sigma, _control_sigma(*loop.block(outputs, inputs), omega), rtol=1e-9
        )
    np.testing.assert_array_equal(lines["γ = 2.5"][1], [2.5, 2.5])
    plt.close(fig)


def test_singular_value_peak_is_the_certified_norm():
    plant, controller = _plant_and_controller(1)
    loop = fdcontrol.closed_loop(plant, controller)
    a, b, c, d = loop.block("z", "d")
    norm = fdcontrol.hinf_norm(a, b, c, d)
    peak = fdcontrol.analysis.hinf_peak(a, b, c, d).frequency
    omega = np.sort(np.append(np.geomspace(1e-2, 1e3, 50), peak))
    fig = plots.singular_values(loop, omega=omega, blocks=["T_zd"])
    ((_, sigma),) = [v for k, v in _lines(fig.axes[0]).items() if k == "σ̄(T_zd)"]
    assert np.max(sigma) == pytest.approx(norm, rel=1e-8)
    plt.close(fig)


def test_controller_magnitude_equals_scipy_bode_per_channel():
    plant, controller = _plant_and_controller(2)
    fig = plots.controller_magnitude(controller, names=(plant.output_names, ("F", "r1", "r2")))
    lines = _lines(fig.axes[0])
    assert len(lines) == 2 * 3
    a, b, c, d = controller.io_matrices()
    for i, out in enumerate(("F", "r1", "r2")):
        for j, inp in enumerate(plant.output_names):
            omega, db = lines[f"{inp} → {out}"]
            h = _scipy_response(a, b[:, [j]], c[[i]], d[[i]][:, [j]], omega)[:, 0, 0]
            np.testing.assert_allclose(db, 20 * np.log10(np.abs(h)), rtol=1e-9, atol=1e-9)
    plt.close(fig)


def test_discrete_controller_magnitude_equals_scipy_dbode_below_nyquist():
    _, controller = _plant_and_controller(3)
    dt = 0.01
    discrete = controller.discretize(dt)
    fig = plots.controller_magnitude(discrete)
    lines = _lines(fig.axes[0])
    omega, db = lines["y2 → r1"]
    assert omega.max() < np.pi / dt
    a, b, c, d = discrete.io_matrices()
    system = scipy.signal.dlti(a, b[:, [1]], c[[1]], d[[1]][:, [1]], dt=dt)
    _, magnitude, _ = scipy.signal.dbode(system, w=omega * dt)  # dbode's w is rad/sample
    np.testing.assert_allclose(db, magnitude, rtol=1e-9, atol=1e-9)
    plt.close(fig)


def test_pole_map_draws_the_poles_and_the_region():
    plant, controller = _plant_and_controller(4)
    loop = fdcontrol.closed_loop(plant, controller)
    region = fdcontrol.PoleRegion(alpha=0.5, rho=20.0, min_damping=0.3)
    fig, ax = plt.subplots()
    assert plots.pole_map(loop, region=region, ax=ax) is fig
    lines = _lines(ax)
    re, im = lines["closed-loop poles"]
    np.testing.assert_allclose(
        np.sort_complex(re + 1j * im), np.sort_complex(np.linalg.eigvals(loop.A))
    )
    x, _ = lines["Re λ = -α = -0.5"]
    np.testing.assert_array_equal(x, [-0.5, -0.5])
    cx, cy = lines["|λ| = ρ = 20"]
    np.testing.assert_allclose(np.hypot(cx, cy), 20.0)
    assert np.all(cx <= 1e-12)  # the left half of the circle
    dx, dy = lines["damping ζ = 0.3"]
    # on the cone, the damping ratio -Re λ / |λ| is ζ
    np.testing.assert_allclose(-dx[1] / np.hypot(dx[1], dy[1]), 0.3)
    plt.close(fig)


def test_pole_map_without_region_draws_only_poles():
    fig = plots.pole_map(np.array([-1 + 2j, -1 - 2j, -3.0]))
    labelled = [k for k in _lines(fig.axes[0]) if not k.startswith("_")]
    assert labelled == ["closed-loop poles"]
    plt.close(fig)
