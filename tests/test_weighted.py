"""The weighted generalized plant and its design.

- the augmented plant's frequency response is the product of its parts, block by block, on a
  frequency sweep (parts evaluated from their own realisations, written out here);
- the delivered controller, in the plant's own signals, makes with the *unweighted* plant
  the loop that the design made with the weighted one, once the weights are divided out
  (frequency by frequency);
- the design certifies, saves to a controller file and runs in the Rust runtime.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.controller_file import load_controller
from fdcontrol.errors import InputError, ParameterError, ShapeError, SynthesisError
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol.weighted.design import synthesize_weighted, weighted_loop
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol.weighted.weights import Weight, first_order, makeweight, second_order

OMEGA = np.geomspace(1e-2, 1e3, 25)


def response(a, b, c, d, om: float) -> np.ndarray:
    """``C (jωI − A)⁻¹ B + D``."""
    if a.shape[0] == 0:
        return np.asarray(d, dtype=complex)
    return c @ np.linalg.solve(1j * om * np.eye(a.shape[0]) - a, b) + d


def wresp(w: Weight, om: float) -> np.ndarray:
    return response(w.A, w.B, w.C, w.D, om)


def small_plant(seed: int = 3) -> Plant:
    """A stable random plant with ``D != 0`` (n = 4, nu = 2, nd = 2, nf = 1, ny = 3, nz = 2)."""
    g = np.random.default_rng(seed).standard_normal
    return Plant(
        A=g((4, 4)) - 3.0 * np.eye(4),
        B=g((4, 2)),
        Bd=g((4, 2)),
        Bf=g((4, 1)),
        C=g((3, 4)),
        D=0.3 * g((3, 2)),
        Dd=g((3, 2)),
        Df=g((3, 1)),
        Cz=g((2, 4)),
        Dz=g((2, 2)),
        Dzd=g((2, 2)),
        name="small",
    )


def weights():
    return {
        "z": [first_order(2.0, 3.0, 0.2), second_order(1.0, 5.0, 0.5, 0.1)],
        "u": makeweight(0.1, 10.0, 5.0),
        "e": makeweight(10.0, 1.0, 0.1),
        "d": [first_order(1.0, 4.0), 1.5],
        "f": first_order(1.0, 2.0),
        "noise": [0.01, 0.02, 0.03],
    }


def plant_blocks(p: Plant, om: float) -> dict[str, np.ndarray]:
    r = lambda b, c, d: response(p.A, b, c, d, om)  # noqa: E731
    return {
        "zd": r(p.Bd, p.Cz, p.Dzd),
        "zu": r(p.B, p.Cz, p.Dz),
        "zf": r(p.Bf, p.Cz, 0 * p.Cz @ p.Bf),
        "yd": r(p.Bd, p.C, p.Dd),
        "yu": r(p.B, p.C, p.D),
        "yf": r(p.Bf, p.C, p.Df),
    }


def test_augmented_response_is_the_product_of_its_parts():
    p = small_plant()
    wp = weighted_plant(p, **weights())
    aug, w = wp.augmented, wp.weights
    nu = p.nu
    for om in OMEGA:
        g = plant_blocks(p, om)
        wz, wu, we = (wresp(w[k], om) for k in ("W_z", "W_u", "W_e"))
        wd, wf, wn = (wresp(w[k], om) for k in ("W_d", "W_f", "W_n"))
        full = response(
            aug.A,
            np.hstack([aug.B1, aug.B2]),
            np.vstack([aug.C1, aug.C2]),
            np.block([[aug.D11, aug.D12], [aug.D21, aug.D22]]),
            om,
        )
        nz, nuw, ne, nd0, nv = aug.nz, aug.nu, aug.ne, aug.nd, aug.nv
        rows = {
            "z": slice(0, nz),
            "u": slice(nz, nz + nuw),
            "e": slice(nz + nuw, nz + nuw + ne),
            "y": slice(nz + nuw + ne, None),
        }
        cols = {
            "d": slice(0, nd0),
            "v": slice(nd0, nd0 + nv),
            "f": slice(nd0 + nv, nd0 + nv + p.nf),
        }
        ctrl = full[:, nd0 + nv + p.nf :]
        expected = {
            ("z", "d"): wz @ g["zd"] @ wd,
            ("z", "v"): 0 * wz @ np.zeros((p.nz, nv)),
            ("z", "f"): wz @ g["zf"] @ wf,
            ("u", "d"): np.zeros((nuw, nd0)),
            ("e", "d"): np.zeros((ne, nd0)),
            ("e", "f"): -we @ wf,
            ("y", "d"): g["yd"] @ wd,
            ("y", "v"): wn,
            ("y", "f"): g["yf"] @ wf,
        }
        for (r, c), want in expected.items():
            np.testing.assert_allclose(full[rows[r], cols[c]], want, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(ctrl[rows["z"], :nu], wz @ g["zu"], rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(ctrl[rows["u"], :nu], wu, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(ctrl[rows["e"], nu:], we, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(ctrl[rows["y"], :nu], g["yu"], rtol=1e-9, atol=1e-11)
        assert not np.any(ctrl[rows["y"], nu:]) and not np.any(ctrl[rows["z"], nu:])


def test_static_weights_give_a_plant_of_the_paper_form():
    p = small_plant()
    q = weighted_plant(p, noise=0.05, u=[[1e-2, 0.0], [0.0, 2e-2]]).as_plant()
    np.testing.assert_array_equal(q.Dd, np.hstack([p.Dd, 0.05 * np.eye(3)]))
    np.testing.assert_array_equal(q.Bd, np.hstack([p.Bd, np.zeros((4, 3))]))
    np.testing.assert_array_equal(q.Dz, np.vstack([p.Dz, np.diag([1e-2, 2e-2])]))
    np.testing.assert_array_equal(q.Cz, np.vstack([p.Cz, np.zeros((2, 4))]))
    np.testing.assert_array_equal(q.D, p.D)
    with pytest.raises(InputError, match="not of the form"):
        weighted_plant(p, noise=0.05, e=makeweight(10.0, 1.0, 0.1)).as_plant()


def test_the_builder_names_a_weight_of_the_wrong_size():
    with pytest.raises(ShapeError, match="W_n"):
        weighted_plant(small_plant(), noise=[0.1, 0.2])
    with pytest.raises(ShapeError, match="W_z"):
        weighted_plant(small_plant(), z=np.eye(3))


def remove_weights(wp, loop_resp: np.ndarray, om: float) -> tuple[np.ndarray, np.ndarray]:
    """``T_zd``, ``T_ed``, ``T_zf``, ``T_ef`` of the unweighted loop from the weighted loop's
    response by dividing the (square, invertible) weights out."""
    aug, w = wp.augmented, wp.weights
    inv = lambda k: np.linalg.inv(wresp(w[k], om))  # noqa: E731
    z, e, d, f = aug.rows("z"), aug.rows("e"), aug.columns("d"), aug.columns("f")
    t_zd = inv("W_z") @ loop_resp[z, d] @ inv("W_d")
    t_zf = inv("W_z") @ loop_resp[z, f] @ inv("W_f")
    t_ed = inv("W_e") @ loop_resp[e, d] @ inv("W_d")
    t_ef = inv("W_e") @ loop_resp[e, f] @ inv("W_f")
    return np.block([[t_zd, t_zf], [t_ed, t_ef]]), np.zeros(0)


def test_the_delivered_controller_makes_the_designed_loop_in_the_original_signals():
    p = small_plant()
    kw = weights()
    kw["d"] = [first_order(1.0, 4.0, 0.5), 1.5]  # invertible weights, so they divide out
    kw["f"] = first_order(1.0, 2.0, 0.3)
    kw["z"] = [first_order(2.0, 3.0, 0.2), 0.7]
    wp = weighted_plant(p, **kw)
    design = synthesize_weighted(wp)
    assert design.certified and design.controller.n == wp.augmented.A.shape[0]
    assert (design.controller.ny, design.controller.nu, design.controller.nr) == (3, 2, 1)
    loop_w = weighted_loop(wp.augmented, design.controller)
    plain = closed_loop(p, design.controller)
    for om in OMEGA:
        designed, _ = remove_weights(wp, response(loop_w.A, loop_w.B, loop_w.C, loop_w.D, om), om)
        real = response(plain.A, plain.B, plain.C, plain.D, om)
        np.testing.assert_allclose(real, designed, rtol=1e-7, atol=1e-9 * np.abs(real).max())


def test_the_certificate_bounds_a_frequency_sweep():
    design = synthesize_weighted(weighted_plant(small_plant(), **weights()))
    loop = weighted_loop(design.weighted.augmented, design.controller)
    sweep = max(
        np.linalg.norm(response(loop.A, loop.B, loop.C, loop.D, om), 2)
        for om in np.geomspace(1e-3, 1e4, 400)
    )
    assert sweep <= design.gamma_verified * (1 + 1e-9)
    assert sweep >= 0.98 * design.gamma_verified
    assert design.gamma_verified <= design.gamma * (1 + 1e-3)
    assert max(design.channel_norms().values()) <= design.gamma_verified * (1 + 1e-6)


def test_design_saves_and_runs_in_the_runtime(tmp_path):
    design = synthesize_weighted(weighted_plant(small_plant(), **weights()))
    path = design.save(tmp_path / "weighted.json", discrete_dt=1e-3)
    loaded = load_controller(path)
    for name, m in design.controller.matrices().items():
        np.testing.assert_array_equal(loaded.continuous.matrices()[name], m)
    assert loaded.provenance["certified"] is True
    assert [s.name for s in loaded.signals.r] == ["r_f1"]
    u, r = design.controller.discretize(1e-3).run(np.ones((50, 3)))
    assert u.shape == (50, 2) and r.shape == (50, 1)
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(r))


def test_a_singular_weighted_problem_is_refused_with_the_reason():
    with pytest.raises(SynthesisError, match="D21"):
        synthesize_weighted(weighted_plant(small_plant().replace(Dd=np.zeros((3, 2))), u=0.1))
    with pytest.raises(SynthesisError, match="D12"):
        synthesize_weighted(weighted_plant(small_plant(), noise=0.1, e=first_order(1.0, 1.0)))


def test_a_design_at_dt_is_discrete_and_certified_by_a_sweep_on_the_unit_circle():
    wp = weighted_plant(small_plant(), **weights())
    design = synthesize_weighted(wp, dt=0.01)
    assert design.controller.dt == 0.01 and design.certified
    aug = wp.augmented.discretize(0.01)
    loop = weighted_loop(aug, design.controller)
    assert np.max(np.abs(np.linalg.eigvals(loop.A))) < 1
    z = np.exp(1j * np.linspace(0.0, np.pi, 20001))
    sweep = max(np.linalg.norm(response(loop.A, loop.B, loop.C, loop.D, -1j * zk), 2) for zk in z)
    assert sweep <= design.gamma_verified * (1 + 1e-9)
    assert sweep >= 0.98 * design.gamma_verified
    # the design for the rate does at least as well as the hold of the continuous design
    held = synthesize_weighted(wp).controller.discretize(0.01)
    held_loop = weighted_loop(aug, held)
    held_sweep = max(
        np.linalg.norm(response(held_loop.A, held_loop.B, held_loop.C, held_loop.D, -1j * zk), 2)
        for zk in z[::10]
    )
    assert design.gamma_verified <= held_sweep * (1 + 1e-6)


@pytest.mark.parametrize("dt", [None, 0.01])
def test_plant_coordinates_keep_the_map_and_follow_the_plants_state_units(dt):
    p = small_plant()
    balanced = synthesize_weighted(weighted_plant(p, **weights()), dt=dt)
    plant_coords = synthesize_weighted(weighted_plant(p, **weights()), dt=dt, coordinates="plant")
    point = 0.9j if dt is None else np.exp(0.9j)

    def tf(k) -> np.ndarray:
        a, b, c, d = k.io_matrices()
        return c @ np.linalg.solve(point * np.eye(a.shape[0]) - a, b) + d

    np.testing.assert_allclose(tf(plant_coords.controller), tf(balanced.controller), rtol=1e-7)
    # the same plant in other state units (x' = S x): the controller's state changes alike
    s = np.array([8.0, 0.25, 1.0, 4.0])
    q = p.replace(
        A=p.A * s[:, None] / s[None, :],
        B=p.B * s[:, None],
        Bd=p.Bd * s[:, None],
        Bf=p.Bf * s[:, None],
        C=p.C / s[None, :],
        Cz=p.Cz / s[None, :],
    )
    scaled = synthesize_weighted(weighted_plant(q, **weights()), dt=dt, coordinates="plant")
    full = np.ones(plant_coords.controller.n)
    full[plant_coords.weighted.augmented.blocks["plant"]] = s
    expected = plant_coords.controller.with_state_scale(full).matrices()
    for name, m in scaled.controller.matrices().items():
        np.testing.assert_allclose(m, expected[name], rtol=1e-6, atol=1e-9 * np.abs(m).max())
    with pytest.raises(ParameterError, match="coordinates"):
        synthesize_weighted(weighted_plant(p, **weights()), coordinates="modal")
