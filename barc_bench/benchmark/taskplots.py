"""The numbers behind the board's per-task figures, in the style of rliable (Agarwal et al., 2021): per task,
the performance profile of the success rate (the fraction of a method's runs whose success rate exceeds each
threshold, with a bootstrap band), the IQM of the primary metric with its 95 % bootstrap interval per method,
and the probability of improvement P(X > Y) with its interval for each pair of ranked methods.
:mod:`barc_bench.viz.board` draws them; ``barc-bench leaderboard`` writes them to ``leaderboard/figures/``.

The numbers are computed with numpy (:mod:`.stats`, :mod:`.inference`), not with the ``rliable`` package:
rliable is a development dependency only (its bootstrap needs ``arch``), and the board must build on a plain
install. ``tests/test_html_page.py`` checks them against rliable 1.2.0: the IQM, the profile and the
probability of improvement exactly, the intervals up to the bootstrap's draws.

Every interval uses the page's bootstrap (:data:`.stats.DEFAULT_REPS` resamples, seed
:data:`.stats.DEFAULT_SEED`), so the figures are the same on every build. Which runs count: the profile and
the IQM use the same records as the table's cells (every latest record of the method); the probability of
improvement uses the ranked methods only, on the protocol's seeds (what the rank uses). Unranked methods
(short of the protocol's seeds) are in the profile and the IQM panel, marked, never in a comparison.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from barc_bench.benchmark import inference, stats
from barc_bench.benchmark.page import (
    UNRANKED,
    Board,
    group_by_task,
    load_board,
    primary_scores,
    split_ranked,
)
from barc_bench.benchmark.ranking import CONFIDENCE, Interval
from barc_bench.spec import TaskSpec, load_spec

FIGURES_DIR = "figures"  # beside the pages
PROFILE_POINTS = 101  # thresholds 0, 0.01, ..., 1 of the success rate


def figure_file(task: str) -> str:
    """The figure of a task, relative to the pages' folder."""
    return f"{FIGURES_DIR}/board_{task}.png"


@dataclass(frozen=True)
class Band:
    """A curve with its pointwise bootstrap interval."""

    point: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]


@dataclass(frozen=True)
class Improvement:
    """P(``better`` > ``worse``) + P(tie) / 2 over pairs of their runs, with its bootstrap interval; ``better`` is
    the one ranked higher."""

    better: str
    worse: str
    point: float
    low: float
    high: float


@dataclass(frozen=True)
class TaskFigure:
    """Everything one task's figure shows (the module docstring says which runs count where)."""

    task: str
    metric: str  # the primary metric in words: "success rate" or "return"
    methods: tuple[str, ...]  # ranked best first, then unranked
    ranks: dict[str, str]  # the rank cell of each method (UNRANKED for the unranked)
    seeds: dict[str, int]  # runs per method
    required_seeds: int  # the protocol's seeds
    iqm: dict[str, Interval]  # of the primary metric
    taus: tuple[float, ...]
    profile: dict[str, Band]  # of the success rate
    improvement: tuple[Improvement, ...]

    def ranked(self, method: str) -> bool:
        return self.ranks[method] != UNRANKED


def _quantiles(replicates: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The percentile interval of bootstrap replicates (axis 0), widened to hold the point estimate."""
    alpha = (1 - CONFIDENCE) / 2
    lo, hi = np.quantile(replicates, [alpha, 1 - alpha], axis=0)
    return np.minimum(lo, point), np.maximum(hi, point)


def profile_band(scores: Sequence[float], taus: Sequence[float], seed: int = stats.DEFAULT_SEED) -> Band:
    """The performance profile of ``scores`` at ``taus`` (:func:`.inference.performance_profile`) and its
    pointwise percentile-bootstrap interval over the runs."""
    s = np.asarray(scores, float)
    t = np.asarray(taus, float)
    point = inference.performance_profile(s, t)
    rng = np.random.default_rng(seed)
    resampled = s[rng.integers(0, s.size, size=(stats.DEFAULT_REPS, s.size))]
    replicates = (resampled[:, :, None] > t[None, None, :]).mean(axis=1)
    lo, hi = _quantiles(replicates, point)
    return Band(tuple(point.tolist()), tuple(lo.tolist()), tuple(hi.tolist()))


def improvement_interval(
    x: Sequence[float], y: Sequence[float], seed: int = stats.DEFAULT_SEED
) -> tuple[float, float, float]:
    """(point, low, high) of the probability of improvement P(X > Y) + P(X = Y) / 2
    (:func:`.inference.probability_of_improvement`); the bootstrap resamples the runs of X and of Y
    independently (rliable's, for one task)."""
    a, b = np.asarray(x, float), np.asarray(y, float)
    point = inference.probability_of_improvement(a, b)
    rng = np.random.default_rng(seed)
    ra = a[rng.integers(0, a.size, size=(stats.DEFAULT_REPS, a.size))][:, :, None]
    rb = b[rng.integers(0, b.size, size=(stats.DEFAULT_REPS, b.size))][:, None, :]
    replicates = ((ra > rb) + 0.5 * (ra == rb)).mean(axis=(1, 2))
    lo, hi = _quantiles(replicates, np.asarray(point))
    return point, float(lo), float(hi)


def task_figure(spec: TaskSpec, methods: Mapping[str, list[dict[str, Any]]]) -> TaskFigure:
    """The figure's numbers for one task from its methods' latest records."""
    top, rest = split_ranked(spec, methods)
    order = [m for m, _ in top] + rest
    ranks = {m: r for m, r in top} | {m: UNRANKED for m in rest}
    taus = tuple(float(t) for t in np.linspace(0.0, 1.0, PROFILE_POINTS))
    protocol = set(spec["protocol"]["seeds"])
    on_protocol = {m: [r for r in methods[m] if r["seed"] in protocol] for m, _ in top}
    pairs = []
    for i, (better, _) in enumerate(top):
        for worse, _ in top[i + 1 :]:
            x, y = primary_scores(spec, on_protocol[better]), primary_scores(spec, on_protocol[worse])
            pairs.append(Improvement(better, worse, *improvement_interval(x, y)))
    return TaskFigure(
        task=spec.name,
        metric="return" if spec["protocol"]["metric"] == "return" else "success rate",
        methods=tuple(order),
        ranks=ranks,
        seeds={m: len(methods[m]) for m in order},
        required_seeds=len(protocol),
        iqm={m: stats.bootstrap_ci(primary_scores(spec, methods[m]), stats.iqm, confidence=CONFIDENCE) for m in order},
        taus=taus,
        profile={m: profile_band([r["success_rate"] for r in methods[m]], taus) for m in order},
        improvement=tuple(pairs),
    )


def board_figures(by_task: Board) -> list[TaskFigure]:
    """The figures' numbers of every task with records, by task name."""
    return [task_figure(load_spec(name), by_task[name]) for name in sorted(by_task)]


def read_figures(results_dir: str | Path) -> list[TaskFigure]:
    """:func:`board_figures` of a results folder's records."""
    records, _, _ = load_board(results_dir)
    return board_figures(group_by_task(records))
