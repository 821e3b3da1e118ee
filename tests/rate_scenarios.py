"""Alarm-count scenarios with a known rate, for the coverage of the false-alarm interval
(:func:`fdcontrol.detection.calibration.run_rate`): Poisson counts, compound Poisson counts
(clusters arriving as a Poisson process inside independent runs: Neyman type A with
Poisson cluster sizes, and geometric cluster sizes), and the alarms of the runtime's CUSUM
with reset on an AR(1) residual, whose clusters come from the residual's correlation.

Each scenario returns ``(counts, truth)``: an ``(M, n)`` integer array, ``M`` replications
of ``n`` independent runs, and the expected count of one replication.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from fdcontrol.detection.calibration import count_alarms, run_rate

#: Hours of one run in the count scenarios (9 s, the validation runs' monitored time).
RUN_HOURS = 9.0 / 3600.0


def poisson(rng, mean: float, n: int, m: int):
    """Independent Poisson counts, ``mean`` expected events per replication of ``n`` runs."""
    return rng.poisson(mean / n, (m, n)), float(mean)


def neyman_a(rng, clusters: float, size: float, n: int, m: int):
    """Neyman type A: Poisson(clusters / n) clusters per run, each of Poisson(size) events
    (a cluster may be empty); the sum of ``K`` such clusters is Poisson(``K · size``)."""
    k = rng.poisson(clusters / n, (m, n))
    return rng.poisson(k * size), float(clusters * size)


def geometric(rng, clusters: float, size: float, n: int, m: int):
    """Poisson(clusters / n) clusters per run, each of geometric size on 1, 2, … with mean
    ``size``; the sum of ``K`` such sizes is ``K`` plus a negative binomial(``K``, ``1/size``)."""
    k = rng.poisson(clusters / n, (m, n))
    counts = np.zeros_like(k)
    some = k > 0
    counts[some] = k[some] + rng.negative_binomial(k[some], 1.0 / size)
    return counts, float(clusters * size)


def ar1_cusum_counts(
    rng, runs: int, *, pole: float, k: float, h: float, samples: int, chunk: int = 4000
) -> np.ndarray:
    """Alarms per run of the runtime's CUSUM with reset (``k``, ``h`` in units of the
    residual's standard deviation) on ``runs`` independent AR(1) residuals
    ``r[t] = pole r[t-1] + e[t]`` of ``samples`` samples, started in the stationary law."""
    sigma = 1.0 / np.sqrt(1.0 - pole * pole)
    out = []
    for start in range(0, runs, chunk):
        width = min(chunk, runs - start)
        e = rng.standard_normal((samples, width))
        zi = (pole * sigma * rng.standard_normal(width))[None, :]
        r = scipy.signal.lfilter([1.0], [1.0, -pole], e, axis=0, zi=zi)[0]
        out.append(count_alarms(np.ascontiguousarray(r), k, h, 0.0, sigma))
    return np.concatenate(out)


def ar1_cusum(rng, n: int, m: int, *, pole=0.97, k=2.0, h=8.0, samples=500, truth_runs=None):
    """``m`` replications of ``n`` CUSUM-on-AR(1) runs; the truth is the mean count of
    ``truth_runs`` (default ``n · m``) other runs, times ``n``."""
    kwargs = dict(pole=pole, k=k, h=h, samples=samples)
    counts = ar1_cusum_counts(rng, n * m, **kwargs).reshape(m, n)
    truth = ar1_cusum_counts(rng, truth_runs or n * m, **kwargs).mean() * n
    return counts, float(truth)


def coverage(counts: np.ndarray, truth: float, confidence: float = 0.95) -> float:
    """Share of the replications whose :func:`run_rate` interval contains the true rate."""
    rate = truth / (counts.shape[1] * RUN_HOURS)
    return float(np.mean([run_rate(row, RUN_HOURS, confidence).contains(rate) for row in counts]))


def describe(counts: np.ndarray) -> dict:
    """Mean count, mean runs with alarms and the pooled dispersion of the per-run counts."""
    per_run = counts.ravel()
    return {
        "mean_count": float(counts.sum(axis=1).mean()),
        "mean_runs_with_alarms": float((counts > 0).sum(axis=1).mean()),
        "dispersion": float(per_run.var() / per_run.mean()) if per_run.mean() else 1.0,
    }
