"""TrainPolicy for a population: PPO on K independent seeds at once, from each seed's own start distribution.

All seeds' environments live in one batched simulator (``num_envs`` rows per seed, each seed's goal), their
networks in one stacked parameter buffer (:mod:`barc_bench.rl.stacked`), and every minibatch step updates
all seeds with one batched forward, backward and Adam step (:mod:`barc_bench.rl.ppo`). Nothing couples two
seeds: each has its own environments' RNGs, torch generator (action noise, minibatch order), observation
norm, Adam moments and step count, so seed k trained in a population produces exactly the numbers it
produces alone (on one thread; ``tests/test_population.py``).

``train_policy(members, starts, iterations)`` trains a subset of seeds (those whose curricula asked for a
round); the others cost nothing. Every finished episode is attributed to the start it came from, so the
success map counts exactly the episodes started from each state of rho. Advantages come from TorchRL's GAE.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torchrl.objectives.value.functional import generalized_advantage_estimate

from barc_bench.envs.core import TaskSimulator
from barc_bench.envs.vector import StartDistribution
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.ppo import Minibatch, StackedAdam, clip_grad_norm, ppo_losses_and_grads
from barc_bench.rl.stacked import StackedPolicy, Working
from barc_bench.rl.success import SuccessMap
from barc_bench.spec import TaskSpec

if TYPE_CHECKING:
    from barc_bench.kindbase import TaskLogic

STAT_KEYS = ("loss_objective", "loss_critic", "kl_approx", "clip_fraction")
Stats = dict[str, float | list[float]]
"""A seed's statistics of its last PPO iteration (``last_stats``): the means of STAT_KEYS, ``mean_step_reward``
and, with ``log_extremes``, the per-component lists ``max_abs_action`` and ``max_abs_obs``."""
# a batch's rollout buffers in _update's order (obs, next_obs, action, eps, reward, terminated, done)
Buffers = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
_SET_BY_RESET: Any = None  # _Episodes.obs until train_policy's first reset


@dataclass
class _Episodes:
    """The episodes in progress in one TrainPolicy round: for every env row of the trained seeds, its start
    (an index into its seed's rho), return and steps so far, and the current observations."""

    rows: np.ndarray
    step_rows: np.ndarray | None
    dists: list[StartDistribution]
    smaps: list[SuccessMap]
    size: int
    obs: np.ndarray = _SET_BY_RESET

    def __post_init__(self) -> None:
        self.start_index = np.zeros(self.size, dtype=np.int64)
        self.returns = np.zeros(self.size)
        self.steps = np.zeros(self.size, dtype=np.int64)


@dataclass
class _Batch:
    """One PPO iteration's rollout buffers, (seeds, envs, steps, ...)."""

    obs: torch.Tensor
    next_obs: torch.Tensor
    eps: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    terminated: torch.Tensor
    done: torch.Tensor

    @classmethod
    def empty(cls, a: int, n: int, t: int, d: int, act: int) -> _Batch:
        f, b = torch.empty, torch.bool
        return cls(
            f(a, n, t, d),
            f(a, n, t, d),
            f(a, n, t, act),
            f(a, n, t, act),
            f(a, n, t),
            f(a, n, t, dtype=b),
            f(a, n, t, dtype=b),
        )

    def fields(self) -> Buffers:
        """In :meth:`PopulationTrainer._update`'s order."""
        return self.obs, self.next_obs, self.action, self.eps, self.reward, self.terminated, self.done


class PopulationTrainer:
    """The learners of seeds ``seeds`` (goal ``goals[k]`` each) on one task with one PPO config.

    Seed k's environment i is seeded ``seeds[k] + i`` (as ``make_torchrl_env(..., seed=seeds[k])``); its
    networks are those of ``Agent`` after ``torch.manual_seed(seeds[k])``; its torch generator (action noise,
    minibatch permutations) starts from ``seeds[k]`` too.
    """

    def __init__(
        self,
        spec: TaskSpec,
        cfg: PPOConfig,
        seeds: list[int],
        goals: list[Any] | None = None,
        nthread: int | None = None,
    ):
        self.spec, self.cfg = spec, cfg
        self.seeds = [int(s) for s in seeds]
        k, n = len(self.seeds), cfg.num_envs
        goals = [None] * k if goals is None else list(goals)
        self.gamma = cfg.gamma if cfg.gamma is not None else spec["ppo"]["gamma"]
        self.horizon = int(spec["time"]["horizon"])
        self.sim = TaskSimulator(spec, k * n, goals=goals, nthread=nthread)
        for j, seed in enumerate(self.seeds):  # env i of seed k: seeded seed + i, as gymnasium's reset(seed=)
            self.sim.seed(range(j * n, (j + 1) * n), [seed + i for i in range(n)])
        space = self.sim.task.action_space
        self.obs_dim = self.sim.task.observation_space.shape[0]
        self.act_dim = space.shape[0]
        self.policy = StackedPolicy(self.obs_dim, self.act_dim, cfg, k, space.low, space.high)
        for j, seed in enumerate(self.seeds):
            self.policy.init_seed(j, seed)
        self.adam = StackedAdam(k, self.policy.layout.size, cfg.lr, cfg.adam_eps)
        self.generators = [torch.Generator().manual_seed(seed) for seed in self.seeds]
        self.frames = [0] * k
        # seconds per seed: physics and env logic, policy forward passes while collecting, PPO epochs
        self.timings = [{"simulation": 0.0, "inference": 0.0, "update": 0.0} for _ in range(k)]
        self.last_stats: list[Stats] = [{} for _ in range(k)]

    @property
    def tasks(self) -> list[TaskLogic]:
        return self.sim.tasks

    # -- TrainPolicy ------------------------------------------------------------------------------------------
    @torch.no_grad()
    def train_policy(self, members: list[int], starts: list[np.ndarray], iterations: int) -> list[SuccessMap]:
        """``iterations`` PPO iterations for each seed of ``members`` (indices into ``seeds``), seed
        ``members[j]``'s episodes starting from uniform draws of ``starts[j]`` (with its envs' RNGs).

        All their envs are reset first (episodes of an earlier rho are dropped, as in the released code)."""
        cfg, n = self.cfg, self.cfg.num_envs
        a = len(members)
        if a == 0:
            return []
        rows = np.concatenate([self.sim.group_rows(k) for k in members])
        step_rows = None if a == self.sim.num_envs // n else rows
        smaps = [SuccessMap(np.asarray(s, dtype=np.float64)) for s in starts]
        dists = [StartDistribution(self.sim.check_states(m.starts)) for m in smaps]
        gens = [self.generators[k] for k in members]
        if cfg.reset_adam:
            for k in members:
                self.adam.m[k], self.adam.v[k], self.adam.steps[k] = 0.0, 0.0, 0
        work = Working(self.policy.flat[members], self.policy.layout)
        m, v = work.pack(self.adam.m[members]), work.pack(self.adam.v[members])
        steps = [self.adam.steps[k] for k in members]
        t_sim = t_infer = t_update = 0.0

        ep = _Episodes(rows, step_rows, dists, smaps, a * n)
        ep.obs = self._reset(rows, np.arange(a * n), dists, ep.start_index)
        rewards: list[list[float]] = [[] for _ in range(a)]
        max_act = torch.zeros(a, self.act_dim)  # log_extremes: per seed, over the round's batches
        max_obs = torch.zeros(a, self.obs_dim)
        for _ in range(iterations):
            t0 = time.perf_counter()
            log_scale = work.views["log_std"] + self.policy.log_half  # (a, 1, m)
            batch, sim_time = self._collect(work, members, gens, ep, log_scale, rewards)
            if cfg.log_extremes:
                max_act = torch.maximum(max_act, batch.action.abs().amax(dim=(1, 2)))
                max_obs = torch.maximum(max_obs, torch.maximum(batch.obs.abs(), batch.next_obs.abs()).amax(dim=(1, 2)))
            t1 = time.perf_counter()
            stats = self._update(work, m, v, steps, members, *batch.fields(), log_scale)
            t2 = time.perf_counter()
            t_sim += sim_time
            t_infer += t1 - t0 - sim_time
            t_update += t2 - t1
            for j, k in enumerate(members):
                self.frames[k] += cfg.frames_per_iter
                self.last_stats[k].update(stats[j])
        self.policy.flat[members] = work.unpack(work.data)
        self.adam.m[members], self.adam.v[members] = work.unpack(m), work.unpack(v)
        for j, k in enumerate(members):
            self.adam.steps[k] = steps[j]
            for key, t in (("simulation", t_sim), ("inference", t_infer), ("update", t_update)):
                self.timings[k][key] += t / a  # shared costs are split evenly between the seeds
            self.last_stats[k]["mean_step_reward"] = float(np.mean(rewards[j])) if rewards[j] else float("nan")
            if cfg.log_extremes:
                self.last_stats[k]["max_abs_action"] = max_act[j].tolist()
                self.last_stats[k]["max_abs_obs"] = max_obs[j].tolist()
        return smaps

    def _collect(
        self,
        work: Working,
        members: list[int],
        gens: list[torch.Generator],
        ep: _Episodes,
        log_scale: torch.Tensor,
        rewards: list[list[float]],
    ) -> tuple[_Batch, float]:
        """One PPO iteration's batch: ``steps_per_iter`` steps of every env of ``members``, episodes that end
        recorded in their seeds' success maps and restarted; returns the batch and the seconds in the
        simulator. ``rewards[j]`` gets seed j's mean step reward of every step."""
        cfg, n, a = self.cfg, self.cfg.num_envs, len(members)
        T, d, act = cfg.steps_per_iter, self.obs_dim, self.act_dim
        norm = self.policy.norms.of(members)
        scale = torch.stack([torch.exp(log_scale[j]) for j in range(a)])  # (a, 1, m), per seed
        batch = _Batch.empty(a, n, T, d, act)
        sim_time = 0.0
        for t in range(T):
            obs_t = torch.from_numpy(ep.obs.astype(np.float32)).view(a, n, d)
            loc, _, _ = self.policy.forward(work.views, self.policy.normalize(obs_t, norm))
            eps = torch.stack([torch.randn(n, act, generator=g) for g in gens])
            action = loc + scale * eps
            s0 = time.perf_counter()
            nxt, reward, success, _failure, terminated = self.sim.step(action.view(a * n, act).numpy(), ep.step_rows)
            sim_time += time.perf_counter() - s0
            ep.steps += 1
            ep.returns += reward
            done = terminated | (ep.steps >= self.horizon)
            batch.obs[:, :, t] = obs_t
            batch.next_obs[:, :, t] = torch.from_numpy(nxt.astype(np.float32)).view(a, n, d)
            batch.eps[:, :, t] = eps
            batch.action[:, :, t] = action
            batch.reward[:, :, t] = torch.from_numpy(reward.astype(np.float32)).view(a, n)
            # timeout_terminal (released): an episode cut at the horizon is terminal too (no bootstrap)
            batch.terminated[:, :, t] = torch.from_numpy(done if cfg.timeout_terminal else terminated).view(a, n)
            batch.done[:, :, t] = torch.from_numpy(done).view(a, n)
            for j in range(a):
                rewards[j].append(float(reward[j * n : (j + 1) * n].mean()))
            ep.obs = nxt
            if done.any():
                s0 = time.perf_counter()
                pos = np.flatnonzero(done)
                for j in np.unique(pos // n):
                    p = pos[pos // n == j]
                    ep.smaps[j].record(ep.start_index[p], success[p], ep.returns[p])
                ep.returns[pos] = 0.0
                ep.steps[pos] = 0
                ep.obs = ep.obs.copy()
                ep.obs[pos] = self._reset(ep.rows, pos, ep.dists, ep.start_index)
                sim_time += time.perf_counter() - s0
        return batch, sim_time

    def _reset(
        self, rows: np.ndarray, pos: np.ndarray, dists: list[StartDistribution], start_index: np.ndarray
    ) -> np.ndarray:
        """Start new episodes in env positions ``pos`` (into ``rows``) from their seeds' distributions;
        returns their first observations."""
        n = self.cfg.num_envs
        states = np.empty((len(pos), self.sim.state_dim))
        for j in np.unique(pos // n):
            sel = np.flatnonzero(pos // n == j)
            r = rows[pos[sel]]
            idx, s = dists[j].sample(r, [self.sim.rngs[i] for i in r])
            start_index[pos[sel]] = idx
            states[sel] = s
        self.sim.physics.set_curriculum_state(rows[pos], states)
        return self.sim.observe(rows[pos])

    def _update(
        self,
        work: Working,
        m: torch.Tensor,
        v: torch.Tensor,
        steps: list[int],
        members: list[int],
        obs: torch.Tensor,
        next_obs: torch.Tensor,
        action: torch.Tensor,
        eps: torch.Tensor,
        reward: torch.Tensor,
        terminated: torch.Tensor,
        done: torch.Tensor,
        log_scale: torch.Tensor,
    ) -> list[dict[str, float]]:
        """GAE, per-seed advantage standardization, PPO epochs over the batch; then the observation norms
        absorb it (runs under ``train_policy``'s ``no_grad``). Buffers are (a, N, T, ...); returns per-seed
        means of the loss diagnostics."""
        cfg = self.cfg
        a, n, T, d = obs.shape
        b, act = n * T, action.shape[-1]
        norm = self.policy.norms.of(members)
        value = self.policy.forward(work.views, self.policy.normalize(obs.view(a, b, d), norm))[2]
        next_value = self.policy.forward(work.views, self.policy.normalize(next_obs.view(a, b, d), norm))[2]
        value, next_value = value.view(a, n, T, 1), next_value.view(a, n, T, 1)
        adv, target = generalized_advantage_estimate(
            self.gamma,
            cfg.gae_lambda,
            value,
            next_value,
            reward[..., None],
            done[..., None],
            terminated[..., None],
            time_dim=-2,
        )
        adv, target = adv.reshape(a, b), target.reshape(a, b)
        adv = torch.stack([(adv[j] - adv[j].mean()) / (adv[j].std() + 1e-8) for j in range(a)])
        # the collecting Gaussian's log-density of its own sample: the noise alone determines it
        old_log_prob = ((-0.5) * (eps * eps) - log_scale[:, None]).sum(-1).reshape(a, b)  # without -m log(2 pi)/2
        fields = (obs.reshape(a, b, d), action.reshape(a, b, act), old_log_prob, adv, target)
        stats = self._epochs(work, m, v, steps, members, norm, fields)
        for j, k in enumerate(members):
            self.policy.norms.update(k, fields[0][j])
        self.policy.norms.refresh()
        return stats

    def _epochs(
        self,
        work: Working,
        m: torch.Tensor,
        v: torch.Tensor,
        steps: list[int],
        members: list[int],
        norm: tuple[torch.Tensor, torch.Tensor],
        fields: tuple[torch.Tensor, ...],
    ) -> list[dict[str, float]]:
        """PPO's epochs over one batch (``fields``: (a, b, ...) per seed), each seed's minibatches in its own
        shuffled order; returns per-seed means of the loss diagnostics over its updates.

        With ``target_kl``, a seed stops (no update from this minibatch on, in this PPO iteration) at the first
        minibatch whose approximate KL exceeds 1.5 target_kl, as SB3's PPO; its parameters, Adam moments and
        step count then stay as they are while the other seeds go on, and its ``ppo_updates`` says how many
        minibatch updates it made."""
        cfg, a, b = self.cfg, fields[0].shape[0], fields[0].shape[1]
        gens = [self.generators[k] for k in members]
        rows = torch.arange(a)[:, None]
        mbs = cfg.minibatch_size
        totals = torch.zeros(a, len(STAT_KEYS))
        count = 0
        stopped = torch.zeros(a, dtype=torch.bool)
        updates = torch.zeros(a)
        for _ in range(cfg.epochs):
            perm = torch.stack([torch.randperm(b, generator=g) for g in gens])  # drawn even by stopped seeds
            if bool(stopped.all()):
                continue
            shuffled = [f[rows, perm] for f in fields]
            for lo in range(0, b, mbs):
                mb = Minibatch(*(f[:, lo : lo + mbs] for f in shuffled))
                out, grads = ppo_losses_and_grads(
                    self.policy, work.views, norm, mb, cfg.clip_epsilon, cfg.critic_coeff, cfg.entropy_coeff
                )
                if cfg.target_kl is not None:
                    stopped |= out["kl_approx"] > 1.5 * cfg.target_kl
                    if bool(stopped.all()):
                        break
                grad = work.gather(grads)
                if cfg.max_grad_norm is not None:
                    clip_grad_norm(grad, cfg.max_grad_norm, work.seed_of, a)
                if bool(stopped.any()):
                    self._masked_step(work, grad, m, v, steps, stopped)
                else:
                    self.adam.step(work.data, grad, m, v, steps, work.seed_of)
                totals += torch.stack([out[k] for k in STAT_KEYS], 1) * (~stopped)[:, None]
                updates += (~stopped).to(updates.dtype)
                count += 1
        if cfg.target_kl is None:
            means = (totals / max(count, 1)).tolist()
            return [dict(zip(STAT_KEYS, row, strict=True)) for row in means]
        means = (totals / updates.clamp(min=1)[:, None]).tolist()
        return [
            {**dict(zip(STAT_KEYS, row, strict=True)), "ppo_updates": int(n)}
            for row, n in zip(means, updates.tolist(), strict=True)
        ]

    def _masked_step(
        self,
        work: Working,
        grad: torch.Tensor,
        m: torch.Tensor,
        v: torch.Tensor,
        steps: list[int],
        stopped: torch.Tensor,
    ) -> None:
        """An Adam step of the seeds not ``stopped`` only: the stopped seeds' parameters, moments and step
        counts are put back (every op is elementwise, so the others' numbers are those of a plain step)."""
        keep = stopped[work.seed_of]
        saved = work.data[keep].clone(), m[keep].clone(), v[keep].clone()
        held = [steps[j] for j in range(len(steps))]
        self.adam.step(work.data, grad, m, v, steps, work.seed_of)
        work.data[keep], m[keep], v[keep] = saved
        for j in range(len(steps)):
            if stopped[j]:
                steps[j] = held[j]

    # -- checkpointing ----------------------------------------------------------------------------------------
    def member_state(self, k: int) -> dict[str, Any]:
        """Everything seed ``k``'s learner needs to continue exactly (tensors and plain data only)."""
        p = self.policy
        return {
            "seed": self.seeds[k],
            "agent": p.export_agent(k),
            "adam": {"m": p.unflatten(self.adam.m[k]), "v": p.unflatten(self.adam.v[k]), "step": self.adam.steps[k]},
            "generator": self.generators[k].get_state(),
            "envs": self.sim.rng_states(self.sim.group_rows(k).tolist()),
            "frames": self.frames[k],
            "timings": dict(self.timings[k]),
        }

    def load_member_state(self, k: int, state: dict[str, Any]) -> None:
        if int(state["seed"]) != self.seeds[k]:
            raise ValueError(f"learner state of seed {state['seed']}, not {self.seeds[k]}")
        p = self.policy
        p.import_agent(k, state["agent"])
        self.adam.m[k] = p.flatten(state["adam"]["m"])
        self.adam.v[k] = p.flatten(state["adam"]["v"])
        self.adam.steps[k] = int(state["adam"]["step"])
        self.generators[k].set_state(state["generator"])
        rows = self.sim.group_rows(k)
        if len(state["envs"]) != len(rows):
            raise ValueError(f"learner state has {len(state['envs'])} env RNGs, this trainer {len(rows)}")
        self.sim.set_rng_states(rows.tolist(), state["envs"])
        self.frames[k] = int(state["frames"])
        self.timings[k] = {key: float(val) for key, val in state["timings"].items()}

    def close(self) -> None:
        self.sim.physics.close()
