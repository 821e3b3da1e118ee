"""A scheduled controller through the controller file (format version 2): saved and loaded
bit-exactly, the loaded runtime the same controller, every refusal at its JSON path; files
without a schedule stay version 1."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fdcontrol import _core
from fdcontrol.controller_file import (
    DISCRETE_DESIGN,
    SCHEDULE_VERSION,
    VERSION,
    load_controller,
    parse_controller,
    save_controller,
)
from fdcontrol.errors import ControllerFileError
from fdcontrol.tuning.schedule import ScheduledController
from random_systems import random_controller
from schedule_reference import scheduled


@pytest.fixture
def sched():
    return scheduled(
        (0.0, 0.2, 0.4), dims=(3, 1, 2, 1), parameter="load", signal="load_m", unit="1"
    )


def test_a_schedule_is_saved_and_loaded_bit_exactly(tmp_path, sched):
    path = save_controller(tmp_path / "s.json", sched, provenance={"plant": "test"})
    f = load_controller(path)
    assert (f.version, f.continuous, f.discrete) == (SCHEDULE_VERSION, None, None)
    s = f.schedule
    assert (s.parameter, s.signal, s.unit, s.breakpoints) == ("load", "load_m", "1", (0, 0.2, 0.4))
    assert (s.dt, s.method) == (0.01, "zoh")
    assert f.dims == (3, 1, 2, 1)
    for form, k in zip(s.discrete, sched.controllers, strict=True):
        for name, m in k.matrices().items():
            assert np.array_equal(getattr(form, name), m), name
            assert not getattr(form, name).flags.writeable
    # The loaded runtime is the saved controller.
    y = np.random.default_rng(0).standard_normal((100, 2))
    theta = np.linspace(-0.1, 0.5, 100)
    u, r = s.runtime().run(y, theta)
    u0, r0 = sched.run(y, theta)
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(r, r0)
    # Written again, the same bytes.
    again = save_controller(tmp_path / "again.json", f)
    assert again.read_bytes() == path.read_bytes()
    assert json.loads(path.read_text())["version"] == 2


def test_a_schedule_designed_in_discrete_time_and_one_of_continuous_controllers(tmp_path):
    design = scheduled((0.0, 1.0))
    bare = [k.at_dt(k.dt) for k in design.controllers]  # method None: designed in discrete time

    class Like:
        breakpoints, controllers, parameter, signal, unit = (0.0, 1.0), bare, "p", "p", ""

    f = load_controller(save_controller(tmp_path / "d.json", Like()))
    assert f.schedule.method == DISCRETE_DESIGN
    Like.controllers = [random_controller(j, (2, 1, 1, 1)) for j in range(2)]
    with pytest.raises(ControllerFileError, match=r"`schedule.dt`: .* give discrete_dt"):
        save_controller(tmp_path / "c.json", Like())
    f = load_controller(save_controller(tmp_path / "c.json", Like(), discrete_dt=0.01))
    assert (f.schedule.method, f.schedule.dt) == ("zoh", 0.01)
    for form, k in zip(f.schedule.discrete, Like.controllers, strict=True):
        want = k.discretize(0.01)
        assert np.array_equal(form.a, want.a) and np.array_equal(form.b_y, want.b_y)
    with pytest.raises(ControllerFileError, match=r"`schedule.dt`"):
        save_controller(tmp_path / "c.json", Like(), discrete_dt=-1.0)


def test_bad_schedules_are_refused_at_their_path(tmp_path, sched):
    class Like:
        breakpoints = (0.0, 0.3, 0.2)
        controllers = sched.controllers
        parameter, signal, unit = "load", "load_m", "1"

    with pytest.raises(ControllerFileError, match=r"`schedule.breakpoints\[2\]`: is 0.2, not"):
        save_controller(tmp_path / "x.json", Like())
    assert not (tmp_path / "x.json").exists()
    Like.breakpoints = (0.0, 0.3)
    with pytest.raises(ControllerFileError, match=r"`schedule.discrete`: has 3 forms"):
        save_controller(tmp_path / "x.json", Like())
    with pytest.raises(ControllerFileError, match=r"`schedule.signal`: \"u1\" is the name of a"):
        save_controller(tmp_path / "x.json", scheduled((0.0,), signal="u1"))
    with pytest.raises(ControllerFileError, match="leave discrete_dt and method unset"):
        save_controller(tmp_path / "x.json", sched, discrete_dt=0.01)
    path = save_controller(tmp_path / "s.json", sched)
    doc = json.loads(path.read_text())
    doc["version"] = 1
    with pytest.raises(ControllerFileError, match="needs format version 2; the file says"):
        parse_controller(json.dumps(doc))
    doc["version"] = 3
    with pytest.raises(ControllerFileError, match="supports versions 1 and 2"):
        parse_controller(json.dumps(doc))


def test_files_without_a_schedule_stay_version_1(tmp_path):
    k = random_controller(3, (2, 1, 2, 1))
    path = save_controller(tmp_path / "k.json", k, discrete_dt=0.01)
    assert json.loads(path.read_text())["version"] == VERSION == 1
    f = load_controller(path)
    assert (f.version, f.schedule) == (1, None)
    assert _core.write_controller_file(f._doc()) == path.read_text()


def test_the_tuners_scheduled_controller_is_saved_and_runs_as_its_own_at(tmp_path):
    """``fdcontrol.tuning.schedule.ScheduledController`` (the tuner's result) through the file:
    the runtime steps the controller its ``at(θ)`` gives (``hat_weights``, the reference)."""
    k = scheduled((0.0, 0.25, 0.5), dims=(3, 1, 2, 2), seed=7)
    tuned = ScheduledController(
        breakpoints=k.breakpoints,
        controllers=k.controllers,
        parameter="load",
        signal="load_measured",
        unit="1",
    )
    f = load_controller(save_controller(tmp_path / "tuned.json", tuned))
    assert (f.schedule.parameter, f.schedule.signal, f.schedule.method) == (
        "load",
        "load_measured",
        "zoh",
    )
    runtime = f.schedule.runtime()
    rng = np.random.default_rng(3)
    y = rng.standard_normal((120, 2))
    theta = 0.25 + 0.4 * np.sin(np.arange(120) / 9)
    u, r = runtime.run(y, theta)
    x = np.zeros(3)
    for kk in range(120):
        m = tuned.at(theta[kk]).matrices()
        u_k = m["c"] @ x + m["d"] @ y[kk]
        r_k = m["c_r"] @ x + m["d_ru"] @ u_k + m["d_ry"] @ y[kk]
        x = m["a"] @ x + m["b_u"] @ u_k + m["b_y"] @ y[kk]
        np.testing.assert_allclose(u[kk], u_k, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r[kk], r_k, rtol=1e-12, atol=1e-12)
    assert runtime.clamped == (int(np.sum(theta < 0)), int(np.sum(theta > 0.5)))
