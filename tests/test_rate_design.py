"""The runtime design for a rate (paper/rate_design.py), its reuse by the sample-rate table and
its controller file in ``fdcontrol evaluate``, on the small oscillator (fast)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from fdcontrol import errors
from fdcontrol.controller_file import DISCRETE_DESIGN, load_controller
from fdcontrol.runtime import DiscreteController
from fdcontrol_railway import rate_design
from fdcontrol_railway.studies import rates
from fdcontrol_railway.studies.evaluation import setup_from_file
from oscillator_case import oscillator

DT = 0.05


@pytest.fixture(scope="module")
def made():
    design = rate_design.design_for_rate(oscillator(), DT)
    return rate_design.rate_design_section(design, seconds=1.0)


def test_the_options_of_a_rate_design_are_the_runtime_options_less_the_unsupported():
    options = rate_design.rate_options()
    for name, value in rate_design.RUNTIME_OPTIONS.items():
        assert options.get(name, "left out") == (
            "left out" if name in rate_design.NOT_IN_DISCRETE else value
        )


def test_the_design_for_a_rate_is_a_certified_discrete_design_at_that_rate(made):
    design = made.design
    assert design.dt == DT and design.certified
    assert isinstance(design.controller, DiscreteController) and design.controller.dt == DT
    assert made.rate_hz == pytest.approx(1 / DT)
    assert made.left_out == list(rate_design.NOT_IN_DISCRETE)
    assert design.options.alpha == rate_design.ALPHA
    if "rho" not in rate_design.NOT_IN_DISCRETE:
        assert design.options.rho == rate_design.RHO
    if "b_u" not in rate_design.NOT_IN_DISCRETE:  # a Schur observer on measured data
        assert made.observer_spectral_radius < 1
    assert design.options.method == "lmi" and design.options.backend == "cvxpy"


def _sampled_loop(plant, k: DiscreteController, dt: float) -> np.ndarray:
    """Transition matrix of the continuous plant under ZOH with ``k``, from scipy's ZOH and
    the loop equations written out (no feedthrough in y: D = 0)."""
    n = plant.A.shape[0]
    phi, gamma, *_ = scipy.signal.cont2discrete(
        (plant.A, plant.B, np.eye(n), np.zeros((n, plant.B.shape[1]))), dt, method="zoh"
    )
    # u = Ĉ x̂ + D̂ y, y = C x
    u_x = np.hstack([k.d @ plant.C, k.c])
    top = np.hstack([phi, np.zeros((n, k.n))]) + gamma @ u_x
    bottom = np.hstack([k.b_y @ plant.C, k.a]) + k.b_u @ u_x
    return np.vstack([top, bottom])


def test_the_section_reads_the_sampled_data_loop_and_the_controller_right(made):
    k = made.design.controller
    radius = np.max(np.abs(np.linalg.eigvals(_sampled_loop(oscillator(), k, DT))))
    assert made.closed_loop_spectral_radius == pytest.approx(radius, rel=1e-9)
    assert made.closed_loop_decay_rate == pytest.approx(-np.log(radius) / DT, rel=1e-9)
    assert made.closed_loop_decay_rate >= rate_design.ALPHA * (1 - 1e-6)
    io = k.a + k.b_u @ k.c
    assert made.controller_spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(io))))
    assert made.observer_spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(k.a))))
    assert made.seconds == 1.0 and made.options == rate_design.rate_options()


def _scenario(dt: float, seconds: float = 8.0):
    """A step fault at 2 s and a seeded random disturbance, one channel each."""
    t = np.arange(round(seconds / dt)) * dt
    d = np.random.default_rng(0).standard_normal((t.size, 1))
    return t, d, (t >= 2.0).astype(float)[:, None]


def test_a_rate_row_uses_the_design_it_is_given(made, monkeypatch):
    def no_design(plant, dt):
        raise AssertionError("designed again")

    monkeypatch.setattr(rates, "design_for_rate", no_design)
    row, design = rates.discrete_row(oscillator(), DT, _scenario(DT), made.design)
    assert design is made.design and row.error is None
    assert row.gamma_discrete == made.gamma_verified
    assert row.design_seconds == made.design.diagnostics.timings["total"]
    assert row.stable and row.spectral_radius == pytest.approx(made.closed_loop_spectral_radius)
    # the sampled-data norm includes the inter-sample response: not below the per-sample γ
    assert row.sampled_data_norm >= row.gamma_discrete * (1 - 1e-6)


def test_a_rate_row_without_a_design_makes_one(made, monkeypatch):
    asked: list[float] = []

    def design_for_rate(plant, dt):
        asked.append(dt)
        return made.design

    monkeypatch.setattr(rates, "design_for_rate", design_for_rate)
    row, design = rates.discrete_row(oscillator(), DT, _scenario(DT))
    assert asked == [DT] and design is made.design and row.error is None


def test_fdcontrol_evaluate_runs_a_discrete_design_file_at_its_own_rate(made, tmp_path):
    path = made.design.save(tmp_path / "k.json")
    saved = load_controller(path).discrete
    assert saved.method == DISCRETE_DESIGN
    setup = setup_from_file(path, dt=DT, plant=oscillator())
    assert isinstance(setup.controller, DiscreteController) and setup.dt == DT
    for name, matrix in made.design.controller.matrices().items():
        np.testing.assert_array_equal(setup.controller.matrices()[name], matrix, err_msg=name)
    with pytest.raises(errors.ParameterError, match="designed for dt"):
        setup_from_file(path, dt=1e-3, plant=oscillator())


def test_a_file_with_a_continuous_form_still_runs_it_at_the_dt_asked(tmp_path):
    from fdcontrol.synthesis.synthesize import synthesize

    design = synthesize(oscillator(), alpha=rate_design.ALPHA, method="lmi", backoff=0.01)
    path = design.save(tmp_path / "k.json", discrete_dt=DT)
    setup = setup_from_file(path, dt=2e-3, plant=oscillator())
    assert setup.dt == 2e-3 and not isinstance(setup.controller, DiscreteController)
    np.testing.assert_array_equal(setup.controller.a, design.controller.a)


def test_replay_applies_no_sample_time_rule_to_a_discrete_design(made, tmp_path, replay_binary):
    import subprocess

    from fdcontrol.controller_file import save_controller

    k = made.design.controller
    assert made.controller_fastest_mode * DT > 0.05  # the rule would warn for a discretisation
    rows = ["t,y1,y2"] + [f"{i * DT!r},0.0,0.0" for i in range(20)]
    csv = "\n".join(rows) + "\n"

    def warnings(path) -> list[str]:
        out = subprocess.run(
            [replay_binary, "--controller", path, "--input", "-"],
            input=csv,
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, out.stderr
        return [line for line in out.stderr.splitlines() if "too slow" in line]

    assert warnings(made.design.save(tmp_path / "designed.json")) == []
    zoh = DiscreteController(**k.matrices(), dt=DT, method="zoh")
    assert len(warnings(save_controller(tmp_path / "zoh.json", zoh))) == 1
