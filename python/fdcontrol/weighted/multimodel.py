"""Multi-model synthesis: one controller minimising the worst weighted norm over vertices.

Given weighted plants (:mod:`~fdcontrol.weighted.plant`) of one structure, the "vertices"
(the railway vehicle at several loads and speeds), :func:`synthesize_multimodel` looks for one
controller ``K`` (eq. (4), full order, in the plants' own signals) that solves

.. math::  \\min_K \\; F(K) = \\max_i \\|T_i(K)\\|_∞ \\quad\\text{subject to}\\quad
    \\|T_0(K)\\|_∞ \\le (1 + β)\\, γ_{0,\\mathrm{opt}} \\;\\text{(optional)},

``T_i`` the weighted loop of vertex ``i`` (:func:`~.weighted_design.weighted_loop`, with its
own ``D22``), ``γ_{0,opt}`` the Riccati optimum of the nominal vertex ``0``, ``β`` the
trade-off knob (``None``: no constraint, the worst case alone).

Method: sequential convex programming on the nonsmooth max of vertex norms (the local model
of P. Apkarian and D. Noll, "Nonsmooth H∞ synthesis", IEEE TAC 51(1), 2006, used here with
several plants). At the iterate ``K`` each vertex's ``σ̄(T_i(jω))`` is evaluated on a
frequency grid and at its exact peak; every near-active local maximum ``(i, ω)`` gives a cut
``σ_iω + g_iωᵀ Δ`` (``g`` the exact derivative ``Re(u₁ᴴ dT v₁)`` with respect to the
controller's matrices, :func:`sigma_gradient`), ``Δ`` the relative change of every entry
(:meth:`KMatrices.scales`). The convex step is the QP

.. math::  \\min_{Δ, t} \\; t + \\|Δ\\|^2 / (2ρ) \\quad\\text{s.t.}\\quad
    σ_{iω} + g_{iω}^T Δ \\le t, \\;\\; σ_{0ω} + g_{0ω}^T Δ \\le γ_{cap},

``ρ`` a proximal (trust) weight. A step is accepted only when the *independent* certificate
(:func:`~.weighted_design.certify_weighted`: stability and the Hamiltonian H∞ norm at every
vertex) shows ``F`` decreased by at least a tenth of the model's prediction and the nominal
cap holds; otherwise ``ρ`` is divided by 4. So every accepted iterate is certified at every
vertex and the worst-vertex γ is non-increasing (:attr:`MultiModelDesign.history`). The start
is the nominal design (:func:`~.weighted_design.synthesize_weighted` of vertex 0), so with
one vertex the method can only move from ``(1 + δ) γ_opt`` towards ``γ_opt``. With several,
the start (:func:`first_iterate`) is the best (lowest worst-vertex γ within the nominal cap)
of the vertices' own designs (:func:`vertex_designs`), refined by a golden-section search
over design models between that vertex and the vertex that limits it (:func:`blended`,
:func:`blend_search`): the local method alone, from the nominal design, stalls on the
railway (its steps are tiny in the badly conditioned controller coordinates), and each
candidate costs one Riccati γ-iteration.

Guarantee: the vertices given, not the points between them (check a finer grid with
:func:`certify_vertices`). Why not the sequential LMI over a common Lyapunov matrix: see
``docs/weighted-design.md`` (one 48-state bounded-real LMI costs about 14 s in Clarabel on
this machine, and the convex-concave iteration needs dozens of larger ones).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.analysis.norms import freqresp
from fdcontrol.errors import FdcontrolError, InputError, ParameterError, SynthesisError
from fdcontrol.runtime.controller import io_controller
from fdcontrol.runtime.observer import ObserverController, continuous
from fdcontrol.synthesis.conic import QP_SETTINGS
from fdcontrol.synthesis.delivery import with_free_gains
from fdcontrol.weighted.design import (
    WeightedCertificate,
    certify_weighted,
    synthesize_weighted,
    weighted_loop,
)
from fdcontrol.weighted.plant import AugmentedPlant, WeightedPlant

#: Points of each vertex's frequency grid (log-spaced around its closed-loop poles).
GRID_POINTS = 160
#: A local maximum enters the model when within this fraction of the level it is judged by.
ACTIVE_FRACTION = 0.25
#: Accept a step when the certified decrease is at least this fraction of the predicted one.
ACCEPT_RATIO = 0.1
#: Stop when the model predicts a decrease below this fraction of the worst γ.
STATIONARY_RTOL = 1e-4
#: Golden-section steps of the start's search between two vertices (:func:`blend_search`).
BLEND_STEPS = 6
#: Stop when the proximal weight has shrunk below this fraction of the first one.
MIN_PROXIMAL = 1e-6
#: Relative step of the first iteration (size of ``Δ`` in units of each block's RMS entry).
FIRST_STEP = 0.05


@dataclass(frozen=True)
class KMatrices:
    """The controller as the loop sees it: ``ẋ = A x + B y``, ``[u; r] = C x + D y``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def vector(self) -> np.ndarray:
        """All entries, ``A, B, C, D`` row-major."""
        return np.concatenate([m.ravel() for m in (self.A, self.B, self.C, self.D)])

    def with_vector(self, v: np.ndarray) -> KMatrices:
        """The same shapes filled from ``v`` (see :meth:`vector`)."""
        out, at = [], 0
        for m in (self.A, self.B, self.C, self.D):
            out.append(np.asarray(v[at : at + m.size]).reshape(m.shape))
            at += m.size
        return KMatrices(*out)

    def scales(self) -> np.ndarray:
        """Per entry, its magnitude: the step ``Δ`` is a relative change of every entry, so
        an entry that is zero stays zero (the start's structure is kept, for example a
        strictly proper ``u``), and entries of very different sizes move alike."""
        return np.abs(self.vector())


