"""Sampled-data performance of the loop that runs: continuous plant, sampled controller.

The controller runs every ``dt`` seconds and its ``u[k]`` is held over ``[t_k, t_k + dt)``
(zero-order hold); the plant (1)-(3) evolves in continuous time, driven by ``d(t)`` and
``f(t)``, and the regulated output ``z(t)`` and residual error ``e(t) = r[k] - f(t)`` (``r[k]``
held like ``u[k]``) are continuous-time signals, inter-sample behaviour included. The number
a user deploying at ``dt`` should see is the L2-induced norm of ``[d; f] -> [z; e]`` of this
sampled-data loop.

:func:`sampled_data_norm` returns **certified bounds** ``[lower, upper]`` on it, by lifting
(Bamieh & Pearson, IEEE TAC 37(4), 1992; Chen & Francis, *Optimal Sampled-Data Control
Systems*, 1995, ch. 10 and 13; :mod:`fdcontrol.analysis.sampled_lifting`): over one period
the loop is a discrete system with a finite state and L2 input and output, and the worst
input of a period is eliminated exactly, leaving for each ``γ`` a finite-dimensional
discrete system whose norm is ``< γ`` exactly when the loop's is; bisection on ``γ`` brackets
the norm to a relative ``rtol`` (default ``1e-6``). Claims use ``upper`` (``.norm`` is
``upper``).

**Fast sampling** (Keller & Anderson, IEEE TAC 37(4), 1992; :func:`fast_sampling_norm`) is
the approximation kept beside it: each sample interval is cut into ``N`` sub-intervals of
``δ = dt/N`` on which ``d`` is constant, and ``z``, ``e`` are taken at the start of each
sub-interval. The resulting ``N``-periodic system, lifted over one controller period, is a
discrete LTI system with about ``N nd`` inputs and ``N (nz + nf)`` outputs; since
``‖d‖²_L2 = δ Σ |d_i|²`` and ``‖z‖²_L2 ≈ δ Σ |z_i|²`` the factors ``δ`` cancel and its
discrete H∞ norm (:func:`~fdcontrol.analysis.discrete_norms.dhinf_peak`) is the
approximation. It converges to the sampled-data norm as ``N → ∞``, in practice from below
with an error ``O(1/N)`` (:func:`sampled_data_convergence`); it is no bound. ``N = 1`` is
the per-sample discrete problem of :meth:`~fdcontrol.systems.plant.Plant.discretize`. The
controller samples ``y(t_k)``.

Two inputs are **held** at the controller rate instead (:func:`held_inputs`), because over
arbitrary L2 signals the number would be meaningless or infinite: the faults ``f``, since
``e = r - f`` with a residual that changes only at the samples is at least ``1`` for any fault
content between samples (the residual estimates the fault's sampled value); and any
disturbance with a direct feedthrough to ``y`` (a nonzero column of ``Dd``; likewise ``Df``
for the faults), since an ideal sampler is unbounded on L2: the fast-sampled value of such a
channel grows like ``√N`` without limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol import _core
from fdcontrol.analysis.discrete_norms import dhinf_peak, spectral_radius
from fdcontrol.analysis.sampled_lifting import RTOL, LiftedPeriod, lifted_norm_bounds
from fdcontrol.analysis.sampled_loop import discrete_controller
from fdcontrol.errors import ParameterError, TimebaseError
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import loop_signals

#: Oversampling factor of :func:`sampled_data_norm` by default.
DEFAULT_OVERSAMPLING = 16
#: Largest lifted input or output dimension ``N · (nd + nf)`` accepted (the dense lifted
#: feedthrough is that size squared).
MAX_LIFTED = 4096


@dataclass(frozen=True)
class FastSamplingNorm:
    """Fast-sampling approximation of the sampled-data ``‖[d; f] -> [z; e]‖`` (no bound).

    Attributes
    ----------
    norm
        The fast-sampled system's H∞ norm (``inf`` when the loop is unstable).
    oversampling
        ``N``: sub-intervals per controller sample.
    dt
        Controller sample time (s).
    spectral_radius
        Largest ``|z|`` of the sampled-data loop's poles (stable when ``< 1``).
    frequency
        A frequency (rad/s, in ``[0, π/dt]``) of the peak.
    converged
        The norm computation converged.
    """

    norm: float
    oversampling: int
    dt: float
    spectral_radius: float
    frequency: float
    converged: bool


@dataclass(frozen=True)
class SampledDataNorm:
    """Certified bounds on the sampled-data ``‖[d; f] -> [z; e]‖``: ``lower <= ‖·‖ <= upper``.

    Attributes
    ----------
    lower, upper
        The bounds (``inf`` both when the loop is unstable): ``upper`` passed the lifting
        test, ``lower`` failed it; ``lower`` is 0 only when no ``γ`` could be shown below
        the norm (see :func:`~fdcontrol.analysis.sampled_lifting.lifted_norm_bounds`).
    fast_sampling
        The fast-sampling approximation at ``oversampling`` (not a bound; it seeds the
        bisection).
    oversampling
        ``N`` of ``fast_sampling``.
    dt
        Controller sample time (s).
    spectral_radius
        Largest ``|z|`` of the sampled-data loop's poles (stable when ``< 1``).
    frequency
        A frequency (rad/s, in ``[0, π/dt]``) of the peak, from the test at ``upper``.
    converged
        ``upper − lower <= rtol · upper`` was reached.
    tests
        Lifting tests made by the bisection.
    """

    lower: float
    upper: float
    fast_sampling: float
    oversampling: int
    dt: float
    spectral_radius: float
    frequency: float
    converged: bool
    tests: int = 0

    @property
    def norm(self) -> float:
        """``upper``, the number claims may use."""
        return self.upper


def _controller_state(controller, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Â_d, B̂u_d, B̂y_d)``: the ZOH of a continuous controller, or a sampled one's own."""
    if isinstance(controller, ObserverController):
        return discrete_controller(controller, dt)
    k_dt = getattr(controller, "dt", None)
    if k_dt is None or abs(k_dt - dt) > 1e-9 * dt:
        raise TimebaseError(f"controller sampled at {k_dt!r} s does not run at dt = {dt!r} s")
    return controller.a, controller.b_u, controller.b_y


