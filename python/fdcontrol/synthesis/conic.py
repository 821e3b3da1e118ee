"""LMI (12) built directly as a sparse conic problem for Clarabel, assembled once per plant.

:func:`solve_lmi12` here has the signature, options and result of
:func:`fdcontrol.synthesis.lmi.solve_lmi12` (the cvxpy path; see its module docstring for the
blocks ``𝒜, ℬ, 𝒞, 𝒟, 𝒳`` of (12) and the pole-region LMIs) but skips cvxpy: every LMI is an
affine map of the stacked variable vector, computed by sparse linear algebra on each
variable's basis and kept in a per-plant cache, so a second solve on the same plant (the
back-off after the γ minimisation, a γ or pole-region sweep) only stacks cached rows, drops
the columns of variables that are fixed, and changes the objective and a few entries of ``b``.

Conic form (Clarabel): ``min qᵀx`` s.t. ``A x + s = b``, ``s ∈ K``. A symmetric LMI
``S(x) = S₀ + Σ xᵢ Sᵢ ⪰ 0`` is ``s = svec S(x)``, i.e. ``b = svec S₀`` and the columns of
``-A`` are ``svec Sᵢ``, with Clarabel's ``PSDTriangleConeT`` convention: the upper triangle
stacked column by column, off-diagonal entries scaled by ``√2`` (checked in the tests).

Matrices are vectorised column-major, ``vec(L M R) = (Rᵀ ⊗ L) vec(M)``; a symmetric variable
is its lower triangle through the duplication matrix ``vec X = 𝒟ₙ vech X``.

:func:`gamma_min_eliminated` is the eliminated (projection-lemma) form of the H∞ LMI in
``X, Y`` and γ only (Gahinet & Apkarian, Int. J. Robust Nonlinear Control 4, 1994): with
``w = [d; f]``, ``z_all = [z; e]``, ``v = [u; r]``, ``e = r - f``, T_inf (9) is the standard
problem ``B1 = [Bd Bf]``, ``B2 = [B 0]``, ``C1 = [Cz; 0]``, ``D11 = [[Dzd, 0], [0, -I]]``,
``D12 = [[Dz, 0], [0, I]]``, ``C2 = C``, ``D21 = [Dd Df]``, ``D22 = 0``; a (proper,
full-order) controller with ``‖T_inf‖∞ < γ`` exists iff for some symmetric ``X, Y``

* ``W_Xᵀ [[A X + X Aᵀ, X C1ᵀ, B1], [C1 X, -γI, D11], [B1ᵀ, D11ᵀ, -γI]] W_X < 0``,
  ``W_X = diag(N_X, I)``, ``N_X`` a basis of ``ker [B2ᵀ D12ᵀ]``;
* ``W_Yᵀ [[Aᵀ Y + Y A, Y B1, C1ᵀ], [B1ᵀ Y, -γI, D11ᵀ], [C1, D11, -γI]] W_Y < 0``,
  ``W_Y = diag(N_Y, I)``, ``N_Y`` a basis of ``ker [C2 D21]``;
* ``[[X, I], [I, Y]] >= 0``.

``X`` and ``Y`` are the ``X`` (in ``A X + B C̃``) and ``Y`` (in ``Y A + B̃y C``) of (12).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, field

import clarabel
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from fdcontrol.errors import InfeasibleError, ParameterError, SynthesisError
from fdcontrol.synthesis import time_base as discrete
from fdcontrol.synthesis.lmi import LmiPlant, LmiSolution, PoleRegion, generalized_plant

__all__ = [
    "clear_cache",
    "gamma_min_eliminated",
    "solve_lmi12",
    "svec",
    "svec_operator",
]

_SQRT2 = np.sqrt(2.0)

#: Clarabel statuses accepted as a solution, and the (cvxpy) status names reported for them.
_ACCEPTED = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate"}
#: Clarabel statuses that carry a certificate of primal infeasibility.
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")


# --------------------------------------------------------------------------------------------
# Affine matrix expressions over a stacked variable vector
# --------------------------------------------------------------------------------------------


class _Affine:
    """``M(x) = const + mat(op @ x)`` (column-major ``mat``), ``op`` sparse ``(r c) x nvar``."""

    __slots__ = ("const", "op")

    def __init__(self, op: sp.spmatrix, const: np.ndarray):
        self.op = sp.csr_matrix(op)
        self.const = np.asarray(const, dtype=float)

    @property
    def shape(self) -> tuple[int, int]:
        return self.const.shape

    def __add__(self, other: _Affine | np.ndarray) -> _Affine:
        if isinstance(other, _Affine):
            return _Affine(self.op + other.op, self.const + other.const)
        return _Affine(self.op, self.const + other)

    def __radd__(self, other: np.ndarray) -> _Affine:
        return self + other

    def __sub__(self, other: _Affine | np.ndarray) -> _Affine:
        return self + (-other)

    def __rsub__(self, other: np.ndarray) -> _Affine:
        return (-self) + other

    def __neg__(self) -> _Affine:
        return _Affine(-self.op, -self.const)

    def __mul__(self, scalar: float) -> _Affine:
        return _Affine(self.op * float(scalar), self.const * float(scalar))

    __rmul__ = __mul__

    def lmul(self, left: np.ndarray) -> _Affine:
        """``L M``: ``vec(L M) = (I ⊗ L) vec M``."""
        cols = self.shape[1]
        kron = sp.kron(sp.identity(cols, format="csr"), sp.csr_matrix(left), format="csr")
        return _Affine(kron @ self.op, left @ self.const)

    def rmul(self, right: np.ndarray) -> _Affine:
        """``M R``: ``vec(M R) = (Rᵀ ⊗ I) vec M``."""
        rows = self.shape[0]
        kron = sp.kron(sp.csr_matrix(right.T), sp.identity(rows, format="csr"), format="csr")
        return _Affine(kron @ self.op, self.const @ right)

    @property
    def T(self) -> _Affine:
        """``Mᵀ``: a row permutation of ``op`` (the commutation matrix)."""
        r, c = self.shape
        k = np.arange(r * c)
        return _Affine(self.op[(k // c) + (k % c) * r], self.const.T)


def _zero(shape: tuple[int, int], nvar: int) -> _Affine:
    return _Affine(sp.csr_matrix((shape[0] * shape[1], nvar)), np.zeros(shape))


def _const(m: np.ndarray, nvar: int) -> _Affine:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    return _Affine(sp.csr_matrix((m.size, nvar)), m)


def _bmat(blocks: list[list[_Affine | np.ndarray | None]], nvar: int) -> _Affine:
    """Block matrix of affine expressions, constant matrices or ``None`` (zero blocks)."""

    def shape_of(b):
        return b.shape if b is not None else None

    heights = [next(shape_of(b)[0] for b in row if b is not None) for row in blocks]
    widths = [
        next(shape_of(row[j])[1] for row in blocks if row[j] is not None)
        for j in range(len(blocks[0]))
    ]
    n_rows, n_cols = sum(heights), sum(widths)
    r_off, c_off = np.cumsum([0, *heights]), np.cumsum([0, *widths])
    const = np.zeros((n_rows, n_cols))
    rows, cols, data = [], [], []
    for bi, row in enumerate(blocks):
        for bj, blk in enumerate(row):
            if blk is None:
                continue
            h, w = heights[bi], widths[bj]
            if blk.shape != (h, w):
                raise ValueError(f"block ({bi}, {bj}) has shape {blk.shape}, need {(h, w)}")
            if not isinstance(blk, _Affine):
                const[r_off[bi] : r_off[bi] + h, c_off[bj] : c_off[bj] + w] += blk
                continue
            const[r_off[bi] : r_off[bi] + h, c_off[bj] : c_off[bj] + w] += blk.const
            coo = blk.op.tocoo()
            i, j = coo.row % h, coo.row // h
            rows.append(r_off[bi] + i + (c_off[bj] + j) * n_rows)
            cols.append(coo.col)
            data.append(coo.data)
    if rows:
        op = sp.csr_matrix(
            (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_rows * n_cols, nvar),
        )
    else:
        op = sp.csr_matrix((n_rows * n_cols, nvar))
    return _Affine(op, const)


# --------------------------------------------------------------------------------------------
# svec (Clarabel's PSDTriangleConeT) and the conic rows of an LMI
# --------------------------------------------------------------------------------------------


def _upper_colmajor(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle, column by column."""
    lower_r, lower_c = np.tril_indices(n)  # lower triangle row by row = upper column by column
    return lower_c, lower_r


