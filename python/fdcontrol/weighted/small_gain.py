"""Small-gain segment synthesis: one controller for a segment of weighted plants (robust H∞).

Given weighted plants (:mod:`~fdcontrol.weighted.plant`) that lie on one segment, i.e. whose
augmented matrices ``M = [[A, B1, B2], [C1, D11, D12], [C2, D21, D22]]`` are
``M(θ) = M_c + θ ΔM`` for vertex values ``θ ∈ [−1, 1]`` (the railway body mass: every
matrix is affine in ``1/m_b``), :func:`synthesize_small_gain` designs one controller whose
weighted loop has ``‖·‖∞ < γ`` for *every* ``θ`` in the segment, vertices and all points
between them.

The convex relaxation (documented, conservative): write ``ΔM = L R`` (rank ``r``, from an
SVD), so that the family is the LFT ``q = R [x; w; v]``, ``p = θ q``, ``[ẋ; ζ; y] = M_c [x;
w; v] + L p`` with ``|θ| <= 1``. By the small-gain theorem with a constant scaling ``α > 0``
(which commutes with ``θ I_r``), a controller with

.. math::  \\| \\mathrm{diag}(I_r, I/γ)\\, \\mathcal{F}_α \\|_∞ < 1, \\qquad
    \\mathcal{F}_α: [p/α; w] \\mapsto [α q; ζ],

stabilises every member and keeps its weighted norm below γ. For fixed ``α`` and ``γ`` this
is a standard H∞ problem (one Riccati level test, equivalently one LMI in the common
Lyapunov variables of Lemma 3.1), so γ is bisected for each α and α is chosen by a
golden-section search on ``log α``. With one vertex (``ΔM = 0``) nothing is added and the
design is :func:`~fdcontrol.weighted.design.synthesize_weighted`'s.
The certificate is computed independently at every vertex given
(:func:`~fdcontrol.weighted.design.certify_weighted`).

When to use it rather than :func:`fdcontrol.weighted.multimodel.synthesize_multimodel`: when
the bound must hold for every member of the segment, also between the vertices and for a
parameter varying in time. It is conservative (a real parameter bounded as a complex one):
on the railway its bound is above the nominal design's worst case on the load grid.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import InputError, SynthesisError
from fdcontrol.runtime.observer import ObserverController, continuous
from fdcontrol.synthesis import riccati
from fdcontrol.synthesis.delivery import with_free_gains
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.transforms import LoopShift
from fdcontrol.weighted.design import (
    WeightedCertificate,
    _checked_generalized,
    certify_weighted,
)
from fdcontrol.weighted.plant import AugmentedPlant, WeightedPlant

#: Relative rank tolerance of the factorisation ``ΔM = L R`` and of the segment test.
SEGMENT_RTOL = 1e-9
#: Relative tolerance of the γ bisection and the golden-section search on ``log α``.
GAMMA_RTOL = 1e-3
ALPHA_STEPS = 12
#: Back-off of the delivered controller from the best level found (the nominal path's
#: first back-off).
BACKOFF = 1e-3


@dataclass(frozen=True)
class Segment:
    """The family ``M(θ) = M_c + θ L R``: centre plant, factors, and each vertex's ``θ``."""

    centre: AugmentedPlant
    left: np.ndarray
    right: np.ndarray
    thetas: tuple[float, ...]


@dataclass(frozen=True)
class SmallGainDesign:
    """Result of :func:`synthesize_small_gain`.

    ``gamma`` bounds the weighted norm over the whole segment (small-gain certificate of the
    design), ``alpha`` is the scaling used, ``vertex_certificates`` the independent
    certificate of the loop at each vertex given, ``rank`` the number of uncertainty
    channels, ``seconds`` the total time.
    """

    controller: ObserverController
    gamma: float
    alpha: float
    rank: int
    vertex_certificates: tuple[WeightedCertificate, ...]
    seconds: float

    @property
    def worst_vertex_gamma(self) -> float:
        """Largest certified weighted norm over the vertices."""
        return max(c.gamma_verified for c in self.vertex_certificates)


_BLOCKS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


