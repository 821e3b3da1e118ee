"""Whitening the residual: the exact innovations filter of the loop's fault-free residual.

The sampled-data loop (plant under zero-order hold, discrete controller, eq. (4)) is a
discrete LTI system from the white inputs ``w = d`` (track and sensor noise, each of
per-sample variance ``q``) and the faults ``f`` to the residual ``r``
(:func:`residual_loop`)::

    ξ[k+1] = A ξ[k] + Bd d[k] + Bf f[k],    r[k] = C ξ[k] + Dd d[k] + Df f[k].

The fault-free residual's spectrum ``S_r(z) = G(z) Q G(z⁻¹)ᵀ`` (``G = C (zI − A)⁻¹ Bd + Dd``,
``Q = q I``) is therefore known, and its causal, causally invertible spectral factor is the
steady-state Kalman predictor of ``r`` from its own past (Anderson & Moore, *Optimal
Filtering*, 1979, ch. 9)::

    ξ̂[k+1] = A ξ̂[k] + K ν[k],    ν[k] = r[k] − C ξ̂[k],    E[ν νᵀ] = Λ = C P Cᵀ + R,
    K = (A P Cᵀ + S) Λ⁻¹,    P the stabilising solution of the filter DARE
    P = A P Aᵀ − K Λ Kᵀ + Q̄,    Q̄ = Bd Q Bdᵀ,  R = Dd Q Ddᵀ,  S = Bd Q Ddᵀ.   (W1)

The innovations ``ν`` are white; :func:`innovations_filter` returns the filter from ``r`` to
``ε = diag(Λ)^{-1/2} ν`` (channel ``i`` the innovation of ``r_i``, unit variance, white in
time; at lag 0 the channels keep the correlation of ``Λ``). Its realisation
``(A − K C, K, −Λd^{-1/2} C, Λd^{-1/2})`` is LTI, so it folds into the controller's residual
outputs as extra states (:func:`whitened_controller`) and the runtime, the controller file
and ``fdcontrol-replay`` run it without new code.

Several loops (operating points): the filter of the *average* of their spectra, the
spectral factor of the loops stacked side by side with independent inputs scaled by
``1/√m`` (same equations; ``m`` times the states).

The rear track input is the front one delayed (``2 l / v``); the model here takes the
inputs as independent (the delay would add ``2 l / (v dt)`` states, a different number at
each speed), so ``ε`` is white up to the cross-correlation at that lag. Thresholds are
calibrated by Monte Carlo on the true, delayed input anyway (:mod:`.range_calibration`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fdcontrol.errors import ParameterError, ShapeError
from fdcontrol.runtime import DiscreteController

__all__ = [
    "ResidualLoop",
    "WhiteningFilter",
    "innovations_filter",
    "residual_loop",
    "unit_density_variance",
    "whitened_controller",
]


def unit_density_variance(dt: float) -> float:
    """Per-sample variance ``1 / (2 dt)`` of a white input of unit one-sided density held
    over each sample (:func:`fdcontrol_railway.track.sample_variance` with density 1)."""
    return 1.0 / (2.0 * dt)


@dataclass(frozen=True)
class ResidualLoop:
    """The sampled-data loop from ``[d; f]`` to ``r`` (module docstring), at ``dt`` seconds."""

    a: np.ndarray
    b_d: np.ndarray
    b_f: np.ndarray
    c: np.ndarray
    d_d: np.ndarray
    d_f: np.ndarray
    dt: float

    @property
    def n(self) -> int:
        return self.a.shape[0]

    @property
    def nr(self) -> int:
        return self.c.shape[0]

    def spectral_radius(self) -> float:
        """Largest ``|z|`` of the loop's poles (``< 1``: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))

    def covariance(self, variance: float) -> np.ndarray:
        """Stationary covariance of the fault-free ``r`` for inputs of per-sample variance
        ``variance`` (discrete Lyapunov equation)."""
        p = scipy.linalg.solve_discrete_lyapunov(self.a, variance * self.b_d @ self.b_d.T)
        return self.c @ p @ self.c.T + variance * self.d_d @ self.d_d.T

    def fault_gain(self) -> np.ndarray:
        """Steady-state gain from a constant fault to ``r``, ``(nr, nf)``."""
        eye = np.eye(self.n)
        return self.c @ np.linalg.solve(eye - self.a, self.b_f) + self.d_f


