"""Registry-wide checks: one parametrised test per registered task id (built from tasks/*.toml)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import barc_bench
from barc_bench.spec import all_specs

IDS = barc_bench.task_ids()


def test_every_spec_is_registered():
    assert sorted(IDS) == sorted(s.id for s in all_specs().values())
    for env_id in IDS:
        assert env_id in gym.registry
        assert gym.registry[env_id].max_episode_steps == barc_bench.get_spec(env_id)["time"]["horizon"]


def test_car_ids_exist():
    for name in ("Car", "CarVelocityNoise", "CarControlBias", "CarOversteer", "CarControlNoise"):
        assert f"barc_bench/{name}-v0" in IDS


def test_unknown_id_lists_valid_ids():
    with pytest.raises(KeyError) as err:
        barc_bench.make("barc_bench/Nope-v0")
    assert "barc_bench/Car-v0" in str(err.value) and "Nope" in str(err.value)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def _rollout(env_id, seed, steps=40):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        out.append(np.append(obs, [reward, term, trunc]))
        if term or trunc:
            out.append(env.reset()[0])
    env.close()
    return np.concatenate(out)


@pytest.mark.parametrize("env_id", IDS)
def test_seeded_determinism(env_id):
    a, b = _rollout(env_id, 3), _rollout(env_id, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, _rollout(env_id, 4))


@pytest.mark.parametrize("env_id", IDS)
def test_reset_to_state_round_trip(env_id):
    env = gym.make(env_id)
    start = env.unwrapped.test_starts()[0].copy()
    rng = np.random.default_rng(0)
    names = env.unwrapped.task.state_names
    for _ in range(5):
        s = start.copy()
        # perturb every component inside the task's bounds (states near the start are free)
        lo, hi = env.unwrapped.task.state_low, env.unwrapped.task.state_high
        s = np.clip(s + rng.uniform(-0.05, 0.05, len(names)) * np.minimum(hi - lo, 10.0), lo, hi)
        obs, _ = env.reset(seed=1, options={"state": s})
        np.testing.assert_allclose(env.unwrapped.curriculum_state(), s, rtol=0, atol=1e-9)
        assert env.unwrapped.curriculum_state().dtype == np.float64
        assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_contain_observations(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(100):
        assert env.observation_space.contains(obs), obs
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        assert set(info) >= {"is_success", "is_failure"}
        if term or trunc:
            obs, _ = env.reset()
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 5  # not a blank frame
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_render_depth_array(env_id):
    env = gym.make(env_id, render_mode="depth_array", width=160, height=120)
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (120, 160) and depth.dtype == np.float32
    assert np.isfinite(depth).all() and depth.min() > 0 and depth.std() > 1e-3  # a scene at varying distances
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_bad_inputs_raise(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    m = env.action_space.shape[0]
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(m + 1))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(m, np.nan))
    with pytest.raises(ValueError, match="inf"):
        env.step(np.full(m, np.inf))
    d = len(env.unwrapped.task.state_names)
    with pytest.raises(ValueError, match="shape"):
        env.reset(options={"state": np.zeros(d + 1)})
    bad = env.unwrapped.test_starts()[0].copy()
    bad[-1] = 1e6
    with pytest.raises(ValueError, match=env.unwrapped.task.state_names[-1]):
        env.reset(options={"state": bad})
    bad[-1] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        env.reset(options={"state": bad})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"stat": bad})
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_time_limit_truncates(env_id):
    env = gym.make(env_id)
    horizon = barc_bench.get_spec(env_id)["time"]["horizon"]
    # From a test start with zero action the system neither reaches the goal nor fails (the car stays at
    # rest, the quad hovers), so the episode must end by truncation after exactly `horizon` steps.
    env.reset(seed=0, options={"state": env.unwrapped.test_starts()[-1]})
    steps, term, trunc = 0, False, False
    while not (term or trunc):
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
        steps += 1
    assert (steps, term, trunc) == (horizon, False, True)
    env.close()


def test_every_kind_is_a_task_kind_and_its_task_class_has_the_task_logic_members():
    """The built-in kinds implement the TaskKind protocol, and their task classes every member of TaskLogic
    (what the simulator, the curricula and the videos ask of them); each kind's state layout is its parts'."""
    from barc_bench.kindbase import KINDS, TaskKind, TaskLogic
    from barc_bench.spec import all_specs

    members = set(TaskLogic.__annotations__) | {n for n in vars(TaskLogic) if not n.startswith("_")}
    assert {"observe", "outcome", "test_starts", "video_framing", "state_low"} <= members
    for kind in KINDS.values():
        assert isinstance(kind, TaskKind)
        spec = next(s for s in all_specs().values() if s.kind == kind.name)
        task = kind.task_class()(spec)
        missing = sorted(m for m in members if not hasattr(task, m))
        assert not missing, f"{kind.name}: {type(task).__name__} lacks {missing}"
        physics = kind.physics(spec, 2, 0)
        assert task.state_names == kind.state == physics.state_names
        assert kind.model(kind.models[0], spec).state_names == kind.state
        assert physics.curriculum_state().shape == (2, len(kind.state))
        physics.close()


@pytest.mark.parametrize("env_id", IDS)
def test_pickled_and_deep_copied_envs_go_on_bit_for_bit(env_id):
    """Pickling (and deep-copying) an env mid-episode rebuilds its MuJoCo objects and carries the physics
    state, the RNG (disturbances, resets) and the episode's step count over: the copies step, terminate
    and reset exactly as the original does."""
    import copy
    import pickle

    env = gym.make(env_id)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    for _ in range(3):
        env.step(rng.uniform(low, high) * 0.2)
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for _ in range(25):
        action = rng.uniform(low, high) * 0.2
        want = env.step(action)
        for twin in copies:
            got = twin.step(action)
            assert np.array_equal(want[0], got[0]) and want[1:4] == got[1:4]
        if want[2] or want[3]:
            first = env.reset()[0]
            assert all(np.array_equal(first, twin.reset()[0]) for twin in copies)
    for e in (env, *copies):
        e.close()


def test_the_module_prefixed_id_works_in_a_fresh_process():
    """A process that never imported barc_bench makes an env from the module-prefixed id (what subprocess
    tools need: Gymnasium 1.x has no plugin entry point), and AsyncVectorEnv's spawned workers do too."""
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, sys; assert 'barc_bench' not in sys.modules\n"
        "env = gym.make('barc_bench:barc_bench/PlanarQuad-v0'); env.reset(seed=0)\n"
        "venv = gym.vector.AsyncVectorEnv([lambda: gym.make('barc_bench:barc_bench/Car-v0')] * 2, context='spawn')\n"
        "obs, _ = venv.reset(seed=0); venv.step(venv.action_space.sample()); venv.close()\n"
        "print('ok', obs.shape)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "ok (2, 6)" in res.stdout, res.stderr[-2000:]