def _stack(g: AugmentedPlant) -> np.ndarray:
    top = np.hstack([g.A, g.B1, g.B2])
    mid = np.hstack([g.C1, g.D11, g.D12])
    low = np.hstack([g.C2, g.D21, g.D22])
    return np.vstack([top, mid, low])


def segment(vertices: Sequence[WeightedPlant]) -> Segment:
    """The segment through ``vertices`` (the two farthest apart are its ends).

    Raises
    ------
    InputError
        No vertex, vertices of different structure, or vertices not on one segment.
    """
    if not vertices:
        raise InputError("`vertices`: give at least one weighted plant")
    augs = [v.augmented for v in vertices]
    shapes = {_stack(a).shape for a in augs}
    if len(shapes) != 1 or len({(a.nd, a.nv, a.nf, a.nz, a.n_effort, a.ne) for a in augs}) != 1:
        raise InputError("`vertices` must share their structure (sizes of every signal)")
    ms = [_stack(a) for a in augs]
    dist = [[np.linalg.norm(x - y) for y in ms] for x in ms]
    i, j = np.unravel_index(int(np.argmax(dist)), (len(ms), len(ms)))
    centre, half = (ms[i] + ms[j]) / 2, (ms[j] - ms[i]) / 2
    scale = max(1.0, float(np.linalg.norm(centre)))
    thetas = []
    for k, m in enumerate(ms):
        h2 = float(np.sum(half * half))
        theta = float(np.sum((m - centre) * half) / h2) if h2 > 0 else 0.0
        if np.linalg.norm(m - centre - theta * half) > SEGMENT_RTOL * scale:
            raise InputError(f"vertex {k} is not on the segment through vertices {i} and {j}")
        thetas.append(theta)
    u, s, vt = np.linalg.svd(half, full_matrices=False)
    keep = s > SEGMENT_RTOL * (s[0] if s.size and s[0] > 0 else 1.0)
    left, right = u[:, keep] * np.sqrt(s[keep]), np.sqrt(s[keep])[:, None] * vt[keep]
    return Segment(_with_matrix(augs[0], centre), left, right, tuple(thetas))


def _with_matrix(like: AugmentedPlant, m: np.ndarray) -> AugmentedPlant:
    """``like`` with its nine blocks taken from the stacked matrix ``m``."""
    n, m1, m2 = like.A.shape[0], like.B1.shape[1], like.B2.shape[1]
    p1 = like.C1.shape[0]
    r, c = (0, n, n + p1, m.shape[0]), (0, n, n + m1, n + m1 + m2)

    def block(i: int, j: int) -> np.ndarray:
        return m[r[i] : r[i + 1], c[j] : c[j + 1]]

    return dataclasses.replace(
        like,
        A=block(0, 0),
        B1=block(0, 1),
        B2=block(0, 2),
        C1=block(1, 0),
        C2=block(2, 0),
        D11=block(1, 1),
        D12=block(1, 2),
        D21=block(2, 1),
        D22=block(2, 2),
    )


def scaled_problem(seg: Segment, gamma: float, alpha: float) -> Problem:
    """The loop-shifted standard plant of ``[p/α; w] → [γ α q; ζ]`` (see the module)."""
    g = _checked_generalized(seg.centre)
    n, m1 = g.A.shape[0], g.B1.shape[1]
    p1 = g.C1.shape[0]
    lx, lz, ly = seg.left[:n], seg.left[n : n + p1], seg.left[n + p1 :]
    rx, rw, rv = seg.right[:, :n], seg.right[:, n : n + m1], seg.right[:, n + m1 :]
    k = seg.left.shape[1]
    ga = gamma * alpha
    return Problem(
        A=g.A,
        B1=np.hstack([lx / alpha, g.B1]),
        B2=g.B2,
        C1=np.vstack([ga * rx, g.C1]),
        C2=g.C2,
        D11=np.block([[np.zeros((k, k)), ga * rw], [lz / alpha, g.D11]]),
        D12=np.vstack([ga * rv, g.D12]),
        D21=np.hstack([ly / alpha, g.D21]),
        D22=g.D22,
        inputs=(("p", k), *g.inputs),
        outputs=(("q", k), *g.outputs),
        nu=g.nu,
    )


