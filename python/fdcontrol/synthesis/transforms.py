"""Transforms of a synthesis problem: each changes the problem and maps a controller back.

A transform has ``forward(problem) -> problem`` and ``back(controller) -> controller``: a
controller of the problem ``forward`` returns is mapped by ``back`` to one of the problem
``forward`` was given, with the same closed loop T_inf (9) (for :class:`Regularize`: a loop
whose T_inf is a sub-block of the regularised one). A :class:`Chain` applies a list of them in
order and undoes it in reverse. What :func:`~fdcontrol.synthesis.synthesize` builds:

* :class:`LoopShift` removes the ``u → y`` feedthrough ``D`` (designs for ``y₀ = y - D u``);
* :class:`Delta` or :class:`Tustin` turns a discrete problem into one a solver takes (the
  delta form, or the continuous bilinear image);
* :class:`Scale` brings the data to unit scale (states, ``u``, ``y``; powers of two, exact),
  :class:`StateScale` rescales the states again after a first solve (the rebalancing);
* :class:`Regularize` makes a singular problem regular (ε-regularisation).

Controllers are :class:`~fdcontrol.runtime.controller.Controller` objects with the free gains
of Lemma 3.2 zero (:func:`~fdcontrol.runtime.controller.io_controller`): ``a = Ā``,
``b_y = B̄y``, ``c_r = C̄r``, ``d_ry = D̄ry``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis import riccati, time_base
from fdcontrol.synthesis.problem import Problem

#: Smallest singular value of ``I + D̂₀ D`` accepted by the loop shift (the identity sets the
#: scale, so the test is absolute).
LOOP_SHIFT_TOL = 1e-9
#: :meth:`Scale.fit` balances the states by ``A`` alone unless that leaves the system matrix
#: ``[[A, B1, B2], [C1, D11, D12], [C2, D21, D22]]`` more than this many times further from
#: balanced (the off-diagonal Frobenius norm of its state rows and columns) than a balancing of
#: the system matrix itself. It happens when states are coupled only through ``B`` or ``C``
#: (zero rows or columns of ``A``): COMPleib TF1-TF3, where balancing ``A`` alone spreads the
#: state scales over 3.4e10 and every solver on the scaled data fails or lies; on the other 41
#: COMPleib problems and the paper plant the ratio is at most 73.
SYSTEM_BALANCE_RATIO = 1e3


class Transform:
    """One step that changes a problem (``forward``) and maps controllers back (``back``)."""

    #: A short name for the design's record of its transforms.
    name: str = "transform"

    def forward(self, problem: Problem) -> Problem:
        """The changed problem."""
        raise NotImplementedError

    def back(self, k: Controller) -> Controller:
        """A controller of the changed problem as one of the problem before the change."""
        raise NotImplementedError

    def describe(self) -> str:
        """One line for the record of a design."""
        return self.name


@dataclass(frozen=True)
class Chain:
    """Transforms applied in order by :meth:`forward` and undone in reverse by :meth:`back`."""

    steps: tuple[Transform, ...] = ()

    def forward(self, problem: Problem) -> Problem:
        """``problem`` through every step, first to last."""
        for step in self.steps:
            problem = step.forward(problem)
        return problem

    def back(self, k: Controller, stop: int = 0) -> Controller:
        """``k`` back through the steps from the last down to step ``stop`` (0: all of them,
        giving a controller of the problem the chain was first applied to)."""
        for step in reversed(self.steps[stop:]):
            k = step.back(k)
        return k

    def then(self, *steps: Transform) -> Chain:
        """This chain with ``steps`` appended."""
        return Chain(self.steps + tuple(steps))

    def describe(self) -> tuple[str, ...]:
        """A line per step, first to last."""
        return tuple(step.describe() for step in self.steps)


# ------------------------------------------------------------------------- loop shift
@dataclass(frozen=True)
class LoopShift(Transform):
    """``D22 = [D 0] → 0``: the design for ``y₀ = y - D u``; back, with
    ``u = Ĉ₀ x̂ + D̂₀ y₀``, ``u = (I + D̂₀ D)⁻¹ (Ĉ₀ x̂ + D̂₀ y)`` and the state and residual
    equations seeing ``y₀ = y - D u``. The residual columns of ``D22`` must be zero."""

    D: np.ndarray
    name: str = "loop shift"

    @classmethod
    def of(cls, problem: Problem, name: str = "loop shift") -> LoopShift:
        """The loop shift of ``problem``'s ``u → y`` feedthrough."""
        if np.any(problem.D22[:, problem.nu :]):
            raise SynthesisError("loop shift: the residuals feed through to y (D22 ≠ [D 0])")
        return cls(D=problem.D22[:, : problem.nu].copy(), name=name)

    def forward(self, problem: Problem) -> Problem:
        return problem.with_matrices(D22=np.zeros(problem.D22.shape))

    def margin(self, d_hat: np.ndarray) -> float:
        """Smallest singular value of ``I + D̂₀ D`` (1 when ``D = 0``): how far the true loop
        is from ill-posed. A small value (not only a singular one) matters: the controller for
        ``y`` amplifies by its inverse, and its modes speed up accordingly."""
        if d_hat.size == 0 or not np.any(self.D):
            return 1.0
        return float(np.linalg.svd(np.eye(d_hat.shape[0]) + d_hat @ self.D, compute_uv=False)[-1])

    def back(self, k: Controller) -> Controller:
        """Raises :class:`SynthesisError` when ``I + D̂₀ D`` is singular (smallest singular
        value below :data:`LOOP_SHIFT_TOL`): the loop with the true ``D`` is ill-posed."""
        D = self.D
        if not np.any(D):
            return k
        m = k.matrices()
        lhs = np.eye(m["d"].shape[0]) + m["d"] @ D
        sigma_min = self.margin(m["d"])
        if sigma_min < LOOP_SHIFT_TOL:
            raise SynthesisError(
                f"loop shift: I + D̂₀ D is singular (smallest singular value {sigma_min:.3g} < "
                f"{LOOP_SHIFT_TOL:g}), so the loop with the true D is ill-posed"
            )
        c = np.linalg.solve(lhs, m["c"])
        d = np.linalg.solve(lhs, m["d"])
        return k.with_matrices(
            a=m["a"] - m["b_y"] @ D @ c,
            b_y=m["b_y"] - m["b_y"] @ D @ d,
            c=c,
            d=d,
            c_r=m["c_r"] - m["d_ry"] @ D @ c,
            d_ry=m["d_ry"] - m["d_ry"] @ D @ d,
        )

    def describe(self) -> str:
        return f"{self.name} (max |D| = {np.max(np.abs(self.D), initial=0.0):.3g})"


