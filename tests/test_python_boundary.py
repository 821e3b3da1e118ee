"""Issue 19, the Python boundary: bad arguments give a typed fdcontrol error naming them.

Complex, object, string and masked inputs are refused (numpy alone would drop an imaginary
part with a warning, or use the hidden value of a masked entry); a non-plant given to
``synthesize`` says so; an overflow inside ``hinf_norm`` is a :class:`NumericalError`; shape
errors blame the matrix that disagrees; a string ``dt`` names ``dt``; one
``DiscreteController``, ``Cusum``, ``PlantSimulator`` or ``ClosedLoop`` can be used from
several threads.
"""

from __future__ import annotations

import threading
import warnings

import numpy as np
import pytest

import fdcontrol
from fdcontrol import _core, errors
from fdcontrol.analysis import sampled_loop as sampled
from fdcontrol.systems.simulation import runtime_loop

A = np.array([[-1.0, 0.5], [0.0, -2.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
ONE = np.ones((1, 1))
ZERO = np.zeros((1, 1))


def _controller_matrices() -> dict[str, np.ndarray]:
    return {"a": A, "b_u": B, "b_y": B, "c": C, "d": ZERO, "c_r": C, "d_ru": ZERO, "d_ry": ZERO}


def _plant(**changes) -> fdcontrol.Plant:
    matrices = {"A": A, "B": B, "Bd": B, "Bf": B, "C": C, "Cz": C, **changes}
    return fdcontrol.Plant(**matrices)


def _masked(value: np.ndarray) -> np.ma.MaskedArray:
    mask = np.zeros(np.shape(value), dtype=bool)
    mask.flat[0] = True
    return np.ma.masked_array(value, mask=mask)


BAD_VALUES = {
    "complex": (lambda m: m + 1e-3j, "complex"),
    "object": (lambda m: m.astype(object), "real numbers"),
    "string": (lambda m: m.astype(str), "real numbers"),
    "masked": (_masked, "masked"),
}

# (argument name, a call that passes the bad value as that argument)
CALLS = {
    "Plant": ("A", lambda bad: _plant(A=bad(A))),
    "Plant.Bf": ("Bf", lambda bad: _plant(Bf=bad(B))),
    "hinf_norm": ("A", lambda bad: fdcontrol.hinf_norm(bad(A), B, C, ZERO)),
    "hinf_norm.D": ("D", lambda bad: fdcontrol.hinf_norm(A, B, C, bad(ZERO))),
    "ObserverController": (
        "c_r",
        lambda bad: fdcontrol.ObserverController(**{**_controller_matrices(), "c_r": bad(C)}),
    ),
    "DiscreteController": (
        "a",
        lambda bad: fdcontrol.DiscreteController(**{**_controller_matrices(), "a": bad(A)}, dt=0.1),
    ),
    "DiscreteController.run": (
        "y",
        lambda bad: (
            fdcontrol.ObserverController(**_controller_matrices())
            .discretize(0.01)
            .run(bad(np.ones((4, 1))))
        ),
    ),
    "DiscreteController.step": (
        "y",
        lambda bad: (
            fdcontrol.ObserverController(**_controller_matrices())
            .discretize(0.01)
            .step(bad(np.ones(1)))
        ),
    ),
    "Cusum.update": ("r", lambda bad: fdcontrol.Cusum(k=0.5, h=4.0).update(bad(np.ones(1)))),
}


@pytest.mark.parametrize("kind", sorted(BAD_VALUES))
@pytest.mark.parametrize("call", sorted(CALLS))
def test_non_real_input_is_refused_naming_the_argument(call, kind):
    name, invoke = CALLS[call]
    make_bad, words = BAD_VALUES[kind]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way to the error
        with pytest.raises(errors.InputError) as info:
            invoke(make_bad)
    assert f"`{name}`" in str(info.value)
    if call not in ("Cusum.update",) or kind != "string":
        assert words in str(info.value)


def test_masked_array_without_masked_entries_is_its_data():
    plant = _plant(A=np.ma.masked_array(A, mask=False))
    np.testing.assert_array_equal(plant.A, A)


@pytest.mark.parametrize("not_a_plant", [None, "plant", 3.0, np.eye(2)])
def test_synthesize_refuses_a_non_plant(not_a_plant):
    from fdcontrol.synthesis.synthesize import synthesize

    with pytest.raises(errors.InputError, match=r"`plant` must be a fdcontrol.Plant; got"):
        synthesize(not_a_plant)


def test_closed_loop_refuses_a_non_plant_and_a_non_controller():
    controller = fdcontrol.ObserverController(**_controller_matrices())
    with pytest.raises(errors.InputError, match=r"`plant` must be a fdcontrol\.Plant"):
        fdcontrol.closed_loop(None, controller)
    with pytest.raises(errors.InputError, match=r"`controller` must be a fdcontrol\.Observer"):
        fdcontrol.closed_loop(_plant(), None)


@pytest.mark.parametrize(
    "scales",
    [(1e160, 1e160, 1e160), (1.0, 1e160, 1e160), (1e300, 1.0, 1.0)],
    ids=["all-1e160", "gain-1e320", "rates-1e300"],
)
def test_hinf_norm_overflow_is_a_numerical_error(scales):
    sa, sb, sc = scales
    with pytest.raises(errors.NumericalError, match=r"hinf_norm.*largest entry") as info:
        fdcontrol.hinf_norm(A * sa, B * sb, C * sc, ZERO)
    assert isinstance(info.value, ArithmeticError)  # what OverflowError was


def test_hinf_norm_of_large_but_representable_gain_is_exact():
    # G(s) = 1e150 / (s + 1): ‖G‖∞ = 1e150 at ω = 0 (closed form), no overflow
    norm = fdcontrol.hinf_norm(-ONE, 1e75 * ONE, 1e75 * ONE, ZERO)
    assert norm == pytest.approx(1e150, rel=1e-8)


def test_unstable_system_still_has_infinite_norm():
    assert fdcontrol.hinf_norm(ONE, ONE, ONE, ZERO) == np.inf


def test_shape_error_blames_c_r_not_d_ru():
    with pytest.raises(errors.ShapeError) as info:
        fdcontrol.ObserverController(**{**_controller_matrices(), "c_r": np.ones((2, 2))})
    message = str(info.value)
    assert message.startswith("`c_r` has shape (2, 2)")
    assert "nr = 1 from `d_ru`, `d_ry`" in message


def test_shape_error_blames_the_odd_matrix_of_a_discrete_controller():
    bad = {**_controller_matrices(), "d_ru": np.zeros((3, 1))}
    with pytest.raises(errors.ShapeError, match=r"^`d_ru` has shape \(3, 1\)"):
        fdcontrol.DiscreteController(**bad, dt=0.1)


def test_shape_error_blames_b_of_hinf_norm():
    with pytest.raises(errors.ShapeError, match=r"^`B` has shape \(3, 1\)"):
        fdcontrol.hinf_norm(A, np.ones((3, 1)), C, ZERO)


@pytest.mark.parametrize(
    "call",
    [
        lambda: fdcontrol.c2d_zoh(A, B, "0.1"),
        lambda: fdcontrol.ObserverController(**_controller_matrices()).discretize("0.1"),
        lambda: fdcontrol.DiscreteController(**_controller_matrices(), dt="0.1"),
        lambda: sampled.spectral_radius(
            _plant(), fdcontrol.ObserverController(**_controller_matrices()), "0.1"
        ),
    ],
    ids=["c2d_zoh", "discretize", "DiscreteController", "spectral_radius"],
)
def test_string_dt_names_dt(call):
    with pytest.raises(errors.InputError, match="`dt` must be a real number; got str"):
        call()


def _run_in_threads(run, read, threads: int, runs: int) -> list:
    """``runs`` calls of ``run()`` in each of ``threads`` threads, while one more thread
    calls ``read()`` over and over (state, settings); every ``run`` call's result."""
    results, failures, done = [], [], threading.Event()

    def work():
        try:
            for _ in range(runs):
                results.append(run())
        except Exception as exc:  # the test reports any failure, typed or not
            failures.append(exc)

    def read_until_done():
        try:
            while not done.is_set():
                read()
        except Exception as exc:
            failures.append(exc)

    reader = threading.Thread(target=read_until_done)
    workers = [threading.Thread(target=work) for _ in range(threads)]
    reader.start()
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    done.set()
    reader.join()
    assert failures == []
    return results


def test_one_discrete_controller_from_two_threads_runs_calls_one_after_another():
    """Documented behaviour: calls on one object are serialised, each one whole."""
    y = np.random.default_rng(5).normal(size=(50_000, 1))
    # 5 s per run at dt = 0.1 ms: the state after each run still differs (slowest pole -0.6/s)
    shared = fdcontrol.ObserverController(**_controller_matrices()).discretize(1e-4)

    def read():
        return shared.state, shared.a, shared.dt, repr(shared)

    results = _run_in_threads(lambda: shared.run(y), read, threads=2, runs=3)
    alone = fdcontrol.ObserverController(**_controller_matrices()).discretize(1e-4)
    _assert_each_is_a_different_serial_run(results, [alone.run(y) for _ in range(6)])
    np.testing.assert_array_equal(shared.state, alone.state)


def _assert_each_is_a_different_serial_run(results: list, sequential: list) -> None:
    """The same runs one after another: each threaded run equals a different one of them
    exactly (it started from the state that whole earlier runs left)."""
    assert len(results) == len(sequential)
    matched = sorted(
        next(i for i, s in enumerate(sequential) if all(map(np.array_equal, result, s)))
        for result in results
    )
    assert matched == list(range(len(sequential)))


def _core_plant() -> _core.Plant:
    """The runtime plant of :func:`_plant` (n = 2, one channel of each signal)."""
    blocks = {"a": A, "b": B, "bd": B, "bf": B, "c": C, "cz": C}
    zeros = {key: ZERO for key in ("d", "dd", "df", "dz", "dzd")}
    return _core.Plant(**blocks, **zeros)


def test_one_plant_simulator_from_two_threads_runs_calls_one_after_another():
    """The open-loop simulator is shared like the controller: whole runs, one after another,
    each continuing from the state the previous whole run left; no "Already borrowed"."""
    rng = np.random.default_rng(7)
    d, u, f = (rng.normal(size=(50_000, 1)) for _ in range(3))
    # 0.5 s per run at dt = 10 µs: the state after each run still differs (poles -1, -2 /s)
    shared = _core.PlantSimulator(_core_plant(), 1e-5, "zoh")

    def read():
        return shared.state, shared.dt

    results = _run_in_threads(lambda: shared.run(d, u, f), read, threads=2, runs=3)
    alone = _core.PlantSimulator(_core_plant(), 1e-5, "zoh")
    _assert_each_is_a_different_serial_run(results, [alone.run(d, u, f) for _ in range(6)])
    np.testing.assert_array_equal(shared.state, alone.state)


def test_one_closed_loop_from_two_threads_runs_calls_one_after_another():
    """The closed loop is shared the same way, through ``run`` and through
    ``run_with_sensor_faults`` (both hold the loop's lock); no "Already borrowed"."""
    rng = np.random.default_rng(8)
    d, f = rng.normal(size=(50_000, 1)), rng.normal(size=(50_000, 1))
    controller = fdcontrol.ObserverController(**_controller_matrices())
    # 5 s per run at dt = 0.1 ms: the states after each run still differ (slowest pole -0.47/s)
    shared = runtime_loop(_plant(), controller, 1e-4)
    calls = iter([shared.run, lambda *a: _core.run_with_sensor_faults(shared, *a, [])[:6]] * 3)

    def read():
        return shared.plant_state, shared.controller_state, shared.dt, shared.nc

    results = _run_in_threads(lambda: next(calls)(d, f), read, threads=2, runs=3)
    alone = runtime_loop(_plant(), controller, 1e-4)
    _assert_each_is_a_different_serial_run(results, [alone.run(d, f) for _ in range(6)])
    np.testing.assert_array_equal(shared.plant_state, alone.plant_state)
    np.testing.assert_array_equal(shared.controller_state, alone.controller_state)


def test_one_cusum_from_two_threads_runs_calls_one_after_another():
    """The CUSUM is shared like the controller: whole calls, one after another; the sample
    numbers of the alarms continue across the calls of both threads."""
    r = np.random.default_rng(6).normal(size=(40_000, 1))
    shared = fdcontrol.Cusum(k=0.5, h=3.0, reset=True)
    results, failures = [], []

    def work():
        try:
            for _ in range(3):
                results.append(shared.run(r))
        except Exception as exc:
            failures.append(exc)

    workers = [threading.Thread(target=work) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    assert failures == []
    alone = fdcontrol.Cusum(k=0.5, h=3.0, reset=True)
    sequential = [alone.run(r) for _ in range(6)]
    firsts = sorted(result.alarms[0].sample for result in results)
    assert firsts == [result.alarms[0].sample for result in sequential]
    assert shared.samples == alone.samples == 6 * len(r)
