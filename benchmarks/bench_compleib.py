"""Benchmark suite: fdcontrol's synthesis over COMPleib problems, the paper plant and random
plants, beside python-control's ``hinfsyn`` (SLICOT) and dkpy where they are installed.

Run: ``python benchmarks/bench_compleib.py [--max-n 20] [--problems AC1 HE6 ...]
[--random 10 20 40 60] [--no-peers]``. Peers: ``pip install control slycot dkpy``.

Per problem it prints γ_min (the LMI infimum fdcontrol found), the certified γ of the delivered
controller, seconds, solver attempts, and for each peer its reported γ, the closed-loop norm of
its controller as fdcontrol computes it (a peer's own γ is not trusted: python-control has
reported γ = 0.863 for a loop of norm 22.9) and its seconds. The paper plant is the headline
row. The summary counts problems solved and the median time. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compleib
from bench_synthesis import random_plant
from fdcontrol import Plant, hinf_norm, synthesize
from fdcontrol.errors import FdcontrolError
from fdcontrol_railway import paper_plant


@dataclass
class Outcome:
    """One tool on one problem."""

    gamma: float | None = None
    norm: float | None = None
    seconds: float = float("nan")
    note: str = ""


def closed_loop_norm(a, b, c, d, k) -> float:
    """‖lower LFT of the generalized plant (a, b, c, d) with the controller k‖∞ (inf if unstable).

    ``k = (ak, bk, ck, dk)`` maps the last ``ny`` outputs to the last ``nu`` inputs.
    """
    ak, bk, ck, dk = k
    nu, ny = dk.shape
    b1, b2 = b[:, :-nu], b[:, -nu:]
    c1, c2 = c[:-ny], c[-ny:]
    d11, d12, d21 = d[:-ny, :-nu], d[:-ny, -nu:], d[-ny:, :-nu]
    acl = np.block([[a + b2 @ dk @ c2, b2 @ ck], [bk @ c2, ak]])
    bcl = np.vstack([b1 + b2 @ dk @ d21, bk @ d21])
    ccl = np.hstack([c1 + d12 @ dk @ c2, d12 @ ck])
    dcl = d11 + d12 @ dk @ d21
    if acl.shape[0] and np.max(np.linalg.eigvals(acl).real) >= 0:
        return float("inf")
    return hinf_norm(acl, bcl, ccl, dcl)


def run_fdcontrol(plant: Plant) -> tuple[Outcome, str]:
    t0 = time.perf_counter()
    try:
        design = synthesize(plant, require_certified=False)
    except FdcontrolError as exc:
        return Outcome(seconds=time.perf_counter() - t0, note=str(exc)[:70]), ""
    seconds = time.perf_counter() - t0
    attempts = getattr(design, "attempts", None)
    count = str(len(attempts)) if attempts is not None else "1"
    gamma = design.gamma_verified if design.certified else None
    note = "" if design.certified else "not certified"
    return Outcome(design.gamma_min, gamma, seconds, note), count


def run_python_control(name: str) -> Outcome:
    import control

    a, b, c, d = compleib.generalized_plant(name)
    m = compleib.matrices(name)
    ny, nu = m["C"].shape[0], m["B"].shape[1]
    t0 = time.perf_counter()
    try:
        k, _cl, gam, _rcond = control.hinfsyn(control.ss(a, b, c, d), ny, nu)
    except Exception as exc:  # a peer's failure is a result, whatever its type
        return Outcome(seconds=time.perf_counter() - t0, note=type(exc).__name__)
    seconds = time.perf_counter() - t0
    norm = closed_loop_norm(a, b, c, d, (k.A, k.B, k.C, k.D))
    return Outcome(float(gam), norm, seconds)


def run_dkpy(name: str) -> Outcome:
    import control
    import dkpy

    a, b, c, d = compleib.generalized_plant(name)
    m = compleib.matrices(name)
    ny, nu = m["C"].shape[0], m["B"].shape[1]
    synth = dkpy.HinfSynLmiBisection(
        bisection_atol=1e-5,
        bisection_rtol=1e-5,
        max_iterations=100,
        lmi_strictness=1e-7,
        solver_params={"solver": "CLARABEL"},
    )
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            k, _n, gam, _info = synth.synthesize(control.ss(a, b, c, d), ny, nu)
    except Exception as exc:  # a peer's failure is a result, whatever its type
        return Outcome(seconds=time.perf_counter() - t0, note=type(exc).__name__)
    seconds = time.perf_counter() - t0
    if k is None:
        return Outcome(seconds=seconds, note="no controller")
    norm = closed_loop_norm(a, b, c, d, (k.A, k.B, k.C, k.D))
    return Outcome(float(gam), norm, seconds)


def _child(queue, runner, name) -> None:
    queue.put(runner(name))


def bounded(runner, name: str, seconds: float) -> Outcome:
    """``runner(name)`` in a spawned child process (no fork: BLAS threads), stopped after
    ``seconds`` (SLICOT can hang)."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    child = context.Process(target=_child, args=(queue, runner, name), daemon=True)
    t0 = time.perf_counter()
    child.start()
    child.join(seconds)
    if child.is_alive():
        child.kill()
        child.join()
        return Outcome(seconds=time.perf_counter() - t0, note=f"stopped after {seconds:g} s")
    if queue.empty():
        return Outcome(seconds=time.perf_counter() - t0, note=f"crashed (exit {child.exitcode})")
    return queue.get()


