"""Frequency responses through a Schur form of ``A`` computed once, and their accurate values.

For ``G(s) = C (sI - A)⁻¹ B + D`` the balanced ``A_b = S⁻¹ A S`` (``S`` diagonal, powers of two,
so ``S⁻¹ B`` and ``C S`` are exact) is brought once to complex Schur form ``A_b = Z T Zᴴ`` (``T``
upper triangular, ``Z`` unitary; real Schur form, then ``scipy.linalg.rsf2csf``). Then

.. math::

    G(jω) = (C S Z) (jωI - T)^{-1} (Z^H S^{-1} B) + D                         (1)

costs one triangular solve, ``O(n² m)``, instead of a dense factorisation, ``O(n³)``, per
frequency, and every ``(B, C, D)`` on the same ``A`` (the blocks of a closed loop) shares ``T``
and ``Z`` (:class:`SchurForm`, :class:`SchurBlock`).

**Accurate values.** (1) is backward stable: the computed ``G(jω)`` is that of ``A_b + E`` with
``‖E‖`` of the order of ``ε ‖A_b‖`` (``ε`` = 2.2e-16). Near a lightly damped pole ``λ`` the error
is amplified by about ``‖A_b‖ / |jω - λ|``: a mode of damping 1e-5 a few decades below
``‖A_b‖`` loses six digits and more. :meth:`SchurBlock.accurate` removes that error by iterative
refinement (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., §12.1): the
residual ``R = S⁻¹B - (jωI - A_b) X`` is computed in compensated arithmetic (error-free products
and sums, the ``Dot2`` of Ogita, Rump & Oishi, SIAM J. Sci. Comput. 26, 2005), as accurately as
in twice the working precision, and the correction is solved by (1). The iteration converges
to ``G(jω)`` of the exact data when ``cond(jωI - A_b) ε`` is well below 1; when it does not
converge, ``G(jω)`` is not determined in double precision, and :class:`Accurate` says so.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.linalg

#: Unit roundoff of float64 (2.2e-16).
EPS = float(np.finfo(float).eps)
#: Dekker's splitting constant 2^27 + 1: ``a = hi + lo`` with 26-bit halves.
_SPLITTER = 134217729.0
#: Most refinement steps of :meth:`SchurBlock.accurate` (each gains about
#: ``-log10(cond · ε)`` digits; 30 covers a condition number of 1e15).
REFINE_STEPS = 30
#: A refinement step must shrink the correction at least this much, or the iteration is
#: declared not to converge.
REFINE_CONTRACTION = 0.5
#: The refinement has converged when the correction is below this many ``ε`` (relative).
REFINE_STOP = 4.0


# ------------------------------------------------------------------ compensated arithmetic
def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a = hi + lo`` exactly, each half with at most 26 significant bits (Veltkamp)."""
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


def _two_product(a: np.ndarray, b: np.ndarray, a_split=None) -> tuple[np.ndarray, np.ndarray]:
    """``a·b = p + e`` exactly (Dekker), elementwise; ``a_split``: ``_split(a)`` if known."""
    p = a * b
    ah, al = _split(a) if a_split is None else a_split
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _two_sum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a + b = s + e`` exactly (Knuth), elementwise."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _sum2(terms: np.ndarray, errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Σ terms + Σ errors`` over axis 1 as an unevaluated pair ``(s, e)``: pairwise
    error-free sums of ``terms``, their errors and ``errors`` summed in float64."""
    err = errors.sum(axis=1)
    p = terms
    while p.shape[1] > 1:
        if p.shape[1] % 2:
            p = np.concatenate([p, np.zeros_like(p[:, :1])], axis=1)
        p, e = _two_sum(p[:, 0::2], p[:, 1::2])
        err += e.sum(axis=1)
    return p[:, 0], err


def _add(pair: tuple[np.ndarray, np.ndarray], x: np.ndarray, x_err=0.0):
    """``pair + x (+ x_err)`` as an unevaluated pair, ``x`` added without error."""
    s, q = _two_sum(pair[0], x)
    return s, pair[1] + q + x_err


def _dot2(a: np.ndarray, x: np.ndarray, a_split=None) -> tuple[np.ndarray, np.ndarray]:
    """``a @ x`` (real, (r, N) times (N, k)) as an unevaluated pair (``Dot2``)."""
    split = None if a_split is None else (a_split[0][:, :, None], a_split[1][:, :, None])
    products, errors = _two_product(a[:, :, None], x[None, :, :], split)
    return _sum2(products, errors)


def compensated_matmul(a: np.ndarray, x: np.ndarray, add: np.ndarray | None = None) -> np.ndarray:
    """``a @ x (+ add)`` for real ``a`` (r, N) and ``x`` (N, k), as accurate as in twice the
    working precision (``Dot2``): within ``2ε |a x| + (Nε)² |a| |x|`` of the exact value."""
    pair = _dot2(a, x)
    if add is not None:
        pair = _add(pair, add)
    return pair[0] + pair[1]


def _renormalise(hi: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``hi + lo`` as ``(s, e)`` with ``s = fl(hi + lo)``, exactly, for complex arrays."""
    re, re_err = _two_sum(hi.real, lo.real)
    im, im_err = _two_sum(hi.imag, lo.imag)
    return re + 1j * im, re_err + 1j * im_err