def svec_operator(n: int) -> sp.csr_matrix:
    """Sparse ``W`` with ``W vec(M) = svec((M + Mᵀ)/2)`` (``vec`` column-major).

    ``svec`` is Clarabel's ``PSDTriangleConeT`` layout: upper triangle column by column,
    off-diagonal entries times ``√2`` (so ``svec(A)ᵀ svec(B) = trace(A B)``).
    """
    i, j = _upper_colmajor(n)
    k = np.arange(i.size)
    off = i != j
    rows = np.concatenate([k, k[off]])
    cols = np.concatenate([i + j * n, (j + i * n)[off]])
    vals = np.where(off, _SQRT2 / 2.0, 1.0)
    data = np.concatenate([vals, vals[off]])
    return sp.csr_matrix((data, (rows, cols)), shape=(i.size, n * n))


def svec(m: np.ndarray) -> np.ndarray:
    """``svec`` of the symmetric part of ``m`` (see :func:`svec_operator`)."""
    m = np.asarray(m, dtype=float)
    i, j = _upper_colmajor(m.shape[0])
    s = (m + m.T) / 2.0
    return np.where(i == j, 1.0, _SQRT2) * s[i, j]


@dataclass(frozen=True)
class _Rows:
    """Conic rows ``s = b0 + margin·bm - A x ∈ cone`` of one constraint."""

    A: sp.csc_matrix
    b0: np.ndarray
    bm: np.ndarray
    cones: tuple[tuple[str, int], ...]  # ("psd", side) or ("nonneg", rows), in row order