def residual_loop(plant, controller: DiscreteController) -> ResidualLoop:
    """The sampled-data loop of a continuous ``plant`` and a discrete ``controller`` (eq. (4)
    at ``controller.dt``), the plant sampled by ZOH with ``[u, d, f]`` held, as the runtime
    runs it; the algebraic loop ``u = Ĉ x̂ + D̂ y`` is solved. State ``[x; x̂]``.

    Raises
    ------
    ParameterError
        ``controller`` is not a :class:`~fdcontrol.runtime.DiscreteController`, or
        ``I − D̂ D`` is singular.
    ShapeError
        The controller's ``nu`` or ``ny`` is not the plant's.
    """
    if not isinstance(controller, DiscreteController):
        raise ParameterError(
            f"`controller` must be a DiscreteController (the loop is sampled at its dt); got "
            f"{type(controller).__name__}"
        )
    if (controller.nu, controller.ny) != (plant.nu, plant.ny):
        raise ShapeError(
            f"`controller` has nu = {controller.nu}, ny = {controller.ny}; the plant has "
            f"nu = {plant.nu}, ny = {plant.ny}"
        )
    p = plant.discretize(controller.dt)
    m = controller.matrices()
    n, nk, nu, ny = p.n, controller.n, p.nu, p.ny
    loop_matrix = np.eye(nu) - m["d"] @ p.D
    if np.linalg.cond(loop_matrix) > 1e12:
        raise ParameterError(
            "`controller`: I - D̂ D is singular, the algebraic loop has no solution"
        )
    # u = U_x [x; x̂] + U_w [d; f]
    u_x = np.linalg.solve(loop_matrix, np.hstack([m["d"] @ p.C, m["c"]]))
    w_y = np.hstack([p.Dd, p.Df])
    u_w = np.linalg.solve(loop_matrix, m["d"] @ w_y)
    y_x = np.hstack([p.C, np.zeros((ny, nk))]) + p.D @ u_x
    y_w = w_y + p.D @ u_w
    into_u = np.vstack([p.B, m["b_u"]])
    into_y = np.vstack([np.zeros((n, ny)), m["b_y"]])
    a = scipy.linalg.block_diag(p.A, m["a"]) + into_u @ u_x + into_y @ y_x
    b = np.vstack([np.hstack([p.Bd, p.Bf]), np.zeros((nk, p.nd + p.nf))])
    b = b + into_u @ u_w + into_y @ y_w
    c = np.hstack([np.zeros((controller.nr, n)), m["c_r"]]) + m["d_ru"] @ u_x + m["d_ry"] @ y_x
    d = m["d_ru"] @ u_w + m["d_ry"] @ y_w
    nd = p.nd
    return ResidualLoop(a, b[:, :nd], b[:, nd:], c, d[:, :nd], d[:, nd:], controller.dt)


@dataclass(frozen=True)
class WhiteningFilter:
    """``ε = W(z) r``: ``ζ[k+1] = a ζ[k] + b r[k]``, ``ε[k] = c ζ[k] + d r[k]`` (W1).

    ``innovation_std`` is ``√diag(Λ)`` (units of ``r``); ``ε`` is dimensionless.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float
    innovation_std: np.ndarray

    @property
    def n(self) -> int:
        return self.a.shape[0]

    def apply(self, r: np.ndarray) -> np.ndarray:
        """``ε`` of a residual record ``r`` (N, nr), the filter starting at rest (a plain
        Python loop: the reference for the folded controller)."""
        r = np.asarray(r, dtype=float)
        zeta = np.zeros(self.n)
        out = np.empty((r.shape[0], self.c.shape[0]))
        for k, rk in enumerate(r):
            out[k] = self.c @ zeta + self.d @ rk
            zeta = self.a @ zeta + self.b @ rk
        return out

    def dc_gain(self) -> np.ndarray:
        """``W(1)``, shape ``(nr, nr)``."""
        eye = np.eye(self.n)
        return self.c @ np.linalg.solve(eye - self.a, self.b) + self.d


def _stacked(loops: Sequence[ResidualLoop]) -> tuple[np.ndarray, ...]:
    """``(A, Bd, C, Dd)`` of the loops side by side, inputs independent and scaled by
    ``1/√m``: the spectrum is the average of the loops' spectra."""
    scale = 1.0 / np.sqrt(len(loops))
    a = scipy.linalg.block_diag(*[lp.a for lp in loops])
    b = scipy.linalg.block_diag(*[lp.b_d for lp in loops]) * scale
    c = np.hstack([lp.c for lp in loops])
    d = np.hstack([lp.d_d for lp in loops]) * scale
    return a, b, c, d


