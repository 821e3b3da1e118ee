"""``fdcontrol-replay`` on a scheduled controller: the parameter read from its column, the
output the numpy reference of ``schedule_reference`` (matrices interpolated, recursion
stepped), bad parameter cells under ``--on-bad-row``, clamps in the summary, and a missing
column named."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from fdcontrol.controller_file import CusumSettings, save_controller
from schedule_reference import scheduled, step_reference

B = (0.0, 0.2, 0.4)


def _csv(t, y, theta, theta_cells=None) -> str:
    cells = theta_cells or [repr(float(v)) for v in theta]
    rows = (
        f"{tk!r},{yk[0]!r},{yk[1]!r},{c}\n" for tk, yk, c in zip(t, y.tolist(), cells, strict=True)
    )
    return "t,y1,y2,load_m\n" + "".join(rows)


@pytest.fixture
def case(tmp_path):
    k = scheduled(B, dims=(3, 1, 2, 1), seed=4, parameter="load", signal="load_m", unit="1")
    ctl = save_controller(tmp_path / "sched.json", k, cusum=[CusumSettings(sigma=0.5)])
    rng = np.random.default_rng(9)
    n = 300
    t = [k_ * 0.01 for k_ in range(n)]
    y = rng.standard_normal((n, 2))
    theta = 0.2 + 0.35 * np.sin(np.arange(n) / 25) + rng.normal(0, 0.01, n)
    return k, ctl, t, y, theta, tmp_path


def _replay(binary, args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([str(binary), *args], cwd=cwd, capture_output=True, text=True, timeout=60)


def _read(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.strip().splitlines()
    return lines[0].split(","), np.array(
        [[float(c) for c in line.split(",")] for line in lines[1:]]
    )


def test_the_replay_is_the_reference_and_reports_the_clamps(case, replay_binary):
    k, ctl, t, y, theta, tmp = case
    (tmp / "in.csv").write_text(_csv(t, y, theta))
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv"], tmp)
    assert done.returncode == 0, done.stderr
    header, out = _read(done.stdout)
    assert header[:3] == ["t", "u1", "r1"]
    u_ref, r_ref = step_reference([c.matrices() for c in k.controllers], B, y, theta)
    np.testing.assert_allclose(out[:, 1:2], u_ref, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(out[:, 2:3], r_ref, rtol=1e-12, atol=1e-13)
    below, above = int(np.sum(theta < 0.0)), int(np.sum(theta > 0.4))
    assert below > 0 and above > 0
    lo, hi = float(theta.min()), float(theta.max())
    assert (
        f"parameter load (column load_m): {lo!r} .. {hi!r} 1; breakpoints 0 .. 0.4 1; "
        f"clamped: {below} rows below, {above} above"
    ) in done.stderr
    assert (
        "controller: the file's schedule on load (column load_m, 3 breakpoints 0 .. 0.4 1, zoh"
        in (done.stderr)
    )
    # The Python runtime gives the same numbers as the replay's to the printed digits.
    u, r = k.run(y, theta)
    np.testing.assert_array_equal(out[:, 1:2], u)
    np.testing.assert_array_equal(out[:, 2:3], r)


def test_a_missing_parameter_column_is_named(case, replay_binary):
    _, ctl, t, y, theta, tmp = case
    (tmp / "in.csv").write_text(_csv(t, y, theta).replace("load_m", "load", 1))
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv"], tmp)
    assert done.returncode == 2
    assert (
        "error: in.csv line 1: no column `load_m` (the scheduling parameter load) in the header "
        "[t, y1, y2, load] (read it from another column with --map load_m=COLUMN)"
    ) in done.stderr
    mapped = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv", "--map", "load_m=load"], tmp)
    assert mapped.returncode == 0, mapped.stderr


def test_a_bad_parameter_cell_is_a_bad_row(case, replay_binary):
    k, ctl, t, y, theta, tmp = case
    cells = [repr(float(v)) for v in theta]
    cells[10], cells[11] = "", "nan"
    (tmp / "in.csv").write_text(_csv(t, y, theta, cells))
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv"], tmp)
    assert done.returncode == 2
    assert "in.csv line 12, column `load_m` (4): empty cell" in done.stderr
    # hold: the last good parameter is held for the two rows.
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv", "--on-bad-row", "hold"], tmp)
    assert done.returncode == 0, done.stderr
    held = theta.copy()
    held[10] = held[11] = theta[9]
    _, out = _read(done.stdout)
    u_ref, _ = step_reference([c.matrices() for c in k.controllers], B, y, held)
    np.testing.assert_allclose(out[:, 1:2], u_ref, rtol=1e-12, atol=1e-13)
    assert "2 held" in done.stderr
    # skip: the two rows are dropped, the controller does not advance on them.
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv", "--on-bad-row", "skip"], tmp)
    keep = np.r_[0:10, 12 : len(t)]
    _, out = _read(done.stdout)
    u_ref, _ = step_reference([c.matrices() for c in k.controllers], B, y[keep], theta[keep])
    np.testing.assert_allclose(out[:, 1:2], u_ref, rtol=1e-12, atol=1e-13)
    assert "2 skipped" in done.stderr


def test_a_schedule_runs_at_its_own_sample_time_only(case, replay_binary):
    _, ctl, t, y, theta, tmp = case
    (tmp / "in.csv").write_text(_csv([2 * v for v in t], y, theta))
    done = _replay(replay_binary, ["-c", ctl.name, "-i", "in.csv"], tmp)
    assert done.returncode == 2
    assert "does not match the sample time 0.02 s" in done.stderr
