"""The zero-order hold of ``x' = A x + B u``: the runtime's one discretisation, from Python."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_matrix


def c2d_zoh(a: npt.ArrayLike, b: npt.ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` of ``x' = A x + B u`` with ``u`` held over a sample of ``dt`` seconds:
    ``Ad = e^{A dt}``, ``Bd = ∫_0^dt e^{A s} ds B`` (the exact zero-order hold, computed by
    the Rust core, the same code every controller and simulation uses).

    ``A`` and ``B`` are numpy arrays (read as they are) or nested sequences of numbers.

    Raises
    ------
    InputError, ShapeError, NonFiniteError, ParameterError
        ``A`` is not square or ``B`` does not fit it, an entry is not finite, or ``dt`` is not
        finite and positive (or too large for the matrix exponential).

    Examples
    --------
    The integrator ``x' = u`` held for 0.5 s: ``Ad = 1``, ``Bd = 0.5``.

    >>> from fdcontrol import c2d_zoh
    >>> ad, bd = c2d_zoh([[0.0]], [[1.0]], 0.5)
    >>> float(ad[0, 0]), float(bd[0, 0])
    (1.0, 0.5)
    """
    a = a if isinstance(a, np.ndarray) else as_matrix("A", a)
    b = b if isinstance(b, np.ndarray) else as_matrix("B", b)
    return _core.c2d_zoh(a, b, dt)
