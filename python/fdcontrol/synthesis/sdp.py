"""A Schur-complement primal-dual interior-point method for the LMI problems of (12).

Problem (Clarabel's form, :mod:`fdcontrol.synthesis.conic`): ``min qᵀx`` s.t.
``s = b - A x ∈ K``, ``K`` a product of nonnegative orthants and PSD cones in ``svec``
layout (upper triangle column by column, off-diagonals times ``√2``). Its dual is
``max -bᵀz`` s.t. ``Aᵀz + q = 0``, ``z ∈ K``.

Method: infeasible-start path following with the Nesterov-Todd scaling and Mehrotra's
predictor-corrector (Vandenberghe, "The CVXOPT linear and quadratic cone program solvers",
2010, sections 2-4; Todd, Toh & Tütüncü, SIAM J. Optim. 8(3), 1998). Each Newton step is
reduced to the Schur complement ``M Δx = r``, ``M = Aᵀ H A``, ``H(U) = W⁻¹ U W⁻¹`` per PSD
block, and ``M`` is formed from the sparse symmetric matrices ``Fᵢ = smat(A[:, i])`` of each
block: ``Mᵢⱼ = tr(Fᵢ W⁻¹ Fⱼ W⁻¹)`` costs one sparse-dense product ``Fⱼ W⁻¹``, one dense
product by ``W⁻¹`` and a sparse-dense ``Gᵀ T`` per block. For the paper plant's region
design (306 variables, blocks of sides 29, 20, 20, 40) that makes a step several times
cheaper than Clarabel's, whose KKT system holds the dense ``(k(k+1)/2)²`` scaling block of
each cone (``benchmarks/bench_region.py`` times both).

No infeasibility certificates: a problem it does not solve to the tolerances is reported
as not solved (``status`` ``"NotSolved"`` or ``"NumericalError"``), and the caller falls
back to Clarabel (:func:`fdcontrol.synthesis.conic.solve_lmi12`), which classifies it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from fdcontrol.analysis.norms import single_threaded_blas
from fdcontrol.synthesis.affine import upper_colmajor

SQRT2 = np.sqrt(2.0)
#: Tolerances (relative primal and dual residuals and duality gap) of a solved problem.
TOL = 1e-8
#: Looser tolerances reported as ``"AlmostSolved"`` when the iterations stall before ``TOL``
#: (then the primal-feasible iterate within them of least objective is returned).
TOL_INACCURATE = 5e-5
#: Iterations without progress after which a problem within ``TOL_INACCURATE`` stops.
STALL = 3
#: Iterations without progress after which any problem stops (as not solved).
NO_PROGRESS = 12
#: Iteration limit.
MAX_ITER = 60
#: Rounds of iterative refinement of each Newton step on the Schur system.
REFINE = 2
#: A list to append ``(iteration, qᵀx, -bᵀz, primal residual, dual residual, gap)`` to
#: at every iteration (relative measures; for benchmarks and diagnosis), or ``None``.
TRACE: list | None = None
#: Fraction of the step to the boundary of the cone taken.
STEP = 0.98


@dataclass(frozen=True)
class _Block:
    """One PSD cone: its rows, side ``k``, the columns of ``A`` that enter it, and the
    matrices ``Fᵢ`` of those columns as ``gt`` (``(vec Fᵢ)ᵀ`` as rows, ``mⱼ x k²``) and, per
    chunk ``[lo, hi)`` of the columns, ``stack`` (rows ``(a, i)``, columns ``b``:
    ``Fᵢ[a, b]``, ``k (hi - lo) x k``)."""

    rows: slice
    k: int
    cols: np.ndarray
    gt: sp.csr_matrix
    chunks: tuple[tuple[int, int, sp.csr_matrix], ...]
    iu: tuple[np.ndarray, np.ndarray]
    scale: np.ndarray
    flat: np.ndarray  # indices of the block's (cols x cols) entries in the flat nx x nx M


@dataclass(frozen=True)
class SdpResult:
    """The solution: ``x``, the slack ``s = b - A x`` and the dual ``z``, Clarabel's status
    names (``"Solved"``, ``"AlmostSolved"``, ``"NotSolved"``, ``"NumericalError"``), the
    iterations, seconds, and the objective ``qᵀx``."""

    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    status: str
    iterations: int
    solve_seconds: float
    objective: float


def _block(a: sp.csc_matrix, start: int, k: int, chunk: int) -> _Block:
    nx = a.shape[1]
    size = k * (k + 1) // 2
    rows = slice(start, start + size)
    sub = a[rows, :].tocoo()
    cols, local = np.unique(sub.col, return_inverse=True)
    i, j = upper_colmajor(k)
    r, c = i[sub.row], j[sub.row]
    off = r != c
    v = np.where(off, sub.data / SQRT2, sub.data)
    rr = np.concatenate([r, c[off]])
    cc = np.concatenate([c, r[off]])
    ll = np.concatenate([local, local[off]])
    vv = np.concatenate([v, v[off]])
    m = cols.size
    gt = sp.csr_matrix((vv, (ll, rr * k + cc)), shape=(m, k * k))
    step = max(1, chunk // (k * k))
    chunks = []
    for lo in range(0, m, step):
        hi = min(m, lo + step)
        sel = (ll >= lo) & (ll < hi)
        stack = sp.csr_matrix(
            (vv[sel], (rr[sel] * (hi - lo) + ll[sel] - lo, cc[sel])), shape=(k * (hi - lo), k)
        )
        chunks.append((lo, hi, stack))
    flat = (cols[:, None] * nx + cols[None, :]).reshape(-1)
    scale = np.where(i == j, 1.0, SQRT2)
    return _Block(rows, k, cols, gt, tuple(chunks), (i, j), scale, flat)


def _smat(v: np.ndarray, blk: _Block) -> np.ndarray:
    i, j = blk.iu
    m = np.zeros((blk.k, blk.k))
    m[i, j] = v / blk.scale
    m[j, i] = m[i, j]
    return m


def _svec(m: np.ndarray, blk: _Block) -> np.ndarray:
    i, j = blk.iu
    return blk.scale * (m[i, j] + m[j, i]) / 2.0


@dataclass
class _Scaling:
    """Nesterov-Todd scaling of one PSD block: ``W = R Rᵀ``, ``W Z W = S``,
    ``R⁻¹ S R⁻ᵀ = Rᵀ Z R = diag(lam)``."""

    R: np.ndarray
    Rinv: np.ndarray
    Winv: np.ndarray
    lam: np.ndarray


def _nt(s_mat: np.ndarray, z_mat: np.ndarray) -> _Scaling:
    ls = np.linalg.cholesky(s_mat)
    lz = np.linalg.cholesky(z_mat)
    u, lam, vt = np.linalg.svd(lz.T @ ls)
    r = ls @ vt.T / np.sqrt(lam)
    rinv = (u.T @ lz.T) / np.sqrt(lam)[:, None]
    winv = rinv.T @ rinv
    return _Scaling(r, rinv, (winv + winv.T) / 2.0, lam)


def _schur_block(blk: _Block, winv: np.ndarray) -> np.ndarray:
    """``Mᵢⱼ = tr(Fᵢ W⁻¹ Fⱼ W⁻¹)`` over the block's columns (``mⱼ x mⱼ``): per chunk of
    columns ``i``, ``Fᵢ W⁻¹`` (sparse-dense, rows ``(a, i)``), ``W⁻¹ Fᵢ W⁻¹`` (one product
    by ``W⁻¹``, laid out ``[b, (i, c)]``), then ``M[:, i] = Gᵀ vec(W⁻¹ Fᵢ W⁻¹)``."""
    k, m = blk.k, blk.cols.size
    out = np.empty((m, m))
    for lo, hi, stack in blk.chunks:
        u = np.asarray(stack @ winv).reshape(k, (hi - lo) * k)  # [a, (i, c)]
        t = (winv @ u).reshape(k, hi - lo, k).transpose(0, 2, 1)  # [b, c, i]
        out[:, lo:hi] = blk.gt @ t.reshape(k * k, hi - lo)
    return (out + out.T) / 2.0


class _Cones:
    """The cones of ``K`` in row order: nonnegative rows and PSD blocks."""

    def __init__(self, a: sp.csc_matrix, cones: list[tuple[str, int]], chunk: int):
        self.lin: list[np.ndarray] = []
        self.blocks: list[_Block] = []
        start = 0
        for kind, size in cones:
            if kind == "nonneg":
                self.lin.append(np.arange(start, start + size))
                start += size
            else:
                blk = _block(a, start, size, chunk)
                self.blocks.append(blk)
                start += size * (size + 1) // 2
        self.lin_rows = np.concatenate(self.lin) if self.lin else np.zeros(0, dtype=int)
        self.a_lin = a[self.lin_rows, :]
        self.degree = self.lin_rows.size + sum(b.k for b in self.blocks)
        self.nrows = start

    def identity(self) -> np.ndarray:
        e = np.zeros(self.nrows)
        e[self.lin_rows] = 1.0
        for blk in self.blocks:
            e[blk.rows] = _svec(np.eye(blk.k), blk)
        return e

    def shift_inside(self, v: np.ndarray) -> np.ndarray:
        """``v`` plus a multiple of the identity per cone, its smallest eigenvalue >= 1."""
        out = v.copy()
        lin = out[self.lin_rows]
        out[self.lin_rows] = lin + max(0.0, 1.0 - float(lin.min(initial=np.inf)))
        for blk in self.blocks:
            m = _smat(v[blk.rows], blk)
            low = float(np.linalg.eigvalsh(m)[0])
            out[blk.rows] = _svec(m + max(0.0, 1.0 - low) * np.eye(blk.k), blk)
        return out


def _max_step(lam: np.ndarray, ds_scaled: np.ndarray) -> float:
    """Largest ``α <= 1`` with ``diag(lam) + α ds_scaled ⪰ 0``."""
    d = 1.0 / np.sqrt(lam)
    low = float(np.linalg.eigvalsh(d[:, None] * ds_scaled * d[None, :])[0])
    return 1.0 if low >= -1.0 else -1.0 / low


class _Iterate:
    """``x, s, z`` with the scalings and the Schur matrix at the current point."""

    def __init__(self, cones: _Cones, x, s, z):
        self.cones, self.x, self.s, self.z = cones, x, s, z
        c = cones
        self.lin_s, self.lin_z = s[c.lin_rows], z[c.lin_rows]
        self.nt = [_nt(_smat(s[b.rows], b), _smat(z[b.rows], b)) for b in c.blocks]

    def schur(self, nx: int) -> np.ndarray:
        c = self.cones
        m = np.zeros((nx, nx))
        flat = m.reshape(-1)
        if c.lin_rows.size:
            al = c.a_lin
            m += (al.T @ al.multiply((self.lin_z / self.lin_s)[:, None])).toarray()
        for blk, sc in zip(c.blocks, self.nt, strict=True):
            flat[blk.flat] += _schur_block(blk, sc.Winv).reshape(-1)
        return m

    def h(self, v: np.ndarray) -> np.ndarray:
        """``H(v)``: ``W⁻¹ V W⁻¹`` per PSD block, ``(z/s) v`` on the nonnegative rows."""
        c = self.cones
        out = np.zeros_like(v)
        out[c.lin_rows] = v[c.lin_rows] * self.lin_z / self.lin_s
        for blk, sc in zip(c.blocks, self.nt, strict=True):
            out[blk.rows] = _svec(sc.Winv @ _smat(v[blk.rows], blk) @ sc.Winv, blk)
        return out

    def rc(self, sigma_mu: float, corr: tuple | None) -> np.ndarray:
        """``R_c`` of ``Δs + W Δz W = R_c``: centring at ``σμ`` with Mehrotra's correction
        from the affine step ``corr = (Δs_a, Δz_a)``."""
        c = self.cones
        out = np.zeros(c.nrows)
        ls, lz = self.lin_s, self.lin_z
        lin = sigma_mu - ls * lz
        if corr is not None:
            lin = lin - corr[0][c.lin_rows] * corr[1][c.lin_rows]
        out[c.lin_rows] = lin / lz
        for blk, sc in zip(c.blocks, self.nt, strict=True):
            e = np.diag(sigma_mu - sc.lam**2)
            if corr is not None:
                p = sc.Rinv @ _smat(corr[0][blk.rows], blk) @ sc.Rinv.T
                q = sc.R.T @ _smat(corr[1][blk.rows], blk) @ sc.R
                e = e - (p @ q + q @ p) / 2.0
            d = e / ((sc.lam[:, None] + sc.lam[None, :]) / 2.0)
            out[blk.rows] = _svec(sc.R @ d @ sc.R.T, blk)
        return out

    def steps(self, ds: np.ndarray, dz: np.ndarray) -> tuple[float, float]:
        """Largest primal and dual steps (at most 1) that stay in the cone."""
        c = self.cones
        ap = ad = 1.0
        if c.lin_rows.size:
            for v, dv in ((self.lin_s, ds[c.lin_rows]), (self.lin_z, dz[c.lin_rows])):
                neg = dv < 0
                a = float(np.min(-v[neg] / dv[neg])) if neg.any() else 1.0
                if v is self.lin_s:
                    ap = min(ap, a)
                else:
                    ad = min(ad, a)
        for blk, sc in zip(c.blocks, self.nt, strict=True):
            p = sc.Rinv @ _smat(ds[blk.rows], blk) @ sc.Rinv.T
            q = sc.R.T @ _smat(dz[blk.rows], blk) @ sc.R
            ap = min(ap, _max_step(sc.lam, (p + p.T) / 2.0))
            ad = min(ad, _max_step(sc.lam, (q + q.T) / 2.0))
        return ap, ad


def _factor(m: np.ndarray):
    """Cholesky factor of the Schur matrix ``m`` after a diagonal equilibration (a tiny
    regularisation keeps it positive definite when ``A`` is nearly rank deficient)."""
    scale = 1.0 / np.sqrt(np.maximum(np.diag(m), 1e-300))
    ms = scale[:, None] * m * scale[None, :]
    diag = np.diag_indices_from(ms)
    for reg in (1e-13, 1e-11, 1e-9, 1e-7):
        shifted = ms.copy()
        shifted[diag] += reg
        try:
            return scale, scipy.linalg.cho_factor(shifted, check_finite=False)
        except np.linalg.LinAlgError:
            continue
    raise np.linalg.LinAlgError("the Schur complement is not positive definite")


def _solve_factored(factor, rhs: np.ndarray) -> np.ndarray:
    scale, cho = factor
    return scale * scipy.linalg.cho_solve(cho, scale * rhs, check_finite=False)


def solve(
    a: sp.spmatrix,
    b: np.ndarray,
    q: np.ndarray,
    cones: list[tuple[str, int]],
    *,
    x0: np.ndarray | None = None,
    path: list | None = None,
    tol: float = TOL,
    max_iter: int = MAX_ITER,
    chunk: int = 4_000_000,
) -> SdpResult:
    """``min qᵀx`` s.t. ``b - A x ∈ K`` (module docstring); ``cones`` as ``("psd", side)``
    and ``("nonneg", rows)`` in row order.

    ``x0``: a warm start, used when ``b - A x0`` is strictly inside ``K`` (then the first
    iterate is primal feasible, with ``z = (b - A x0)⁻¹`` per cone, on the central path of
    ``μ = 1``); otherwise the cold start. ``path``: a list to which ``(qᵀx, x)`` of every
    primal-feasible iterate (relative residual at most ``tol``) is appended. ``chunk`` bounds
    the doubles of one dense intermediate of the Schur complement (memory)."""
    with single_threaded_blas():
        return _solve(a, b, q, cones, x0, path, tol, max_iter, chunk)


def _warm(c: _Cones, a, b, x0) -> tuple[np.ndarray, np.ndarray] | None:
    """``(s, z)`` of the warm start ``x0``, or ``None`` if ``b - A x0`` is not inside."""
    s = b - a @ x0
    z = np.zeros_like(s)
    lin = s[c.lin_rows]
    if lin.size and not np.all(lin > 0):
        return None
    z[c.lin_rows] = 1.0 / lin
    for blk in c.blocks:
        try:
            low = np.linalg.cholesky(_smat(s[blk.rows], blk))
        except np.linalg.LinAlgError:
            return None
        inv = scipy.linalg.cho_solve((low, True), np.eye(blk.k))
        z[blk.rows] = _svec(inv, blk)
    return s, z


def _newton(c: _Cones, a, at, x, s, z, rp, rd) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """One predictor-corrector step: ``(dx, ds, dz, α)`` with ``α`` the common step length
    (:data:`STEP` of the way to the boundary, at most 1)."""
    point = _Iterate(c, x, s, z)
    factor = _factor(point.schur(a.shape[1]))

    def direction(rc):
        hr = point.h(rc + rp)
        rhs = -rd - at @ hr
        dx = _solve_factored(factor, rhs)
        for _ in range(REFINE):
            dx = dx - _solve_factored(factor, at @ point.h(a @ dx) - rhs)
        return dx, -rp - a @ dx, point.h(a @ dx) + hr

    mu = float(s @ z) / c.degree
    _, dsa, dza = direction(point.rc(0.0, None))
    apa, ada = point.steps(dsa, dza)
    mu_a = float((s + apa * dsa) @ (z + ada * dza)) / c.degree
    sigma = min(1.0, max(0.0, mu_a / mu)) ** 3
    dx, ds, dz = direction(point.rc(sigma * mu, (dsa, dza)))
    alpha = min(1.0, STEP * min(point.steps(ds, dz)))
    return dx, ds, dz, alpha


def _solve(a, b, q, cones, x0, path, tol, max_iter, chunk) -> SdpResult:
    t0 = time.perf_counter()
    a = sp.csc_matrix(a)
    b, q = np.asarray(b, dtype=float), np.asarray(q, dtype=float)
    c = _Cones(a, cones, chunk)
    at = a.T.tocsr()
    x, s, z = np.zeros(a.shape[1]), c.shift_inside(b), c.identity()
    warm = None if x0 is None else _warm(c, a, b, np.asarray(x0, dtype=float))
    if warm is not None:
        x, (s, z) = np.asarray(x0, dtype=float), warm
    nb, nq = 1.0 + np.linalg.norm(b), 1.0 + np.linalg.norm(q)
    best, least, lowest = (np.inf, x, s, z), np.inf, (np.inf, x, s, z)
    since_best = since_least = iterations = 0
    status = "NotSolved"
    for it in range(1, max_iter + 1):
        iterations = it
        rp, rd = a @ x + s - b, at @ z + q
        pcost, dcost = float(q @ x), float(-b @ z)
        rgap = min(float(s @ z), abs(pcost - dcost)) / max(1.0, min(abs(pcost), abs(dcost)))
        pres, dres = np.linalg.norm(rp) / nb, np.linalg.norm(rd) / nq
        worst = max(pres, dres, rgap)
        if TRACE is not None:
            TRACE.append((it, pcost, dcost, pres, dres, rgap))
        if path is not None and pres <= tol:
            path.append((pcost, x))
        since_best = 0 if worst < best[0] else since_best + 1
        if since_best == 0:
            best = (worst, x, s, z)
        if pres <= tol and worst <= TOL_INACCURATE and pcost < lowest[0]:
            lowest = (pcost, x, s, z)
        # progress: residuals or complementarity still falling (the objective gap can grow
        # while the dual residual is not yet small).
        progress = max(pres, dres, float(s @ z) / max(1.0, abs(pcost)))
        since_least = 0 if progress < 0.9 * least else since_least + 1
        least = min(least, progress)
        if (since_best >= STALL and best[0] <= TOL_INACCURATE) or since_least >= NO_PROGRESS:
            break
        if worst <= tol:
            status = "Solved"
            break
        try:
            dx, ds, dz, alpha = _newton(c, a, at, x, s, z, rp, rd)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            status = "NumericalError"
            break
        if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dz))):
            status = "NumericalError"
            break
        x, s, z = x + alpha * dx, s + alpha * ds, z + alpha * dz
    if status != "Solved" and best[0] <= TOL_INACCURATE:
        # the primal-feasible iterate within the loose tolerances of least objective
        status = "AlmostSolved"
        best = lowest if lowest[0] < np.inf else best
    _, x, s, z = best
    return SdpResult(
        x=x,
        s=s,
        z=z,
        status=status,
        iterations=iterations,
        solve_seconds=time.perf_counter() - t0,
        objective=float(q @ x),
    )
