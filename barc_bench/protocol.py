"""The evaluation protocol of a task, read from its spec's ``[protocol]`` table."""

from __future__ import annotations

from typing import Any

from barc_bench.spec import TaskSpec


def goal_for_seed(spec: TaskSpec, seed: int) -> Any:
    """The task goal a run with ``seed`` uses: the protocol's goal list is one goal per protocol seed (seeds
    outside the list cycle through it); tasks without a goal list (the quad) return None."""
    goals = spec["protocol"].get("goals")
    if not goals:
        return None
    seeds = spec["protocol"]["seeds"]
    i = seeds.index(seed) if seed in seeds else seed % len(goals)
    return tuple(goals[i])


def is_solved(spec: TaskSpec, success_rate: float) -> bool:
    """Whether a test-start success rate meets the task's solved threshold."""
    return success_rate >= spec["protocol"]["solved_threshold"]