def _feasible(seg: Segment, gamma: float, alpha: float) -> bool:
    """One Riccati level test of :func:`scaled_problem` at ``γ``."""
    norm = riccati.normalize(scaled_problem(seg, gamma, alpha))
    return riccati.level_test(norm.plant, gamma).feasible


def best_gamma(seg: Segment, alpha: float, lower: float, gamma_max: float) -> float:
    """Smallest γ (relative :data:`GAMMA_RTOL`) feasible at scaling ``alpha``, searched
    above ``lower`` (a level known infeasible or the nominal optimum): doubling, then
    bisection. ``inf`` when none is feasible up to ``gamma_max``."""
    upper = 2.0 * lower
    while not _feasible(seg, upper, alpha):
        lower, upper = upper, 2.0 * upper
        if upper > gamma_max:
            return math.inf
    while upper - lower > GAMMA_RTOL * upper:
        mid = math.sqrt(lower * upper)
        if _feasible(seg, mid, alpha):
            upper = mid
        else:
            lower = mid
    return upper


def best_alpha(seg: Segment, lower: float, gamma_max: float) -> tuple[float, float]:
    """``(α, γ)`` minimising :func:`best_gamma` over ``α``: a grid on ``[1e-4, 1e4]``, then a
    golden-section search on ``log α`` between the best grid point's neighbours."""
    grid = np.logspace(-4, 4, 9)
    values = [best_gamma(seg, a, lower, gamma_max) for a in grid]
    k = int(np.argmin(values))
    if not math.isfinite(values[k]):
        raise SynthesisError(
            f"multi-model: no scaling α in [1e-4, 1e4] gives a level below {gamma_max:.4g}"
        )
    lo, hi = math.log(grid[max(k - 1, 0)]), math.log(grid[min(k + 1, len(grid) - 1)])
    ratio = (math.sqrt(5) - 1) / 2
    f = lambda x: best_gamma(seg, math.exp(x), lower, gamma_max)  # noqa: E731
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = f(a), f(b)
    for _ in range(ALPHA_STEPS):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = f(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = f(b)
    return min(
        (float(grid[k]), values[k]), (math.exp(a), fa), (math.exp(b), fb), key=lambda t: t[1]
    )


def synthesize_small_gain(
    vertices: Sequence[WeightedPlant], *, gamma_max: float = 1e6, require_certified: bool = True
) -> SmallGainDesign:
    """One controller for every weighted plant of ``vertices`` and the segment between them.

    Raises
    ------
    InputError
        The vertices are not on one segment (see :func:`segment`).
    SynthesisError
        No scaling gives a finite γ below ``gamma_max``, or (with ``require_certified``) the
        independent certificate fails at a vertex.
    """
    t0 = time.perf_counter()
    seg = segment(vertices)
    nu = vertices[0].plant.nu
    nominal = riccati.gamma_iteration(riccati.normalize(_checked_generalized(seg.centre)).plant)
    if seg.left.shape[1] == 0:
        alpha, gamma = 1.0, nominal.upper
    else:
        alpha, gamma = best_alpha(seg, nominal.upper * (1 - 1e-6), gamma_max)
    target = (1 + BACKOFF) * gamma
    norm = riccati.normalize(scaled_problem(seg, target, alpha))
    level = riccati.level_test(norm.plant, target)
    io = riccati.to_io_controller(riccati.central_controller(norm.plant, level), norm, nu)
    shifted = LoopShift.of(seg.centre).back(io)
    gains = with_free_gains(shifted, np.zeros((io.n, nu)), np.zeros((seg.centre.nf, nu)))
    controller = continuous(gains, "a small-gain design")
    certificates = tuple(certify_weighted(v.augmented, controller) for v in vertices)
    if require_certified and not all(c.within(target) for c in certificates):
        worst = max(c.gamma_verified for c in certificates)
        raise SynthesisError(
            f"small-gain design not certified at every vertex: worst ‖loop‖∞ = {worst:.6g} "
            f"against γ = {target:.6g}"
        )
    return SmallGainDesign(
        controller, target, alpha, seg.left.shape[1], certificates, time.perf_counter() - t0
    )
