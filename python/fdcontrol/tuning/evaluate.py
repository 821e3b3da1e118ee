"""Goals on one plant: the channel problem, the local model (values and gradients) the tuner
steps on, and the independent certificate of the result.

For a :class:`~fdcontrol.tuning.goals.Gain` or :class:`~fdcontrol.tuning.goals.Variance`,
:func:`channel_problem` builds the problem whose closed loop is the goal's (weighted) channel
(the weights' states appended, the other inputs and outputs dropped), so every goal is a
function of the closed loop ``S(K)`` of :mod:`fdcontrol.tuning.loops`. The local model of a
:class:`Gain` is a set of cuts ``σ̄(T(jω_j)) + gⱼᵀ ΔK`` at the local maxima of ``σ̄`` on a
frequency grid (refined to the peak); of a :class:`Variance` its value and gradient; of the
pole goals one cut per pole near its boundary. The certificate is computed independently:
the Hamiltonian H∞ norm (:func:`fdcontrol.analysis.norms.hinf_peak`, discrete
:func:`~fdcontrol.analysis.discrete_norms.dhinf_peak`), the H2 norm from the Lyapunov
equation, the poles from ``numpy.linalg.eigvals``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from fdcontrol.analysis.discrete_norms import dhinf_peak
from fdcontrol.analysis.norms import hinf_peak
from fdcontrol.errors import FdcontrolError, InputError
from fdcontrol.synthesis.problem import Problem
from fdcontrol.tuning import loops
from fdcontrol.tuning.goals import ControllerPoles, Gain, Goal, Poles, Variance
from fdcontrol.weighted.weights import Weight, as_weight

#: Points of each frequency grid (log-spaced from the closed loop's slowest to fastest pole).
GRID_POINTS = 200
#: A local maximum of σ̄ enters the model when within this fraction of the level.
ACTIVE_FRACTION = 0.3
#: The step aims this far inside every hard goal (relative to the bound; pole margins are
#: normalised), so that a step the linearisation predicts feasible stays feasible.
INSIDE = 1e-4
#: A pole enters the model when its normalised margin to the boundary is above ``-POLE_ACTIVE``.
POLE_ACTIVE = 0.5


@dataclass(frozen=True)
class SignalNames:
    """Names of the columns of ``w`` and the rows of ``ζ`` of a plant's problem, by group."""

    inputs: dict[str, tuple[str, ...]]
    outputs: dict[str, tuple[str, ...]]

    @classmethod
    def of(cls, plant) -> SignalNames:
        """From a :class:`~fdcontrol.systems.plant.Plant` (``e_<fault>`` for the error rows)."""
        faults = tuple(plant.fault_names)
        return cls(
            inputs={"d": tuple(plant.disturbance_names), "f": faults},
            outputs={"z": tuple(plant.regulated_names), "e": tuple(f"e_{f}" for f in faults)},
        )

    @classmethod
    def of_weighted(cls, weighted) -> SignalNames:
        """From a :class:`~fdcontrol.weighted.plant.WeightedPlant`: groups ``d`` (``d₀``), ``v``
        (noise on each sensor, ``n_<sensor>``), ``f`` / ``z`` (``W_z z``), ``u`` (``W_u u``),
        ``e`` (``W_e e``); a group keeps the plant's names when the weight keeps its size."""
        g, plant = weighted.augmented, weighted.plant

        def named(size: int, names, prefix: str) -> tuple[str, ...]:
            names = tuple(names)
            return names if len(names) == size else tuple(f"{prefix}{i + 1}" for i in range(size))

        sizes = {name: s for name, s in g.inputs} | {("out", name): s for name, s in g.outputs}
        faults = tuple(plant.fault_names)
        return cls(
            inputs={
                "d": named(sizes["d"], plant.disturbance_names, "d0_"),
                "v": named(sizes["v"], (f"n_{y}" for y in plant.output_names), "v"),
                "f": named(sizes["f"], faults, "f0_"),
            },
            outputs={
                "z": named(sizes[("out", "z")], plant.regulated_names, "Wz_"),
                "u": named(sizes[("out", "u")], (f"Wu_{u}" for u in plant.input_names), "Wu_"),
                "e": named(sizes[("out", "e")], (f"e_{f}" for f in faults), "We_"),
            },
        )

    @classmethod
    def of_problem(cls, problem: Problem) -> SignalNames:
        """A problem's own groups, signals ``<group>1, <group>2, ...``."""
        return cls(
            inputs={g: tuple(f"{g}{i + 1}" for i in range(s)) for g, s in problem.inputs},
            outputs={g: tuple(f"{g}{i + 1}" for i in range(s)) for g, s in problem.outputs},
        )

    def select(self, side: str, wanted: Sequence[str]) -> list[int]:
        """Indices (in ``w`` or ``ζ``) of the groups or signals ``wanted``, in order.

        Raises
        ------
        InputError
            A name that is neither a group nor a signal of this side.
        """
        groups = self.inputs if side == "inputs" else self.outputs
        offsets, at = {}, 0
        for group, names in groups.items():
            offsets[group] = list(range(at, at + len(names)))
            at += len(names)
        flat = {
            name: i
            for group in groups
            for i, name in zip(offsets[group], groups[group], strict=True)
        }
        out: list[int] = []
        for name in wanted:
            if name in offsets:
                out.extend(offsets[name])
            elif name in flat:
                out.append(flat[name])
            else:
                raise InputError(
                    f"goal {side} {name!r} is not a signal group ({', '.join(groups)}) nor a "
                    f"signal ({', '.join(flat)})"
                )
        if not out:
            raise InputError(f"goal {side} {list(wanted)} select no signal")
        return out


