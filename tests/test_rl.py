"""TrainPolicy attributes every episode to its start; Evaluate is deterministic; PPO learns something."""

import numpy as np
import pytest

import barc_bench
from barc_bench.rl import PPOConfig, SuccessMap, Trainer, evaluate

SPEC = barc_bench.load_spec("Car")
SMALL = dict(num_envs=4, frames_per_iter=256, epochs=1, minibatch_size=64)


@pytest.fixture(scope="module")
def trainer():
    tr = Trainer(SPEC.id, PPOConfig(**SMALL), seed=0)
    yield tr
    tr.close()


@pytest.fixture
def quiet(trainer):
    """A near-deterministic policy (std e^-12, mean ~0): the episode outcomes below do not depend on noise."""
    import copy

    saved = copy.deepcopy(trainer.agent.state_dict())
    optim = copy.deepcopy(trainer.optim.state_dict())
    trainer.agent.head.log_std.data.fill_(-12.0)
    for p in trainer.agent.head.net[-1].parameters():
        p.data.zero_()
    yield trainer
    trainer.agent.load_state_dict(saved)
    trainer.optim.load_state_dict(optim)


def _goal_start(task):
    return task.goal_state()


def test_episodes_attributed_to_their_starts(quiet):
    """Starts at the goal succeed at the first step (the car rolls v_g dt < pos_tol); starts at the arena's
    edge driving out fail at the first step. Every frame ends an episode; attribution must separate them."""
    trainer = quiet
    task = trainer.env.vector_env.task
    goal = _goal_start(task)
    hw = SPEC["arena"]["half_width"]
    out = np.array([hw - 0.01, 0.0, 0.0, SPEC["dynamics"]["v_limit"], 0.0])
    starts = np.stack([goal, out, goal, out])
    smap = trainer.train_policy(starts, 2)
    assert smap.starts.shape == (4, 5)
    assert smap.total_episodes == 2 * SMALL["frames_per_iter"]
    np.testing.assert_array_equal(smap.success_rate, [1.0, 0.0, 1.0, 0.0])
    assert np.all(smap.episodes > 20)  # uniform draws: each start gets about a quarter of the episodes
    np.testing.assert_allclose(smap.returns, smap.successes * SPEC["reward"]["success"])


def test_all_goal_starts_count_every_frame(quiet):
    trainer = quiet
    goal = _goal_start(trainer.env.vector_env.task)
    smap = trainer.train_policy(goal[None], 1)
    assert smap.total_episodes == SMALL["frames_per_iter"]  # each step ends a (successful) episode
    assert smap.successes.sum() == smap.total_episodes
    np.testing.assert_allclose(smap.mean_return, SPEC["reward"]["success"])


def test_success_map_ignores_unattributed():
    smap = SuccessMap(np.zeros((3, 5)))
    smap.record(np.array([0, -1, 2, 2]), np.array([True, True, False, True]), np.array([1.0, 1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(smap.episodes, [1, 0, 2])
    assert np.isnan(smap.success_rate[1]) and smap.success_rate[2] == 0.5


def test_evaluate_deterministic_and_per_start():
    task = barc_bench.make(SPEC.id).unwrapped.task
    starts = np.stack([task.goal_state(), [2.0, 2.0, 0.0, 0.0, 0.0]])
    zero = lambda obs: np.zeros((len(obs), 2))  # noqa: E731
    r = evaluate(zero, SPEC, starts)
    np.testing.assert_array_equal(r.success, [True, False])
    assert r.lengths.tolist() == [1, SPEC["time"]["horizon"]]
    r2 = evaluate(zero, SPEC, starts, max_batch=1)
    np.testing.assert_array_equal(r.success, r2.success)


def test_ppo_update_changes_policy_and_counts_frames(trainer):
    import torch

    before = {k: v.clone() for k, v in trainer.agent.state_dict().items()}
    frames = trainer.frames
    trainer.train_policy(trainer.env.vector_env.task.test_starts()[:10], 1)
    assert trainer.frames == frames + SMALL["frames_per_iter"]
    after = trainer.agent.state_dict()
    assert all(torch.isfinite(v).all() for v in after.values())
    assert any(not np.allclose(before[k].numpy(), after[k].numpy()) for k in before if before[k].is_floating_point())
    # the observation normalizer absorbed the batch
    assert after["norm.count"] > before["norm.count"]


def test_ppo_config_validation():
    with pytest.raises(ValueError, match="multiple of num_envs"):
        PPOConfig(frames_per_iter=100, num_envs=16)
    with pytest.raises(ValueError, match="unknown PPO config keys"):
        PPOConfig.from_dict({"lr": 1e-3, "learning_rate": 1})


def test_training_actions_are_sampled_and_log_probs_match(trainer):
    """Collection must explore: two calls of the actor on the same observations give different actions,
    whose stored log-probabilities are those of the policy's Gaussian."""
    import torch

    td = trainer.env.reset()
    a, b = trainer.agent.actor(td.clone()), trainer.agent.actor(td.clone())
    assert not torch.allclose(a["action"], b["action"])
    dist = torch.distributions.Normal(a["loc"], a["scale"])
    logp = dist.log_prob(a["action"]).sum(-1)
    key = next(k for k in a.keys() if isinstance(k, str) and k.endswith("log_prob"))
    torch.testing.assert_close(a[key], logp)
    mean = trainer.agent.act_deterministic(td["observation"].numpy())
    np.testing.assert_allclose(mean, a["loc"].detach().numpy(), rtol=1e-6, atol=1e-7)
