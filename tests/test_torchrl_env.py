"""The TorchRL env over the batched simulator: specs, TorchRL-style autoreset, equivalence, trainer hooks."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

import barc_bench
from barc_bench.envs import make_torchrl_env
from barc_bench.envs.vector import StartDistribution

CAR = "barc_bench/Car-v0"


TASKS = barc_bench.task_ids()  # every registered task: one that fails to import or build fails its tests


@pytest.mark.parametrize("task_id", TASKS)
def test_specs_pass_check_env_specs(task_id):
    env = make_torchrl_env(task_id, num_envs=3, seed=0)
    assert env.batch_size == torch.Size([3])
    check_env_specs(env)
    td = env.reset()
    assert td["observation"].dtype == torch.float32 and td["done"].shape == (3, 1)
    env.close()


def test_import_barc_bench_does_not_import_torch():
    code = "import sys, barc_bench.envs as e; assert 'torch' not in sys.modules; assert callable(e.make_torchrl_env)"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_rollout_autoresets_torchrl_style():
    env = make_torchrl_env(CAR, num_envs=2, seed=3, max_episode_steps=3)
    td = env.rollout(7, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    assert done[:, 2].all() and done[:, 5].all() and done.sum() == 4
    assert td["next", "truncated"].squeeze(-1)[:, 2].all() and not td["next", "terminated"].any()
    starts = torch.as_tensor(env.vector_env.task.default_starts())
    # the step after a done starts a new episode: new start index, first observation of that start
    idx = td["start_index"].squeeze(-1)
    assert (td["next", "start_index"].squeeze(-1)[:, 2] == idx[:, 2]).all()
    for i in range(2):
        first = env.vector_env.task.observation(starts[idx[i, 3]].numpy()[None])[0]
        np.testing.assert_allclose(td["observation"][i, 3].numpy(), first.astype(np.float32))
        assert torch.equal(td["start_state"][i, 3], starts[idx[i, 3]])
    env.close()


EQUIV = [CAR, "barc_bench/CarControlBias-v0", "barc_bench/CarVelocityNoise-v0", "barc_bench/PlanarQuad-v0"]


@pytest.mark.parametrize("task_id", EQUIV)
def test_matches_single_envs(task_id):
    """Env i == a single gym.make env seeded seed + i, across TorchRL's partial resets."""
    n, seed, horizon = 3, 21, 4
    env = make_torchrl_env(task_id, num_envs=n, seed=seed, max_episode_steps=horizon)
    singles = [gym.make(task_id, max_episode_steps=horizon) for _ in range(n)]
    obs = [s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]
    td = env.reset()
    rng = np.random.default_rng(0)
    space = env.vector_env.single_action_space
    for _ in range(9):
        np.testing.assert_array_equal(td["observation"].numpy(), np.float32(obs))
        a = rng.uniform(space.low, space.high, size=(n, len(space.low))).astype(np.float32)
        td["action"] = torch.from_numpy(a)
        out, td = env.step_and_maybe_reset(td)
        for i, s in enumerate(singles):
            o, r, te, tr, info = s.step(a[i])
            nxt = out["next"][i]
            np.testing.assert_array_equal(nxt["observation"].numpy(), np.float32(o))
            assert (nxt["reward"].item(), nxt["terminated"].item(), nxt["truncated"].item()) == (np.float32(r), te, tr)
            assert nxt["is_success"].item() == info["is_success"]
            obs[i] = s.reset()[0] if te or tr else o
    env.close()


def test_partial_reset_mask_and_sampler_hook():
    env = make_torchrl_env(CAR, num_envs=3, seed=0)
    starts = env.vector_env.test_starts()[:4]
    version = env.set_start_sampler(StartDistribution(starts))
    td = env.reset()
    assert (td["start_version"] == version).all()
    assert torch.equal(td["start_state"], torch.as_tensor(starts)[td["start_index"].squeeze(-1)])
    before = td["observation"].clone()
    env.step(td.set("action", torch.zeros(3, 2)))
    moved = env.vector_env.curriculum_state()
    mask = torch.tensor([[False], [True], [False]])
    td2 = env.reset(TensorDict({"_reset": mask}, batch_size=[3]))
    # the un-reset rows keep their state; the reset row is back at a start of the sampler
    np.testing.assert_array_equal(env.vector_env.curriculum_state()[[0, 2]], moved[[0, 2]])
    j = td2["start_index"][1].item()
    np.testing.assert_allclose(env.vector_env.curriculum_state()[1], starts[j], atol=1e-12)
    assert not torch.equal(before[0], torch.zeros_like(before[0]))
    env.reset_to(starts[[0, 1, 2]])
    np.testing.assert_allclose(env.vector_env.curriculum_state(), starts[:3], atol=1e-12)
    env.close()


def test_collector_with_policy():
    env = make_torchrl_env(CAR, num_envs=4, seed=1, max_episode_steps=5)
    obs_dim = env.observation_spec["observation"].shape[-1]
    net = torch.nn.Sequential(torch.nn.Linear(obs_dim, 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))
    policy = TensorDictModule(net, in_keys=["observation"], out_keys=["action"])
    collector = Collector(env, policy, frames_per_batch=40, total_frames=40, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    assert batch.batch_size == torch.Size([4, 10])
    assert batch["next", "done"].sum() == 8  # every 5th step of each env, no fake steps in between
    assert (batch["next", "start_index"] >= 0).all()
    collector.shutdown()
    env.close()