def k_matrices(k: ObserverController) -> KMatrices:
    """Eq. (4) as the I/O controller ``y → [u; r]`` (the free gains folded in)."""
    c = np.vstack([k.c, k.c_r + k.d_ru @ k.c])
    d = np.vstack([k.d, k.d_ry + k.d_ru @ k.d])
    return KMatrices(k.a + k.b_u @ k.c, k.b_y + k.b_u @ k.d, c, d)


def observer_controller(km: KMatrices, nu: int) -> ObserverController:
    """:class:`KMatrices` as eq. (4) with zero free gains (the first ``nu`` outputs are u)."""
    io = io_controller(a=km.A, b_y=km.B, c=km.C[:nu], d=km.D[:nu], c_r=km.C[nu:], d_ry=km.D[nu:])
    nk, nf = km.A.shape[0], km.C.shape[0] - nu
    gains = with_free_gains(io, np.zeros((nk, nu)), np.zeros((nf, nu)))
    return continuous(gains, "a multi-model design")


@dataclass(frozen=True)
class IterationRecord:
    """One iteration: the certified values of the current iterate after it, the proximal
    weight ``ρ`` used, whether the step was accepted, the cuts in the model."""

    iteration: int
    worst_gamma: float
    nominal_gamma: float
    proximal: float
    accepted: bool
    cuts: int


@dataclass(frozen=True)
class MultiModelDesign:
    """Result of :func:`synthesize_multimodel`.

    ``vertex_certificates`` are the independent certificates of the delivered controller at
    every vertex (vertex 0 the nominal one); ``start_certificates`` those of the start (the
    best vertex or blended design; the nominal design with one vertex);
    ``nominal_gamma_opt`` the Riccati optimum of vertex 0; ``gamma_cap`` the nominal
    constraint (``inf`` without one); ``history`` every iteration.
    """

    controller: ObserverController
    vertex_certificates: tuple[WeightedCertificate, ...]
    start_certificates: tuple[WeightedCertificate, ...]
    nominal_gamma_opt: float
    gamma_cap: float
    history: tuple[IterationRecord, ...]
    seconds: float

    @property
    def worst_gamma(self) -> float:
        """Largest certified weighted norm over the vertices."""
        return max(c.gamma_verified for c in self.vertex_certificates)

    @property
    def nominal_gamma(self) -> float:
        """Certified weighted norm at vertex 0."""
        return self.vertex_certificates[0].gamma_verified

    @property
    def start_worst_gamma(self) -> float:
        """Largest certified weighted norm over the vertices of the start design."""
        return max(c.gamma_verified for c in self.start_certificates)


