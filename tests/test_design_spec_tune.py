"""The spec's ``[tune]`` (fdcontrol.spec_tuning.tuned_points): each breakpoint's weighted
design tuned on the plants at ``θ`` and ``θ ± spread``, checked by a closed-loop variance
computed here (scipy's Lyapunov solver on the loop rebuilt from the signal equations), the
worker processes against the in-process tuning, and the records against the same norms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from fdcontrol import spec_tuning
from fdcontrol.design_spec import run_spec
from fdcontrol.spec_file import build_plant, load_spec
from fdcontrol.spec_tuning import design_point, design_with_tuning, tuned_points
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.simulation import runtime_loop
from spec_builders import spring

SPEC = """
name = "springs"
[plant]
builder = "spec_builders:spring"
[operating]
parameter = "stiffness"
breakpoints = [4.0, 9.0]
{tune}
[weights]
u = 0.1
noise = [0.05, 0.05]
[[goals]]
kind = "variance"
name = "z1"
inputs = ["d"]
outputs = ["z1"]
[[goals]]
kind = "variance"
name = "e"
inputs = ["d"]
outputs = ["e_f_position"]
bound = {bound}
[[goals]]
kind = "poles"
alpha = 0.0
"""
SPREAD = 2.0


def _variance_rms(stiffness: float, controller) -> float:
    """RMS of ``e`` for the unit one-sided density on ``d`` (half the squared H2 norm)."""
    a, b, c, d = closed_loop(spring(stiffness), controller).block("e", "d")
    assert np.max(np.linalg.eigvals(a).real) < 0 and not np.any(d)
    p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return math.sqrt(float(np.trace(c @ p @ c.T)) / 2)


def _spec(tmp_path, tune: str, bound: float):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(tune=tune, bound=bound))
    return load_spec(path)


def _worst_over_spread(schedule, theta: float) -> float:
    k = schedule.at(theta)  # the breakpoint's controller, run on the plants it may meet
    return max(_variance_rms(theta + o, k) for o in (-SPREAD, 0.0, SPREAD))


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    weighted, records = design_with_tuning(_spec(tmp, "", 1.0))
    assert records == []
    # a bound the weighted design breaks at θ ± spread on both breakpoints
    bound = 0.9 * min(_worst_over_spread(weighted, t) for t in (4.0, 9.0))
    tuned_spec = _spec(tmp, f"[tune]\nspread = {SPREAD}\niterations = 12", bound)
    return weighted, bound, tuned_spec, design_with_tuning(tuned_spec)


def test_tuning_lowers_the_residual_error_on_the_plants_beside_each_breakpoint(designs):
    weighted, _, _, (tuned, records) = designs
    for theta in (4.0, 9.0):
        before, after = _worst_over_spread(weighted, theta), _worst_over_spread(tuned, theta)
        assert after < 0.97 * before, (theta, before, after)
    assert [r.theta for r in records] == [4.0, 9.0]
    assert all(r.spread == SPREAD and 1 <= r.iterations <= 12 for r in records)


def test_the_records_are_the_worst_values_over_the_three_plants(designs):
    weighted, bound, _, (tuned, records) = designs
    for r in records:
        rows = {goal: (start, end, b) for goal, start, end, b in r.rows}
        start, end, b = rows["e"]
        assert b == bound
        np.testing.assert_allclose(start, _worst_over_spread(weighted, r.theta), rtol=1e-6)
        np.testing.assert_allclose(end, _worst_over_spread(tuned, r.theta), rtol=1e-6)


def test_worker_processes_give_the_in_process_tuning(designs):
    *_, spec, _ = designs
    workers, _ = tuned_points(spec, (4.0, 9.0), workers=2)  # two worker processes
    alone, _ = tuned_points(spec, (9.0,), workers=0)  # in this process
    got, want = workers[1].matrices(), alone[0].matrices()
    assert list(got) == list(want)
    for name in got:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def test_a_builder_that_prints_does_not_break_the_workers_result(tmp_path):
    path = tmp_path / "spec.toml"
    text = SPEC.format(tune="[tune]\nspread = 1.0\niterations = 2", bound=1e3)
    path.write_text(text.replace("spec_builders:spring", "spec_builders:noisy_spring"))
    controllers, records = tuned_points(load_spec(path), (4.0, 9.0), workers=2)
    assert len(controllers) == 2 and [r.theta for r in records] == [4.0, 9.0]


def observer(spec, theta: float):
    """The spec's controller at the breakpoint ``theta``, fresh (its state at rest)."""
    return design_point(spec, theta)


