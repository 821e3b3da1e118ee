"""The closed loop of a problem and a controller as a linear fractional map of the controller.

For a :class:`~fdcontrol.synthesis.problem.Problem` ``P`` (continuous or discrete, ``D22``
allowed) and a controller from ``y`` to ``v = [u; r]`` with state-space matrices ``(Ak, Bk,
Ck, Dk)``, stack the controller as ``K = [[Dk, Ck], [Bk, Ak]]``. With
``B̃ = diag(B2, I)``, ``C̃ = diag(C2, I)``, ``D̃ = diag(D22, 0)``, ``D̃12 = [D12 0]`` and
``D̃21 = [D21; 0]``, the closed loop from ``w`` to ``ζ`` is

.. math::

    S(K) = \\begin{bmatrix} A_{cl} & B_{cl} \\\\ C_{cl} & D_{cl} \\end{bmatrix}
         = S_0 + L\\,Θ\\,R,\\qquad Θ = (I - K D̃)^{-1} K,

``S_0 = [[diag(A, 0), [B1; 0]], [[C1 0], D11]]``, ``L = [B̃; D̃12]``, ``R = [C̃ D̃21]``
(the algebraic loop through ``D22`` and ``Dk`` solved). Its derivative is
``dS = L (I - K D̃)⁻¹ dK (I - D̃ K)⁻¹ R``, so the gradient of any scalar ``f(S)`` with
``∂f/∂S = G`` is ``∂f/∂K = [(I - K D̃)⁻¹]ᵀ Lᵀ G Rᵀ [(I - D̃ K)⁻¹]ᵀ`` (:func:`pullback`):
one formula for every goal (H∞ peaks, H2 norms, pole locations).

Gradients of the quantities the goals use, with respect to ``S`` (:func:`sigma_gradient`,
:func:`h2_gradient`, :func:`eigenvalue_gradient`), are derived in their docstrings and tested
against finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fdcontrol.errors import SingularMatrixError
from fdcontrol.synthesis.problem import Problem

#: The algebraic loop ``I - K D̃`` is refused as singular beyond this condition number.
LOOP_COND_LIMIT = 1e12


@dataclass(frozen=True)
class ControllerMatrices:
    """A controller from ``y`` to ``v = [u; r]``: ``x_k' = A x_k + B y``, ``v = C x_k + D y``
    (``x_k[k+1] = ...`` in discrete time), the free gains of Lemma 3.2 folded in."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def stacked(self) -> np.ndarray:
        """``K = [[D, C], [B, A]]``."""
        return np.block([[self.D, self.C], [self.B, self.A]])

    @classmethod
    def from_stacked(cls, k: np.ndarray, nv: int, ny: int) -> ControllerMatrices:
        """The four blocks of a stacked ``K`` with ``nv`` outputs and ``ny`` inputs."""
        return cls(A=k[nv:, ny:], B=k[nv:, :ny], C=k[:nv, ny:], D=k[:nv, :ny])

    @property
    def n(self) -> int:
        """Controller states."""
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """``(nv, ny)``: outputs and inputs."""
        return self.D.shape


@dataclass(frozen=True)
class LoopMap:
    """The pieces of ``S(K) = S_0 + L Θ R`` for one problem (module docstring), and sizes."""

    s0: np.ndarray
    left: np.ndarray
    right: np.ndarray
    d_tilde: np.ndarray
    n: int
    nk: int
    nw: int
    nz: int


def loop_map(p: Problem, nk: int) -> LoopMap:
    """``S_0``, ``L``, ``R``, ``D̃`` of the closed loop of ``p`` with a controller of ``nk``
    states."""
    n, nw, _, nz, _ = p.dims
    nl = n + nk
    s0 = np.zeros((nl + nz, nl + nw))
    s0[:n, :n] = p.A
    s0[:n, nl:] = p.B1
    s0[nl:, :n] = p.C1
    s0[nl:, nl:] = p.D11
    b_t = scipy.linalg.block_diag(p.B2, np.eye(nk))
    c_t = scipy.linalg.block_diag(p.C2, np.eye(nk))
    left = np.vstack([b_t, np.hstack([p.D12, np.zeros((nz, nk))])])
    right = np.hstack([c_t, np.vstack([p.D21, np.zeros((nk, nw))])])
    d_tilde = scipy.linalg.block_diag(p.D22, np.zeros((nk, nk)))
    return LoopMap(s0, left, right, d_tilde, n, nk, nw, nz)


@dataclass(frozen=True)
class Loop:
    """The closed loop ``S(K)`` and the factors its gradients need."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inv_left: np.ndarray
    inv_right: np.ndarray
    map: LoopMap

    @property
    def system(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A_cl, B_cl, C_cl, D_cl)``."""
        return self.A, self.B, self.C, self.D


