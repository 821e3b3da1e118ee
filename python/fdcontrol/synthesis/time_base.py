"""Discrete-time Lemma 3.1: the discrete bounded-real analogue of LMI (12), in delta form.

For a discrete plant ``x[k+1] = Φ x[k] + Γ u[k] + Γd d[k] + Γf f[k]`` (sample time ``h`` s)
and the controller ``x̂[k+1] = Â x̂[k] + B̂u u[k] + B̂y y[k]`` of eq. (4), the change of
variables of Lemma 3.1 (``Π₁ = [[X, I], [Mᵀ, 0]]``, ``Π₂ = [[I, Y], [0, Nᵀ]]``) turns the
discrete bounded-real lemma ``[[P, P𝔸, P𝔹, 0], [𝔸ᵀP, P, 0, ℂᵀ], [𝔹ᵀP, 0, γI, 𝔻ᵀ], [0, ℂ, 𝔻,
γI]] > 0`` (``𝔸 … 𝔻`` the closed loop T_inf (9)) by the congruence ``diag(Π₁, Π₁, I, I)`` into

.. math::

    \\begin{bmatrix} 𝒳 & 𝒜_z & ℬ_z & 0 \\\\ 𝒜_zᵀ & 𝒳 & 0 & 𝒞ᵀ \\\\
    ℬ_zᵀ & 0 & γI & 𝒟ᵀ \\\\ 0 & 𝒞 & 𝒟 & γI \\end{bmatrix} > 0,

with ``𝒜_z, ℬ_z, 𝒞, 𝒟, 𝒳`` the blocks of (12) (:mod:`fdcontrol.synthesis.lmi`) for the data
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

**Tustin form.** Without ``min_damping`` or ``strictly_proper`` the same problem is solved
exactly as a *continuous* one (``discrete_form="tustin"``, the default when it applies): the
bilinear map ``z = (1 + s h/2)/(1 - s h/2)`` takes the unit circle onto the imaginary axis, so
with ``M = (I + (h/2) A_δ)⁻¹`` (``I + Φ`` invertible) the continuous plant
``A_c = M A_δ``, ``B_c = M B_δ`` (every input), ``C_c = C M`` (every output),
``D_c = D - (h/2) C M B_δ`` (every feedthrough, a new ``f → z`` one ``Dzf`` included) has
``G_c(s) = G(z)`` on every channel (:func:`tustin_view`); a controller ``K_c`` of it gives
``K(z) = K_c(s)`` (:func:`from_tustin`), the closed loops correspond by the same map, and so
do their H∞ norms and γ_min. The γ search then has the continuous paths (eliminated form,
Riccati) and LMI (12) is 29 x 29 instead of 49 x 49 for the paper plant. The discrete regions
are discs in ``s`` (:func:`tustin_discs`, :func:`tustin_region`): ``|z| <= r`` is
``|s + q| <= R`` with ``q = 2c/h``, ``R = (2/h)√(c² - 1)``, ``c = (1 + r²)/(1 - r²)``,
and ``|z - 1| <= ρh`` (for ``ρh < 2``) is ``|s + q| <= R`` with ``q = ρ²h/(2a)``,
``R = √(q² + ρ²/a)``, ``a = 1 - ρ²h²/4``. Each disc is imposed by :func:`general_disc_blocks`, the
Chilali-Gahinet disc after the congruence used for the delta form, well scaled however large
``R`` is (``|z| <= e^{-αh}`` is a disc of radius ``~2/(αh²)`` in ``s``). The ``min_damping``
cone maps to a region bounded by circle arcs through ``s = 0`` and ``s = 2/h`` (not convex),
so it, and ``strictly_proper`` (``K(∞) = K_c(2/h)``), are solved in delta form.

The block builders take the blocks of either formulation (cvxpy expressions or the conic
path's affine maps) and return nested lists for that formulation's ``bmat``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import ParameterError, SynthesisError
from fdcontrol.runtime.discrete_controller import DiscreteController
from fdcontrol.runtime.observer import ObserverController


def lmi_view(plant) -> tuple[object, float | None]:
    """The data LMI (12) is built from, and its sample time: ``(plant, None)`` in continuous
    time; for a discrete plant (``plant.dt`` set) its delta form, the continuous-time
    :class:`~fdcontrol.systems.plant.Plant` with ``A = (Φ - I)/dt``, ``B, Bd, Bf = Γ/dt`` and the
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