@dataclass(frozen=True)
class Cut:
    """One linear piece ``σ + gᵀ Δ`` of the model: vertex, frequency (rad/s), value, slope."""

    vertex: int
    omega: float
    sigma: float
    slope: np.ndarray


def _blocks(aug: AugmentedPlant, omega: np.ndarray) -> tuple[np.ndarray, ...]:
    """``G_zw, G_zu, G_yw, G_yu`` of the augmented plant (with ``D22``) at ``jω``."""
    b = np.hstack([aug.B1, aug.B2])
    c = np.vstack([aug.C1, aug.C2])
    d = np.block([[aug.D11, aug.D12], [aug.D21, aug.D22]])
    g = freqresp(aug.A, b, c, d, omega)
    nz, nw = aug.C1.shape[0], aug.B1.shape[1]
    return g[:, :nz, :nw], g[:, :nz, nw:], g[:, nz:, :nw], g[:, nz:, nw:]


def _k_response(km: KMatrices, omega: np.ndarray) -> np.ndarray:
    return freqresp(km.A, km.B, km.C, km.D, omega)


def loop_sigma(aug: AugmentedPlant, km: KMatrices, omega: np.ndarray) -> np.ndarray:
    """``σ̄(T(jω))`` of the weighted loop at the frequencies ``omega`` (rad/s)."""
    gzw, gzu, gyw, gyu = _blocks(aug, omega)
    kj = _k_response(km, omega)
    ident = np.eye(gyu.shape[1])
    t = gzw + gzu @ kj @ np.linalg.solve(ident - gyu @ kj, gyw)
    return np.linalg.svd(t, compute_uv=False)[:, 0]


def sigma_gradient(aug: AugmentedPlant, km: KMatrices, omega: float) -> tuple[float, np.ndarray]:
    """``σ̄(T(jω))`` and its derivative with respect to :meth:`KMatrices.vector`.

    ``T = G_zw + G_zu K (I − G_yu K)⁻¹ G_yw``, so ``dT = a' dK b'`` with ``a' = G_zu (I − K
    G_yu)⁻¹``, ``b' = (I − G_yu K)⁻¹ G_yw``, and ``dK(jω) = dD + dC Φ B + C Φ dB + C Φ dA Φ
    B`` (``Φ = (jωI − A)⁻¹``); ``dσ̄ = Re(u₁ᴴ dT v₁)`` for a simple largest singular value.
    """
    w = np.array([omega])
    gzw, gzu, gyw, gyu = (m[0] for m in _blocks(aug, w))
    kj = _k_response(km, w)[0]
    left = gzu @ np.linalg.inv(np.eye(kj.shape[0]) - kj @ gyu)
    right = np.linalg.solve(np.eye(gyu.shape[0]) - gyu @ kj, gyw)
    u, s, vh = np.linalg.svd(gzw + left @ kj @ gyw)
    a = u[:, 0].conj() @ left
    b = right @ vh[0].conj()
    phi = np.linalg.inv(1j * omega * np.eye(km.A.shape[0]) - km.A)
    a_c = a @ km.C @ phi
    phi_b = phi @ (km.B @ b)
    grads = (np.outer(a_c, phi_b), np.outer(a_c, b), np.outer(a, phi_b), np.outer(a, b))
    return float(s[0]), np.concatenate([g.real.ravel() for g in grads])


def frequency_grid(aug: AugmentedPlant, k: ObserverController) -> np.ndarray:
    """Log grid (rad/s) from a tenth of the slowest to ten times the fastest closed-loop pole."""
    poles = np.abs(np.linalg.eigvals(weighted_loop(aug, k).A))
    poles = poles[poles > 0]
    low, high = (poles.min() / 10, poles.max() * 10) if poles.size else (1e-2, 1e2)
    return np.logspace(np.log10(low), np.log10(high), GRID_POINTS)


