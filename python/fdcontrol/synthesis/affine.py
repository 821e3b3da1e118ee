"""Affine matrix expressions over a stacked variable vector, and their conic rows.

The algebra behind :mod:`fdcontrol.synthesis.conic`: an :class:`Affine` is ``M(x) = M₀ +
Σ xᵢ Mᵢ`` kept as a sparse operator on ``x`` and a constant, closed under sums, scalar and
matrix products, transposes and block matrices (:func:`bmat`); :class:`Layout` names the
blocks of ``x`` (a symmetric variable is its lower triangle through the duplication matrix
``vec X = 𝒟ₙ vech X``); :func:`psd_rows` turns ``M(x) ⪰ 0`` into Clarabel rows with
``svec`` (:func:`svec_operator`: the upper triangle column by column, off-diagonal entries
scaled by ``√2``, Clarabel's ``PSDTriangleConeT``). Matrices are vectorised column-major,
``vec(L M R) = (Rᵀ ⊗ L) vec(M)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

SQRT2 = np.sqrt(2.0)


# --------------------------------------------------------------------------------------------
# Affine matrix expressions over a stacked variable vector
# --------------------------------------------------------------------------------------------


class Affine:
    """``M(x) = const + mat(op @ x)`` (column-major ``mat``), ``op`` sparse ``(r c) x nvar``."""

    __slots__ = ("const", "op")

    def __init__(self, op: sp.spmatrix, const: np.ndarray):
        self.op = sp.csr_matrix(op)
        self.const = np.asarray(const, dtype=float)

    @property
    def shape(self) -> tuple[int, int]:
        return self.const.shape

    def __add__(self, other: Affine | np.ndarray) -> Affine:
        if isinstance(other, Affine):
            return Affine(self.op + other.op, self.const + other.const)
        return Affine(self.op, self.const + other)

    def __radd__(self, other: np.ndarray) -> Affine:
        return self + other

    def __sub__(self, other: Affine | np.ndarray) -> Affine:
        return self + (-other)

    def __rsub__(self, other: np.ndarray) -> Affine:
        return (-self) + other

    def __neg__(self) -> Affine:
        return Affine(-self.op, -self.const)

    def __mul__(self, scalar: float) -> Affine:
        return Affine(self.op * float(scalar), self.const * float(scalar))

    __rmul__ = __mul__

    def lmul(self, left: np.ndarray) -> Affine:
        """``L M``: ``vec(L M) = (I ⊗ L) vec M``."""
        cols = self.shape[1]
        kron = sp.kron(sp.identity(cols, format="csr"), sp.csr_matrix(left), format="csr")
        return Affine(kron @ self.op, left @ self.const)

    def rmul(self, right: np.ndarray) -> Affine:
        """``M R``: ``vec(M R) = (Rᵀ ⊗ I) vec M``."""
        rows = self.shape[0]
        kron = sp.kron(sp.csr_matrix(right.T), sp.identity(rows, format="csr"), format="csr")
        return Affine(kron @ self.op, self.const @ right)

    @property
    def T(self) -> Affine:
        """``Mᵀ``: a row permutation of ``op`` (the commutation matrix)."""
        r, c = self.shape
        k = np.arange(r * c)
        return Affine(self.op[(k // c) + (k % c) * r], self.const.T)


def zero(shape: tuple[int, int], nvar: int) -> Affine:
    return Affine(sp.csr_matrix((shape[0] * shape[1], nvar)), np.zeros(shape))


def const(m: np.ndarray, nvar: int) -> Affine:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    return Affine(sp.csr_matrix((m.size, nvar)), m)


def bmat(blocks: list[list[Affine | np.ndarray | None]], nvar: int) -> Affine:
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
            if not isinstance(blk, Affine):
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
    return Affine(op, const)


# --------------------------------------------------------------------------------------------
# svec (Clarabel's PSDTriangleConeT) and the conic rows of an LMI
# --------------------------------------------------------------------------------------------


def upper_colmajor(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle, column by column."""
    lower_r, lower_c = np.tril_indices(n)  # lower triangle row by row = upper column by column
    return lower_c, lower_r


