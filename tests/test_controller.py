"""ObserverController.discretize: the continuous controller of eq. (4) handed to the runtime."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.runtime import DiscreteController
from fdcontrol.runtime.observer import ObserverController
from random_systems import random_controller


def controller(ny: int = 2) -> ObserverController:
    return random_controller(0, (3, 1, ny, 2))


@pytest.mark.parametrize("method", ["zoh", "rk4"])
def test_discretize_returns_the_runtime_with_the_same_dimensions(method):
    k = controller()
    runtime = k.discretize(0.01, method)
    assert isinstance(runtime, DiscreteController)
    assert (runtime.n, runtime.nu, runtime.ny, runtime.nr) == (k.n, k.nu, k.ny, k.nr)
    assert runtime.method == method and runtime.dt == 0.01


@pytest.mark.parametrize(
    ("args", "cls", "match"),
    [
        ((0.0,), errors.ParameterError, "`dt`"),
        ((-1e-3,), errors.ParameterError, "`dt`"),
        ((float("nan"),), errors.ParameterError, "`dt`"),
        (("fast",), errors.InputError, "`dt` must be a real number"),
        ((0.01, "euler"), errors.ParameterError, "`method` = 'euler'"),
        ((0.01, 4), errors.ParameterError, "`method` = 4"),
        ((float("inf"),), errors.ParameterError, "`dt`"),
    ],
)
def test_discretize_rejects_bad_arguments(args, cls, match):
    with pytest.raises(cls, match=match):
        controller().discretize(*args)


def test_a_controller_without_measurements_cannot_run():
    with pytest.raises(errors.ShapeError, match=r"`b_y`.*ny >= 1"):
        controller(ny=0).discretize(0.01)


def test_existing_api_is_unchanged():
    k = controller()
    assert set(k.matrices()) == {"a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry"}
    assert k.replace(d=np.zeros((1, 2))).discretize(0.01).d.tolist() == [[0.0, 0.0]]
    assert "ObserverController(n=3" in repr(k)
    with pytest.raises(AttributeError):
        k.a = np.eye(3)
