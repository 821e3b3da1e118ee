"""A bank of structured residual generators from the measured ``u`` and ``y``.

Each generator ``i`` is a row ``r_i = N_i(s) [y; u] / p_i(s)`` with ``N_i`` in the left
nullspace of ``[G_yu G_yd G_yf_S; I 0 0]`` for its decoupled fault subset ``S_i``
(:func:`fdcontrol.detection.isolation.nullspace_basis`; Varga 2017, §5.2, "nullspace
method"): exactly insensitive to the disturbances, to ``u`` and to the faults of ``S_i``,
so it responds to the faults alone whatever controller closes the loop. ``p_i(s) =
Π (s + a)`` with chosen rates ``a`` (rad/s) makes it proper and stable (Varga's
"pole assignment by a left coprime factor" in its simplest form: the basis has no finite
zeros, so any stable denominator of the basis degree gives a proper stable generator).

Within the nullspace the row is the combination ``c`` of the basis rows that maximises the
*least visible* of the faults it must see against the sensor noise: ``max_c min_j max_ω
σ_j |c · R_j(jω)|`` over DC and the band grid, with fault scales ``σ_j`` and ``cᵀ W c = 1``
(``W`` the noise gain averaged over the band), by a deterministic multi-start Nelder-Mead
search (the basis has a few rows). A fault seen only off DC (a bias visible at its onset
only) thus gets its share. The row is then scaled so that its largest scaled fault response
over DC and the band is 1.

The bank realises all rows in one state space (observer canonical form per row, a block-diagonal
whole): ``ξ' = A ξ + B_y y + B_u u``, ``r = C ξ + D_y y + D_u u``; :meth:`ResidualBank.
discretize` gives the sampled bank (ZOH or Tustin), and :func:`append_bank` appends it to a
controller of eq. (4) as extra residual rows with their own states, so a controller file,
the Rust runtime and the replay run it unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from fdcontrol import _core
from fdcontrol.detection.isolation import (
    DEFAULT_BAND,
    DEFAULT_POINTS,
    SEEN_TOL,
    NullspaceBasis,
    Signals,
    fault_columns,
    frequency_grid,
    nullspace_basis,
    pattern,
    plant_signals,
)
from fdcontrol.detection.structure import transfer_at
from fdcontrol.errors import InputError, ParameterError, ShapeError
from fdcontrol.runtime.controller import Controller, controller

#: Default rate (rad/s) of every pole of the generators' denominators.
DEFAULT_RATE = 20.0
#: Fixed seed of the search for a combination that sees every fault it must (deterministic).
_SEARCH_SEED = 20260612


@dataclass(frozen=True, eq=False)
class Generator:
    """One residual: decoupled from the disturbances and the faults ``decoupled``; ``sees``
    the expected structure row (generic), ``sees_dc`` at DC; ``numerator`` the coefficients of
    ``N(s)`` (row ``k``: of ``s^k``, on ``[y; u]``), ``rates`` the roots ``−a`` of ``p(s)``."""

    decoupled: tuple[int, ...]
    sees: tuple[bool, ...]
    sees_dc: tuple[bool, ...]
    numerator: np.ndarray
    rates: tuple[float, ...]

    @property
    def degree(self) -> int:
        return self.numerator.shape[0] - 1

    def denominator(self) -> np.ndarray:
        """Coefficients ``p_0 … p_m`` of ``p(s) = Π (s + a)`` (ascending powers, ``p_m = 1``)."""
        return np.real(np.poly([-a for a in self.rates]))[::-1]

    def at(self, s: complex) -> np.ndarray:
        """``N(s) / p(s)`` on ``[y; u]``, shape ``(ny + nu,)``."""
        num = np.sum([c * s**k for k, c in enumerate(self.numerator)], axis=0)
        den = np.sum([c * s**k for k, c in enumerate(self.denominator())], axis=0)
        return np.asarray(num / den)

    def realization(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` from ``[y; u]`` to ``r`` (observer canonical form, balanced)."""
        m, p, num = self.degree, self.denominator(), self.numerator
        d = num[m][None, :]
        if m == 0:
            return np.zeros((0, 0)), np.zeros((0, num.shape[1])), np.zeros((1, 0)), d
        a = np.zeros((m, m))
        a[1:, :-1] = np.eye(m - 1)
        a[:, -1] = -p[:m]
        b = num[:m] - np.outer(p[:m], num[m])
        c = np.zeros((1, m))
        c[0, -1] = 1.0
        _, (scale, _) = scipy.linalg.matrix_balance(a, separate=True, permute=False)
        return a * (1 / scale)[:, None] * scale[None, :], b / scale[:, None], c * scale, d