def vertex_cuts(
    index: int,
    aug: AugmentedPlant,
    km: KMatrices,
    grid: np.ndarray,
    cert: WeightedCertificate,
    level: float,
    scales: np.ndarray,
) -> list[Cut]:
    """The cuts of one vertex: its exact peak and every local maximum of ``σ̄`` on ``grid``
    within :data:`ACTIVE_FRACTION` of ``level``; slopes in the units of ``scales``."""
    sig = loop_sigma(aug, km, grid)
    padded = np.concatenate([[-np.inf], sig, [-np.inf]])
    local = (sig >= padded[:-2]) & (sig >= padded[2:]) & (sig >= (1 - ACTIVE_FRACTION) * level)
    omegas = list(grid[local])
    if np.isfinite(cert.peak_frequency):
        omegas.append(float(cert.peak_frequency))
    cuts = []
    for w in omegas:
        value, slope = sigma_gradient(aug, km, w)
        cuts.append(Cut(index, float(w), value, slope * scales))
    return cuts


def proximal_step(
    objective: Sequence[Cut], capped: Sequence[Cut], cap: float, rho: float
) -> tuple[np.ndarray, float]:
    """The convex step: ``min t + ‖Δ‖²/(2ρ)`` with ``σ + gᵀΔ <= t`` for the ``objective``
    cuts and ``σ + gᵀΔ <= cap`` for the ``capped`` ones (cvxpy + Clarabel). Returns ``Δ``
    and the model's value ``max(σ + gᵀΔ)`` over the objective cuts."""
    import cvxpy as cp

    root = float(np.sqrt(rho))  # Δ = √ρ x: the problem in x is well scaled
    g = np.array([c.slope for c in objective])
    s = np.array([c.sigma for c in objective])
    x, t = cp.Variable(g.shape[1]), cp.Variable()
    constraints = [s + (root * g) @ x <= t]
    if capped:
        g0 = np.array([c.slope for c in capped])
        s0 = np.array([c.sigma for c in capped])
        constraints.append(s0 + (root * g0) @ x <= cap)
    problem = cp.Problem(cp.Minimize(t + cp.sum_squares(x) / 2), constraints)
    try:
        problem.solve(solver=cp.CLARABEL, **QP_SETTINGS)
    except cp.error.SolverError as exc:
        raise SynthesisError(f"multi-model: the convex step failed ({exc})") from exc
    if x.value is None:
        raise SynthesisError(f"multi-model: the convex step failed ({problem.status})")
    d = root * np.asarray(x.value, dtype=float)
    return d, float(np.max(s + g @ d))


def certify_vertices(
    vertices: Sequence[WeightedPlant], controller: ObserverController
) -> tuple[WeightedCertificate, ...]:
    """:func:`~.weighted_design.certify_weighted` of ``controller`` at every vertex."""
    return tuple(certify_weighted(v.augmented, controller) for v in vertices)


def _worst(certs: Sequence[WeightedCertificate]) -> float:
    if not all(c.stable and c.converged for c in certs):
        return np.inf
    return max(c.gamma_verified for c in certs)


def _checked(vertices: Sequence[WeightedPlant], nominal_slack, max_iterations) -> None:
    if not vertices:
        raise InputError("`vertices`: give at least one weighted plant")
    sizes = {
        (
            v.augmented.A.shape,
            v.augmented.B1.shape,
            v.augmented.C1.shape,
            v.augmented.n_effort,
            v.augmented.nf,
            v.plant.ny,
        )
        for v in vertices
    }
    if len(sizes) != 1:
        raise InputError("`vertices` must share their structure (states and signal sizes)")
    number = isinstance(nominal_slack, (int, float)) and not isinstance(nominal_slack, bool)
    if nominal_slack is not None and not (
        number and np.isfinite(nominal_slack) and nominal_slack >= 0
    ):
        raise ParameterError(f"`nominal_slack` must be None or >= 0, got {nominal_slack!r}")
    if isinstance(max_iterations, bool) or not (
        isinstance(max_iterations, int) and max_iterations >= 0
    ):
        raise ParameterError(f"`max_iterations` must be an int >= 0, got {max_iterations!r}")


@dataclass
class _Iterate:
    """The accepted controller, its certificates and the proximal weight."""

    km: KMatrices
    certs: tuple[WeightedCertificate, ...]
    rho: float = 0.0
    rho_first: float = 0.0

    @property
    def worst(self) -> float:
        return _worst(self.certs)