# ------------------------------------------------------------------------- time base
@dataclass(frozen=True)
class Delta(Transform):
    """A discrete problem in delta form (:func:`fdcontrol.synthesis.time_base.delta_problem`);
    back, ``Â = I + dt Â_δ``, ``B̂y = dt B̂y_δ``."""

    dt: float
    name: str = "delta form"

    def forward(self, problem: Problem) -> Problem:
        return time_base.delta_problem(problem)

    def back(self, k: Controller) -> Controller:
        return time_base.from_delta(k, self.dt)

    def describe(self) -> str:
        return f"{self.name} (dt = {self.dt:g} s)"


@dataclass(frozen=True)
class Tustin(Transform):
    """A discrete problem as its continuous bilinear image
    (:func:`fdcontrol.synthesis.time_base.tustin_problem`); back, ``K(z) = K_c(s)``
    (:func:`fdcontrol.synthesis.time_base.from_tustin`)."""

    dt: float
    name: str = "Tustin form"

    def forward(self, problem: Problem) -> Problem:
        return time_base.tustin_problem(problem)

    def back(self, k: Controller) -> Controller:
        return time_base.from_tustin(k, self.dt)

    def describe(self) -> str:
        return f"{self.name} (dt = {self.dt:g} s)"


# ------------------------------------------------------------------------- scaling
@dataclass(frozen=True)
class Scale(Transform):
    """``x = T x̃``, ``u = Su ũ``, ``y = Sy ỹ`` (diagonals ``t``, ``su``, ``sy``, powers of two,
    so scaling is exact): a change of units of every state, input and measurement, so T_inf
    (9) is unchanged. Back: ``u = Su ũ``, ``ỹ = Sy⁻¹ y``, then the controller state balanced
    (a diagonal similarity of ``Ā``; input-output map unchanged)."""

    t: np.ndarray
    su: np.ndarray
    sy: np.ndarray
    name: str = "scaling"

    @classmethod
    def identity(cls, problem: Problem) -> Scale:
        """No scaling."""
        n, _, _, _, ny = problem.dims
        return cls(t=np.ones(n), su=np.ones(problem.nu), sy=np.ones(ny))

    @classmethod
    def fit(cls, problem: Problem) -> Scale:
        """Balancing of ``A`` for the states (of the system matrix instead when that of ``A``
        is degenerate, :data:`SYSTEM_BALANCE_RATIO`), then unit column norms of ``[B; Dz]``
        for ``u`` and unit row norms of ``[C, D21]`` for ``y`` (powers of two). For a problem
        of a plant (1)-(3) ``[B; Dz]`` is ``[B2; D12]`` restricted to ``u`` and the ``z``
        rows."""
        t = state_balance(problem)
        b = np.vstack([problem.B / t[:, None], problem.Dz])
        c = np.hstack([problem.C2 * t[None, :], problem.D21])
        su = _power_of_two(1.0 / _nonzero(np.linalg.norm(b, axis=0)))
        sy = _power_of_two(_nonzero(np.linalg.norm(c, axis=1)))
        return cls(t=t, su=su, sy=sy)

    def forward(self, problem: Problem) -> Problem:
        t, sy = self.t, self.sy
        sv = np.concatenate([self.su, np.ones(problem.nr)])
        return problem.with_matrices(
            A=problem.A * t[None, :] / t[:, None],
            B1=problem.B1 / t[:, None],
            B2=problem.B2 * sv[None, :] / t[:, None],
            C1=problem.C1 * t[None, :],
            C2=problem.C2 * t[None, :] / sy[:, None],
            D12=problem.D12 * sv[None, :],
            D21=problem.D21 / sy[:, None],
            D22=problem.D22 * sv[None, :] / sy[:, None],
        )

    def back(self, k: Controller) -> Controller:
        su, sy = self.su, self.sy
        m = k.matrices()
        return balance(
            k.with_matrices(
                b_y=m["b_y"] / sy[None, :],
                c=m["c"] * su[:, None],
                d=m["d"] * su[:, None] / sy[None, :],
                d_ry=m["d_ry"] / sy[None, :],
            )
        )

    def describe(self) -> str:
        spread = [
            float(np.max(v) / np.min(v)) if v.size else 1.0 for v in (self.t, self.su, self.sy)
        ]
        x, u, y = (f"{s:.3g}" for s in spread)
        return f"{self.name} (spread of the x, u, y scales {x}, {u}, {y})"


