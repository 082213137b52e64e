"""What every curriculum provides to the runner, and helpers shared by them."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from barc_bench.kindbase import TaskLogic
from barc_bench.rl.success import SuccessMap
from barc_bench.spec import TaskSpec


@dataclass
class Train:
    """A curriculum's request to the runner: TrainPolicy from the starts ``rho`` (one row per start), then,
    if ``evaluate``, Evaluate(rho): a deterministic rollout of the trained policy from every start."""

    rho: np.ndarray
    evaluate: bool = False


@dataclass
class Trained:
    """The runner's answer to :class:`Train`: the training episodes' success map, and Evaluate's success
    per start of ``success_map.starts`` (None unless asked for)."""

    success_map: SuccessMap
    evaluated: np.ndarray | None = None


@dataclass
class RoundEnd:
    """What a curriculum reports after each TrainPolicy round: the round's log fields, whether the outer
    iteration ends (``done``: the stage passed, or the curriculum trains once per iteration), and the stage's
    own fields for the iteration's log row (BaRC: the BRS bounds)."""

    log: dict[str, Any]
    done: bool
    stage: dict[str, Any] = field(default_factory=dict)


Round = Generator[Train | RoundEnd, Trained | None, None]


class Curriculum:
    """A curriculum is its outer iteration, written top to bottom as a generator (:meth:`outer_iteration`):
    it yields :class:`Train` (the runner trains and answers with :class:`Trained`), then :class:`RoundEnd`;
    it loops until a RoundEnd says ``done``. The runner steps every seed's generator in lock-step (one round
    at a time) and may close one early (budget spent). State that outlives an iteration (``state_dict``) is
    saved as tensors/lists at iteration ends.

    A curriculum whose outer iteration can last several rounds (BaRC's repeat loop) also lets the runner
    checkpoint between rounds: :meth:`open_state` returns what its running generator holds beyond
    ``state_dict`` (tensors and plain data), and ``outer_iteration(resume=that)`` continues the iteration
    with the round after it, as the interrupted generator would have. Curricula of one round per iteration
    need neither (their iterations end at every round)."""

    name = "base"

    def __init__(self, spec: TaskSpec, task: TaskLogic, config: Any, rng: np.random.Generator):
        self.spec, self.task, self.config, self.rng = spec, task, config, rng

    def outer_iteration(self, resume: dict[str, Any] | None = None) -> Round:
        """One outer iteration; ``resume`` (from :meth:`open_state`) continues one interrupted between rounds."""
        raise NotImplementedError

    def open_state(self) -> dict[str, Any] | None:
        """The running outer iteration's own state after its last RoundEnd, for ``outer_iteration(resume=)``;
        None: this curriculum cannot resume an iteration between rounds."""
        return None

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None


class GrowingCurriculum(Curriculum):
    """Shared state of BaRC and the random curriculum: ``starts`` (seeded with the task's goal state s_g)
    from which new starts are generated, and the ``old_starts`` replay buffer."""

    def __init__(self, spec: TaskSpec, task: TaskLogic, config: Any, rng: np.random.Generator):
        super().__init__(spec, task, config, rng)
        self.starts = np.atleast_2d(task.goal_state()).astype(np.float64)
        self.old_starts = np.empty((0, self.starts.shape[1]))

    def with_replay(self, new: np.ndarray) -> np.ndarray:
        """rho: the new starts plus ``config.n_old`` replayed old starts (uniform, with replacement)."""
        return np.concatenate([new, sample_rows(self.old_starts, self.config.n_old, self.rng)])

    def keep(self, selected: np.ndarray) -> None:
        """Selected starts become the next seeds and join the replay buffer (no selection: keep the seeds)."""
        if len(selected):
            self.starts = selected
            self.old_starts = np.concatenate([self.old_starts, selected])

    def state_dict(self) -> dict[str, Any]:
        return {"starts": to_tensor(self.starts), "old_starts": to_tensor(self.old_starts)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.starts, self.old_starts = from_tensor(state["starts"]), from_tensor(state["old_starts"])


def valid_starts(task: TaskLogic, states: np.ndarray) -> np.ndarray:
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


def select(success_map: SuccessMap, lo: float, hi: float = 1.0) -> np.ndarray:
    """Starts whose training success rate lies in [lo, hi] (starts without a finished episode are left out)."""
    rate = success_map.success_rate
    ok = np.isfinite(rate) & (rate >= lo) & (rate <= hi)
    return success_map.starts[ok]


def to_tensor(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float64))


def from_tensor(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float64)
