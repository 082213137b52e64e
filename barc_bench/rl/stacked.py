"""The networks of K independent seeds stacked on a leading seed axis (the population learner's parameters).

Each seed has :class:`~barc_bench.rl.agent.Agent`'s networks: a policy MLP with a state-independent
log-std, and a value MLP of the same hidden sizes. Layer i of both is one *slot* of shape (2, in, out)
(index 0 the policy's, 1 the value's), so one ``baddbmm`` over a batch of 2K matrices evaluates all K
policies and all K critics. The last layer has ``max(act_dim, 2)`` outputs: the policy uses the first
``act_dim``, the critic the first (a single output column would take a BLAS path whose results depend on
the batch count).

Two layouts of the same numbers:

- ``StackedPolicy.flat`` ``(K, size)``: one row per seed (checkpoints, policy files, export);
- :class:`Working`: the rows of the seeds being trained, packed slot by slot into one contiguous vector,
  so every slot is a contiguous ``(K', *shape)`` view (free reshape to the 2K' batch) and one elementwise
  optimizer step updates everything.

Nothing couples two seeds, and seed k's numbers do not depend on K (on one thread): every op is a per-slice
batched matmul, an elementwise op whose per-seed block is a multiple of the SIMD loop stride where it is
transcendental (tanh on 64-wide hidden layers, exp on minibatches of 64 rows), or a reduction over one
seed's rows. ``tests/test_population.py`` checks it.

One definition of the networks: :class:`~barc_bench.rl.agent.Agent` defines the layer sizes (``PPOConfig.hidden``)
and the initialization (:meth:`StackedPolicy.init_seed` builds an Agent and imports its weights); :func:`mlp` is
the one forward pass of the stacked form, which PPO's loss reuses (``keep=``) for its hand-written backward pass
(:func:`barc_bench.rl.ppo.mlp_backward`). ``tests/test_population.py`` pins the forms equal: the stacked
forward against the Agent's, and the loss and its gradients against TorchRL's ``ClipPPOLoss`` with autograd.

Shapes: observations ``(K, B, obs_dim)`` float32; actions ``(K, B, act_dim)``; values ``(K, B)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from barc_bench.rl.agent import Agent, initial_agent
from barc_bench.rl.config import PPOConfig


@dataclass(frozen=True)
class Slot:
    """One parameter of one seed: ``row[offset:offset + numel].view(shape)``. Pair slots (shape (2, ...))
    hold the policy's layer at index 0 and the critic's at 1; ``keys`` name them in :class:`Agent`'s state
    dict (Linear weights there are (out, in): transposed), ``cols`` how many output columns each uses."""

    name: str
    shape: tuple[int, ...]
    offset: int
    keys: tuple[str, ...]
    cols: tuple[int, ...] = ()

    @property
    def numel(self) -> int:
        return math.prod(self.shape)


class Layout:
    """Where each parameter of one seed sits in its row of ``StackedPolicy.flat``."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self.out = max(act_dim, 2)
        dims = [obs_dim, *hidden, self.out]
        self.layers = len(dims) - 1
        slots, offset = [], 0
        for i in range(self.layers):
            last = i == self.layers - 1
            cols = (act_dim, 1) if last else (dims[i + 1], dims[i + 1])
            keys_w = (f"head.net.{2 * i}.weight", f"value_net.net.{2 * i}.weight")
            keys_b = (f"head.net.{2 * i}.bias", f"value_net.net.{2 * i}.bias")
            pair = ((f"w{i}", (2, dims[i], dims[i + 1]), keys_w), (f"b{i}", (2, 1, dims[i + 1]), keys_b))
            for name, shape, keys in pair:
                slots.append(Slot(name, shape, offset, keys, cols))
                offset += math.prod(shape)
        slots.append(Slot("log_std", (1, act_dim), offset, ("head.log_std",)))
        offset += act_dim
        self.slots = slots
        self.size = offset


def row_views(flat: torch.Tensor, layout: Layout) -> dict[str, torch.Tensor]:
    """The parameters of every row of ``flat`` (K, size) as (K, *shape) views."""
    k = flat.shape[0]
    return {s.name: flat[:, s.offset : s.offset + s.numel].view(k, *s.shape) for s in layout.slots}


def mlp(
    p: dict[str, torch.Tensor], layers: int, x: torch.Tensor, keep: list[torch.Tensor] | None = None
) -> torch.Tensor:
    """Policy and critic MLPs of K seeds at once: x (K, B, in) -> (K, 2, B, out). The one forward pass of the
    stacked networks: ``keep``, when given, receives every layer's input (2K, B, in_i) and finally the output
    (2K, B, out), for the hand-written backward pass of :mod:`barc_bench.rl.ppo`."""
    k, b = x.shape[:2]
    h = x[:, None].expand(k, 2, b, x.shape[2]).reshape(2 * k, b, x.shape[2])
    for i in range(layers):
        if keep is not None:
            keep.append(h)
        w, bias = p[f"w{i}"], p[f"b{i}"]
        h = torch.baddbmm(bias.reshape(2 * k, 1, -1), h, w.reshape(2 * k, *w.shape[2:]))
        if i < layers - 1:
            h = torch.tanh(h)
    if keep is not None:
        keep.append(h)
    return h.view(k, 2, b, -1)


