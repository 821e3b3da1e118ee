"""The size budget of synthesize (issue 30, item 8): a plant beyond it is refused with the
estimated cost and the way to raise it, before any O(n^3) work (the spectral norm of ``A``
behind the region's range check, the PBH tests); ``max_states`` moves it both ways."""

from __future__ import annotations

import numpy as np
import pytest

import fdcontrol
from fdcontrol import errors
from fdcontrol.synthesis.options import MAX_STATES_LMI, MAX_STATES_RICCATI, SynthesisOptions


def _plant(n: int) -> fdcontrol.Plant:
    rng = np.random.default_rng(n)
    return fdcontrol.Plant(
        A=-np.eye(n) + 0.01 * rng.standard_normal((n, n)),
        B=rng.standard_normal((n, 1)),
        Bd=rng.standard_normal((n, 1)),
        Bf=np.zeros((n, 1)),
        C=rng.standard_normal((2, n)),
        Df=np.ones((2, 1)),
        Cz=rng.standard_normal((1, n)),
        name=f"random {n}",
    )


@pytest.fixture
def no_cubic_work(monkeypatch):
    """Any PBH test or spectral norm of the plant fails the test: the refusal must come first."""

    def forbidden(*args, **kwargs):
        raise AssertionError("O(n^3) work before the size budget was checked")

    monkeypatch.setattr(fdcontrol.Plant, "unstabilizable_modes", forbidden)
    monkeypatch.setattr(fdcontrol.Plant, "undetectable_modes", forbidden)
    monkeypatch.setattr(np.linalg, "norm", forbidden)


@pytest.mark.parametrize(
    ("n", "kwargs", "path", "budget"),
    [
        (MAX_STATES_RICCATI + 1, {}, "riccati", MAX_STATES_RICCATI),
        (2000, {}, "riccati", MAX_STATES_RICCATI),
        (MAX_STATES_LMI + 1, {"alpha": 0.1}, "lmi", MAX_STATES_LMI),
        (2000, {"alpha": 0.1}, "lmi", MAX_STATES_LMI),
        (MAX_STATES_LMI + 1, {"method": "lmi"}, "lmi", MAX_STATES_LMI),
        (MAX_STATES_LMI + 1, {"strictly_proper": True}, "lmi", MAX_STATES_LMI),
    ],
)
def test_a_plant_beyond_the_budget_is_refused_before_any_cubic_work(
    n, kwargs, path, budget, no_cubic_work
):
    plant = _plant(n)
    with pytest.raises(errors.ParameterError) as info:
        fdcontrol.synthesize(plant, **kwargs)
    message = str(info.value)
    assert f"n = {n} states, above the size budget of {budget} of the {path} path" in message
    assert f"SynthesisOptions(max_states={n})" in message


def test_max_states_lowers_and_raises_the_budget():
    plant = _plant(4)
    with pytest.raises(errors.ParameterError, match="above the size budget of 3"):
        fdcontrol.synthesize(plant, options=SynthesisOptions(max_states=3))
    assert fdcontrol.synthesize(plant, options=SynthesisOptions(max_states=4)).certified
    with pytest.raises(errors.ParameterError, match="max_states"):
        fdcontrol.synthesize(plant, options=SynthesisOptions(max_states=2.5))


# ------------------------------------- issue 30, item 12: typed errors for absurd problems


def _zeros(rows: int, cols: int) -> np.ndarray:
    return np.zeros((rows, cols))


def test_a_plant_without_states_or_measurements_is_an_input_error():
    no_states = fdcontrol.Plant(
        A=_zeros(0, 0),
        B=_zeros(0, 1),
        Bd=_zeros(0, 1),
        Bf=_zeros(0, 1),
        C=_zeros(1, 0),
        Df=[[1.0]],
        Cz=_zeros(1, 0),
    )
    for kwargs in ({}, {"alpha": 1.0}):  # was a ValueError, with alpha an IndexError
        with pytest.raises(errors.InputError, match="has no states"):
            fdcontrol.synthesize(no_states, **kwargs)
    no_measurement = fdcontrol.Plant(
        A=[[-1.0]],
        B=[[1.0]],
        Bd=[[1.0]],
        Bf=[[1.0]],
        C=_zeros(0, 1),
        Df=_zeros(0, 1),
        Cz=[[1.0]],
    )
    with pytest.raises(errors.InputError, match=r"no measurement \(ny = 0\)"):  # IndexError
        fdcontrol.synthesize(no_measurement)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1e300}, r"`alpha` = 1e\+300 is invalid"),  # SCS allocation error
        ({"backoff": 1e300}, r"`backoff` = 1e\+300 is invalid"),  # ValueError (inf/NaN)
        ({"options": SynthesisOptions(solver="BOGUS")}, "`solver` = 'BOGUS'"),  # accepted
    ],
)
def test_absurd_settings_are_parameter_errors_naming_the_setting(kwargs, match):
    with pytest.raises(errors.ParameterError, match=match):
        fdcontrol.synthesize(_plant(3), **kwargs)
