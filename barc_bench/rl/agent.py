"""Policy and value networks: separate 2x64 tanh MLPs over running-normalized observations; Gaussian
policy with a state-independent log-std; deterministic actions are the mean."""

from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import InteractionType, TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator

from barc_bench.rl.config import PPOConfig


class RunningNorm(nn.Module):
    """Running mean / variance of observations (parallel-batch update); output clipped to +-clip."""

    count: torch.Tensor  # buffers (registered in __init__)
    mean: torch.Tensor
    var: torch.Tensor

    def __init__(self, dim: int, clip: float):
        super().__init__()
        self.clip = clip
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1]).to(torch.float64)
        n, mean, var = x.shape[0], x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var.copy_((self.var * self.count + var * n + delta**2 * self.count * n / total) / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        std = torch.sqrt(self.var).clamp_min(1e-8)
        return ((x - self.mean.to(x.dtype)) / std.to(x.dtype)).clamp(-self.clip, self.clip)


@torch.no_grad()
def normc_(weight: torch.Tensor, std: float) -> torch.Tensor:
    """ppo1's ``normc_initializer(std)`` for a Linear weight (out, in): standard normal entries, each output
    unit's incoming weight vector rescaled to norm ``std`` (in place; draws from torch's global RNG)."""
    weight.normal_()
    weight *= std / weight.square().sum(dim=1, keepdim=True).sqrt()
    return weight


def mlp(sizes: list[int], out_scale: float, init: str = "orthogonal", normc_out: float = 1.0) -> nn.Sequential:
    """tanh MLP, zero biases; ``init`` "orthogonal" (gain sqrt(2), last layer ``out_scale``) or "normc" (norm
    1 per unit, last layer ``normc_out``)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        last = i == len(sizes) - 2
        if init == "normc":
            normc_(lin.weight, normc_out if last else 1.0)
        else:
            nn.init.orthogonal_(lin.weight, out_scale if last else np.sqrt(2))
        nn.init.zeros_(lin.bias)
        layers += [lin] if last else [lin, nn.Tanh()]
    return nn.Sequential(*layers)


class GaussianHead(nn.Module):
    """obs -> (loc, scale): MLP mean, scale = exp(log_std) independent of the state.

    With ``normalized_actions`` the Gaussian lives in units of the action box: loc = centre + half * mlp,
    scale = half * exp(log_std) (``act_centre``, ``act_half`` buffers from the action space), so std 1 means one
    half-width for every action component whatever its physical bound."""

    act_centre: torch.Tensor  # buffers (registered in __init__)
    act_half: torch.Tensor

    def __init__(self, norm: RunningNorm, obs_dim: int, act_dim: int, cfg: PPOConfig):
        super().__init__()
        self.norm = norm
        self.net = mlp([obs_dim, *cfg.hidden, act_dim], out_scale=0.01, init=cfg.init, normc_out=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(cfg.init_log_std)))
        self.register_buffer("act_centre", torch.zeros(act_dim))
        self.register_buffer("act_half", torch.ones(act_dim))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc: torch.Tensor = self.act_centre + self.act_half * self.net(self.norm(obs))
        return loc, (self.act_half * self.log_std.exp()).expand_as(loc)


class ValueNet(nn.Module):
    def __init__(self, norm: RunningNorm, obs_dim: int, cfg: PPOConfig):
        super().__init__()
        self.norm = norm
        init = cfg.init if cfg.critic_init is None else cfg.critic_init
        self.net = mlp([obs_dim, *cfg.hidden, 1], out_scale=1.0, init=init, normc_out=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        value: torch.Tensor = self.net(self.norm(obs))
        return value


class Agent(nn.Module):
    """The learner's networks; ``state_dict`` holds everything (tensors only) to restore it."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        cfg: PPOConfig,
        action_low: np.ndarray | None = None,
        action_high: np.ndarray | None = None,
    ):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.norm = RunningNorm(obs_dim, cfg.obs_clip)
        self.head = GaussianHead(self.norm, obs_dim, act_dim, cfg)
        if cfg.normalized_actions and action_low is not None:
            low, high = (torch.as_tensor(np.asarray(b, dtype=np.float32)) for b in (action_low, action_high))
            self.head.act_centre.copy_((high + low) / 2)
            self.head.act_half.copy_((high - low) / 2)
        self.value_net = ValueNet(self.norm, obs_dim, cfg)
        self.actor = ProbabilisticActor(
            TensorDictModule(self.head, in_keys=["observation"], out_keys=["loc", "scale"]),
            in_keys=["loc", "scale"],
            distribution_class=IndependentNormal,
            return_log_prob=True,
            # TorchRL's default is the distribution's mean: training must sample (evaluation uses the mean
            # explicitly through act_deterministic)
            default_interaction_type=InteractionType.RANDOM,
        )
        self.critic = ValueOperator(self.value_net, in_keys=["observation"])

    @torch.no_grad()
    def act_deterministic(self, obs: np.ndarray) -> np.ndarray:
        """Mean action for a batch of observations (numpy in and out)."""
        loc, _ = self.head(torch.as_tensor(obs, dtype=torch.float32))
        mean: np.ndarray = loc.numpy().astype(np.float64)
        return mean


def initial_agent(obs_dim: int, act_dim: int, cfg: PPOConfig, seed: int) -> Agent:
    """Seed ``seed``'s initial networks: ``Agent`` built after ``torch.manual_seed(seed)``, leaving torch's global
    RNG state as it was (a run's seeds start from these; ``StackedPolicy.init_seed``)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return Agent(obs_dim, act_dim, cfg)