def _psd_rows(m: _Affine, margin_coef: float = 0.0) -> _Rows:
    """Rows of ``sym M(x) - margin_coef·margin·I ⪰ 0`` (``margin_coef`` 1 for strict LMIs)."""
    n = m.shape[0]
    w = svec_operator(n)
    return _Rows(
        A=sp.csc_matrix(-(w @ m.op)),
        b0=w @ m.const.ravel(order="F"),
        bm=-margin_coef * svec(np.eye(n)),
        cones=(("psd", n),),
    )


# --------------------------------------------------------------------------------------------
# Variables of (12) and their affine blocks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Layout:
    """Column ranges of the variables in the stacked vector ``x``."""

    slices: dict[str, slice]
    shapes: dict[str, tuple[int, int]]
    symmetric: frozenset[str]
    nvar: int

    @staticmethod
    def build(spec: list[tuple[str, tuple[int, int], bool]]) -> _Layout:
        slices, shapes, sym, off = {}, {}, set(), 0
        for name, shape, is_sym in spec:
            size = shape[0] * (shape[0] + 1) // 2 if is_sym else shape[0] * shape[1]
            slices[name], shapes[name] = slice(off, off + size), shape
            if is_sym:
                sym.add(name)
            off += size
        return _Layout(slices, shapes, frozenset(sym), off)

    def var(self, name: str) -> _Affine:
        """The variable ``name`` as an affine expression (duplication matrix if symmetric)."""
        r, c = self.shapes[name]
        start = self.slices[name].start
        if name in self.symmetric:
            op = _duplication(r)
        else:
            op = sp.identity(r * c, format="csr")
        full = sp.csr_matrix((op.data, op.indices + start, op.indptr), shape=(r * c, self.nvar))
        return _Affine(full, np.zeros((r, c)))

    def scalar_eye(self, name: str, k: int, coef: float = 1.0) -> _Affine:
        """``coef · v · I_k`` for the scalar variable ``v = name``."""
        col = self.slices[name].start
        idx = np.arange(k)
        op = sp.csr_matrix(
            (np.full(k, coef), (idx + idx * k, np.full(k, col))), shape=(k * k, self.nvar)
        )
        return _Affine(op, np.zeros((k, k)))

    def value(self, name: str, x: np.ndarray) -> np.ndarray:
        r, c = self.shapes[name]
        v = x[self.slices[name]]
        if name in self.symmetric:
            return (_duplication(r) @ v).reshape((r, c), order="F")
        return v.reshape((r, c), order="F")


def _duplication(n: int) -> sp.csr_matrix:
    """``𝒟ₙ`` with ``vec X = 𝒟ₙ vech X``, ``vech`` the lower triangle column by column."""
    # vech order: lower triangle column by column = (row >= col), ordered by col then row.
    cols_, rows_ = np.triu_indices(n)  # upper row by row, swapped: lower column by column
    k = np.arange(rows_.size)
    vec_a = rows_ + cols_ * n
    vec_b = cols_ + rows_ * n
    off = rows_ != cols_
    rows = np.concatenate([vec_a, vec_b[off]])
    cols = np.concatenate([k, k[off]])
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n * n, k.size))


def _lmi12_layout(p: LmiPlant) -> _Layout:
    n, nu = p.B.shape
    ny, nf = p.C.shape[0], p.Bf.shape[1]
    return _Layout.build(
        [
            ("X", (n, n), True),
            ("Y", (n, n), True),
            ("A_t", (n, n), False),
            ("By_t", (n, ny), False),
            ("C_t", (nu, n), False),
            ("Cr_t", (nf, n), False),
            ("Dry_t", (nf, ny), False),
            ("D_hat", (nu, ny), False),
            ("g", (1, 1), False),
            ("t", (1, 1), False),
        ]
    )