# ------------------------------------------------------------------ the Schur form
class SchurForm:
    """``A`` balanced (``A_b = S⁻¹ A S``) and in complex Schur form ``A_b = Z T Zᴴ``, once
    for every ``(B, C, D)`` on it (module docstring). ``A`` must be square, real, finite and
    non-empty."""

    def __init__(self, A: np.ndarray) -> None:
        a, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
        t_real, z_real = scipy.linalg.schur(a)
        t, z = scipy.linalg.rsf2csf(t_real, z_real, check_finite=False)
        self.a: np.ndarray = a
        self.a_split = _split(a)
        self.scale: np.ndarray = np.asarray(scale, dtype=float)
        self.t: np.ndarray = t
        self.z: np.ndarray = z
        self.zh: np.ndarray = z.conj().T
        #: Eigenvalues of ``A`` (the diagonal of ``T``), rad/s.
        self.poles: np.ndarray = np.diag(t).copy()
        self._diag = np.diag_indices(a.shape[0])
        # -T in Fortran order, whose diagonal each solve overwrites with jω - t_kk.
        self._work = np.asfortranarray(-t)
        (self._trtrs,) = scipy.linalg.get_lapack_funcs(("trtrs",), (self._work,))

    @property
    def n(self) -> int:
        return self.a.shape[0]

    def shifted_solve(self, omega: float, rhs: np.ndarray, trans: int = 0) -> np.ndarray:
        """``(jωI - T)⁻¹ rhs`` (``trans = 2``: ``(jωI - T)⁻ᴴ rhs``), a triangular solve."""
        self._work[self._diag] = 1j * omega - self.poles
        x, info = self._trtrs(self._work, rhs, lower=0, trans=trans)
        if info > 0:
            raise np.linalg.LinAlgError(f"jω - λ = 0 at ω = {omega!r}: a pole on the axis")
        return x

    def solve(self, omega: float, rhs: np.ndarray) -> np.ndarray:
        """``(jωI - A_b)⁻¹ rhs`` through (1)."""
        return self.z @ self.shifted_solve(omega, self.zh @ rhs)

    def block(self, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> SchurBlock:
        """The system ``(A, B, C, D)`` on this form."""
        return SchurBlock(self, B, C, D)


@dataclass(frozen=True)
class Accurate:
    """:meth:`SchurBlock.accurate` at one frequency.

    Attributes
    ----------
    sigma
        ``σ̄(G(jω))`` by iterative refinement (of the exact data when ``converged``).
    plain
        ``σ̄(G(jω))`` by (1) alone, as the level-set iteration evaluates it.
    converged
        The refinement converged: ``sigma`` is correct to a few units of ``ε``. Otherwise
        ``G(jω)`` is not determined in double precision and ``sigma`` is only the last iterate.
    condition
        Relative normwise condition number of ``σ̄(G(jω))``: a relative change ``δ`` of each of
        ``A, B, C, D`` (in norm) changes it by about ``condition · δ`` relative.
    """

    sigma: float
    plain: float
    converged: bool
    condition: float

    @property
    def plain_error(self) -> float:
        """Relative error of the plain evaluation, ``|plain - sigma| / sigma``."""
        return abs(self.plain - self.sigma) / self.sigma if self.sigma > 0 else 0.0


class SchurBlock:
    """``G(s) = C (sI - A)⁻¹ B + D`` on a :class:`SchurForm` of ``A``: frequency responses by
    (1), plain (:meth:`sigma_maxes`) or refined (:meth:`accurate`)."""

    def __init__(
        self, form: SchurForm, B: np.ndarray, C: np.ndarray, D: np.ndarray, refine: bool = False
    ) -> None:
        self.form = form
        self.b = B / form.scale[:, None]
        self.c = C * form.scale[None, :]
        self.d = D
        self.bz = form.zh @ self.b
        self.cz = self.c @ form.z
        #: Plain evaluations take one step of fixed-precision iterative refinement (the
        #: residual in float64, the correction by (1)); see :meth:`refined`.
        self.refine = refine
        self._accurate: dict[float, Accurate] = {}

    def refined(self) -> SchurBlock:
        """This block with one refinement step in every plain evaluation: the result is
        then backward stable entry by entry (Skeel, Math. Comp. 35, 1980), as an LU solve
        with pivoting usually is, where (1) alone is so only in norm; about three times the
        cost of (1)."""
        block = copy.copy(self)
        block.refine = True
        block._accurate = self._accurate  # accurate values do not depend on the plain ones
        return block

    def _solve(self, omega: float) -> np.ndarray:
        """``(jωI - T)⁻¹ Zᴴ S⁻¹B``, with one refinement step when :attr:`refine`."""
        form = self.form
        y = form.shifted_solve(omega, self.bz)
        if self.refine:
            x = form.z @ y
            residual = self.b - (1j * omega * x - form.a @ x)
            y = y + form.shifted_solve(omega, form.zh @ residual)
        return y

    def responses(self, omega: np.ndarray) -> np.ndarray:
        """``G(jω)`` by (1) at each ``ω`` of ``omega`` (``D`` where ``ω`` is infinite), shape
        ``(len, p, m)``."""
        omega = np.asarray(omega, dtype=float).reshape(-1)
        out = np.empty((omega.size, *self.d.shape), dtype=complex)
        for k, w in enumerate(omega):
            if np.isfinite(w):
                out[k] = self.cz @ self._solve(float(w)) + self.d
            else:
                out[k] = self.d
        return out

    def sigma_maxes(self, omega: np.ndarray) -> np.ndarray:
        """``σ̄(G(jω))`` by (1) at each ``ω`` of ``omega``."""
        g = self.responses(omega)
        if g.shape[1] == 0 or g.shape[2] == 0:
            return np.zeros(g.shape[0])
        return np.linalg.svd(g, compute_uv=False)[:, 0]

    def sigma_max(self, omega: float) -> float:
        """``σ̄(G(jω))`` by (1) at one finite ``ω`` (the scalar searches' fast path)."""
        g = self.cz @ self._solve(omega) + self.d
        return float(np.linalg.svd(g, compute_uv=False)[0]) if g.size else 0.0

    def _residual(self, omega: float, x: np.ndarray) -> np.ndarray:
        """``S⁻¹B - (jωI - A_b) x`` in compensated arithmetic, each part one unevaluated
        sum: real part ``A_b Re x + b + ω Im x``, imaginary part ``A_b Im x - ω Re x``."""
        m = x.shape[1]
        xr, xi = x.real, x.imag
        s, e = _dot2(self.form.a, np.hstack([xr, xi]), self.form.a_split)
        wxi, e_i = _two_product(np.full_like(xi, omega), xi)
        wxr, e_r = _two_product(np.full_like(xr, -omega), xr)
        re = _add(_add((s[:, :m], e[:, :m]), self.b), wxi, e_i)
        im = _add((s[:, m:], e[:, m:]), wxr, e_r)
        return (re[0] + re[1]) + 1j * (im[0] + im[1])

    def accurate(self, omega: float) -> Accurate:
        """``σ̄(G(jω))`` by iterative refinement with compensated residuals (module
        docstring), its plain value (by (1)) and its condition number. The corrections are
        solved with an LU factorisation of ``jωI - A_b`` (partial pivoting keeps the
        backward error small entry by entry, where the Schur form's is small only in norm,
        so the refinement converges on realisations (1) evaluates poorly), and the iterate is
        kept as an unevaluated sum ``x + x_lo``, so that ``C x`` stays accurate when it
        cancels."""
        if not np.isfinite(omega):
            s = float(np.linalg.norm(self.d, 2)) if self.d.size else 0.0
            return Accurate(s, s, True, 1.0)
        omega = float(omega)
        if omega not in self._accurate:
            self._accurate[omega] = self._refine(omega)
        return self._accurate[omega]

    def _refine(self, omega: float) -> Accurate:
        """:meth:`accurate` at a finite ``ω`` (not cached)."""
        form = self.form
        plain = float(np.linalg.norm(self.cz @ form.shifted_solve(omega, self.bz) + self.d, 2))
        shifted = 1j * omega * np.eye(form.n) - form.a
        factors = scipy.linalg.lu_factor(shifted, check_finite=False)
        x = scipy.linalg.lu_solve(factors, self.b.astype(complex), check_finite=False)
        x_lo = np.zeros_like(x)
        converged, previous = False, np.inf
        with np.errstate(over="ignore", invalid="ignore"):
            for _ in range(REFINE_STEPS):
                r = self._residual(omega, x) - shifted @ x_lo
                dx = scipy.linalg.lu_solve(factors, r, check_finite=False)
                size = float(np.linalg.norm(dx) / np.linalg.norm(x)) if np.any(x) else 0.0
                if not np.isfinite(size):
                    break
                x, x_lo = _renormalise(x, x_lo + dx)
                # A correction of 4ε leaves an error of about 4ε · cond · ε in x + x_lo.
                if size <= REFINE_STOP * EPS:
                    converged = True
                    break
                if size > REFINE_CONTRACTION * previous:
                    break
                previous = size
            g = self._output(x, x_lo)
        if not np.all(np.isfinite(g)):
            return Accurate(plain, plain, False, np.inf)
        u, sv, vh = np.linalg.svd(g)
        sigma = float(sv[0])
        x_total = x + x_lo
        return Accurate(
            sigma, plain, converged, self._condition(omega, x_total, u[:, 0], vh[0], sigma)
        )

    def _output(self, x: np.ndarray, x_lo: np.ndarray) -> np.ndarray:
        """``C (x + x_lo) + D`` in compensated arithmetic."""
        m = x.shape[1]
        s, e = _dot2(self.c, np.hstack([x.real, x.imag]))
        lo = self.c @ x_lo
        re = _add(_add((s[:, :m], e[:, :m]), self.d), lo.real)
        im = _add((s[:, m:], e[:, m:]), lo.imag)
        return (re[0] + re[1]) + 1j * (im[0] + im[1])

    def _condition(self, omega, x, u, v, sigma) -> float:
        """``(‖y‖ ‖A_b‖ ‖x v‖ + ‖y‖ ‖B‖ + ‖C‖ ‖x v‖ + ‖D‖) / σ̄`` with ``x v = (jωI - A_b)⁻¹ B v``
        and ``y = (jωI - A_b)⁻ᴴ Cᴴ u``: first-order perturbation of ``uᴴ G v`` (norms 2 for
        vectors, Frobenius for matrices)."""
        if sigma <= 0:
            return 1.0
        form = self.form
        xv = x @ v
        y = form.z @ form.shifted_solve(omega, form.zh @ (self.c.T @ u.conj()), trans=2)
        ny, nx = float(np.linalg.norm(y)), float(np.linalg.norm(xv))
        total = ny * np.linalg.norm(form.a) * nx + ny * np.linalg.norm(self.b)
        total += np.linalg.norm(self.c) * nx + np.linalg.norm(self.d)
        return float(total / sigma)
