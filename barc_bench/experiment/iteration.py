"""An outer iteration in progress: its curriculum's running generator, the rounds' log entries, and the sums
that become the iteration's log row (one schema for the row, here)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from barc_bench.curricula.base import Round, RoundEnd
from barc_bench.experiment.logrow import TIME_KEYS, LogRow
from barc_bench.rl.success import SuccessMap

if TYPE_CHECKING:
    from barc_bench.rl.rollouts import EvalResult


@dataclass
class OpenIteration:
    """What one seed's open outer iteration holds between rounds. :meth:`sums` is what a between-rounds
    checkpoint keeps; :meth:`resumed` rebuilds it around a resumed generator."""

    outer: Round
    stage: dict[str, Any] = field(default_factory=dict)
    rounds: list[dict[str, Any]] = field(default_factory=list)
    episodes: int = 0
    returns: float = 0.0
    time: dict[str, float] = field(default_factory=lambda: dict.fromkeys(TIME_KEYS, 0.0))

    def sums(self) -> dict[str, Any]:
        """Everything but the generator, as plain data (a checkpoint's ``open.sums``)."""
        return {
            "stage": self.stage,
            "rounds": self.rounds,
            "episodes": self.episodes,
            "returns": self.returns,
            **self.time,
        }

    @classmethod
    def resumed(cls, outer: Round, sums: dict[str, Any]) -> OpenIteration:
        return cls(
            outer,
            dict(sums["stage"]),
            list(sums["rounds"]),
            int(sums["episodes"]),
            float(sums["returns"]),
            {k: float(sums[k]) for k in TIME_KEYS},
        )

    def add_round(self, result: RoundEnd, smap: SuccessMap, ppo_stats: dict[str, Any]) -> dict[str, Any]:
        """Account one finished round (its curriculum's RoundEnd, the training episodes' success map, the
        last PPO iteration's statistics); returns the round's log entry."""
        self.stage = result.stage
        self.episodes += smap.total_episodes
        self.returns += float(smap.returns.sum())
        entry = {
            **result.log,
            "rho": len(smap.starts),
            "train_episodes": smap.total_episodes,
            "train_success": float(np.nansum(smap.successes) / max(smap.total_episodes, 1)),
            "ppo": ppo_stats,
        }
        self.rounds.append(entry)
        return entry

    def row(self, iteration: int, frames: int, test: EvalResult, solved: bool, wall_time: float) -> LogRow:
        """The iteration's log row; ``test``: the test-start evaluation (success_rate, mean_return)."""
        last = self.rounds[-1]
        return LogRow(
            iteration=iteration,
            frames=frames,
            test_success=test.success_rate,
            test_return=test.mean_return,
            train_episode_return=self.returns / max(self.episodes, 1),
            train_episodes=self.episodes,
            rounds=len(self.rounds),
            round_log=self.rounds,
            n_starts=last.get("n_starts"),
            n_old_starts=last.get("n_old_starts"),
            brs_bounds=self.stage.get("brs_bounds"),
            solved=solved,
            wall_time=wall_time,
            time=dict(self.time),
        )
