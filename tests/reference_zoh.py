"""Independent ZOH reference for the tests: the block exponential ``expm([[A, B], [0, 0]] dt)``."""

from __future__ import annotations

import numpy as np
import scipy.linalg


def expm_zoh(a, b, dt):
    """``(Φ, Γ)`` of the exact zero-order hold of ``(a, b)`` over ``dt`` seconds."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = scipy.linalg.expm(aug * dt)
    return e[:n, :n], e[:n, n:]