@dataclass
class _Lmi12Structure:
    """Per-plant cache: the layout, the blocks ``𝒜, 𝒳`` and the rows of each constraint."""

    layout: _Layout
    a_blk: _Affine
    x_blk: _Affine
    rows: dict[tuple, _Rows] = field(default_factory=dict)
    dt: float | None = None


def _lmi12_blocks(p: LmiPlant, lay: _Layout) -> tuple[_Affine, ...]:
    """``𝒜, ℬ, 𝒞, 𝒟, 𝒳`` of (12) (see :mod:`fdcontrol.synthesis.lmi`), affine in ``x``."""
    nv = lay.nvar
    n, nf = p.A.shape[0], p.Bf.shape[1]
    X, Y, D_hat = lay.var("X"), lay.var("Y"), lay.var("D_hat")
    A_t, By_t, C_t = lay.var("A_t"), lay.var("By_t"), lay.var("C_t")
    Cr_t, Dry_t = lay.var("Cr_t"), lay.var("Dry_t")

    def b_dh(left, right):  # left · D̂ · right
        return D_hat.lmul(left).rmul(right)

    a_blk = _bmat(
        [
            [X.lmul(p.A) + C_t.lmul(p.B), b_dh(p.B, p.C) + p.A],
            [A_t, Y.rmul(p.A) + By_t.rmul(p.C)],
        ],
        nv,
    )
    b_blk = _bmat(
        [
            [b_dh(p.B, p.Dd) + p.Bd, b_dh(p.B, p.Df) + p.Bf],
            [Y.rmul(p.Bd) + By_t.rmul(p.Dd), Y.rmul(p.Bf) + By_t.rmul(p.Df)],
        ],
        nv,
    )
    c_blk = _bmat(
        [
            [X.lmul(p.Cz) + C_t.lmul(p.Dz), b_dh(p.Dz, p.C) + p.Cz],
            [Cr_t, Dry_t.rmul(p.C)],
        ],
        nv,
    )
    d_blk = _bmat(
        [
            [b_dh(p.Dz, p.Dd) + p.Dzd, b_dh(p.Dz, p.Df) + p.dzf],
            [Dry_t.rmul(p.Dd), Dry_t.rmul(p.Df) - np.eye(nf)],
        ],
        nv,
    )
    x_blk = _bmat([[X, np.eye(n)], [np.eye(n), Y]], nv)
    return a_blk, b_blk, c_blk, d_blk, x_blk


def _lmi12_structure(p: LmiPlant) -> _Lmi12Structure:
    """The blocks of (12) and the rows of ``(12) <= -margin·I``, ``𝒳 >= margin·I``, ``γ >= 0``."""
    lay = _lmi12_layout(p)
    nv, nf = lay.nvar, p.Bf.shape[1]
    nw, nz = p.Bd.shape[1] + nf, p.Cz.shape[0] + nf
    a_blk, b_blk, c_blk, d_blk, x_blk = _lmi12_blocks(p, lay)
    s = _Lmi12Structure(layout=lay, a_blk=a_blk, x_blk=x_blk, dt=p.dt)
    if p.dt is not None:
        g_w, g_z = lay.scalar_eye("g", nw), lay.scalar_eye("g", nz)
        blocks = discrete.hinf_blocks(a_blk, b_blk, c_blk, d_blk, x_blk, g_w, g_z, p.dt)
        s.rows[("hinf",)] = _psd_rows(_bmat(blocks, nv), 1.0)
    else:
        hinf = _bmat(
            [
                [a_blk + a_blk.T, b_blk, c_blk.T],
                [b_blk.T, lay.scalar_eye("g", nw, -1.0), d_blk.T],
                [c_blk, d_blk, lay.scalar_eye("g", nz, -1.0)],
            ],
            nv,
        )
        s.rows[("hinf",)] = _psd_rows(-hinf, 1.0)
    s.rows[("x",)] = _psd_rows(x_blk, 1.0)
    g_col = lay.slices["g"].start
    s.rows[("g>=0",)] = _Rows(
        A=sp.csc_matrix(([-1.0], ([0], [g_col])), shape=(1, nv)),
        b0=np.zeros(1),
        bm=np.zeros(1),
        cones=(("nonneg", 1),),
    )
    return s


