"""Benchmark: Riccati γ-iteration vs python-control ``hinfsyn`` (SLICOT SB10AD) vs the LMI (12).

Run: ``python benchmarks/bench_riccati.py [--sizes 10 20 40 60] [--lmi-max-n 60]
[--slicot-timeout 120]``.

One row per (plant, method): seconds, γ (γ_opt for the Riccati path, SB10AD's estimate,
the LMI's γ_min), the certified ``‖T_inf‖∞`` of the method's controller (closed loop by
:func:`fdcontrol.analysis.certify.certify`, on the plant with ``D = 0``: the loop shift is exact,
so the norm is the true plant's), and the ratios to the Riccati row. The plants are random
regular plants (``nu = 2, ny = 3, nd = 4, nf = 2, nz = 3``) and the paper plant made regular
(sensor noise 1e-3 in ``Dd``, effort weight 1e-6 per N in ``z``). The LMI controller is
reconstructed by (13) at γ_min (no back-off), SLICOT's is formed at its γ (no back-off); ours
at 1.001 γ_opt. SLICOT runs in a spawned child process with a time limit, timed inside the
child (on the paper plant ``hinfsyn`` does not return within minutes). Nothing is asserted;
timings are this machine's, on 2 shared cores.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fdcontrol.analysis.certify import certify
from fdcontrol.errors import FdcontrolError
from fdcontrol.runtime.controller import Controller
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis.lmi import solve_lmi12
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.reconstruct import reconstruct
from fdcontrol.synthesis.riccati import solve_riccati
from fdcontrol.systems.plant import Plant
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol_railway import paper_plant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slicot_peer import hinfsyn_in_child

FIELDS = ("A", "B", "Bd", "Bf", "C", "Dd", "Df", "Cz", "Dz", "Dzd")


def random_plant(n: int, seed: int) -> Plant:
    """Random regular plant: ``Dz`` full column rank, ``Dd`` full row rank, ``D = 0``; the
    shift ``-0.8 I`` leaves a few unstable modes (without it, half the modes are unstable and
    from n = 40 on no method solves the problem in double precision)."""
    g = np.random.default_rng(seed).standard_normal
    return Plant(
        A=g((n, n)) / np.sqrt(n) - 0.8 * np.eye(n),
        B=g((n, 2)),
        Bd=g((n, 4)),
        Bf=g((n, 2)),
        C=g((3, n)),
        Dd=g((3, 4)),
        Df=g((3, 2)),
        Cz=g((3, n)),
        Dz=g((3, 2)),
        Dzd=g((3, 4)),
        name=f"random n={n}",
    )


def regular_paper_plant(noise: float = 1e-3, effort: float = 1e-6) -> Plant:
    """Paper plant with ``D`` dropped (loop shift), sensor noise and an effort weight (the
    weighted-plant builder with static weights)."""
    plant = weighted_plant(paper_plant(), noise=noise, u=effort).as_plant()
    return plant.replace(D=np.zeros_like(plant.D), name="paper + noise 1e-3")


def lmi_plant(plant: Plant) -> Problem:
    return Problem.from_plant(plant.replace(D=np.zeros_like(plant.D)))


def observer(k: Controller) -> ObserverController:
    """The controller ``k`` as an observer-controller (``B̂u = 0``, ``D̂ru = 0``)."""
    nu, nf, n = k.d.shape[0], k.d_ry.shape[0], k.a.shape[0]
    return ObserverController(
        a=k.a,
        b_u=np.zeros((n, nu)),
        b_y=k.b_y,
        c=k.c,
        d=k.d,
        c_r=k.c_r,
        d_ru=np.zeros((nf, nu)),
        d_ry=k.d_ry,
    )


def certified_norm(plant: Plant, k: Controller) -> str:
    try:
        cert = certify(plant, observer(k))
    except FdcontrolError as exc:
        return f"failed ({type(exc).__name__})"
    if not cert.stable:
        return f"unstable (max Re {cert.max_real_part:.3g})"
    return f"{cert.gamma_verified:.6g}"


def rows_for(plant: Plant, lmi_max_n: int, slicot_timeout: float) -> list[str]:
    p = lmi_plant(plant)
    out = []
    sol = solve_riccati(p)
    t_ric, g_ric = sol.diagnostics.seconds, sol.gamma_opt
    norm = certified_norm(plant, sol.controller)
    out.append(
        f"| {plant.name} | Riccati | {t_ric:.3f} | {g_ric:.6g} | {norm} | 1 | 1 |"
        f" {sol.diagnostics.iterations} level tests; limit {sol.diagnostics.lower_reason[:4]} |"
    )
    res = hinfsyn_in_child(p, p.nu, slicot_timeout)
    if isinstance(res, str):
        out.append(f"| {plant.name} | hinfsyn (SB10AD) | | | | | | {res} |")
    else:
        secs, gam, k = res
        out.append(
            f"| {plant.name} | hinfsyn (SB10AD) | {secs:.3f} | {gam:.6g} | "
            f"{certified_norm(plant, k)} | {secs / t_ric:.3g} | {gam / g_ric:.7f} | |"
        )
    if p.A.shape[0] <= lmi_max_n:
        t0 = time.perf_counter()
        try:
            lmi = solve_lmi12(p)
            secs = time.perf_counter() - t0
            try:
                k, _ = reconstruct(p, lmi)
                norm = certified_norm(plant, k)
            except FdcontrolError as exc:
                norm = f"reconstruction failed ({type(exc).__name__})"
            out.append(
                f"| {plant.name} | LMI (12) Clarabel | {secs:.3f} | {lmi.gamma:.6g} | {norm} | "
                f"{secs / t_ric:.3g} | {lmi.gamma / g_ric:.7f} | {lmi.iterations} IP it |"
            )
        except FdcontrolError as exc:
            secs = time.perf_counter() - t0
            out.append(
                f"| {plant.name} | LMI (12) Clarabel | {secs:.3f} | | | | | {str(exc)[:50]} |"
            )
    else:
        out.append(f"| {plant.name} | LMI (12) Clarabel | | | | | | skipped (n > {lmi_max_n}) |")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 40, 60])
    parser.add_argument("--lmi-max-n", type=int, default=60)
    parser.add_argument("--slicot-timeout", type=float, default=120.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(
        "| plant | method | seconds | γ | certified ‖T_inf‖∞ | time / Riccati | γ / γ_Riccati "
        "| notes |"
    )
    print("|---|---|---|---|---|---|---|---|")
    plants = [random_plant(n, args.seed + n) for n in args.sizes] + [regular_paper_plant()]
    for plant in plants:
        for row in rows_for(plant, args.lmi_max_n, args.slicot_timeout):
            print(row, flush=True)


if __name__ == "__main__":
    main()
