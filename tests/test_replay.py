"""fdcontrol-replay against Python: the controller file round trip through Rust is bit-exact,
and a replay equals the batch run of the same controller on the same data.

The binary is built with ``cargo build -p fdcontrol-cli`` (a no-op when up to date), so these
tests never skip silently for want of it.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fdcontrol.analysis.sampled_loop import discrete_controller
from fdcontrol.controller_file import CusumSettings, load_controller, save_controller
from fdcontrol.runtime.observer import ObserverController

ROOT = Path(__file__).resolve().parent.parent


def controller(seed: int = 7) -> ObserverController:
    """Stable ``a + b_u c``, 6 states, 3 measurements, 2 controls, 2 residuals."""
    rng = np.random.default_rng(seed)
    n, nu, ny, nr = 6, 2, 3, 2
    b_u, c = rng.normal(size=(n, nu)), rng.normal(size=(nu, n))
    a_k = -np.diag(rng.uniform(1.0, 30.0, n)) + 0.5 * rng.normal(size=(n, n))
    return ObserverController(
        a=a_k - b_u @ c,
        b_u=b_u,
        b_y=rng.normal(size=(n, ny)),
        c=c,
        d=0.1 * rng.normal(size=(nu, ny)),
        c_r=rng.normal(size=(nr, n)),
        d_ru=rng.normal(size=(nr, nu)),
        d_ry=rng.normal(size=(nr, ny)),
    )


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_python_to_rust_to_python_is_bit_exact(tmp_path, replay_binary):
    k = controller()
    # Doubles that a sloppy writer or reader would change.
    awkward = k.replace(
        a=k.a + np.diag([1e-300, -0.0, 5e-324, 0.1, 1 / 3, 2.0**-1074]),
        d=k.d * (1 + 2**-52),
    )
    src = save_controller(
        tmp_path / "python.json",
        awkward,
        discrete_dt=1 / 3000,
        signals={"y": ["y_a", ("y_b", "m/s^2"), "y_c"], "r": ["fault_1", "fault_2"]},
        cusum=[CusumSettings(sigma=0.1, h=7.5), CusumSettings(mu0=-1e-17, reset=False)],
        provenance={"gamma": 0.5123456789012345, "certified": True, "plant": "ümlaut"},
    )
    dumped = tmp_path / "rust.json"
    out = subprocess.run(
        [replay_binary, "--controller", src, "--dump-controller", dumped],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    before, after = load_controller(src), load_controller(dumped)
    for form in ("continuous", "discrete"):
        for name, value in getattr(before, form).matrices().items():
            np.testing.assert_array_equal(bits(getattr(after, form).matrices()[name]), bits(value))
    assert after.discrete.dt == before.discrete.dt == 1 / 3000
    assert after.discrete.method == "zoh"
    assert after.signals == before.signals
    assert after.cusum == before.cusum
    assert after.provenance == before.provenance
    # Rust's normalised JSON parses back to the same numbers as Python's.
    py, rs = json.loads(src.read_text()), json.loads(dumped.read_text())
    assert py == rs


def numpy_batch(k: ObserverController, dt: float, y: np.ndarray):
    """The documented recursion, independently of the Rust core."""
    ad, bud, byd = discrete_controller(k, dt)
    x = np.zeros(k.n)
    u_out, r_out = [], []
    for yk in y:
        u = k.c @ x + k.d @ yk
        r_out.append(k.c_r @ x + k.d_ru @ u + k.d_ry @ yk)
        u_out.append(u)
        x = ad @ x + bud @ u + byd @ yk
    return np.array(u_out), np.array(r_out)


def replay(binary: Path, tmp_path: Path, k: ObserverController, dt: float, y: np.ndarray):
    path = save_controller(tmp_path / "c.json", k, discrete_dt=dt)
    lines = ["t,y1,y2,y3"] + [
        ",".join(repr(float(v)) for v in (i * dt, *row)) for i, row in enumerate(y)
    ]
    out = subprocess.run(
        [binary, "--controller", path, "--input", "-", "--quiet"],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    table = np.loadtxt(out.stdout.splitlines(), delimiter=",", skiprows=1, ndmin=2)
    assert out.stdout.splitlines()[0] == "t,u1,u2,r1,r2"
    return table[:, 1:3], table[:, 3:5]


def test_replay_equals_the_numpy_batch_run(tmp_path, replay_binary):
    k, dt = controller(), 1e-3
    y = np.random.default_rng(1).normal(size=(2000, 3))
    u, r = replay(replay_binary, tmp_path, k, dt, y)
    u_ref, r_ref = numpy_batch(k, dt, y)
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(u_ref).max()))
    np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(r_ref).max()))


def test_replay_equals_the_runtime_batch_run(tmp_path, replay_binary):
    k, dt = controller(3), 1e-3
    if not hasattr(k, "discretize"):
        pytest.skip("ObserverController.discretize (issue 4, the pyo3 runtime) is not there yet")
    y = np.random.default_rng(2).normal(size=(1500, 3))
    u, r = replay(replay_binary, tmp_path, k, dt, y)
    u_ref, r_ref = k.discretize(dt).run(y)
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(u_ref).max()))
    np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(r_ref).max()))