def close(m: LoopMap, k: ControllerMatrices) -> Loop:
    """The closed loop of ``m`` with ``k``.

    Raises
    ------
    SingularMatrixError
        ``I - K D̃`` is singular (condition above :data:`LOOP_COND_LIMIT`): the algebraic
        loop through ``D22`` and ``Dk`` has no unique solution.
    """
    kk = k.stacked
    eye = np.eye(kk.shape[0])
    loop = eye - kk @ m.d_tilde
    if np.linalg.cond(loop) > LOOP_COND_LIMIT:
        raise SingularMatrixError("the algebraic loop I - K D22 of the closed loop is singular")
    inv_left = np.linalg.inv(loop)
    inv_right = np.linalg.inv(np.eye(m.d_tilde.shape[0]) - m.d_tilde @ kk)
    s = m.s0 + m.left @ (inv_left @ kk) @ m.right
    nl = m.n + m.nk
    return Loop(
        A=s[:nl, :nl],
        B=s[:nl, nl:],
        C=s[nl:, :nl],
        D=s[nl:, nl:],
        inv_left=inv_left,
        inv_right=inv_right,
        map=m,
    )


def pullback(loop: Loop, grad_s: np.ndarray) -> np.ndarray:
    """``∂f/∂K`` (the shape of the stacked ``K``) from ``∂f/∂S = grad_s`` (module
    docstring)."""
    m = loop.map
    return loop.inv_left.T @ (m.left.T @ grad_s @ m.right.T) @ loop.inv_right.T


def grad_s_of(loop: Loop, g_a=None, g_b=None, g_c=None, g_d=None) -> np.ndarray:
    """The gradient with respect to ``S`` assembled from its four blocks (``None``: zero)."""
    nl = loop.A.shape[0]
    nz, nw = loop.D.shape
    g = np.zeros((nl + nz, nl + nw))
    for block, rows, cols in (
        (g_a, slice(0, nl), slice(0, nl)),
        (g_b, slice(0, nl), slice(nl, None)),
        (g_c, slice(nl, None), slice(0, nl)),
        (g_d, slice(nl, None), slice(nl, None)),
    ):
        if block is not None:
            g[rows, cols] = block
    return g


def frequency_point(omega: float, dt: float | None) -> complex:
    """``s = jω`` in continuous time, ``z = e^{jω dt}`` in discrete time (ω in rad/s)."""
    return 1j * omega if dt is None else complex(np.exp(1j * omega * dt))


def response(loop: Loop, omegas: np.ndarray, dt: float | None) -> np.ndarray:
    """``T(jω)`` (or ``T(e^{jω dt})``) of the closed loop at every ``omegas`` (rad/s), shape
    ``(len(omegas), nz, nw)``; by a Hessenberg form of ``A_cl`` computed once."""
    a, b, c, d = loop.system
    h, q = scipy.linalg.hessenberg(a, calc_q=True)
    bq, cq = q.T @ b, c @ q
    n = a.shape[0]
    out = np.empty((len(omegas), d.shape[0], d.shape[1]), dtype=complex)
    eye = np.eye(n)
    for i, w in enumerate(omegas):
        x = np.linalg.solve(frequency_point(float(w), dt) * eye - h, bq)
        out[i] = cq @ x + d
    return out


def sigma_gradient(loop: Loop, omega: float, dt: float | None) -> tuple[float, np.ndarray]:
    """``σ̄(T(p))`` at ``p = jω`` (or ``e^{jω dt}``) and its gradient with respect to ``S``.

    With ``T = C Φ B + D``, ``Φ = (pI - A)⁻¹`` and the singular vectors ``u₁, v₁`` of a simple
    largest singular value, ``dσ̄ = Re(u₁ᴴ dT v₁)`` and ``dT = dD + dC Φ B + C Φ dB + C Φ dA Φ
    B``, so with ``x = Φ B v₁`` and ``yᵀ = u₁ᴴ C Φ``: ``∂σ̄/∂A = Re(y xᵀ)``... written as
    ``Re(x yᵀ)ᵀ``, ``∂σ̄/∂B = Re(v₁ yᵀ)ᵀ``, ``∂σ̄/∂C = Re(x u₁ᴴ)ᵀ``, ``∂σ̄/∂D = Re(v₁ u₁ᴴ)ᵀ``.
    """
    a, b, c, d = loop.system
    p = frequency_point(omega, dt)
    phi = np.linalg.inv(p * np.eye(a.shape[0]) - a)
    t = c @ phi @ b + d
    u, s, vh = np.linalg.svd(t)
    u1, v1 = u[:, 0], vh[0].conj()
    x = phi @ (b @ v1)
    y = u1.conj() @ c @ phi
    g = grad_s_of(
        loop,
        g_a=np.real(np.outer(x, y)).T,
        g_b=np.real(np.outer(v1, y)).T,
        g_c=np.real(np.outer(x, u1.conj())).T,
        g_d=np.real(np.outer(v1, u1.conj())).T,
    )
    return float(s[0]), g