def discrete_weight(w: Weight, dt: float | None) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of a weight in the design's time domain: the weight itself, or its
    bilinear (Tustin) map at ``dt``, which keeps every gain of the weight (at warped
    frequencies)."""
    if dt is None or w.n == 0:
        return w.A, w.B, w.C, w.D
    a, b, c, d, _ = scipy.signal.cont2discrete((w.A, w.B, w.C, w.D), dt, method="bilinear")
    return a, b, c, d


def channel_problem(
    p: Problem, rows: list[int], cols: list[int], out_weight=None, in_weight=None
) -> Problem:
    """The problem whose closed loop is ``W_o T[rows, cols] W_i`` (module docstring): inputs
    ``w̃`` into ``W_i`` (whose outputs drive the columns ``cols``), outputs ``W_o`` of the rows
    ``rows``; states ``[x; x_i; x_o]``; ``W`` as ``(A, B, C, D)`` in the problem's time
    domain, ``None`` the identity."""
    n, _, nv, _, ny = p.dims
    k = len(cols)
    ai, bi, ci, di = in_weight if in_weight is not None else _static(np.eye(k))
    ao, bo, co, do = out_weight if out_weight is not None else _static(np.eye(len(rows)))
    ni, no, mi, po = ai.shape[0], ao.shape[0], bi.shape[1], co.shape[0]
    b1, d11, d21 = p.B1[:, cols], p.D11[np.ix_(rows, cols)], p.D21[:, cols]
    c1, d12 = p.C1[rows], p.D12[rows]
    # z_rows = c1 x + d11 (ci x_i + di w̃) + d12 v
    a = np.block(
        [
            [p.A, b1 @ ci, np.zeros((n, no))],
            [np.zeros((ni, n)), ai, np.zeros((ni, no))],
            [bo @ c1, bo @ d11 @ ci, ao],
        ]
    )
    b1_new = np.vstack([b1 @ di, bi, bo @ d11 @ di])
    b2_new = np.vstack([p.B2, np.zeros((ni, nv)), bo @ d12])
    c1_new = np.hstack([do @ c1, do @ d11 @ ci, co])
    c2_new = np.hstack([p.C2, d21 @ ci, np.zeros((ny, no))])
    return Problem(
        A=a,
        B1=b1_new,
        B2=b2_new,
        C1=c1_new,
        C2=c2_new,
        D11=do @ d11 @ di,
        D12=do @ d12,
        D21=d21 @ di,
        D22=p.D22,
        inputs=(("w", mi),),
        outputs=(("z", po),),
        nu=p.nu,
        form=p.form,
        dt=p.dt,
    )


def white_noise_scale(density: np.ndarray, dt: float | None) -> np.ndarray:
    """The variance each unit input must carry so that ``‖T‖₂`` is the output RMS for white
    inputs of one-sided density ``density`` (unit²/Hz): ``S/2`` in continuous time
    (``variance = ∫₀^∞ |T(j2πf)|² S df = (S/2) ‖T‖₂²``), ``S/(2 dt)`` per sample in discrete time
    (the step-averaged samples of the noise, :func:`fdcontrol_railway.track.sample_variance`'s
    convention)."""
    return density / 2.0 if dt is None else density / (2.0 * dt)


def _static(gain: np.ndarray) -> tuple[np.ndarray, ...]:
    m, k = gain.shape
    return np.zeros((0, 0)), np.zeros((0, k)), np.zeros((m, 0)), gain


def _weight(value, name: str, size: int, dt: float | None):
    if value is None:
        return None
    w = as_weight(value, name, size, side="inputs" if name.endswith("output weight") else "square")
    return discrete_weight(w, dt)


@dataclass(frozen=True)
class Cut:
    """One linear piece of a goal's local model: ``value + slope · ΔK`` (``slope`` with the
    shape of the stacked controller), at frequency ``omega`` (rad/s) or pole ``where``."""

    value: float
    slope: np.ndarray
    where: complex | float = 0.0


@dataclass(frozen=True)
class Certified:
    """The independent value of a goal on a plant and whether it meets the goal's bound."""

    value: float
    bound: float | None
    ok: bool
    where: float | complex = float("nan")


