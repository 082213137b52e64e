"""The native batched VectorEnv: make_vec, equivalence with single envs, autoreset, starts, seeding."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import barc_bench
from barc_bench.envs.vector import BarcVectorEnv, StartDistribution

CAR = "barc_bench/Car-v0"


# every registered task with the native vector env (one that fails to import or build fails its tests); a
# goal-conditioned task draws a goal per episode and is vectorized by gymnasium's SyncVectorEnv instead
TASKS = [t for t in barc_bench.task_ids() if gym.spec(t).vector_entry_point is not None]


def test_only_goal_conditioned_tasks_lack_the_native_vector_env():
    others = sorted(set(barc_bench.task_ids()) - set(TASKS))
    assert others == ["barc_bench/CarGoal-v0"]
    assert all(barc_bench.get_spec(t)["goal"]["conditioned"] for t in others)


def make_vec(task_id: str, n: int, **kwargs) -> BarcVectorEnv:
    return gym.make_vec(task_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize("task_id", TASKS)
def test_make_vec_is_native(task_id):
    env = make_vec(task_id, 3)
    assert isinstance(env, BarcVectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert env.max_episode_steps == barc_bench.get_spec(task_id)["time"]["horizon"]
    assert env.observation_space.shape == (3, *env.single_observation_space.shape)
    assert env.action_space.shape == (3, *env.single_action_space.shape)
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and obs.dtype == env.single_observation_space.dtype
    assert info["_start_index"].all() and (info["start_index"] >= 0).all()
    env.action_space.seed(0)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (3,)
    assert info["is_success"].shape == info["start_index"].shape == (3,)
    assert info["start_state"].shape == (3, len(env.task.state_names))
    env.close()


def _run_side_by_side(task_id: str, n: int, seed: int, steps: int, horizon: int, starts=None, scale=1.0):
    """Step a vector env and n single envs seeded seed + i with the same actions; compare everything."""
    vec = make_vec(task_id, n, max_episode_steps=horizon)
    singles = [gym.make(task_id, max_episode_steps=horizon) for _ in range(n)]
    options = None if starts is None else {"states": starts}
    obs, _ = vec.reset(seed=seed, options=options)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed + i, options=None if starts is None else {"state": starts[i]})
        np.testing.assert_array_equal(obs[i], o)
    rng = np.random.default_rng(seed)
    low, high = vec.single_action_space.low, vec.single_action_space.high
    finished = 0
    for _ in range(steps):
        actions = rng.uniform(low, high, size=(n, len(low))).astype(np.float32) * np.float32(scale)
        obs, rew, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert (r, te, tr, inf["is_success"]) == (rew[i], term[i], trunc[i], info["is_success"][i])
            if te or tr:
                finished += 1
                assert info["_final_obs"][i] and info["_episode"][i]
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()  # the single env's next start, drawn with the same RNG
            np.testing.assert_array_equal(obs[i], o)
    vec.close()
    return finished


@pytest.mark.parametrize("task_id", TASKS)
def test_matches_single_envs_across_autoreset(task_id):
    """Env i of the batch == a single gym.make env seeded seed + i (noise, starts, autoreset included)."""
    finished = _run_side_by_side(task_id, n=3, seed=11, steps=9, horizon=4)
    assert finished >= 3 * 2


def test_matches_single_envs_through_termination():
    """Car starts just behind the goal: success terminates early, the next start comes from the same RNG."""
    vec = make_vec(CAR, 1)
    th, vg = vec.task.goal
    near = np.array([[-0.02 * np.cos(th), -0.02 * np.sin(th), th, vg, 0.0]] * 2)
    vec.close()
    assert _run_side_by_side(CAR, n=2, seed=5, steps=3, horizon=50, starts=near, scale=0.01) >= 2


def test_same_step_autoreset_reports_finished_episode():
    vec = make_vec("barc_bench/CarControlBias-v0", 2)
    th, vg = vec.task.goal
    goal_state = [-0.02 * np.cos(th), -0.02 * np.sin(th), th, vg, 0.0]
    far = vec.test_starts()[0]
    obs, _ = vec.reset(seed=0, options={"states": [goal_state, far]})
    obs2, rew, term, trunc, info = vec.step(np.zeros((2, 2)))
    assert term.tolist() == [True, False] and not trunc.any()
    assert info["is_success"][0] and info["final_info"]["is_success"][0] and info["_final_info"].tolist() == [1, 0]
    assert info["episode"]["r"][0] == rew[0] == barc_bench.get_spec(CAR)["reward"]["success"]
    assert info["episode"]["l"][0] == 1 and info["_episode"].tolist() == [True, False]
    assert info["start_index"][0] == -1 and np.allclose(info["start_state"][0], goal_state)
    # obs[0] is the first observation of the new episode: one of the task's starts, not zeros or the goal
    new_start = vec.curriculum_state()[0]
    assert np.any(np.all(np.isclose(vec.task.default_starts(), new_start, atol=1e-9), axis=1))
    np.testing.assert_allclose(obs2[0], vec.task.observation(new_start[None])[0], atol=1e-12)
    np.testing.assert_allclose(info["final_obs"][0][:2], [0.0, 0.0], atol=0.1)
    vec.close()


def test_start_sampler_attributes_every_episode():
    vec = make_vec(CAR, 4, max_episode_steps=3)
    starts = vec.test_starts()[:5]
    version = vec.set_start_sampler(StartDistribution(starts, weights=[1, 0, 1, 1, 2]))
    obs, info = vec.reset(seed=1)
    assert (info["start_version"] == version).all()
    np.testing.assert_array_equal(info["start_state"], starts[info["start_index"]])
    seen = []
    for _ in range(9):
        _, _, term, trunc, info = vec.step(np.zeros((4, 2)))
        done = term | trunc
        if done.any():
            np.testing.assert_array_equal(info["episode"]["l"][done], 3)
            seen += info["start_index"][done].tolist()
            np.testing.assert_array_equal(info["start_state"][done], starts[info["start_index"][done]])
    assert len(seen) == 12 and 1 not in seen  # zero weight is never drawn
    # a callable sampler returning states only: start_index -1; returning (indices, states): those indices
    vec.set_start_sampler(lambda rows, rngs: starts[[0] * len(rows)])
    _, info = vec.reset()
    assert (info["start_index"] == -1).all() and np.allclose(vec.curriculum_state(), starts[0], atol=1e-9)
    vec.set_start_sampler(lambda rows, rngs: (np.full(len(rows), 3), starts[[3] * len(rows)]))
    _, info = vec.reset()
    assert (info["start_index"] == 3).all() and (info["start_version"] == version + 2).all()
    with pytest.raises(ValueError, match="outside"):
        vec.set_start_sampler(StartDistribution([[0.0, 0.0, 0.0, 9.0, 0.0]]))
    vec.close()


def test_seed_list_equals_int_seed_and_reproducible():
    a, b = make_vec("barc_bench/CarVelocityNoise-v0", 3), make_vec("barc_bench/CarVelocityNoise-v0", 3)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=[7, 8, 9])
    np.testing.assert_array_equal(oa, ob)
    act = np.ones((3, 2))
    np.testing.assert_array_equal(a.step(act)[0], b.step(act)[0])
    a.close()
    b.close()


def test_disabled_autoreset_waits_for_masked_reset():
    vec = make_vec(CAR, 2, max_episode_steps=2, autoreset_mode="Disabled")
    with pytest.raises(RuntimeError, match="need reset"):
        vec.step(np.zeros((2, 2)))
    obs, _ = vec.reset(seed=0)
    vec.step(np.zeros((2, 2)))
    obs, _, _, trunc, info = vec.step(np.zeros((2, 2)))
    assert trunc.all()
    np.testing.assert_array_equal(obs, info["final_obs"])  # nothing was reset
    with pytest.raises(RuntimeError, match="need reset"):
        vec.step(np.zeros((2, 2)))
    s = vec.test_starts()[:1]
    obs2, info = vec.reset(options={"reset_mask": np.array([True, False]), "states": s})
    assert info["_start_index"].tolist() == [True, False]
    np.testing.assert_array_equal(obs2[1], obs[1])
    with pytest.raises(RuntimeError, match=r"\[1\]"):
        vec.step(np.zeros((2, 2)))
    vec.close()


def test_rejects_bad_input():
    vec = make_vec(CAR, 2)
    with pytest.raises(ValueError, match="unknown reset options"):
        vec.reset(options={"state": [0.0] * 5})
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": [1, 0]})
    with pytest.raises(ValueError, match="'v'"):
        vec.reset(options={"states": np.array([[0.0, 0, 0, 3.0, 0]] * 2)})
    with pytest.raises(ValueError, match="rows"):
        vec.reset(options={"states": np.zeros((3, 5))})
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2)))
    vec.close()


@pytest.mark.parametrize("task_id", ["barc_bench/Car-v0", "barc_bench/PlanarQuad-v0"])
def test_memory_of_256_envs(task_id):
    """N = 256 envs use under 200 MB beyond the interpreter (measured in a fresh one; typically a few MB)."""
    script = Path(__file__).resolve().parents[1] / "bench" / "memory.py"
    cmd = [sys.executable, str(script), "--json", "--tasks", task_id, "--num-envs", "256", "--steps", "20"]
    result = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.splitlines()[-1])
    assert result["stepped_mb"] < 200
