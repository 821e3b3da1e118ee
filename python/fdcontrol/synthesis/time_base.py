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

import numpy as np

from fdcontrol.errors import ParameterError, SynthesisError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis.problem import Problem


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


def delta_problem(p: Problem) -> Problem:
    """The delta form of the discrete problem ``p``: ``A_δ = (Φ - I)/dt``, ``B1, B2 = Γ/dt``,
    the outputs unchanged (units 1/s); ``form="delta"``."""
    dt = p.sample_time()
    n = p.A.shape[0]
    return p.with_matrices(A=(p.A - np.eye(n)) / dt, B1=p.B1 / dt, B2=p.B2 / dt, form="delta")


def from_delta(k: Controller, dt: float) -> Controller:
    """The discrete controller of a delta-form one: ``Â = I + dt Â_δ``, ``B̂y = dt B̂y_δ``
    (the output equations unchanged)."""
    n = k.matrices()["a"].shape[0]
    m = k.matrices()
    return k.with_matrices(a=np.eye(n) + dt * m["a"], b_y=dt * m["b_y"]).at_dt(dt)


#: Values of ``discrete_form`` (see :func:`fdcontrol.synthesis.synthesize.synthesize`).
FORMS = ("auto", "tustin", "delta")
#: Largest ``cond(I + Φ)`` (plant) or ``cond(I - (h/2) Â_c)`` (controller) the Tustin map is
#: used with: beyond it a pole near ``z = -1`` (``s = ∞``) makes the map lose most digits.
TUSTIN_COND_LIMIT = 1e8


def tustin_problem(p: Problem) -> Problem:
    """The continuous problem ``G_c(s) = G(z)`` of the discrete problem ``p`` with
    ``D22 = 0`` (module docstring): with the delta form ``(A_δ, B_δ, ...)`` and
    ``M = (I + (h/2) A_δ)⁻¹``, ``A_c = M A_δ``, ``B_c = M B_δ`` and ``C_c = C M`` for every
    input and output group, ``D_c = D - (h/2) C M B_δ`` for every feedthrough (so ``D11``
    gains an ``f → z`` block and ``D22`` a ``u → y`` block); ``form="tustin"``. Each group's
    block is mapped on its own (the same arithmetic as for the plant's own blocks).

    Raises
    ------
    SynthesisError
        ``I + Φ`` is singular to :data:`TUSTIN_COND_LIMIT` (a pole at ``z = -1``).
    """
    delta = delta_problem(p)
    dt = p.sample_time()
    n = delta.A.shape[0]
    plus = np.eye(n) + 0.5 * dt * delta.A
    if n and np.linalg.cond(plus) > TUSTIN_COND_LIMIT:
        raise SynthesisError("Tustin form: I + Φ is singular (a plant pole at z = -1)")
    half = 0.5 * dt

    def right(b: np.ndarray, groups) -> np.ndarray:
        return np.hstack([_solve_nonzero(plus, b[:, g]) for g in groups])

    def left(c: np.ndarray, groups) -> np.ndarray:
        return np.vstack([_solve_nonzero(plus.T, c[g].T).T for g in groups])

    w_groups = [delta.columns(name) for name, _ in delta.inputs]
    v_groups = [slice(0, delta.nu), slice(delta.nu, delta.B2.shape[1])]
    z_groups = [delta.rows(name) for name, _ in delta.outputs]
    y_groups = [slice(0, delta.C2.shape[0])]
    m_b1, m_b2 = right(delta.B1, w_groups), right(delta.B2, v_groups)

    def feedthrough(d: np.ndarray, c: np.ndarray, mb: np.ndarray, rows, cols) -> np.ndarray:
        """``D - (h/2) C M B`` block by block (row and column groups)."""
        return np.block([[d[r, k] - (half * c[r]) @ mb[:, k] for k in cols] for r in rows]).reshape(
            d.shape
        )

    return delta.with_matrices(
        A=_solve_nonzero(plus, delta.A),
        B1=m_b1,
        B2=m_b2,
        C1=left(delta.C1, z_groups),
        C2=left(delta.C2, y_groups),
        D11=feedthrough(delta.D11, delta.C1, m_b1, z_groups, w_groups),
        D12=feedthrough(delta.D12, delta.C1, m_b2, z_groups, v_groups),
        D21=feedthrough(delta.D21, delta.C2, m_b1, y_groups, w_groups),
        D22=feedthrough(delta.D22, delta.C2, m_b2, y_groups, v_groups),
        form="tustin",
    )


def _solve_nonzero(lhs: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``lhs⁻¹ rhs``, exactly zero for a zero (or empty) ``rhs`` without a solve."""
    if not np.any(rhs):
        return np.zeros(rhs.shape)
    return np.linalg.solve(lhs, rhs)


def from_tustin(k: Controller, dt: float) -> Controller:
    """The discrete controller ``K(z) = K_c(s)``, ``s = (2/h)(z - 1)/(z + 1)``, of a
    continuous controller ``k`` from ``y`` to ``[u; r]`` (free gains zero):
    with ``N = (I - (h/2) a)⁻¹``, ``a_d = (I + (h/2) a) N``, ``b_d = h N b_y``,
    ``c_d = c N``, ``d_d = d + (h/2) c N b_y`` (and the same for ``c_r, d_ry``).

    Raises
    ------
    SynthesisError
        ``I - (h/2) a`` is singular to :data:`TUSTIN_COND_LIMIT` (a controller pole at
        ``s = 2/h`` has no discrete image).
    """
    m = k.matrices()
    a, b_y, c, c_r = m["a"], m["b_y"], m["c"], m["c_r"]
    n = a.shape[0]
    minus = np.eye(n) - 0.5 * dt * a
    if n and np.linalg.cond(minus) > TUSTIN_COND_LIMIT:
        raise SynthesisError(
            f"Tustin form: the controller has a pole at s = 2/dt = {2 / dt:.4g} rad/s, "
            "which no discrete controller has; use discrete_form='delta'"
        )
    n_b = np.linalg.solve(minus, b_y)
    c_n = np.linalg.solve(minus.T, c.T).T
    cr_n = np.linalg.solve(minus.T, c_r.T).T
    mapped = k.with_matrices(
        a=np.linalg.solve(minus.T, (np.eye(n) + 0.5 * dt * a).T).T,
        b_y=dt * n_b,
        c=c_n,
        d=m["d"] + 0.5 * dt * c @ n_b,
        c_r=cr_n,
        d_ry=m["d_ry"] + 0.5 * dt * c_r @ n_b,
    )
    return mapped.at_dt(dt)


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
