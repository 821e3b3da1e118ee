"""The discrete closed loop keeps its sample time (issue 30, item 1): its python-control, scipy
and ``.mat`` forms are discrete, it equals ``control.interconnect`` of the same parts, and the
plots draw it from the discrete response (σ̄ up to Nyquist, z-poles with the unit circle)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import scipy.io

import fdcontrol
from fdcontrol import errors, plots
from fdcontrol.analysis.discrete_norms import dhinf_norm
from test_plots import _lines, _plant_and_controller

control = pytest.importorskip("control")

DT = 0.01


def _discrete_pair(seed: int = 0):
    plant, controller = _plant_and_controller(seed)
    return plant.discretize(DT), controller.discretize(DT)


def _interconnected(pd, kd):
    """``T_inf`` (9) by python-control: plant, controller and ``e = r - f`` joined by name."""
    sums = [
        control.summing_junction(inputs=[f"r_{f}", f"-{f}"], output=f"e_{f}", dt=pd.dt)
        for f in pd.fault_names
    ]
    return control.interconnect(
        [pd.to_control(), kd.to_control(plant=pd), *sums],
        inplist=list(pd.disturbance_names + pd.fault_names),
        outlist=list(pd.regulated_names) + [f"e_{f}" for f in pd.fault_names],
    )


def test_the_discrete_loop_keeps_dt_and_equals_control_interconnect():
    pd, kd = _discrete_pair()
    loop = fdcontrol.closed_loop(pd, kd)
    system = loop.to_control()
    assert loop.dt == DT and system.dt == DT and loop.to_scipy().dt == DT
    reference = _interconnected(pd, kd)
    assert reference.dt == DT
    omega = np.geomspace(0.05, np.pi / DT, 60)
    ours = np.stack([system(np.exp(1j * w * DT)) for w in omega])
    theirs = np.stack([reference(np.exp(1j * w * DT)) for w in omega])
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
    # the norm of the loop is the discrete one, the peak of python-control's σ̄ on the circle
    dense = np.linspace(0.0, np.pi / DT, 4001)
    peak = max(np.linalg.norm(reference(np.exp(1j * w * DT)), 2) for w in dense)
    assert dhinf_norm(loop.A, loop.B, loop.C, loop.D) == pytest.approx(peak, rel=1e-3)


def test_the_discrete_loop_is_saved_with_its_sample_time(tmp_path):
    pd, kd = _discrete_pair(1)
    m = scipy.io.loadmat(fdcontrol.closed_loop(pd, kd).save_mat(tmp_path / "loop.mat"))
    assert m["Ts"][0, 0] == DT
    continuous, k = _plant_and_controller(1)
    m = scipy.io.loadmat(fdcontrol.closed_loop(continuous, k).save_mat(tmp_path / "c.mat"))
    assert m["Ts"][0, 0] == 0.0


def test_a_controller_of_another_time_base_is_refused():
    plant, k = _plant_and_controller(2)
    with pytest.raises(errors.TimebaseError, match=r"dt = 0\.01 s but `plant` has dt = None"):
        fdcontrol.closed_loop(plant, k.discretize(DT))
    with pytest.raises(errors.TimebaseError, match=r"dt = 0\.02 s but `plant` has dt = 0\.01"):
        fdcontrol.closed_loop(plant.discretize(DT), k.discretize(0.02))


def test_singular_values_of_a_discrete_loop_are_its_discrete_response():
    pd, kd = _discrete_pair(3)
    loop = fdcontrol.closed_loop(pd, kd)
    reference = _interconnected(pd, kd)
    fig = plots.singular_values(loop, gamma=1.0)
    lines = _lines(fig.axes[0])
    omega, sigma = lines["σ̄(T_zd)"]
    assert omega.max() < np.pi / DT and omega.size > 100
    rows, cols = range(pd.nz), range(pd.nd)
    want = [
        np.linalg.norm(np.atleast_2d(reference(np.exp(1j * w * DT)))[np.ix_(rows, cols)], 2)
        for w in omega
    ]
    np.testing.assert_allclose(sigma, want, rtol=1e-9)
    # and the whole loop's σ̄ peaks at its discrete H∞ norm, not at the continuous reading
    a, b, c, d = loop.block("ze", "df")
    dense = np.linspace(1e-3, np.pi / DT, 20001)
    assert np.max(plots.sigma_max(a, b, c, d, dense, DT)) == pytest.approx(
        dhinf_norm(a, b, c, d), rel=1e-4
    )
    assert "dt = 0.01 s" in fig.axes[0].get_title()
    plt.close(fig)


def test_pole_map_of_a_discrete_loop_is_drawn_in_the_z_plane():
    pd, kd = _discrete_pair(4)
    loop = fdcontrol.closed_loop(pd, kd)
    region = fdcontrol.PoleRegion(alpha=2.0, rho=50.0, min_damping=0.5, radius=0.99)
    fig = plots.pole_map(loop, region=region)
    ax = fig.axes[0]
    lines = _lines(ax)
    re, im = lines["closed-loop poles"]
    np.testing.assert_allclose(
        np.sort_complex(re + 1j * im), np.sort_complex(np.linalg.eigvals(loop.A))
    )
    assert np.max(np.hypot(re, im)) < 1.0  # z-poles: inside the unit circle
    ux, uy = lines["|z| = 1"]
    np.testing.assert_allclose(np.hypot(ux, uy), 1.0)
    radius = np.exp(-2.0 * DT)  # e^{-α dt} < 0.99: the smaller disc
    dx, dy = lines[f"|z| = {radius:.6g}"]
    np.testing.assert_allclose(np.hypot(dx, dy), radius)
    rx, ry = lines["|z - 1| = ρ dt = 0.5"]
    np.testing.assert_allclose(np.hypot(rx - 1.0, ry), 0.5)
    sx, sy = lines["damping ζ = 0.5 (of δ)"]
    # on the sector of δ = (z - 1)/dt, -Re δ / |δ| = ζ
    delta = (sx[1] - 1.0 + 1j * sy[1]) / DT
    assert -delta.real / abs(delta) == pytest.approx(0.5)
    assert ax.get_xlabel() == "Re z" and ax.get_ylabel() == "Im z"
    plt.close(fig)
    # an array of z-poles with dt draws the same plane; without dt, the s-plane
    fig = plots.pole_map(loop.poles(), dt=DT)
    assert fig.axes[0].get_xlabel() == "Re z"
    plt.close(fig)
    fig = plots.pole_map(fdcontrol.closed_loop(*_plant_and_controller(4)))
    assert fig.axes[0].get_xlabel() == "Re λ (1/s)"
    plt.close(fig)
