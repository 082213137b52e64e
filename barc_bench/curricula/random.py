"""Random curriculum (Florensa et al. 2017, reverse curriculum generation): new starts are states visited by
random-action rollouts of T_B steps from good starts on the task's own simulator; good starts are those
whose training success rate lies in [R_min, R_max]; N_new new and N_old replayed starts per round."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from barc_bench.curricula.base import GrowingCurriculum, Round, RoundEnd, Train, sample_rows, select, valid_starts
from barc_bench.envs.core import TaskSimulator
from barc_bench.kindbase import TaskLogic
from barc_bench.spec import TaskSpec


@dataclass
class RandomConfig:
    n_new: int = 200
    """N_new: new starts per round, drawn uniformly (with replacement) from the visited states."""
    n_old: int = 100
    """N_old: replayed old starts per round."""
    brownian_steps: int = 10
    """T_B: steps of uniform random actions per rollout (released BaRC code: 10; Florensa's maze: 50)."""
    visited: int = 1000
    """M: visited states to collect before sampling (released BaRC code: 1000; Florensa: 10000)."""
    r_min: float = 0.1
    """R_min: lowest success rate of a good start."""
    r_max: float = 0.9
    """R_max: highest success rate of a good start."""
    ppo_iters: int = 20
    """PPO iterations per round (one round per outer iteration: no pass condition)."""


class RandomCurriculum(GrowingCurriculum):
    name = "random"

    def __init__(self, spec: TaskSpec, task: TaskLogic, config: RandomConfig, rng: np.random.Generator):
        super().__init__(spec, task, config, rng)
        self._sim = None

    def sample_nearby(self) -> np.ndarray:
        """States visited by random-action rollouts from the good starts (failing rollouts stop there)."""
        cfg = self.config
        n = max(1, -(-cfg.visited // cfg.brownian_steps))
        if self._sim is None or self._sim.num_envs != n:
            self._sim = TaskSimulator(self.spec, n, goal=self.task.goal)
        # fresh noise seeds from the curriculum's RNG every call: a resumed run draws the same noise
        self._sim.seed(range(n), self.rng.integers(2**63, size=n).tolist())
        seeds = sample_rows(self.starts, n, self.rng)
        self._sim.set_states(np.arange(n), seeds)
        space = self.task.action_space
        alive = np.ones(n, dtype=bool)
        visited = [seeds]
        for _ in range(cfg.brownian_steps):
            _, _, _, failure, _ = self._sim.step(self.rng.uniform(space.low, space.high, size=(n, space.shape[0])))
            alive &= ~failure
            visited.append(self._sim.curriculum_state()[alive])
        states = np.concatenate(visited)
        return states[valid_starts(self.task, states)]

    def outer_iteration(self, resume: dict | None = None) -> Round:
        """One round per outer iteration: rho <- Sample(nearby states of the good starts, N_new) u
        Sample(old_starts, N_old); TrainPolicy(rho); good starts <- Select(success_map, R_min, R_max).
        (``resume`` is never given: every round ends the iteration.)"""
        cfg = self.config
        rho = self.with_replay(sample_rows(self.sample_nearby(), cfg.n_new, self.rng))
        trained = yield Train(rho)
        good = select(trained.success_map, cfg.r_min, cfg.r_max)
        self.keep(good)
        yield RoundEnd(
            {"n_good": len(good), "n_starts": len(self.starts), "n_old_starts": len(self.old_starts)}, done=True
        )
