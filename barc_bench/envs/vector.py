"""The native batched gymnasium VectorEnv of every registered task: N environments, one MuJoCo model.

``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds :class:`BarcVectorEnv`.
All N states live in one array and advance in one ``mujoco.rollout`` call per step; the hot path has no Python
object per environment (only the disturbances' per-env RNG draws and the start draws of finished episodes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from barc_bench.envs.core import TaskSimulator
from barc_bench.spec import load_spec

SamplerFn = Callable[[np.ndarray, Sequence[np.random.Generator]], Any]


class StartDistribution:
    """A finite list of start states ``(k, d)`` (curriculum coordinates) with optional weights.

    Env row ``r`` draws its start index with its own RNG: ``rng.integers(k)`` when uniform (exactly what the
    single :class:`~barc_bench.envs.env.BarcEnv` does for the task's own starts), else by inverse CDF on
    ``rng.random()``. So the draws of one env never depend on the other envs.
    """

    def __init__(self, states: npt.ArrayLike, weights: npt.ArrayLike | None = None):
        self.states = np.array(states, dtype=np.float64, ndmin=2)
        if self.states.ndim != 2 or len(self.states) == 0:
            raise ValueError(f"start states must be a non-empty (k, d) array, got shape {np.shape(states)}")
        self.cdf = None
        if weights is not None:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (len(self.states),) or not np.all(np.isfinite(w)) or (w < 0).any() or w.sum() <= 0:
                raise ValueError(f"weights must be {len(self.states)} finite non-negative numbers with a positive sum")
            self.cdf = np.cumsum(w) / w.sum()

    def __len__(self) -> int:
        return len(self.states)

    def sample(self, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> tuple[np.ndarray, np.ndarray]:
        """(start indices (k,), states (k, d)) for env ``rows``; ``rngs[j]`` is the RNG of ``rows[j]``."""
        n = len(self.states)
        if self.cdf is None:
            idx = np.array([rng.integers(n) for rng in rngs], dtype=np.int64)
        else:
            u = np.array([rng.random() for rng in rngs])
            idx = np.minimum(np.searchsorted(self.cdf, u, side="right"), n - 1).astype(np.int64)
        return idx, self.states[idx]


class BarcVectorEnv(VectorEnv):
    """N environments of one barc-bench task stepped together; numpy arrays in and out.

    **Autoreset** (``metadata["autoreset_mode"]``): ``AutoresetMode.SAME_STEP`` by default. When env ``i``
    terminates (``is_success`` or ``is_failure``) or is truncated (``max_episode_steps``, the spec horizon;
    as with gymnasium's ``TimeLimit`` both flags are set when the last allowed step also terminates),
    the same ``step`` call starts its next episode: ``obs[i]`` is the new episode's first observation, and
    the finished episode's last observation is ``infos["final_obs"][i]``. ``AutoresetMode.DISABLED``
    leaves finished envs alone until ``reset(options={"reset_mask": mask})``; stepping one before that
    raises ``RuntimeError`` (so no fake steps). Reward and flags always belong to the step just taken.

    **Starts**: ``reset(options={"states": S})`` with ``S`` of shape ``(N, d)`` (or ``(mask.sum(), d)``
    with ``reset_mask``) places the envs at curriculum states. Otherwise, and at every autoreset, a start is
    drawn from the start sampler (:meth:`set_start_sampler`; by default the task's own
    ``default_starts()``, uniformly) with the env's own RNG.

    **Seeding**: ``reset(seed=s)`` gives env ``i`` the RNG ``gymnasium.utils.seeding.np_random(s + i)``, a
    list gives one seed per env (``None`` keeps that env's RNG). That RNG draws the env's starts and its
    disturbance noise, exactly as in a single ``gym.make`` env reset with the same seed, so env ``i`` of the
    batch and a single env seeded ``s + i`` produce identical trajectories for the same actions.

    **infos** of ``step`` (arrays over envs; ``_key`` is gymnasium's mask of rows where ``key`` is valid):

    - ``is_success``, ``is_failure`` (bool): outcome of this step;
    - ``start_index`` (int): index into the start sampler's list of the episode this step belongs to (for a
      finished env: the episode that just ended); -1 for explicit ``options["states"]`` or a sampler that
      returns states only; ``start_version`` (int): which sampler it was (0 = the task's starts, +1 per
      :meth:`set_start_sampler` call); ``start_state`` (float64, (N, d)): the exact start;
    - only when some env finished (masked by ``done = terminated | truncated``): ``episode`` = {``r``:
      return, ``l``: length} with ``_episode``; ``final_obs`` ((N, obs_dim), rows not finished hold their
      current observation) with ``_final_obs``; ``final_info`` (the keys above for the final step) with
      ``_final_info``.

    ``reset`` returns ``start_index``, ``start_version``, ``start_state`` (masked to the rows reset).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        goal: Any = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        render_mode: str | None = None,
        nthread: int | None = None,
        **task_kwargs: Any,
    ):
        self.spec_data = load_spec(task)
        self.sim = TaskSimulator(self.spec_data, num_envs, goal=goal, nthread=nthread, **task_kwargs)
        self.task = self.sim.task
        self.num_envs = num_envs
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
            raise ValueError(f"autoreset_mode must be SAME_STEP or DISABLED, got {mode}")
        self.autoreset_mode = mode
        fps = round(1.0 / self.spec_data["time"]["control_dt"])
        self.metadata = {**self.metadata, "autoreset_mode": mode, "render_fps": fps}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer = None
        horizon = self.spec_data["time"]["horizon"] if max_episode_steps is None else max_episode_steps
        self.max_episode_steps = int(horizon)
        self.single_observation_space = self.task.observation_space
        self.single_action_space = self.task.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        n, d = num_envs, self.sim.state_dim
        self._steps = np.zeros(n, dtype=np.int64)
        self._returns = np.zeros(n, dtype=np.float64)
        self._start_index = np.full(n, -1, dtype=np.int64)
        self._start_version = np.zeros(n, dtype=np.int64)
        self._start_state = np.zeros((n, d))
        self._needs_reset = np.ones(n, dtype=bool)
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False
        self._obs = np.zeros(self.observation_space.shape, dtype=self.single_observation_space.dtype)
        self._sampler: StartDistribution | SamplerFn = StartDistribution(self.task.default_starts())
        self._sampler_checked = True
        self._sampler_version = 0

    # -- starts ------------------------------------------------------------------------------------------
    def set_start_sampler(self, sampler: StartDistribution | SamplerFn | Any | None) -> int:
        """Draw the starts of later resets and autoresets from ``sampler``; returns its ``start_version``.

        ``sampler`` is a :class:`StartDistribution` (or an array of states, made uniform), a callable
        ``fn(rows, rngs)`` returning states ``(len(rows), d)`` or ``(indices, states)`` (``rngs[j]`` is the
        RNG of env ``rows[j]``; use it for per-env reproducibility), or ``None`` for the task's own starts.
        Running episodes keep their start; the sampler's states are validated (once for a
        :class:`StartDistribution`, at every draw for a callable).
        """
        if sampler is None:
            sampler = StartDistribution(self.task.default_starts())
        elif not isinstance(sampler, StartDistribution) and not callable(sampler):
            sampler = StartDistribution(sampler)
        if isinstance(sampler, StartDistribution):
            self.sim.check_states(sampler.states)
        self._sampler = sampler
        self._sampler_checked = isinstance(sampler, StartDistribution)
        self._sampler_version += 1
        return self._sampler_version

    def _draw_starts(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rngs = [self.sim.rngs[r] for r in rows]
        if isinstance(self._sampler, StartDistribution):
            return self._sampler.sample(rows, rngs)
        out = self._sampler(rows, rngs)
        if isinstance(out, tuple):
            idx, states = out
            idx = np.asarray(idx, dtype=np.int64).reshape(len(rows))
        else:
            idx, states = np.full(len(rows), -1, dtype=np.int64), out
        return idx, states

    def _start(self, rows: np.ndarray, idx: np.ndarray, states: np.ndarray, checked: bool) -> None:
        """Begin new episodes of env ``rows`` at ``states``; writes their first observations into ``_obs``."""
        if checked:
            self.sim.physics.set_curriculum_state(rows, states)
        else:
            states = self.sim.check_states(states, len(rows))
            self.sim.set_states(rows, states)
        self._steps[rows] = 0
        self._returns[rows] = 0.0
        self._start_index[rows] = idx
        self._start_version[rows] = self._sampler_version
        self._start_state[rows] = states
        self._needs_reset[rows] = False
        self._obs[rows] = self.sim.observe(rows)

    def _start_info(self, mask: np.ndarray) -> dict[str, Any]:
        return {
            "start_index": self._start_index.copy(),
            "_start_index": mask,
            "start_version": self._start_version.copy(),
            "_start_version": mask,
            "start_state": self._start_state.copy(),
            "_start_state": mask,
        }

    # -- gymnasium API -----------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or ``options["reset_mask"]``); see the class docstring for seeds and starts."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        states = options.pop("states", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; supported: ['reset_mask', 'states']")
        n = self.num_envs
        if mask is None:
            mask = self._all
        else:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},), got {mask.shape}")
        rows = np.flatnonzero(mask)
        self._seed_rows(rows, seed)
        if states is not None:
            s = self.sim.check_states(states)
            if s.shape[0] == n and len(rows) != n:
                s = s[rows]
            if s.shape[0] != len(rows):
                raise ValueError(f"options['states'] must have {n} or {len(rows)} rows, got {s.shape[0]}")
            self._start(rows, np.full(len(rows), -1, dtype=np.int64), s, checked=True)
        else:
            idx, s = self._draw_starts(rows)
            self._start(rows, idx, s, checked=self._sampler_checked)
        return self._obs.copy(), self._start_info(mask)

    def _seed_rows(self, rows: np.ndarray, seed) -> None:
        if seed is None:
            return
        if isinstance(seed, int | np.integer):
            seeds = [int(seed) + int(r) for r in rows]
        else:
            seeds = list(seed)
            if len(seeds) == self.num_envs:
                seeds = [seeds[r] for r in rows]
            elif len(seeds) != len(rows):
                raise ValueError(f"seed list must have {self.num_envs} or {len(rows)} entries, got {len(seeds)}")
        for r, s in zip(rows, seeds, strict=True):
            if s is not None:
                self.sim.rngs[r] = seeding.np_random(int(s))[0]

    def step(self, actions: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every env one control step; finished envs autoreset (SAME_STEP) or wait (DISABLED)."""
        if self._needs_reset.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(self._needs_reset).tolist()} need reset() before step() "
                f"(never reset, or finished with autoreset DISABLED)"
            )
        obs, reward, success, failure, terminated = self.sim.step(actions)
        self._steps += 1
        self._returns += reward
        truncated = self._steps >= self.max_episode_steps  # like gymnasium's TimeLimit: may coincide with terminated
        done = terminated | truncated
        all_ = self._all
        infos: dict[str, Any] = {
            "is_success": success,
            "_is_success": all_,
            "is_failure": failure,
            "_is_failure": all_,
            **self._start_info(all_),
        }
        self._obs[:] = obs
        if done.any():
            rows = np.flatnonzero(done)
            infos["episode"] = {
                "r": np.where(done, self._returns, 0.0),
                "l": np.where(done, self._steps, 0),
                "_r": done,
                "_l": done,
            }
            infos["_episode"] = done
            infos["final_obs"], infos["_final_obs"] = obs, done
            infos["final_info"] = {k: v if k[0] != "_" else done for k, v in infos.items() if k in _FINAL_KEYS}
            infos["_final_info"] = done
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                idx, s = self._draw_starts(rows)
                self._start(rows, idx, s, checked=self._sampler_checked)  # new first obs into _obs[rows]
            else:
                self._needs_reset[rows] = True
        return self._obs.copy(), reward, terminated, truncated, infos

    # -- extras ------------------------------------------------------------------------------------------
    def start_fields(self) -> dict[str, np.ndarray]:
        """Each env's current episode start (copies): the sampler index it came from (-1: given by the caller),
        the sampler version it was drawn under, and the start state."""
        return {
            "start_index": self._start_index.copy(),
            "start_version": self._start_version.copy(),
            "start_state": self._start_state.copy(),
        }

    @property
    def last_obs(self) -> np.ndarray:
        """The observations of the last reset or step (a copy; autoreset rows hold their new episode's first)."""
        return self._obs.copy()

    def curriculum_state(self) -> np.ndarray:
        """Current states (N, d) in curriculum coordinates (float64, the task's ``state_names``)."""
        return self.sim.curriculum_state().copy()

    def test_starts(self) -> np.ndarray:
        """The task's deterministic evaluation starts (k, d)."""
        return self.task.test_starts()

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``rgb_array`` frame per env (offscreen)."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from barc_bench.envs.render import StateRenderer

            self._renderer = StateRenderer(self.sim.physics.model, 480, 480, None)
            self.task.configure_renderer(self._renderer)
        return tuple(self.task.render(self._renderer, s) for s in self.sim.physics.state)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.sim.physics.close()


_FINAL_BASE = ("is_success", "is_failure", "start_index", "start_version", "start_state")
_FINAL_KEYS = frozenset(k for base in _FINAL_BASE for k in (base, "_" + base))
