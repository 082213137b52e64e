"""What every curriculum provides to the runner, and helpers shared by them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from barc_bench.rl.success import SuccessMap


@dataclass
class StageResult:
    """Outcome of one TrainPolicy round within an outer iteration."""

    done: bool  # the outer iteration ends (passed, or the curriculum trains once per iteration)
    log: dict[str, Any] = field(default_factory=dict)


class Curriculum:
    """Protocol: per outer iteration ``begin_iteration()``, then rounds of ``propose()`` (rho) ->
    TrainPolicy -> ``update(success_map, evaluate)`` until ``StageResult.done``. ``evaluate(starts)`` rolls
    the current policy out deterministically from each start and returns a bool per start (the paper's
    Evaluate). State is saved as tensors/lists."""

    name = "base"
    evaluates_rho = False
    """Whether ``update`` needs ``evaluate`` (the runner then computes Evaluate(rho) for it, batched)."""

    def __init__(self, spec, task, config, rng: np.random.Generator):
        self.spec, self.task, self.config, self.rng = spec, task, config, rng

    def begin_iteration(self) -> dict[str, Any]:
        return {}

    def propose(self) -> np.ndarray:
        raise NotImplementedError

    def update(self, success_map: SuccessMap, evaluate: Callable[[np.ndarray], np.ndarray] | None = None
               ) -> StageResult:
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None


class GrowingCurriculum(Curriculum):
    """Shared state of BaRC and the random curriculum: ``starts`` (seeded with the task's goal state s_g)
    from which new starts are generated, and the ``old_starts`` replay buffer."""

    def __init__(self, spec, task, config, rng: np.random.Generator):
        super().__init__(spec, task, config, rng)
        self.starts = np.atleast_2d(task.goal_state()).astype(np.float64)
        self.old_starts = np.empty((0, self.starts.shape[1]))

    def with_replay(self, new: np.ndarray) -> np.ndarray:
        """rho: the new starts plus ``config.n_old`` replayed old starts (uniform, with replacement)."""
        self.rho = np.concatenate([new, sample_rows(self.old_starts, self.config.n_old, self.rng)])
        return self.rho

    def keep(self, selected: np.ndarray) -> None:
        """Selected starts become the next seeds and join the replay buffer (no selection: keep the seeds)."""
        if len(selected):
            self.starts = selected
            self.old_starts = np.concatenate([self.old_starts, selected])

    def state_dict(self) -> dict[str, Any]:
        return {"starts": to_tensor(self.starts), "old_starts": to_tensor(self.old_starts)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.starts, self.old_starts = from_tensor(state["starts"]), from_tensor(state["old_starts"])


def valid_starts(task, states: np.ndarray) -> np.ndarray:
    """Mask of states a reset accepts: finite, inside the task's state bounds, not blocked (collisions)."""
    states = np.asarray(states, dtype=np.float64)
    ok = np.all(np.isfinite(states), axis=1)
    ok &= np.all((states >= task.state_low) & (states <= task.state_high), axis=1)
    ok[ok] &= ~task.start_blocked(states[ok])
    return ok


def sample_rows(states: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` rows of ``states`` uniformly with replacement (empty when there are none)."""
    if len(states) == 0 or n <= 0:
        return np.empty((0, states.shape[1] if states.ndim == 2 else 0))
    return states[rng.integers(len(states), size=n)]


def select(success_map: SuccessMap, lo: float, hi: float = 1.0, inclusive_hi: bool = True) -> np.ndarray:
    """Starts whose training success rate lies in [lo, hi] (starts without a finished episode are left out)."""
    rate = success_map.success_rate
    ok = np.isfinite(rate) & (rate >= lo) & ((rate <= hi) if inclusive_hi else (rate < hi))
    return success_map.starts[ok]


def to_tensor(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float64))


def from_tensor(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float64)