def _region_rows(s: _Lmi12Structure, region: PoleRegion | None) -> list[_Rows]:
    """Chilali-Gahinet LMIs of the region (each ``<= -margin·I``), cached per parameter.

    In delta form (``s.dt`` set) ``alpha``/``radius`` are the disc ``|z| <= r`` and ``rho``,
    ``min_damping`` the continuous LMIs on the delta block (regions of ``δ = (z - 1)/dt``)."""
    if region is None or region.is_empty_constraint():
        return []
    a_blk, x_blk, nv = s.a_blk, s.x_blk, s.layout.nvar
    out = []
    radius = None if s.dt is None else discrete.disc_radius(region.alpha, region.radius, s.dt)
    if radius is not None:
        key = ("disc", radius)
        if key not in s.rows:
            s.rows[key] = _psd_rows(
                _bmat(discrete.disc_blocks(a_blk, x_blk, radius, s.dt), nv), 1.0
            )
        out.append(s.rows[key])
    elif s.dt is None and region.alpha is not None:
        key = ("alpha", float(region.alpha))
        if key not in s.rows:
            s.rows[key] = _psd_rows(-(a_blk + a_blk.T + x_blk * (2.0 * region.alpha)), 1.0)
        out.append(s.rows[key])
    if region.rho is not None:
        key = ("rho", float(region.rho))
        if key not in s.rows:
            rx = x_blk * (-region.rho)
            s.rows[key] = _psd_rows(-_bmat([[rx, a_blk], [a_blk.T, rx]], nv), 1.0)
        out.append(s.rows[key])
    if region.min_damping is not None:
        key = ("sector", float(region.min_damping))
        if key not in s.rows:
            theta = np.arccos(region.min_damping)
            sn, cs = np.sin(theta), np.cos(theta)
            sym_a, skew_a = a_blk + a_blk.T, a_blk - a_blk.T
            sector = _bmat([[sym_a * sn, skew_a * cs], [-skew_a * cs, sym_a * sn]], nv)
            s.rows[key] = _psd_rows(-sector, 1.0)
        out.append(s.rows[key])
    for beta, big in region.discs:
        key = ("general disc", float(beta), float(big))
        if key not in s.rows:
            blocks = discrete.general_disc_blocks(a_blk, x_blk, beta, big)
            s.rows[key] = _psd_rows(_bmat(blocks, nv), 1.0)
        out.append(s.rows[key])
    return out


def _xy_rows(s: _Lmi12Structure, separation: float) -> list[_Rows]:
    """``X <= tI``, ``Y <= tI`` and, for ``κ > 1``, ``[[X, κI], [κI, Y]] >= 0``."""
    lay = s.layout
    n = lay.shapes["X"][0]
    if ("xy",) not in s.rows:
        t_eye = lay.scalar_eye("t", n)
        bounds = [_psd_rows(t_eye - lay.var("X")), _psd_rows(t_eye - lay.var("Y"))]
        s.rows[("xy",)] = _stack(bounds)
    out = [s.rows[("xy",)]]
    if separation > 1.0:
        key = ("sep", float(separation))
        if key not in s.rows:
            kappa = separation * np.eye(n)
            coupling = _bmat([[lay.var("X"), kappa], [kappa, lay.var("Y")]], lay.nvar)
            s.rows[key] = _psd_rows(coupling)
        out.append(s.rows[key])
    return out


def _stack(rows: list[_Rows]) -> _Rows:
    """Several constraints as one block of rows."""
    return _Rows(
        A=sp.vstack([r.A for r in rows], format="csc"),
        b0=np.concatenate([r.b0 for r in rows]),
        bm=np.concatenate([r.bm for r in rows]),
        cones=tuple(c for r in rows for c in r.cones),
    )


# --------------------------------------------------------------------------------------------
# Per-plant cache
# --------------------------------------------------------------------------------------------

_CACHE_SIZE = 16
_cache: OrderedDict[tuple, object] = OrderedDict()


def _plant_key(kind: str, p: LmiPlant) -> tuple:
    names = ("A", "B", "Bd", "Bf", "C", "Dd", "Df", "Cz", "Dz", "Dzd", "dzf")
    mats = [np.ascontiguousarray(getattr(p, k), dtype=float) for k in names]
    return (kind, p.dt, *((m.shape, m.tobytes()) for m in mats))


def _cached(kind: str, p: LmiPlant, build):
    key = _plant_key(kind, p)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    value = build(p)
    _cache[key] = value
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return value


def clear_cache() -> None:
    """Forget every assembled plant (the next solve assembles again)."""
    _cache.clear()