def h2_value_gradient(loop: Loop, dt: float | None) -> tuple[float, np.ndarray]:
    """``‖T‖₂`` of the closed loop and its gradient with respect to ``S`` (stable loop).

    Continuous (``D = 0`` needed, else the norm is infinite): ``J = tr(C P Cᵀ)`` with
    ``A P + P Aᵀ + B Bᵀ = 0`` and the observability Gramian ``Aᵀ Q + Q A + Cᵀ C = 0``:
    ``∂J/∂A = 2 Q P``, ``∂J/∂B = 2 Q B``, ``∂J/∂C = 2 C P``. Discrete: ``J = tr(C P Cᵀ + D
    Dᵀ)`` with ``P = A P Aᵀ + B Bᵀ``, ``Q = Aᵀ Q A + Cᵀ C``: ``∂J/∂A = 2 Q A P``,
    ``∂J/∂B = 2 Q B``, ``∂J/∂C = 2 C P``, ``∂J/∂D = 2 D``. Then ``‖T‖₂ = √J`` and
    ``∂‖T‖₂ = ∂J / (2 √J)``.
    """
    a, b, c, d = loop.system
    if dt is None:
        if np.any(d):
            return float("inf"), grad_s_of(loop)
        p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
        q = scipy.linalg.solve_continuous_lyapunov(a.T, -c.T @ c)
        j = float(np.trace(c @ p @ c.T))
        grads = dict(g_a=2 * q @ p, g_b=2 * q @ b, g_c=2 * c @ p)
    else:
        p = solve_stein(a, b @ b.T)
        q = solve_stein(a.T, c.T @ c)
        j = float(np.trace(c @ p @ c.T + d @ d.T))
        grads = dict(g_a=2 * q @ a @ p, g_b=2 * q @ b, g_c=2 * c @ p, g_d=2 * d)
    value = float(np.sqrt(max(j, 0.0)))
    if value == 0:
        return 0.0, grad_s_of(loop)
    scale = 1.0 / (2.0 * value)
    return value, grad_s_of(loop, **{k: v * scale for k, v in grads.items()})


def solve_stein(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``X`` with ``X = A X Aᵀ + Q`` (the discrete Lyapunov or Stein equation, ``A`` Schur
    stable) by the complex Schur form ``A = U T Uᴴ`` and a column-by-column back substitution
    (Bartels & Stewart, CACM 15(9), 1972, in Barraud's discrete form): for ``j`` from the last,
    ``(conj(t_jj) T − I) x_j = −q̃_j − T Σ_{l>j} conj(t_jl) x_l``, an upper-triangular solve.
    O(n³), backward stable; at a high sample rate (poles near ``z = 1``, ``‖X‖`` large) it
    keeps the digits that ``scipy.linalg.solve_discrete_lyapunov``'s bilinear route loses
    (seen: a change of 1e-8 in an entry of ``A`` moved its result by 1e-5 relative)."""
    n = a.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    t, u = scipy.linalg.schur(a, output="complex")
    qt = u.conj().T @ q @ u
    x = np.zeros((n, n), dtype=complex)
    eye = np.eye(n)
    for j in range(n - 1, -1, -1):
        rhs = -qt[:, j]
        if j + 1 < n:
            rhs = rhs - t @ (x[:, j + 1 :] @ t[j, j + 1 :].conj())
        x[:, j] = scipy.linalg.solve_triangular(t[j, j].conj() * t - eye, rhs)
    out = (u @ x @ u.conj().T).real
    return (out + out.T) / 2.0


def eigenvalue_gradients(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues ``λ`` of ``a`` with right and left eigenvectors normalised so that
    ``yᵢᴴ xᵢ = 1``: then ``dλᵢ = yᵢᴴ dA xᵢ`` for a simple eigenvalue, i.e. the complex
    gradient ``∂λᵢ/∂A = conj(yᵢ) xᵢᵀ`` (real and imaginary parts are the gradients of
    ``Re λᵢ`` and ``Im λᵢ``). Returns ``(λ, X, Y)`` with ``X[:, i] = xᵢ``, ``Y[:, i] = yᵢ``."""
    lam, vl, vr = scipy.linalg.eig(a, left=True, right=True)
    norm = np.einsum("ij,ij->j", vl.conj(), vr)
    vl = vl / norm.conj()[None, :]
    return lam, vr, vl


def eigen_direction(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``∂λ/∂A`` as a complex matrix: ``conj(y) xᵀ`` (see :func:`eigenvalue_gradients`), for
    the real gradient ``Re``/``Im`` of it."""
    return np.outer(y.conj(), x)
