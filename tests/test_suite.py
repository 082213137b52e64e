"""The dm_control suite interface: dm_env's conformance checks on every task, and the same seed, start and
actions give the same observations, rewards and episode ends as the Gymnasium env."""

import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

import barc_bench
from barc_bench.envs import suite


def _conformance(domain, task):
    class Conformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
        def make_object_under_test(self):
            return suite.load(domain, task, task_kwargs={"random": 0})

    Conformance.__name__ = Conformance.__qualname__ = f"TestConformance_{domain}_{task}"
    return Conformance


for _domain, _task in suite.ALL_TASKS:
    globals()[f"TestConformance_{_domain}_{_task}"] = _conformance(_domain, _task)


@pytest.mark.parametrize("domain, task", suite.ALL_TASKS)
def test_same_as_the_gymnasium_env(domain, task):
    env = suite.load(domain, task, task_kwargs={"random": 7})
    spec = env.task.spec_data
    genv = barc_bench.make(spec.id)
    rng = np.random.default_rng(1)
    for episode in range(2):
        start = genv.unwrapped.task.test_starts()[episode % len(genv.unwrapped.task.test_starts())]
        env.task.set_start(start)
        ts = env.reset()
        gobs, _ = genv.reset(seed=7 if episode == 0 else None, options={"state": start})
        np.testing.assert_array_equal(np.concatenate(list(ts.observation.values())), gobs)
        for _ in range(spec["time"]["horizon"] + 1):
            a = rng.uniform(genv.action_space.low, genv.action_space.high)
            ts, (gobs, r, term, trunc, _) = env.step(a), genv.step(a)
            np.testing.assert_array_equal(np.concatenate(list(ts.observation.values())), gobs)
            assert ts.reward == r
            assert ts.last() == (term or trunc)
            if ts.last():
                assert (ts.discount == 0.0) == term
                break
        assert ts.last()


def test_default_starts_use_the_seeded_generator_like_gymnasium():
    env = suite.load("car", "nominal", task_kwargs={"random": 3})
    genv = barc_bench.make("barc_bench/Car-v0")
    gobs, _ = genv.reset(seed=3)
    np.testing.assert_array_equal(np.concatenate(list(env.reset().observation.values())), gobs)


def test_tasks_benchmarking_and_errors():
    assert ("car", "nominal") in suite.ALL_TASKS and ("planar_quad", "dense") in suite.ALL_TASKS
    tagged = {
        (s.kind, s["task"]["suite_task"])
        for s in barc_bench.spec.all_specs().values()
        if "benchmark" in s["task"]["tags"]
    }
    assert set(suite.BENCHMARKING) == tagged
    with pytest.raises(ValueError, match="unknown barc-bench suite task"):
        suite.load("car", "nope")
    env = suite.load("planar_quad", "nominal")
    with pytest.raises(ValueError, match="not free"):
        env.task.set_start([1.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # inside an obstacle
    spec = env.action_spec()
    assert spec.shape == (2,) and np.all(spec.minimum == -1) and np.all(spec.maximum == 1)
    assert list(env.observation_spec()) == ["position_velocity", "attitude", "angular_velocity", "ranges"]


@pytest.mark.parametrize("domain, task", [("car", "nominal"), ("car", "control_bias"), ("planar_quad", "nominal")])
def test_shimmy_reset_seeds_the_task_through_task_random(domain, task):
    """Shimmy's DmControlCompatibilityV0 seeds by replacing ``task.random``: two wrapped envs reset with one
    seed step identically, and another seed gives another start."""
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    from barc_bench.envs import suite

    envs = [DmControlCompatibilityV0(suite.load(domain, task)) for _ in range(2)]
    first = [env.reset(seed=7)[0] for env in envs]
    _same(first[0], first[1])
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(envs[0].action_space.low, envs[0].action_space.high) * 0.2
        a, b = (env.step(action) for env in envs)
        _same(a[0], b[0])
        assert a[1:4] == b[1:4]
    if domain == "car":  # the car draws its start: another seed, another start
        other = envs[0].reset(seed=8)[0]
        assert any(not np.array_equal(other[k], first[0][k]) for k in other)
    for env in envs:
        env.close()


def _same(x, y):
    assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
