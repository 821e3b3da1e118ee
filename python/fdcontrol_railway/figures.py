"""The reproduction's figures (the paper's Figures 3 and 4), drawn with matplotlib (Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

#: The one line printed when matplotlib is not installed.
MATPLOTLIB_MISSING = "matplotlib is not installed; the figures need it: pip install matplotlib"


def require_matplotlib() -> None:
    """Import matplotlib (not pyplot, which is slower), or raise the :class:`ImportError`.

    ``fdcontrol reproduce`` calls this before its long steps, so that a missing matplotlib
    stops the run in its first second instead of after the synthesis.
    """
    import matplotlib  # noqa: F401


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay ``fig`` out, write it to ``path`` at ``dpi`` and close it; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)
    return path


def regulated_outputs(
    path: Path,
    t: np.ndarray,
    z_active: np.ndarray,
    z_passive: np.ndarray,
    names: Sequence[str],
    units: Sequence[str],
    fault_times: Sequence[float] = (),
) -> None:
    """Figure 3: each regulated output of the faulty active run over the passive vehicle.

    ``t`` in seconds; ``z_*`` of shape (N, nz); the passive trace is drawn faint behind.
    """
    plt = _pyplot()
    nz = z_active.shape[1]
    fig, axes = plt.subplots(nz, 1, figsize=(9, 2.3 * nz), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, z_passive[:, i], color="0.75", lw=0.6, label="passive (u = 0)")
        ax.plot(t, z_active[:, i], color="C0", lw=0.6, label="active, with faults")
        for ft in fault_times:
            ax.axvline(ft, color="C3", lw=0.8, ls="--")
        ax.set_ylabel(f"{names[i]} ({units[i]})")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[0, 0].set_title("Regulated outputs with deflection-sensor faults f3, f4 (cf. Fig. 3)")
    axes[-1, 0].set_xlabel("time (s)")
    write_figure(fig, path)


def residuals(
    path: Path,
    t: np.ndarray,
    r: np.ndarray,
    f: np.ndarray,
    names: Sequence[str],
    units: Sequence[str],
    alarm_times: Sequence[Sequence[float]] = (),
) -> None:
    """Figure 4: each residual against the true fault it estimates, with alarm times marked.

    ``alarm_times[i]`` lists the alarm times (s) of residual channel ``i``.
    """
    plt = _pyplot()
    nr = r.shape[1]
    fig, axes = plt.subplots(nr, 1, figsize=(9, 2.6 * nr), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, f[:, i], color="0.3", lw=1.4, ls="--", label="true fault")
        ax.plot(t, r[:, i], color="C1", lw=0.8, label="residual r")
        for j, at in enumerate(alarm_times[i] if i < len(alarm_times) else ()):
            ax.axvline(at, color="C3", lw=1.0, label="CUSUM alarm" if j == 0 else None)
        ax.set_ylabel(f"{names[i]} ({units[i]})")
        ax.grid(alpha=0.3)
        ax.legend(loc="center left", fontsize="small")
    axes[0, 0].set_title("Residuals and faults (cf. Fig. 4)")
    axes[-1, 0].set_xlabel("time (s)")
    write_figure(fig, path)
