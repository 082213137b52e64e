"""TorchRL ``EnvBase`` of every registered task over the native batched simulator (batch_size ``[N]``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from gymnasium.vector import AutoresetMode
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from barc_bench.envs.vector import BarcVectorEnv, SamplerFn, StartDistribution
from barc_bench.spec import TaskSpec, load_spec


class BarcTorchEnv(EnvBase):
    """N environments of one task as a TorchRL env; wraps a :class:`BarcVectorEnv` with autoreset DISABLED.

    Entries (batch ``[N]``): ``observation`` float32 ``(N, obs_dim)``, ``action`` float32 ``(N, m)`` (clipped
    to its bounds), ``reward`` float32 ``(N, 1)``, ``done`` / ``terminated`` / ``truncated`` bool ``(N, 1)``
    (truncation at ``max_episode_steps``, the spec horizon), and for the trainer ``is_success`` bool
    ``(N, 1)``, ``start_index`` / ``start_version`` int64 ``(N, 1)``, ``start_state`` float64 ``(N, d)``: the
    start of the episode the entry belongs to (in ``"next"`` of a final step: the episode that just ended;
    see :class:`BarcVectorEnv` for their meaning).

    Autoreset is TorchRL's: a finished env stays finished until ``reset`` with a ``"_reset"`` mask (what
    ``step_and_maybe_reset``, ``rollout(break_when_any_done=False)`` and the collectors do); the new start
    comes from the start sampler (:meth:`set_start_sampler`). ``set_seed(s)`` seeds env ``i`` with ``s + i``
    at its next reset, so env ``i`` replays a single ``gym.make`` env reset with seed ``s + i``.
    """

    _FLAGS = ("done", "terminated", "truncated")

    def __init__(self, vector_env: BarcVectorEnv, device: str | torch.device = "cpu"):
        if vector_env.autoreset_mode is not AutoresetMode.DISABLED:
            raise ValueError("BarcTorchEnv needs a BarcVectorEnv with autoreset_mode DISABLED")
        n = vector_env.num_envs
        super().__init__(device=device, batch_size=torch.Size([n]))
        self.vector_env = vector_env
        self._pending_seeds: list[int | None] = [None] * n
        obs_space, act_space = vector_env.single_observation_space, vector_env.single_action_space
        d = vector_env.sim.state_dim
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, *obs_space.shape), dtype=torch.float32, device=self.device),
            is_success=Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device),
            start_index=Unbounded(shape=(n, 1), dtype=torch.int64, device=self.device),
            start_version=Unbounded(shape=(n, 1), dtype=torch.int64, device=self.device),
            start_state=Unbounded(shape=(n, d), dtype=torch.float64, device=self.device),
            shape=(n,),
        )
        self.action_spec = Bounded(
            low=torch.as_tensor(np.broadcast_to(act_space.low, (n, *act_space.shape)).copy()),
            high=torch.as_tensor(np.broadcast_to(act_space.high, (n, *act_space.shape)).copy()),
            shape=(n, *act_space.shape),
            dtype=torch.float32,
            device=self.device,
        )
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=self.device)
        self.done_spec = Composite(
            {k: Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device) for k in self._FLAGS}, shape=(n,)
        )
        self._flags = {k: np.zeros((n, 1), dtype=bool) for k in self._FLAGS}

    # -- hooks for the trainer -------------------------------------------------------------------------------
    def set_start_sampler(self, sampler: StartDistribution | SamplerFn | Any | None) -> int:
        """See :meth:`BarcVectorEnv.set_start_sampler`; returns the sampler's ``start_version``."""
        return self.vector_env.set_start_sampler(sampler)

    def reset_to(self, states: npt.ArrayLike) -> TensorDictBase:
        """Reset every env to curriculum states ``(N, d)`` (``start_index`` -1)."""
        self.vector_env.reset(options={"states": states})
        for v in self._flags.values():
            v[:] = False
        return self._out(self.vector_env.last_obs, None)

    # -- EnvBase ---------------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        n = self.vector_env.num_envs
        self._pending_seeds = [None] * n if seed is None else [int(seed) + i for i in range(n)]

    def _out(self, obs: np.ndarray, reward: np.ndarray | None) -> TensorDict:
        start = self.vector_env.start_fields()
        out = {
            "observation": torch.from_numpy(obs.astype(np.float32)),
            "start_index": torch.from_numpy(start["start_index"][:, None].copy()),
            "start_version": torch.from_numpy(start["start_version"][:, None].copy()),
            "start_state": torch.from_numpy(start["start_state"]),
        }
        for k, flag in self._flags.items():
            out[k] = torch.from_numpy(flag.copy())
        if reward is not None:
            out["reward"] = torch.from_numpy(reward.astype(np.float32)[:, None])
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.vector_env.num_envs
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = np.ones(n, dtype=bool) if mask is None else mask.reshape(n).cpu().numpy()
        rows = np.flatnonzero(mask)
        seeds = [self._pending_seeds[r] for r in rows]
        for r in rows:
            self._pending_seeds[r] = None
        obs, _ = self.vector_env.reset(seed=seeds, options={"reset_mask": mask})
        for v in self._flags.values():
            v[rows] = False
        td = self._out(obs, None)
        td.set("is_success", torch.zeros((n, 1), dtype=torch.bool))
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy()
        obs, reward, terminated, truncated, info = self.vector_env.step(action)
        self._flags["terminated"][:, 0] = terminated
        self._flags["truncated"][:, 0] = truncated
        self._flags["done"][:, 0] = terminated | truncated
        td = self._out(obs, reward)
        td.set("is_success", torch.from_numpy(info["is_success"][:, None].copy()))
        return td

    def close(self, *, raise_if_closed: bool = True) -> None:
        if not self.vector_env.closed:
            self.vector_env.close()
        super().close(raise_if_closed=raise_if_closed)


def make_torchrl_env(
    env_id: str | TaskSpec,
    num_envs: int = 1,
    seed: int | None = None,
    device: str | torch.device = "cpu",
    **kwargs: Any,
) -> BarcTorchEnv:
    """TorchRL env of ``num_envs`` batched envs of a registered task (id or spec name).

    ``kwargs`` go to :class:`BarcVectorEnv` (``goal``, ``max_episode_steps``, ``nthread``, task options)."""
    spec = load_spec(env_id)
    vector_env = BarcVectorEnv(spec, num_envs=num_envs, autoreset_mode=AutoresetMode.DISABLED, **kwargs)
    env = BarcTorchEnv(vector_env, device=device)
    if seed is not None:
        env.set_seed(seed)
    return env