class GoalOnPlant:
    """One goal compiled for one plant's problem (module docstring)."""

    def __init__(self, goal: Goal, problem: Problem, names: SignalNames, nk: int):
        self.goal = goal
        self.problem = problem
        self.dt = problem.dt if problem.form == "discrete" else None
        self.nk = nk
        if isinstance(goal, Gain | Variance):
            rows = names.select("outputs", goal.outputs)
            cols = names.select("inputs", goal.inputs)
            out_w = _weight(goal.weight, f"{goal.label} output weight", len(rows), self.dt)
            if isinstance(goal, Gain):
                in_w = _weight(goal.input_weight, f"{goal.label} input weight", len(cols), self.dt)
            else:
                density = np.broadcast_to(np.asarray(goal.density, float), (len(cols),))
                in_w = _static(np.diag(np.sqrt(white_noise_scale(density, self.dt))))
            self.channel = channel_problem(problem, rows, cols, out_w, in_w)
        else:
            self.channel = problem
        self.map = loops.loop_map(self.channel, nk)

    # ----------------------------------------------------------------- the local model
    def model(self, k: loops.ControllerMatrices, level: float) -> tuple[float, list[Cut]]:
        """The goal's value at ``k`` (a lower estimate for a :class:`Gain`: the refined
        grid peak) and the cuts within reach of ``level`` (the value that matters: the
        bound of a hard goal, the current objective of an objective)."""
        if isinstance(self.goal, ControllerPoles):
            return self._controller_poles(k, self.goal)
        loop = loops.close(self.map, k)
        if isinstance(self.goal, Poles):
            return self._poles(loop, self.goal)
        if not _stable(loop.A, self.dt):
            return float("inf"), []
        if isinstance(self.goal, Variance):
            value, g = loops.h2_value_gradient(loop, self.dt)
            return value, [Cut(value, loops.pullback(loop, g))]
        return self._gain(loop, level)

    def _gain(self, loop: loops.Loop, level: float) -> tuple[float, list[Cut]]:
        grid = frequency_grid(loop.A, self.dt)
        sig = np.linalg.svd(loops.response(loop, grid, self.dt), compute_uv=False)[:, 0]
        padded = np.concatenate([[-np.inf], sig, [-np.inf]])
        local = np.flatnonzero((sig >= padded[:-2]) & (sig >= padded[2:]))
        peaks = [refine_peak(loop, grid, int(i), self.dt) for i in local]
        value = max((s for _, s in peaks), default=float(sig.max()))
        threshold = (1 - ACTIVE_FRACTION) * max(level, value) if np.isfinite(level) else value
        cuts = []
        for w, s in peaks:
            if s >= threshold:
                sv, g = loops.sigma_gradient(loop, w, self.dt)
                cuts.append(Cut(sv, loops.pullback(loop, g), w))
        return value, cuts

    def _pole_terms(self, lam: np.ndarray, goal: Poles) -> tuple[list[list[float]], list[list]]:
        """Per pole, the normalised margins of a :class:`Poles` goal and their derivatives
        (:func:`pole_margins`)."""
        values: list[list[float]] = []
        derivs: list[list] = []
        for z in lam:
            terms = pole_margins(complex(z), goal, self.dt)
            values.append([c for c, _, _ in terms])
            derivs.append([(a, b) for _, a, b in terms])
        return values, derivs

    def _poles(self, loop: loops.Loop, goal: Poles) -> tuple[float, list[Cut]]:
        lam, x, y = loops.eigenvalue_gradients(loop.A)
        values, derivs = self._pole_terms(lam, goal)
        worst = max((max(cs) for cs in values), default=-np.inf)
        cuts = []
        for i, (cs, ds) in enumerate(zip(values, derivs, strict=True)):
            for c, (a, b) in zip(cs, ds, strict=True):
                if c >= -POLE_ACTIVE:
                    direction = loops.eigen_direction(x[:, i], y[:, i])
                    g_a = a * direction.real + b * direction.imag
                    slope = loops.pullback(loop, loops.grad_s_of(loop, g_a=g_a))
                    cuts.append(Cut(float(c), slope, lam[i]))
        return float(worst), cuts

    def _controller_poles(
        self, k: loops.ControllerMatrices, goal: ControllerPoles
    ) -> tuple[float, list[Cut]]:
        if k.n == 0:
            return -np.inf, []
        lam, x, y = loops.eigenvalue_gradients(k.A)
        cuts, values = [], []
        nv, ny = k.shape
        for i, z in enumerate(lam):
            if goal.max_real is not None:
                scale = max(abs(goal.max_real), 1.0)
                c, a, b = (z.real - goal.max_real) / scale, 1.0 / scale, 0.0
            else:
                c = abs(z) - _max_radius(goal)
                a, b = _abs_derivative(z)
            values.append(c)
            if c >= -POLE_ACTIVE:
                direction = loops.eigen_direction(x[:, i], y[:, i])
                slope = np.zeros((nv + k.n, ny + k.n))
                slope[nv:, ny:] = a * direction.real + b * direction.imag
                cuts.append(Cut(float(c), slope, z))
        return float(max(values)), cuts

    @property
    def aim(self) -> float:
        """How far inside its bound the tuner's step aims for this goal (normalised): a
        :class:`ControllerPoles` goal's ``margin``, else :data:`INSIDE`."""
        if isinstance(self.goal, ControllerPoles):
            scale = max(abs(self.goal.max_real), 1.0) if self.goal.max_real is not None else 1.0
            return max(self.goal.margin / scale, INSIDE)
        return INSIDE

    # ----------------------------------------------------------------- the certificate
    def certify(self, k: loops.ControllerMatrices) -> Certified:
        """The goal's value at ``k`` by an independent computation (module docstring)."""
        goal = self.goal
        if isinstance(goal, ControllerPoles):
            lam = np.linalg.eigvals(k.A) if k.n else np.zeros(0)
            if goal.max_real is not None:
                value = float(np.max(lam.real)) if lam.size else -np.inf
                return Certified(value, goal.max_real, bool(value < goal.max_real))
            value = float(np.max(np.abs(lam))) if lam.size else 0.0
            return Certified(value, goal.max_radius, bool(value < _max_radius(goal)))
        try:
            loop = loops.close(self.map, k)
        except FdcontrolError:
            return Certified(float("inf"), goal.bound, False)
        if isinstance(goal, Poles):
            lam = np.linalg.eigvals(loop.A)
            values, _ = self._pole_terms(lam, goal)
            worst = max(max(cs) for cs in values) if values else -np.inf
            return Certified(float(worst), 0.0, bool(worst <= 0))
        if not _stable(loop.A, self.dt):
            return Certified(float("inf"), goal.bound, False)
        if isinstance(goal, Variance):
            value = _h2_norm(loop, self.dt)
            where = float("nan")
        else:
            if self.dt is None:
                peak = hinf_peak(*loop.system)
            else:
                peak = dhinf_peak(*loop.system, dt=self.dt)
            value, where = float(peak.norm), float(peak.frequency)
        ok = goal.bound is None or value <= goal.bound * (1 + 1e-9)
        return Certified(value, goal.bound, bool(ok and np.isfinite(value)), where)


