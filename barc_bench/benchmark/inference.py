"""Tests and intervals for claims from seeds: counts, orderings and censored times to solve.

Every function is deterministic (exact tests, or a Monte Carlo power with a fixed seed), so a claims table
is the same on every machine.

- Counts (k of n seeds): the Clopper-Pearson interval, and a two-sided Fisher exact test of k/n against the
  paper's own count; its power is the probability that the test rejects when the true rate is ``p_alt``, with
  the paper's count held as observed.
- Orderings (method A better than method B): the probability of improvement P(X > Y) + P(X = Y) / 2 over
  seed pairs (rliable's definition for one task) and a one-sided exact Mann-Whitney U test.
- Times to solve, censored (a seed that never solves within its budget): the Kaplan-Meier estimate and the
  log-rank test between arms.
- Performance profiles: the fraction of seeds whose score exceeds each threshold (rliable's run-score
  distribution).
- Two arms on the same seeds (matched by seed): the exact McNemar test of the seeds on which only one arm
  succeeded, and the Wilcoxon signed-rank test of the per-seed differences.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ALPHA = 0.05  # the level of every test
POWER = 0.8  # a test with less power than this at the stated alternative cannot tell: "inconclusive"
POWER_DRAWS = 2000  # Monte Carlo draws of the ordering test's power
POWER_SEED = 20190520
Scores = Sequence[float] | np.ndarray  # one number per seed (an array is read as its values)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a rate from ``k`` successes in ``n`` trials."""
    from scipy.stats import beta

    if not 0 <= k <= n or n < 1:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    a = (1 - confidence) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def fisher(k: int, n: int, k_ref: int, n_ref: int) -> float:
    """Two-sided Fisher exact p-value of ``k`` of ``n`` against ``k_ref`` of ``n_ref``."""
    from scipy.stats import fisher_exact

    return float(fisher_exact([[k, n - k], [k_ref, n_ref - k_ref]]).pvalue)


def fisher_power(n: int, k_ref: int, n_ref: int, p_alt: float, alpha: float = ALPHA) -> float:
    """The probability that :func:`fisher` rejects at ``alpha`` when ``n`` seeds each succeed with ``p_alt``
    (exact: a sum over the binomial outcomes), the reference count held as observed."""
    from scipy.stats import binom

    return float(sum(binom.pmf(k, n, p_alt) for k in range(n + 1) if fisher(k, n, k_ref, n_ref) < alpha))


def p_text(p: float) -> str:
    """A p-value as printed: three decimals below 0.1 (so that 0.048 does not read as 0.05), else two."""
    return "< 0.001" if p < 0.001 else f"{p:.3f}" if p < 0.1 else f"{p:.2f}"


@dataclass(frozen=True)
class Verdict:
    """A verdict word (consistent, inconsistent or inconclusive) and the test behind it, in words."""

    word: str
    test: str

    def __str__(self) -> str:
        return f"{self.word}: {self.test}"


def count_verdict(k: int, n: int, k_ref: int, n_ref: int, p_alt: float = 0.5) -> Verdict:
    """Our ``k`` of ``n`` against the paper's ``k_ref`` of ``n_ref``: inconsistent when Fisher's test rejects
    at 5 %, else consistent when the test had power >= 0.8 against a true rate of ``p_alt``, else
    inconclusive (the power is stated)."""
    p = fisher(k, n, k_ref, n_ref)
    test = f"Fisher p = {p_text(p)} against the paper's {k_ref}/{n_ref}"
    if p < ALPHA:
        return Verdict("inconsistent", test)
    power = fisher_power(n, k_ref, n_ref, p_alt)
    if power >= POWER:
        return Verdict("consistent", f"{test}; power {power:.2f} against a true rate of {p_alt:g}")
    return Verdict("inconclusive", f"{test}, but {n} seeds have power {power:.2f} against a true rate of {p_alt:g}")


def range_verdict(lo: float, hi: float, low: float, high: float, tolerance: float) -> Verdict:
    """A 95 % interval ``[lo, hi]`` of a per-seed metric against the paper's range ``[low, high]``:
    inconsistent when the interval misses the range, consistent when it lies within the range widened by
    ``tolerance`` on each side, else inconclusive (the interval is too wide to tell)."""
    rng = f"[{low:g}, {high:g}]"
    if hi < low or lo > high:
        return Verdict("inconsistent", f"the interval misses the paper's {rng}")
    if lo >= low - tolerance and hi <= high + tolerance:
        return Verdict("consistent", f"the interval lies within the paper's {rng} +- {tolerance:g}")
    return Verdict("inconclusive", f"the interval meets the paper's {rng} but reaches beyond it +- {tolerance:g}")


# -- orderings ---------------------------------------------------------------------------------------------
def probability_of_improvement(x: Scores, y: Scores) -> float:
    """P(X > Y) + P(X = Y) / 2 over all pairs of a seed of X and a seed of Y (rliable's, for one task)."""
    a, b = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
    return float(((a > b).sum() + 0.5 * (a == b).sum()) / (a.size * b.size))


