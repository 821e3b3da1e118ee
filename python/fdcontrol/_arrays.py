"""Argument checking shared by the Python API: every matrix passes through :func:`as_matrix`."""

from __future__ import annotations

import numpy as np

from fdcontrol.errors import InputError, NonFiniteError, ShapeError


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
        Anything ``numpy.asarray`` accepts. Scalars and 1-D input are *not* promoted: a
        matrix argument must be 2-D, so that a row and a column cannot be confused.
    rows, cols
        Required number of rows / columns; ``None`` leaves that dimension free.
    expected
        Words for the expected shape in the error message, e.g. ``"n x nu (10 x 2)"``.

    Raises
    ------
    InputError
        ``value`` is not numeric.
    ShapeError
        ``value`` is not 2-D or its shape differs from ``(rows, cols)``.
    NonFiniteError
        ``value`` has a NaN or infinite entry (the message gives the first position).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` must be a numeric matrix: {exc}") from exc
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
    converted; anything else raises :class:`~fdcontrol.errors.InputError` naming ``name``.
    Shapes and finiteness are left to the runtime, which names the expected shape.
    """
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return value
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` must be an array of real numbers: {exc}") from exc
    if array.dtype.kind not in "biuf":
        raise InputError(f"`{name}` must be an array of real numbers; got dtype {array.dtype}")
    return array.astype(np.float64)