def _max_radius(goal: ControllerPoles) -> float:
    """The bound ``|z| <= max_radius`` of a goal without ``max_real`` (one of the two is set)."""
    if goal.max_radius is None:
        raise InputError(f"{goal.label} has neither max_real nor max_radius")
    return goal.max_radius


def pole_margins(z: complex, goal: Poles, dt: float | None) -> list[tuple[float, float, float]]:
    """The normalised margins ``c(λ) <= 0`` of the pole ``z`` in the regions of ``goal``, each
    with its derivative ``dc = a Re dλ + b Im dλ``: ``(c, a, b)``. Each margin is divided by
    its region's scale: ``max(α, 1)`` (1/s) for ``alpha``, ``ρ`` for ``rho``, ``|λ|`` (or
    ``|δ|``, ``δ = (z − 1)/dt``) for ``min_damping``; discrete radii are dimensionless."""
    out: list[tuple[float, float, float]] = []

    def add(c: float, a: float, b: float, scale: float = 1.0) -> None:
        out.append((c / scale, a / scale, b / scale))

    zeta = goal.min_damping
    if dt is None:
        if goal.alpha is not None:
            add(z.real + goal.alpha, 1.0, 0.0, max(goal.alpha, 1.0))
        if goal.rho is not None:
            add(abs(z) - goal.rho, *_abs_derivative(z), goal.rho)
        if zeta is not None:
            a, b = _abs_derivative(z)
            add(zeta * abs(z) + z.real, zeta * a + 1.0, zeta * b, max(abs(z), 1e-12))
        return out
    delta = (z - 1.0) / dt
    radii = [r for r in (goal.radius,) if r is not None]
    if goal.alpha is not None:
        radii.append(float(np.exp(-goal.alpha * dt)))
    if radii:
        add(abs(z) - min(radii), *_abs_derivative(z))
    if goal.rho is not None:
        a, b = _abs_derivative(delta)
        add(abs(delta) - goal.rho, a / dt, b / dt, goal.rho)
    if zeta is not None:
        a, b = _abs_derivative(delta)
        scale = max(abs(delta), 1e-12)
        add(zeta * abs(delta) + delta.real, (zeta * a + 1.0) / dt, zeta * b / dt, scale)
    return out


