"""Random test systems shared by the tests (not a test module)."""

from __future__ import annotations

import numpy as np

from fdcontrol.runtime.observer import ObserverController


def random_controller(
    seed: int, dims: tuple[int, int, int, int], *, a_scale: float = 1.0, shift: float = 3.0
) -> ObserverController:
    """An observer-controller of ``dims = (n, nu, ny, nr)`` with standard normal matrices and
    ``a = a_scale * N(0, 1) - shift * I`` (stable for a shift well above ``a_scale``)."""
    rng = np.random.default_rng(seed)
    n, nu, ny, nr = dims
    return ObserverController(
        a=a_scale * rng.standard_normal((n, n)) - shift * np.eye(n),
        b_u=rng.standard_normal((n, nu)),
        b_y=rng.standard_normal((n, ny)),
        c=rng.standard_normal((nu, n)),
        d=rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, n)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
    )
