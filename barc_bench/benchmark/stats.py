"""Aggregate statistics over seeds: mean, interquartile mean (IQM) and stratified percentile-bootstrap
confidence intervals, as in rliable (Agarwal et al., 2021).

Conventions: a *stratum* is one task; its scores are one number per run (seed). The stratified bootstrap
resamples runs with replacement within each stratum separately (never across tasks), recomputes the
statistic on the pooled resample, and reports the percentile interval. The IQM is
``scipy.stats.trim_mean(x, 0.25)``: the mean after cutting ``floor(n / 4)`` scores from each end (what rliable
computes; for n = 5 it is the mean of the middle three).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats as sps

DEFAULT_REPS = 2000
DEFAULT_SEED = 20190520
Statistic = Callable[[np.ndarray], np.ndarray]


def mean(x: np.ndarray) -> np.ndarray:
    """Mean over the last axis."""
    out: np.ndarray = np.mean(x, axis=-1)
    return out


def iqm(x: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis (25 % trimmed mean)."""
    out: np.ndarray = sps.trim_mean(x, 0.25, axis=-1)
    return out


STATISTICS: dict[str, Statistic] = {"mean": mean, "iqm": iqm}


def stratified_bootstrap(
    strata: Sequence[Sequence[float]],
    statistic: Statistic,
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int = DEFAULT_SEED,
) -> tuple[float, float, float]:
    """(point estimate, CI low, CI high) of ``statistic`` of the pooled scores of all strata.

    ``statistic`` maps an array (..., n) to (...). Each bootstrap replicate draws ``len(s)`` runs with
    replacement from every stratum ``s``; the interval is the (1 - confidence) / 2 and (1 + confidence) / 2
    percentiles of the replicates. A fixed ``seed`` makes the interval reproducible.
    """
    arrays = [np.asarray(s, dtype=np.float64) for s in strata]
    if not arrays or any(a.ndim != 1 or a.size == 0 for a in arrays):
        raise ValueError("every stratum needs at least one score (a 1-D sequence)")
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("scores must be finite")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    point = float(statistic(np.concatenate(arrays)))
    rng = np.random.default_rng(seed)
    resampled = np.concatenate([a[rng.integers(0, a.size, size=(reps, a.size))] for a in arrays], axis=1)
    replicates = statistic(resampled)
    alpha = (1 - confidence) / 2
    lo, hi = np.quantile(replicates, [alpha, 1 - alpha])
    # percentiles of replicates of the mean of identical numbers can differ from them in the last ulp
    return point, float(min(lo, point)), float(max(hi, point))


def bootstrap_ci(
    scores: Sequence[float],
    statistic: Statistic,
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = 0.95,
    seed: int = DEFAULT_SEED,
) -> tuple[float, float, float]:
    """One stratum (one task): :func:`stratified_bootstrap` of a single list of per-seed scores."""
    return stratified_bootstrap([scores], statistic, reps=reps, confidence=confidence, seed=seed)


def median_of_solved(values: Sequence[float | None]) -> tuple[float | None, int]:
    """(median over the solved seeds, how many solved): ``None`` marks a seed that never solved and is left out
    (a median over all seeds with unsolved ones as infinity is undefined as soon as half never solved); the
    median is None when no seed solved."""
    solved = [float(v) for v in values if v is not None]
    return (float(np.median(solved)) if solved else None), len(solved)
