"""The barc-bench tasks as a dm_control suite: ``barc_bench.envs.suite.load(domain_name, task_name)``.

In the style of ``dm_control.suite``: a domain is a task kind (``car``, ``planar_quad``), a task is a spec's
``task.suite_task`` (``nominal``, ``velocity_noise``, ``control_bias``, ``oversteer``, ``control_noise``,
``wide_control``; ``nominal``, ``dense``). ``load`` returns a ``dm_control.rl.control.Environment`` (a
``dm_env.Environment``) over a ``dm_control.mujoco.Physics`` of the same MJCF, with the same task numbers,
controls, disturbances, reward and episode rules as the Gymnasium id of that spec:

- **Steps.** One step is ``time.control_dt``: ``physics_dt`` MuJoCo steps (``mj_step``, as the Gymnasium envs
  step through ``mujoco.rollout``) holding the mapped controls. The quad's collisions are checked at every
  one of them.
- **Episode end.** Success or failure ends an episode with discount 0; the step limit (``time.horizon``)
  ends it with discount 1 (truncation).
- **Observations.** An ordered dict whose values, concatenated in order, are the Gymnasium observation
  (car: ``position``, ``heading`` (cos, sin), ``speed``, ``curvature``; quad: ``position_velocity``
  (x, vx, y, vy), ``attitude`` (cos, sin), ``angular_velocity``, ``ranges``).
- **Random numbers.** ``task_kwargs={"random": seed}`` seeds the task's generator exactly as
  ``env.reset(seed=seed)`` seeds a Gymnasium env. The first episode's start and all the disturbance noise
  then match. A ``task.random`` replaced later (as Shimmy's ``reset(seed=...)`` does) reseeds the task's
  generator from it at the next episode, so equal seeds give equal episodes there too.
- **Start states.** dm_control has no reset options, so a start state is set on the task:
  ``env.task.set_start(state)`` makes the next ``reset()`` start exactly at that curriculum state. Without
  it, starts are drawn from the task's own starts. ``env.task.curriculum_state(env.physics)`` reads the
  state.
- **Goal.** The car's goal is ``task_kwargs={"goal": (theta_g, v_g)}``; the default is the spec's. A
  goal-conditioned task (CarGoal) draws each episode's goal first, from the same generator, as its
  gymnasium env does.

``ALL_TASKS`` lists every (domain, task); ``BENCHMARKING`` those whose spec is tagged ``benchmark``.
"""

from __future__ import annotations

import collections
from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs
from gymnasium.utils import seeding

from barc_bench.envs.core import TaskSimulator
from barc_bench.kindbase import goal_conditioned
from barc_bench.sim.core import STATE_SPEC
from barc_bench.spec import TaskSpec, all_specs


def _specs() -> dict[tuple[str, str], TaskSpec]:
    out = {}
    for spec in all_specs().values():
        name = spec["task"].get("suite_task")
        if name:
            out[(spec.kind, name)] = spec
    return out


ALL_TASKS = tuple(sorted(_specs()))
BENCHMARKING = tuple(k for k in ALL_TASKS if "benchmark" in _specs()[k]["task"]["tags"])


class Physics(dm_mujoco.Physics):
    """The task's MuJoCo model; :meth:`step` keeps every substep's full physics state (for the quad's
    per-substep collision check)."""

    def step(self, nstep: int = 1) -> None:
        n = mujoco.mj_stateSize(self.model.ptr, STATE_SPEC)
        self.substep_states = np.empty((nstep, n))
        with self.check_invalid_state():
            for i in range(nstep):
                mujoco.mj_step(self.model.ptr, self.data.ptr)
                mujoco.mj_getState(self.model.ptr, self.data.ptr, self.substep_states[i], STATE_SPEC)

    def full_state(self) -> np.ndarray:
        out = np.empty(mujoco.mj_stateSize(self.model.ptr, STATE_SPEC))
        mujoco.mj_getState(self.model.ptr, self.data.ptr, out, STATE_SPEC)
        return out

    def set_full_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model.ptr, self.data.ptr, np.asarray(state, dtype=np.float64), STATE_SPEC)