@dataclass(frozen=True)
class StateScale(Transform):
    """A further diagonal state scaling ``x̃ = E x̄`` (powers of two). The controller state is
    the controller's own, so a change of the plant's state coordinates leaves the controller
    as it is: ``back`` is the identity."""

    e: np.ndarray
    name: str = "rebalancing"

    @classmethod
    def balancing(cls, X: np.ndarray, Y: np.ndarray) -> StateScale:
        """``E_ii = (X_ii / Y_ii)^¼`` (powers of two): under ``x̃ = E x̄`` the LMI variables
        become ``X̄ = E⁻¹ X E⁻¹`` and ``Ȳ = E Y E``, so ``diag(X̄) ≈ diag(Ȳ)``: neither block
        is much larger than the other."""
        ratio = np.diag(X) / np.diag(Y)
        extra = np.where(np.isfinite(ratio) & (ratio > 0), ratio, 1.0) ** 0.25
        return cls(e=_power_of_two(extra))

    def forward(self, problem: Problem) -> Problem:
        e = self.e
        return problem.with_matrices(
            A=problem.A * e[None, :] / e[:, None],
            B1=problem.B1 / e[:, None],
            B2=problem.B2 / e[:, None],
            C1=problem.C1 * e[None, :],
            C2=problem.C2 * e[None, :],
        )

    def back(self, k: Controller) -> Controller:
        return k


