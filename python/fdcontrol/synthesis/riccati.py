"""Riccati (γ-iteration) synthesis of the integrated problem T_inf (9), for regular plants.

The controller (4) maps ``y`` to ``[u; r]``; with ``e = r - f`` the integrated problem is a
standard H∞ output-feedback problem with exogenous input ``w = [d; f]``, regulated output
``[z; e]``, control input ``[u; r]`` and measurement ``y``:

* ``B1 = [Bd Bf]``, ``B2 = [B 0]``, ``C1 = [Cz; 0]``, ``C2 = C``,
* ``D11 = [[Dzd, 0], [0, -I]]``, ``D12 = [[Dz, 0], [0, I]]``, ``D21 = [Dd Df]``, ``D22 = 0``.

``D22 = [D 0]`` is zero because the input is a :class:`~fdcontrol.synthesis.problem.Problem`
after the loop shift (:class:`~fdcontrol.synthesis.transforms.LoopShift`), exactly what the LMI
path takes: for ``D != 0`` the caller designs for the loop-shifted measurement ``y₀ = y - D u``
and maps the controller back. The loop shift does not change T_inf, so γ is the same. Any
partitioned problem with ``D22 = 0`` works (a weighted plant too): the controls ``v`` are the
problem's ``B2`` columns, the first ``nu`` of them ``u``.

The problem is *regular* (:func:`is_regular`) when ``D12`` has full column rank (``Dz`` does),
``D21`` full row rank (``[Dd Df]`` does), neither ``[A - jωI, B2; C1, D12]`` loses column rank
nor ``[A - jωI, B1; C2, D21]`` row rank on the imaginary axis, ``(A, B)`` is stabilisable and
``(C, A)`` detectable. The paper's own plant is *not* regular: its ``Dd = 0``, so ``D21 = [0 Df]``
has rank ``nf < ny``; it needs the LMI path (or sensor noise in ``Dd``).

The steps, each a function:

1. :meth:`~fdcontrol.synthesis.problem.Problem.from_plant`: the matrices above.
2. :func:`normalize`: a diagonal (power-of-two) balancing of the states, then unitary
   rotations of ``w`` and ``[z; e]`` and non-singular changes of ``[u; r]`` and ``y`` with
   ``D12 → [0; I]`` and ``D21 → [0 I]`` (SVDs). None changes the H∞ norm of the closed loop.
3. :func:`level_test`: is γ achievable? The four conditions of Zhou, Doyle & Glover, *Robust
   and Optimal Control* (1996), Theorem 17.1 (Glover & Doyle 1988), for ``D11 != 0``:
   (i) ``γ > max(σ̄[D1111 D1112], σ̄[D1111ᵀ D1121ᵀ])``; (ii) the Hamiltonian ``H∞`` has no
   imaginary-axis eigenvalue and a stabilising ``X∞ = Ric(H∞) >= 0``; (iii) likewise
   ``Y∞ = Ric(J∞) >= 0``; (iv) ``ρ(X∞ Y∞) < γ²``.
4. :func:`gamma_iteration`: a bracket (expanding by 4x) then bisection on (i)-(iv) to a
   relative tolerance.
5. :func:`central_controller`: the central controller of Theorem 17.1 at
   ``γ = (1 + backoff) γ_opt``, mapped back through the normalisations of step 2.

:func:`solve_riccati` runs them all and returns a :class:`RiccatiSolution` whose ``controller``
is a controller from ``y`` to ``[u; r]`` with zero free gains, as the LMI path also produces.

Why the back-off: at ``γ_opt`` one of (ii)-(iv) is active. When (iv) is, ``I - γ⁻² Y∞ X∞`` is
singular and ``Z∞ = (I - γ⁻² Y∞ X∞)⁻¹`` in the controller blows up; when (ii) or (iii) is, the
Hamiltonian's stable and unstable eigenvalues meet on the imaginary axis and ``X∞`` (``Y∞``) is
unbounded or ill-determined. Either way the controller formed *at* the bisection's γ would have
huge gains and fast poles, computed with few correct digits. A back-off of 0.1 % (MATLAB's
``hinfsyn`` likewise forms its controller slightly above the optimum) keeps all of these well
conditioned at a cost of at most 0.1 % in the achieved norm. SLICOT's SB10AD (python-control
``hinfsyn``) forms its controller at its γ estimate itself: on a random n = 10 plant of
``tests/test_riccati.py`` that controller has entries of 1e13 and an unstable closed loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fdcontrol.errors import ParameterError, SynthesisError
from fdcontrol.runtime.controller import Controller, io_controller
from fdcontrol.synthesis.problem import Problem
from fdcontrol.systems.plant import Plant

#: Numerical rank: ``D12`` (``D21``) has full column (row) rank when, after scaling each
#: nonzero column (row) to unit 2-norm (a change of units of ``u``/``r`` (``y``), which does not
#: change the problem), its smallest singular value exceeds ``RANK_TOL`` times its largest.
#: The same relative test decides rank loss of the imaginary-axis pencils.
RANK_TOL = 1e-8

#: A zero ``λ`` of a pencil counts as on the imaginary axis when ``|Re λ| <= AXIS_TOL·s``,
#: ``s = max(1, ‖A‖₂)`` (the plant's convention for stabilisability, in 1/s).
AXIS_TOL = 1e-8

#: A Hamiltonian eigenvalue counts as imaginary when ``|Re λ| <= HAMILTONIAN_TOL·max|λ|``.
#: (A pair meeting on the axis at ``γ*`` moves off it like ``sqrt(γ - γ*)``, so this decides γ
#: to about ``HAMILTONIAN_TOL²`` relative.) ``U11`` of the stable subspace must have a
#: reciprocal condition number above ``HAMILTONIAN_TOL`` (else ``X`` is unbounded: not in
#: dom(Ric)), and ``X = U21 U11⁻¹`` must be symmetric to ``SYMMETRY_TOL`` relative (a wrongly
#: split subspace is not Lagrangian, so its ``X`` is not symmetric).
HAMILTONIAN_TOL = 1e-9
SYMMETRY_TOL = 1e-6

#: ``X >= 0`` when its smallest eigenvalue is at least ``-PSD_TOL·‖X‖₂``.
PSD_TOL = 1e-8

#: The bracket search gives up above ``GAMMA_MAX·max(1, γ_D)``: there ``R`` holds ``γ²`` next to
#: O(1) entries, so the level test no longer means anything in double precision. (Typical cause:
#: many unstable modes per input, where ``X∞`` has a condition number beyond ``1e10`` at every
#: γ: a random n = 60 plant with 30 unstable modes and 2 inputs.)
GAMMA_MAX = 1e12


@dataclass(frozen=True)
class Normalized:
    """A plant with ``D12 = [0; I]`` and ``D21 = [0 I]``, and the maps back to the original.

    With ``x = T x̃`` (``T = diag(t)``), ``w = theta_w w̃``, ``z̃ = theta_z [z; e]``,
    ``v = r_v ṽ`` and ``ỹ = r_y_inv y``, the normalised plant is ``plant``; a controller
    ``ṽ = K̃ ỹ`` of it is ``v = r_v K̃ r_y_inv y`` for the original (states aside, which only
    change the controller's realisation). ``theta_w`` and ``theta_z`` are orthogonal.
    """

    plant: Problem
    t: np.ndarray
    theta_w: np.ndarray
    theta_z: np.ndarray
    r_v: np.ndarray
    r_y_inv: np.ndarray


@dataclass(frozen=True)
class LevelTest:
    """Outcome of :func:`level_test` at one γ.

    ``reason`` names the first failing condition (empty when feasible). ``X`` and ``Y`` are the
    stabilising Riccati solutions in the normalised coordinates (``None`` when not computed),
    ``rho_ratio`` is ``ρ(X∞ Y∞)/γ²`` (``nan`` when not computed).
    """

    gamma: float
    feasible: bool
    reason: str
    X: np.ndarray | None = None
    Y: np.ndarray | None = None
    rho_ratio: float = float("nan")

    def solutions(self) -> tuple[np.ndarray, np.ndarray]:
        """``(X, Y)`` of a feasible level; a :class:`SynthesisError` with the reason else."""
        if not self.feasible or self.X is None or self.Y is None:
            raise SynthesisError(f"γ = {self.gamma:.6g} is not achievable: {self.reason}")
        return self.X, self.Y


@dataclass(frozen=True)
class RiccatiDiagnostics:
    """How :func:`solve_riccati` got its answer.

    Attributes
    ----------
    iterations
        Level tests (each two Hamiltonian Schur decompositions) in the γ-iteration, bracket
        included (0 when γ was given).
    gamma_lower
        Largest γ found infeasible (the bisection's lower end; ``γ_D`` of condition (i) when
        nothing below the bracket's first point was tested; ``nan`` when γ was given).
    lower_reason
        Why ``gamma_lower`` failed: which of conditions (i)-(iv) is active at the optimum.
    gamma_d
        ``max(σ̄[D1111 D1112], σ̄[D1111ᵀ D1121ᵀ])``, the bound of condition (i).
    rho_ratio
        ``ρ(X∞ Y∞)/γ²`` at the γ of the controller (< 1).
    cond_z
        Condition number of ``I - γ⁻² Y∞ X∞`` at that γ.
    norm_x, norm_y
        ``‖X∞‖₂``, ``‖Y∞‖₂`` at that γ, normalised coordinates.
    seconds
        Wall time of :func:`solve_riccati` (normalisation, iteration, controller).
    """

    iterations: int
    gamma_lower: float
    lower_reason: str
    gamma_d: float
    rho_ratio: float
    cond_z: float
    norm_x: float
    norm_y: float
    seconds: float


@dataclass(frozen=True)
class RiccatiSolution:
    """Result of :func:`solve_riccati`.

    Attributes
    ----------
    controller
        The central controller from ``y`` to ``[u; r]`` as the closed loop sees it (apply the
        free gains ``B̂u``, ``D̂ru`` of Lemma 3.2 afterwards), for the plant with ``D = 0``.
    gamma
        The γ the controller was formed at: the closed loop has ``‖T_inf‖∞ < gamma``.
    gamma_opt
        The γ-iteration's optimum (feasible upper end of the final bracket), ``None`` when
        ``gamma`` was given. ``gamma = (1 + backoff) gamma_opt``.
    diagnostics
        See :class:`RiccatiDiagnostics`.
    """

    controller: Controller
    gamma: float
    gamma_opt: float | None
    diagnostics: RiccatiDiagnostics


# ------------------------------------------------------------------ regularity
def _scaled_rank(m: np.ndarray, axis: int) -> tuple[int, np.ndarray]:
    """Numerical rank of ``m`` after scaling its nonzero columns (``axis=0``) or rows
    (``axis=1``) to unit norm, and the singular values (see :data:`RANK_TOL`)."""
    norms = np.linalg.norm(m, axis=axis, keepdims=True)
    scaled = m / np.where(norms > 0, norms, 1.0)
    sv = np.linalg.svd(scaled, compute_uv=False)
    if sv.size == 0 or sv[0] == 0:
        return 0, sv
    return int(np.sum(sv > RANK_TOL * sv[0])), sv


def _axis_uncontrollable(a: np.ndarray, b: np.ndarray) -> list[complex]:
    """Eigenvalues of ``a`` on the imaginary axis (:data:`AXIS_TOL`) with
    ``rank [a - jωI, b] < n`` (PBH at ``jω = j Im λ``; columns of ``b`` scaled to ``s``)."""
    n = a.shape[0]
    scale = max(1.0, float(np.linalg.norm(a, 2))) if n else 1.0
    norms = np.linalg.norm(b, axis=0)
    b_hat = b[:, norms > 0] * (scale / norms[norms > 0])
    out: list[complex] = []
    for lam in np.linalg.eigvals(a) if n else []:
        if abs(lam.real) > AXIS_TOL * scale:
            continue
        point = 1j * lam.imag
        sv = np.linalg.svd(np.hstack([a - point * np.eye(n), b_hat]), compute_uv=False)
        if sv[n - 1] <= RANK_TOL * sv[0]:
            out.append(complex(point))
    return out


def _modes(modes) -> str:
    return ", ".join(f"{complex(m):.6g}" for m in modes)


def is_regular(p: Problem) -> tuple[bool, str]:
    """Is the integrated problem of ``p`` (``D = 0``) regular, so that :func:`solve_riccati`
    applies? Returns ``(True, "")`` or ``(False, reason)``; the first failing condition is named.

    Conditions and tolerances, in the order tested:

    1. ``D12 = [[Dz, 0], [0, I]]`` full column rank, i.e. ``Dz`` full column rank;
    2. ``D21 = [Dd Df]`` full row rank. Both by :data:`RANK_TOL` after unit-norm column (row)
       scaling.
    3. ``(A, B)`` stabilisable and ``(C, A)`` detectable: the PBH tests of
       :class:`fdcontrol.Plant` with their default tolerances (``PBH_RANK_TOL``,
       ``PBH_REAL_TOL``).
    4. ``[A - jωI, B2; C1, D12]`` full column rank for all real ω: with ``D12 = [0; I]``
       after :func:`normalize`, a zero is an eigenvalue of ``A - B2 C1₂`` unobservable from
       ``C1₁`` (``C1 = [C1₁; C1₂]``); tested by PBH at the eigenvalues within ``AXIS_TOL·s``
       of the axis, with rank tolerance :data:`RANK_TOL`.
    5. ``[A - jωI, B1; C2, D21]`` full row rank for all ω: the dual test on
       ``(A - B1₂ C2, B1₁)``.
    """
    g = p
    _, m1, m2, p1, p2 = g.dims
    rank12, sv12 = _scaled_rank(g.D12, axis=0)
    if rank12 < m2:
        return False, (
            f"D12 = [[Dz, 0], [0, I]] ({p1} x {m2}) has rank {rank12} < {m2} columns: Dz is "
            f"not full column rank (scaled singular values {_sv(sv12)})"
        )
    rank21, sv21 = _scaled_rank(g.D21, axis=1)
    if rank21 < p2:
        return False, (
            f"D21 = [Dd Df] ({p2} x {m1}) has rank {rank21} < {p2} rows: not full row rank "
            f"(scaled singular values {_sv(sv21)}); add sensor noise to Dd or use the LMI path"
        )
    n = p.A.shape[0]
    empty_in, empty_out = np.zeros((n, 0)), np.zeros((0, n))
    plant = Plant(A=p.A, B=p.B2[:, : p.nu], C=p.C2, Bd=empty_in, Bf=empty_in, Cz=empty_out)
    bad = plant.unstabilizable_modes()
    if bad:
        return False, f"(A, B) is not stabilisable: modes {_modes(bad)}"
    bad = plant.undetectable_modes()
    if bad:
        return False, f"(C, A) is not detectable: modes {_modes(bad)}"
    q = normalize(g, balance=False).plant
    r1, q1 = m1 - p2, p1 - m2
    bad = _axis_uncontrollable((q.A - q.B2 @ q.C1[q1:]).T, q.C1[:q1].T)
    if bad:
        return False, (
            f"[A - jωI, B2; C1, D12] loses column rank on the imaginary axis at {_modes(bad)} "
            "(an invariant zero of the control channel on jR)"
        )
    bad = _axis_uncontrollable(q.A - q.B1[:, r1:] @ q.C2, q.B1[:, :r1])
    if bad:
        return False, (
            f"[A - jωI, B1; C2, D21] loses row rank on the imaginary axis at {_modes(bad)} "
            "(an invariant zero of the measurement channel on jR)"
        )
    return True, ""


def _sv(sv: np.ndarray) -> str:
    return "[" + ", ".join(f"{s:.3g}" for s in sv) + "]"


# ------------------------------------------------------------------ step 2: normalisation
def normalize(g: Problem, balance: bool = True) -> Normalized:
    """Step 2: ``D12 → [0; I]``, ``D21 → [0 I]`` (SVDs), after an optional state balancing.

    ``D12 = U [S; 0] Vᵀ``: ``theta_z = [U₂ U₁]ᵀ`` and ``r_v = V S⁻¹`` give
    ``theta_z D12 r_v = [0; I]``. ``D21 = U [S 0] Vᵀ``: ``theta_w = [V₂ V₁]`` and
    ``r_y_inv = S⁻¹ Uᵀ`` give ``r_y_inv D21 theta_w = [0 I]``. The states are balanced by
    ``scipy.linalg.matrix_balance`` of ``A`` (powers of two, exact).

    Raises
    ------
    SynthesisError
        ``D12`` or ``D21`` is rank deficient (see :func:`is_regular`).
    """
    n, m1, m2, p1, p2 = g.dims
    if balance and n:
        _, T = scipy.linalg.matrix_balance(g.A, permute=False)
        t = np.diag(T).copy()
    else:
        t = np.ones(n)
    A = g.A * t[None, :] / t[:, None]
    B1, B2 = g.B1 / t[:, None], g.B2 / t[:, None]
    C1, C2 = g.C1 * t[None, :], g.C2 * t[None, :]
    u12, s12, v12t = np.linalg.svd(g.D12)
    u21, s21, v21t = np.linalg.svd(g.D21)
    if s12.size < m2 or s12[-1] <= 0 or s21.size < p2 or s21[-1] <= 0:
        raise SynthesisError("D12 or D21 is rank deficient: the problem is not regular")
    theta_z = np.vstack([u12[:, m2:].T, u12[:, :m2].T])
    r_v = v12t.T / s12[None, :]
    v21 = v21t.T
    theta_w = np.hstack([v21[:, p2:], v21[:, :p2]])
    r_y_inv = u21.T / s21[:, None]
    plant = Problem(
        A=A,
        B1=B1 @ theta_w,
        B2=B2 @ r_v,
        C1=theta_z @ C1,
        C2=r_y_inv @ C2,
        D11=theta_z @ g.D11 @ theta_w,
        D12=np.vstack([np.zeros((p1 - m2, m2)), np.eye(m2)]),
        D21=np.hstack([np.zeros((p2, m1 - p2)), np.eye(p2)]),
        D22=np.zeros((p2, m2)),
        inputs=(("w", m1),),
        outputs=(("z", p1),),
        nu=g.nu,
        form=g.form,
        dt=g.dt,
    )
    return Normalized(plant=plant, t=t, theta_w=theta_w, theta_z=theta_z, r_v=r_v, r_y_inv=r_y_inv)


# ------------------------------------------------------------------ step 3: level test
def _d11_blocks(q: Problem):
    """``D1111, D1112, D1121, D1122`` of the normalised ``D11`` (rows ``p1 - m2 | m2``,
    columns ``m1 - p2 | p2``)."""
    _, m1, m2, p1, p2 = q.dims
    q1, r1 = p1 - m2, m1 - p2
    d = q.D11
    return d[:q1, :r1], d[:q1, r1:], d[q1:, :r1], d[q1:, r1:]


def gamma_d(q: Problem) -> float:
    """``max(σ̄[D1111 D1112], σ̄[D1111ᵀ D1121ᵀ])``: condition (i) needs γ above it."""
    _, m1, m2, p1, p2 = q.dims
    q1, r1 = p1 - m2, m1 - p2
    top, left = q.D11[:q1, :], q.D11[:, :r1]
    return max(
        float(np.linalg.norm(top, 2)) if top.size else 0.0,
        float(np.linalg.norm(left, 2)) if left.size else 0.0,
    )


def _quasi_triangular_eigs(t: np.ndarray) -> np.ndarray:
    """Eigenvalues of a real quasi-triangular Schur factor (1x1 and 2x2 diagonal blocks)."""
    size = t.shape[0]
    out: list[complex] = []
    i = 0
    while i < size:
        if i + 1 < size and t[i + 1, i] != 0.0:
            out.extend(np.linalg.eigvals(t[i : i + 2, i : i + 2]))
            i += 2
        else:
            out.append(t[i, i])
            i += 1
    return np.asarray(out, dtype=complex)


def symplectic_scaling(h: np.ndarray) -> np.ndarray:
    """Diagonal ``d`` (powers of two) such that ``S H S⁻¹``, ``S = diag(d, 1/d)``, is balanced.

    ``S`` is symplectic, so the scaled matrix is again Hamiltonian (it is the Hamiltonian of
    the state scaling ``x = diag(d) x̃``). ``d_i = sqrt(s_i / s_{n+i})`` from the balancing
    ``s`` of ``|H|`` without its diagonal, as in ``scipy.linalg.solve_continuous_are``
    (Benner 1997). It matters: for the noisy-sensor paper plant the filter Hamiltonian spans
    six decades and the unbalanced Schur form gives ``Y∞`` with three correct digits.
    """
    n = h.shape[0] // 2
    m = np.abs(h)
    np.fill_diagonal(m, 0.0)
    if not np.any(m):
        return np.ones(n)
    _, (sca, _) = scipy.linalg.matrix_balance(m, separate=True, permute=False)
    log = np.log2(sca)
    return 2.0 ** np.round((log[n:] - log[:n]) / 2.0)


def stabilizing_riccati(h: np.ndarray) -> tuple[np.ndarray | None, str]:
    """``X = Ric(H)``: the stabilising solution from the stable invariant subspace of the
    Hamiltonian ``H`` (symplectic balancing, then ordered real Schur form), or
    ``(None, reason)``.

    Refused (see :data:`HAMILTONIAN_TOL`, :data:`SYMMETRY_TOL`): an eigenvalue on the
    imaginary axis, a stable subspace not of dimension ``n``, ``U11`` singular (``X``
    unbounded), or a non-symmetric ``X``. ``X`` is returned symmetrised.
    """
    n = h.shape[0] // 2
    d = symplectic_scaling(h)
    sc = np.concatenate([d, 1.0 / d])
    try:
        t, z, sdim = scipy.linalg.schur(h * sc[:, None] / sc[None, :], output="real", sort="lhp")
    except np.linalg.LinAlgError as exc:
        # LAPACK's reordering moved an eigenvalue across the axis: it is on it to rounding.
        return None, f"eigenvalues at the imaginary axis ({exc})"
    eigs = _quasi_triangular_eigs(t)
    scale = max(float(np.max(np.abs(eigs))), np.finfo(float).tiny)
    gap = float(np.min(np.abs(eigs.real)))
    if gap <= HAMILTONIAN_TOL * scale:
        return None, f"imaginary-axis eigenvalue (|Re λ|/max|λ| = {gap / scale:.2g})"
    if sdim != n:
        return None, f"stable subspace of dimension {sdim} != {n}"
    u11, u21 = z[:n, :n], z[n:, :n]
    sv = np.linalg.svd(u11, compute_uv=False)
    if sv[-1] <= HAMILTONIAN_TOL * sv[0]:
        return None, f"not in dom(Ric): U11 singular (rcond {sv[-1] / sv[0]:.2g}), X unbounded"
    x = np.linalg.solve(u11.T, u21.T).T
    size = max(float(np.linalg.norm(x, 2)), np.finfo(float).tiny)
    asym = float(np.linalg.norm(x - x.T, 2)) / size
    if asym > SYMMETRY_TOL:
        return None, f"X not symmetric (relative asymmetry {asym:.2g})"
    x = (x + x.T) / 2
    return d[:, None] * x * d[None, :], ""


def _hamiltonians(q: Problem, gamma: float):
    """``H∞``, ``J∞`` and the matrices ``R``, ``R̃``, ``D1•``, ``D•1`` at γ (normalised)."""
    n, m1, m2, p1, p2 = q.dims
    A, B1, C1 = q.A, q.B1, q.C1
    B = np.hstack([q.B1, q.B2])
    C = np.vstack([q.C1, q.C2])
    d1_ = np.hstack([q.D11, q.D12])
    d_1 = np.vstack([q.D11, q.D21])
    g2 = gamma * gamma
    R = d1_.T @ d1_ - scipy.linalg.block_diag(g2 * np.eye(m1), np.zeros((m2, m2)))
    Rt = d_1 @ d_1.T - scipy.linalg.block_diag(g2 * np.eye(p1), np.zeros((p2, p2)))
    # H∞ = [[A, 0], [-C1ᵀC1, -Aᵀ]] - [[B], [-C1ᵀ D1•]] R⁻¹ [D1•ᵀ C1, Bᵀ]
    left = np.vstack([B, -C1.T @ d1_])
    right = np.linalg.solve(R, np.hstack([d1_.T @ C1, B.T]))
    h = np.block([[A, np.zeros((n, n))], [-C1.T @ C1, -A.T]]) - left @ right
    # J∞ = [[Aᵀ, 0], [-B1 B1ᵀ, -A]] - [[Cᵀ], [-B1 D•1ᵀ]] R̃⁻¹ [D•1 B1ᵀ, C]
    left = np.vstack([C.T, -B1 @ d_1.T])
    right = np.linalg.solve(Rt, np.hstack([d_1 @ B1.T, C]))
    j = np.block([[A.T, np.zeros((n, n))], [-B1 @ B1.T, -A]]) - left @ right
    return h, j, R, Rt, d1_, d_1


def _psd_failure(x: np.ndarray, name: str) -> str:
    if x.size == 0:
        return ""
    w = np.linalg.eigvalsh(x)
    if w[0] < -PSD_TOL * max(abs(w[-1]), abs(w[0])):
        return f"{name} not positive semidefinite (λmin = {w[0]:.3g}, λmax = {w[-1]:.3g})"
    return ""


def spectral_radius_xy(x: np.ndarray, y: np.ndarray) -> float:
    """``ρ(X Y)`` for ``X, Y >= 0``: the largest eigenvalue of ``Lᵀ Y L``, ``X = L Lᵀ``."""
    if x.size == 0:
        return 0.0
    w, v = np.linalg.eigh(x)
    root = v * np.sqrt(np.clip(w, 0.0, None))[None, :]
    return float(max(np.max(np.linalg.eigvalsh(root.T @ y @ root)), 0.0))


def level_test(q: Problem, gamma: float) -> LevelTest:
    """Step 3: conditions (i)-(iv) of ZDG Theorem 17.1 at γ for the normalised plant ``q``."""
    bound = gamma_d(q)
    if not gamma > bound:
        return LevelTest(gamma, False, f"(i) γ <= γ_D = {bound:.6g}")
    h, j, *_ = _hamiltonians(q, gamma)
    x, why = stabilizing_riccati(h)
    if x is None:
        return LevelTest(gamma, False, f"(ii) H∞: {why}")
    why = _psd_failure(x, "X∞")
    if why:
        return LevelTest(gamma, False, f"(ii) {why}", X=x)
    y, why = stabilizing_riccati(j)
    if y is None:
        return LevelTest(gamma, False, f"(iii) J∞: {why}", X=x)
    why = _psd_failure(y, "Y∞")
    if why:
        return LevelTest(gamma, False, f"(iii) {why}", X=x, Y=y)
    ratio = spectral_radius_xy(x, y) / gamma**2
    if not ratio < 1.0:
        return LevelTest(gamma, False, f"(iv) ρ(X∞Y∞)/γ² = {ratio:.6g} >= 1", x, y, ratio)
    return LevelTest(gamma, True, "", x, y, ratio)


# ------------------------------------------------------------------ step 4: γ-iteration
@dataclass(frozen=True)
class GammaIteration:
    """Outcome of :func:`gamma_iteration`: the final bracket ``(lower, upper]``, the level test
    at ``upper`` (feasible), why ``lower`` failed, and the number of level tests."""

    lower: float
    upper: float
    upper_test: LevelTest
    lower_reason: str
    iterations: int


def gamma_iteration(q: Problem, rtol: float = 1e-6, max_iterations: int = 200) -> GammaIteration:
    """Step 4: the smallest feasible γ of :func:`level_test`, to ``(upper - lower) <= rtol·upper``.

    Bracket: start at ``2 γ_D`` (1 if ``γ_D = 0``), multiply by 4 until feasible or divide by 4
    until infeasible (or below ``γ_D``). Then bisection: geometric midpoints while
    ``upper/lower > 2``, arithmetic after. The feasible set is ``(γ_opt, ∞)``, so this converges.

    Raises
    ------
    SynthesisError
        No feasible γ found up to :data:`GAMMA_MAX` ``· max(1, γ_D)``, or ``max_iterations``
        exhausted.
    """
    bound = gamma_d(q)
    count = 0

    def test(g: float) -> LevelTest:
        nonlocal count
        count += 1
        if count > max_iterations:
            raise SynthesisError(f"γ-iteration: {max_iterations} level tests without converging")
        return level_test(q, g)

    g = 2.0 * bound if bound > 0 else 1.0
    first = test(g)
    lower, lower_reason = bound, f"(i) γ <= γ_D = {bound:.6g}"
    if first.feasible:
        upper, upper_test = g, first
        while bound == 0.0 and upper > 1e-300:
            trial = test(upper / 4.0)
            if not trial.feasible:
                lower, lower_reason = trial.gamma, trial.reason
                break
            upper, upper_test = trial.gamma, trial
        if upper <= 1e-300:
            return GammaIteration(0.0, upper, upper_test, lower_reason, count)
    else:
        lower, lower_reason = g, first.reason
        while True:
            g *= 4.0
            if g > GAMMA_MAX * max(bound, 1.0):
                raise SynthesisError(
                    f"γ-iteration: no feasible γ up to {lower:.3g} (there: {lower_reason}); "
                    "at such γ the Riccati equations are beyond double precision"
                )
            trial = test(g)
            if trial.feasible:
                upper, upper_test = g, trial
                break
            lower, lower_reason = g, trial.reason
    while upper - lower > rtol * upper:
        mid = np.sqrt(lower * upper) if lower > 0 and upper / lower > 2 else (lower + upper) / 2
        trial = test(float(mid))
        if trial.feasible:
            upper, upper_test = trial.gamma, trial
        else:
            lower, lower_reason = trial.gamma, trial.reason
    return GammaIteration(lower, upper, upper_test, lower_reason, count)


# ------------------------------------------------------------------ step 5: central controller
@dataclass(frozen=True)
class CentralController:
    """The central controller ``ṽ = K̃ ỹ`` of the normalised plant, and its conditioning."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    cond_z: float


def central_controller(q: Problem, level: LevelTest) -> CentralController:
    """Step 5a: the central controller (``Q = 0``) of ZDG Theorem 17.1 at a feasible level.

    With ``F = -R⁻¹ (D1•ᵀ C1 + Bᵀ X∞) = [F11; F12; F2]``,
    ``L = -(B1 D•1ᵀ + Y∞ Cᵀ) R̃⁻¹ = [L11 L12 L2]``, ``Z∞ = (I - γ⁻² Y∞ X∞)⁻¹`` and
    ``D̂11 = -D1121 D1111ᵀ (γ²I - D1111 D1111ᵀ)⁻¹ D1112 - D1122``, the theorem's
    ``B̂1 = -Z∞ L2 + B̂2 D̂12⁻¹ D̂11``, ``Ĉ1 = F2 + D̂11 D̂21⁻¹ Ĉ2`` and
    ``Â = A + B F + B̂1 D̂21⁻¹ Ĉ2`` with ``B̂2 = Z∞ (B2 + L12) D̂12`` and
    ``Ĉ2 = -D̂21 (C2 + F12)`` simplify to (``D̂12``, ``D̂21`` cancel)

    ``B̂1 = Z∞ ((B2 + L12) D̂11 - L2)``, ``Ĉ1 = F2 - D̂11 (C2 + F12)``,
    ``Â = A + B F - B̂1 (C2 + F12)``, ``D̂ = D̂11``.
    """
    X, Y = level.solutions()
    n, m1, m2, p1, p2 = q.dims
    q1, r1 = p1 - m2, m1 - p2
    gamma = level.gamma
    _, _, R, Rt, d1_, d_1 = _hamiltonians(q, gamma)
    B = np.hstack([q.B1, q.B2])
    C = np.vstack([q.C1, q.C2])
    F = -np.linalg.solve(R, d1_.T @ q.C1 + B.T @ X)
    L = -np.linalg.solve(Rt.T, (q.B1 @ d_1.T + Y @ C.T).T).T
    F12, F2 = F[r1:m1], F[m1:]
    L12, L2 = L[:, q1:p1], L[:, p1:]
    d1111, d1112, d1121, d1122 = _d11_blocks(q)
    g1 = gamma**2 * np.eye(q1) - d1111 @ d1111.T
    d11_hat = -d1121 @ d1111.T @ np.linalg.solve(g1, d1112) - d1122
    z_inv = np.eye(n) - (Y @ X) / gamma**2
    b_hat = np.linalg.solve(z_inv, (q.B2 + L12) @ d11_hat - L2)
    c2f = q.C2 + F12
    c_hat = F2 - d11_hat @ c2f
    a_hat = q.A + B @ F - b_hat @ c2f
    return CentralController(
        a=a_hat, b=b_hat, c=c_hat, d=d11_hat, cond_z=float(np.linalg.cond(z_inv))
    )


def to_io_controller(k: CentralController, norm: Normalized, nu: int) -> Controller:
    """Step 5b: ``[u; r] = r_v K̃ r_y_inv y`` as a controller from ``y`` to ``[u; r]`` with zero
    free gains (first ``nu`` rows of the output are ``u``), its state balanced (a similarity;
    the I/O map is unchanged)."""
    a = k.a
    b = k.b @ norm.r_y_inv
    c = norm.r_v @ k.c
    d = norm.r_v @ k.d @ norm.r_y_inv
    if a.size:
        a, T = scipy.linalg.matrix_balance(a, permute=False)
        t = np.diag(T)
        b, c = b / t[:, None], c * t[None, :]
    return io_controller(a=a, b_y=b, c=c[:nu], d=d[:nu], c_r=c[nu:], d_ry=d[nu:])


def plant_state_scale(k: CentralController, norm: Normalized) -> np.ndarray:
    """``s`` with ``x̂ = diag(s) ξ``: from the balanced state ``ξ`` of
    :func:`to_io_controller` to the central controller's estimate ``x̂`` of the plant's state
    in the plant's own coordinates (undoing both diagonal balancings, :func:`normalize`'s and
    the controller's), for :meth:`~fdcontrol.runtime.controller.Controller.with_state_scale`."""
    if not k.a.size:
        return np.ones(0)
    _, T = scipy.linalg.matrix_balance(k.a, permute=False)
    return norm.t * np.diag(T)


# ------------------------------------------------------------------ the whole path
def solve_riccati(
    p: Problem,
    *,
    gamma: float | None = None,
    rtol: float = 1e-6,
    backoff: float = 1e-3,
    balance: bool = True,
    check_regular: bool = True,
) -> RiccatiSolution:
    """The central H∞ controller of the integrated problem of ``p`` by γ-iteration (steps 1-5).

    Parameters
    ----------
    p
        The plant with ``D = 0`` (loop-shift first, as for :func:`~fdcontrol.synthesis.lmi.
        solve_lmi12`). Must be regular (:func:`is_regular`).
    gamma
        ``None``: find ``γ_opt`` to relative tolerance ``rtol`` and form the controller at
        ``(1 + backoff) γ_opt``. A number: form it at that γ (no iteration, no back-off).
    rtol
        Relative width of the final bracket of γ (default 1e-6; each step costs two
        Hamiltonian Schur decompositions of size 2n).
    backoff
        ``δ >= 0``, the relative back-off from ``γ_opt`` (default 0.1 %; see the module
        docstring for why).
    balance
        Balance the states before solving (diagonal similarity; recommended).
    check_regular
        Run :func:`is_regular` first and refuse a non-regular plant.

    Raises
    ------
    SynthesisError
        The plant is not regular, γ is not achievable, or the iteration failed.
    ParameterError
        ``gamma``, ``rtol`` or ``backoff`` is invalid.
    """
    t0 = time.perf_counter()
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"`rtol` = {rtol!r} is invalid: need 0 < rtol < 1")
    if not (np.isfinite(backoff) and backoff >= 0):
        raise ParameterError(f"`backoff` = {backoff!r} is invalid: need a finite number >= 0")
    if gamma is not None and not (np.isfinite(gamma) and gamma > 0):
        raise ParameterError(f"`gamma` = {gamma!r} is invalid: need a finite number > 0")
    if check_regular:
        ok, reason = is_regular(p)
        if not ok:
            raise SynthesisError(f"the integrated problem is not regular: {reason}")
    norm = normalize(p, balance=balance)
    q = norm.plant
    if gamma is None:
        it = gamma_iteration(q, rtol=rtol)
        gamma_opt = it.upper
        target = (1.0 + backoff) * gamma_opt
        level = it.upper_test if backoff == 0 else level_test(q, target)
        if not level.feasible:
            raise SynthesisError(
                f"γ-iteration: γ_opt = {gamma_opt:.6g} but (1 + backoff) γ_opt is infeasible: "
                f"{level.reason}"
            )
        iterations, lower, lower_reason = it.iterations, it.lower, it.lower_reason
    else:
        gamma_opt, target = None, float(gamma)
        level = level_test(q, target)
        iterations, lower, lower_reason = 0, float("nan"), ""
    k = central_controller(q, level)
    X, Y = level.solutions()
    controller = to_io_controller(k, norm, p.nu)
    diagnostics = RiccatiDiagnostics(
        iterations=iterations,
        gamma_lower=lower,
        lower_reason=lower_reason,
        gamma_d=gamma_d(q),
        rho_ratio=level.rho_ratio,
        cond_z=k.cond_z,
        norm_x=float(np.linalg.norm(X, 2)) if X.size else 0.0,
        norm_y=float(np.linalg.norm(Y, 2)) if Y.size else 0.0,
        seconds=time.perf_counter() - t0,
    )
    return RiccatiSolution(
        controller=controller, gamma=target, gamma_opt=gamma_opt, diagnostics=diagnostics
    )
