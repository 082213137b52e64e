"""The protocol's deterministic policy of our own runs: an agent's weights as a float64
:class:`~barc_bench.rl.mlp_file.MlpPolicy`, the one float64 policy of the suite.

Training runs the networks in float32 through torch (MKL's and ATen's kernels, chosen by CPU). The protocol's
evaluation (``evaluate``, ``verify``, the reproduce claims) instead reads the same weights into float64 and
computes the mean action with :mod:`barc_bench.numerics` only, so a policy file gives the same actions, bit for
bit, on every x86-64 CPU: loc = centre + half * mlp(clip((obs - mean) / max(sqrt(var), 1e-8), +-clip)), tanh
hidden layers (as :class:`~barc_bench.rl.agent.Agent`'s policy head).
"""

from __future__ import annotations

import re

import numpy as np
import torch

from barc_bench.rl.agent import Agent
from barc_bench.rl.mlp_file import MlpPolicy

_LAYER = re.compile(r"head\.net\.(\d+)\.weight")


def exact_policy(state: dict[str, torch.Tensor], obs_clip: float) -> MlpPolicy:
    """``obs (B, d) -> mean actions (B, m)``, float64, from an :class:`~barc_bench.rl.agent.Agent` state dict."""

    def f64(key: str) -> np.ndarray:
        return state[key].detach().to(torch.float64).numpy().copy()

    index = sorted(int(m.group(1)) for key in state if (m := _LAYER.fullmatch(key)))
    layers = [(f64(f"head.net.{j}.weight"), f64(f"head.net.{j}.bias")) for j in index]  # (out, in), torch's
    return MlpPolicy(
        layers,
        ["tanh"] * (len(layers) - 1) + ["identity"],
        obs_mean=f64("norm.mean"),
        obs_std=np.maximum(np.sqrt(f64("norm.var")), 1e-8),
        obs_clip=float(obs_clip),
        act_shift=f64("head.act_centre"),
        act_scale=f64("head.act_half"),
    )


def of_agent(agent: Agent) -> MlpPolicy:
    """The float64 policy of an agent's current weights."""
    return exact_policy(agent.state_dict(), agent.norm.clip)
