"""barc_bench.numerics and the protocol's float64 policy: accurate, and built from operations whose bits do not
depend on the CPU (the cross-setting check itself is tests/test_same_numbers.py)."""

import math

import numpy as np
import torch

from barc_bench import numerics
from barc_bench.rl.agent import Agent
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.exact import of_agent


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b) / np.spacing(np.abs(b))


def test_tanh_is_within_a_few_ulp_of_the_c_library_everywhere():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [rng.uniform(-25, 25, 20000), rng.uniform(-1e-3, 1e-3, 2000), [0.0, -0.0, 1e-300, -1e-300, 19.9, 20.0, 1e6]]
    )
    want = np.array([math.tanh(v) for v in x])
    got = numerics.tanh(x)
    nz = want != 0
    assert np.array_equal(got[~nz], want[~nz])
    assert np.max(_ulps(got[nz], want[nz])) <= 4, np.max(_ulps(got[nz], want[nz]))
    assert numerics.tanh(np.array([-0.0]))[0] == 0.0 and np.signbit(numerics.tanh(np.array([-0.0]))[0])
    assert np.array_equal(numerics.tanh(-x), -got)  # odd, exactly


def test_expm1_matches_the_c_library_on_its_domain():
    y = np.linspace(-40.0, 0.0, 40001)
    want = np.array([math.expm1(v) for v in y])
    nz = want != 0
    assert np.max(_ulps(numerics.expm1_nonpositive(y)[nz], want[nz])) <= 4


def test_elementwise_library_functions_keep_shape_and_values():
    x = np.random.default_rng(1).uniform(-7, 7, (3, 5))
    for ours, fn in ((numerics.sin, math.sin), (numerics.cos, math.cos), (numerics.tan, math.tan)):
        out = ours(x)
        assert out.shape == x.shape and out.dtype == np.float64
        assert out[2, 4] == fn(x[2, 4])
    assert numerics.arctan(np.float64(0.5)) == math.atan(0.5) and np.ndim(numerics.arctan(0.5)) == 0
    assert numerics.cos(np.zeros((0, 2))).shape == (0, 2)


def test_linear_sums_input_by_input_in_order():
    rng = np.random.default_rng(2)
    x, w, b = rng.normal(size=(7, 5)), rng.normal(size=(5, 3)), rng.normal(size=3)
    want = np.empty((7, 3))
    for i in range(7):
        for j in range(3):
            acc = b[j]
            for k in range(5):
                acc = acc + x[i, k] * w[k, j]  # Python floats: IEEE double, one rounding per operation
            want[i, j] = acc
    assert np.array_equal(numerics.linear(x, w, b), want)


def test_mean_is_exactly_rounded():
    v = np.array([1e16, 1.0, -1e16, 1.0])
    assert numerics.mean(v) == 0.5 and math.isnan(numerics.mean(np.array([])))


def test_exact_policy_is_the_agents_mean_action():
    torch.manual_seed(3)
    cfg = PPOConfig(normalized_actions=True)
    agent = Agent(6, 2, cfg, action_low=np.array([-2.0, -0.5]), action_high=np.array([2.0, 0.5]))
    with torch.no_grad():
        agent.norm.update(torch.randn(500, 6) * 3 + 1)
        for p in agent.head.net.parameters():
            p.add_(torch.randn_like(p) * 0.3)  # leave the near-zero initial output layer
    obs = np.random.default_rng(4).normal(size=(64, 6)) * 8
    exact = of_agent(agent)(obs)
    with torch.no_grad():
        torch64 = agent.double().head(torch.as_tensor(obs))[0].numpy()
    assert exact.shape == (64, 2) and exact.dtype == np.float64
    np.testing.assert_allclose(exact, torch64, rtol=1e-12, atol=1e-13)
    assert np.any(np.abs(obs - agent.norm.mean.numpy()) / np.sqrt(agent.norm.var.numpy()) > cfg.obs_clip)  # clip used