def fmt(x: float | None) -> str:
    return "—" if x is None else f"{x:.5g}"


def peer_available(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def row(name: str, n: int, ours: Outcome, attempts: str, peers: dict[str, Outcome]) -> str:
    """One table row; ``peers`` maps each peer column group to its outcome (``None``: not run)."""
    cells = [name, str(n), fmt(ours.gamma), fmt(ours.norm), f"{ours.seconds:.2f}", attempts]
    for peer in peers.values():
        if peer is None:
            cells += ["—", "—", "—"]
        else:
            cells += [fmt(peer.gamma), fmt(peer.norm), f"{peer.seconds:.2f}"]
    peers = {tool: o for tool, o in peers.items() if o is not None}
    notes = "; ".join(
        f"{tool}: {o.note}" for tool, o in {"fdcontrol": ours, **peers}.items() if o.note
    )
    return "| " + " | ".join([*cells, notes]) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-n", type=int, default=20, help="largest state dimension")
    parser.add_argument("--problems", nargs="*", help="COMPleib names (default: all <= max-n)")
    parser.add_argument("--random", type=int, nargs="*", default=[10, 20], help="random sizes")
    parser.add_argument("--no-peers", action="store_true", help="fdcontrol only")
    parser.add_argument("--peer-timeout", type=float, default=60.0, help="s per peer run")
    args = parser.parse_args()

    names = args.problems or [
        p for p in compleib.names() if compleib.matrices(p)["A"].shape[0] <= args.max_n
    ]
    peers = [] if args.no_peers else [p for p in ("control", "dkpy") if peer_available(p)]
    header = ["problem", "n", "γ_min", "certified γ", "s", "attempts"]
    for peer in peers:
        header += [f"{peer} γ", f"{peer} ‖T‖∞", f"{peer} s"]
    print("| " + " | ".join([*header, "notes"]) + " |")
    print("|" + "---|" * (len(header) + 1))

    plant = paper_plant()
    ours, attempts = run_fdcontrol(plant)
    not_run = dict.fromkeys(peers)
    print(row("paper plant", plant.n, ours, attempts, not_run), flush=True)
    for n in args.random:
        plant = random_plant(n, seed=n)
        ours, attempts = run_fdcontrol(plant)
        print(row(plant.name, n, ours, attempts, not_run), flush=True)

    solved, seconds = 0, []
    for name in names:
        plant = compleib.load_plant(name)
        ours, attempts = run_fdcontrol(plant)
        solved += ours.norm is not None
        seconds.append(ours.seconds)
        results = {}
        if "control" in peers:
            results["control"] = bounded(run_python_control, name, args.peer_timeout)
        if "dkpy" in peers:
            results["dkpy"] = bounded(run_dkpy, name, args.peer_timeout)
        print(row(name, plant.n, ours, attempts, results), flush=True)
    if names:
        print(
            f"\nfdcontrol certified {solved} of {len(names)} COMPleib problems; median "
            f"{statistics.median(seconds):.2f} s per problem."
        )


if __name__ == "__main__":
    main()
