"""The plots a control engineer expects of a design, drawn with matplotlib.

- :func:`singular_values`: the largest singular value ``σ̄(T(jω))`` of the closed-loop blocks
  ``T_zd``, ``T_zf``, ``T_ed``, ``T_ef`` of ``T_inf`` (9) over frequency, against the level γ;
- :func:`controller_magnitude`: the Bode magnitude of every channel of the controller (4),
  from ``y`` to ``[u; r]`` (continuous, or discrete up to the Nyquist frequency);
- :func:`pole_map`: the closed-loop poles with the pole region of the design drawn
  (``Re λ <= -α``, ``|λ| <= ρ``, damping ``>= ζ``); for a discrete loop the ``z``-plane poles
  with the unit circle and the discrete regions (``|z| <= e^{-α dt}``, ``|z - 1| <= ρ dt``,
  the damping sector of ``δ = (z - 1)/dt``).

A discrete closed loop (``loop.dt`` set, from a discrete plant) is drawn from its discrete
response ``G(e^{jω dt})`` up to the Nyquist frequency ``π/dt``.

Each function draws into ``ax`` (a new figure when ``None``) and returns the
:class:`matplotlib.figure.Figure`. Frequencies are in rad/s, magnitudes in absolute units (the
plant's signal units) on logarithmic axes, or dB for the Bode magnitude.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fdcontrol.analysis.discrete_norms import dfreqresp
from fdcontrol.analysis.norms import freqresp
from fdcontrol.synthesis.regions import disc_radius

#: The blocks of ``T_inf`` (9) drawn by :func:`singular_values`: label -> (outputs, inputs).
BLOCKS = {"T_zd": ("z", "d"), "T_zf": ("z", "f"), "T_ed": ("e", "d"), "T_ef": ("e", "f")}
#: Line styles of the outputs in :func:`controller_magnitude` (colours are the inputs).
LINE_STYLES = ("-", "--", ":", "-.")
#: Number of frequencies of the default grid.
GRID_POINTS = 400


def _axes(ax):
    """``ax``, or the axes of a new figure (pyplot is imported only here)."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.figure(figsize=(7.0, 4.5)).add_subplot()


def frequency_grid(poles: np.ndarray, points: int = GRID_POINTS) -> np.ndarray:
    """Log-spaced frequencies (rad/s) two decades beyond the slowest and fastest pole."""
    magnitudes = np.abs(np.asarray(poles))
    magnitudes = magnitudes[np.isfinite(magnitudes) & (magnitudes > 0)]
    if magnitudes.size == 0:
        magnitudes = np.array([1.0])
    return np.geomspace(magnitudes.min() / 100.0, magnitudes.max() * 100.0, points)


def system_grid(poles: np.ndarray, dt: float | None, points: int = GRID_POINTS) -> np.ndarray:
    """:func:`frequency_grid` of the poles (rad/s) of a continuous system (``dt = None``), or
    of the equivalent poles ``ln(z)/dt`` of a discrete one, cut below the Nyquist frequency
    ``π/dt``."""
    if dt is None:
        return frequency_grid(poles, points)
    with np.errstate(divide="ignore"):
        equivalent = np.log(np.asarray(poles, dtype=complex)) / dt
    omega = frequency_grid(equivalent, points)
    return omega[omega < np.pi / dt]


def sigma_max(a, b, c, d, omega: np.ndarray, dt: float | None = None) -> np.ndarray:
    """``σ̄(C (sI − A)⁻¹ B + D)`` at ``s = jω`` (``dt = None``) or at ``z = e^{jω dt}``
    (discrete), for each frequency ``omega`` (rad/s); zeros for an empty block."""
    response = channel_response(a, b, c, d, omega, dt)
    if response.shape[1] == 0 or response.shape[2] == 0:
        return np.zeros(omega.size)
    return np.linalg.svd(response, compute_uv=False)[:, 0]


