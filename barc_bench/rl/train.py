"""TrainPolicy: PPO (TorchRL ClipPPOLoss + GAE) on the batched TorchRL env, from a given start distribution.

Every finished episode is attributed to the start it came from (the env reports ``start_index`` and the
sampler version), so the success map counts exactly the episodes started from each state of rho.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from barc_bench.envs.torchrl_env import make_torchrl_env
from barc_bench.envs.vector import StartDistribution
from barc_bench.rl.agent import Agent
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.success import SuccessMap
from barc_bench.spec import load_spec


class Trainer:
    """The learner: agent, PPO loss, optimizer and the batched env it collects from."""

    def __init__(self, env_id: str, cfg: PPOConfig, seed: int, goal: Any = None, nthread: int | None = None):
        self.spec = load_spec(env_id)
        self.cfg = cfg
        self.gamma = cfg.gamma if cfg.gamma is not None else self.spec["ppo"]["gamma"]
        torch.manual_seed(seed)
        self.env = make_torchrl_env(self.spec.id, num_envs=cfg.num_envs, seed=seed, goal=goal, nthread=nthread)
        venv = self.env.vector_env
        space = venv.single_action_space
        self.agent = Agent(venv.single_observation_space.shape[0], space.shape[0], cfg, space.low, space.high)
        self.loss = ClipPPOLoss(
            self.agent.actor,
            self.agent.critic,
            clip_epsilon=cfg.clip_epsilon,
            entropy_bonus=cfg.entropy_coeff > 0,
            entropy_coeff=cfg.entropy_coeff if cfg.entropy_coeff > 0 else None,
            critic_coeff=cfg.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=False,  # standardized once per batch below, as ppo1 does
        )
        self.gae = GAE(gamma=self.gamma, lmbda=cfg.gae_lambda, value_network=self.agent.critic, average_gae=False)
        self.optim = torch.optim.Adam(self.agent.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
        self.frames = 0
        self.timings = {"simulation": 0.0, "learning": 0.0}
        self.last_stats: dict[str, float] = {}

    # -- TrainPolicy ------------------------------------------------------------------------------------------
    def train_policy(self, starts: np.ndarray, iterations: int) -> SuccessMap:
        """Run ``iterations`` PPO iterations with every episode starting from a uniform draw of ``starts``.

        All envs are reset first (episodes from the previous rho are dropped, as in the released code)."""
        smap = SuccessMap(np.asarray(starts, dtype=np.float64))
        version = self.env.set_start_sampler(StartDistribution(smap.starts))
        td = self.env.reset()
        n = self.cfg.num_envs
        ep_return = np.zeros(n)
        rewards = []
        for _ in range(iterations):
            steps = []
            for _ in range(self.cfg.steps_per_iter):
                t0 = time.perf_counter()
                with torch.no_grad():
                    td = self.agent.actor(td)
                t1 = time.perf_counter()
                td, root = self.env.step_and_maybe_reset(td)
                self.timings["learning"] += t1 - t0
                self.timings["simulation"] += time.perf_counter() - t1
                nxt = td["next"]
                reward = nxt["reward"][:, 0].numpy().astype(np.float64)
                ep_return += reward
                done = nxt["done"][:, 0].numpy()
                if done.any():
                    ok = done & (nxt["start_version"][:, 0].numpy() == version)
                    smap.record(nxt["start_index"][ok, 0].numpy(), nxt["is_success"][ok, 0].numpy(), ep_return[ok])
                    ep_return[done] = 0.0
                rewards.append(reward.mean())
                steps.append(td)
                td = root
            t0 = time.perf_counter()
            self._update(torch.stack(steps, dim=1))
            self.timings["learning"] += time.perf_counter() - t0
            self.frames += self.cfg.frames_per_iter
        self.last_stats["mean_step_reward"] = float(np.mean(rewards)) if rewards else float("nan")
        return smap

    def _update(self, data: TensorDictBase) -> None:
        """PPO epochs over one batch [N, T]; then the observation normalizer absorbs the batch."""
        cfg = self.cfg
        with torch.no_grad():
            self.gae(data)
        adv = data["advantage"]
        data["advantage"] = (adv - adv.mean()) / (adv.std() + 1e-8)
        flat = data.reshape(-1)
        stats = []
        for _ in range(cfg.epochs):
            for idx in torch.randperm(flat.shape[0]).split(cfg.minibatch_size):
                out = self.loss(flat[idx])
                loss = sum(v for k, v in out.items() if k.startswith("loss_"))
                self.optim.zero_grad()
                loss.backward()
                if cfg.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(self.agent.parameters(), cfg.max_grad_norm)
                self.optim.step()
                stats.append([out["loss_objective"].item(), out["loss_critic"].item()])
        self.agent.norm.update(flat["observation"])
        s = np.mean(stats, axis=0)
        self.last_stats.update(loss_objective=float(s[0]), loss_critic=float(s[1]))

    # -- checkpointing ----------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"agent": self.agent.state_dict(), "optim": self.optim.state_dict(), "frames": self.frames,
                "timings": dict(self.timings)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        self.optim.load_state_dict(state["optim"])
        self.frames = int(state["frames"])
        self.timings = {k: float(v) for k, v in state["timings"].items()}

    def close(self) -> None:
        self.env.close()
