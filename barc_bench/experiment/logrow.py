"""The one schema of a run's log row (``log.jsonl``, one row per outer iteration): :class:`LogRow`. The runner
writes it (:meth:`barc_bench.experiment.iteration.OpenIteration.row`), :func:`barc_bench.experiment.rundir.read_log`
checks every row it reads against it, and records, figures and the page read their fields through it."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypedDict, cast

# the row's "time" split, seconds: "curriculum" is reachability + BRS sampling + selection for BaRC (random
# rollouts for the random curriculum), "evaluation" the test starts + BaRC's Evaluate(rho), "evaluate_rho"
# BaRC's Evaluate(rho) alone
TIME_KEYS = ("total", "simulation", "learning", "curriculum", "evaluation", "evaluate_rho")


class LogRow(TypedDict):
    """One outer iteration of one seed."""

    iteration: int  # 0-based
    frames: int  # environment frames so far (the run's, cumulative)
    test_success: float  # share of the task's test starts the iteration's policy solves (deterministic)
    test_return: float  # their mean undiscounted return
    train_episode_return: float  # mean return of the iteration's training episodes
    train_episodes: int
    rounds: int  # TrainPolicy rounds in the iteration (BaRC: until the stage passed or the cap)
    round_log: list[dict[str, Any]]  # per round: the curriculum's fields, rho, train episodes and success, PPO
    n_starts: int | None  # the last round's starts (the curriculum's own count)
    n_old_starts: int | None  # of them replayed old starts
    brs_bounds: Any  # BaRC: the BRS's bounding box per state component (None for the other curricula)
    solved: bool  # test_success reached the task's solved threshold
    wall_time: float  # seconds of training so far (cumulative)
    time: dict[str, float]  # this iteration's seconds, split as TIME_KEYS


LOG_KEYS = tuple(LogRow.__annotations__)  # every row has exactly these


def is_count(v: Any) -> bool:
    """A non-negative integer (not a bool): the value check shared with the record schema."""
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def is_finite(v: Any) -> bool:
    """A finite number (not a bool): the value check shared with the record schema."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _opt_count(v: Any) -> bool:
    return v is None or is_count(v)


# The value each field must have (what a record is derived from, and what figures read).
LOG_TYPES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "iteration": (is_count, "a non-negative integer"),
    "frames": (is_count, "a non-negative integer"),
    "test_success": (lambda v: is_finite(v) and 0 <= v <= 1, "a fraction in [0, 1]"),
    "test_return": (is_finite, "a finite number"),
    "train_episode_return": (is_finite, "a finite number"),
    "train_episodes": (is_count, "a non-negative integer"),
    "rounds": (is_count, "a non-negative integer"),
    "round_log": (lambda v: isinstance(v, list) and all(isinstance(e, dict) for e in v), "a list of objects"),
    "n_starts": (_opt_count, "null or a non-negative integer"),
    "n_old_starts": (_opt_count, "null or a non-negative integer"),
    "brs_bounds": (lambda v: True, "anything"),
    "solved": (lambda v: isinstance(v, bool), "true or false"),
    "wall_time": (lambda v: is_finite(v) and v >= 0, "a finite number of seconds"),
    "time": (lambda v: isinstance(v, dict) and all(is_finite(x) for x in v.values()), "an object of seconds"),
}


def check_row(row: Any) -> LogRow:
    """``row`` if it is a :class:`LogRow`; KeyError (a missing field) or TypeError (an unknown field, a bad
    value) naming the field otherwise."""
    if not isinstance(row, dict):
        raise TypeError(f"a log row is a JSON object, got {type(row).__name__}")
    for key in LOG_KEYS:
        if key not in row:
            raise KeyError(key)
    unknown = sorted(set(row) - set(LOG_KEYS))
    if unknown:
        raise TypeError(f"unknown field {unknown[0]!r}")
    for key, (ok, what) in LOG_TYPES.items():
        if not ok(row[key]):
            raise TypeError(f"field {key!r} is {row[key]!r}, not {what}")
    return cast(LogRow, row)  # checked field by field above