class BarcTask(control.Task):
    """A barc-bench task (spec, task logic, disturbance) on a dm_control :class:`Physics`."""

    def __init__(self, spec: TaskSpec, goal: Sequence[float] | None = None, random: int | None = None):
        super().__init__()
        # dm_control's convention: task.random, a RandomState (Shimmy seeds by replacing it)
        self._random = np.random.RandomState(random)
        # one-env simulator: the task logic, the disturbance and the maps between curriculum states,
        # actions and MuJoCo controls; its physics array mirrors the dm_control physics' state
        self.sim = TaskSimulator(spec, 1, goal=goal, nthread=0)
        self.spec_data, self.task_logic = spec, self.sim.task
        self.rng = seeding.np_random(random)[0]
        self._followed = self._random  # the dm_control RandomState self.rng was last drawn from
        self._start: np.ndarray | None = None
        self._outcome = (0.0, False, False)
        self._controls = self._token = None

    @property
    def random(self) -> np.random.RandomState:
        """The task's dm_control RandomState; replacing it (``task._random``) reseeds the next episode."""
        return self._random

    # -- starts ------------------------------------------------------------------------------------------
    def set_start(self, state: npt.ArrayLike) -> None:
        """The next ``reset()`` starts exactly at curriculum state ``state`` (validated now)."""
        self._start = self.sim.check_states(state, 1)[0]

    def curriculum_state(self, physics: Physics) -> np.ndarray:
        return self.sim.physics.curriculum_state(physics.full_state()[None])[0]

    def initialize_episode(self, physics: Physics) -> None:
        if self._random is not self._followed:  # task.random replaced (Shimmy's reset(seed)): follow it
            self.rng = seeding.np_random(int(self._random.randint(2**31 - 1)))[0]
            self._followed = self._random
        if (conditioned := goal_conditioned(self.task_logic)) is not None:  # as the gymnasium env's reset
            conditioned.set_goal(conditioned.sample_goal(self.rng))
        if self._start is not None:
            state, self._start = self._start, None
        else:
            starts = self.task_logic.default_starts()
            state = starts[self.rng.integers(len(starts))]
        self.sim.set_states(np.array([0]), state)
        physics.set_full_state(self.sim.physics.state[0])
        self._outcome = (0.0, False, False)

    # -- stepping ----------------------------------------------------------------------------------------
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        space = self.task_logic.action_space
        return specs.BoundedArray(
            space.shape, np.float64, space.low.astype(np.float64), space.high.astype(np.float64), name="action"
        )

    def before_step(self, action: npt.ArrayLike, physics: Physics) -> None:
        sim = self.sim
        if np.shape(action) != (sim.action_dim,):
            raise ValueError(f"action must have shape ({sim.action_dim},), got {np.shape(action)}")
        a = sim.check_actions(np.asarray(action), 1)
        u = sim.disturbance.controls(a, [self.rng])
        sim.physics.state[0] = physics.full_state()
        ctrl = sim.physics.controls(u)
        self._token = sim.disturbance.before_step(sim.physics, None, [self.rng])
        physics.set_full_state(sim.physics.state[0])
        physics.set_control(ctrl[0])
        self._controls = u

    def after_step(self, physics: Physics) -> None:
        sim = self.sim
        sim.physics.state[0] = physics.full_state()
        sim.disturbance.after_step(sim.physics, None, self._token)
        physics.set_full_state(sim.physics.state[0])
        cs = sim.physics.curriculum_state()
        substep_cs = sim.physics.curriculum_state(physics.substep_states[None])
        reward, success, failure = self.task_logic.outcome(cs, substep_cs, self._controls)
        self._outcome = (float(reward[0]), bool(success[0]), bool(failure[0]))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        self.sim.physics.state[0] = physics.full_state()
        obs = self.sim.observe()[0]
        out, i = collections.OrderedDict(), 0
        for name, width in self.task_logic.observation_groups:
            width = len(obs) - i if width is None else width
            out[name] = obs[i : i + width].copy()
            i += width
        return out

    def get_reward(self, physics: Physics) -> float:
        return self._outcome[0]

    def get_termination(self, physics: Physics) -> float | None:
        _, success, failure = self._outcome
        return 0.0 if (success or failure) else None

    def is_success(self) -> bool:
        """Whether the last step reached the goal."""
        return self._outcome[1]


def load(
    domain_name: str, task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None
) -> control.Environment:
    """A dm_control ``Environment`` of a barc-bench task (see the module docstring)."""
    key = (domain_name, task_name)
    known = _specs()
    if key not in known:
        raise ValueError(f"unknown barc-bench suite task {key}; choose from {sorted(known)}")
    spec = known[key]
    task = BarcTask(spec, **(task_kwargs or {}))
    model = task.sim.physics.model
    mjb = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, mjb)  # the compiled model, byte for byte (dm_control wraps its own copy)
    physics = Physics.from_byte_string(mjb.tobytes())
    t = spec["time"]
    env = control.Environment(
        physics,
        task,
        # the episode ends at the first step count >= time_limit / control_timestep: half a step below the
        # horizon makes that exactly the horizon, whichever way the division rounds
        time_limit=(t["horizon"] - 0.5) * spec.substeps * t["physics_dt"],
        n_sub_steps=spec.substeps,
        legacy_step=False,
        **(environment_kwargs or {}),
    )
    return env
