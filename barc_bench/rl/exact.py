"""The protocol's deterministic policy in float64 with a fixed order of operations.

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

from barc_bench import numerics
from barc_bench.rl.agent import Agent

_LAYER = re.compile(r"head\.net\.(\d+)\.weight")


class ExactPolicy:
    """``obs (B, d) -> mean actions (B, m)``, float64, from an :class:`~barc_bench.rl.agent.Agent` state dict."""

    def __init__(self, state: dict[str, torch.Tensor], obs_clip: float):
        def f64(key: str) -> np.ndarray:
            return state[key].detach().to(torch.float64).numpy().copy()

        self.shift = f64("norm.mean")
        self.scale = np.maximum(np.sqrt(f64("norm.var")), 1e-8)
        self.clip = float(obs_clip)
        index = sorted(int(m.group(1)) for key in state if (m := _LAYER.fullmatch(key)))
        # (in, out) weights: row i multiplies input i
        self.layers = [(f64(f"head.net.{j}.weight").T.copy(), f64(f"head.net.{j}.bias")) for j in index]
        self.centre = f64("head.act_centre")
        self.half = f64("head.act_half")

    @classmethod
    def of_agent(cls, agent: Agent) -> ExactPolicy:
        return cls(agent.state_dict(), agent.norm.clip)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        h = np.clip((np.asarray(obs, dtype=np.float64) - self.shift) / self.scale, -self.clip, self.clip)
        for i, (weight, bias) in enumerate(self.layers):
            h = numerics.linear(h, weight, bias)
            if i < len(self.layers) - 1:
                h = numerics.tanh(h)
        return self.centre + self.half * h
