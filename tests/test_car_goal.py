"""CarGoal-v0: the car with its goal observed and drawn anew for every episode, scored on every protocol goal."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from policy_files import save_npz, valid_arrays

import barc_bench  # noqa: F401 (registers the ids)
from barc_bench.benchmark.agents import evaluate_agent
from barc_bench.spec import SpecError, goal_for_seed, load_spec, load_spec_file

GOAL = load_spec("CarGoal")["goal"]
PROTOCOL = load_spec("CarGoal")["protocol"]


def _goal_part(obs: np.ndarray) -> np.ndarray:
    return np.asarray(obs)[..., -3:]


def _features(goal) -> np.ndarray:
    return np.array([np.cos(goal[0]), np.sin(goal[0]), goal[1]])


def test_the_observation_carries_the_episode_goal():
    env = gym.make("barc_bench/CarGoal-v0")
    car = gym.make("barc_bench/Car-v0")
    assert env.observation_space.shape == (car.observation_space.shape[0] + 3,)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(_goal_part(obs), _features(info["goal"]), atol=1e-15)
    obs, _, _, _, _ = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_allclose(_goal_part(obs), _features(info["goal"]), atol=1e-15)  # constant in an episode


def test_each_episode_draws_its_goal_from_the_ranges_with_the_env_rng():
    env = gym.make("barc_bench/CarGoal-v0")
    goals = [env.reset(seed=5)[1]["goal"]] + [env.reset()[1]["goal"] for _ in range(20)]
    assert len({tuple(g) for g in goals}) == len(goals)  # a new goal each episode
    for th, v in goals:
        assert GOAL["theta_range"][0] <= th <= GOAL["theta_range"][1]
        assert GOAL["v_range"][0] <= v <= GOAL["v_range"][1]
    np.testing.assert_array_equal(env.reset(seed=5)[1]["goal"], goals[0])  # seeded: the same draw again
    # the start is drawn behind the episode's goal (the task's starts for that goal)
    obs, info = env.reset(seed=7)
    starts = env.unwrapped.task.test_starts()
    assert any(np.allclose(env.unwrapped.curriculum_state(), s) for s in starts)


def test_success_is_judged_against_the_episode_goal():
    env = gym.make("barc_bench/CarGoal-v0")
    at_goal = np.array([0.0, 0.0, 0.0, 0.5, 0.0])  # at the origin, heading 0, at 0.5 m/s
    env.reset(seed=0, options={"goal": (0.0, 0.5), "state": at_goal})
    assert env.step(np.zeros(2, dtype=np.float32))[4]["is_success"]
    env.reset(seed=0, options={"goal": (np.pi / 2, 0.5), "state": at_goal})  # the same state, another heading
    assert not env.step(np.zeros(2, dtype=np.float32))[4]["is_success"]


def test_a_bad_goal_is_refused_naming_it():
    env = gym.make("barc_bench/CarGoal-v0")
    with pytest.raises(ValueError, match=r"goal v_g=5.0 outside \[0.1, 1.0\]"):
        env.reset(options={"goal": (0.0, 5.0)})
    with pytest.raises(ValueError, match="goal must be"):
        env.reset(options={"goal": (0.0, np.nan)})
    with pytest.raises(ValueError, match=r"unknown reset options \['goals'\]; supported: \['goal', 'state'\]"):
        env.reset(options={"goals": (0.0, 0.5)})
    with pytest.raises(ValueError, match=r"supported: \['state'\]"):  # a task with one goal takes none
        gym.make("barc_bench/Car-v0").reset(options={"goal": (0.0, 0.5)})


def test_the_env_pickles_with_its_episode_goal():
    env = gym.make("barc_bench/CarGoal-v0").unwrapped
    env.reset(seed=11)
    env.step(np.array([0.3, -0.2], dtype=np.float32))
    copy = pickle.loads(pickle.dumps(env))
    assert copy.task.goal == env.task.goal
    a = np.array([0.1, 0.4], dtype=np.float32)
    np.testing.assert_array_equal(copy.step(a)[0], env.step(a)[0])


def test_make_vec_vectorizes_it_with_gymnasiums_sync_env():
    envs = gym.make_vec("barc_bench/CarGoal-v0", num_envs=3)
    assert isinstance(envs, gym.vector.SyncVectorEnv)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, 9) and len({tuple(g) for g in info["goal"]}) == 3
    np.testing.assert_allclose(_goal_part(obs), np.stack([_features(g) for g in info["goal"]]), atol=1e-15)


def test_one_agent_is_scored_on_each_protocol_seeds_goal():
    seen: list[np.ndarray] = []

    def policy(obs: np.ndarray) -> np.ndarray:
        seen.append(_goal_part(obs).copy())
        return np.zeros((len(obs), 2))

    spec = load_spec("CarGoal")
    for seed in PROTOCOL["seeds"][:2]:
        seen.clear()
        ev = evaluate_agent(policy, "barc_bench/CarGoal-v0", seed)
        goal = goal_for_seed(spec, seed)
        assert ev["goal"] == list(goal) and ev["n_test_starts"] == spec["test_starts"]["count"]
        np.testing.assert_allclose(np.concatenate(seen), np.broadcast_to(_features(goal), (sum(map(len, seen)), 3)))


def test_the_conditioned_key_must_be_a_boolean(tmp_path):
    text = (load_spec("CarGoal").path).read_text().replace("conditioned = true", 'conditioned = "yes"')
    (tmp_path / "car_goal.toml").write_text(text)
    (tmp_path / "car.toml").write_text(load_spec("Car").path.read_text())
    with pytest.raises(SpecError, match="key 'goal.conditioned' must be true or false"):
        load_spec_file(tmp_path / "car_goal.toml")


def test_one_goal_conditioned_policy_goes_on_the_board_for_every_seed(tmp_path):
    """On CarGoal one policy file stands for every seed of its method; on Car-v0 it counts for one seed."""
    from barc_bench.benchmark.agents import build_agent_record
    from barc_bench.benchmark.results import append_record, read_results
    from barc_bench.benchmark.submit import submit

    source = "https://example.org/goal-agent"
    for task, obs_dim, want in (("barc_bench/CarGoal-v0", 9, 0), ("barc_bench/Car-v0", 6, 1)):
        name = task.split("/")[1].split("-")[0]
        policy = save_npz(tmp_path / f"{name}.npz", valid_arrays(obs_dim))
        mine = tmp_path / f"mine-{name}"
        for seed in (0, 1):
            append_record(mine, build_agent_record(policy, task, seed, "goal-agent", source, frames=1000))
        board = tmp_path / f"board-{name}"
        (board / "results").mkdir(parents=True)
        lines: list[str] = []
        assert submit([mine], board, tmp_path, out=lines.append) == want, lines
        on_board = read_results(board / "results" / f"{name}.jsonl") if not want else []
        assert [r["seed"] for r in on_board] == ([] if want else [0, 1])
        if want:
            assert any("the same policy file as" in line for line in lines), lines
