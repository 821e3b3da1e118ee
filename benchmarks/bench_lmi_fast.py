"""Benchmark: LMI (12) through cvxpy (lmi.solve_lmi12) vs built directly for Clarabel (conic).

Run: ``python benchmarks/bench_lmi_fast.py [--sizes 10 20 30 40] [--cvxpy-max 20]
[--time-limit 300]``.

For the paper plant (D set to 0) and the random plants of ``bench_synthesis.py`` (D = 0), each
path does what synthesis does (no pole region): minimise γ in the scaled coordinates, rebalance
(``StateScale.balancing``), minimise γ again, then the back-off solve at ``γ = 1.01 γ_min``
minimising ``t`` with ``X, Y <= tI`` and separation 1.1. The direct path then repeats the γ
minimisation on the cached assembly of the rebalanced plant ("direct, cached"), and the
eliminated form (``gamma_min_eliminated``) minimises γ alone on that plant. Should the back-off
solve fail, a feasibility solve at the same γ follows, as in synthesis (marked in the table).
Prints setup (everything but Clarabel's solve time), solve seconds, iterations and γ_min per
row, and the ratios cvxpy / direct of the totals. Both paths use Clarabel with its default
settings (plus the time limit). Nothing is asserted; the machine may be shared, so read ratios
of one run, not absolute seconds."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis import conic
from fdcontrol.synthesis import lmi as cvx
from fdcontrol.synthesis.options import check
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.synthesize import base_chain
from fdcontrol.synthesis.transforms import StateScale
from fdcontrol_railway import paper_plant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_synthesis import random_plant


def shifted(plant):
    """The plant with D = 0 (what synthesis designs for after the loop shift)."""
    return plant.replace(D=np.zeros_like(plant.D))


def scaled_problem(plant) -> Problem:
    """The problem synthesis hands its LMI solver, before the rebalancing."""
    problem = Problem.from_plant(plant)
    return base_chain(problem, check(plant)).forward(problem)


def _error(exc: Exception) -> str:
    return str(exc)[-48:]


def run_path(solve, plant, options) -> dict:
    """What synthesis does: γ-min on the scaled plant, rebalancing, γ-min on the rebalanced
    plant, back-off solve; seconds, iterations, γ_min, the rebalanced plant, or the failure."""
    t0 = time.perf_counter()
    out = {"setup": 0.0, "solve": 0.0, "iters": 0, "gamma": float("nan"), "error": ""}
    solutions = []
    try:
        p0 = scaled_problem(plant)
        solutions.append(solve(p0, solver_options=options))
        p1 = StateScale.balancing(solutions[0].X, solutions[0].Y).forward(p0)
        out["plant"] = p1
        t1 = time.perf_counter()
        solutions.append(solve(p1, solver_options=options))
        out["gmin_wall"] = time.perf_counter() - t1
        out["gamma"] = gamma = solutions[-1].gamma
        try:
            solutions.append(
                solve(p1, gamma=1.01 * gamma, xy_bound=True, separation=1.1, solver_options=options)
            )
        except SynthesisError:  # as synthesis does: fall back to a feasibility solve
            out["fallback"] = True
            solutions.append(solve(p1, gamma=1.01 * gamma, solver_options=options))
    except SynthesisError as exc:
        out["error"] = f"at solve {len(solutions) + 1}: {_error(exc)}"
    for s in solutions:
        out["setup"] += s.setup_seconds
        out["solve"] += s.solve_seconds
        out["iters"] += s.iterations
    out["wall"] = time.perf_counter() - t0
    return out


def run_cached(p, options) -> dict:
    t0 = time.perf_counter()
    try:
        s = conic.solve_lmi12(p, solver_options=options)
        out = {
            "setup": s.setup_seconds,
            "solve": s.solve_seconds,
            "iters": s.iterations,
            "gamma": s.gamma,
            "error": "",
        }
    except SynthesisError as exc:
        out = {"setup": 0.0, "solve": 0.0, "iters": 0, "gamma": float("nan"), "error": _error(exc)}
    out["wall"] = time.perf_counter() - t0
    return out


def run_eliminated(p, options) -> dict:
    t0 = time.perf_counter()
    try:
        gamma, _, _, info = conic.gamma_min_eliminated(p, solver_options=options)
        out = {
            "setup": info["setup_seconds"],
            "solve": info["solve_seconds"],
            "iters": info["iterations"],
            "gamma": gamma,
            "error": "",
        }
    except SynthesisError as exc:
        out = {"setup": 0.0, "solve": 0.0, "iters": 0, "gamma": float("nan"), "error": _error(exc)}
    out["wall"] = time.perf_counter() - t0
    return out


def row(name: str, path: str, r: dict | None, note: str = "") -> str:
    if r is not None and r.get("fallback"):
        path += " (xy-bound failed, feasibility)"
    if r is None:
        return f"| {name} | {path} | skipped{note} | | | | |"
    if r["error"]:
        return (
            f"| {name} | {path} | failed {r['error']} | {r['solve']:.3f} | {r['iters']} | "
            f"{r['gamma']:.6g} | {r['wall']:.2f} |"
        )
    return (
        f"| {name} | {path} | {r['setup']:.3f} | {r['solve']:.3f} | {r['iters']} "
        f"| {r['gamma']:.6g} | {r['wall']:.2f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 30, 40])
    parser.add_argument("--cvxpy-max", type=int, default=20, help="largest n for the cvxpy path")
    parser.add_argument("--time-limit", type=float, default=300.0, help="Clarabel s per solve")
    args = parser.parse_args()
    options = {"time_limit": args.time_limit}
    plants = [("paper (D=0)", paper_plant())]
    plants += [(f"random n={n}", random_plant(n, seed=n)) for n in args.sizes]
    print("| plant | path | setup s | solve s | iterations | γ_min | wall s |")
    print("|---|---|---|---|---|---|---|")
    ratios = []
    for name, plant in plants:
        plant = shifted(plant)
        conic.clear_cache()
        n = plant.A.shape[0]
        ref = run_path(cvx.solve_lmi12, plant, options) if n <= args.cvxpy_max else None
        fast = run_path(conic.solve_lmi12, plant, options)
        p1 = fast.get("plant", scaled_problem(plant))
        cached = run_cached(p1, options) if "plant" in fast else None
        elim = run_eliminated(p1, options)
        note = f" (n > {args.cvxpy_max}: too slow)"
        print(row(name, "cvxpy: 3 solves as synthesis", ref, note), flush=True)
        print(row(name, "direct: 3 solves as synthesis", fast), flush=True)
        print(row(name, "direct, cached: γ-min again", cached, " (direct failed)"), flush=True)
        print(row(name, "eliminated: γ-min", elim), flush=True)
        ratios.append((name, ref, fast, elim))
    print()
    print(
        "| plant | cvxpy/direct setup | cvxpy/direct wall | direct γ-min wall / eliminated wall "
        "| γ rel. diff direct vs cvxpy | γ rel. diff eliminated vs direct |"
    )
    print("|---|---|---|---|---|---|")
    for name, ref, fast, elim in ratios:
        ok_ref = ref is not None and np.isfinite(ref["gamma"]) and np.isfinite(fast["gamma"])
        setup = f"{ref['setup'] / fast['setup']:.1f}" if ok_ref else "n/a"
        wall = f"{ref['wall'] / fast['wall']:.2f}" if ok_ref else "n/a"
        if ok_ref and (ref["error"] or fast["error"]):
            wall += " (a path failed a solve)"
        dg = f"{abs(fast['gamma'] / ref['gamma'] - 1):.1e}" if ok_ref else "n/a"
        ok_el = "gmin_wall" in fast and not elim["error"] and np.isfinite(fast["gamma"])
        ew = f"{fast['gmin_wall'] / elim['wall']:.1f}" if ok_el else "n/a"
        de = f"{abs(elim['gamma'] / fast['gamma'] - 1):.1e}" if ok_el else "n/a"
        print(f"| {name} | {setup} | {wall} | {ew} | {dg} | {de} |")


if __name__ == "__main__":
    main()
