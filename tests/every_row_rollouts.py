"""The evaluation as it was before identical starts were simulated once (commit 8a13e68): one environment per
start, every start stepped. Tests compare ``barc_bench.rl.rollouts`` with it, bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from barc_bench.envs.core import TaskSimulator
from barc_bench.rl.rollouts import EvalResult


def every_row_evaluate_population(policy, spec, items: list[tuple[int, np.ndarray, Any, int]]) -> list[EvalResult]:
    """``barc_bench.rl.rollouts.evaluate_population`` of commit 8a13e68."""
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

    return every_row_rollouts(spec, [(np.asarray(s, dtype=np.float64), g, seed) for _, s, g, seed in items], act)


def every_row_rollouts(spec, groups, act) -> list[EvalResult]:
    """``barc_bench.rl.rollouts.rollouts`` of commit 8a13e68."""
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
    final = sim.curriculum_state()
    sim.physics.close()
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [
        EvalResult(success[lo:hi], returns[lo:hi], lengths[lo:hi], final[lo:hi])
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
    ]
