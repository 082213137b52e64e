"""BaRC: backward reachability curriculum (paper Algorithm 1).

starts <- {s_g}; every outer iteration: starts_set <- ExpandBackwards(starts, T); repeat
{ rho <- N_new from starts_set + N_old from old_starts; TrainPolicy(rho, N_TP) -> success map;
starts <- Select(success >= C_select); old_starts += starts; frac <- Evaluate(rho, pi) } until frac >= C_pass.

Evaluate is the fraction of rho from which the current policy (deterministic, mean actions) reaches the goal,
as the paper's Algorithm 1 says; the released code used |selected| / |rho| from the training episodes
instead, which counts every start without a finished training episode as a failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from barc_bench.curricula.base import GrowingCurriculum, StageResult, select, valid_starts
from barc_bench.models import from_spec
from barc_bench.reach import expand_backwards
from barc_bench.rl.success import SuccessMap


@dataclass
class BaRCConfig:
    n_new: int = 200
    """N_new: starts sampled from the BRS per round."""
    n_old: int = 100
    """N_old: starts replayed from old_starts per round (uniform, with replacement)."""
    horizon: float | None = None
    """T (s): BRS horizon per expansion; None takes the task's ``curriculum.horizon`` (0.1 s)."""
    c_pass: float = 0.5
    """C_pass: fraction of rho from which the policy reaches the goal needed to end the outer iteration."""
    c_select: float = 0.5
    """C_select: a start is selected when its training success rate is >= this."""
    ppo_iters: int = 20
    """N_TP: PPO iterations per TrainPolicy round."""
    max_rounds: int = 10
    """Rounds per outer iteration before it ends without passing (the paper loops until it passes)."""


class BaRC(GrowingCurriculum):
    name = "barc"
    evaluates_rho = True

    def __init__(self, spec, task, config: BaRCConfig, rng):
        super().__init__(spec, task, config, rng)
        self.model = from_spec(spec)
        self.brs = None
        self.rho = None
        self.rounds = 0

    def begin_iteration(self) -> dict:
        self.brs = expand_backwards(self.model, self.starts, self.config.horizon)
        self.rounds = 0
        lo, hi = self.brs.bounds
        return {"brs_bounds": [lo.tolist(), hi.tolist()], "brs_from": len(self.starts)}

    def propose(self) -> np.ndarray:
        new = self.brs.sample(self.config.n_new, self.rng, reject=lambda s: ~valid_starts(self.task, s))
        return self.with_replay(new)

    def update(self, success_map: SuccessMap, evaluate=None) -> StageResult:
        if evaluate is None:
            raise ValueError("BaRC.update needs evaluate(starts) -> success per start (the paper's Evaluate)")
        self.rounds += 1
        selected = select(success_map, self.config.c_select)
        self.keep(selected)
        frac = float(np.mean(evaluate(success_map.starts)))
        passed = frac >= self.config.c_pass
        log = {"round": self.rounds, "frac_successful": frac, "frac_selected": len(selected) / len(success_map.starts),
               "passed": passed, "n_starts": len(self.starts), "n_old_starts": len(self.old_starts)}
        return StageResult(done=passed or self.rounds >= self.config.max_rounds, log=log)