@dataclass(frozen=True, eq=False)
class ResidualBank:
    """Residual generators on ``[y; u]`` of a plant (continuous, or sampled every ``dt``).

    ``A, B_y, B_u, C, D_y, D_u``: ``ξ' = A ξ + B_y y + B_u u`` (or ``ξ[k+1] = …``), ``r = C ξ +
    D_y y + D_u u``. ``structure`` (``nr x nf`` 0/1) is what each row sees generically,
    ``structure_dc`` at DC; names of faults, sensors and controls travel with it.
    """

    generators: tuple[Generator, ...]
    A: np.ndarray
    B_y: np.ndarray
    B_u: np.ndarray
    C: np.ndarray
    D_y: np.ndarray
    D_u: np.ndarray
    fault_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    dt: float | None = None
    method: str | None = None
    labels: tuple[str, ...] = field(default=())

    @property
    def nr(self) -> int:
        return self.C.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def ny(self) -> int:
        return self.B_y.shape[1]

    @property
    def nu(self) -> int:
        return self.B_u.shape[1]

    @property
    def structure(self) -> np.ndarray:
        return np.array([g.sees for g in self.generators], dtype=int)

    @property
    def structure_dc(self) -> np.ndarray:
        return np.array([g.sees_dc for g in self.generators], dtype=int)

    def at(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``(R_y(s), R_u(s))`` of the realization: ``s`` in rad/s (continuous) or ``z``."""
        n = self.n
        inv = np.linalg.solve(s * np.eye(n) - self.A, np.hstack([self.B_y, self.B_u]) + 0j)
        g = self.C @ inv + np.hstack([self.D_y, self.D_u])
        return g[:, : self.ny], g[:, self.ny :]

    def discretize(self, dt: float, method: str = "tustin") -> ResidualBank:
        """The bank sampled every ``dt`` s with ``(y[k], u[k])``: ``"zoh"`` (the runtime's exact
        hold, :func:`fdcontrol._core.discretize`) or ``"tustin"`` (bilinear, exact for inputs
        linear between samples to second order)."""
        if self.dt is not None:
            raise ParameterError("the bank is already sampled")
        if not (isinstance(dt, float | int) and np.isfinite(dt) and dt > 0):
            raise ParameterError(f"`dt` must be finite and > 0 s, got {dt!r}")
        b = np.hstack([self.B_y, self.B_u])
        dd = np.hstack([self.D_y, self.D_u])
        if method == "zoh":
            if self.n:
                ad, bd = _core.discretize(self.A, b, float(dt), "zoh")
            else:
                ad, bd = self.A.copy(), b.copy()
            cd = self.C
        elif method == "tustin":
            eye = np.eye(self.n)
            left = np.linalg.inv(eye - self.A * dt / 2)
            ad = left @ (eye + self.A * dt / 2)
            bd = left @ b * dt
            cd = self.C @ left
            dd = dd + self.C @ left @ b * (dt / 2)
        else:
            raise ParameterError(f"`method` must be 'zoh' or 'tustin', got {method!r}")
        ny = self.ny
        return ResidualBank(
            self.generators,
            ad,
            bd[:, :ny],
            bd[:, ny:],
            cd,
            dd[:, :ny],
            dd[:, ny:],
            self.fault_names,
            self.output_names,
            self.input_names,
            float(dt),
            method,
            self.labels,
        )


def _combination(basis: NullspaceBasis, signals: Signals, sees, grid, scales, noise):
    """Weights ``c`` over the basis rows (module docstring) and the row's numerator."""
    q = basis.rows
    degree = max(basis.degrees)
    rows = np.array(
        [np.pad(cf, ((0, degree - cf.shape[0] + 1), (0, 0))) for cf in basis.coefficients]
    )
    if q == 1:
        return rows[0]
    ny = signals.ny
    points = [0.0, *(1j * w for w in grid)]
    must = np.flatnonzero(sees)
    gains = np.zeros((len(points), q, must.size), dtype=complex)
    w_form = np.zeros((q, q))
    for k, s in enumerate(points):
        n_s = basis.at(s)
        gains[k] = (n_s @ fault_columns(signals, s))[:, must] * scales[must][None, :]
        if k:
            ny_part = n_s[:, :ny] * noise[None, :]
            w_form += np.real(ny_part @ ny_part.conj().T) / len(grid)
    w_form += 1e-12 * np.trace(w_form) * np.eye(q) / q
    root = np.linalg.cholesky(w_form)
    whiten = np.linalg.inv(root).T  # c = whiten @ x has unit noise for a unit x

    def visibility(x: np.ndarray) -> float:
        c = whiten @ (x / np.linalg.norm(x))
        return float(np.min(np.max(np.abs(np.einsum("i,kij->kj", c, gains)), axis=0)))

    rng = np.random.default_rng(_SEARCH_SEED)
    starts = [*np.eye(q), *rng.standard_normal((64, q))]
    best = max(starts, key=visibility)
    for _ in range(3):
        result = scipy.optimize.minimize(
            lambda x: -visibility(x), best, method="Nelder-Mead", options={"xatol": 1e-6}
        )
        best = result.x if -result.fun >= visibility(best) else best
    c = whiten @ (best / np.linalg.norm(best))
    return np.tensordot(c, rows, axes=1)


def _sees(numerator, signals: Signals, j: int, points) -> bool:
    """The row ``numerator`` responds to fault ``j`` at some point (relative to its size)."""
    ny, sy = signals.ny, signals.output_scale()
    for s in points:
        n_s = np.sum([c * s**k for k, c in enumerate(numerator)], axis=0)
        g = fault_columns(signals, s)[:, j]
        size = np.linalg.norm(n_s[:ny] / sy) * np.linalg.norm(sy * g[:ny])
        if size > 0 and abs(n_s @ g) > SEEN_TOL * size:
            return True
    return False


def design_bank(
    plant,
    rows: Sequence[Sequence[int]] | None = None,
    *,
    disturbances: Sequence[int] | None = None,
    rate: float | Sequence[float] = DEFAULT_RATE,
    band: tuple[float, float] = DEFAULT_BAND,
    points: int = DEFAULT_POINTS,
    fault_scale: Sequence[float] | None = None,
    noise: Sequence[float] | None = None,
) -> ResidualBank:
    """Design the bank of generators for the decoupled fault subsets ``rows``.

    Parameters
    ----------
    plant
        A continuous :class:`~fdcontrol.Plant` with faults (``with_sensor_faults``,
        ``with_actuator_faults``).
    rows
        One subset of fault indices per residual; default ``{j}`` for every fault ``j`` (each
        residual blind to one fault: Varga's dedicated scheme), rows with equal structure
        (faults dragged along) kept once.
    disturbances
        Disturbance columns to decouple (default all; leave noise channels out).
    rate
        Pole rate(s) ``a`` (rad/s, > 0) of ``p(s)``: one for all poles, or one per pole of the
        highest degree.
    band, points
        Frequency grid (rad/s) of the combination's criterion and of the structure.
    fault_scale
        Size of each fault in its unit (e.g. the bias to isolate); default 1.
    noise
        Noise density of each sensor (its unit/√Hz); default 1 per scaled output.

    Raises
    ------
    InputError
        A row decouples every residual away (no nullspace left), or bad indices.
    ParameterError
        A bad rate, band, scale or noise.
    """
    signals = plant_signals(plant, disturbances)
    nf, ny = signals.nf, signals.ny
    grid = frequency_grid(band, points)
    scales = _positive_vector("fault_scale", fault_scale, nf)
    noise_v = (
        1.0 / signals.output_scale()
        if noise is None
        else _positive_vector("noise", noise, ny, allow_zero=True)
    )
    if rows is None:
        rows = [(j,) for j in range(nf)]
    generators, seen_rows, labels = [], [], []
    for subset in rows:
        basis = nullspace_basis(signals, subset)
        if basis.rows == 0:
            names = [signals.fault_names[j] for j in subset]
            raise InputError(
                f"no residual is decoupled from the disturbances and the faults {names}: "
                f"rank [G_yd G_yf] = ny = {ny}"
            )
        pat = pattern(signals, subset, grid, basis=basis)
        if pat.generic in seen_rows or not any(pat.generic):
            continue
        seen_rows.append(pat.generic)
        numerator = _combination(basis, signals, pat.generic, grid, scales, noise_v)
        rates = _rates(rate, numerator.shape[0] - 1)
        g = Generator(tuple(subset), pat.generic, pat.dc, numerator, rates)
        peak = max(
            abs(g.at(s) @ fault_columns(signals, s)[:, j]) * scales[j]
            for s in (0.0, *(1j * w for w in grid))
            for j in np.flatnonzero(pat.generic)
        )
        generators.append(Generator(g.decoupled, g.sees, g.sees_dc, numerator / peak, rates))
        dec = ",".join(signals.fault_names[j] for j in subset) or "-"
        labels.append(f"r_not[{dec}]")
    return _assemble(generators, signals, tuple(labels))


def _rates(rate, degree: int) -> tuple[float, ...]:
    values = np.atleast_1d(np.asarray(rate, dtype=float))
    if values.ndim != 1 or not np.all(np.isfinite(values) & (values > 0)):
        raise ParameterError(f"`rate` must be finite and > 0 rad/s, got {rate!r}")
    if values.size == 1:
        return (float(values[0]),) * degree
    if values.size < degree:
        raise ParameterError(f"`rate` has {values.size} values, a generator needs {degree}")
    return tuple(float(v) for v in values[:degree])


def _positive_vector(name: str, values, size: int, *, allow_zero: bool = False) -> np.ndarray:
    if values is None:
        return np.ones(size)
    v = np.asarray(values, dtype=float)
    if v.shape != (size,):
        raise ShapeError(f"`{name}` has shape {v.shape}, expected ({size},)")
    ok = v >= 0 if allow_zero else v > 0
    if not np.all(np.isfinite(v) & ok):
        raise ParameterError(f"`{name}` must be finite and {'>=' if allow_zero else '>'} 0")
    return v


def _assemble(generators, signals: Signals, labels) -> ResidualBank:
    parts = [g.realization() for g in generators]
    a = scipy.linalg.block_diag(*[p[0] for p in parts]) if parts else np.zeros((0, 0))
    b = np.vstack([p[1] for p in parts])
    c = scipy.linalg.block_diag(*[p[2] for p in parts])
    d = np.vstack([p[3] for p in parts])
    ny = signals.ny
    return ResidualBank(
        tuple(generators),
        np.asarray(a).reshape(b.shape[0], b.shape[0]),
        b[:, :ny],
        b[:, ny:],
        np.asarray(c).reshape(d.shape[0], b.shape[0]),
        d[:, :ny],
        d[:, ny:],
        signals.fault_names,
        signals.output_names,
        signals.input_names,
        labels=labels,
    )


@dataclass(frozen=True)
class Verification:
    """Frequency-response test of a bank against the structure it claims.

    Per residual row: ``seen`` (scaled gain of each fault it must see: the larger of DC and
    the band peak), ``leak`` (the largest scaled gain over DC and the band of what it must not
    see: disturbances, ``u``, the decoupled faults), ``ratio = leak / min(seen)``; ``passed``
    when every ratio is at most ``floor``.
    """

    floor: float
    seen: list[list[float]]
    leak: list[float]
    ratio: list[float]
    passed: bool

    def as_dict(self) -> dict:
        return {
            "floor": self.floor,
            "seen": self.seen,
            "leak": self.leak,
            "ratio": self.ratio,
            "passed": self.passed,
        }


def verify_bank(
    bank: ResidualBank,
    plant,
    *,
    disturbances: Sequence[int] | None = None,
    band: tuple[float, float] = DEFAULT_BAND,
    points: int = DEFAULT_POINTS,
    floor: float = 1e-6,
    fault_scale: Sequence[float] | None = None,
    disturbance_scale: Sequence[float] | None = None,
    input_scale: Sequence[float] | None = None,
) -> Verification:
    """Test ``bank`` on ``plant`` (continuous; or its ZOH sampling when the bank is sampled,
    with every input held over the sample: the sampled-data loop) over DC and ``band``:
    insensitive channels below ``floor`` times the smallest sensitive gain, with each input at
    its scale (default 1)."""
    cols = list(range(plant.nd)) if disturbances is None else list(disturbances)
    model = plant if bank.dt is None else plant.discretize(bank.dt)
    nf = plant.nf
    fs = _positive_vector("fault_scale", fault_scale, nf)
    ds = _positive_vector("disturbance_scale", disturbance_scale, len(cols))
    us = _positive_vector("input_scale", input_scale, plant.nu)
    grid = frequency_grid(band, points)
    points_s = [0.0, *(1j * w for w in grid)]
    seen_rows = [[0.0] * nf for _ in range(bank.nr)]
    leak = [0.0] * bank.nr
    for s in points_s:
        z = s if bank.dt is None else np.exp(s * bank.dt)
        g_u = transfer_at(model.A, model.B, model.C, model.D, z)
        g_d = transfer_at(model.A, model.Bd[:, cols], model.C, model.Dd[:, cols], z)
        g_f = transfer_at(model.A, model.Bf, model.C, model.Df, z)
        r_y, r_u = bank.at(z)
        t_u = (r_y @ g_u + r_u) * us[None, :]
        t_d = (r_y @ g_d) * ds[None, :]
        t_f = np.abs(r_y @ g_f) * fs[None, :]
        for i, gen in enumerate(bank.generators):
            outside = [j for j in range(nf) if not gen.sees[j]]
            worst = max(
                np.max(np.abs(t_u[i]), initial=0.0),
                np.max(np.abs(t_d[i]), initial=0.0),
                np.max(t_f[i, outside], initial=0.0),
            )
            leak[i] = max(leak[i], float(worst))
            for j in range(nf):
                seen_rows[i][j] = max(seen_rows[i][j], float(t_f[i, j]))
    ratio = []
    for i, gen in enumerate(bank.generators):
        must = [seen_rows[i][j] for j in range(nf) if gen.sees[j]]
        ratio.append(leak[i] / min(must) if must and min(must) > 0 else np.inf)
    return Verification(floor, seen_rows, leak, ratio, bool(np.all(np.array(ratio) <= floor)))


def append_bank(base: Controller, bank: ResidualBank) -> Controller:
    """The controller ``base`` of eq. (4) with the bank's rows appended to its residuals.

    The bank's states follow the controller's; it reads the controller's own ``u`` (eq. (4):
    ``u = Ĉ x̂ + D̂ y``) and ``y``. When the bank reads more sensors than the controller
    (``bank.ny > base.ny``: extra sensors after the controller's), the controller gets zero
    gains on them. Both continuous, or both sampled at the same ``dt``.

    Raises
    ------
    InputError
        Time domains or sample times differ, ``nu`` differs, or the bank reads fewer sensors.
    """
    if (base.dt is None) != (bank.dt is None) or (
        base.dt is not None and bank.dt is not None and abs(base.dt - bank.dt) > 1e-9 * base.dt
    ):
        raise InputError(
            f"controller (dt = {base.dt!r}) and bank (dt = {bank.dt!r}) must share the time "
            "base: discretize the bank at the controller's dt"
        )
    if bank.nu != base.nu or bank.ny < base.ny:
        raise InputError(
            f"the bank reads ny = {bank.ny}, nu = {bank.nu}; the controller ny = {base.ny}, "
            f"nu = {base.nu} (the bank needs the controller's u and at least its sensors)"
        )
    m = base.matrices()
    extra = bank.ny - base.ny
    pad = lambda x: np.hstack([x, np.zeros((x.shape[0], extra))])  # noqa: E731
    n, nb = base.n, bank.n
    return controller(
        {
            "a": scipy.linalg.block_diag(m["a"], bank.A),
            "b_u": np.vstack([m["b_u"], bank.B_u]),
            "b_y": np.vstack([pad(m["b_y"]), bank.B_y]),
            "c": np.hstack([m["c"], np.zeros((base.nu, nb))]),
            "d": pad(m["d"]),
            "c_r": scipy.linalg.block_diag(m["c_r"], bank.C).reshape(base.nr + bank.nr, n + nb),
            "d_ru": np.vstack([m["d_ru"], bank.D_u]),
            "d_ry": np.vstack([pad(m["d_ry"]), bank.D_y]),
        },
        base.dt,
    )
