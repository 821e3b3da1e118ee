"""The extension module ``fdcontrol._core`` itself: stubs, GIL, argument checking, no panics."""

from __future__ import annotations

import ast
import inspect
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fdcontrol
from fdcontrol import _core, errors
from fdcontrol.runtime import Cusum, DiscreteController
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import simulate, simulate_open_loop

STUB = Path(fdcontrol.__file__).parent / "_core.pyi"


# --- the stubs match the extension ------------------------------------------------------------


def _params(node: ast.FunctionDef) -> list[tuple[str, str]]:
    """(name, kind) of a stub's parameters, without self/cls."""
    args = node.args
    out = [(a.arg, "POSITIONAL_ONLY") for a in args.posonlyargs]
    out += [(a.arg, "POSITIONAL_OR_KEYWORD") for a in args.args]
    out += [(a.arg, "KEYWORD_ONLY") for a in args.kwonlyargs]
    return [p for p in out if p[0] not in ("self", "cls")]


def _runtime_params(obj) -> list[tuple[str, str]]:
    sig = inspect.signature(obj)
    return [(p.name, p.kind.name) for p in sig.parameters.values() if p.name not in ("self", "cls")]


def _stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text(encoding="utf-8"))


def test_stub_names_are_the_extension_names():
    tree = _stub_tree()
    stub_names = {
        node.name
        for node in tree.body
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and not node.name.startswith("_")
    }
    stub_names |= {
        node.target.id
        for node in tree.body
        if isinstance(node, ast.AnnAssign) and not node.target.id.startswith("_")
    }
    runtime = {name for name in dir(_core) if not name.startswith("_")} | {"__version__"}
    stub_names.add("__version__")
    assert stub_names == runtime


def test_stub_functions_and_classes_match_signatures_and_members():
    for node in _stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            assert _params(node) == _runtime_params(getattr(_core, node.name)), node.name
        if not isinstance(node, ast.ClassDef):
            continue
        if node.name.startswith("_"):
            # Type-only helpers of the stub (the TypedDicts of the controller-file dict).
            assert [b.id for b in node.bases if isinstance(b, ast.Name)] == ["TypedDict"]
            assert not hasattr(_core, node.name), node.name
            continue
        cls = getattr(_core, node.name)
        assert cls.__module__ == "fdcontrol._core"
        stub_members = {}
        for item in node.body:
            if not isinstance(item, ast.FunctionDef):
                continue
            decorators = {d.id for d in item.decorator_list if isinstance(d, ast.Name)}
            if item.name == "__new__":
                assert _params(item) == _runtime_params(cls), f"{node.name}()"
                continue
            kind = "property" if "property" in decorators else "method"
            kind = "staticmethod" if "staticmethod" in decorators else kind
            stub_members[item.name] = kind
            if kind != "property":
                assert _params(item) == _runtime_params(getattr(cls, item.name)), item.name
        runtime_members = {}
        for name, value in vars(cls).items():
            if name.startswith("__"):
                continue
            if isinstance(value, staticmethod):
                runtime_members[name] = "staticmethod"
            elif inspect.isgetsetdescriptor(value):
                runtime_members[name] = "property"
            else:
                runtime_members[name] = "method"
        assert stub_members == runtime_members, node.name
        if not any(isinstance(i, ast.FunctionDef) and i.name == "__new__" for i in node.body):
            with pytest.raises(TypeError):
                cls()


# --- batch work releases the GIL ---------------------------------------------------------------


def _paper_sized_runtime() -> _core.DiscreteController:
    rng = np.random.default_rng(0)
    n, nu, ny, nr = 10, 2, 4, 2
    a = rng.standard_normal((n, n))
    return _core.DiscreteController(
        a=0.5 * a / np.abs(a).sum(axis=0).max(),
        b_u=0.1 * rng.standard_normal((n, nu)),
        b_y=0.1 * rng.standard_normal((n, ny)),
        c=0.1 * rng.standard_normal((nu, n)),
        d=rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, n)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
        dt=1e-3,
    )


def _largest_gap_in_main_thread(work) -> tuple[float, float]:
    """Run ``work`` in a thread while this thread keeps time-stamping; return the call's
    duration and the largest gap between this thread's stamps during the call."""
    span: list[float] = []
    done = threading.Event()

    def worker():
        span.append(time.perf_counter())
        work()
        span.append(time.perf_counter())
        done.set()

    stamps = []
    thread = threading.Thread(target=worker)
    thread.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
    thread.join()
    t0, t1 = span
    inside = [t0, *(s for s in stamps if t0 < s < t1), t1]
    return t1 - t0, max(np.diff(inside))