def balance(k: Controller) -> Controller:
    """Diagonal similarity of the controller state (balancing of ``Ā``); I/O unchanged."""
    m = k.matrices()
    if m["a"].size == 0:
        return k
    a, T = scipy.linalg.matrix_balance(m["a"], permute=False)
    t = np.diag(T)
    return k.with_matrices(
        a=a, b_y=m["b_y"] / t[:, None], c=m["c"] * t[None, :], c_r=m["c_r"] * t[None, :]
    )


def system_balance(a: np.ndarray, b: np.ndarray, c: np.ndarray, sweeps: int = 200) -> np.ndarray:
    """Diagonal state scaling ``t`` (powers of two) balancing ``[[A, B], [C, 0]]`` in the
    states only: ``x = diag(t) x̃`` makes each state's row ``[A_i•, B_i•]`` and column
    ``[A_•i; C_•i]`` (diagonal of ``A`` left out) of about equal 2-norm, as SLICOT ``TB01ID``
    and LAPACK ``DGEBAL`` do (Osborne's iteration, radix 2: exact). Inputs and outputs are
    not scaled."""
    n = a.shape[0]
    off = np.abs(a) ** 2
    np.fill_diagonal(off, 0.0)
    b2 = np.sum(np.abs(b) ** 2, axis=1) if b.size else np.zeros(n)
    c2 = np.sum(np.abs(c) ** 2, axis=0) if c.size else np.zeros(n)
    t = np.ones(n)
    for _ in range(sweeps):
        changed = False
        for i in range(n):
            row = float(off[i] @ (t**2)) / t[i] ** 2 + b2[i] / t[i] ** 2
            col = float(off[:, i] @ (1.0 / t**2)) * t[i] ** 2 + c2[i] * t[i] ** 2
            if row == 0.0 or col == 0.0:
                continue
            f = 2.0 ** np.round(0.25 * np.log2(row / col))
            if f != 1.0 and row / f**2 + col * f**2 < 0.95 * (row + col):
                t[i] *= f
                changed = True
        if not changed:
            break
    return t


def _off_diagonal_norm(a: np.ndarray, b: np.ndarray, c: np.ndarray, t: np.ndarray) -> float:
    """Frobenius norm of the state rows and columns of ``[[A, B], [C, ·]]`` under
    ``x = diag(t) x̃``, the diagonal of ``A`` left out."""
    scaled = a * t[None, :] / t[:, None]
    np.fill_diagonal(scaled, 0.0)
    parts = (scaled, b / t[:, None], c * t[None, :])
    return float(np.sqrt(sum(np.sum(m**2) for m in parts)))


def state_balance(problem: Problem) -> np.ndarray:
    """The state scales of :meth:`Scale.fit`: ``scipy.linalg.matrix_balance`` of ``A``, or
    :func:`system_balance` of the whole system matrix when balancing ``A`` alone leaves it
    more than :data:`SYSTEM_BALANCE_RATIO` times further from balanced."""
    _, T = scipy.linalg.matrix_balance(problem.A, permute=False)
    t = np.diag(T).copy()
    b = np.hstack([problem.B1, problem.B2])
    c = np.vstack([problem.C1, problem.C2])
    t_sys = system_balance(problem.A, b, c)
    own = _off_diagonal_norm(problem.A, b, c, t)
    whole = _off_diagonal_norm(problem.A, b, c, t_sys)
    return t_sys if own > SYSTEM_BALANCE_RATIO * whole else t


def _nonzero(v: np.ndarray) -> np.ndarray:
    return np.where(v > 0, v, 1.0)


def _power_of_two(v: np.ndarray) -> np.ndarray:
    return 2.0 ** np.round(np.log2(v))