def singular_values(
    loop, *, gamma: float | None = None, omega=None, ax=None, blocks: Sequence[str] = tuple(BLOCKS)
):
    """σ̄ of the blocks of ``T_inf`` (9) over frequency, with the level ``gamma``.

    Parameters
    ----------
    loop
        A :class:`fdcontrol.ClosedLoop` (``fdcontrol.closed_loop(plant, controller)``); a
        discrete one (``loop.dt`` set) is evaluated at ``z = e^{jω dt}``.
    gamma
        The design's γ (``design.gamma``), drawn as a horizontal line; ``None``: not drawn.
    omega
        Frequencies (rad/s); default :func:`system_grid` of the closed-loop poles (for a
        discrete loop, up to the Nyquist frequency ``π/dt``).
    blocks
        Which of ``"T_zd", "T_zf", "T_ed", "T_ef"`` to draw (empty blocks are skipped).
    """
    ax = _axes(ax)
    dt = getattr(loop, "dt", None)
    omega = system_grid(loop.poles(), dt) if omega is None else np.asarray(omega, dtype=float)
    for label in blocks:
        outputs, inputs = BLOCKS[label]
        a, b, c, d = loop.block(outputs, inputs)
        if b.shape[1] and c.shape[0]:
            ax.loglog(omega, sigma_max(a, b, c, d, omega, dt), label=f"σ̄({label})")
    if gamma is not None:
        ax.axhline(gamma, color="k", ls="--", lw=1.0, label=f"γ = {gamma:.4g}")
    ax.set_xlabel("frequency ω (rad/s)")
    ax.set_ylabel("largest singular value")
    ax.set_title("closed-loop blocks of T_inf" + ("" if dt is None else f" (dt = {dt:g} s)"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return ax.figure


def controller_magnitude(controller, *, names=None, omega=None, ax=None):
    """Bode magnitude (dB) of each channel ``y_j → u_i`` and ``y_j → r_i`` of the controller.

    Parameters
    ----------
    controller
        An :class:`fdcontrol.ObserverController` or a :class:`fdcontrol.DiscreteController`
        (evaluated at ``z = e^{jω dt}``, up to the Nyquist frequency ``π/dt``).
    names
        ``(inputs, outputs)`` labels; default the controller's
        ``to_control``-style names ``y1.., u1.., r1..`` (see
        :func:`fdcontrol._statespace.controller_signals`; pass a plant's names for its own).
    omega
        Frequencies (rad/s); default :func:`frequency_grid` of the controller's poles.
    """
    from fdcontrol._statespace import controller_signals

    ax = _axes(ax)
    a, b, c, d = controller.io_matrices()
    dt = getattr(controller, "dt", None)
    if omega is None:
        omega = system_grid(controller.poles(), dt)
    omega = np.asarray(omega, dtype=float)
    response = channel_response(a, b, c, d, omega, dt)
    if names is None:
        signals = controller_signals(controller.n, controller.nu, controller.ny, controller.nr)
        names = (signals.inputs, signals.outputs)
    for i, out in enumerate(names[1]):  # one line style per output, one colour per input
        for j, inp in enumerate(names[0]):
            decibels = 20.0 * np.log10(np.maximum(np.abs(response[:, i, j]), 1e-300))
            ax.semilogx(
                omega, decibels, color=f"C{j % 10}", ls=LINE_STYLES[i % 4], label=f"{inp} → {out}"
            )
    ax.set_xlabel("frequency ω (rad/s)")
    ax.set_ylabel("magnitude (dB)")
    ax.set_title("controller, y to [u; r]" + ("" if dt is None else f" (dt = {dt:g} s)"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
    return ax.figure


def channel_response(a, b, c, d, omega: np.ndarray, dt: float | None = None) -> np.ndarray:
    """``C (sI − A)⁻¹ B + D`` at ``s = jω`` (continuous, ``dt = None``) or at
    ``z = e^{jω dt}`` (discrete), shape ``(len(omega), p, m)``."""
    if dt is None:
        return freqresp(a, b, c, d, omega)
    return dfreqresp(a, b, c, d, np.asarray(omega) * dt)


def pole_map(
    poles,
    *,
    alpha: float | None = None,
    rho: float | None = None,
    min_damping: float | None = None,
    radius: float | None = None,
    region=None,
    dt: float | None = None,
    ax=None,
):
    """The closed-loop poles in the complex plane, with the pole region's boundaries.

    Parameters
    ----------
    poles
        Poles, or anything with a ``poles()`` method (a :class:`fdcontrol.ClosedLoop`, whose
        ``dt`` is then used). Continuous: ``s``-plane poles (rad/s); discrete: ``z``-plane
        poles (dimensionless), drawn with the unit circle.
    alpha, rho, min_damping
        Continuous time: the region ``Re λ <= -alpha`` (1/s), ``|λ| <= rho`` (rad/s), damping
        ratio ``>= min_damping``. Discrete time, as the discrete synthesis imposes them
        (:mod:`fdcontrol.synthesis.time_base`): ``|z| <= e^{-alpha dt}``, ``|z - 1| <= rho
        dt`` and the sector ``|Im δ| <= tan(acos ζ) (-Re δ)`` of ``δ = (z - 1)/dt`` (apex
        ``z = 1``). Each drawn when given.
    radius
        Discrete time only: ``|z| <= radius`` (with ``alpha``, the smaller disc is drawn).
    region
        An object with ``alpha``, ``rho``, ``min_damping`` (and ``radius``) attributes
        (``design.options`` or a :class:`fdcontrol.PoleRegion`), used for those not given.
    dt
        Sample time (s) of discrete ``poles`` given as an array; default ``poles.dt`` for a
        closed loop, else ``None`` (continuous).
    """
    ax = _axes(ax)
    if dt is None:
        dt = getattr(poles, "dt", None)
    poles = np.asarray(poles.poles() if hasattr(poles, "poles") else poles, dtype=complex)
    if region is not None:
        alpha = region.alpha if alpha is None else alpha
        rho = region.rho if rho is None else rho
        min_damping = region.min_damping if min_damping is None else min_damping
        radius = getattr(region, "radius", None) if radius is None else radius
    ax.plot(poles.real, poles.imag, "x", color="C3", ms=7, label="closed-loop poles")
    if dt is None:
        _draw_s_plane(ax, poles, alpha, rho, min_damping)
    else:
        _draw_z_plane(ax, poles, disc_radius(alpha, radius, dt), rho, min_damping, dt)
    ax.legend(fontsize="small")
    return ax.figure


def _draw_s_plane(ax, poles: np.ndarray, alpha, rho, min_damping) -> None:
    """Axes, limits and labels of the ``s``-plane, and the region of :func:`_draw_region`."""
    extent = max(float(np.max(np.abs(poles))) if poles.size else 1.0, rho or 0.0) * 1.1
    _draw_region(ax, alpha, rho, min_damping, extent)
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.axvline(0.0, color="0.6", lw=0.5)
    right = max(0.05 * extent, float(np.max(poles.real)) * 1.1 if poles.size else 0.0)
    ax.set_xlim(-extent, right)
    ax.set_ylim(-extent, extent)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (rad/s)")
    ax.set_title("closed-loop poles and pole region")


def _dashed(ax, x, y, color: str, label: str | None = None) -> None:
    """One boundary of a pole region: a thin dashed line."""
    ax.plot(x, y, color=color, ls="--", lw=1.0, label=label)


def _cone(ax, x: np.ndarray, height: np.ndarray, label: str) -> None:
    """The damping sector: the lines ``y = ±height`` over ``x``."""
    _dashed(ax, x, height, "C2", label)
    _dashed(ax, x, -height, "C2")


def _draw_z_plane(ax, poles: np.ndarray, radius, rho, min_damping, dt: float) -> None:
    """The unit circle, the discrete region (``|z| <= radius``, ``|z - 1| <= ρ dt``, the
    damping sector with apex ``z = 1``), equal axes and ``z``-plane labels."""
    theta = np.linspace(0.0, 2.0 * np.pi, 400)
    circle = np.cos(theta), np.sin(theta)
    ax.plot(*circle, color="k", lw=1.0, label="|z| = 1")
    if radius is not None:
        _dashed(ax, radius * circle[0], radius * circle[1], "C0", f"|z| = {radius:.6g}")
    if rho is not None:
        r = rho * dt
        _dashed(ax, 1.0 + r * circle[0], r * circle[1], "C1", f"|z - 1| = ρ dt = {r:.6g}")
    if min_damping is not None:
        x = np.array([1.0, -1.0])  # from the apex z = 1 to Re z = -1
        slope = np.tan(np.arccos(min_damping))
        _cone(ax, x, slope * (1.0 - x), f"damping ζ = {min_damping:g} (of δ)")
    extent = max(1.0, float(np.max(np.abs(poles))) if poles.size else 1.0) * 1.1
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.axvline(0.0, color="0.6", lw=0.5)
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"closed-loop poles (z-plane, dt = {dt:g} s) and pole region")


def _draw_region(ax, alpha, rho, min_damping, extent: float) -> None:
    """Boundaries of the pole region: the line ``Re λ = -α``, the circle ``|λ| = ρ`` and the
    damping cone ``|Im λ| = tan(acos ζ) |Re λ|``."""
    if alpha is not None:
        ax.axvline(-alpha, color="C0", ls="--", lw=1.0, label=f"Re λ = -α = {-alpha:g}")
    if rho is not None:
        theta = np.linspace(np.pi / 2, 3 * np.pi / 2, 200)
        _dashed(ax, rho * np.cos(theta), rho * np.sin(theta), "C1", f"|λ| = ρ = {rho:g}")
    if min_damping is not None:
        x = np.array([0.0, -extent])
        _cone(ax, x, np.tan(np.arccos(min_damping)) * -x, f"damping ζ = {min_damping:g}")