def normalize(x: torch.Tensor, norm: tuple[torch.Tensor, torch.Tensor], clip: float) -> torch.Tensor:
    """(x - shift) / scale clipped to +-clip; ``norm`` from :meth:`RunningNorms.of`."""
    return ((x - norm[0]) / norm[1]).clamp(-clip, clip)


class RunningNorms:
    """K independent running means / variances of observations (float64), as :class:`~barc_bench.rl.agent.
    RunningNorm` per seed: parallel-batch update, output clipped to +-clip."""

    def __init__(self, k: int, dim: int, clip: float):
        self.clip = clip
        self.count = torch.full((k,), 1e-4, dtype=torch.float64)
        self.mean = torch.zeros(k, dim, dtype=torch.float64)
        self.var = torch.ones(k, dim, dtype=torch.float64)
        self.refresh()

    def refresh(self) -> None:
        """Recompute the (K, 1, d) shift and scale that :meth:`of` hands out (in torch's default dtype, float32
        unless a caller chose otherwise)."""
        dtype = torch.get_default_dtype()
        self._shift = self.mean.to(dtype)[:, None, :]
        self._scale = torch.sqrt(self.var).clamp_min(1e-8).to(dtype)[:, None, :]

    def of(self, rows: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
        """(shift, scale) (K', 1, d) of seeds ``rows`` for :func:`normalize`."""
        return self._shift[rows], self._scale[rows]

    @torch.no_grad()
    def update(self, k: int, x: torch.Tensor) -> None:
        """Seed ``k``'s norm absorbs a batch x (..., d) (call :meth:`refresh` after the updates)."""
        x = x.reshape(-1, x.shape[-1]).to(torch.float64)
        n, mean, var = x.shape[0], x.mean(0), x.var(0, unbiased=False)
        total = self.count[k] + n
        delta = mean - self.mean[k]
        self.mean[k] += delta * n / total
        self.var[k] = (self.var[k] * self.count[k] + var * n + delta**2 * self.count[k] * n / total) / total
        self.count[k] = total


class Working:
    """Rows of the seeds being trained, packed slot-major into one contiguous vector ``data``.

    ``views[name]`` is a contiguous (K', *shape) view; :meth:`gather` packs per-slot gradients like ``data``;
    ``seed_of`` gives each element its row (0..K'-1), for per-seed optimizer scalars."""

    def __init__(self, rows: torch.Tensor, layout: Layout):
        self.layout, self.k = layout, rows.shape[0]
        self.data = self.pack(rows)
        self.views: dict[str, torch.Tensor] = {}
        start = 0
        for s in layout.slots:
            self.views[s.name] = self.data[start : start + self.k * s.numel].view(self.k, *s.shape)
            start += self.k * s.numel
        self.seed_of = torch.cat([torch.arange(self.k).repeat_interleave(s.numel) for s in layout.slots])

    def pack(self, rows: torch.Tensor) -> torch.Tensor:
        """(K', size) rows -> slot-major vector (e.g. Adam moments laid out like ``data``)."""
        return torch.cat([rows[:, s.offset : s.offset + s.numel].reshape(-1) for s in self.layout.slots])

    def unpack(self, vec: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`pack`."""
        rows = torch.empty(self.k, self.layout.size)
        start = 0
        for s in self.layout.slots:
            rows[:, s.offset : s.offset + s.numel] = vec[start : start + self.k * s.numel].view(self.k, s.numel)
            start += self.k * s.numel
        return rows

    def gather(self, grads: tuple[torch.Tensor, ...]) -> torch.Tensor:
        """Per-slot gradients (in slot order, (K', *shape) each) as one vector laid out like ``data``."""
        return torch.cat([g.reshape(-1) for g in grads])


class StackedPolicy:
    """K seeds' policy and value networks: parameters ``flat`` (K, size), observation norms, action scaling.

    The Gaussian (as :class:`Agent`): loc = centre + half * mlp(norm(obs)), log scale = log(half) + log_std.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        cfg: PPOConfig,
        k: int,
        action_low: np.ndarray | None = None,
        action_high: np.ndarray | None = None,
    ):
        self.cfg = cfg
        self.layout = Layout(obs_dim, act_dim, cfg.hidden)
        self.obs_dim, self.act_dim, self.k = obs_dim, act_dim, k
        self.flat = torch.zeros(k, self.layout.size)
        self.norms = RunningNorms(k, obs_dim, cfg.obs_clip)
        centre: np.ndarray = np.zeros(act_dim, np.float32)
        half: np.ndarray = np.ones(act_dim, np.float32)
        if cfg.normalized_actions and action_low is not None:
            low, high = (np.asarray(b, dtype=np.float32) for b in (action_low, action_high))
            centre, half = (high + low) / 2, (high - low) / 2
        dtype = torch.get_default_dtype()
        self.act_centre = torch.as_tensor(centre).to(dtype)
        self.act_half = torch.as_tensor(half).to(dtype)
        self.log_half = torch.log(self.act_half)
        self.identity_scaling = bool(torch.all(self.act_centre == 0) and torch.all(self.act_half == 1))

    # -- maths ----------------------------------------------------------------------------------------------
    def normalize(self, obs: torch.Tensor, norm: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """Observations (K', B, d) normalized by K' seeds' norms (:meth:`RunningNorms.of`)."""
        return normalize(obs, norm, self.cfg.obs_clip)

    def forward(
        self, p: dict[str, torch.Tensor], x: torch.Tensor, keep: list[torch.Tensor] | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(loc (K', B, m), log scale (K', 1, m), value (K', B)) of K' seeds; ``p`` their parameters
        ((K', *shape) per slot), ``x`` normalized observations (:meth:`normalize`); ``keep`` as :func:`mlp`'s."""
        out = mlp(p, self.layout.layers, x, keep)
        mu = out[:, 0, :, : self.act_dim]
        if self.identity_scaling:  # loc = 0 + 1 mu and log(1) = 0: skip the no-op arithmetic
            return mu, p["log_std"], out[:, 1, :, 0]
        return self.act_centre + self.act_half * mu, p["log_std"] + self.log_half, out[:, 1, :, 0]

    # -- per-seed Agent state dicts (policy files, checkpoints, TorchRL modules) ---------------------------------
    def unflatten(self, row: torch.Tensor) -> dict[str, torch.Tensor]:
        """One row (size,) as per-parameter tensors keyed and shaped like :class:`Agent`'s state dict."""
        out = {}
        for s in self.layout.slots:
            t = row[s.offset : s.offset + s.numel].view(s.shape)
            if s.name == "log_std":
                out[s.keys[0]] = t.reshape(-1).clone()
                continue
            for j, key in enumerate(s.keys):
                part = t[j][:, : s.cols[j]]
                out[key] = (part.t() if s.name.startswith("w") else part.reshape(-1)).contiguous().clone()
        return out

    def flatten(self, state: dict[str, torch.Tensor]) -> torch.Tensor:
        """Inverse of :meth:`unflatten` (unused output columns are zero)."""
        row = torch.zeros(self.layout.size)
        for s in self.layout.slots:
            block = torch.zeros(s.shape)
            if s.name == "log_std":
                block[0] = state[s.keys[0]].detach().to(row.dtype)
            else:
                for j, key in enumerate(s.keys):
                    t = state[key].detach().to(row.dtype)
                    t = t.t() if s.name.startswith("w") else t.reshape(1, -1)
                    block[j, :, : t.shape[1]] = t
            row[s.offset : s.offset + s.numel] = block.reshape(-1)
        return row

    def agent(self, k: int) -> Agent:
        """A standalone :class:`Agent` (TorchRL actor and critic modules) holding seed ``k``'s networks."""
        with torch.random.fork_rng(devices=[]):
            agent = Agent(self.obs_dim, self.act_dim, self.cfg)
        state = self.unflatten(self.flat[k])
        for prefix in ("norm", "head.norm", "value_net.norm"):
            state[f"{prefix}.count"] = self.norms.count[k].clone()
            state[f"{prefix}.mean"] = self.norms.mean[k].clone()
            state[f"{prefix}.var"] = self.norms.var[k].clone()
        state["head.act_centre"], state["head.act_half"] = self.act_centre.clone(), self.act_half.clone()
        missing, unexpected = agent.load_state_dict(state, strict=False)
        if unexpected or not all(key.startswith(("actor.", "critic.")) for key in missing):
            raise RuntimeError(f"stacked layout does not match Agent: missing {missing}, unexpected {unexpected}")
        return agent

    def export_agent(self, k: int) -> dict[str, torch.Tensor]:
        """Seed ``k`` as an :class:`Agent` state dict (what policy files hold)."""
        return self.agent(k).state_dict()

    def import_agent(self, k: int, state: dict[str, torch.Tensor]) -> None:
        """Load seed ``k`` from an :class:`Agent` state dict."""
        self.flat[k] = self.flatten(state)
        self.norms.count[k] = state["norm.count"].to(torch.float64)
        self.norms.mean[k] = state["norm.mean"].to(torch.float64)
        self.norms.var[k] = state["norm.var"].to(torch.float64)
        self.norms.refresh()

    def init_seed(self, k: int, seed: int) -> None:
        """Seed ``k``'s initial networks: those of :func:`~barc_bench.rl.agent.initial_agent`."""
        self.import_agent(k, initial_agent(self.obs_dim, self.act_dim, self.cfg, seed).state_dict())

    @torch.no_grad()
    def act_deterministic(self, members: list[int], obs: torch.Tensor) -> torch.Tensor:
        """Mean actions (K', B, m) of seeds ``members`` for observations (K', B, d)."""
        p = row_views(self.flat[members], self.layout)
        loc, _, _ = self.forward(p, self.normalize(obs, self.norms.of(members)))
        return loc
