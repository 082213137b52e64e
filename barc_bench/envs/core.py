"""N environments of one task over one batched simulator: validation, disturbances, stepping, outcome.

This is the shared engine of the gymnasium Env (N = 1), the native VectorEnv and the TorchRL env; it does
no autoreset (the callers decide what happens when an episode ends).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from barc_bench.kindbase import TaskLogic, disturbance_of
from barc_bench.spec import TaskSpec, task_kind


def task_class(spec: TaskSpec) -> type[TaskLogic]:
    """The task logic class of the spec's kind (:data:`barc_bench.spec.KINDS`)."""
    try:
        return task_kind(spec).task_class()
    except ValueError:
        raise ValueError(f"{spec.path.name}: no task implementation for kind {spec.kind!r}") from None


class TaskSimulator:
    """Physics, task and disturbance of ``num_envs`` environments; one RNG per environment.

    ``goals`` (optional) splits the rows into consecutive groups, one task instance (goal) per group, all
    sharing one batched physics (the population trainer's seeds, each with its own goal):
    ``group_sizes`` rows each (default: equal groups). Without it every row has ``goal``. ``task`` is the
    first group's task.
    """

    def __init__(
        self,
        spec: TaskSpec,
        num_envs: int,
        goal: Sequence[float] | None = None,
        nthread: int | None = None,
        goals: Sequence | None = None,
        group_sizes: Sequence[int] | None = None,
        **task_kwargs,
    ):
        self.spec = spec
        self.num_envs = num_envs
        cls = task_class(spec)
        goals = [goal] if goals is None else list(goals)
        if group_sizes is None:
            if not goals or num_envs % len(goals):
                raise ValueError(f"num_envs={num_envs} does not split into {len(goals)} equal groups")
            group_sizes = [num_envs // len(goals)] * len(goals)
        if len(group_sizes) != len(goals) or sum(group_sizes) != num_envs or min(group_sizes) < 1:
            raise ValueError(
                f"group_sizes {list(group_sizes)} must be {len(goals)} positive sizes summing to {num_envs}"
            )
        self.tasks = [cls(spec, goal=g, **task_kwargs) for g in goals]
        self.task = self.tasks[0]
        # the substeps' curriculum states cost three trig calls per substep and env: made only for a task
        # whose outcome judges them (the quad's collisions; the car judges the step's end state alone)
        self._substep_outcome = bool(cls.outcome_uses_substeps)
        self.row_group = np.repeat(np.arange(len(goals)), group_sizes)
        self._group_start = np.concatenate([[0], np.cumsum(group_sizes)])
        self.physics = task_kind(spec).physics(spec, num_envs, nthread)
        self.disturbance = disturbance_of(spec)
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(num_envs)]
        self.state_dim = len(self.task.state_names)
        self.action_dim = self.task.action_space.shape[0]

    def group_rows(self, group: int) -> np.ndarray:
        """The rows of task group ``group``."""
        return np.arange(self._group_start[group], self._group_start[group + 1])

    def _by_group(self, rows: np.ndarray | None):
        """(task, positions within ``rows``) per group present in ``rows`` (None: all rows)."""
        if len(self.tasks) == 1:
            return [(self.task, slice(None))]
        groups = self.row_group if rows is None else self.row_group[np.asarray(rows)]
        return [(self.tasks[g], np.flatnonzero(groups == g)) for g in np.unique(groups)]

    # -- validation -------------------------------------------------------------------------------------
    def check_states(self, states: npt.ArrayLike, count: int | None = None) -> np.ndarray:
        """Validated (k, d) float64 curriculum states; ValueError names the bad component."""
        if np.asarray(states).dtype.kind not in "iuf":
            raise ValueError(f"start state must be real numbers, got dtype {np.asarray(states).dtype}")
        s = np.asarray(states, dtype=np.float64)
        if s.ndim == 1:
            s = s[None]
        names = self.task.state_names
        if s.ndim != 2 or s.shape[1] != len(names):
            raise ValueError(f"start state must have shape ({len(names)},) = {names}, got {np.shape(states)}")
        if count is not None and s.shape[0] != count:
            raise ValueError(f"expected {count} start states, got {s.shape[0]}")
        lo, hi = self.task.state_low, self.task.state_high
        for j, name in enumerate(names):
            col = s[:, j]
            if not np.all(np.isfinite(col)):
                raise ValueError(f"start state component {name!r} is not finite: {col}")
            bad = (col < lo[j]) | (col > hi[j])
            if bad.any():
                raise ValueError(f"start state component {name!r} = {col[bad][0]} outside [{lo[j]}, {hi[j]}]")
        blocked = self.task.start_blocked(s)
        if blocked.any():
            raise ValueError(f"start state {s[blocked][0]} is not free: {self.task.blocked_reason}")
        return s

    def check_actions(self, actions: npt.ArrayLike, count: int) -> np.ndarray:
        """Validated (count, m) float64 actions, clipped to the action space."""
        a = np.asarray(actions)
        if a.dtype.kind not in "iuf":
            raise ValueError(f"action must be real numbers, got dtype {a.dtype}")
        a = a.astype(np.float64)
        if a.shape not in ((count, self.action_dim),) and not (count == 1 and a.shape == (self.action_dim,)):
            raise ValueError(
                f"action must have shape {(count, self.action_dim) if count > 1 else (self.action_dim,)}, got {a.shape}"
            )
        a = a.reshape(count, self.action_dim)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}")
        space = self.task.action_space
        return np.clip(a, space.low, space.high)

    # -- state --------------------------------------------------------------------------------------------
    def seed(self, rows: Sequence[int], seeds: Sequence[int | None]) -> None:
        """Fresh RNGs for env ``rows`` (``default_rng(seed)``: the stream of gymnasium's ``np_random(seed)``)."""
        for row, seed in zip(rows, seeds, strict=True):
            self.rngs[row] = np.random.default_rng(seed)

    def rng_states(self, rows: Sequence[int]) -> list[dict]:
        """The bit-generator states of env ``rows``' RNGs (for checkpoints)."""
        return [self.rngs[r].bit_generator.state for r in rows]

    def set_rng_states(self, rows: Sequence[int], states: Sequence[dict]) -> None:
        for r, state in zip(rows, states, strict=True):
            self.rngs[r].bit_generator.state = state

    def set_states(self, rows: np.ndarray, states: np.ndarray) -> None:
        """Place env ``rows`` at validated curriculum states."""
        self.physics.set_curriculum_state(np.asarray(rows), self.check_states(states, len(rows)))

    def curriculum_state(self, rows: np.ndarray | None = None) -> np.ndarray:
        return self.physics.curriculum_state(None if rows is None else self.physics.state[rows])

    def observe(self, rows: np.ndarray | None = None) -> np.ndarray:
        if len(self.tasks) == 1:
            return self.task.observe(self.physics, rows)
        rows = np.arange(self.num_envs) if rows is None else np.asarray(rows)
        parts = [(pos, task.observe(self.physics, rows[pos])) for task, pos in self._by_group(rows)]
        out = np.empty((len(rows), parts[0][1].shape[1]))
        for pos, obs in parts:
            out[pos] = obs
        return out

    # -- stepping -----------------------------------------------------------------------------------------
    def step(
        self, actions: npt.ArrayLike, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance every env (or env ``rows``) one control step: (obs, reward, success, failure, terminated)
        of those envs; the others stay where they are."""
        k = self.num_envs if rows is None else len(rows)
        a = self.check_actions(actions, k)
        rngs = self.rngs if rows is None else [self.rngs[r] for r in rows]
        u = self.disturbance.controls(a, rngs)
        ctrl = self.physics.controls(u, rows)  # before the disturbance touches the state
        token = self.disturbance.before_step(self.physics, rows, rngs)
        substeps = self.physics.step(ctrl, rows)
        self.disturbance.after_step(self.physics, rows, token)
        cs = self.curriculum_state(rows)
        substep_cs = self.physics.curriculum_state(substeps) if self._substep_outcome else None
        reward, success, failure = np.empty(k), np.empty(k, dtype=bool), np.empty(k, dtype=bool)
        for task, pos in self._by_group(rows):
            sub = None if substep_cs is None else substep_cs[pos]
            reward[pos], success[pos], failure[pos] = task.outcome(cs[pos], sub, u[pos])
        obs = self.observe(rows)
        return obs, reward, success, failure, success | failure
