"""How the leaderboard ranks and prints methods: bootstrap intervals, interval ranks with ties, the method
order, markdown tables (shared by the task tables of :mod:`.page` and the all-tasks table of :mod:`.alltasks`)."""

from __future__ import annotations

from collections.abc import Sequence

from barc_bench.benchmark import stats
from barc_bench.benchmark.provenance import DASH
from barc_bench.curricula import NAMES

CONFIDENCE = 0.95

Interval = tuple[float, float, float]  # (point, low, high)


def method_key(method: str) -> tuple[int, str]:
    """Sort key of a method name: registered curricula in registry order, variants after their base, then the
    rest alphabetically."""
    base = method.split("@")[0]
    return (NAMES.index(base) if base in NAMES else len(NAMES), method)


def _interval(scores: Sequence[float], statistic: str) -> Interval:
    return stats.bootstrap_ci(scores, stats.STATISTICS[statistic], confidence=CONFIDENCE)


def _fmt(ci: Interval, fmt: str) -> str:
    point, lo, hi = ci
    return f"{point:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def ranks(intervals: dict[str, Interval]) -> dict[str, int]:
    """Rank per method: 1 + the number of methods whose interval lies entirely above this one's (low end above
    this high end). Overlapping intervals can share a rank (a tie); ranks need not be consecutive."""
    return {m: 1 + sum(o[1] > ci[2] for o in intervals.values()) for m, ci in intervals.items()}


def ranked(intervals: dict[str, Interval]) -> list[tuple[str, str]]:
    """(method, rank cell) best first: by rank, then by the point estimate (descending), then method order. A
    rank shared with another method reads ``=N``."""
    rank = ranks(intervals)
    order = sorted(intervals, key=lambda m: (rank[m], -intervals[m][0], method_key(m)))
    shared = {r for r in rank.values() if list(rank.values()).count(r) > 1}
    return [(m, f"={rank[m]}" if rank[m] in shared else str(rank[m])) for m in order]


def _table(rows: list[dict[str, str]]) -> list[str]:
    """A markdown table; the columns are the union of the rows' keys in first-seen order (missing cells: a dash,
    a column no row has is absent, the to-solve columns follow *Solved*); a ``|`` in a cell is escaped."""
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    if any(c.endswith("(median of solved)") for c in cols):  # keep the to-solve columns next to Solved
        solve = [c for c in cols if c.endswith("(median of solved)")]
        cols = [c for c in cols if c not in solve]
        at = cols.index("Solved") + 1 if "Solved" in cols else len(cols)
        cols[at:at] = solve
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(r.get(c, DASH).replace("|", "\\|") for c in cols) + " |" for r in rows]
    return lines
