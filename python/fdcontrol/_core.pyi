"""Type stubs of the Rust extension ``fdcontrol._core``."""

import numpy as np
import numpy.typing as npt

__version__: str

def c2d_zoh(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], dt: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Zero-order-hold discretisation of ``x' = A x + B u`` at sample time ``dt`` seconds.

    Returns ``(Ad, Bd)``. Raises ``fdcontrol.errors.ShapeError`` for mismatched shapes,
    ``NonFiniteError`` for NaN/inf entries and ``ParameterError`` for ``dt <= 0``.
    """