def _open_loop_residuals(spec, observer_at: float, producers) -> list[np.ndarray]:
    """The fault-free residual of the spec's controller at ``observer_at`` run open loop on the
    recorded ``y``, ``u`` of loops that each ``producer`` closed on the plant there."""
    plant = build_plant(spec, observer_at)
    rng = np.random.default_rng(7)
    d = rng.standard_normal((3000, plant.nd))
    f = np.zeros((3000, plant.nf))
    residuals = []
    for producer in producers:
        _, _, _, y, u, _ = runtime_loop(plant, producer, spec.dt).run(d, f)
        residuals.append(observer(spec, observer_at).run_open_loop(y, u)[1])
    return residuals


def test_the_observer_gains_keep_the_map_and_feed_recorded_commands_to_the_state(
    tmp_path, monkeypatch
):
    path = tmp_path / "spec.toml"
    discrete = SPEC.format(tune="", bound=1e3).replace(
        "[weights]", "[design]\ndt = 0.01\n[weights]"
    )
    path.write_text(discrete)
    spec = load_spec(path)
    other = design_with_tuning(spec)[0].at(9.0)  # another controller's commands
    passive = other.with_matrices(**{k: 0 * v for k, v in other.matrices().items()})
    producers = [observer(spec, 4.0), other, passive]

    def discrepancy() -> list[float]:
        own, *foreign = _open_loop_residuals(spec, 4.0, producers)
        return [float(np.sqrt(np.mean((r - own) ** 2))) for r in foreign]

    with_gains = discrepancy()
    k = observer(spec, 4.0)
    assert np.any(k.matrices()["b_u"])
    monkeypatch.setattr(spec_tuning, "observer_free_gains", lambda k, _augmented: k)
    bare = observer(spec, 4.0)  # the weighted design as synthesize_weighted delivers it
    assert not np.any(bare.matrices()["b_u"])
    for got, want in zip(k.io_matrices(), bare.io_matrices(), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)  # the same loop
    without = discrepancy()
    # measured: 0.0040 against 0.0163 (another design's commands), 0.0205 against 0.0550
    # (none), the residual's own RMS 0.040: the discrete H∞ controller's worst-case estimate
    # also depends on u here, so the observer is not exact; on the railway it is (docs/replay.md)
    for a, b in zip(with_gains, without, strict=True):
        assert a < 0.5 * b, (with_gains, without)


def test_the_design_command_writes_what_the_tuning_did(tmp_path):
    spec_path = tmp_path / "spec.toml"
    text = SPEC.format(tune=f"[tune]\nspread = {SPREAD}\niterations = 4", bound=1e3)
    spec_path.write_text(text.replace("[weights]", "[design]\ndt = 0.01\n[weights]"))
    result = run_spec(spec_path, tmp_path / "out")
    written = json.loads(result.files["design"].read_text())["tuning"]
    assert [t["theta"] for t in written] == [4.0, 9.0]
    for entry, record in zip(written, result.tuning, strict=True):
        assert entry["iterations"] == record.iterations >= 1
        assert [g["goal"] for g in entry["goals"]] == ["z1", "e", "Poles alpha=0"]
        assert [g["tuned"] for g in entry["goals"]] == [row[2] for row in record.rows]
    report = result.files["report"].read_text()
    assert "| stiffness | goal | weighted design | tuned | bound | iterations |" in report