def mann_whitney_greater(x: Sequence[float], y: Sequence[float]) -> float:
    """One-sided p-value of the Mann-Whitney U test that X tends to exceed Y (exact without ties, the
    normal approximation with its tie correction otherwise)."""
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(x, y, alternative="greater", method="auto").pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p-values, in the given order."""
    p = np.asarray(pvalues, float)
    order = np.argsort(p, kind="stable")
    adjusted = np.empty_like(p)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    out: list[float] = adjusted.tolist()
    return out


def ordering_power(n: int, m: int, improvement: float = 0.9, tests: int = 1) -> float:
    """Power of :func:`mann_whitney_greater` (Holm over ``tests`` comparisons) with ``n`` and ``m`` seeds when
    P(X > Y) = ``improvement`` (normal scores shifted apart), by a fixed-seed Monte Carlo."""
    from scipy.stats import mannwhitneyu, norm

    shift = float(np.sqrt(2.0) * norm.ppf(improvement))
    rng = np.random.default_rng(POWER_SEED)
    x = rng.standard_normal((POWER_DRAWS, n)) + shift
    y = rng.standard_normal((POWER_DRAWS, m))
    p = mannwhitneyu(x, y, alternative="greater", method="exact", axis=1).pvalue
    return float(np.mean(p < ALPHA / tests))


# -- censored times to solve -------------------------------------------------------------------------------
def kaplan_meier(times: Sequence[float], solved: Sequence[bool]) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan-Meier estimate of the fraction of seeds still unsolved: step times and the survival just
    after each (a seed that never solved is censored at its ``times`` entry, its last iteration)."""
    t, e = np.asarray(times, float), np.asarray(solved, bool)
    steps, surv, s = [0.0], [1.0], 1.0
    for u in np.unique(t[e]):
        at_risk = int(np.sum(t >= u))
        s *= 1.0 - int(np.sum((t == u) & e)) / at_risk
        steps.append(float(u))
        surv.append(s)
    return np.array(steps), np.array(surv)


def log_rank(times: Sequence[Sequence[float]], solved: Sequence[Sequence[bool]]) -> float:
    """The log-rank test's p-value (chi-square, one degree of freedom per arm beyond the first) that the arms'
    times to solve come from one distribution."""
    from scipy.stats import chi2

    groups = [(np.asarray(t, float), np.asarray(e, bool)) for t, e in zip(times, solved, strict=True)]
    all_t = np.concatenate([t for t, _ in groups])
    all_e = np.concatenate([e for _, e in groups])
    k = len(groups)
    observed_minus_expected = np.zeros(k)
    cov = np.zeros((k, k))
    for u in np.unique(all_t[all_e]):
        at_risk = np.array([np.sum(t >= u) for t, _ in groups], float)
        events = np.array([np.sum((t == u) & e) for t, e in groups], float)
        n, d = at_risk.sum(), events.sum()
        observed_minus_expected += events - d * at_risk / n
        if n > 1:
            f = d * (n - d) / (n - 1) / n
            cov += f * (np.diag(at_risk) - np.outer(at_risk, at_risk) / n)
    z, v = observed_minus_expected[:-1], cov[:-1, :-1]
    if not np.any(v):
        return 1.0
    stat = float(z @ np.linalg.pinv(v) @ z)
    return float(chi2.sf(stat, k - 1))


def performance_profile(scores: Scores, thresholds: Scores) -> np.ndarray:
    """The fraction of seeds whose score exceeds each threshold (rliable's run-score distribution)."""
    s = np.asarray(scores, float)[:, None]
    fractions: np.ndarray = (s > np.asarray(thresholds, float)[None, :]).mean(axis=0)
    return fractions


# -- two arms on the same seeds ----------------------------------------------------------------------------
def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value: among the seeds on which exactly one of two arms succeeded
    (``only_a`` + ``only_b`` discordant seeds), a binomial test of an even split; 1 without discordant seeds."""
    from scipy.stats import binomtest

    n = only_a + only_b
    return 1.0 if n == 0 else float(binomtest(only_a, n, 0.5).pvalue)


def mcnemar_floor(discordant: int) -> float:
    """The smallest p-value :func:`mcnemar_exact` can give with ``discordant`` discordant seeds (all on one
    side): above 0.05 (five or fewer), the seeds cannot tell the arms apart whatever they show."""
    return min(1.0, 2.0 * 0.5**discordant)


def wilcoxon_signed_rank(x: Scores, y: Scores) -> float:
    """Two-sided p-value of the Wilcoxon signed-rank test of the paired differences ``x - y`` (seeds with no
    difference dropped; exact without ties, the normal approximation otherwise); 1 when every pair ties."""
    from scipy.stats import wilcoxon

    d = np.asarray(x, float) - np.asarray(y, float)
    if not np.any(d):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", method="auto").pvalue)
