"""Coverage of the false-alarm rate interval (``run_rate``, Fay–Feuer) by simulation.

Run: ``python benchmarks/rate_coverage.py [--replications 4000] [--seed 0]``.

For each scenario of ``tests/rate_scenarios.py`` (known rate; Poisson, compound Poisson with
Poisson or geometric cluster sizes, the runtime's CUSUM with reset on an AR(1) residual) it
prints the share of replications whose 95 % interval contains the true rate, beside that of
the t interval on the per-run counts it replaced (Garwood at zero alarms), the mean count,
the mean number of runs with alarms and the dispersion of the per-run counts. Nothing is
asserted; ``tests/test_rate_intervals.py`` asserts the regime ``run_rate`` states.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.stats

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import rate_scenarios as rs

#: ``(label, scenario, arguments)``; ``n`` runs per replication.
SCENARIOS = (
    ("Poisson, 3 expected", rs.poisson, dict(mean=3, n=300)),
    ("Poisson, 7.5 expected", rs.poisson, dict(mean=7.5, n=300)),
    ("Poisson, 15 expected", rs.poisson, dict(mean=15, n=300)),
    ("Poisson, 30 expected", rs.poisson, dict(mean=30, n=300)),
    ("Poisson, 100 expected", rs.poisson, dict(mean=100, n=300)),
    ("Neyman A, 3 clusters of mean 2", rs.neyman_a, dict(clusters=3, size=2, n=300)),
    ("Neyman A, 5 clusters of mean 2", rs.neyman_a, dict(clusters=5, size=2, n=300)),
    ("Neyman A, 10 clusters of mean 2", rs.neyman_a, dict(clusters=10, size=2, n=300)),
    ("Neyman A, 30 clusters of mean 2", rs.neyman_a, dict(clusters=30, size=2, n=300)),
    ("geometric, 3 clusters of mean 3", rs.geometric, dict(clusters=3, size=3, n=300)),
    ("geometric, 5 clusters of mean 3", rs.geometric, dict(clusters=5, size=3, n=300)),
    ("geometric, 10 clusters of mean 3", rs.geometric, dict(clusters=10, size=3, n=300)),
    ("geometric, 30 clusters of mean 3", rs.geometric, dict(clusters=30, size=3, n=300)),
    ("CUSUM on AR(1), 20 runs", rs.ar1_cusum, dict(n=20)),
    ("CUSUM on AR(1), 40 runs", rs.ar1_cusum, dict(n=40)),
    ("CUSUM on AR(1), 100 runs", rs.ar1_cusum, dict(n=100)),
)


def t_interval_coverage(counts: np.ndarray, truth: float) -> float:
    """Coverage of the interval ``run_rate`` used before: a t interval from the spread of
    the per-run counts, the Garwood interval when no run alarmed (counts, not rates)."""
    n = counts.shape[1]
    total = counts.sum(axis=1)
    half = scipy.stats.t.ppf(0.975, n - 1) * counts.std(axis=1, ddof=1) * np.sqrt(n)
    zero_high = scipy.stats.chi2.ppf(0.975, 2) / 2
    inside = np.where(
        total == 0, truth <= zero_high, (total - half <= truth) & (truth <= total + half)
    )
    return float(inside.mean())


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replications", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    m = args.replications
    print(
        f"95 % intervals, {m} replications per scenario (Monte-Carlo standard error of a "
        f"coverage of 0.95: {np.sqrt(0.95 * 0.05 / m):.4f})"
    )
    print(
        "| scenario | mean count | runs with alarms | dispersion | coverage (Fay–Feuer) | "
        "coverage (t interval, before) |"
    )
    print("|---|---|---|---|---|---|")
    for i, (label, scenario, kwargs) in enumerate(SCENARIOS):
        rng = np.random.default_rng([args.seed, i])
        counts, truth = scenario(rng, m=m, **kwargs)
        d = rs.describe(counts)
        print(
            f"| {label} | {d['mean_count']:.3g} | {d['mean_runs_with_alarms']:.3g} | "
            f"{d['dispersion']:.2f} | {rs.coverage(counts, truth):.3f} | "
            f"{t_interval_coverage(counts, truth):.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
