"""Benchmark: the continuous H∞ norm against SLICOT AB13DD and exact references, main's beside
today's, in one run.

Run: ``python benchmarks/bench_norms_reference.py [--per-class 40] [--max-n 60]
[--problems AC1 HE6 ...] [--baseline-rev 2eb3a2f] [--no-compleib]``. Needs slycot.

1. Random systems by damping class (``tests/reference_hinf.modal_system``: lightly damped pairs
   of damping log-uniform in the class, 0.1-100 rad/s, similarity of condition <= 10; 2-12
   states, 1-3 inputs and outputs): the largest ``|norm / AB13DD - 1|`` of main's norm and of
   today's. A second set stresses the range: 1e-3..1e4 rad/s, up to 40 states.
2. Sharp peaks of non-normal realisations with an exact modal form
   (``tests/reference_hinf.sharp_peak_system``): the error of main, AB13DD and today's norm
   against the modal form's, and today's ``uncertainty``.
3. COMPleib (``benchmarks/compleib``): fdcontrol's design of each problem (default engine),
   its certificate, and AB13DD on each non-empty block of the same closed loop: the largest
   relative difference, the certificate's uncertainty and seconds.

Nothing is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import slycot

import compleib
from fdcontrol import synthesize
from fdcontrol.analysis.certify import BLOCKS, certify
from fdcontrol.analysis.norms import hinf_peak
from fdcontrol.analysis.schur_form import SchurForm
from fdcontrol.errors import FdcontrolError
from fdcontrol.systems.closed_loop import closed_loop
from main_baseline import BASELINE_REV, module_at
from reference_hinf import modal_system, sharp_peak_system

CLASSES = [(1e-1, 1.0), (1e-2, 1e-1), (1e-3, 1e-2), (1e-4, 1e-3), (1e-5, 1e-4)]


def ab13dd(A, B, C, D) -> tuple[float, float]:
    """AB13DD's peak gain and frequency (tolerance 1e-10)."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    gain, omega = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D, 1e-10)
    return float(gain), float(omega)


def refined_at(A, B, C, D, omega: float) -> float:
    """σ̄(G(jω)) of the exact data by iterative refinement (:meth:`SchurBlock.accurate`)."""
    return SchurForm(A).block(B, C, D).accurate(omega).sigma


def random_rows(main_norms, per_class: int, wide: bool) -> None:
    """Rows of part 1: per damping class the largest ``|norm / AB13DD - 1|`` of main and
    today; AB13DD's own error (its gain against the refined σ̄ at its frequency); and how far
    the refined σ̄ at AB13DD's frequency rises above today's norm (<= 0: never)."""
    title = "1e-3..1e4 rad/s, 2-40 states" if wide else "0.1..100 rad/s, 2-12 states"
    print(f"\n### random systems ({title}), {per_class} per class")
    print(
        "| damping | systems | main vs AB13DD | new vs AB13DD | AB13DD's own error "
        "| refined at AB13DD's ω / new - 1 | new: max uncertainty |"
    )
    print("|---|---|---|---|---|---|---|")
    for k, zeta in enumerate(CLASSES):
        rng = np.random.default_rng(1000 * wide + k)
        worst = {"main": 0.0, "new": 0.0, "own": 0.0, "above": -np.inf, "unc": 0.0}
        for _ in range(per_class):
            n = rng.integers(2, 41 if wide else 13)
            m, p = rng.integers(1, 4), rng.integers(1, 4)
            decades = (-3.0, 4.0) if wide else (-1.0, 2.0)
            feedthrough = bool(rng.random() < 0.6)
            A, B, C, D = modal_system(rng, n, m, p, zeta, feedthrough=feedthrough, decades=decades)
            gain, omega = ab13dd(A, B, C, D)
            new = hinf_peak(A, B, C, D)
            exact = refined_at(A, B, C, D, omega)
            worst["new"] = max(worst["new"], abs(new.norm / gain - 1))
            worst["main"] = max(worst["main"], abs(main_norms.hinf_norm(A, B, C, D) / gain - 1))
            worst["own"] = max(worst["own"], abs(gain / exact - 1))
            worst["above"] = max(worst["above"], exact / new.norm - 1)
            worst["unc"] = max(worst["unc"], new.uncertainty)
        cells = " | ".join(f"{worst[key]:.1e}" for key in ("main", "new", "own", "above", "unc"))
        print(f"| {zeta[0]:g}..{zeta[1]:g} | {per_class} | {cells} |", flush=True)