# --------------------------------------------------------------------------------------------
# Clarabel
# --------------------------------------------------------------------------------------------


#: Clarabel threads (``max_threads``) unless ``solver_options`` says otherwise. Clarabel's
#: default, every core, makes the factorisation's rounding depend on the machine's core
#: count, and on these ill-conditioned problems (a singular H∞ problem's γ_min is an infimum
#: the iterates approach as ``X``, ``Y`` grow) that moved γ_min by 0.06 % (the paper plant at
#: 200 Hz: 0.60258 with 2 threads, 0.60222 with 1) and changed which recovery step
#: succeeded. One thread: the same γ on every machine, and no oversubscription of shared cores.
CLARABEL_THREADS = 1


def _settings(solver_options: dict | None) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = CLARABEL_THREADS
    for name, value in (solver_options or {}).items():
        if not hasattr(settings, name):
            raise ParameterError(f"`solver_options`: Clarabel has no setting {name!r}")
        try:
            setattr(settings, name, value)
        except TypeError as exc:
            raise ParameterError(f"`solver_options`: bad value for {name!r}: {exc}") from exc
    return settings


def _clarabel_cones(rows: list[_Rows]) -> list:
    make = {"psd": clarabel.PSDTriangleConeT, "nonneg": clarabel.NonnegativeConeT}
    return [make[kind](size) for r in rows for kind, size in r.cones]


@dataclass(frozen=True)
class _ClarabelResult:
    x: np.ndarray
    status: str
    clarabel_status: str
    iterations: int
    solve_seconds: float
    objective: float


def _run_clarabel(
    rows: list[_Rows],
    keep: np.ndarray,
    fixed: dict[int, float],
    q_full: np.ndarray,
    margin: float,
    solver_options: dict | None,
    what: str,
) -> _ClarabelResult:
    """Stack ``rows``, fix the columns in ``fixed`` (moved into ``b``), keep the columns
    ``keep``, and solve ``min q·x``; raises :class:`SynthesisError` unless solved."""
    a_full = sp.vstack([r.A for r in rows], format="csc")
    b = np.concatenate([r.b0 + margin * r.bm for r in rows])
    for col, value in fixed.items():
        b = b - value * a_full[:, col].toarray().ravel()
    a = a_full[:, keep]
    a.eliminate_zeros()
    nx = keep.size
    solver = clarabel.DefaultSolver(
        sp.csc_matrix((nx, nx)),
        q_full[keep],
        a,
        b,
        _clarabel_cones(rows),
        _settings(solver_options),
    )
    sol = solver.solve()
    raw = str(sol.status)
    raw = raw.split(".")[-1]
    if raw not in _ACCEPTED:
        kind = InfeasibleError if raw in _INFEASIBLE else SynthesisError
        raise kind(f"{what}: Clarabel returned status {raw!r} (direct conic path)")
    return _ClarabelResult(
        x=np.asarray(sol.x, dtype=float),
        status=_ACCEPTED[raw],
        clarabel_status=raw,
        iterations=int(sol.iterations),
        solve_seconds=float(sol.solve_time),
        objective=float(sol.obj_val),
    )


# --------------------------------------------------------------------------------------------
# LMI (12), full form
# --------------------------------------------------------------------------------------------


def solve_lmi12(
    p: LmiPlant,
    *,
    gamma: float | None = None,
    region: PoleRegion | None = None,
    strictly_proper: bool = False,
    margin: float = 1e-7,
    xy_bound: bool = False,
    separation: float = 1.0,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
) -> LmiSolution:
    """Solve LMI (12) (plus pole regions) for ``p``, straight to Clarabel (no cvxpy).

    Same options and result as :func:`fdcontrol.synthesis.lmi.solve_lmi12`: ``gamma=None``
    minimises γ; a number fixes it (feasibility, or with ``xy_bound`` minimise ``t`` with
    ``X, Y <= tI`` and, for ``separation = κ > 1``, ``[[X, κI], [κI, Y]] >= 0``); ``region``
    adds the Chilali-Gahinet LMIs; ``strictly_proper`` fixes ``D̂ = 0``; every strict
    inequality is imposed with ``margin``. ``solver`` must be ``"CLARABEL"``;
    ``solver_options`` are Clarabel settings (``clarabel.DefaultSettings`` attributes, e.g.
    ``max_iter``, ``tol_gap_rel``), as cvxpy passes them.

    The constraint rows are assembled once per plant (by value of its matrices) and cached;
    ``setup_seconds`` is everything but Clarabel's ``solve_time`` (assembly, or only stacking
    on a cached plant, and Clarabel's own setup). ``status`` is ``"optimal"`` (Clarabel
    ``Solved``) or ``"optimal_inaccurate"`` (``AlmostSolved``), the names cvxpy uses.

    Raises
    ------
    ParameterError
        ``solver`` is not Clarabel, or an unknown Clarabel setting.
    SynthesisError
        Any other Clarabel status (infeasible, iteration limit, numerical error, ...); the
        message names it.
    """
    t0 = time.perf_counter()
    if str(solver).upper() != "CLARABEL":
        raise ParameterError(f"the direct conic path solves with Clarabel only, got {solver!r}")
    s = _cached("lmi12", p, _lmi12_structure)
    problem = _lmi12_problem(s, gamma, region, strictly_proper, xy_bound, separation)
    what = f"LMI (12) with γ = {gamma:.6g}" if gamma is not None else "LMI (12), minimum γ"
    res = _run_clarabel(*problem, margin, solver_options, what)
    return _lmi12_solution(s.layout, res, problem, gamma, strictly_proper, t0)


