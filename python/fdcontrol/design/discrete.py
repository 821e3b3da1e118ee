"""Discrete-time Lemma 3.1: the discrete bounded-real analogue of LMI (12), in delta form.

For a discrete plant ``x[k+1] = Φ x[k] + Γ u[k] + Γd d[k] + Γf f[k]`` (sample time ``h`` s)
and the controller ``x̂[k+1] = Â x̂[k] + B̂u u[k] + B̂y y[k]`` of eq. (4), the change of
variables of Lemma 3.1 (``Π₁ = [[X, I], [Mᵀ, 0]]``, ``Π₂ = [[I, Y], [0, Nᵀ]]``) turns the
discrete bounded-real lemma ``[[P, P𝔸, P𝔹, 0], [𝔸ᵀP, P, 0, ℂᵀ], [𝔹ᵀP, 0, γI, 𝔻ᵀ], [0, ℂ, 𝔻,
γI]] > 0`` (``𝔸 … 𝔻`` the closed loop T_inf (9)) by the congruence ``diag(Π₁, Π₁, I, I)`` into

.. math::

    \\begin{bmatrix} 𝒳 & 𝒜_z & ℬ_z & 0 \\\\ 𝒜_zᵀ & 𝒳 & 0 & 𝒞ᵀ \\\\
    ℬ_zᵀ & 0 & γI & 𝒟ᵀ \\\\ 0 & 𝒞 & 𝒟 & γI \\end{bmatrix} > 0,

with ``𝒜_z, ℬ_z, 𝒞, 𝒟, 𝒳`` the blocks of (12) (:mod:`fdcontrol.design.lmi`) for the data
``(Φ, Γ, …)``. At a high sample rate ``Φ ≈ I`` and this LMI is nearly singular
(``𝒳 - 𝒜_zᵀ 𝒳⁻¹ 𝒜_z = O(h)``). It is therefore solved in **delta form**: with the delta plant
``A_δ = (Φ - I)/h``, ``B_δ = Γ/h``, ``Bd_δ = Γd/h``, ``Bf_δ = Γf/h`` (outputs unchanged) and the
variables ``Ã = I + h Ã_δ``, ``B̃y = h B̃y_δ`` (the others unchanged), ``𝒜_z = 𝒳 + h 𝒜`` and
``ℬ_z = h ℬ``, where ``𝒜, ℬ`` are the blocks of (12) for the delta plant. The congruence
``[[I, -I], [0, I]]`` on the first two block rows, a scaling of the second by ``1/√h`` and the
norm-preserving scaling of ``w`` by ``1/√h`` and of ``[z; e]`` by ``√h`` give the equivalent

.. math::

    \\begin{bmatrix} 𝒳 & \\sqrt h 𝒜 & \\sqrt h ℬ & 0 \\\\
    \\sqrt h 𝒜ᵀ & -(𝒜 + 𝒜ᵀ) & -ℬ & 𝒞ᵀ \\\\ \\sqrt h ℬᵀ & -ℬᵀ & γI & 𝒟ᵀ \\\\
    0 & 𝒞 & 𝒟 & γI \\end{bmatrix} > 0,

every block of unit scale, which tends to ``diag(𝒳, -(12))`` as ``h → 0``. The
reconstruction (13) applied to the delta plant gives the delta controller, and
``Â = I + h Â_δ``, ``B̂y = h B̂y_δ``. A pole region ``|z| <= r`` is the Chilali-Gahinet disc
``[[r𝒳, 𝒜_z], [𝒜_zᵀ, r𝒳]] > 0``, in delta form by the same congruence
``[[r𝒳, √h (c𝒳 + 𝒜)], [√h (c𝒳 + 𝒜)ᵀ, -(𝒜 + 𝒜ᵀ) - 2c𝒳]] > 0`` with ``c = (1 - r)/h`` (for
``r = e^{-αh}`` the continuous decay-rate LMI as ``h → 0``).

The closed loop in delta form is ``𝔸_δ = (𝔸 - I)/h`` and ``𝒜 = Π₁ᵀ P 𝔸_δ Π₁``, so every
continuous Chilali-Gahinet region LMI written on ``𝒜`` (with ``𝒳``) is exactly that region for
the delta poles ``δ = (z - 1)/h``: ``rho`` is ``[[-ρ𝒳, 𝒜], [𝒜ᵀ, -ρ𝒳]] < 0``, the disc
``|δ| <= ρ``, i.e. ``|z - 1| <= ρ h`` (centre 1, radius ``ρ h``; it tends to ``|s| <= ρ``
as ``h → 0``); ``min_damping = ζ`` is the sector ``|Im δ| <= tan(acos ζ) (-Re δ)``, a cone
of half-angle ``acos ζ`` with apex ``z = 1`` opening towards ``z < 1`` (it tends to the
continuous damping sector, but for finite ``h`` it is not the image ``e^{sh}`` of that sector,
a spiral-bounded region that no LMI describes exactly).

The block builders take the blocks of either formulation (cvxpy expressions or the conic
path's affine maps) and return nested lists for that formulation's ``bmat``.
"""