def _model(augs, it: _Iterate, grids, scales, cap: float) -> tuple[list[Cut], list[Cut]]:
    """Objective cuts of every vertex and the cap cuts of vertex 0."""
    level = it.worst
    objective = [
        c
        for i, (aug, grid, cert) in enumerate(zip(augs, grids, it.certs, strict=True))
        for c in vertex_cuts(i, aug, it.km, grid, cert, level, scales)
    ]
    capped = []
    if np.isfinite(cap):
        capped = vertex_cuts(0, augs[0], it.km, grids[0], it.certs[0], cap, scales)
    return objective, capped


def _trial(
    vertices,
    it: _Iterate,
    delta: np.ndarray,
    scales: np.ndarray,
    nu: int,
) -> tuple[KMatrices, tuple[WeightedCertificate, ...] | None]:
    """The candidate controller and its certificates (``None`` when a loop is ill-posed)."""
    candidate = it.km.with_vector(it.km.vector() + scales * delta)
    try:
        return candidate, certify_vertices(vertices, observer_controller(candidate, nu))
    except (FdcontrolError, ArithmeticError, np.linalg.LinAlgError):
        return candidate, None


def _step(vertices, augs, it: _Iterate, grids, scales, cap: float, nu: int) -> tuple[bool, int]:
    """One iteration; returns (accepted, number of cuts), or raises StopIteration when the
    model predicts no decrease."""
    objective, capped = _model(augs, it, grids, scales, cap)
    if it.rho <= 0:
        it.rho = it.rho_first = FIRST_STEP / max(float(np.max(np.abs(c.slope))) for c in objective)
    delta, model = proximal_step(objective, capped, cap, it.rho)
    worst = it.worst
    predicted = worst - model
    if predicted < STATIONARY_RTOL * worst and it.rho >= it.rho_first:
        raise StopIteration  # stationary at the first step size, not a shrunken one
    if it.rho < MIN_PROXIMAL * it.rho_first:
        raise StopIteration
    candidate, certs = _trial(vertices, it, delta, scales, nu)
    new = _worst(certs) if certs is not None else np.inf
    ok = (
        certs is not None
        and new <= worst - ACCEPT_RATIO * predicted
        and certs[0].gamma_verified <= cap * (1 + 1e-9)
    )
    if ok and certs is not None:
        if worst - new >= 0.5 * predicted:
            it.rho *= 2.0
        it.km, it.certs = candidate, certs
    else:
        it.rho /= 4.0
    return ok, len(objective) + len(capped)


def vertex_designs(vertices: Sequence[WeightedPlant]) -> list[ObserverController | None]:
    """The nominal design (:func:`~.weighted_design.synthesize_weighted`) of every vertex,
    ``None`` where it fails."""
    out: list[ObserverController | None] = []
    for v in vertices:
        try:
            out.append(continuous(synthesize_weighted(v).controller, "a vertex design"))
        except SynthesisError:
            out.append(None)
    return out


def best_start(
    vertices: Sequence[WeightedPlant], starts: Sequence[ObserverController | None], cap: float
):
    """Of ``starts``, the one stable at every vertex with the smallest worst-vertex γ among
    those meeting the nominal ``cap`` (vertex 0), else the one nearest the cap (ties: the
    earlier): ``(index, (score, controller, certificates))``.

    Raises
    ------
    SynthesisError
        No start is stable at every vertex.
    """
    scored = [
        (i, r)
        for i, k in enumerate(starts)
        if k is not None and (r := _score(vertices, k, cap)) is not None
    ]
    if not scored:
        raise SynthesisError("multi-model: no start controller is stable at every vertex")
    return min(scored, key=lambda t: t[1][0])


def first_iterate(vertices: Sequence[WeightedPlant], start, cap: float):
    """The start of the iteration: the best of ``start`` (a controller or candidates), or,
    by default, of the vertices' own designs refined by :func:`blend_search` between the
    best one's vertex and the vertex that limits it. Returns ``(controller, certificates)``."""
    if start is not None:
        starts = [start] if isinstance(start, ObserverController) else list(start)
        _, (_, k, certs) = best_start(vertices, starts, cap)
        return k, certs
    i, best = best_start(vertices, vertex_designs(vertices), cap)
    j = int(np.argmax([c.gamma_verified for c in best[2]]))
    if j != i:
        found = blend_search(vertices, i, j, cap)
        if found is not None and found[0] < best[0]:
            best = found
    return best[1], best[2]


