"""The Plant object of eqs. (1)-(3): validation, derivation helpers and the PBH tests."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.systems.plant import Plant


def _random_plant(rng: np.random.Generator, n=4, nu=2, nd=3, nf=1, ny=3, nz=2) -> Plant:
    r = rng.standard_normal
    return Plant(
        r((n, n)),
        r((n, nu)),
        r((n, nd)),
        r((n, nf)),
        r((ny, n)),
        r((ny, nu)),
        r((ny, nd)),
        r((ny, nf)),
        r((nz, n)),
        r((nz, nu)),
        r((nz, nd)),
        name="random",
        output_names=[f"s{i}" for i in range(ny)],
        output_units=[f"unit{i}" for i in range(ny)],
        input_names=[f"act{j}" for j in range(nu)],
        input_units=["N"] * nu,
    )


# ---------------------------------------------------------------- construction


def test_dimensions_names_and_defaults():
    p = _random_plant(np.random.default_rng(0))
    assert (p.n, p.nu, p.nd, p.nf, p.ny, p.nz) == (4, 2, 3, 1, 3, 2)
    assert p.state_names == ("x1", "x2", "x3", "x4")
    assert p.disturbance_names == ("d1", "d2", "d3")
    assert p.fault_names == ("f1",)
    assert p.regulated_names == ("z1", "z2")
    assert p.output_names == ("s0", "s1", "s2")
    assert p.output_units == ("unit0", "unit1", "unit2")
    assert p.state_units == ("", "", "", "")
    assert p.name == "random"
    assert "n=4" in repr(p) and "random" in repr(p)


def test_matrices_are_read_only_float64_copies():
    a = np.diag([1, 2])  # integer input
    b = np.ones((2, 1))
    p = Plant(a, b, Bf=np.zeros((2, 0)), Bd=np.zeros((2, 0)), C=np.eye(2), Cz=np.eye(2))
    b[0, 0] = 99.0
    assert p.B[0, 0] == 1.0
    assert p.A.dtype == np.float64
    for key in ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd"):
        matrix = getattr(p, key)
        assert not matrix.flags.writeable, key
        with pytest.raises(ValueError):
            matrix[...] = 1.0
    with pytest.raises(AttributeError):
        p.A = np.eye(2)  # type: ignore[misc]


def test_copies_and_pickles_stay_read_only():
    p = _random_plant(np.random.default_rng(13))
    for q in (pickle.loads(pickle.dumps(p)), copy.deepcopy(p), copy.copy(p)):
        assert q.output_names == p.output_names and q.name == p.name
        for key in ("A", "B", "Df", "Dzd"):
            np.testing.assert_array_equal(getattr(q, key), getattr(p, key))
            assert not getattr(q, key).flags.writeable


def test_omitted_matrices_are_zeros_of_the_inferred_shape():
    p = Plant(
        np.eye(3), B=np.ones((3, 2)), Bd=np.ones((3, 1)), Df=np.ones((4, 5)), Cz=np.ones((2, 3))
    )
    assert p.Bf.shape == (3, 5) and not p.Bf.any()
    assert p.C.shape == (4, 3) and not p.C.any()  # ny from Df
    assert p.D.shape == (4, 2) and p.Dd.shape == (4, 1)
    assert p.Dz.shape == (2, 2) and p.Dzd.shape == (2, 1)


def test_keyword_construction_equals_positional():
    p = _random_plant(np.random.default_rng(1))
    keys = ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd")
    q = Plant(**{k: getattr(p, k) for k in reversed(keys)})
    for k in keys:
        np.testing.assert_array_equal(getattr(p, k), getattr(q, k))


@pytest.mark.parametrize(
    ("key", "bad_shape", "expected"),
    [
        ("B", (4, 3), "expected ny x nu = (3, 3)"),
        ("Bd", (3, 3), "expected n x nd = (4, 3)"),
        ("C", (3, 5), "expected ny x n = (3, 4)"),
        ("D", (2, 2), "expected ny x nu = (3, 2)"),
        ("Df", (3, 2), "expected ny x nf = (3, 1)"),
        ("Cz", (2, 3), "expected nz x n = (2, 4)"),
        ("Dzd", (2, 4), "expected nz x nd = (2, 3)"),
    ],
)
def test_shape_error_names_matrix_shape_and_expected(key, bad_shape, expected):
    p = _random_plant(np.random.default_rng(2))
    with pytest.raises(errors.ShapeError) as info:
        p.replace(**{key: np.zeros(bad_shape)})
    message = str(info.value)
    # the message names the bad matrix and its shape; when the bad matrix is the one that
    # fixes a dimension (here `B` fixes nu), the mismatch is reported on the next matrix
    # using it, together with `B` and its shape
    assert f"`{key}` {bad_shape}" in message or f"`{key}` has shape {bad_shape}" in message
    assert expected in message
    assert isinstance(info.value, ValueError)


def test_non_square_a_and_non_2d_input():
    with pytest.raises(errors.ShapeError, match=r"`A` has shape \(2, 3\)"):
        Plant(np.zeros((2, 3)), B=np.zeros((2, 1)))
    with pytest.raises(errors.ShapeError, match="`B` must be a 2-D matrix"):
        Plant(np.eye(2), B=np.zeros(2))


def test_non_finite_entry_is_located():
    b = np.zeros((2, 1))
    b[1, 0] = np.nan
    with pytest.raises(errors.NonFiniteError, match=r"`B`.*\[1, 0\]"):
        Plant(np.eye(2), B=b, Bd=b * 0, Bf=b * 0, C=np.eye(2), Cz=np.eye(2))


@pytest.mark.parametrize(
    ("drop", "dim"),
    [
        (("B", "D", "Dz"), "nu"),
        (("Bd", "Dd", "Dzd"), "nd"),
        (("Bf", "Df"), "nf"),
        (("C", "D", "Dd", "Df"), "ny"),
        (("Cz", "Dz", "Dzd"), "nz"),
    ],
)
def test_dimension_that_cannot_be_inferred_is_an_error(drop, dim):
    p = _random_plant(np.random.default_rng(3))
    kwargs = {k: getattr(p, k) for k in ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz")}
    kwargs["Dzd"] = p.Dzd
    for key in drop:
        kwargs[key] = None
    with pytest.raises(errors.InputError, match=f"cannot infer {dim}"):
        Plant(**kwargs)


def test_missing_a_and_bad_labels():
    with pytest.raises(errors.InputError, match="`A` is required"):
        Plant(None, B=np.zeros((1, 1)))
    p = _random_plant(np.random.default_rng(4))
    with pytest.raises(errors.InputError, match="`state_names` has 3 entries, expected 4"):
        p.replace(state_names=["a", "b", "c"])
    with pytest.raises(errors.InputError, match="unique"):
        p.replace(state_names=["a", "b", "a", "c"])
    with pytest.raises(errors.InputError, match="sequence"):
        p.replace(fault_names="f")
    with pytest.raises(errors.InputError, match="strings"):
        p.replace(input_units=["N", 3])
    with pytest.raises(errors.InputError, match="`name`"):
        p.replace(name=3)


def test_replace_changes_and_revalidates():
    p = _random_plant(np.random.default_rng(5))
    q = p.replace(Dzd=np.zeros((2, 3)), name="q")
    assert q.name == "q" and not q.Dzd.any()
    np.testing.assert_array_equal(q.A, p.A)
    assert p.Dzd.any()  # the original is unchanged
    with pytest.raises(errors.InputError, match="unknown field"):
        p.replace(E=np.eye(4))
    with pytest.raises(errors.InputError, match="`input_names` has 2 entries, expected 3"):
        p.replace(B=np.ones((4, 3)), D=np.ones((3, 3)), Dz=np.ones((2, 3)))
    r = p.replace(
        B=np.ones((4, 3)), D=np.ones((3, 3)), Dz=np.ones((2, 3)), input_names=None, input_units=None
    )
    assert r.input_names == ("u1", "u2", "u3")


# ---------------------------------------------------------------- sensors and faults


def test_select_sensors_by_name_and_index_keeps_rows_in_order():
    p = _random_plant(np.random.default_rng(6))
    q = p.select_sensors(["s2", 0])
    assert q.output_names == ("s2", "s0") and q.output_units == ("unit2", "unit0")
    for key in ("C", "D", "Dd", "Df"):
        np.testing.assert_array_equal(getattr(q, key), getattr(p, key)[[2, 0]])
    for key in ("A", "B", "Bd", "Bf", "Cz", "Dz", "Dzd"):
        np.testing.assert_array_equal(getattr(q, key), getattr(p, key))
    assert p.select_sensors("s1").ny == 1
    assert p.select_sensors(np.int64(1)).output_names == ("s1",)


@pytest.mark.parametrize(
    ("selection", "match"),
    [
        ("nope", "unknown name"),
        (3, "out of range"),
        (-1, "out of range"),
        ([0, "s0"], "repeated"),
        ([], "at least one"),
        ([True], "expected an index"),
        (1.0, "must be an index"),
    ],
)
def test_bad_sensor_selection(selection, match):
    p = _random_plant(np.random.default_rng(7))
    with pytest.raises(errors.InputError, match=match):
        p.select_sensors(selection)


def test_sensor_faults_replace_or_append():
    p = _random_plant(np.random.default_rng(8))
    q = p.with_sensor_faults(["s2", "s0"])
    np.testing.assert_array_equal(q.Df, np.eye(3)[:, [2, 0]])
    np.testing.assert_array_equal(q.Bf, np.zeros((4, 2)))
    assert q.fault_names == ("f_s2", "f_s0") and q.fault_units == ("unit2", "unit0")
    r = p.with_sensor_faults(1, append=True, names=["bias"])
    assert r.nf == 2 and r.fault_names == ("f1", "bias")
    np.testing.assert_array_equal(r.Df, np.hstack([p.Df, np.eye(3)[:, [1]]]))
    np.testing.assert_array_equal(r.Bf, np.hstack([p.Bf, np.zeros((4, 1))]))
    with pytest.raises(errors.InputError, match="unique"):
        q.with_sensor_faults("s0", append=True)
    with pytest.raises(errors.InputError, match="`names` has 1 entries, expected 2"):
        p.with_sensor_faults([0, 1], names=["a"])


def test_sensor_fault_is_an_additive_error_of_that_sensor_only():
    rng = np.random.default_rng(9)
    p = _random_plant(rng).with_sensor_faults("s1")
    x, d, u, f = rng.standard_normal(4), rng.standard_normal(3), rng.standard_normal(2), 0.7
    y0 = p.C @ x + p.Dd @ d + p.D @ u
    y = y0 + p.Df @ [f]
    np.testing.assert_allclose(y - y0, [0.0, f, 0.0], atol=1e-15)
    np.testing.assert_array_equal(p.Bf @ [f], np.zeros(4))


def test_actuator_fault_acts_like_extra_input():
    rng = np.random.default_rng(10)
    p = _random_plant(rng)
    q = p.with_actuator_faults(["act1"])
    assert q.fault_names == ("f_act1",) and q.fault_units == ("N",)
    x, u, f = rng.standard_normal(4), rng.standard_normal(2), 0.3
    u_faulty = u + np.array([0.0, f])
    np.testing.assert_allclose(q.A @ x + q.B @ u + q.Bf @ [f], q.A @ x + q.B @ u_faulty)
    np.testing.assert_allclose(q.C @ x + q.D @ u + q.Df @ [f], q.C @ x + q.D @ u_faulty)
    both = q.with_sensor_faults(0, append=True)
    assert both.fault_names == ("f_act1", "f_s0")


def test_without_faults():
    p = _random_plant(np.random.default_rng(11)).without_faults()
    assert p.nf == 0 and p.Bf.shape == (4, 0) and p.Df.shape == (3, 0) and p.fault_names == ()


# ---------------------------------------------------------------- PBH tests


def _staircase(rng, a11_eigs, a22_eigs, m):
    """(A, B) = T [[A11, A12], [0, A22]] T^-1, T [B1; 0]: the modes of A22 are uncontrollable.

    A11 is a random matrix with the requested eigenvalues and (A11, B1) is controllable with
    a margin (draws without one are discarded), so the uncontrollable modes are known exactly.
    """
    k, r = len(a11_eigs), len(a22_eigs)
    n = k + r

    def with_eigs(eigs):
        size = len(eigs)
        block = np.zeros((size, size))
        i = 0
        while i < size:
            lam = eigs[i]
            if np.iscomplex(lam):
                block[i : i + 2, i : i + 2] = [[lam.real, lam.imag], [-lam.imag, lam.real]]
                i += 2
            else:
                block[i, i] = lam.real
                i += 1
        s = rng.standard_normal((size, size)) + 3 * np.eye(size)
        return s @ block @ np.linalg.inv(s)

    a = np.zeros((n, n))
    a[:k, :k] = with_eigs(a11_eigs)
    a[:k, k:] = rng.standard_normal((k, r))
    a[k:, k:] = with_eigs(a22_eigs)
    b = np.zeros((n, m))
    b[:k] = rng.standard_normal((k, m))
    _assume_robustly_controllable(a[:k, :k], b[:k])
    t = rng.standard_normal((n, n)) + 3 * np.eye(n)
    return t @ a @ np.linalg.inv(t), t @ b


def _assume_robustly_controllable(a11: np.ndarray, b1: np.ndarray) -> None:
    """The construction's own premise, checked where it is well conditioned (before the
    similarity T): (A11, B1) is controllable with a margin. A random draw is controllable with
    probability one but may be nearly uncontrollable in floating point; such draws say nothing
    about the code under test and are discarded."""
    k = len(a11)
    ctrb = np.hstack([np.linalg.matrix_power(a11, i) @ b1 for i in range(k)])
    s = np.linalg.svd(ctrb / np.linalg.norm(ctrb, 2), compute_uv=False)
    assume(s[-1] > 1e-6)


def _eig_list(draw, count):
    """Real eigenvalues and conjugate pairs, distinct, well separated."""
    eigs = []
    while len(eigs) < count:
        re = draw(st.integers(-6, 6)) * 0.5 + 0.1 * len(eigs)
        if count - len(eigs) >= 2 and draw(st.booleans()):
            im = draw(st.integers(1, 4)) * 0.7
            eigs += [complex(re, im), complex(re, -im)]
        else:
            eigs.append(complex(re, 0.0))
    return eigs


@st.composite
def staircase_cases(draw):
    k = draw(st.integers(1, 5))
    r = draw(st.integers(0, 4))
    m = draw(st.integers(1, 3))
    return _eig_list(draw, k), _eig_list(draw, r), m, draw(st.integers(0, 2**32 - 1))


def _as_plant(a, b, c=None):
    n = a.shape[0]
    c = np.eye(n) if c is None else c
    return Plant(a, b, Bd=np.zeros((n, 0)), Bf=np.zeros((n, 0)), C=c, Cz=np.zeros((0, n)))


def _same_modes(found, expected, tol=1e-6):
    found, expected = (
        sorted(found, key=lambda z: (z.real, z.imag)),
        sorted(expected, key=lambda z: (z.real, z.imag)),
    )
    assert len(found) == len(expected), (found, expected)
    for f, e in zip(found, expected, strict=True):
        assert abs(f - e) <= tol * max(1.0, abs(e)), (found, expected)


@settings(max_examples=80, deadline=None)
@given(staircase_cases())
def test_pbh_finds_exactly_the_constructed_uncontrollable_modes(case):
    a11_eigs, a22_eigs, m, seed = case
    rng = np.random.default_rng(seed)
    a, b = _staircase(rng, a11_eigs, a22_eigs, m)
    p = _as_plant(a, b)
    _same_modes(p.uncontrollable_modes(), a22_eigs)
    _same_modes(p.unstabilizable_modes(), [lam for lam in a22_eigs if lam.real >= 0])
    assert p.is_stabilizable() == all(lam.real < 0 for lam in a22_eigs)


@settings(max_examples=60, deadline=None)
@given(staircase_cases())
def test_pbh_detectability_is_the_dual_test(case):
    a11_eigs, a22_eigs, m, seed = case
    rng = np.random.default_rng(seed)
    at, ct = _staircase(rng, a11_eigs, a22_eigs, m)
    p = _as_plant(at.T, np.zeros((at.shape[0], 1)), c=ct.T)
    _same_modes(p.unobservable_modes(), a22_eigs)
    _same_modes(p.undetectable_modes(), [lam for lam in a22_eigs if lam.real >= 0])
    assert p.is_detectable() == all(lam.real < 0 for lam in a22_eigs)


@settings(max_examples=40, deadline=None)
@given(staircase_cases(), st.floats(-12, 12))
def test_pbh_verdict_does_not_depend_on_input_units(case, log_scale):
    a11_eigs, a22_eigs, m, seed = case
    a, b = _staircase(np.random.default_rng(seed), a11_eigs, a22_eigs, m)
    base = _as_plant(a, b).uncontrollable_modes()
    _same_modes(_as_plant(a, b * 10.0**log_scale).uncontrollable_modes(), base)


def test_defective_eigenvalue_is_reported_once():
    rng = np.random.default_rng(12)
    t = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    ti = np.linalg.inv(t)
    j = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -2.0]])  # Jordan block at 0
    a = t @ j @ ti
    # e1 (the eigenvector) cannot reach the top of the chain: the double mode 0 is uncontrollable
    stuck = _as_plant(a, t @ np.array([[1.0], [0.0], [1.0]]))
    _same_modes(stuck.unstabilizable_modes(), [0.0], tol=1e-7)
    # e2 (the end of the chain) drives the whole Jordan block
    driven = _as_plant(a, t @ np.array([[0.0], [1.0], [1.0]]))
    assert driven.uncontrollable_modes() == []
    # independent check: controllability-matrix ranks 2 and 3
    for plant, rank in ((stuck, 2), (driven, 3)):
        ctrb = np.hstack([np.linalg.matrix_power(a, i) @ plant.B for i in range(3)])
        assert np.linalg.matrix_rank(ctrb, tol=1e-9 * np.linalg.norm(ctrb, 2)) == rank


def test_real_part_tolerance_on_the_stability_boundary():
    a = np.diag([0.0, -1e-3, -5.0])
    p = _as_plant(a, np.zeros((3, 1)))
    scale = 5.0  # max(1, ‖A‖₂)
    _same_modes(p.unstabilizable_modes(), [0.0])  # Re λ = 0 counts as not stable
    _same_modes(p.unstabilizable_modes(re_tol=2e-3 / scale), [-1e-3, 0.0])
    _same_modes(p.uncontrollable_modes(), [-5.0, -1e-3, 0.0])


def test_pbh_rejects_bad_tolerances():
    p = _as_plant(np.eye(2), np.ones((2, 1)))
    for bad in (-1.0, np.nan, np.inf):
        with pytest.raises(errors.InputError, match="tol"):
            p.unstabilizable_modes(tol=bad)
        with pytest.raises(errors.InputError, match="re_tol"):
            p.undetectable_modes(re_tol=bad)