#: Values of ``discrete_form`` (see :func:`fdcontrol.synthesis.synthesize.synthesize`).
FORMS = ("auto", "tustin", "delta")
#: Largest ``cond(I + Φ)`` (plant) or ``cond(I - (h/2) Â_c)`` (controller) the Tustin map is
#: used with: beyond it a pole near ``z = -1`` (``s = ∞``) makes the map lose most digits.
TUSTIN_COND_LIMIT = 1e8


@dataclass(frozen=True)
class TustinData:
    """The continuous plant ``G_c(s) = G(z)`` of a discrete plant with ``D = 0`` (module
    docstring): the matrices of eqs. (1)-(3) plus the ``f → z`` feedthrough ``Dzf`` and the
    ``u → y`` feedthrough ``D`` the map creates (units of the delta plant, 1/s)."""

    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    Bf: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Dd: np.ndarray
    Df: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    Dzd: np.ndarray
    Dzf: np.ndarray


def tustin_view(plant) -> TustinData:
    """:class:`TustinData` of the discrete ``plant`` with its ``D`` left out (the loop shift
    of the discrete design), ``A_c = M A_δ``, ``B_c = M B_δ``, ``C_c = C M``,
    ``D_c = D - (h/2) C M B_δ`` with ``M = (I + (h/2) A_δ)⁻¹`` (module docstring).

    Raises
    ------
    SynthesisError
        ``I + Φ`` is singular to :data:`TUSTIN_COND_LIMIT` (a pole at ``z = -1``).
    """
    delta, dt = lmi_view(plant)
    n = delta.A.shape[0]
    plus = np.eye(n) + 0.5 * dt * delta.A
    if n and np.linalg.cond(plus) > TUSTIN_COND_LIMIT:
        raise SynthesisError("Tustin form: I + Φ is singular (a plant pole at z = -1)")
    m_a, m_b, m_bd, m_bf = (
        np.linalg.solve(plus, v) for v in (delta.A, delta.B, delta.Bd, delta.Bf)
    )
    c_m, cz_m = (np.linalg.solve(plus.T, v.T).T for v in (delta.C, delta.Cz))
    half = 0.5 * dt
    return TustinData(
        A=m_a,
        B=m_b,
        Bd=m_bd,
        Bf=m_bf,
        C=c_m,
        D=-half * delta.C @ m_b,
        Dd=delta.Dd - half * delta.C @ m_bd,
        Df=delta.Df - half * delta.C @ m_bf,
        Cz=cz_m,
        Dz=delta.Dz - half * delta.Cz @ m_b,
        Dzd=delta.Dzd - half * delta.Cz @ m_bd,
        Dzf=-half * delta.Cz @ m_bf,
    )


def from_tustin(k, dt: float) -> dict[str, np.ndarray]:
    """The discrete controller ``K(z) = K_c(s)``, ``s = (2/h)(z - 1)/(z + 1)``, of a
    continuous controller ``k`` from ``y`` to ``[u; r]`` (fields ``a, b_y, c, d, c_r, d_ry``):
    with ``N = (I - (h/2) a)⁻¹``, ``a_d = (I + (h/2) a) N``, ``b_d = h N b_y``,
    ``c_d = c N``, ``d_d = d + (h/2) c N b_y`` (and the same for ``c_r, d_ry``).

    Raises
    ------
    SynthesisError
        ``I - (h/2) a`` is singular to :data:`TUSTIN_COND_LIMIT` (a controller pole at
        ``s = 2/h`` has no discrete image).
    """
    n = k.a.shape[0]
    minus = np.eye(n) - 0.5 * dt * k.a
    if n and np.linalg.cond(minus) > TUSTIN_COND_LIMIT:
        raise SynthesisError(
            f"Tustin form: the controller has a pole at s = 2/dt = {2 / dt:.4g} rad/s, "
            "which no discrete controller has; use discrete_form='delta'"
        )
    n_b = np.linalg.solve(minus, k.b_y)
    c_n = np.linalg.solve(minus.T, k.c.T).T
    cr_n = np.linalg.solve(minus.T, k.c_r.T).T
    return {
        "a": np.linalg.solve(minus.T, (np.eye(n) + 0.5 * dt * k.a).T).T,
        "b_y": dt * n_b,
        "c": c_n,
        "d": k.d + 0.5 * dt * k.c @ n_b,
        "c_r": cr_n,
        "d_ry": k.d_ry + 0.5 * dt * k.c_r @ n_b,
    }