def _abs_derivative(z: complex) -> tuple[float, float]:
    """``d|z| = a Re dz + b Im dz``: ``(Re z, Im z)/|z|`` (``(1, 0)`` at 0)."""
    r = abs(z)
    if r == 0:
        return 1.0, 0.0
    return z.real / r, z.imag / r


def _stable(a: np.ndarray, dt: float | None) -> bool:
    if a.size == 0:
        return True
    lam = np.linalg.eigvals(a)
    return bool(np.max(np.abs(lam)) < 1) if dt is not None else bool(np.max(lam.real) < 0)


def _h2_norm(loop: loops.Loop, dt: float | None) -> float:
    """``‖T‖₂`` from the controllability Gramian alone (an independent route from the
    gradient's observability Gramian)."""
    a, b, c, d = loop.system
    if dt is None:
        if np.any(d):
            return float("inf")
        p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
        return float(np.sqrt(max(np.trace(c @ p @ c.T), 0.0)))
    p = loops.solve_stein(a, b @ b.T)
    return float(np.sqrt(max(np.trace(c @ p @ c.T + d @ d.T), 0.0)))


def frequency_grid(a: np.ndarray, dt: float | None) -> np.ndarray:
    """``0`` and a log grid (rad/s) from a tenth of the slowest to ten times the fastest pole
    of ``a`` (discrete: their ``log z / dt`` rates, up to the Nyquist frequency ``π/dt``)."""
    lam = np.linalg.eigvals(a) if a.size else np.zeros(0)
    if dt is not None:
        lam = np.log(np.where(lam == 0, 1e-300, lam)) / dt
    mags = np.abs(lam)
    mags = mags[mags > 0]
    low, high = (mags.min() / 10, mags.max() * 10) if mags.size else (1e-2, 1e2)
    if dt is not None:
        high = min(high, np.pi / dt)
        low = min(low, high / 10)
    return np.concatenate([[0.0], np.logspace(np.log10(low), np.log10(high), GRID_POINTS)])


def refine_peak(loop: loops.Loop, grid: np.ndarray, i: int, dt: float | None):
    """``(ω, σ̄)`` of the local maximum of ``σ̄(T(jω))`` bracketed by the grid points around
    ``grid[i]``, by golden-section search in ``log ω`` (or at the grid end it stays)."""

    def sigma(w: float) -> float:
        return float(np.linalg.svd(loops.response(loop, np.array([w]), dt)[0], compute_uv=False)[0])

    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    if lo <= 0 or hi <= lo:
        return float(grid[i]), sigma(float(grid[i]))
    a, b = np.log(lo), np.log(hi)
    ratio = (np.sqrt(5) - 1) / 2
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = sigma(np.exp(c)), sigma(np.exp(d))
    for _ in range(30):
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = sigma(np.exp(c))
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = sigma(np.exp(d))
        if b - a < 1e-6:
            break
    w = float(np.exp(c if fc > fd else d))
    s_end = sigma(float(grid[i]))
    best = max(fc, fd)
    return (w, best) if best >= s_end else (float(grid[i]), s_end)
