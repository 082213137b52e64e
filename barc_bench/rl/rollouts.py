"""Evaluate: deterministic (mean-action) rollouts of a policy (or of several seeds' policies at once), one
per start, on the batched simulator."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from barc_bench.envs.core import TaskSimulator
from barc_bench.rl.stacked import StackedPolicy
from barc_bench.spec import TaskSpec


@dataclass
class EvalResult:
    success: np.ndarray  # bool per start
    returns: np.ndarray  # undiscounted return per start
    lengths: np.ndarray  # steps until the episode ended (horizon when truncated)
    final_states: np.ndarray | None = None  # curriculum-model state per start when its episode ended

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if len(self.success) else float("nan")

    @property
    def mean_return(self) -> float:
        return float(self.returns.mean()) if len(self.returns) else float("nan")


def evaluate(
    policy: Callable[[np.ndarray], np.ndarray],
    spec: TaskSpec,
    starts: np.ndarray,
    goal: Sequence[float] | None = None,
    seed: int = 0,
) -> EvalResult:
    """Roll ``policy(obs) -> actions`` (numpy, deterministic) from every start for at most the task horizon.

    Each start gets its own environment (start i seeded ``seed + i`` for disturbance noise), so the result
    does not depend on batching. Steps after an episode ends are not taken.
    """
    starts = np.asarray(starts, dtype=np.float64)
    return rollouts(spec, [(starts, goal, seed)], lambda obs, alive: policy(obs))[0]


def evaluate_population(
    policy: StackedPolicy, spec: TaskSpec, items: list[tuple[int, np.ndarray, Any, int]]
) -> list[EvalResult]:
    """Evaluate for several seeds of a population at once: ``items`` are (seed index into ``policy``,
    starts, goal, seed); one batched simulator holds every item's starts, and each step evaluates the
    policies of all items with the same number of starts in one stacked forward pass. Item j's result is
    that of :func:`evaluate` with seed index j's policy alone."""
    if not items:
        return []
    sizes = [len(starts) for _, starts, _, _ in items]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    by_size: dict[int, list[int]] = {}
    for j, size in enumerate(sizes):
        by_size.setdefault(size, []).append(j)

    def act(obs: np.ndarray, alive: np.ndarray) -> np.ndarray:
        out = np.zeros((len(obs), policy.act_dim))
        for size, js in by_size.items():
            rows = np.concatenate([np.arange(offsets[j], offsets[j + 1]) for j in js])
            if not alive[rows].any():
                continue
            x = torch.from_numpy(obs[rows].astype(np.float32)).view(len(js), size, -1)
            out[rows] = policy.act_deterministic([items[j][0] for j in js], x).reshape(len(rows), -1).numpy()
        return out

    return rollouts(spec, [(np.asarray(s, dtype=np.float64), g, seed) for _, s, g, seed in items], act)


def rollouts(
    spec: TaskSpec, groups: list[tuple[np.ndarray, Any, int]], act: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> list[EvalResult]:
    """Deterministic episodes from every start of every group (starts, goal, seed) in one simulator;
    ``act(obs, alive)`` maps the observations of all rows (rows not alive hold their last observation) to
    actions, of which only the alive rows' are used."""
    sizes = [len(s) for s, _, _ in groups]
    n = int(sum(sizes))
    sim = TaskSimulator(spec, n, goals=[g for _, g, _ in groups], group_sizes=sizes)
    seeds = [seed + i for (_, _, seed), size in zip(groups, sizes, strict=True) for i in range(size)]
    sim.seed(range(n), seeds)
    sim.set_states(np.arange(n), np.concatenate([s for s, _, _ in groups]))
    obs = sim.observe()
    alive = np.ones(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    for _ in range(spec["time"]["horizon"]):
        rows = np.flatnonzero(alive)
        actions = np.asarray(act(obs, alive), dtype=np.float64)[rows]
        step_obs, reward, succ, _fail, term = sim.step(actions, None if len(rows) == n else rows)
        obs[rows] = step_obs
        returns[rows] += reward
        lengths[rows] += 1
        success[rows] |= succ
        alive[rows[term]] = False
        if not alive.any():
            break
    final = sim.curriculum_state()  # rows whose episode ended were not stepped since
    sim.physics.close()
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [
        EvalResult(success[lo:hi], returns[lo:hi], lengths[lo:hi], final[lo:hi])
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
    ]
