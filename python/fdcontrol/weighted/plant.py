"""The weighted generalized plant of the integrated problem (MATLAB ``augw`` for eq. (9)).

Given a plant (1)-(3) and weights (:mod:`fdcontrol.weighted.weights`), :func:`weighted_plant`
builds the augmented plant whose H∞ problem is

.. math::

    \\left\\| \\begin{bmatrix} W_z T_{zd} W_d & W_z T_{zf} W_f & 0 \\\\
    W_u T_{ud} W_d & W_u T_{uf} W_f & \\cdot \\\\
    W_e T_{ed} W_d & W_e T_{ef} W_f & \\cdot \\end{bmatrix} \\right\\|_\\infty < γ

with the exogenous inputs ``d₀`` (shaped by ``W_d`` into the plant's ``d``), sensor noise
``v`` (``W_n v`` added to ``y``; the noise columns are appended to ``d``) and ``f₀`` (shaped
by ``W_f`` into the faults ``f``), and the regulated outputs ``W_z z``, ``W_u u`` (effort)
and ``W_e e`` with ``e = r − f`` (so ``r`` tracks ``f`` where ``W_e`` is large).

The controller of this problem maps the plant's *own* measurements ``y`` to the plant's own
``u`` and ``r``: the weights' states are states of the generalized plant, so a full-order
controller carries copies of them, and no signal of the delivered controller is weighted.
:func:`fdcontrol.weighted.design.synthesize_weighted` designs and certifies it.

Signals are stacked in the order ``x = [x_d; x_f; x_n; x_plant; x_z; x_u; x_e]``,
``w = [d₀; v; f₀]``, controls ``[u; r]``, regulated ``[W_z z; W_u u; W_e e]``, measured ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdcontrol.errors import InputError
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.transforms import LoopShift
from fdcontrol.systems.plant import Plant
from fdcontrol.weighted.weights import Weight, as_weight

#: Order of the state blocks of the augmented plant.
STATE_BLOCKS = ("W_d", "W_f", "W_n", "plant", "W_z", "W_u", "W_e")


@dataclass(frozen=True)
class AugmentedPlant(Problem):
    """A :class:`~fdcontrol.synthesis.problem.Problem` ``ẋ = A x + B1 w + B2 v``,
    ``ζ = C1 x + D11 w + D12 v``, ``y = C2 x + D21 w + D22 v`` with ``v = [u; r]`` and
    ``D22 = [D 0]`` (the plant's ``D``), whose input groups are ``d`` (``d₀``), ``v`` (sensor
    noise), ``f`` (``f₀``) and output groups ``z`` (``W_z z``), ``u`` (``W_u u``), ``e``
    (``W_e e``).

    ``blocks`` maps each state block of :data:`STATE_BLOCKS` to its slice of ``x``.
    """

    blocks: dict[str, slice] = field(default_factory=dict)

    @property
    def nd(self) -> int:
        """Columns of ``d₀`` in ``w``."""
        return _size(self.columns("d"))

    @property
    def nv(self) -> int:
        """Columns of the sensor noise in ``w``."""
        return _size(self.columns("v"))

    @property
    def nf(self) -> int:
        """Columns of ``f₀`` in ``w`` (one per fault)."""
        return _size(self.columns("f"))

    @property
    def nz(self) -> int:
        """Rows of ``W_z z`` in ``ζ``."""
        return _size(self.rows("z"))

    @property
    def n_effort(self) -> int:
        """Rows of ``W_u u`` in ``ζ`` (0 without an effort weight)."""
        return _size(self.rows("u"))

    @property
    def ne(self) -> int:
        """Rows of ``W_e e`` in ``ζ``."""
        return _size(self.rows("e"))

    def generalized(self) -> Problem:
        """The problem for the loop-shifted measurement ``y₀ = y − D u`` (``D22 = 0``)."""
        return LoopShift.of(self).forward(self)


def _size(s: slice) -> int:
    return s.stop - s.start


@dataclass(frozen=True)
class WeightedPlant:
    """A plant, its weights and the augmented plant they make (see :func:`weighted_plant`)."""

    plant: Plant
    weights: dict[str, Weight]
    augmented: AugmentedPlant

    def as_plant(self) -> Plant:
        """The augmented plant as a :class:`~fdcontrol.systems.plant.Plant` (1)-(3), so that
        :func:`fdcontrol.synthesize` (any method, pole regions) applies.

        Possible when the error rows are exactly ``r − f₀``: ``W_e = I`` and ``W_f = I``
        (static), which leaves every other weight free. Disturbances are ``[d₀; v]``,
        regulated outputs ``[W_z z; W_u u]``.

        Raises
        ------
        InputError
            ``W_e`` or ``W_f`` is dynamic or not the identity.
        """
        g, nu = self.augmented, self.plant.nu
        e, f, r = g.rows("e"), g.columns("f"), slice(nu, None)
        nf = g.nf
        exact = (
            np.array_equal(g.D12[e, r], np.eye(nf))
            and not np.any(g.D12[e, :nu])
            and np.array_equal(g.D11[e, f], -np.eye(nf))
            and not np.any(g.D11[e, : g.nd + g.nv])
            and not np.any(g.C1[e])
            and not np.any(g.B2[:, r])
            and g.ne == nf
        )
        if not exact:
            raise InputError(
                "the weighted plant is not of the form (1)-(3): its error rows are not r - f "
                "(W_e and W_f must both be the identity); use synthesize_weighted"
            )
        z = slice(0, g.nz + g.n_effort)
        dv = slice(0, g.nd + g.nv)
        p = self.plant
        return Plant(
            A=g.A,
            B=g.B2[:, :nu],
            Bd=g.B1[:, dv],
            Bf=g.B1[:, f],
            C=g.C2,
            D=g.D22[:, :nu],
            Dd=g.D21[:, dv],
            Df=g.D21[:, f],
            Cz=g.C1[z],
            Dz=g.D12[z, :nu],
            Dzd=g.D11[z, dv],
            name=f"{p.name}, weighted",
            input_names=p.input_names,
            input_units=p.input_units,
            fault_names=p.fault_names,
            fault_units=p.fault_units,
            output_names=p.output_names,
            output_units=p.output_units,
        )


def weighted_plant(
    plant: Plant,
    *,
    z=None,
    u=None,
    e=None,
    d=None,
    f=None,
    noise=None,
) -> WeightedPlant:
    """The augmented plant of ``plant`` with frequency weights.

    Parameters
    ----------
    plant
        The plant (1)-(3).
    z
        Output weight on the regulated outputs (``nz`` inputs, any number of outputs);
        default the identity.
    u
        Effort weight on the control (``nu`` inputs, any number of outputs, per N for a
        force); default none (no effort rows).
    e
        Weight on the fault-estimation error ``e = r − f`` (``nf x nf``); default the
        identity. A low-pass weight asks for accuracy where faults live.
    d
        Input weight producing ``d`` (``nd`` outputs, any number of inputs: e.g. one track
        spectrum feeding both bogies); default the identity.
    f
        Input weight producing ``f`` (``nf x nf``), the fault bandwidth; default the identity.
    noise
        Sensor noise added to ``y``: a weight with ``ny`` outputs (a number is the same level
        on every sensor, a sequence one level per sensor, in the sensor's unit per unit of
        noise); appended to ``d``. Default none.

    Each weight may be anything :func:`~fdcontrol.weighted.weights.as_weight` accepts; a SISO
    weight is repeated on every channel.

    Raises
    ------
    ParameterError, ShapeError
        A weight is unstable, improper, discrete-time or of the wrong size (the message
        names it).
    """
    if not isinstance(plant, Plant):
        raise InputError(f"`plant` must be a Plant, got {type(plant).__name__}")
    weights = {
        "W_d": as_weight(1.0 if d is None else d, "W_d", plant.nd, side="outputs"),
        "W_f": as_weight(1.0 if f is None else f, "W_f", plant.nf),
        "W_z": as_weight(1.0 if z is None else z, "W_z", plant.nz, side="inputs"),
        "W_e": as_weight(1.0 if e is None else e, "W_e", plant.nf),
    }
    empty_u = Weight.static(np.zeros((0, plant.nu)), "W_u")
    empty_n = Weight.static(np.zeros((plant.ny, 0)), "W_n")
    weights["W_u"] = empty_u if u is None else as_weight(u, "W_u", plant.nu, side="inputs")
    weights["W_n"] = empty_n if noise is None else as_weight(noise, "W_n", plant.ny, side="outputs")
    return WeightedPlant(plant=plant, weights=weights, augmented=_augment(plant, weights))


class _Signals:
    """Signals as rows of one matrix acting on ``[x; w; v]`` of the augmented plant."""

    def __init__(self, sizes: dict[str, int], exogenous: dict[str, int], controls: int):
        self.blocks: dict[str, slice] = {}
        start = 0
        for name in STATE_BLOCKS:
            self.blocks[name] = slice(start, start + sizes[name])
            start += sizes[name]
        self.n = start
        self.inputs: dict[str, slice] = {}
        for name, size in exogenous.items():
            self.inputs[name] = slice(start, start + size)
            start += size
        self.inputs["v"] = slice(start, start + controls)
        self.width = start + controls

    def pick(self, where: slice, rows: np.ndarray) -> np.ndarray:
        """``rows`` (k x size) placed at ``where`` in a k x width matrix."""
        out = np.zeros((rows.shape[0], self.width))
        out[:, where] = rows
        return out

    def state(self, name: str, matrix: np.ndarray) -> np.ndarray:
        return self.pick(self.blocks[name], matrix)

    def exo(self, name: str, matrix: np.ndarray) -> np.ndarray:
        return self.pick(self.inputs[name], matrix)


def _augment(p: Plant, w: dict[str, Weight]) -> AugmentedPlant:
    sizes = {name: (p.n if name == "plant" else w[name].n) for name in STATE_BLOCKS}
    nd0, nv, nf = w["W_d"].inputs, w["W_n"].inputs, p.nf
    s = _Signals(sizes, {"d": nd0, "nv": nv, "f": nf}, p.nu + nf)
    u_sig = s.exo("v", np.eye(p.nu, p.nu + nf))
    r_sig = s.exo("v", np.eye(nf, p.nu + nf, p.nu))

    def through(name: str, signal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """State derivative rows and output rows of weight ``name`` driven by ``signal``."""
        wt = w[name]
        return (s.state(name, wt.A) + wt.B @ signal, s.state(name, wt.C) + wt.D @ signal)

    xd_dot, d_sig = through("W_d", s.exo("d", np.eye(nd0)))
    xf_dot, f_sig = through("W_f", s.exo("f", np.eye(nf)))
    xn_dot, n_sig = through("W_n", s.exo("nv", np.eye(nv)))
    x = s.state("plant", np.eye(p.n))
    x_dot = p.A @ x + p.Bd @ d_sig + p.B @ u_sig + p.Bf @ f_sig
    z_sig = p.Cz @ x + p.Dzd @ d_sig + p.Dz @ u_sig
    y_sig = p.C @ x + p.Dd @ d_sig + p.D @ u_sig + p.Df @ f_sig + n_sig
    xz_dot, zw = through("W_z", z_sig)
    xu_dot, uw = through("W_u", u_sig)
    xe_dot, ew = through("W_e", r_sig - f_sig)
    dyn = np.vstack([xd_dot, xf_dot, xn_dot, x_dot, xz_dot, xu_dot, xe_dot])
    out = np.vstack([zw, uw, ew])
    n, nw = s.n, nd0 + nv + nf
    return AugmentedPlant(
        A=dyn[:, :n],
        B1=dyn[:, n : n + nw],
        B2=dyn[:, n + nw :],
        C1=out[:, :n],
        C2=y_sig[:, :n],
        D11=out[:, n : n + nw],
        D12=out[:, n + nw :],
        D21=y_sig[:, n : n + nw],
        D22=y_sig[:, n + nw :],
        inputs=(("d", nd0), ("v", nv), ("f", nf)),
        outputs=(("z", zw.shape[0]), ("u", uw.shape[0]), ("e", ew.shape[0])),
        nu=p.nu,
        blocks=s.blocks,
    )
