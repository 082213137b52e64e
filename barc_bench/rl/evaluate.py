"""Evaluate: deterministic (mean-action) rollouts of a policy, one per start, on the batched simulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from barc_bench.envs.core import TaskSimulator
from barc_bench.spec import TaskSpec


@dataclass
class EvalResult:
    success: np.ndarray  # bool per start
    returns: np.ndarray  # undiscounted return per start
    lengths: np.ndarray  # steps until the episode ended (horizon when truncated)

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if len(self.success) else float("nan")

    @property
    def mean_return(self) -> float:
        return float(self.returns.mean()) if len(self.returns) else float("nan")


def evaluate(policy, spec: TaskSpec, starts: np.ndarray, goal=None, seed: int = 0, max_batch: int = 256) -> EvalResult:
    """Roll ``policy(obs) -> actions`` (numpy, deterministic) from every start for at most the task horizon.

    Each start gets its own environment (seeded ``seed + i`` for disturbance noise), so the result does not
    depend on batching. Steps after an episode ends are not counted.
    """
    starts = np.asarray(starts, dtype=np.float64)
    batches = range(0, len(starts), max_batch)
    out = [_evaluate_batch(policy, spec, starts[i : i + max_batch], goal, seed + i) for i in batches]
    return EvalResult(*(np.concatenate([getattr(r, f) for r in out]) for f in ("success", "returns", "lengths")))


def _evaluate_batch(policy, spec, starts, goal, seed) -> EvalResult:
    n = len(starts)
    sim = TaskSimulator(spec, n, goal=goal)
    sim.seed(range(n), [seed + i for i in range(n)])
    sim.set_states(np.arange(n), starts)
    obs = sim.observe()
    alive = np.ones(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    for _ in range(spec["time"]["horizon"]):
        obs, reward, succ, _fail, term = sim.step(policy(obs))
        returns += np.where(alive, reward, 0.0)
        lengths += alive
        success |= alive & succ
        alive &= ~term
        if not alive.any():
            break
    sim.physics.close()
    return EvalResult(success, returns, lengths)