def innovations_filter(
    loops: ResidualLoop | Sequence[ResidualLoop], variance: float | None = None
) -> WhiteningFilter:
    """The whitening filter (W1) of the fault-free residual of ``loops`` (one loop, or the
    average spectrum of several at the same ``dt`` and ``nr``), inputs white of per-sample
    variance ``variance`` (default :func:`unit_density_variance` of ``dt``: unit-density
    inputs, as the railway plant builders scale them).

    Raises
    ------
    ParameterError
        No loop, loops of different ``dt`` or ``nr``, an unstable loop, ``variance`` not
        finite and positive, or a residual without white feedthrough (``R`` singular: some
        combination of the residuals is perfectly predictable and cannot be whitened).
    """
    loops = [loops] if isinstance(loops, ResidualLoop) else list(loops)
    if not loops:
        raise ParameterError("`loops` is empty: give at least one ResidualLoop")
    dt, nr = loops[0].dt, loops[0].nr
    for i, lp in enumerate(loops):
        if lp.dt != dt or lp.nr != nr:
            raise ParameterError(
                f"`loops[{i}]` has dt = {lp.dt!r}, nr = {lp.nr}; loops[0] has dt = {dt!r}, "
                f"nr = {nr}"
            )
        if not lp.spectral_radius() < 1.0:
            raise ParameterError(
                f"`loops[{i}]` is unstable (spectral radius {lp.spectral_radius():.6g}): its "
                "residual has no stationary spectrum"
            )
    q = unit_density_variance(dt) if variance is None else variance
    if not (np.isfinite(q) and q > 0):
        raise ParameterError(f"`variance` = {variance!r} is invalid: need finite > 0")
    a, b, c, d = _stacked(loops)
    big_q, big_r, big_s = q * b @ b.T, q * d @ d.T, q * b @ d.T
    eig_r = np.linalg.eigvalsh(big_r)
    if eig_r[0] <= 1e-12 * max(eig_r[-1], np.finfo(float).tiny):
        raise ParameterError(
            "the residual has no white feedthrough (R = Dd Q Ddᵀ is singular): it cannot be "
            "whitened by an innovations filter"
        )
    p = scipy.linalg.solve_discrete_are(a.T, c.T, big_q, big_r, s=big_s)
    lam = c @ p @ c.T + big_r
    gain = np.linalg.solve(lam, (a @ p @ c.T + big_s).T).T
    std = np.sqrt(np.diag(lam))
    scale = np.diag(1.0 / std)
    return WhiteningFilter(a=a - gain @ c, b=gain, c=-scale @ c, d=scale, dt=dt, innovation_std=std)


def whitened_controller(
    controller: DiscreteController, filt: WhiteningFilter, *, keep_estimates: bool = False
) -> DiscreteController:
    """``controller`` with the whitening filter on its residual folded in as extra states.

    The control path (``u``, the observer states) is unchanged. The residual outputs become
    ``ε = W(z) r`` (``keep_estimates=False``) or ``[r; ε]``. With ``x̂`` the controller's
    state and ``ζ`` the filter's, state ``[x̂; ζ]``::

        ζ[k+1] = a_w ζ + b_w (Ĉr x̂ + D̂ru u + D̂ry y),   ε = c_w ζ + d_w (Ĉr x̂ + D̂ru u + D̂ry y).

    Raises
    ------
    ParameterError
        The filter's sample time or width is not the controller's.
    """
    if abs(filt.dt - controller.dt) > 1e-9 * controller.dt or filt.b.shape[1] != controller.nr:
        raise ParameterError(
            f"`filt` (dt = {filt.dt!r}, {filt.b.shape[1]} inputs) does not fit the controller "
            f"(dt = {controller.dt!r}, nr = {controller.nr})"
        )
    m = controller.matrices()
    n, nw = controller.n, filt.n
    a = np.block([[m["a"], np.zeros((n, nw))], [filt.b @ m["c_r"], filt.a]])
    b_u = np.vstack([m["b_u"], filt.b @ m["d_ru"]])
    b_y = np.vstack([m["b_y"], filt.b @ m["d_ry"]])
    c = np.hstack([m["c"], np.zeros((controller.nu, nw))])
    c_eps = np.hstack([filt.d @ m["c_r"], filt.c])
    d_ru, d_ry = filt.d @ m["d_ru"], filt.d @ m["d_ry"]
    if keep_estimates:
        c_eps = np.vstack([np.hstack([m["c_r"], np.zeros((controller.nr, nw))]), c_eps])
        d_ru, d_ry = np.vstack([m["d_ru"], d_ru]), np.vstack([m["d_ry"], d_ry])
    return DiscreteController(
        a=a, b_u=b_u, b_y=b_y, c=c, d=m["d"], c_r=c_eps, d_ru=d_ru, d_ry=d_ry, dt=controller.dt
    )
