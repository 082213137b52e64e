"""No curriculum: plain PPO from the task's own start distribution (one TrainPolicy round per iteration)."""

from __future__ import annotations

from dataclasses import dataclass

from barc_bench.curricula.base import Curriculum, StageResult
from barc_bench.rl.success import SuccessMap


@dataclass
class NoneConfig:
    ppo_iters: int = 20
    """PPO iterations per outer iteration (as the released code's ppo_only: chunks of 20)."""


class NoCurriculum(Curriculum):
    name = "none"

    def propose(self):
        return self.task.default_starts()

    def update(self, success_map: SuccessMap, evaluate=None) -> StageResult:
        return StageResult(done=True, log={"n_starts": len(success_map.starts), "n_old_starts": 0})