def svec_operator(n: int) -> sp.csr_matrix:
    """Sparse ``W`` with ``W vec(M) = svec((M + Mᵀ)/2)`` (``vec`` column-major).

    ``svec`` is Clarabel's ``PSDTriangleConeT`` layout: upper triangle column by column,
    off-diagonal entries times ``√2`` (so ``svec(A)ᵀ svec(B) = trace(A B)``).
    """
    i, j = upper_colmajor(n)
    k = np.arange(i.size)
    off = i != j
    rows = np.concatenate([k, k[off]])
    cols = np.concatenate([i + j * n, (j + i * n)[off]])
    vals = np.where(off, SQRT2 / 2.0, 1.0)
    data = np.concatenate([vals, vals[off]])
    return sp.csr_matrix((data, (rows, cols)), shape=(i.size, n * n))


def svec(m: np.ndarray) -> np.ndarray:
    """``svec`` of the symmetric part of ``m`` (see :func:`svec_operator`)."""
    m = np.asarray(m, dtype=float)
    i, j = upper_colmajor(m.shape[0])
    s = (m + m.T) / 2.0
    return np.where(i == j, 1.0, SQRT2) * s[i, j]


@dataclass(frozen=True)
class Rows:
    """Conic rows ``s = b0 + margin·bm - A x ∈ cone`` of one constraint."""

    A: sp.csc_matrix
    b0: np.ndarray
    bm: np.ndarray
    cones: tuple[tuple[str, int], ...]  # ("psd", side) or ("nonneg", rows), in row order


def psd_rows(m: Affine, margin_coef: float = 0.0) -> Rows:
    """Rows of ``sym M(x) - margin_coef·margin·I ⪰ 0`` (``margin_coef`` 1 for strict LMIs)."""
    n = m.shape[0]
    w = svec_operator(n)
    return Rows(
        A=sp.csc_matrix(-(w @ m.op)),
        b0=w @ m.const.ravel(order="F"),
        bm=-margin_coef * svec(np.eye(n)),
        cones=(("psd", n),),
    )


# --------------------------------------------------------------------------------------------
# Variables of (12) and their affine blocks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Layout:
    """Column ranges of the variables in the stacked vector ``x``."""

    slices: dict[str, slice]
    shapes: dict[str, tuple[int, int]]
    symmetric: frozenset[str]
    nvar: int

    @staticmethod
    def build(spec: list[tuple[str, tuple[int, int], bool]]) -> Layout:
        slices, shapes, sym, off = {}, {}, set(), 0
        for name, shape, is_sym in spec:
            size = shape[0] * (shape[0] + 1) // 2 if is_sym else shape[0] * shape[1]
            slices[name], shapes[name] = slice(off, off + size), shape
            if is_sym:
                sym.add(name)
            off += size
        return Layout(slices, shapes, frozenset(sym), off)

    def var(self, name: str) -> Affine:
        """The variable ``name`` as an affine expression (duplication matrix if symmetric)."""
        r, c = self.shapes[name]
        start = self.slices[name].start
        if name in self.symmetric:
            op = duplication(r)
        else:
            op = sp.identity(r * c, format="csr")
        full = sp.csr_matrix((op.data, op.indices + start, op.indptr), shape=(r * c, self.nvar))
        return Affine(full, np.zeros((r, c)))

    def scalar_eye(self, name: str, k: int, coef: float = 1.0) -> Affine:
        """``coef · v · I_k`` for the scalar variable ``v = name``."""
        col = self.slices[name].start
        idx = np.arange(k)
        op = sp.csr_matrix(
            (np.full(k, coef), (idx + idx * k, np.full(k, col))), shape=(k * k, self.nvar)
        )
        return Affine(op, np.zeros((k, k)))

    def value(self, name: str, x: np.ndarray) -> np.ndarray:
        r, c = self.shapes[name]
        v = x[self.slices[name]]
        if name in self.symmetric:
            return (duplication(r) @ v).reshape((r, c), order="F")
        return v.reshape((r, c), order="F")


def duplication(n: int) -> sp.csr_matrix:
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