def _check(plant, dt, oversampling) -> int:
    plant.require_continuous("the sampled-data norm")
    if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
        raise ParameterError(f"`dt` = {dt!r} is invalid: need a finite number > 0 (s)")
    ok = isinstance(oversampling, int | np.integer) and not isinstance(oversampling, bool)
    if not (ok and oversampling >= 1):
        raise ParameterError(f"`oversampling` = {oversampling!r} is invalid: need an int >= 1")
    width = int(oversampling) * (plant.nd + plant.nf + plant.nz)
    if width > MAX_LIFTED:
        raise ParameterError(
            f"`oversampling` = {oversampling}: the lifted system would have {width} inputs and "
            f"outputs together, above the budget of {MAX_LIFTED}"
        )
    return int(oversampling)


def held_inputs(plant) -> np.ndarray:
    """Mask of the inputs ``[d; f]`` held at the controller rate in :func:`lifted_system`:
    every fault, and each disturbance with a direct feedthrough to ``y`` (a column of ``Dd``
    that is not zero)."""
    direct = np.any(plant.Dd != 0, axis=0)
    return np.concatenate([direct, np.ones(plant.nf, dtype=bool)])


def input_maps(plant, big_n: int) -> list[np.ndarray]:
    """``W_i`` with ``w_i = W_i v``: the inputs ``[d_i; f_i]`` on sub-interval ``i`` from the
    lifted input ``v = [held; free_0; …; free_{N-1}]`` (:func:`held_inputs`; the held part
    scaled by ``1/√N`` so that ``‖v‖² = ‖w‖²_L2 / δ``)."""
    held = held_inputs(plant)
    nw, nh = held.size, int(held.sum())
    nfree = nw - nh
    maps = []
    for i in range(big_n):
        w = np.zeros((nw, nh + big_n * nfree))
        w[np.flatnonzero(held), np.arange(nh)] = 1.0 / np.sqrt(big_n)
        w[np.flatnonzero(~held), nh + i * nfree + np.arange(nfree)] = 1.0
        maps.append(w)
    return maps


