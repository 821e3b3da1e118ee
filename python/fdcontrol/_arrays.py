"""Argument checking shared by the Python API: every matrix passes through :func:`as_matrix`.

Only real numbers pass: complex arrays (whose imaginary part numpy would drop with a mere
warning), object and string arrays, and masked arrays with masked entries (whose hidden values
numpy would use) are refused with an :class:`~fdcontrol.errors.InputError` naming the argument.
Every array is first checked against the size budget :data:`MAX_ENTRIES` by its shape alone,
so a view that claims a huge shape with little memory (``np.broadcast_to``, zero strides) is
a :class:`~fdcontrol.errors.ShapeError` before anything (a conversion, ``np.isfinite``, a
result) is allocated.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from fdcontrol import _core
from fdcontrol.errors import InputError, NonFiniteError, ShapeError

#: dtype kinds accepted as real numbers: boolean, signed and unsigned integer, float.
REAL_KINDS = "biuf"
#: Largest number of entries of one array argument or result: 2^28 (2 GiB of float64), the
#: Rust core's ``MAX_WORK_ENTRIES``.
MAX_ENTRIES: int = _core.MAX_WORK_ENTRIES


def check_entries(name: str, shape: Sequence[int], result: str | None = None) -> None:
    """:class:`~fdcontrol.errors.ShapeError` naming ``name`` when an array of ``shape`` has
    more than :data:`MAX_ENTRIES` entries; ``result`` names an array of that shape made for
    the samples (rows) of argument ``name`` (e.g. ``"u"`` for the controls of ``y``)."""
    dims = tuple(int(k) for k in shape)
    total = math.prod(dims)
    if total <= MAX_ENTRIES:
        return
    budget = f"more than the budget of {MAX_ENTRIES} entries (2 GiB of float64) per array"
    if result is None:
        raise ShapeError(f"`{name}` has shape {dims}: {total} entries, {budget}")
    raise ShapeError(
        f"`{result}` for the {dims[0]} samples of `{name}` would have shape {dims}: {total} "
        f"entries, {budget}; split the run into pieces (a runtime keeps its state between calls)"
    )


def check_rows(name: str, rows: int, results: Mapping[str, int]) -> None:
    """The results of a run over ``rows`` samples of argument ``name`` (``results``: name ->
    columns) within :data:`MAX_ENTRIES`, checked before the run allocates them."""
    for result, cols in results.items():
        check_entries(name, (rows, cols), result)


def real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a numpy array of real numbers (dtype kind b, i, u or f), not yet float64.

    Raises
    ------
    InputError
        ``value`` is complex, masked with masked entries, or not numeric (object, string,
        ragged); the message names ``name``.
    """
    if isinstance(value, np.ma.MaskedArray):
        mask = np.ma.getmaskarray(value)
        if mask.any():
            first = tuple(int(i) for i in np.argwhere(mask)[0])
            raise InputError(
                f"`{name}` is a masked array with {int(mask.sum())} masked entries (first at "
                f"{list(first)}); fill or drop them first, e.g. `{name}.filled(0.0)`"
            )
        value = np.ma.getdata(value)
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` must be an array of real numbers: {exc}") from exc
    check_entries(name, array.shape)
    if array.dtype.kind == "c":
        raise InputError(
            f"`{name}` is complex (dtype {array.dtype}); fdcontrol works with real matrices: "
            f"pass `{name}.real` if the imaginary part is only rounding"
        )
    if array.dtype.kind not in REAL_KINDS:
        raise InputError(f"`{name}` must be an array of real numbers; got dtype {array.dtype}")
    return array


def as_matrix(
    name: str,
    value: object,
    rows: int | None = None,
    cols: int | None = None,
    expected: str | None = None,
) -> np.ndarray:
    """Return ``value`` as a finite 2-D float64 array, checking its shape.

    Parameters
    ----------
    name
        Name of the argument, used in every error message (e.g. ``"Bd"``).
    value
        Real numeric array-like (see :func:`real_array`). Scalars and 1-D input are *not*
        promoted: a matrix argument must be 2-D, so that a row and a column cannot be confused.
    rows, cols
        Required number of rows / columns; ``None`` leaves that dimension free.
    expected
        Words for the expected shape in the error message, e.g. ``"n x nu (10 x 2)"``.

    Raises
    ------
    InputError
        ``value`` is not real and numeric (complex, object, string, masked entries).
    ShapeError
        ``value`` is not 2-D or its shape differs from ``(rows, cols)``.
    NonFiniteError
        ``value`` has a NaN or infinite entry (the message gives the first position).
    """
    array = real_array(name, value).astype(np.float64, copy=False)
    want = expected or _shape_words(rows, cols)
    if array.ndim != 2:
        raise ShapeError(
            f"`{name}` must be a 2-D matrix ({want}); got {array.ndim}-D shape {array.shape}"
        )
    if (rows is not None and array.shape[0] != rows) or (
        cols is not None and array.shape[1] != cols
    ):
        raise ShapeError(f"`{name}` has shape {array.shape}, expected {want}")
    if not np.all(np.isfinite(array)):
        row, col = np.argwhere(~np.isfinite(array))[0]
        raise NonFiniteError(f"`{name}` has a non-finite entry {array[row, col]} at [{row}, {col}]")
    return array


def _shape_words(rows: int | None, cols: int | None) -> str:
    return f"({'any' if rows is None else rows}, {'any' if cols is None else cols})"


def as_float_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 numpy array, without a copy when it already is one.

    Real numeric input (Python numbers, nested lists, integer, boolean or other float arrays) is
    converted; anything else raises :class:`~fdcontrol.errors.InputError` naming ``name``
    (see :func:`real_array`), and more than :data:`MAX_ENTRIES` entries a
    :class:`~fdcontrol.errors.ShapeError`. Shapes and finiteness are left to the runtime, which
    names the expected shape.
    """
    if (
        isinstance(value, np.ndarray)
        and not isinstance(value, np.ma.MaskedArray)
        and value.dtype == np.float64
    ):
        check_entries(name, value.shape)
        return value
    return real_array(name, value).astype(np.float64)


def matrix_dims(
    matrices: Mapping[str, np.ndarray], layout: Mapping[str, tuple[str, str]]
) -> dict[str, int]:
    """Sizes of the named dimensions of 2-D ``matrices``, checked against each other.

    ``layout`` maps each matrix name to its (row, column) dimension names, e.g.
    ``{"c_r": ("nr", "n"), ...}``. Each size is the one most of the matrices carrying that
    dimension agree on (the first listed wins a tie), so the :class:`ShapeError` blames the
    matrix that disagrees, e.g. ``c_r`` with a wrong row count rather than ``d_ru`` after it.
    """
    votes: dict[str, list[tuple[int, str]]] = {}
    for key, (row_dim, col_dim) in layout.items():
        shape = matrices[key].shape
        votes.setdefault(row_dim, []).append((shape[0], key))
        votes.setdefault(col_dim, []).append((shape[1], key))
    dims = {dim: Counter(s for s, _ in cast).most_common(1)[0][0] for dim, cast in votes.items()}
    for key, (row_dim, col_dim) in layout.items():
        want = (dims[row_dim], dims[col_dim])
        if matrices[key].shape != want:
            why = "; ".join(
                f"{dim} = {dims[dim]} from {_agreeing(votes[dim], dims[dim])}"
                for dim in dict.fromkeys((row_dim, col_dim))
            )
            raise ShapeError(
                f"`{key}` has shape {matrices[key].shape}, expected ({row_dim}, {col_dim}) = "
                f"{want} ({why})"
            )
    return dims


def _agreeing(cast: list[tuple[int, str]], size: int) -> str:
    """The matrices (each once, in order) that gave a dimension ``size``."""
    return ", ".join(f"`{key}`" for key in dict.fromkeys(k for s, k in cast if s == size))


def select(
    what: str, selection: object, names: Sequence[str], *, allow_empty: bool = False
) -> list[int]:
    """0-based indices of ``selection`` (index, name, or sequence of them) among ``names``.

    Raises :class:`~fdcontrol.errors.InputError` naming ``what`` for an unknown name, an index
    out of range, a repeated entry, or (unless ``allow_empty``) an empty selection.
    """
    items = [selection] if isinstance(selection, (str, int, np.integer)) else selection
    if not isinstance(items, Iterable):
        raise InputError(f"`{what}` must be an index, a name or a sequence of them")
    out: list[int] = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                raise InputError(f"`{what}`: unknown name {item!r}; known: {list(names)}")
            out.append(names.index(item))
        elif isinstance(item, (int, np.integer)) and not isinstance(item, (bool, np.bool_)):
            if not 0 <= item < len(names):
                raise InputError(
                    f"`{what}`: index {item} out of range 0..{len(names) - 1} ({list(names)})"
                )
            out.append(int(item))
        else:
            raise InputError(f"`{what}`: expected an index or a name, got {item!r}")
    if not out and not allow_empty:
        raise InputError(f"`{what}`: select at least one of {list(names)}")
    if len(set(out)) != len(out):
        raise InputError(f"`{what}`: repeated selection {[names[i] for i in out]}")
    return out
