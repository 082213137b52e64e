"""No curriculum: plain PPO from the task's own start distribution (one TrainPolicy round per iteration)."""

from __future__ import annotations

from dataclasses import dataclass

from barc_bench.curricula.base import Curriculum, Round, RoundEnd, Train


@dataclass
class NoneConfig:
    ppo_iters: int = 20
    """PPO iterations per outer iteration (as the released code's ppo_only: chunks of 20)."""


class NoCurriculum(Curriculum):
    name = "none"

    def outer_iteration(self, resume: dict | None = None) -> Round:
        """One round per outer iteration: TrainPolicy from the task's own starts (``resume`` is never given:
        every round ends the iteration)."""
        trained = yield Train(self.task.default_starts())
        yield RoundEnd({"n_starts": len(trained.success_map.starts), "n_old_starts": 0}, done=True)