def _lmi12_problem(
    s: _Lmi12Structure,
    gamma: float | None,
    region: PoleRegion | None,
    strictly_proper: bool,
    xy_bound: bool,
    separation: float,
) -> tuple[list[_Rows], np.ndarray, dict[int, float], np.ndarray]:
    """The cached rows a solve needs, the columns it keeps, the columns fixed to a value
    (γ when given) and the objective: ``(rows, keep, fixed, q)``."""
    lay = s.layout
    rows = [s.rows[("hinf",)], s.rows[("x",)], *_region_rows(s, region)]
    use_t = gamma is not None and xy_bound
    g_col, t_col = lay.slices["g"].start, lay.slices["t"].start
    drop, fixed = set(), {}
    q = np.zeros(lay.nvar)
    if gamma is None:
        rows.append(s.rows[("g>=0",)])
        q[g_col] = 1.0
    else:
        fixed[g_col] = float(gamma)
        drop.add(g_col)
    if use_t:
        rows.extend(_xy_rows(s, separation))
        q[t_col] = 1.0
    else:
        drop.add(t_col)
    if strictly_proper:
        drop.update(range(lay.slices["D_hat"].start, lay.slices["D_hat"].stop))
    keep = np.setdiff1d(np.arange(lay.nvar), np.fromiter(drop, dtype=np.int64))
    return rows, keep, fixed, q


def _lmi12_solution(
    lay: _Layout,
    res: _ClarabelResult,
    problem: tuple,
    gamma: float | None,
    strictly_proper: bool,
    t0: float,
) -> LmiSolution:
    """The variables of (12) from Clarabel's ``x`` (fixed columns put back)."""
    _, keep, fixed, _ = problem
    x = np.zeros(lay.nvar)
    x[keep] = res.x
    for col, value in fixed.items():
        x[col] = value
    D_hat = lay.value("D_hat", x)
    total = time.perf_counter() - t0
    return LmiSolution(
        X=lay.value("X", x),
        Y=lay.value("Y", x),
        A_t=lay.value("A_t", x),
        By_t=lay.value("By_t", x),
        C_t=lay.value("C_t", x),
        Cr_t=lay.value("Cr_t", x),
        D_hat=np.zeros_like(D_hat) if strictly_proper else D_hat,
        Dry_t=lay.value("Dry_t", x),
        gamma=float(gamma) if gamma is not None else float(x[lay.slices["g"].start]),
        status=res.status,
        iterations=res.iterations,
        setup_seconds=max(total - res.solve_seconds, 0.0),
        solve_seconds=res.solve_seconds,
    )


# --------------------------------------------------------------------------------------------
# Eliminated (projection-lemma) form, γ minimisation in X, Y only
# --------------------------------------------------------------------------------------------


def _null_space(m: np.ndarray) -> np.ndarray:
    """Orthonormal basis of ``ker m`` (columns); ``(m.shape[1], 0)`` if trivial."""
    if m.shape[0] == 0:
        return np.eye(m.shape[1])
    return scipy.linalg.null_space(m)


@dataclass
class _EliminatedStructure:
    layout: _Layout
    rows: list[_Rows]
    kernel_dims: tuple[int, int]


