"""Sampled-data analysis: the plant under zero-order hold with the discretised controller.

This is the loop the Rust runtime executes. Over each sample interval ``[t_k, t_k + dt)`` the
plant's inputs ``(d, u, f)`` are held, and so are the controller's inputs ``(u[k], y[k])``
(``u[k]`` is what the hold outputs, and what the observer is told was applied):

* plant: ``x[k+1] = Φ x[k] + Γ [d; u; f][k]``, ``(Φ, Γ)`` the exact ZOH of ``(A, [Bd B Bf])``;
* controller: ``x̂[k+1] = Â_d x̂[k] + B̂u_d u[k] + B̂y_d y[k]``, the exact ZOH of
  ``(Â, [B̂u B̂y])``, with ``u[k] = Ĉ x̂[k] + D̂ y[k]`` and ``r[k] = Ĉr x̂[k] + D̂ru u[k] + D̂ry y[k]``;
* measurement: ``y[k] = C x[k] + D u[k] + Dd d[k] + Df f[k]`` (the algebraic loop is solved).
"""

from __future__ import annotations

import numpy as np

from fdcontrol import _core
from fdcontrol.errors import ParameterError
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import loop_signals

#: The sample-time rule of :func:`choose_sample_time`: ``ω_fast · dt <= SAMPLES_RULE`` (0.05;
#: defined once, in the Rust core).
SAMPLES_RULE: float = _core.SAMPLES_RULE


def discrete_controller(
    controller: ObserverController, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH matrices ``(Â_d, B̂u_d, B̂y_d)`` of the controller's state equation at ``dt`` seconds.

    Computed by ``_core.discretize``, the discretisation the runtime and the controller file
    use.
    """
    ad, bd = _core.discretize(controller.a, np.hstack([controller.b_u, controller.b_y]), dt, "zoh")
    return ad, bd[:, : controller.nu], bd[:, controller.nu :]


def sampled_loop_matrix(plant, controller: ObserverController, dt: float) -> np.ndarray:
    """Transition matrix of the autonomous sampled-data loop, state ``[x; x̂]``.

    ``plant`` is continuous (the loop samples it); a discrete plant raises
    :class:`~fdcontrol.errors.TimebaseError`.
    """
    plant.require_continuous("the sampled-data loop (it samples the plant)")
    n, nk = plant.n, controller.n
    # u[k] = U [x; x̂], y[k] = Y [x; x̂] with d = f = 0: the loop equations hold per sample.
    signals = loop_signals(plant, controller)
    u_of, y_of = signals.u_x, signals.y_x
    phi, gamma_u = _core.discretize(plant.A, plant.B, dt, "zoh")
    ad, bud, byd = discrete_controller(controller, dt)
    top = np.hstack([phi, np.zeros((n, nk))]) + gamma_u @ u_of
    bottom = np.hstack([np.zeros((nk, n)), ad]) + bud @ u_of + byd @ y_of
    return np.vstack([top, bottom])


def spectral_radius(plant, controller: ObserverController, dt: float) -> float:
    """Largest ``|z|`` of the sampled-data loop's poles; the loop is stable when it is ``< 1``."""
    return float(np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(plant, controller, dt)))))


def choose_sample_time(fastest_mode: float, *, rule: float = SAMPLES_RULE, dt_max=1e-3) -> float:
    """The runtime sample time for a loop whose fastest mode is ``fastest_mode`` rad/s.

    Rule: the largest ``dt`` of the 1-2-5 series (…, 1e-4, 2e-4, 5e-4, 1e-3 s) with
    ``fastest_mode · dt <= rule`` (default 0.05: about 125 samples per period of the fastest
    mode), and never above ``dt_max`` (1 ms, i.e. at least 1 kHz).
    """
    for name, value, low in (
        ("fastest_mode", fastest_mode, None),
        ("rule", rule, 0.0),
        ("dt_max", dt_max, 0.0),
    ):
        number = isinstance(value, int | float | np.integer | np.floating)
        if not (number and np.isfinite(value) and (value >= 0 if low is None else value > low)):
            relation = ">= 0" if low is None else "> 0"
            raise ParameterError(f"`{name}` = {value!r} is invalid: need a finite {relation}")
    limit = dt_max if fastest_mode == 0 else min(dt_max, rule / fastest_mode)
    exponent = int(np.floor(np.log10(limit)))
    for mantissa in (5.0, 2.0):
        if mantissa * 10.0**exponent <= limit * (1 + 1e-12):
            return mantissa * 10.0**exponent
    return 10.0**exponent
