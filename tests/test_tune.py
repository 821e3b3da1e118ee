"""The tuner (fdcontrol.tune) and its pieces, against independent computations.

The closed loop of the linear fractional map is compared with the signal-equation closed loop
of fdcontrol.systems.closed_loop; every gradient with central finite differences; the goals'
certificates with dense frequency sweeps, the other Gramian and numpy's eigenvalues; tuned
designs with synthesize's γ on the same plant, and constraints with the poles computed again.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fdcontrol
from fdcontrol import errors
from fdcontrol.runtime.controller import io_controller
from fdcontrol.synthesis.problem import Problem
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.examples import mass_spring
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning import (
    ControllerPoles,
    Family,
    Gain,
    Poles,
    ScheduledController,
    TuningError,
    Variance,
    loops,
    tune,
)
from fdcontrol.tuning.evaluate import GoalOnPlant, SignalNames, channel_problem, pole_margins
from fdcontrol.tuning.reduce import balanced_truncation
from fdcontrol.tuning.schedule import hat_weights


def random_plant(seed: int, n: int = 3, feedthrough: bool = True, dt=None) -> Plant:
    rng = np.random.default_rng(seed)
    g = rng.standard_normal
    plant = Plant(
        A=g((n, n)) - 2.0 * np.eye(n),
        B=g((n, 2)),
        Bd=g((n, 2)),
        Bf=g((n, 1)),
        C=g((3, n)),
        D=0.2 * g((3, 2)) if feedthrough else np.zeros((3, 2)),
        Dd=g((3, 2)),
        Df=g((3, 1)),
        Cz=g((2, n)),
        Dz=g((2, 2)),
        Dzd=0.1 * g((2, 2)),
        name=f"random {seed}",
    )
    return plant if dt is None else plant.discretize(dt)


def random_controller(seed: int, nk: int, ny: int = 3, nu: int = 2, nr: int = 1, dt=None):
    rng = np.random.default_rng(seed)
    g = rng.standard_normal
    a = g((nk, nk)) - 3.0 * np.eye(nk) if dt is None else 0.3 * g((nk, nk))
    return loops.ControllerMatrices(
        A=a, B=g((nk, ny)), C=0.3 * g((nu + nr, nk)), D=0.2 * g((nu + nr, ny))
    )


def response_of(a, b, c, d, omegas, dt=None):
    out = []
    for w in omegas:
        p = 1j * w if dt is None else np.exp(1j * w * dt)
        out.append(c @ np.linalg.solve(p * np.eye(a.shape[0]) - a, b) + d)
    return np.array(out)


# ------------------------------------------------------------------------- the closed loop
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_fractional_map_is_the_signal_equation_closed_loop(seed):
    plant = random_plant(seed)
    k = random_controller(seed + 10, nk=4)
    nu = plant.nu
    controller = io_controller(a=k.A, b_y=k.B, c=k.C[:nu], d=k.D[:nu], c_r=k.C[nu:], d_ry=k.D[nu:])
    reference = closed_loop(plant, controller)
    loop = loops.close(loops.loop_map(Problem.from_plant(plant), 4), k)
    omegas = np.array([0.0, 0.3, 2.0, 17.0])
    got = response_of(*loop.system, omegas)
    want = response_of(reference.A, reference.B, reference.C, reference.D, omegas)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(loop.A)), np.sort_complex(reference.poles()), rtol=1e-9
    )


def test_the_response_by_hessenberg_form_equals_dense_solves():
    loop = loops.close(
        loops.loop_map(Problem.from_plant(random_plant(3)), 3), random_controller(4, 3)
    )
    omegas = np.logspace(-2, 2, 7)
    np.testing.assert_allclose(
        loops.response(loop, omegas, None),
        response_of(*loop.system, omegas),
        rtol=1e-10,
        atol=1e-12,
    )


def _fd(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[idx] = h
        g[idx] = (f(x + e) - f(x - e)) / (2 * h)
    return g


def _value_of(kind, problem, k0: loops.ControllerMatrices, dt, omega=0.7):
    nv, ny = k0.shape
    m = loops.loop_map(problem, k0.n)

    def f(stacked):
        loop = loops.close(m, loops.ControllerMatrices.from_stacked(stacked, nv, ny))
        if kind == "sigma":
            return loops.sigma_gradient(loop, omega, dt)[0]
        if kind == "h2":
            return loops.h2_value_gradient(loop, dt)[0]
        lam = np.linalg.eigvals(loop.A)
        return float(np.max(lam.real))

    def grad(stacked):
        loop = loops.close(m, loops.ControllerMatrices.from_stacked(stacked, nv, ny))
        if kind == "sigma":
            return loops.pullback(loop, loops.sigma_gradient(loop, omega, dt)[1])
        if kind == "h2":
            return loops.pullback(loop, loops.h2_value_gradient(loop, dt)[1])
        lam, x, y = loops.eigenvalue_gradients(loop.A)
        i = int(np.argmax(lam.real))
        g_a = loops.eigen_direction(x[:, i], y[:, i]).real
        return loops.pullback(loop, loops.grad_s_of(loop, g_a=g_a))

    return f, grad


@pytest.mark.parametrize("kind", ["sigma", "h2", "eig"])
@pytest.mark.parametrize("dt", [None, 0.05])
def test_every_gradient_matches_finite_differences(kind, dt):
    plant = random_plant(5, dt=dt, feedthrough=True)
    problem = Problem.from_plant(plant)
    if kind == "h2" and dt is None:  # a continuous H2 norm needs no feedthrough w -> ζ
        problem = channel_problem(problem, [0, 1], [0, 1])
        problem = problem.with_matrices(
            D11=np.zeros_like(problem.D11), D21=np.zeros_like(problem.D21)
        )
    k0 = random_controller(6, 3, dt=dt)
    if kind == "h2" and dt is None:
        k0 = loops.ControllerMatrices(A=k0.A, B=k0.B, C=k0.C, D=np.zeros_like(k0.D))
    f, grad = _value_of(kind, problem, k0, dt)
    x = k0.stacked
    assert np.isfinite(f(x))
    np.testing.assert_allclose(grad(x), _fd(f, x), rtol=2e-5, atol=2e-7)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), nk=st.integers(1, 4))
def test_sigma_gradient_property_on_random_loops(seed, n, nk):
    problem = Problem.from_plant(random_plant(seed, n=n))
    k0 = random_controller(seed + 1, nk)
    f, grad = _value_of("sigma", problem, k0, None, omega=1.3)
    x = k0.stacked
    fd = _fd(f, x, 1e-6)
    scale = max(1.0, float(np.max(np.abs(fd))))
    np.testing.assert_allclose(grad(x), fd, atol=1e-5 * scale)


# ------------------------------------------------------------------------- goals
def test_a_weighted_channel_is_the_weights_times_the_channel():
    problem = Problem.from_plant(random_plant(7))
    k = random_controller(8, 3)
    w_out = (np.array([[-3.0]]), np.array([[2.0, 0.0]]), np.array([[1.5]]), np.array([[0.5, 0.0]]))
    w_in = (np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.2]]))
    rows, cols = [0, 1], [2]
    ch = loops.close(loops.loop_map(channel_problem(problem, rows, cols, w_out, w_in), 3), k)
    full = loops.close(loops.loop_map(problem, 3), k)
    for w in (0.0, 0.5, 4.0):
        t = response_of(*full.system, [w])[0][np.ix_(rows, cols)]
        wo = response_of(*w_out, [w])[0]
        wi = response_of(*w_in, [w])[0]
        np.testing.assert_allclose(response_of(*ch.system, [w])[0], wo @ t @ wi, rtol=1e-10)


def test_the_gain_certificate_agrees_with_a_dense_sweep():
    plant = mass_spring()
    design = fdcontrol.synthesize(plant)
    a, b, c, d = design.controller.io_matrices()
    k = loops.ControllerMatrices(a, b, c, d)
    goal = Gain(("d", "f"), ("z", "e"))
    ev = GoalOnPlant(goal, Problem.from_plant(plant), SignalNames.of(plant), k.n)
    cert = ev.certify(k)
    assert cert.value == pytest.approx(design.gamma_verified, rel=1e-7)
    loop = loops.close(ev.map, k)
    omegas = np.concatenate([[0.0], np.logspace(-3, 4, 4000), [cert.where]])
    sweep = np.max(np.linalg.svd(response_of(*loop.system, omegas), compute_uv=False)[:, 0])
    assert sweep <= cert.value * (1 + 1e-8) and sweep >= cert.value * (1 - 1e-4)
    value, cuts = ev.model(k, np.inf)  # the tuner's refined-grid value: a lower estimate
    assert cert.value * (1 - 1e-3) <= value <= cert.value * (1 + 1e-9) and cuts


def test_the_variance_value_is_the_rms_of_the_output_for_white_input():
    """The RMS of ``z1`` for white ``d`` of one-sided density 4 (unit²/Hz), by the spectral
    integral of fdcontrol.analysis.comfort.spectral_rms over the unweighted closed loop."""
    from fdcontrol.analysis.comfort import spectral_rms

    plant = mass_spring()
    k = loops.ControllerMatrices(*fdcontrol.synthesize(plant, alpha=0.2).controller.io_matrices())
    goal = Variance(("d",), ("z1",), density=4.0)
    ev = GoalOnPlant(goal, Problem.from_plant(plant), SignalNames.of(plant), k.n)
    value = ev.certify(k).value
    full = loops.close(loops.loop_map(Problem.from_plant(plant), k.n), k)
    omegas = np.linspace(0, 400, 400001)

    def zd(w):
        return loops.response(full, w, None)[:, :1, :1]

    assert value == pytest.approx(float(spectral_rms(zd, 4.0, omegas)[0]), rel=2e-3)
    model_value, cuts = ev.model(k, np.inf)
    assert model_value == pytest.approx(value, rel=1e-10) and len(cuts) == 1


@pytest.mark.parametrize("dt", [None, 0.01])
def test_pole_margins_are_the_regions(dt):
    goal = Poles(alpha=0.5, rho=10.0, min_damping=0.3)
    if dt is None:
        inside, outside = -1.0 + 1.0j, -0.2 + 5.0j
    else:
        inside, outside = np.exp((-1.0 + 1.0j) * dt), np.exp((-0.2 + 5.0j) * dt)
    assert max(c for c, _, _ in pole_margins(complex(inside), goal, dt)) < 0
    assert max(c for c, _, _ in pole_margins(complex(outside), goal, dt)) > 0


def test_unknown_signals_and_bad_goals_are_typed_errors():
    plant = mass_spring()
    with pytest.raises(errors.InputError, match="not a signal group"):
        tune(plant, [Gain(("d",), ("nowhere",))])
    with pytest.raises(errors.ParameterError, match="bound"):
        Gain(("d",), ("z",), bound=-1.0)
    with pytest.raises(errors.ParameterError, match="exactly one"):
        ControllerPoles()
    with pytest.raises(errors.ParameterError, match="at least one"):
        Poles()
    with pytest.raises(errors.ParameterError, match="goals"):
        tune(plant, [])


# ------------------------------------------------------------------------- tuning
def test_one_gain_objective_reproduces_synthesize_on_the_same_plant():
    plant = mass_spring()
    design = fdcontrol.synthesize(plant)
    tuned = tune(plant, [Gain(("d", "f"), ("z", "e"))])
    assert tuned.certified
    assert tuned.worst(0) <= design.gamma_verified * (1 + 1e-9)
    assert tuned.worst(0) >= design.gamma_verified * (1 - 1e-2)


def test_a_hard_residual_bound_trades_against_the_control_objective():
    plant = mass_spring()
    free = tune(plant, [Gain(("d",), ("z",))], max_iterations=30)
    bound = 0.25
    tuned = tune(
        plant, [Gain(("d",), ("z",)), Gain(("d", "f"), ("e",), bound=bound)], max_iterations=30
    )
    assert tuned.certified
    assert tuned.worst(1) <= bound
    # the independent norm of the delivered controller's residual channel
    loop = closed_loop(plant, tuned.controller)
    a, b, c, d = loop.block("e", "df")
    assert fdcontrol.hinf_norm(a, b, c, d) <= bound * (1 + 1e-6)
    assert tuned.worst(0) >= free.worst(0) * (1 - 1e-6)


def test_controller_poles_goal_gives_a_stable_compensator():
    plant = mass_spring()
    tuned = tune(plant, [Gain(("d", "f"), ("z", "e")), ControllerPoles(max_real=-20.0)])
    assert tuned.certified
    poles = np.linalg.eigvals(tuned.controller.io_matrices()[0])
    assert np.max(poles.real) < -20.0


def test_closed_loop_poles_goal_holds_on_the_poles_computed_again():
    plant = mass_spring()
    tuned = tune(plant, [Gain(("d", "f"), ("z", "e")), Poles(alpha=1.0, min_damping=0.4)])
    assert tuned.certified
    poles = closed_loop(plant, tuned.controller).poles()
    assert np.all(poles.real <= -1.0)
    assert np.all(-poles.real / np.abs(poles) >= 0.4 - 1e-9)


def test_an_infeasible_hard_goal_is_reported_with_the_best_point_and_the_binding_goal():
    plant = mass_spring()
    with pytest.raises(TuningError, match="Gain d,f -> e") as info:
        tune(plant, [Gain(("d",), ("z",)), Gain(("d", "f"), ("e",), bound=1e-4)], max_iterations=5)
    assert info.value.best is not None and not info.value.best.certified
    assert info.value.binding == "Gain d,f -> e"


def test_a_discrete_design_is_certified_by_the_discrete_norm():
    plant = mass_spring()
    tuned = tune(plant, [Gain(("d", "f"), ("z", "e")), ControllerPoles(max_radius=1.0)], dt=0.01)
    assert tuned.certified and tuned.controller.dt == 0.01
    loop = closed_loop(plant.discretize(0.01), tuned.controller)
    omegas = np.linspace(0, np.pi / 0.01, 3000)
    sweep = np.max(
        np.linalg.svd(response_of(loop.A, loop.B, loop.C, loop.D, omegas, 0.01), compute_uv=False)[
            :, 0
        ]
    )
    assert sweep <= tuned.worst(0) * (1 + 1e-8)
    assert np.max(np.abs(np.linalg.eigvals(tuned.controller.io_matrices()[0]))) < 1


# ------------------------------------------------------------------------- schedules
def test_hat_weights_interpolate_and_clamp():
    b = np.array([0.0, 1.0, 3.0])
    np.testing.assert_allclose(hat_weights(b, 0.5), [0.5, 0.5, 0.0])
    np.testing.assert_allclose(hat_weights(b, 2.0), [0.0, 0.5, 0.5])
    np.testing.assert_allclose(hat_weights(b, -1.0), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(hat_weights(b, 9.0), [0.0, 0.0, 1.0])
    for theta in np.linspace(-1, 4, 11):
        w = hat_weights(b, theta)
        assert w.sum() == pytest.approx(1.0) and np.all(w >= 0)


def _spring(stiffness: float) -> Plant:
    p = mass_spring()
    a = np.array(p.A, dtype=float)
    a[1, 0] = -stiffness
    return p.replace(A=a, name=f"spring {stiffness:g}")


def test_a_scheduled_controller_meets_the_goal_between_its_breakpoints():
    family = Family(build=_spring, design=(4.0, 6.25, 9.0), check=(5.0, 7.5), name="k", signal="k")
    bound = 0.3
    goals = [Gain(("d", "f"), ("z", "e")), Gain(("d", "f"), ("e",), bound=bound)]
    tuned = tune(family, goals, max_iterations=25)
    assert isinstance(tuned.controller, ScheduledController)
    assert tuned.certified
    checks = [r for r in tuned.reports if not r.design_point]
    assert {r.theta for r in checks} == {5.0, 7.5}
    # at a check point the interpolated controller is certified again from scratch
    k = tuned.controller.at(7.5)
    loop = closed_loop(_spring(7.5), k)
    a, b, c, d = loop.block("e", "df")
    assert fdcontrol.hinf_norm(a, b, c, d) <= bound * (1 + 1e-6)
    lo, hi = tuned.controller.controllers[0], tuned.controller.controllers[1]
    s = (5.1 - 4.0) / (6.25 - 4.0)
    np.testing.assert_allclose(tuned.controller.at(5.1).a, (1 - s) * lo.a + s * hi.a)


# ------------------------------------------------------------------------- reduced order
def test_balanced_truncation_error_is_within_twice_the_discarded_hankel_values():
    rng = np.random.default_rng(11)
    n = 6
    a = -np.diag(np.arange(1, n + 1, dtype=float)) + 0.1 * rng.standard_normal((n, n))
    k = loops.ControllerMatrices(
        A=a, B=rng.standard_normal((n, 2)), C=rng.standard_normal((2, n)), D=np.zeros((2, 2))
    )
    import scipy.linalg

    wc = scipy.linalg.solve_continuous_lyapunov(a, -k.B @ k.B.T)
    wo = scipy.linalg.solve_continuous_lyapunov(a.T, -k.C.T @ k.C)
    hankel = np.sqrt(np.sort(np.abs(np.linalg.eigvals(wc @ wo)))[::-1])
    r = balanced_truncation(k, 3, None)
    omegas = np.concatenate([[0.0], np.logspace(-2, 3, 2000)])
    err = response_of(k.A, k.B, k.C, k.D, omegas) - response_of(r.A, r.B, r.C, r.D, omegas)
    peak = np.max(np.linalg.svd(err, compute_uv=False)[:, 0])
    assert r.n == 3 and peak <= 2 * hankel[3:].sum() * (1 + 1e-6)
    with pytest.raises(errors.ParameterError, match="order"):
        balanced_truncation(k, -1, None)


def test_a_scheduled_start_starts_every_breakpoint_from_its_own_controller():
    # one design per breakpoint as the start: the start's certificates are those designs'
    # on their own plants (a start collapsed to one controller would not give them)
    points = (4.0, 6.25, 9.0)
    designs = tuple(fdcontrol.synthesize(_spring(k)).controller for k in points)
    start = ScheduledController(breakpoints=points, controllers=designs, parameter="k", signal="k")
    family = Family(build=_spring, design=points, name="k", signal="k")
    goal = Gain(("d", "f"), ("z", "e"))
    tuned = tune(family, [goal], start=start, max_iterations=0)
    for report in tuned.start_reports:
        k = designs[points.index(report.theta)]
        loop = closed_loop(_spring(report.theta), k)
        a, b, c, d = loop.block("ze", "df")
        assert report.value == pytest.approx(fdcontrol.hinf_norm(a, b, c, d), rel=1e-6)
    # and the delivered schedule is the start's, breakpoint by breakpoint
    for mine, theirs in zip(tuned.controller.controllers, designs, strict=True):
        np.testing.assert_allclose(mine.io_matrices()[0], theirs.io_matrices()[0], atol=1e-10)
