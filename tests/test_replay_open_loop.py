"""``fdcontrol-replay --open-loop`` (issue 26 item 5): the recorded controls ``u`` drive the
observer, ``x̂[k+1] = Ad x̂[k] + Byd y[k] + Bud u_rec[k]``, ``r[k] = c_r x̂[k] + d_ry y[k] +
d_ru u_rec[k]``, and the controller's own ``u[k] = c x̂[k] + d y[k]`` is written for
comparison. Checked against a numpy recursion of those lines, against the binding's
``run_open_loop`` bit for bit, through ``fdcontrol replay`` byte for byte, with ``--map``, and
for missing and bad ``u`` cells; a controller whose compensator is unstable diverges closed
loop on the same data and stays bounded open loop."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fdcontrol.controller_file import CusumSettings, save_controller
from fdcontrol.runtime import DiscreteController

DT = 0.01
PYTHON_REPLAY = [sys.executable, "-m", "fdcontrol.cli", "replay"]


def _controller(seed: int = 3) -> DiscreteController:
    """A discrete controller (n, nu, ny, nr) = (4, 2, 3, 2) with a stable observer (spectral
    radius of ``a`` 0.95) and an unstable compensator ``a + b_u c``."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((4, 4))
    a *= 0.95 / max(abs(np.linalg.eigvals(a)))
    k = DiscreteController(
        a=a,
        b_u=rng.standard_normal((4, 2)),
        b_y=rng.standard_normal((4, 3)),
        c=3.0 * rng.standard_normal((2, 4)),
        d=rng.standard_normal((2, 3)),
        c_r=rng.standard_normal((2, 4)),
        d_ru=rng.standard_normal((2, 2)),
        d_ry=rng.standard_normal((2, 3)),
        dt=DT,
    )
    m = k.matrices()
    assert max(abs(np.linalg.eigvals(m["a"] + m["b_u"] @ m["c"]))) > 1.0
    return k