def tustin_discs(region, dt: float) -> tuple[tuple[float, float], ...]:
    """The discrete ``alpha``/``radius`` and ``rho`` regions as discs ``(β, R)`` in ``s``:
    radius ``R``, rightmost point ``-β`` (centre ``-(β + R)``); see the module docstring."""
    discs = []
    r = disc_radius(region.alpha, region.radius, dt)
    if r is not None and r < 1.0:
        c = (1.0 + r * r) / (1.0 - r * r)
        root = np.sqrt((c - 1.0) * (c + 1.0))
        discs.append(((2.0 / dt) / (c + root), (2.0 / dt) * root))
    if region.rho is not None:
        rho = float(region.rho)
        a = 1.0 - (rho * dt) ** 2 / 4.0
        q = rho * rho * dt / (2.0 * a)
        big = np.sqrt(q * q + rho * rho / a)
        discs.append((q - big, big))
    return tuple(discs)


#: Largest relative tightening of the decay bound accepted when the ``alpha``/``radius``
#: disc is replaced by a half-plane (:func:`tustin_region`).
HALF_PLANE_RTOL = 1e-2


def tustin_region(region, dt: float) -> dict:
    """The keywords of the continuous :class:`~fdcontrol.synthesis.lmi.PoleRegion` imposing the
    discrete ``region`` in Tustin form: ``discs`` from :func:`tustin_discs`, except that with
    ``rho`` the ``alpha``/``radius`` disc ``(β, R)`` (radius ``~2/(α dt²)``, a 40 x 40 LMI
    for the paper plant, nearly block diagonal and slow to solve) becomes the half-plane
    ``Re s <= -β''`` (20 x 20), ``β'' = β + R_ρ²/(R + √(R² - R_ρ²))``: inside the ``rho``
    disc (radius ``R_ρ``, so ``|Im s| <= R_ρ``) that half-plane lies within the disc, so the
    poles are still in the region asked for, which is tightened by ``β'' - β`` (1/s, 2.5e-4
    for α = 0.1, ρ = 100 at 1 kHz). Used only when that is at most :data:`HALF_PLANE_RTOL`
    of ``β`` and the ``rho`` disc lies within ``R`` of the line."""
    discs = tustin_discs(region, dt)
    if region.rho is None or len(discs) < 2:
        return {"discs": discs}
    (beta, big), (beta_r, big_r) = discs
    tighter = big_r * big_r / (big + np.sqrt((big - big_r) * (big + big_r)))
    if tighter <= HALF_PLANE_RTOL * beta and beta_r + 2 * big_r - beta <= big:
        return {"alpha": beta + tighter, "discs": discs[1:]}
    return {"discs": discs}


def tustin_refusal(plant, region, strictly_proper: bool) -> str | None:
    """Why the Tustin form cannot solve this discrete problem exactly, or ``None``."""
    if region.min_damping is not None:
        return "min_damping (a cone at z = 1) is no disc in s"
    if strictly_proper:
        return "strictly_proper (D̂ = 0) is K_c(2/dt) = 0 in s"
    if region.rho is not None and region.rho * plant.dt >= 2.0:
        return f"rho dt = {region.rho * plant.dt:.3g} >= 2: |z - 1| <= rho dt contains z = -1"
    n = plant.A.shape[0]
    if n and np.linalg.cond(np.eye(n) + plant.A) > TUSTIN_COND_LIMIT:
        return "I + Φ is singular (a plant pole at z = -1)"
    return None


def resolve_form(plant, form: str, region, strictly_proper: bool) -> str:
    """``"tustin"`` or ``"delta"`` for ``discrete_form = form`` on the discrete ``plant``.

    Raises
    ------
    ParameterError
        ``form`` is not in :data:`FORMS`, or ``"tustin"`` is asked for where it does not
        apply (the message says why).
    """
    if form not in FORMS:
        raise ParameterError(f"`discrete_form` must be one of {FORMS}, got {form!r}")
    why = tustin_refusal(plant, region, strictly_proper)
    if form == "tustin" and why is not None:
        raise ParameterError(f"`discrete_form` = 'tustin' does not apply: {why}")
    if form == "auto":
        return "delta" if why is not None else "tustin"
    return form


def general_disc_blocks(a, x, beta: float, big: float) -> list[list]:
    """The Chilali-Gahinet disc ``|s + β + R| <= R`` (radius ``R = big``, rightmost point
    ``-β``), ``[[R𝒳, 𝒜 + q𝒳], [·, R𝒳]] > 0`` (``q = β + R``) after the congruence
    ``[[I, 0], [-I, I]]`` and a scaling by ``1/√R``: ``[[𝒳, (𝒜 + β𝒳)/√R],
    [·, -(𝒜 + 𝒜ᵀ) - 2β𝒳]] > 0``, as blocks of a matrix ``> 0``."""
    off = (a + x * beta) * (1.0 / np.sqrt(big))
    return [[x, off], [off.T, -(a + a.T) - x * (2.0 * beta)]]
