"""The golden files of the replay's Python-equality test (``tests/python_equality.rs``).

``python reference.py OUTDIR`` writes into OUTDIR what ``crates/fdcontrol-cli/tests/golden/``
holds, so that ``cargo test`` needs no Python:

* ``controller_discrete.json`` (continuous and discrete forms, the latter at the data's dt) and
  ``controller_continuous.json`` (the continuous form only), written with fdcontrol's
  ``save_controller``: a random stable paper-sized controller (10 states, 4 measurements,
  2 controls, 2 residuals) with CUSUM settings;
* ``input.csv``: sensor data ``t, acc_1..acc_4`` (plus an unused column), with a step fault
  halfway so that alarms occur;
* ``expected_zoh.csv`` and ``expected_rk4.csv``: the batch run of the controller on the data,
  discretised by ZOH (``scipy.linalg.expm``) and by one RK4 step (its closed form), by an
  independent numpy recursion of the documented equations (controller and CUSUM), same
  columns as the replay output.

Regenerate the goldens with ``python crates/fdcontrol-cli/tests/support/reference.py
crates/fdcontrol-cli/tests/golden``; ``tests/test_replay_golden.py`` (pytest) checks that the
committed files are still what this script writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.linalg

from fdcontrol import ObserverController
from fdcontrol.controller_file import CusumSettings, save_controller

N_SAMPLES = 1000
DT = 1e-3
N, NU, NY, NR = 10, 2, 4, 2


def random_controller(rng: np.random.Generator) -> ObserverController:
    """Stable ``a + b_u c`` with poles between 2 and 40 rad/s (plus a small perturbation)."""
    b_u = rng.normal(size=(N, NU))
    c = rng.normal(size=(NU, N))
    q, _ = np.linalg.qr(rng.normal(size=(N, N)))
    a_k = q @ np.diag(-rng.uniform(2.0, 40.0, N)) @ q.T + 0.3 * rng.normal(size=(N, N))
    return ObserverController(
        a=a_k - b_u @ c,
        b_u=b_u,
        b_y=rng.normal(size=(N, NY)),
        c=c,
        d=0.1 * rng.normal(size=(NU, NY)),
        c_r=rng.normal(size=(NR, N)),
        d_ru=0.2 * rng.normal(size=(NR, NU)),
        d_ry=rng.normal(size=(NR, NY)),
    )


def run_controller(ad, bud, byd, k: ObserverController, y: np.ndarray):
    x = np.zeros(k.n)
    u_out = np.empty((len(y), k.nu))
    r_out = np.empty((len(y), k.nr))
    for i, yk in enumerate(y):
        u = k.c @ x + k.d @ yk
        r_out[i] = k.c_r @ x + k.d_ru @ u + k.d_ry @ yk
        u_out[i] = u
        x = ad @ x + bud @ u + byd @ yk
    return u_out, r_out


def run_cusum(r: np.ndarray, settings: list[CusumSettings]):
    """Two-sided Page CUSUM per channel as documented in docs/controller-format.md."""
    g = np.empty((len(r), 2 * len(settings)))
    alarm = np.zeros(len(r), dtype=int)
    for ch, c in enumerate(settings):
        value = [c.head_start, c.head_start]
        pending = [False, False]
        above = [False, False]
        for i in range(len(r)):
            s = (r[i, ch] - c.mu0) / c.sigma
            for j, inc in enumerate((s, -s)):
                prev = c.head_start if pending[j] else value[j]
                pending[j] = False
                value[j] = max(0.0, prev + inc - c.k)
                exceeded = value[j] > c.h
                fire = exceeded and (c.reset or not above[j])
                above[j] = exceeded and not (fire and c.reset)
                if fire:
                    alarm[i] = 1
                    pending[j] = c.reset
                g[i, 2 * ch + j] = value[j]
    return g, alarm


def zoh(k: ObserverController) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, [Bud Byd])``: the exact zero-order hold, from scipy's matrix exponential."""
    n, m = k.n, k.nu + k.ny
    block = np.zeros((n + m, n + m))
    block[:n, :n] = k.a
    block[:n, n:] = np.hstack([k.b_u, k.b_y])
    e = scipy.linalg.expm(block * DT)
    return e[:n, :n], e[:n, n:]


def rk4(k: ObserverController) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, [Bud Byd])`` of one classical RK4 step of ``x' = A x + B w``, ``w`` held:
    ``Ad = sum_{j<=4} (hA)^j / j!``, ``Bd = h sum_{j<=3} (hA)^j / (j+1)! B``."""
    ha = DT * k.a
    eye = np.eye(k.n)
    ha2 = ha @ ha
    ha3 = ha2 @ ha
    ad = eye + ha + ha2 / 2 + ha3 / 6 + ha3 @ ha / 24
    bd = DT * (eye + ha / 2 + ha2 / 6 + ha3 / 24) @ np.hstack([k.b_u, k.b_y])
    return ad, bd


def write_expected(path: Path, t, k, ad, bd, y, settings) -> None:
    """The batch run of the discretised ``(ad, bd)`` on ``y``, as the replay writes it."""
    u, r = run_controller(ad, bd[:, :NU], bd[:, NU:], k, y)
    g, alarm = run_cusum(r, settings)
    names = ["t", "force_front", "force_rear", "res_a", "res_b"]
    names += ["gpos_res_a", "gneg_res_a", "gpos_res_b", "gneg_res_b", "alarm"]
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for i in range(len(t)):
            values = [t[i], *u[i], *r[i], *g[i], alarm[i]]
            f.write(",".join(repr(float(v)) for v in values) + "\n")


def main(outdir: Path) -> None:
    rng = np.random.default_rng(20261212)
    k = random_controller(rng)
    t = np.arange(N_SAMPLES) * DT
    y = 0.5 * rng.normal(size=(N_SAMPLES, NY))
    y[N_SAMPLES // 2 :, 1] += 1.5
    settings = [
        CusumSettings(mu0=0.01, sigma=0.8, k=0.5, h=6.0, reset=True, head_start=0.0),
        CusumSettings(mu0=-0.02, sigma=1.1, k=0.25, h=5.0, reset=False, head_start=2.5),
    ]
    signals = {
        "y": [(f"acc_{i + 1}", "m/s^2") for i in range(NY)],
        "u": [("force_front", "N"), ("force_rear", "N")],
        "r": [("res_a", "m/s^2"), ("res_b", "m/s^2")],
    }
    outdir.mkdir(parents=True, exist_ok=True)
    for case, discrete_dt in (("discrete", DT), ("continuous", None)):
        save_controller(
            outdir / f"controller_{case}.json",
            k,
            discrete_dt=discrete_dt,
            signals=signals,
            cusum=settings,
            provenance={"plant": "random test controller"},
        )
    with open(outdir / "input.csv", "w") as f:
        f.write("t,acc_1,acc_2,unused,acc_3,acc_4\n")
        for i in range(N_SAMPLES):
            row = [t[i], y[i, 0], y[i, 1], 7.0, y[i, 2], y[i, 3]]
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    write_expected(outdir / "expected_zoh.csv", t, k, *zoh(k), y, settings)
    write_expected(outdir / "expected_rk4.csv", t, k, *rk4(k), y, settings)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