def _reference(m: dict, y: np.ndarray, u_rec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The open-loop recursion sample by sample in numpy."""
    x = np.zeros(m["a"].shape[0])
    u_own, r = np.empty((len(y), m["c"].shape[0])), np.empty((len(y), m["c_r"].shape[0]))
    for k in range(len(y)):
        u_own[k] = m["c"] @ x + m["d"] @ y[k]
        r[k] = m["c_r"] @ x + m["d_ry"] @ y[k] + m["d_ru"] @ u_rec[k]
        x = m["a"] @ x + m["b_y"] @ y[k] + m["b_u"] @ u_rec[k]
    return u_own, r


def _csv(t, y, u, names=("u1", "u2"), cells=None) -> str:
    header = "t,y1," + names[0] + ",y2,y3," + names[1] + "\n"
    rows = []
    for i, (tk, yk, uk) in enumerate(zip(t, y.tolist(), u.tolist(), strict=True)):
        u0 = cells.get(i, repr(uk[0])) if cells else repr(uk[0])
        rows.append(f"{tk!r},{yk[0]!r},{u0},{yk[1]!r},{yk[2]!r},{uk[1]!r}\n")
    return header + "".join(rows)


@pytest.fixture
def case(tmp_path):
    k = _controller()
    ctl = save_controller(tmp_path / "ctl.json", k, cusum=[CusumSettings(), CusumSettings()])
    rng = np.random.default_rng(11)
    n = 2000
    t = [i * DT for i in range(n)]
    y = rng.standard_normal((n, 3))
    u = np.column_stack([np.sin(np.arange(n) / 30.0), rng.standard_normal(n)])
    (tmp_path / "in.csv").write_text(_csv(t, y, u))
    return k, ctl, y, u, tmp_path


def _run(command, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=120)


def _table(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.strip().splitlines()
    return lines[0].split(","), np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])


def test_open_loop_is_the_numpy_recursion_and_the_binding_bit_for_bit(case, replay_binary):
    k, ctl, y, u, tmp = case
    done = _run([str(replay_binary), "-c", ctl.name, "-i", "in.csv", "--open-loop"], tmp)
    assert done.returncode == 0, done.stderr
    header, out = _table(done.stdout)
    assert header[:5] == ["t", "u1", "u2", "r1", "r2"]
    u_ref, r_ref = _reference(k.matrices(), y, u)
    np.testing.assert_allclose(out[:, 1:3], u_ref, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(out[:, 3:5], r_ref, rtol=1e-11, atol=1e-11)
    u_own, r = k.run_open_loop(y, u)
    assert np.array_equal(out[:, 1:3], u_own) and np.array_equal(out[:, 3:5], r)
    assert "open loop (the observer driven by the recorded u1, u2)" in done.stderr
    assert "unstable" not in done.stderr
    # Closed through its own u, the same measurements diverge.
    closed = _run([str(replay_binary), "-c", ctl.name, "-i", "in.csv"], tmp)
    assert closed.returncode == 2
    assert "the controller's output is not finite" in closed.stderr
    assert "the discrete controller is unstable" in closed.stderr


def test_the_python_front_end_is_the_binary_and_map_renames_a_control(case, replay_binary):
    _, ctl, _, _, tmp = case
    args = ["-c", ctl.name, "-i", "in.csv", "--open-loop"]
    binary = _run([str(replay_binary), *args], tmp)
    python = _run([*PYTHON_REPLAY, *args], tmp)
    assert (python.returncode, python.stdout, python.stderr) == (
        binary.returncode,
        binary.stdout,
        binary.stderr,
    )
    text = (tmp / "in.csv").read_text().replace(",u2\n", ",Ur_cmd\n", 1)
    (tmp / "mapped.csv").write_text(text)
    mapped = _run(
        [*PYTHON_REPLAY, "-c", ctl.name, "-i", "mapped.csv", "--open-loop", "--map", "u2=Ur_cmd"],
        tmp,
    )
    assert mapped.returncode == 0, mapped.stderr
    assert mapped.stdout == binary.stdout


def test_missing_and_bad_u_columns_name_the_column_and_the_line(case, replay_binary):
    k, ctl, y, u, tmp = case
    text = (tmp / "in.csv").read_text()
    (tmp / "no_u2.csv").write_text(text.replace(",u2\n", ",other\n", 1))
    done = _run([str(replay_binary), "-c", ctl.name, "-i", "no_u2.csv", "--open-loop"], tmp)
    assert done.returncode == 2 and done.stdout == ""
    assert "no column `u2` (the recorded control u2 (--open-loop)) in the header" in done.stderr
    t = [i * DT for i in range(50)]
    (tmp / "bad.csv").write_text(_csv(t, y[:50], u[:50], cells={9: "oops", 20: ""}))
    done = _run([str(replay_binary), "-c", ctl.name, "-i", "bad.csv", "--open-loop"], tmp)
    assert done.returncode == 2
    assert "bad.csv line 11" in done.stderr and "u1" in done.stderr, done.stderr
    # Under hold the bad cells take the last good value: the recursion with u held.
    hold = ["--open-loop", "--on-bad-row", "hold"]
    held = _run([str(replay_binary), "-c", ctl.name, "-i", "bad.csv", *hold], tmp)
    assert held.returncode == 0, held.stderr
    u_held = u[:50].copy()
    u_held[9, 0], u_held[20, 0] = u_held[8, 0], u_held[19, 0]
    _, out = _table(held.stdout)
    r_ref = _reference(k.matrices(), y[:50], u_held)[1]
    np.testing.assert_allclose(out[:, 3:5], r_ref, rtol=1e-11, atol=1e-11)
    # The controller (not the rows) decides whether there is a u to read.
    no_u = save_controller(
        tmp / "no_u.json",
        DiscreteController(
            a=[[0.5]],
            b_u=np.zeros((1, 0)),
            b_y=[[1.0, 0.0, 0.0]],
            c=np.zeros((0, 1)),
            d=np.zeros((0, 3)),
            c_r=[[1.0]],
            d_ru=np.zeros((1, 0)),
            d_ry=[[0.0, 0.0, 0.0]],
            dt=DT,
        ),
    )
    done = _run([str(replay_binary), "-c", no_u.name, "-i", "in.csv", "--open-loop"], tmp)
    assert done.returncode == 2 and "no controls (nu = 0)" in done.stderr, done.stderr


def test_an_unstable_observer_is_warned_open_loop(tmp_path, replay_binary):
    m = _controller().matrices()
    m["a"] = m["a"] * (1.02 / 0.95)
    ctl = save_controller(tmp_path / "ctl.json", DiscreteController(**m, dt=DT))
    rng = np.random.default_rng(1)
    y, u = rng.standard_normal((20, 3)), rng.standard_normal((20, 2))
    (tmp_path / "in.csv").write_text(_csv([i * DT for i in range(20)], y, u))
    done = _run([str(replay_binary), "-c", ctl.name, "-i", "in.csv", "--open-loop"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "warning: the observer is unstable (spectral radius of Ad 1.02" in done.stderr


def _track_and_noise(tmp_path, replay_binary, seconds: float) -> None:
    """The paper design at 1 kHz (``tests/data/railway_paper_1khz.json``: the discrete form
    of ``design_for_rate(paper_plant(), 1e-3)``; compensator spectral radius 1.464, observer
    below 1) on ``seconds`` of the loaded vehicle's closed loop with track at a duty-cycle
    speed and sensor noise (``fdcontrol_railway.fleet_sim``), y and the recorded u written as
    CSV: open loop, the replay is finite, equals the binding's run bit for bit, and its
    residual is the closed loop's own (the recorded u is the controller's)."""
    pa = pytest.importorskip("pyarrow")
    pacsv = pytest.importorskip("pyarrow.csv")
    fleet_sim = pytest.importorskip("fdcontrol_railway.fleet_sim")
    from fdcontrol.controller_file import load_controller
    from fdcontrol.systems.simulation import runtime_loop

    path = Path(__file__).parent / "data" / "railway_paper_1khz.json"
    file = load_controller(path)
    k = DiscreteController(**file.discrete.matrices(), dt=file.discrete.dt)
    m = k.matrices()
    assert max(abs(np.linalg.eigvals(m["a"] + m["b_u"] @ m["c"]))) > 1.4
    assert max(abs(np.linalg.eigvals(m["a"]))) < 1.0
    dt = 1e-3
    n = round(seconds / dt)
    rng = np.random.default_rng(26)
    d = fleet_sim.disturbance(fleet_sim.speed_profile(n, dt, 55.0, rng), dt, rng)
    loop = runtime_loop(fleet_sim.noisy_plant(0.1), k, dt, "zoh")
    _, _, _, y, u, r_loop = loop.run(d, np.zeros((n, 2)))
    names = [s.name for s in file.signals.y]
    controls = [s.name for s in file.signals.u]
    columns = {"t": np.arange(n) * dt}
    columns.update({name: y[:, i] for i, name in enumerate(names)})
    columns.update({name: u[:, i] for i, name in enumerate(controls)})
    pacsv.write_csv(pa.table(columns), tmp_path / "in.csv")
    done = subprocess.run(
        [str(replay_binary), "-c", str(path), "-i", "in.csv", "-o", "out.csv", "--open-loop"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert done.returncode == 0, done.stderr
    assert f"{n} rows" in done.stderr, done.stderr
    table = pacsv.read_csv(tmp_path / "out.csv")
    got = np.column_stack([table.column(i).to_numpy() for i in range(1, 5)])
    assert np.isfinite(got).all()
    rows = pacsv.read_csv(tmp_path / "in.csv")
    y_in = np.column_stack([rows.column(c).to_numpy() for c in names])
    u_in = np.column_stack([rows.column(c).to_numpy() for c in controls])
    u_own, r = k.run_open_loop(y_in, u_in)
    assert np.array_equal(got, np.hstack([u_own, r]))
    np.testing.assert_allclose(r, r_loop, rtol=0, atol=1e-9 * max(1.0, abs(r_loop).max()))


def test_a_minute_of_track_and_noise_with_recorded_u_replays_as_in_process(tmp_path, replay_binary):
    _track_and_noise(tmp_path, replay_binary, 60.0)


@pytest.mark.skipif(
    os.environ.get("FDCONTROL_SLOW") != "1",
    reason="slow (about 10 min on a loaded 2-core machine): set FDCONTROL_SLOW=1",
)
def test_an_hour_of_track_and_noise_with_recorded_u_replays_finite(tmp_path, replay_binary):
    """3.6e6 rows at 1 kHz (issue 26: a 1 h stream replays to finite outputs, equal to the
    in-process run)."""
    _track_and_noise(tmp_path, replay_binary, 3600.0)
