"""COMPleib problems shipped in ``benchmarks/compleib/`` (Leibfritz; see its README).

:func:`load_plant` maps a problem to a fdcontrol :class:`~fdcontrol.Plant` with no faults
(``T_inf = T_zd``); :func:`generalized_plant` gives the same problem as the matrices of a
standard generalized plant, for peers such as python-control's ``hinfsyn``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdcontrol import Plant

FOLDER = Path(__file__).resolve().parent / "compleib"
KEYS = ("A", "B1", "B", "C1", "C", "D11", "D12", "D21")


def names() -> list[str]:
    """Problem names, smallest state dimension first."""
    found = [p.stem for p in FOLDER.glob("*.npz")]
    return sorted(found, key=lambda name: (np.load(FOLDER / f"{name}.npz")["A"].shape[0], name))


def matrices(name: str) -> dict[str, np.ndarray]:
    """The problem's ``A, B1, B, C1, C, D11, D12, D21`` (``D22 = 0``)."""
    path = FOLDER / f"{name}.npz"
    if not path.is_file():
        raise FileNotFoundError(f"no COMPleib problem {name!r} in {FOLDER}")
    with np.load(path) as data:
        missing = [k for k in KEYS if k not in data]
        if missing:
            raise KeyError(f"{path}: missing keys {missing}")
        return {k: np.array(data[k], dtype=float) for k in KEYS}


def load_plant(name: str) -> Plant:
    """The problem as a fdcontrol plant: ``Bd = B1, Cz = C1, Dzd = D11, Dz = D12, Dd = D21``."""
    m = matrices(name)
    n, ny = m["A"].shape[0], m["C"].shape[0]
    return Plant(
        A=m["A"],
        B=m["B"],
        Bd=m["B1"],
        Bf=np.zeros((n, 0)),
        C=m["C"],
        D=np.zeros((ny, m["B"].shape[1])),
        Dd=m["D21"],
        Df=np.zeros((ny, 0)),
        Cz=m["C1"],
        Dz=m["D12"],
        Dzd=m["D11"],
        name=name,
    )


def generalized_plant(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, [B1 B], [C1; C], [[D11 D12], [D21 0]])`` of the problem."""
    m = matrices(name)
    ny, nu = m["C"].shape[0], m["B"].shape[1]
    b = np.hstack([m["B1"], m["B"]])
    c = np.vstack([m["C1"], m["C"]])
    d = np.block([[m["D11"], m["D12"]], [m["D21"], np.zeros((ny, nu))]])
    return m["A"], b, c, d