@pytest.mark.parametrize("entry", ["controller", "cusum", "closed_loop"])
def test_batch_calls_release_the_gil(entry):
    k = _paper_sized_runtime()
    n_samples = 3_000_000
    if entry == "controller":
        y = np.random.default_rng(1).standard_normal((n_samples, 4))

        def work():
            k.run(y)
    elif entry == "cusum":
        r = np.random.default_rng(1).standard_normal((n_samples, 2))
        cusum = _core.Cusum(*(np.full(2, v) for v in (0.5, 5.0, 0.0, 1.0, 0.0)), True)

        def work():
            cusum.run(r)
    else:
        plant = _core.Plant(
            a=-np.eye(3),
            b=np.ones((3, 2)),
            bd=np.ones((3, 1)),
            bf=np.zeros((3, 0)),
            c=np.ones((4, 3)),
            d=np.zeros((4, 2)),
            dd=np.zeros((4, 1)),
            df=np.zeros((4, 0)),
            cz=np.eye(3),
            dz=np.zeros((3, 2)),
            dzd=np.zeros((3, 1)),
        )
        loop = _core.ClosedLoop.sampled(plant, k)
        d = np.random.default_rng(1).standard_normal((n_samples // 3, 1))
        f = np.zeros((n_samples // 3, 0))

        def work():
            loop.run(d, f)

    duration, gap = _largest_gap_in_main_thread(work)
    # Holding the GIL would stall this thread for the whole call.
    assert duration > 0.02
    assert gap < 0.5 * duration


# --- argument checking of the extension ----------------------------------------------------------


def _controller_matrices(n=3, nu=1, ny=2, nr=1):
    rng = np.random.default_rng(4)
    shapes = {
        "a": (n, n),
        "b_u": (n, nu),
        "b_y": (n, ny),
        "c": (nu, n),
        "d": (nu, ny),
        "c_r": (nr, n),
        "d_ru": (nr, nu),
        "d_ry": (nr, ny),
    }
    return {name: 0.1 * rng.standard_normal(shape) for name, shape in shapes.items()}


def test_core_accepts_only_float64_arrays_and_names_the_argument():
    m = _controller_matrices()
    with pytest.raises(errors.InputError, match="`b_y` must be a 2-D float64 array"):
        _core.ObserverController(**{**m, "b_y": m["b_y"].tolist()})
    with pytest.raises(errors.InputError, match=r"`a`.*int64"):
        _core.ObserverController(**{**m, "a": np.eye(3, dtype=np.int64)})
    with pytest.raises(errors.ShapeError, match=r"`d` has shape 1x3, expected 1x2 \(nu x ny\)"):
        _core.ObserverController(**{**m, "d": np.zeros((1, 3))})
    with pytest.raises(
        errors.NonFiniteError, match=r"`c_r` has a non-finite entry NaN at \[0, 2\]"
    ):
        _core.ObserverController(**{**m, "c_r": np.array([[0.0, 0.0, np.nan]])})
    k = _core.ObserverController(**m)
    with pytest.raises(errors.ParameterError, match="`dt`"):
        k.discretize(-1.0, "zoh")
    with pytest.raises(errors.InputError, match="`dt` must be a real number"):
        k.discretize("1", "zoh")
    with pytest.raises(errors.ParameterError, match="`method` = 'exact'"):
        k.discretize(0.1, "exact")
    dk = k.discretize(0.1, "zoh")
    with pytest.raises(errors.InputError, match=r"`y`.*int64"):
        dk.run(np.zeros((3, 2), dtype=np.int64))
    with pytest.raises(errors.ShapeError, match=r"`y` has shape \(3, 3\), expected \(N, 2\)"):
        dk.run(np.zeros((3, 3)))
    with pytest.raises(errors.ShapeError, match=r"`y` has shape \(3,\), expected \(2,\) \(ny\)"):
        dk.step(np.zeros(3))
    with pytest.raises(errors.ShapeError, match=r"`x0`"):
        dk.set_state(np.zeros((3, 1)))
    with pytest.raises(TypeError):
        _core.ClosedLoop.sampled(k, dk)
    with pytest.raises(errors.InputError, match="`reset`"):
        _core.Cusum(*(np.ones(1),) * 4, np.zeros(1), 1)
    with pytest.raises(errors.ShapeError, match=r"`h` has shape \(2,\), expected \(1,\)"):
        _core.Cusum(np.ones(1), np.ones(2), np.zeros(1), np.ones(1), np.zeros(1), True)


def test_any_memory_order_gives_the_same_result_at_the_core():
    dk = _core.ObserverController(**_controller_matrices()).discretize(0.05, "rk4")
    y = np.random.default_rng(5).standard_normal((40, 2))
    want = dk.run(y)
    for variant in (np.asfortranarray(y), np.repeat(y, 3, axis=1)[:, ::3], y[::-1][::-1]):
        dk.reset()
        for got, ref in zip(dk.run(variant), want, strict=True):
            np.testing.assert_array_equal(got, ref)


# --- no Rust panic reaches Python --------------------------------------------------------------


def _fuzz_values():
    shapes = st.lists(st.integers(0, 4), min_size=0, max_size=3).map(tuple)
    dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128])
    fill = st.sampled_from([0.0, 1.0, -1.0, np.nan, np.inf, 1e308])

    def array(shape, dtype, value, fortran):
        with np.errstate(over="ignore"):
            a = np.full(shape, value if dtype in (np.float64, np.float32) else 1).astype(dtype)
        return np.asfortranarray(a) if fortran else a

    arrays = st.builds(array, shapes, dtypes, fill, st.booleans())
    scalars = st.sampled_from(
        [0.0, -1.0, 1e-3, np.nan, np.inf, 1e308, 0, 3, True, None, "zoh", "x", [], [[1.0], [2, 3]]]
    )
    return st.one_of(arrays, scalars, st.just(object()))


def _entry_points():
    """(name, callable, valid arguments) for every public entry point, Rust and Python."""
    m = _controller_matrices()
    plant = Plant(
        A=-np.eye(3),
        B=np.ones((3, 1)),
        Bd=np.ones((3, 1)),
        Bf=np.ones((3, 1)),
        C=np.ones((2, 3)),
        D=np.zeros((2, 1)),
        Dd=np.zeros((2, 1)),
        Df=np.ones((2, 1)),
        Cz=np.eye(3),
        Dz=np.zeros((3, 1)),
        Dzd=np.zeros((3, 1)),
    )
    core_plant = _core.Plant(
        **{
            key: getattr(plant, attr)
            for key, attr in zip(
                ("a", "b", "bd", "bf", "c", "d", "dd", "df", "cz", "dz", "dzd"),
                ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd"),
                strict=True,
            )
        }
    )
    k = ObserverController(**m)
    core_k = _core.ObserverController(**m)
    y, r, d = np.zeros((5, 2)), np.zeros((5, 1)), np.zeros((5, 1))
    cusum_args = (np.full(1, 0.5), np.full(1, 3.0), np.zeros(1), np.ones(1), np.zeros(1), True)
    signals = {
        key: [{"name": f"{key}{i}", "unit": ""} for i in range(width)]
        for key, width in (("y", 2), ("u", 1), ("r", 1))
    }
    return [
        ("c2d_zoh", _core.c2d_zoh, (m["a"], m["b_u"], 0.1)),
        ("_core.discretize", _core.discretize, (m["a"], m["b_u"], 0.1, "rk4")),
        (
            "write_controller_file",
            lambda a, dt, method: _core.write_controller_file(
                {
                    "continuous": {**m, "a": a},
                    "discrete": {"dt": dt, "method": method, "matrices": m},
                    "signals": signals,
                }
            ),
            (m["a"], 0.1, "zoh"),
        ),
        (
            "ObserverController",
            lambda *a: _core.ObserverController(**dict(zip(m, a, strict=True))),
            tuple(m.values()),
        ),
        ("discretize", core_k.discretize, (0.1, "zoh")),
        (
            "DiscreteController",
            lambda *a: _core.DiscreteController(**dict(zip([*m, "dt"], a, strict=True))),
            (*m.values(), 0.1),
        ),
        ("step", lambda v: core_k.discretize(0.1, "zoh").step(v), (y[0],)),
        ("run", lambda v: core_k.discretize(0.1, "zoh").run(v), (y,)),
        ("set_state", lambda v: core_k.discretize(0.1, "zoh").set_state(v), (np.zeros(3),)),
        ("PlantSimulator", lambda *a: _core.PlantSimulator(core_plant, *a), (0.1, "rk4")),
        (
            "PlantSimulator.run",
            lambda *a: _core.PlantSimulator(core_plant, 0.1, "zoh").run(*a),
            (d, d, d),
        ),
        (
            "ClosedLoop.continuous",
            lambda dt: _core.ClosedLoop.continuous(core_plant, core_k, dt),
            (0.1,),
        ),
        (
            "ClosedLoop.run",
            lambda *a: _core.ClosedLoop.continuous(core_plant, core_k, 0.1).run(*a),
            (d, d),
        ),
        (
            "set_controller_state",
            lambda v: _core.ClosedLoop.sampled(
                core_plant, core_k.discretize(0.1, "zoh")
            ).set_controller_state(v),
            (np.zeros(3),),
        ),
        ("Cusum", _core.Cusum, cusum_args),
        ("Cusum.update", lambda v: _core.Cusum(*cusum_args).update(v), (r[0],)),
        ("Cusum.run", lambda v: _core.Cusum(*cusum_args).run(v), (r,)),
        ("calibrate", _core.calibrate, (np.arange(6.0).reshape(3, 2),)),
        ("ObserverController.discretize", k.discretize, (0.1, "rk4")),
        (
            "runtime.DiscreteController",
            lambda *a: DiscreteController(**dict(zip([*m, "dt"], a, strict=True))),
            (*m.values(), 0.1),
        ),
        ("runtime.run", lambda v: k.discretize(0.1).run(v), (y,)),
        ("runtime.step", lambda v: k.discretize(0.1).step(v), (y[0],)),
        ("runtime.Cusum", lambda *a: Cusum(*a), (0.5, 3.0, 0.0, 1.0, True, 0.0)),
        ("runtime.Cusum.run", lambda v: Cusum(0.5, 3.0).run(v), (r,)),
        ("runtime.Cusum.update", lambda v: Cusum(0.5, 3.0).update(v), (r[0],)),
        (
            "Cusum.calibrated",
            lambda *a: Cusum.calibrated(*a),
            (np.arange(6.0).reshape(3, 2), 0.5, 3.0),
        ),
        ("simulate", lambda *a: simulate(plant, k, *a[:3], method=a[3]), (d, d, 0.1, "rk4")),
        ("simulate_open_loop", lambda *a: simulate_open_loop(plant, *a), (d, d, d, 0.1)),
    ]


ENTRY_POINTS = _entry_points()


@pytest.mark.parametrize(("name", "call", "args"), ENTRY_POINTS, ids=[e[0] for e in ENTRY_POINTS])
def test_valid_arguments_of_the_fuzzed_entry_points_work(name, call, args):
    call(*args)


@settings(
    max_examples=600,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(which=st.integers(0, len(ENTRY_POINTS) - 1), position=st.integers(0, 20), data=st.data())
def test_bad_arguments_raise_errors_never_panics(which, position, data):
    name, call, args = ENTRY_POINTS[which]
    args = list(args)
    args[position % len(args)] = data.draw(_fuzz_values(), label="value")
    try:
        call(*args)
    except BaseException as exc:  # a PanicException is not an Exception
        assert type(exc).__name__ != "PanicException", f"{name}: {exc!r}"
        assert isinstance(exc, errors.FdcontrolError | TypeError), f"{name}: {exc!r}"
        if isinstance(exc, errors.FdcontrolError):
            assert isinstance(exc, ValueError)
            assert "`" in str(exc), f"{name}: the message names no argument: {exc}"


def test_zero_sized_dimensions_run_or_raise_shape_errors():
    def z(rows, cols):
        return np.zeros((rows, cols))

    outcomes = set()
    for n, nu, ny, nr in np.ndindex(2, 2, 2, 2):
        try:
            k = _core.ObserverController(
                a=z(n, n),
                b_u=z(n, nu),
                b_y=z(n, ny),
                c=z(nu, n),
                d=z(nu, ny),
                c_r=z(nr, n),
                d_ru=z(nr, nu),
                d_ry=z(nr, ny),
            )
        except errors.ShapeError as exc:
            assert ny == 0 and "ny >= 1" in str(exc)
            outcomes.add("rejected")
            continue
        for method in ("zoh", "rk4"):
            u, r = k.discretize(0.1, method).run(z(3, ny))
            assert u.shape == (3, nu) and r.shape == (3, nr)
        plant = _core.Plant(
            a=z(1, 1),
            b=z(1, nu),
            bd=z(1, 0),
            bf=z(1, 1),
            c=z(ny, 1),
            d=z(ny, nu),
            dd=z(ny, 0),
            df=z(ny, 1),
            cz=z(0, 1),
            dz=z(0, nu),
            dzd=z(0, 0),
        )
        series = _core.ClosedLoop.continuous(plant, k, 0.1).run(z(4, 0), z(4, 1))
        assert [s.shape for s in series] == [(4, 1), (4, n), (4, 0), (4, ny), (4, nu), (4, nr)]
        outcomes.add("ran")
    assert outcomes == {"rejected", "ran"}


def test_inputs_too_large_to_copy_raise_memory_errors():
    k = _core.ObserverController(**_controller_matrices()).discretize(0.1, "zoh")
    huge = np.broadcast_to(0.0, (2**40, 2))  # 8 TiB once materialised
    with pytest.raises(MemoryError):
        k.run(huge)
    np.testing.assert_array_equal(k.state, np.zeros(3))