def _eliminated_structure(p: LmiPlant) -> _EliminatedStructure:
    """The two projected bounded-real LMIs and the coupling LMI, in ``X, Y, γ``."""
    sp_ = generalized_plant(p)
    n, nw, nza = p.A.shape[0], sp_.B1.shape[1], sp_.C1.shape[0]
    lay = _Layout.build([("X", (n, n), True), ("Y", (n, n), True), ("g", (1, 1), False)])
    nv = lay.nvar
    X, Y = lay.var("X"), lay.var("Y")
    n_x = _null_space(np.hstack([sp_.B2.T, sp_.D12.T]))  # (n + nza) x kx
    n_y = _null_space(np.hstack([sp_.C2, sp_.D21]))  # (n + nw) x ky
    # Φ_X = G + Gᵀ with G = [[A X, 0, 0], [C1 X, -γ/2 I, 0], [B1ᵀ, D11ᵀ, -γ/2 I]].
    g_x = _bmat(
        [
            [X.lmul(sp_.A), None, None],
            [X.lmul(sp_.C1), lay.scalar_eye("g", nza, -0.5), None],
            [sp_.B1.T, sp_.D11.T, lay.scalar_eye("g", nw, -0.5)],
        ],
        nv,
    )
    w_x = scipy.linalg.block_diag(n_x, np.eye(nw))
    # Φ_Y = G + Gᵀ with G = [[Y A, 0, 0], [B1ᵀ Y, -γ/2 I, 0], [C1, D11, -γ/2 I]].
    g_y = _bmat(
        [
            [Y.rmul(sp_.A), None, None],
            [Y.lmul(sp_.B1.T), lay.scalar_eye("g", nw, -0.5), None],
            [sp_.C1, sp_.D11, lay.scalar_eye("g", nza, -0.5)],
        ],
        nv,
    )
    w_y = scipy.linalg.block_diag(n_y, np.eye(nza))
    rows = []
    for g_blk, w in ((g_x, w_x), (g_y, w_y)):
        h = g_blk.lmul(w.T).rmul(w)
        rows.append(_psd_rows(-(h + h.T), 1.0))
    rows.append(_psd_rows(_bmat([[X, np.eye(n)], [np.eye(n), Y]], nv)))
    g_col = lay.slices["g"].start
    rows.append(
        _Rows(
            A=sp.csc_matrix(([-1.0], ([0], [g_col])), shape=(1, nv)),
            b0=np.zeros(1),
            bm=np.zeros(1),
            cones=(("nonneg", 1),),
        )
    )
    return _EliminatedStructure(lay, rows, (n_x.shape[1], n_y.shape[1]))


def gamma_min_eliminated(
    p: LmiPlant, *, margin: float = 1e-7, solver_options: dict | None = None
) -> tuple[float, np.ndarray, np.ndarray, dict]:
    """Minimum γ of the H∞ problem T_inf (9) by the eliminated LMIs in ``X, Y`` only.

    Equal to the minimum γ of (12) without pole region and with ``D̂`` free (the projection
    lemma removes the controller variables exactly); much smaller: ``2·n(n+1)/2 + 1``
    variables, LMIs of sizes ``kx + nw``, ``ky + nz_all`` and ``2n`` (``kx, ky`` the kernel
    dimensions). The two projected LMIs are imposed ``<= -margin·I`` and the coupling LMI
    ``>= 0``. No controller is returned: to reconstruct one, solve (12) at a γ above this.

    Returns
    -------
    (gamma, X, Y, info)
        ``info`` holds ``status`` (as in :func:`solve_lmi12`), ``clarabel_status``,
        ``iterations``, ``setup_seconds``, ``solve_seconds``, ``kernel_dims`` ``(kx, ky)`` and
        ``lmi_sizes``.

    Raises
    ------
    SynthesisError
        Clarabel did not solve the problem (the message names its status).
    """
    t0 = time.perf_counter()
    s = _cached("eliminated", p, _eliminated_structure)
    lay = s.layout
    q = np.zeros(lay.nvar)
    q[lay.slices["g"].start] = 1.0
    keep = np.arange(lay.nvar)
    res = _run_clarabel(
        s.rows, keep, {}, q, margin, solver_options, "eliminated H∞ LMIs, minimum γ"
    )
    total = time.perf_counter() - t0
    info = {
        "status": res.status,
        "clarabel_status": res.clarabel_status,
        "iterations": res.iterations,
        "setup_seconds": max(total - res.solve_seconds, 0.0),
        "solve_seconds": res.solve_seconds,
        "kernel_dims": s.kernel_dims,
        "lmi_sizes": tuple(size for r in s.rows for kind, size in r.cones if kind == "psd"),
    }
    gamma = float(res.x[lay.slices["g"].start])
    return gamma, lay.value("X", res.x), lay.value("Y", res.x), info
