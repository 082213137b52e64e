"""The gymnasium Env of every registered task (one environment over the batched simulator, N = 1)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from barc_bench.envs.core import TaskSimulator
from barc_bench.envs.render import StateRenderer
from barc_bench.kindbase import goal_conditioned
from barc_bench.spec import load_spec


class BarcEnv(gym.Env):
    """A barc-bench task; the task's spec (``tasks/*.toml``) and its docstring define it.

    ``reset(seed=..., options={"state": s})`` starts exactly at curriculum state ``s``; without a state it
    draws one of the task's own starts (:meth:`default_starts`) with the env's RNG. A goal-conditioned task
    (CarGoal) first draws the episode's goal with the same RNG, or takes ``options={"goal": g}``; ``info``
    of the reset carries it (``"goal"``). ``step`` validates the
    action (shape, NaN/inf raise ``ValueError``) and clips it to the action space. ``info`` carries
    ``is_success`` and ``is_failure``; both end the episode (terminated); the step limit (registered as
    ``max_episode_steps``) truncates. Stepping a terminated episode raises ``RuntimeError`` (Gymnasium leaves
    it undefined; here it would keep paying, e.g., the quad's collision cost): call ``reset()``.
    ``render_mode="rgb_array"`` renders offscreen (H, W, 3) uint8 frames, ``"depth_array"`` (H, W) float32
    depths in metres from the camera plane. The env pickles and deep-copies (the MuJoCo objects are rebuilt,
    the state carried over bit for bit).
    """

    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 10}

    def __init__(
        self,
        task: str,
        goal: Any = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str | None = None,
        **task_kwargs: Any,
    ):
        self._init_args = (task, goal, render_mode, width, height, camera, dict(task_kwargs))
        self.spec_data = load_spec(task)
        self.sim = TaskSimulator(self.spec_data, 1, goal=goal, nthread=0, **task_kwargs)
        self.task = self.sim.task
        self.action_space = self.task.action_space
        self.observation_space = self.task.observation_space
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.spec_data["time"]["control_dt"])}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._render_args = (width, height, camera)
        self._renderer: StateRenderer | None = None
        self._terminated = False
        if camera is not None:
            self.renderer()  # fail early on an unknown camera

    # -- pickling and copying: the MuJoCo objects are rebuilt, the state carried over bit for bit -------------
    def __getstate__(self) -> dict[str, Any]:
        """What rebuilds this env as it is now: its arguments, the physics state, its RNG and episode flag."""
        return {
            "args": self._init_args,
            "physics": self.sim.physics.state.copy(),
            "rng": None if self._np_random is None else self._np_random.bit_generator.state,
            "seed": self._np_random_seed,
            "terminated": self._terminated,
            "goal": self.task.goal,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        task, goal, render_mode, width, height, camera, task_kwargs = state["args"]
        self.__init__(task, goal, render_mode, width, height, camera, **task_kwargs)
        self.sim.physics.state[:] = state["physics"]
        if state["rng"] is not None:
            rng = np.random.Generator(getattr(np.random, state["rng"]["bit_generator"])())
            rng.bit_generator.state = state["rng"]
            self._np_random, self._np_random_seed = rng, state["seed"]
            self.sim.rngs[0] = rng
        self._terminated = state["terminated"]
        if (task := goal_conditioned(self.task)) is not None:
            task.set_goal(state["goal"])

    def renderer(self) -> StateRenderer:
        """The env's offscreen renderer (made on first use, with the render arguments given to the env)."""
        if self._renderer is None:
            self._renderer = StateRenderer(self.sim.physics.model, *self._render_args)
            self.task.configure_renderer(self._renderer)
            self._renderer.depth = self.render_mode == "depth_array"
        return self._renderer

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.sim.rngs[0] = self.np_random
        options = options or {}
        conditioned = goal_conditioned(self.task)
        supported = ["goal", "state"] if conditioned else ["state"]
        unknown = set(options) - set(supported)
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; supported: {supported}")
        info: dict[str, Any] = {}
        if conditioned is not None:  # the episode's goal, before the start that depends on it
            goal = options.get("goal")
            conditioned.set_goal(conditioned.sample_goal(self.np_random) if goal is None else goal)
            info["goal"] = np.array(self.task.goal)
        if "state" in options and options["state"] is not None:
            state = options["state"]
            if np.ndim(state) != 1:
                raise ValueError(
                    f"options['state'] must be one state of shape ({self.sim.state_dim},), got shape {np.shape(state)}"
                )
        else:
            starts = self.task.default_starts()
            state = starts[self.np_random.integers(len(starts))]
        self.sim.set_states(np.array([0]), state)
        self._terminated = False
        return self.sim.observe()[0], info

    def step(self, action: npt.ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if np.shape(action) != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        if self._terminated:
            raise RuntimeError("the episode has terminated (success or failure): call reset() before step()")
        obs, reward, success, failure, terminated = self.sim.step(action)
        self._terminated = bool(terminated[0])
        info = {"is_success": bool(success[0]), "is_failure": bool(failure[0])}
        return obs[0], float(reward[0]), bool(terminated[0]), False, info

    def curriculum_state(self) -> np.ndarray:
        """The current state in curriculum coordinates (float64, the task's ``state_names``)."""
        return self.sim.curriculum_state()[0].copy()

    def test_starts(self) -> np.ndarray:
        """The task's deterministic evaluation starts (k, d)."""
        return self.task.test_starts()

    def render(self) -> np.ndarray | None:
        if self.render_mode not in ("rgb_array", "depth_array"):
            return None
        return self.task.render(self.renderer(), self.sim.physics.state[0])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.sim.physics.close()