def sharp_rows(main_norms) -> None:
    print("\n### sharp peaks of non-normal realisations, against the exact modal form")
    print("| fast pole | coupling | main error | AB13DD error | new error | new uncertainty |")
    print("|---|---|---|---|---|---|")
    for fast, coupling in [(10, 2), (12, 2), (14, 2), (10, 4), (12, 4), (14, 4), (12, 8), (12, 16)]:
        system, modal = sharp_peak_system(fast, coupling)
        reference = hinf_peak(*modal).norm
        new = hinf_peak(*system)
        errors = [
            main_norms.hinf_norm(*system) / reference - 1,
            ab13dd(*system)[0] / reference - 1,
            new.norm / reference - 1,
        ]
        cells = " | ".join(f"{e:.1e}" for e in errors)
        print(f"| -2^{fast} | {coupling} | {cells} | {new.uncertainty:.1e} |", flush=True)


def compleib_rows(names) -> None:
    """Rows of part 3: per problem the certified γ, AB13DD on the whole loop, the largest
    relative difference over the non-empty blocks, AB13DD's own error there (its gain
    against the refined σ̄ at its frequency), how far AB13DD's gain lies below the refined
    σ̄ at today's peak frequency (> 0: AB13DD missed the peak), the certificate's
    uncertainty and seconds."""
    print("\n### COMPleib: certificates of fdcontrol's designs against AB13DD")
    print(
        "| problem | n | certified γ | AB13DD | max rel diff | AB13DD's own error "
        "| AB13DD below a σ̄ attained | uncertainty | certify s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    worst = worst_own = 0.0
    for name in names:
        plant = compleib.load_plant(name)
        try:
            design = synthesize(plant, require_certified=False)
        except FdcontrolError as exc:
            print(f"| {name} | {plant.n} | design failed: {str(exc).splitlines()[0][:60]} |")
            continue
        t0 = time.perf_counter()
        cert = certify(plant, design.controller)
        seconds = time.perf_counter() - t0
        loop = closed_loop(plant, design.controller)
        norms = [cert.gamma_verified, cert.hinf_zd, cert.hinf_zf, cert.hinf_e]
        diff, own, below, total = 0.0, 0.0, 0.0, float("nan")
        for (outputs, inputs), norm in zip(BLOCKS, norms, strict=True):
            A, B, C, D = loop.block(outputs, inputs)
            if B.shape[1] and C.shape[0] and np.isfinite(norm):
                gain, omega = ab13dd(A, B, C, D)
                total = gain if np.isnan(total) else total
                diff = max(diff, abs(norm / gain - 1))
                own = max(own, abs(gain / refined_at(A, B, C, D, omega) - 1))
                ours = hinf_peak(A, B, C, D).frequency
                below = max(below, refined_at(A, B, C, D, ours) / gain - 1)
        worst, worst_own = max(worst, diff), max(worst_own, own)
        print(
            f"| {name} | {plant.n} | {cert.gamma_verified:.6g} | {total:.6g} | {diff:.1e} | "
            f"{own:.1e} | {below:.1e} | {cert.uncertainty:.1e} | {seconds:.3f} |",
            flush=True,
        )
    print(
        f"\nlargest relative difference over the COMPleib certificates: {worst:.1e} "
        f"(AB13DD's own evaluation error up to {worst_own:.1e})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-class", type=int, default=40)
    parser.add_argument("--max-n", type=int, default=60)
    parser.add_argument("--problems", nargs="*")
    parser.add_argument("--baseline-rev", default=BASELINE_REV)
    parser.add_argument("--no-compleib", action="store_true")
    args = parser.parse_args()
    main_norms = module_at("python/fdcontrol/analysis/norms.py", args.baseline_rev)
    print(f"baseline: analysis/norms.py at {args.baseline_rev}")
    random_rows(main_norms, args.per_class, wide=False)
    random_rows(main_norms, args.per_class, wide=True)
    sharp_rows(main_norms)
    if not args.no_compleib:
        names = args.problems or [
            p for p in compleib.names() if compleib.matrices(p)["A"].shape[0] <= args.max_n
        ]
        compleib_rows(names)


if __name__ == "__main__":
    main()