# ------------------------------------------------------------------------- regularisation
@dataclass(frozen=True)
class Regularize(Transform):
    """ε-regularisation, which makes a singular problem regular; ε relative to the
    unit-scaled data. The true T_inf is a sub-block of the regularised one, so a controller
    with regularised norm below γ has true ``‖T_inf‖∞ < γ`` too: ``back`` is the identity.

    ``minimal=False`` (the full regularisation): new disturbances ``ε I`` on every
    measurement and every state (appended to the input group ``d``), new regulated outputs
    ``ε x`` and ``ε u`` (appended to the output group ``z``). ``minimal=True``: only what
    rank needs, the measurement noise ``ε I`` when ``D21`` lacks full row rank and the output
    ``ε u`` when ``D12`` lacks full column rank (:data:`~fdcontrol.synthesis.riccati.
    RANK_TOL`). It leaves the states unweighted, so the regularised optimum tends to the
    singular one as ε → 0 even when the true optimum needs states the full regularisation
    penalises (COMPleib IH: γ = 0 is reached by a static gain, the full regularisation's
    ``ε x`` through ten lightly damped cascaded modes keeps γ_ε near 0.2 at ε = 1e-4); but it
    does not remove invariant zeros on the imaginary axis (then the problem stays singular:
    :func:`~fdcontrol.synthesis.riccati.is_regular` says so)."""

    eps: float
    inputs: str = "d"
    outputs: str = "z"
    name: str = field(default="regularisation")
    minimal: bool = False

    def forward(self, problem: Problem) -> Problem:
        n, _, nv, _, ny = problem.dims
        nu, eps = problem.nu, self.eps
        # New inputs: noise on y (columns of D21), disturbances on x (columns of B1); new
        # outputs: ε x (rows of C1), ε u (rows of D12). The minimal kind keeps what rank needs.
        noise_y, noise_x = ny, n
        out_x, out_u = n, nu
        if self.minimal:
            noise_x, out_x = 0, 0
            noise_y = ny if riccati._scaled_rank(problem.D21, axis=1)[0] < ny else 0
            out_u = nu if riccati._scaled_rank(problem.D12, axis=0)[0] < nv else 0
        new_w = np.hstack([eps * np.eye(ny)[:, :noise_y], np.zeros((ny, noise_x))])
        new_b1 = np.hstack([np.zeros((n, noise_y)), eps * np.eye(n)[:, :noise_x]])
        new_c1 = np.vstack([eps * np.eye(n)[:out_x], np.zeros((out_u, n))])
        d12_u = np.hstack([eps * np.eye(nu), np.zeros((nu, nv - nu))])[:out_u]
        new_d12 = np.vstack([np.zeros((out_x, nv)), d12_u])
        d, z = problem.columns(self.inputs), problem.rows(self.outputs)
        added_w, added_z = new_w.shape[1], new_c1.shape[0]
        B1 = _insert_columns(problem.B1, d.stop, new_b1)
        D21 = _insert_columns(problem.D21, d.stop, new_w)
        D11 = _insert_columns(problem.D11, d.stop, np.zeros((problem.D11.shape[0], added_w)))
        C1 = _insert_rows(problem.C1, z.stop, new_c1)
        D12 = _insert_rows(problem.D12, z.stop, new_d12)
        D11 = _insert_rows(D11, z.stop, np.zeros((added_z, D11.shape[1])))
        inputs = tuple((g, s + added_w if g == self.inputs else s) for g, s in problem.inputs)
        outputs = tuple((g, s + added_z if g == self.outputs else s) for g, s in problem.outputs)
        return Problem(
            A=problem.A,
            B1=B1,
            B2=problem.B2,
            C1=C1,
            C2=problem.C2,
            D11=D11,
            D12=D12,
            D21=D21,
            D22=problem.D22,
            inputs=inputs,
            outputs=outputs,
            nu=nu,
            form=problem.form,
            dt=problem.dt,
        )

    def back(self, k: Controller) -> Controller:
        return k

    def describe(self) -> str:
        kind = ", minimal" if self.minimal else ""
        return f"{self.name} (ε = {self.eps:g}{kind})"


def _insert_columns(m: np.ndarray, at: int, new: np.ndarray) -> np.ndarray:
    return np.hstack([m[:, :at], new, m[:, at:]])


def _insert_rows(m: np.ndarray, at: int, new: np.ndarray) -> np.ndarray:
    return np.vstack([m[:at], new, m[at:]])


def chain_of(steps: Sequence[Transform]) -> Chain:
    """A :class:`Chain` of ``steps``."""
    return Chain(tuple(steps))