def lifted_system(plant, controller, dt: float, oversampling: int) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of the fast-sampled loop lifted over one controller period.

    State ``[x; x̂]`` at ``t_k``; input ``v`` of :func:`input_maps` (the disturbances free on
    each of the ``N`` sub-intervals, the faults and directly measured disturbances held);
    output ``[o_0; …; o_{N-1}]`` with ``o_i = [z_i; e_i]`` at the start of sub-interval ``i``.
    ``controller`` is continuous (run through its ZOH at ``dt``) or sampled at ``dt``.
    """
    big_n = _check(plant, dt, oversampling)
    n, nk = plant.n, controller.n
    ad, bud, byd = _controller_state(controller, dt)
    s = loop_signals(plant, controller)
    maps = input_maps(plant, big_n)
    # r[k] = r_x ξ + r_w v and the held u[k] = u_x ξ + u_w v, ξ = [x; x̂] at t_k
    r_x = np.hstack([np.zeros((plant.nf, n)), controller.c_r]) + controller.d_ru @ s.u_x
    r_x = r_x + controller.d_ry @ s.y_x
    r_w = (controller.d_ru @ s.u_w + controller.d_ry @ s.y_w) @ maps[0]
    u_w = s.u_w @ maps[0]
    phi, gam = _core.discretize(
        plant.A, np.hstack([plant.B, plant.Bd, plant.Bf]), dt / big_n, "zoh"
    )
    g_u, g_w = gam[:, : plant.nu], gam[:, plant.nu :]
    z_direct = np.hstack([plant.Dzd, np.zeros((plant.nz, plant.nf))])
    e_direct = -np.hstack([np.zeros((plant.nf, plant.nd)), np.eye(plant.nf)])
    x_xi = np.hstack([np.eye(n), np.zeros((n, nk))])  # x_i as a map of ξ ...
    x_w = np.zeros((n, maps[0].shape[1]))  # ... and of the lifted input
    c_rows, d_rows = [], []
    for own in maps:
        c_rows.append(np.vstack([plant.Cz @ x_xi + plant.Dz @ s.u_x, r_x]))
        d_rows.append(
            np.vstack([plant.Cz @ x_w + plant.Dz @ u_w + z_direct @ own, r_w + e_direct @ own])
        )
        x_xi = phi @ x_xi + g_u @ s.u_x
        x_w = phi @ x_w + g_u @ u_w + g_w @ own
    ctl_xi = np.hstack([np.zeros((nk, n)), ad]) + bud @ s.u_x + byd @ s.y_x
    ctl_w = (bud @ s.u_w + byd @ s.y_w) @ maps[0]
    return (
        np.vstack([x_xi, ctl_xi]),
        np.vstack([x_w, ctl_w]),
        np.vstack(c_rows),
        np.vstack(d_rows),
    )


def lifted_period(plant, controller, dt: float) -> LiftedPeriod:
    """One controller period of the loop (:class:`~fdcontrol.analysis.sampled_lifting.
    LiftedPeriod`): state ``ξ = [x; x̂]`` at ``t_k``, finite input ``v`` the held inputs
    (:func:`held_inputs`, value ``v / √dt``), free input the other disturbances, continuous
    output ``z``, finite output ``√dt e_k`` (``e = r − f`` held over the period)."""
    plant.require_continuous("the sampled-data norm")
    n, nk = plant.n, controller.n
    ad, bud, byd = _controller_state(controller, dt)
    s = loop_signals(plant, controller)
    held = held_inputs(plant)
    nw = held.size
    pick = np.eye(nw)
    hold, free = pick[:, held] / np.sqrt(dt), pick[:, ~held]
    zeros = np.zeros((nw, n + nk))
    v_of = np.hstack([zeros, hold])  # [d; f] held values as a map of ζ = [ξ; v]
    u_of = np.hstack([s.u_x, s.u_w @ hold])
    y_of = np.hstack([s.y_x, s.y_w @ hold])
    b_w = np.hstack([plant.Bd, plant.Bf])
    d_zw = np.hstack([plant.Dzd, np.zeros((plant.nz, plant.nf))])
    r_of = np.hstack([np.zeros((plant.nf, n)), controller.c_r, np.zeros((plant.nf, hold.shape[1]))])
    r_of = r_of + controller.d_ru @ u_of + controller.d_ry @ y_of
    f_of = np.hstack([np.zeros((plant.nf, plant.nd)), np.eye(plant.nf)]) @ v_of
    ctl = np.hstack([np.zeros((nk, n)), ad, np.zeros((nk, hold.shape[1]))])
    return LiftedPeriod(
        h=float(dt),
        A=plant.A,
        F=plant.B @ u_of + b_w @ v_of,
        Bw=b_w @ free,
        Cz=plant.Cz,
        Gz=plant.Dz @ u_of + d_zw @ v_of,
        Dzw=d_zw @ free,
        K=ctl + bud @ u_of + byd @ y_of,
        E=np.sqrt(dt) * (r_of - f_of),
        nxi=n + nk,
    )


def fast_sampling_norm(
    plant, controller, dt: float, *, oversampling: int = DEFAULT_OVERSAMPLING
) -> FastSamplingNorm:
    """The fast-sampling approximation of the sampled-data norm (module docstring).

    Raises
    ------
    TimebaseError
        ``plant`` is discrete, or a sampled ``controller`` runs at another ``dt``.
    ParameterError
        ``dt`` or ``oversampling`` is invalid, or the lifted system exceeds :data:`MAX_LIFTED`.
    """
    A, B, C, D = lifted_system(plant, controller, dt, oversampling)
    peak = dhinf_peak(A, B, C, D, dt=dt)
    return FastSamplingNorm(
        norm=peak.norm,
        oversampling=int(oversampling),
        dt=float(dt),
        spectral_radius=spectral_radius(A),
        frequency=peak.frequency,
        converged=peak.converged,
    )


def sampled_data_norm(
    plant,
    controller,
    dt: float,
    *,
    oversampling: int = DEFAULT_OVERSAMPLING,
    rtol: float = RTOL,
) -> SampledDataNorm:
    """Certified bounds ``[lower, upper]`` on the sampled-data norm, ``upper − lower <=
    rtol · upper`` (module docstring); the fast-sampling value at ``oversampling`` seeds the
    bisection and is reported beside them.

    Raises
    ------
    TimebaseError
        ``plant`` is discrete, or a sampled ``controller`` runs at another ``dt``.
    ParameterError
        ``dt``, ``oversampling`` or ``rtol`` is invalid, or the fast-sampled system exceeds
        :data:`MAX_LIFTED`.
    NumericalError
        The period's boundary value problem is too ill-conditioned to eliminate its worst
        input (a period long against the plant's dynamics).
    """
    if not (isinstance(rtol, int | float) and np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"`rtol` = {rtol!r} is invalid: need 0 < rtol < 1")
    fast = fast_sampling_norm(plant, controller, dt, oversampling=oversampling)
    if not fast.spectral_radius < 1.0:
        return SampledDataNorm(
            lower=np.inf,
            upper=np.inf,
            fast_sampling=fast.norm,
            oversampling=fast.oversampling,
            dt=fast.dt,
            spectral_radius=fast.spectral_radius,
            frequency=np.nan,
            converged=True,
        )
    bounds = lifted_norm_bounds(lifted_period(plant, controller, dt), fast.norm, rtol=rtol)
    return SampledDataNorm(
        lower=bounds.lower,
        upper=bounds.upper,
        fast_sampling=fast.norm,
        oversampling=fast.oversampling,
        dt=fast.dt,
        spectral_radius=fast.spectral_radius,
        frequency=bounds.frequency,
        converged=bounds.upper - bounds.lower <= rtol * bounds.upper,
        tests=bounds.steps,
    )


def sampled_data_convergence(
    plant, controller, dt: float, factors: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
) -> tuple[FastSamplingNorm, ...]:
    """:func:`fast_sampling_norm` for each oversampling factor of ``factors`` (the table that
    shows the approximation settle as ``N`` grows)."""
    return tuple(fast_sampling_norm(plant, controller, dt, oversampling=f) for f in factors)
