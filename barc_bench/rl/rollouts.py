"""Evaluate: deterministic (mean-action) rollouts of a policy (or of several seeds' policies at once), one
per start, on the batched simulator."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from barc_bench.envs.core import TaskSimulator
from barc_bench.kindbase import disturbance_of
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
    does not depend on batching. Steps after an episode ends are not taken. On a task whose disturbance draws
    no noise, identical starts have identical episodes, and each is simulated once (:func:`rollouts`).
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
    batches = [  # (rows, seed indices, starts per item) of each stacked forward pass
        (np.concatenate([np.arange(offsets[j], offsets[j + 1]) for j in js]), [items[j][0] for j in js], size)
        for size, js in by_size.items()
    ]

    def act(obs: np.ndarray, alive: np.ndarray) -> np.ndarray:
        out = np.zeros((len(obs), policy.act_dim))
        for rows, members, size in batches:
            if not alive[rows].any():
                continue
            x = torch.from_numpy(obs[rows].astype(np.float32)).view(len(members), size, -1)
            out[rows] = policy.act_deterministic(members, x).reshape(len(rows), -1).numpy()
        return out

    return rollouts(spec, [(np.asarray(s, dtype=np.float64), g, seed) for _, s, g, seed in items], act)


def distinct_starts(starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, of): the row of each distinct start of ``starts`` (k, d) at its first occurrence, in row order,
    and for every row the index into ``first`` of its start. Starts are equal when their bytes are (a start
    with -0.0 differs from one with 0.0)."""
    starts = np.ascontiguousarray(starts)
    if len(starts) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    keys = starts.view(np.dtype((np.void, starts.dtype.itemsize * starts.shape[1]))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order], rank[np.ravel(inverse)]


def rollouts(
    spec: TaskSpec, groups: list[tuple[np.ndarray, Any, int]], act: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> list[EvalResult]:
    """Deterministic episodes from every start of every group (starts, goal, seed) in one simulator;
    ``act(obs, alive)`` maps the observations of all rows (rows not alive hold their last observation) to
    actions, of which only the alive rows' are used.

    Where the task's disturbance draws no noise, an episode depends on its start and group alone (the policy
    is deterministic and the physics of a row does not depend on the other rows), so the simulator steps each
    distinct start of a group once and its duplicates get its result. ``act`` still sees every row, its
    duplicates holding the same observations, so its forward passes keep their shapes and bits."""
    sizes = [len(s) for s, _, _ in groups]
    n = int(sum(sizes))
    starts = np.concatenate([s for s, _, _ in groups])
    seeds = np.array([seed + i for (_, _, seed), size in zip(groups, sizes, strict=True) for i in range(size)])
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    if disturbance_of(spec).draws_noise:  # start i's noise comes from seed + i
        first, of, sim_sizes = np.arange(n), np.arange(n), sizes
    else:
        parts = [distinct_starts(starts[lo:hi]) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]
        sim_sizes = [len(f) for f, _ in parts]
        at = np.concatenate([[0], np.cumsum(sim_sizes)]).astype(np.int64)
        first = np.concatenate([lo + f for (f, _), lo in zip(parts, bounds[:-1], strict=True)])
        of = np.concatenate([a + o for (_, o), a in zip(parts, at[:-1], strict=True)])
    m = len(first)  # simulated rows: row r is the episode of rows i with of[i] == r, started at row first[r]
    sim = TaskSimulator(spec, m, goals=[g for _, g, _ in groups], group_sizes=sim_sizes)
    sim.seed(range(m), seeds[first].tolist())
    seeded = sim.rng_states(range(m))
    sim.set_states(np.arange(m), starts[first])
    obs = sim.observe()
    alive = np.ones(m, dtype=bool)
    success = np.zeros(m, dtype=bool)
    returns = np.zeros(m)
    lengths = np.zeros(m, dtype=np.int64)
    for _ in range(spec["time"]["horizon"]):
        rows = np.flatnonzero(alive)
        actions = np.asarray(act(obs[of], alive[of]), dtype=np.float64)[first[rows]]
        step_obs, reward, succ, _fail, term = sim.step(actions, None if len(rows) == m else rows)
        obs[rows] = step_obs
        returns[rows] += reward
        lengths[rows] += 1
        success[rows] |= succ
        alive[rows[term]] = False
        if not alive.any():
            break
    final = sim.curriculum_state()  # rows whose episode ended were not stepped since
    sim.physics.close()
    if m < n and sim.rng_states(range(m)) != seeded:
        raise RuntimeError(f"disturbance {spec['disturbance']['kind']!r} drew noise but says draws_noise = False")
    success, returns, lengths, final = success[of], returns[of], lengths[of], final[of]
    return [
        EvalResult(success[lo:hi], returns[lo:hi], lengths[lo:hi], final[lo:hi])
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
    ]
