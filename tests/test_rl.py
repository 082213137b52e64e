"""TrainPolicy attributes every episode to its start; Evaluate is deterministic; PPO learns."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

import barc_bench
from barc_bench.kinds.car.disturbances import VelocityNoise
from barc_bench.rl import PopulationTrainer, PPOConfig, SuccessMap, evaluate, rollouts
from barc_bench.spec import goal_for_seed

SPEC = barc_bench.load_spec("Car")
SMALL = dict(num_envs=4, frames_per_iter=256, epochs=1, minibatch_size=64)


def _trainer(seeds=(0,), **cfg):
    return PopulationTrainer(
        SPEC, PPOConfig(**{**SMALL, **cfg}), list(seeds), [goal_for_seed(SPEC, s) for s in seeds], nthread=0
    )


@pytest.fixture(scope="module")
def trainer():
    tr = _trainer()
    yield tr
    tr.close()


@pytest.fixture
def quiet(trainer):
    """A near-deterministic policy (std e^-12, mean 0): the episode outcomes below do not depend on noise."""
    policy = trainer.policy
    saved = policy.flat.clone(), policy.export_agent(0)
    state = policy.export_agent(0)
    state["head.log_std"] = torch.full_like(state["head.log_std"], -12.0)
    state["head.net.4.weight"].zero_()
    state["head.net.4.bias"].zero_()
    policy.import_agent(0, state)
    yield trainer
    policy.flat.copy_(saved[0])
    policy.import_agent(0, saved[1])


def test_episodes_attributed_to_their_starts(quiet):
    """Starts at the goal succeed at the first step (the car rolls v_g dt < pos_tol); starts at the arena's
    edge driving out fail at the first step. Every frame ends an episode; attribution must separate them."""
    trainer = quiet
    goal = trainer.tasks[0].goal_state()
    hw = SPEC["arena"]["half_width"]
    out = np.array([hw - 0.01, 0.0, 0.0, SPEC["dynamics"]["v_limit"], 0.0])
    starts = np.stack([goal, out, goal, out])
    (smap,) = trainer.train_policy([0], [starts], 2)
    assert smap.starts.shape == (4, 5)
    assert smap.total_episodes == 2 * SMALL["frames_per_iter"]
    np.testing.assert_array_equal(smap.success_rate, [1.0, 0.0, 1.0, 0.0])
    assert np.all(smap.episodes > 20)  # uniform draws: each start gets about a quarter of the episodes
    np.testing.assert_allclose(smap.returns, smap.successes * SPEC["reward"]["success"])


def test_all_goal_starts_count_every_frame(quiet):
    trainer = quiet
    goal = trainer.tasks[0].goal_state()
    (smap,) = trainer.train_policy([0], [goal[None]], 1)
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
    r2 = evaluate(zero, SPEC, starts[::-1])
    np.testing.assert_array_equal(r.success, r2.success[::-1])


def test_distinct_starts_compare_bytes_in_order_of_first_appearance():
    s = np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, -0.0], [2.0, 0.0]])
    first, of = rollouts.distinct_starts(s)
    assert first.tolist() == [0, 1, 3] and of.tolist() == [0, 1, 0, 2, 1]  # -0.0 is another start


def _sim_sizes(monkeypatch) -> list[int]:
    """The number of environments of every simulator the evaluation builds from now on."""
    sizes = []

    class Counting(rollouts.TaskSimulator):
        def __init__(self, spec, num_envs, *args, **kwargs):
            sizes.append(num_envs)
            super().__init__(spec, num_envs, *args, **kwargs)

    monkeypatch.setattr(rollouts, "TaskSimulator", Counting)
    return sizes


@pytest.mark.parametrize("task", ["Car", "PlanarQuad", "CarVelocityNoise"])
def test_evaluation_simulates_identical_starts_once_with_the_same_results(task, monkeypatch):
    """Starts drawn with replacement (as rho replays old starts): Evaluate gives the bits of the evaluation
    that stepped every start, for two seeds' policies stacked; a noise-free task simulates each distinct start
    of a seed once, a noisy one every start (the same start then has other noise, so another episode)."""
    from every_row_rollouts import every_row_evaluate_population  # tests/ (this file also runs by run_path)

    spec = barc_bench.load_spec(task)
    tr = PopulationTrainer(spec, PPOConfig(**SMALL), [0, 1], [goal_for_seed(spec, s) for s in (0, 1)], nthread=0)
    tr.train_policy([0, 1], [t.default_starts() for t in tr.tasks], 1)  # a policy that is not its initialization
    rng = np.random.default_rng(5)
    items = []
    for j, t in enumerate(tr.tasks):
        pool = np.concatenate([t.test_starts()[:12], t.goal_state()[None]])
        items.append((j, pool[rng.integers(len(pool), size=30)], goal_for_seed(spec, j), j))
    sizes = _sim_sizes(monkeypatch)
    got = rollouts.evaluate_population(tr.policy, spec, items)
    want = every_row_evaluate_population(tr.policy, spec, items)
    tr.close()
    for a, b in zip(got, want, strict=True):
        for field in ("success", "returns", "lengths", "final_states"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
    distinct = sum(len(rollouts.distinct_starts(s)[0]) for _, s, _, _ in items)
    noisy = spec["disturbance"]["kind"] != "none"
    assert sizes[0] == 60 if noisy else sizes[0] == distinct < 60
    if noisy:  # the duplicates of a start had episodes of their own
        first, of = rollouts.distinct_starts(items[0][1])
        dup = next(i for i in range(30) if first[of[i]] != i)
        assert not np.array_equal(got[0].final_states[dup], got[0].final_states[first[of[dup]]])


def test_a_disturbance_that_draws_noise_must_say_so(monkeypatch):
    monkeypatch.setattr(VelocityNoise, "draws_noise", False)
    spec = barc_bench.load_spec("CarVelocityNoise")
    starts = np.repeat(barc_bench.make(spec.id).unwrapped.task.test_starts()[:2], 2, axis=0)
    with pytest.raises(RuntimeError, match="drew noise but says draws_noise = False"):
        evaluate(lambda obs: np.zeros((len(obs), 2)), spec, starts)


def test_update_counts_frames_and_absorbs_observations(trainer):
    frames = trainer.frames[0]
    count = trainer.policy.norms.count[0].item()
    steps = trainer.adam.steps[0]
    trainer.train_policy([0], [trainer.tasks[0].test_starts()[:10]], 1)
    assert trainer.frames[0] == frames + SMALL["frames_per_iter"]
    assert torch.isfinite(trainer.policy.flat).all()
    assert trainer.policy.norms.count[0].item() == count + SMALL["frames_per_iter"]
    assert trainer.adam.steps[0] == steps + SMALL["epochs"] * SMALL["frames_per_iter"] // SMALL["minibatch_size"]


def test_ppo_config_validation():
    with pytest.raises(ValueError, match="multiple of num_envs"):
        PPOConfig(frames_per_iter=100, num_envs=16)
    with pytest.raises(ValueError, match="unknown PPO config keys"):
        PPOConfig.from_dict({"lr": 1e-3, "learning_rate": 1})


def test_training_actions_are_sampled_from_the_policy_gaussian():
    """Collection must explore: with the policy's mean pinned at 0 and std e^log_std, the stored training
    actions are N(0, std^2) samples (checked through the normalized second moment of a TrainPolicy batch)."""
    tr = _trainer(epochs=1)
    seen = []
    original = tr._update

    def spy(work, m, v, steps, members, obs, next_obs, action, *rest):
        seen.append(action.clone())
        return original(work, m, v, steps, members, obs, next_obs, action, *rest)

    tr._update = spy
    state = tr.policy.export_agent(0)
    state["head.net.4.weight"].zero_()
    state["head.net.4.bias"].zero_()
    state["head.log_std"] = torch.tensor([np.log(0.3), np.log(0.05)], dtype=torch.float32)
    tr.policy.import_agent(0, state)
    tr.train_policy([0], [tr.tasks[0].test_starts()], 1)
    a = seen[0].reshape(-1, 2).numpy()
    np.testing.assert_allclose(a.std(0), [0.3, 0.05], rtol=0.15)
    assert np.all(np.abs(a.mean(0)) < 0.1 * np.array([0.3, 0.05])), a.mean(0)
    tr.close()


LEARNING_SEEDS = (1, 2)  # see the docstring: measured under every emulated CPU setting


def _learn_easy_starts() -> tuple[list[float], list[float]]:
    """(success before, after) 10 PPO iterations from the easy start set, for each of LEARNING_SEEDS."""
    tr = _trainer(seeds=LEARNING_SEEDS, num_envs=16, frames_per_iter=2048, epochs=10)
    starts_of = []
    for task in tr.tasks:
        th, vg = task.goal
        d = vg**2 / (2 * 0.5) + np.linspace(0.0, 0.5, 20)
        starts_of.append(np.stack([-d * np.cos(th), -d * np.sin(th), np.full(20, th), np.zeros(20), np.zeros(20)], 1))

    def success(j):
        def act(o):
            return tr.policy.act_deterministic([j], torch.as_tensor(o, dtype=torch.float32)[None])[0].numpy()

        return evaluate(act, SPEC, starts_of[j], goal=tr.tasks[j].goal).success_rate

    before = [success(j) for j in range(len(LEARNING_SEEDS))]
    tr.train_policy(list(range(len(LEARNING_SEEDS))), starts_of, 10)
    after = [success(j) for j in range(len(LEARNING_SEEDS))]
    tr.close()
    return before, after


def test_ppo_learns_an_easy_start_set():
    """From rest on the goal's line, a little more than the distance needed to reach v_g at 0.5 m/s^2 behind
    the goal, the initial policy (mean ~0) stays put; PPO with the released hyperparameters must then reach
    the goal from most of these starts within 10 iterations.

    With default kernels, which seeds learn this within 10 iterations depends on the CPU's float32 kernels.
    Measured success after 10 iterations, natively (AVX2, AMD EPYC) for seeds 0-7: 0.65, 1.0, 1.0, 0.3, 0.0,
    1.0, 0.4, 0.0; with ATEN_CPU_CAPABILITY=default, seeds 0-2: 0.85, 1.0, 1.0; with ATen, MKL (COMPATIBLE)
    and NumPy all at their lowest, seeds 0-3: 0.5, 1.0, 1.0, 0.75. So the training runs in a process with the
    portable settings (barc_bench.experiment.portable): the same numbers on every x86-64 CPU with AVX2 and
    FMA. Seeds 1 and 2 reached 1.0 under all three settings; the test trains them as a population (each
    seed's numbers are those it has alone) and asks the best to reach 0.8 and both to reach 0.5."""
    from barc_bench.experiment import portable

    code = "import json, runpy, sys; print(json.dumps(runpy.run_path(sys.argv[1])['_learn_easy_starts']()))"
    res = subprocess.run(
        [sys.executable, "-c", code, __file__], env=portable.pinned_env(), capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr[-3000:]
    before, after = json.loads(res.stdout.strip().splitlines()[-1])
    assert before == [0.0, 0.0] and max(after) >= 0.8 and min(after) >= 0.5, (before, after)
