"""The exact sampled-data H∞ norm by lifting: certified lower and upper bounds.

A sampled-data loop, lifted over one sample period ``h`` (Bamieh & Pearson, IEEE TAC 37(4),
1992; Chen & Francis, *Optimal Sampled-Data Control Systems*, 1995, ch. 10 and 13), is a
discrete system with a finite state ``ξ`` and infinite-dimensional input and output: the free
input ``w(τ)``, ``τ ∈ [0, h)``, in L2, and the continuous output ``z(τ)``. Here a period is
described by (:class:`LiftedPeriod`) a finite input ``v`` (held inputs, scaled so that
``|v|`` is their L2 norm over the period), ``ζ = [ξ; v]``, and

    ẋ = A x + F ζ + Bw w,  x(0) = [I 0] ξ,     z = Cz x + Gz ζ + Dzw w,
    ξ⁺ = [x(h); K ζ],                          o = E ζ (finite output, L2-scaled),

where ``x`` is the continuous plant state (the first ``n`` entries of ``ξ``).

For ``γ`` above the norm of the one-period operator ``D̂ : w ↦ z`` (``ζ = 0``), the
worst ``w`` of a period is eliminated in closed form: the discrete bounded-real inequality
of the lifted system, maximised over the ``w`` that reach a given ``x(h)``, is that of the
finite-dimensional system

    A_eq = [Φ + N W₂ᵀ]_ξ,  B_eq = [[Φ + N W₂ᵀ]_v, γ N W₁^½],  C_eq = [L_ξ; E_ξ],
    D_eq = [[L_v, 0], [E_v, 0]],   Lᵀ L = W₃,

with ``Φ ζ`` the state update without ``w``, ``N`` the embedding of ``x`` in ``ξ``,
``W₁ = B̂ R₀⁻¹ B̂*``, ``W₂ᵀ = B̂ R₀⁻¹ D̂* Ĉ``, ``W₃ = Ĉ* (I + D̂ R₀⁻¹ D̂*) Ĉ``,
``R₀ = γ² − D̂* D̂`` (``B̂ w = x(h)`` from ``w``, ``Ĉ ζ = z`` from ``ζ``). So the lifted system
is stable with norm ``< γ`` exactly when ``A_eq`` is Schur and ``‖G_eq‖∞ < γ``. ``W₁``, ``W₂``,
``W₃`` are read off the exponential of the Hamiltonian of the period's two-point boundary
value problem (:func:`gramians`); bisection on ``γ`` with this test gives ``[lower, upper]``:
``upper`` passed the test, ``lower`` failed it. The test is exact in exact arithmetic; in
floating point its decision is as accurate as the discrete norm of ``G_eq`` (relative
``1e-9``), far inside the bisection's tolerance.

The condition ``γ > ‖D̂‖`` is checked with the rigorous bound
``‖D̂‖ ≤ σ̄(Dzw) + ‖Cz‖ ‖Bw‖_F (h / √2) e^{‖A‖ h}`` (the Hilbert–Schmidt norm of the
Volterra part); no ``γ`` below it is tested, so when the norm lies under that bound the
interval reaches only down to what the bound allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fdcontrol.analysis.discrete_norms import dhinf_peak, spectral_radius
from fdcontrol.errors import NumericalError

#: Bisection stops when ``upper - lower <= RTOL · upper`` by default.
RTOL = 1e-6
#: Most bisection and bracketing steps.
MAX_STEPS = 200


@dataclass(frozen=True)
class LiftedPeriod:
    """One sample period of a sampled-data system (module docstring), ``h`` seconds.

    Shapes: ``n`` plant states, ``nxi >= n`` lifted states (plant first), ``nv`` finite
    inputs, ``nw`` free inputs, ``nz`` continuous outputs, ``no`` finite outputs;
    ``ζ = [ξ; v]`` has ``nzeta = nxi + nv`` entries. ``K`` is the update of the lifted
    states after the plant's (``nxi - n`` rows)."""

    h: float
    A: np.ndarray  # n x n
    F: np.ndarray  # n x nzeta
    Bw: np.ndarray  # n x nw
    Cz: np.ndarray  # nz x n
    Gz: np.ndarray  # nz x nzeta
    Dzw: np.ndarray  # nz x nw
    K: np.ndarray  # (nxi - n) x nzeta
    E: np.ndarray  # no x nzeta
    nxi: int

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def nzeta(self) -> int:
        return self.F.shape[1]

    def augmented(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(Ā, B̄, C̄, S₀)`` of the period's state ``s = [x; ζ]`` (``ζ`` constant):
        ``ṡ = Ā s + B̄ w``, ``z = C̄ s + Dzw w``, ``s(0) = S₀ ζ``."""
        n, m = self.n, self.nzeta
        a_bar = np.block([[self.A, self.F], [np.zeros((m, n)), np.zeros((m, m))]])
        b_bar = np.vstack([self.Bw, np.zeros((m, self.Bw.shape[1]))])
        c_bar = np.hstack([self.Cz, self.Gz])
        s0 = np.vstack([np.hstack([np.eye(n), np.zeros((n, m - n))]), np.eye(m)])
        return a_bar, b_bar, c_bar, s0

    def free_update(self) -> np.ndarray:
        """``Φ``: ``ξ⁺ = Φ ζ`` when ``w = 0`` (``nxi x nzeta``)."""
        a_bar, _, _, s0 = self.augmented()
        x_h = (scipy.linalg.expm(a_bar * self.h) @ s0)[: self.n]
        return np.vstack([x_h, self.K])


def gramians(period: LiftedPeriod, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(W₁, W₂ᵀ, W₃)`` of the module docstring at ``γ`` (needs ``γ > ‖D̂‖``).

    With ``R = γ² − Dzwᵀ Dzw`` the worst ``w = R⁻¹ (Dzwᵀ C̄ s + B̄ᵀ λ)`` of a period solves the
    Hamiltonian system ``[ṡ; λ̇] = H [s; λ]`` with ``s(0) = S₀ ζ``, ``λ(h) = [a; 0]``; then
    ``W₂ᵀ ζ + W₁ a = x(h) − x_free(h)`` and ``W₃ ζ + W₂ a = S₀ᵀ (λ(0) − e^{Āᵀ h} [a; 0])``.
    """
    a_bar, b_bar, c_bar, s0 = period.augmented()
    ns, n, nw = a_bar.shape[0], period.n, b_bar.shape[1]
    d = period.Dzw
    r_inv = np.linalg.inv(gamma**2 * np.eye(nw) - d.T @ d) if nw else np.zeros((0, 0))
    a_g = a_bar + b_bar @ r_inv @ d.T @ c_bar
    q = c_bar.T @ (np.eye(d.shape[0]) + d @ r_inv @ d.T) @ c_bar
    ham = np.block([[a_g, b_bar @ r_inv @ b_bar.T], [-q, -a_g.T]])
    e = scipy.linalg.expm(ham * period.h)
    e11, e12, e21, e22 = e[:ns, :ns], e[:ns, ns:], e[ns:, :ns], e[ns:, ns:]
    pa = np.vstack([np.eye(n), np.zeros((ns - n, n))])
    lam_zeta = -np.linalg.solve(e22, e21 @ s0)  # λ(0) per unit ζ ...
    lam_a = np.linalg.solve(e22, pa)  # ... and per unit a
    free = scipy.linalg.expm(a_bar * period.h)
    w2t = (e11 @ s0 + e12 @ lam_zeta - free @ s0)[:n]
    w1 = (e12 @ lam_a)[:n]
    w3 = s0.T @ lam_zeta
    w2 = s0.T @ (lam_a - free.T @ pa)
    scale = max(1.0, np.abs(w1).max(initial=0.0), np.abs(w3).max(initial=0.0))
    mismatch = max(np.abs(w2 - w2t.T).max(initial=0.0), np.abs(w1 - w1.T).max(initial=0.0),
                   np.abs(w3 - w3.T).max(initial=0.0))  # fmt: skip
    if not np.isfinite(mismatch) or mismatch > 1e-6 * scale:
        raise NumericalError(
            f"sampled-data lifting at γ = {gamma:.6g}: the two-point boundary value problem "
            f"is ill-conditioned (symmetry residual {mismatch:.2e})"
        )
    return 0.5 * (w1 + w1.T), 0.5 * (w2t + w2.T), 0.5 * (w3 + w3.T)


def _psd_root(m: np.ndarray) -> np.ndarray:
    """``L`` with ``Lᵀ L = m`` for a symmetric positive semidefinite ``m`` (rows of zero
    eigenvalues dropped)."""
    vals, vecs = np.linalg.eigh(m)
    keep = vals > 1e-14 * max(vals.max(initial=0.0), 1e-300)
    return (np.sqrt(vals[keep])[:, None]) * vecs[:, keep].T


def equivalent_system(period: LiftedPeriod, gamma: float) -> tuple[np.ndarray, ...]:
    """``(A_eq, B_eq, C_eq, D_eq)`` at ``γ``: stable with norm ``< γ`` iff the lifted
    system is (for ``γ`` above ``‖D̂‖``)."""
    w1, w2t, w3 = gramians(period, gamma)
    nxi, n = period.nxi, period.n
    emb = np.vstack([np.eye(n), np.zeros((nxi - n, n))])
    update = period.free_update() + emb @ w2t
    root_w1 = _psd_root(w1).T  # n x r, root_w1 root_w1ᵀ = W1
    lmat = _psd_root(w3)
    a_eq = update[:, :nxi]
    b_eq = np.hstack([update[:, nxi:], gamma * emb @ root_w1])
    c_eq = np.vstack([lmat[:, :nxi], period.E[:, :nxi]])
    d_v = np.vstack([lmat[:, nxi:], period.E[:, nxi:]])
    d_eq = np.hstack([d_v, np.zeros((d_v.shape[0], root_w1.shape[1]))])
    return a_eq, b_eq, c_eq, d_eq


def operator_below(period: LiftedPeriod, gamma: float, *, max_steps: int = 100_000) -> bool:
    """``True`` when ``γ > ‖D̂‖`` is proved: ``γ > σ̄(Dzw)`` and the plant's Hamiltonian flow
    ``Φ(τ) = e^{H τ}`` keeps ``Φ₂₂(τ)`` invertible for every ``τ ∈ [0, h]`` (no conjugate
    point: ``γ`` is a singular value of the operator over ``[0, τ]`` exactly when
    ``Φ₂₂(τ)`` is singular, and that norm grows with ``τ`` from ``σ̄(Dzw)``).

    The interval is covered by steps ``δ`` on which invertibility follows from
    ``Φ₂₂(τ + s) = Φ₂₂(τ) (I + Π E₁₂(s) + E₂₂(s) − I)``, ``Π = Φ₂₂(τ)⁻¹ Φ₂₁(τ)``,
    ``‖E₁₂(s)‖, ‖E₂₂(s) − I‖ <= e^{‖H‖ s} − 1``: ``δ`` keeps ``(1 + ‖Π‖)(e^{‖H‖ δ} − 1)``
    at ``1/2`` (in coordinates that balance ``H``'s off-diagonal blocks). ``False`` when
    that cannot be shown within ``max_steps`` steps (then ``γ`` may or may not exceed
    ``‖D̂‖``)."""
    n, nw, d = period.n, period.Bw.shape[1], period.Dzw
    if nw == 0:
        return True
    if d.size and gamma <= np.linalg.norm(d, 2):
        return False
    r_inv = np.linalg.inv(gamma**2 * np.eye(nw) - d.T @ d)
    a_g = period.A + period.Bw @ r_inv @ d.T @ period.Cz
    q = period.Cz.T @ (np.eye(d.shape[0]) + d @ r_inv @ d.T) @ period.Cz
    g = period.Bw @ r_inv @ period.Bw.T
    # p -> p / κ balances the off-diagonal blocks; it leaves Φ₂₂ unchanged (a similarity by
    # diag(I, κ I)) and shrinks ‖H‖, so the steps are longer
    norms = np.linalg.norm(g, 2), np.linalg.norm(q, 2)
    kappa = np.sqrt(norms[1] / norms[0]) if min(norms) > 0 else 1.0
    ham = np.block([[a_g, kappa * g], [-q / kappa, -a_g.T]])
    size = np.linalg.norm(ham, 2)
    if size == 0.0:
        return True
    tau, phi = 0.0, np.eye(2 * n)
    for _ in range(max_steps):
        if tau >= period.h:
            return True
        try:
            pi = np.linalg.solve(phi[n:, n:], phi[n:, :n])
        except np.linalg.LinAlgError:
            return False
        step = np.log1p(0.5 / (1.0 + np.linalg.norm(pi, 2))) / size
        step = min(step, period.h - tau)
        if not np.isfinite(step) or step <= 1e-15 * period.h:
            return False
        phi = phi @ scipy.linalg.expm(ham * step)
        tau += step
    return False


class _Test:
    """The test of :func:`below` with its outcome ``"pass"``, ``"fail"`` (norm ``>= γ``,
    proved) or ``"unknown"`` (``γ > ‖D̂‖`` could not be shown); remembers the smallest ``γ``
    for which ``γ > ‖D̂‖`` was shown and the largest for which it was not (the condition
    is monotone in ``γ``)."""

    def __init__(self, period: LiftedPeriod) -> None:
        self.period = period
        self.shown, self.not_shown = np.inf, 0.0
        self.count = 0

    def __call__(self, gamma: float) -> tuple[str, float]:
        self.count += 1
        if self.count > MAX_STEPS or not np.isfinite(gamma):
            raise NumericalError(f"sampled-data norm: no bracket after {self.count - 1} tests")
        if gamma < self.shown:
            if gamma <= self.not_shown or not operator_below(self.period, gamma):
                self.not_shown = max(self.not_shown, gamma)
                return "unknown", float("nan")
            self.shown = gamma
        ok, frequency = below(self.period, gamma)
        return ("pass" if ok else "fail"), frequency


def below(period: LiftedPeriod, gamma: float) -> tuple[bool, float]:
    """``(passes, frequency)`` for ``γ > ‖D̂‖`` (:func:`operator_below`): ``True`` when the
    lifted system is stable with norm ``< γ``; ``frequency`` (rad/s) is the equivalent
    system's peak."""
    a, b, c, d = equivalent_system(period, gamma)
    if spectral_radius(a) >= 1.0:
        return False, float("nan")
    peak = dhinf_peak(a, b, c, d, dt=period.h)
    return bool(peak.norm < gamma), float(peak.frequency)


@dataclass(frozen=True)
class NormBounds:
    """``lower <= ‖lifted system‖ <= upper``; ``lower`` is 0 when no ``γ`` could be shown
    to lie below the norm (the norm is then within the search's last ``γ`` of
    :func:`operator_below`'s reach)."""

    lower: float
    upper: float
    frequency: float
    steps: int


def lifted_norm_bounds(period: LiftedPeriod, guess: float, *, rtol: float = RTOL) -> NormBounds:
    """Bisection of the test from ``guess`` (any positive estimate of the norm) until
    ``upper − lower <= rtol · upper``; the lifted state update must be Schur."""
    test = _Test(period)
    hi = max(guess, 1e-300) * 1.01
    outcome, frequency = test(hi)
    while outcome != "pass":
        hi *= 2.0
        outcome, frequency = test(hi)
    lower, lo = 0.0, min(guess * 0.99, hi / 1.01)
    while True:
        if lo < 1e-12 * hi:
            return NormBounds(0.0, hi, frequency, test.count)
        outcome, f = test(lo)
        if outcome == "fail":
            lower = lo
            break
        if outcome == "unknown":
            break
        hi, frequency, lo = lo, f, lo / 2.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        outcome, f = test(mid)
        if outcome == "pass":
            hi, frequency = mid, f
        else:
            lo = mid
            if outcome == "fail":
                lower = mid
    return NormBounds(lower, hi, frequency, test.count)