from __future__ import annotations

import numpy as np

from fdcontrol.runtime.discrete import DiscreteController
from fdcontrol.runtime.observer import ObserverController


def lmi_view(plant) -> tuple[object, float | None]:
    """The data LMI (12) is built from, and its sample time: ``(plant, None)`` in continuous
    time; for a discrete plant (``plant.dt`` set) its delta form, the continuous-time
    :class:`~fdcontrol.model.plant.Plant` with ``A = (Φ - I)/dt``, ``B, Bd, Bf = Γ/dt`` and the
    same outputs (units 1/s), and ``dt``."""
    dt = getattr(plant, "dt", None)
    if dt is None:
        return plant, None
    n = plant.A.shape[0]
    delta = plant.replace(
        A=(plant.A - np.eye(n)) / dt, B=plant.B / dt, Bd=plant.Bd / dt, Bf=plant.Bf / dt, dt=None
    )
    return delta, float(dt)


def hinf_blocks(a, b, c, d, x, g_w, g_z, dt: float) -> list[list]:
    """The delta-form discrete H∞ LMI (module docstring) as blocks of a matrix ``> 0``.

    ``a, b, c, d, x`` are ``𝒜, ℬ, 𝒞, 𝒟, 𝒳`` of (12) for the delta plant; ``g_w`` and ``g_z``
    are ``γI`` of the sizes of ``w = [d; f]`` and ``[z; e]``.
    """
    root = float(np.sqrt(dt))
    n2, nz = x.shape[0], c.shape[0]
    return [
        [x, a * root, b * root, np.zeros((n2, nz))],
        [a.T * root, -(a + a.T), -b, c.T],
        [b.T * root, -b.T, g_w, d.T],
        [np.zeros((nz, n2)), c, d, g_z],
    ]


def disc_blocks(a, x, radius: float, dt: float) -> list[list]:
    """The delta-form disc ``|z| <= radius`` (module docstring) as blocks of a matrix ``> 0``."""
    root = float(np.sqrt(dt))
    c = (1.0 - radius) / dt
    off = (x * c + a) * root
    return [[x * radius, off], [off.T, -(a + a.T) - x * (2.0 * c)]]


def disc_radius(alpha: float | None, radius: float | None, dt: float) -> float | None:
    """Radius of the closed-loop pole disc: ``|z| <= radius`` and a decay rate ``alpha``
    (1/s), ``|z| <= e^{-alpha dt}``; the smaller, or ``None`` when neither is asked."""
    bounds = [r for r in (radius, None if alpha is None else float(np.exp(-alpha * dt))) if r]
    return min(bounds) if bounds else None


def from_delta(a: np.ndarray, b_y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Â, B̂y) = (I + dt Â_δ, dt B̂y_δ)``: a delta-form controller state equation sampled."""
    return np.eye(a.shape[0]) + dt * a, dt * b_y


def as_discrete_controller(k: ObserverController, dt: float) -> DiscreteController:
    """The matrices of ``k``, which are those of the discrete recursion (4), as the runtime's
    :class:`DiscreteController` at ``dt`` seconds (``method`` ``None``: designed in discrete
    time, not discretised)."""
    return DiscreteController(**k.matrices(), dt=dt)