_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


def blended(a: WeightedPlant, b: WeightedPlant, s: float) -> WeightedPlant:
    """A design model between two vertices: every augmented matrix ``(1 − s) a + s b``
    (structure, weights and names of ``a``)."""
    ga, gb = a.augmented, b.augmented
    mats = {k: (1 - s) * getattr(ga, k) + s * getattr(gb, k) for k in _MATRICES}
    return dataclasses.replace(a, augmented=dataclasses.replace(ga, **mats))


def _score(vertices, k: ObserverController, cap: float):
    """``(cap violation, worst γ)`` of a start candidate (``None`` if unstable somewhere)."""
    try:
        certs = certify_vertices(vertices, k)
    except FdcontrolError:
        return None
    if not np.isfinite(_worst(certs)):
        return None
    return (max(certs[0].gamma_verified - cap, 0.0), _worst(certs)), k, certs


def blend_search(vertices: Sequence[WeightedPlant], i: int, j: int, cap: float):
    """Golden-section search of :data:`BLEND_STEPS` steps on ``s ∈ (0, 1)`` for the nominal
    design of :func:`blended` ``(vertices[i], vertices[j], s)`` with the best
    :func:`_score`; returns ``(score, controller, certificates)`` or ``None``."""

    def run(s: float):
        try:
            k = continuous(
                synthesize_weighted(blended(vertices[i], vertices[j], s)).controller,
                "a blended design",
            )
        except FdcontrolError:
            return None
        return _score(vertices, k, cap)

    ratio, lo, hi = (np.sqrt(5) - 1) / 2, 0.0, 1.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = run(a), run(b)
    best = [r for r in (fa, fb) if r is not None]
    for _ in range(BLEND_STEPS):
        if fb is None or (fa is not None and fa[0] < fb[0]):
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = run(a)
            best += [fa] if fa is not None else []
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = run(b)
            best += [fb] if fb is not None else []
    return min(best, key=lambda r: r[0]) if best else None


def synthesize_multimodel(
    vertices: Sequence[WeightedPlant],
    *,
    nominal_slack: float | None = None,
    start: ObserverController | Sequence[ObserverController] | None = None,
    max_iterations: int = 40,
) -> MultiModelDesign:
    """One controller for every weighted plant of ``vertices`` (vertex 0 the nominal one).

    Parameters
    ----------
    vertices
        Weighted plants of one structure (for example one plant family at several loads).
    nominal_slack
        ``β``: keep ``‖T_0‖∞ <= (1 + β) γ_0,opt`` (at least the start's value); ``None``
        minimises the worst case alone.
    start
        The first iterate, or candidates for it (:func:`best_start` picks one); default
        the vertices' own designs and a search between two of them (:func:`first_iterate`).
    max_iterations
        Iterations of the sequential convex method (accepted or not).

    Raises
    ------
    InputError
        No vertex, or vertices of different structure.
    ParameterError
        Bad ``nominal_slack`` or ``max_iterations``.
    SynthesisError
        The start is not stable at every vertex, or a convex step fails.
    """
    t0 = time.perf_counter()
    _checked(vertices, nominal_slack, max_iterations)
    augs = [v.augmented for v in vertices]
    gamma_opt = synthesize_weighted(vertices[0]).gamma_opt
    cap = np.inf if nominal_slack is None else (1 + nominal_slack) * gamma_opt
    k0, start_certs = first_iterate(vertices, start, cap)
    cap = max(cap, start_certs[0].gamma_verified) if np.isfinite(cap) else cap
    it = _Iterate(k_matrices(k0), start_certs)
    grids = [frequency_grid(a, k0) for a in augs]
    scales, nu = it.km.scales(), vertices[0].plant.nu
    history = []
    for i in range(max_iterations):
        try:
            accepted, cuts = _step(vertices, augs, it, grids, scales, cap, nu)
        except StopIteration:
            break
        history.append(
            IterationRecord(i, it.worst, it.certs[0].gamma_verified, it.rho, accepted, cuts)
        )
    return MultiModelDesign(
        observer_controller(it.km, nu),
        it.certs,
        start_certs,
        gamma_opt,
        cap,
        tuple(history),
        time.perf_counter() - t0,
    )
