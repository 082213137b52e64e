"""PPO's clipped objective and Adam for K stacked seeds (plain functions on the flat parameters).

The loss is TorchRL's ``ClipPPOLoss`` (clip on the log ratio, unclipped squared-error critic loss times
``critic_coeff``, optional entropy bonus) written for the stacked networks of
:class:`~barc_bench.rl.stacked.StackedPolicy`; ``tests/test_population.py`` checks objective, critic loss
and gradients against ``ClipPPOLoss`` on the same batch to 1e-6. Each seed's loss is the mean over its own
minibatch; their sum is differentiated, so seed k's gradient is that of its own loss.

Adam is written with plain multiplies and adds (no fused ``addcmul``/``lerp``), so every element sees the
same correctly rounded operations whatever the stacking: seed k's update does not depend on K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from barc_bench.rl.stacked import StackedPolicy

HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


@dataclass
class Minibatch:
    """One minibatch per seed: (K, B, ...) tensors."""

    obs: torch.Tensor
    action: torch.Tensor
    log_prob: torch.Tensor  # (K, B): log-probability of the action under the collecting policy
    advantage: torch.Tensor  # (K, B): standardized per seed and batch
    value_target: torch.Tensor  # (K, B): GAE's advantage + state value (not standardized)


def ppo_losses_and_grads(
    policy: StackedPolicy,
    p: dict[str, torch.Tensor],
    norm: tuple[torch.Tensor, torch.Tensor],
    mb: Minibatch,
    clip_epsilon: float,
    critic_coeff: float,
    entropy_coeff: float = 0.0,
) -> tuple[dict[str, torch.Tensor], tuple[torch.Tensor, ...]]:
    """ClipPPOLoss for K' seeds and its gradient, with a hand-written backward pass through the MLPs.

    ``p``: the seeds' parameters ((K', *shape) per slot, ``Working.views``), ``norm`` their observation norms,
    ``mb.log_prob`` the collecting policy's log-density *without* the constant ``-act_dim log(2 pi) / 2``
    (it cancels in the ratio). Returns per-seed (K',) ``loss_objective``, ``loss_critic``, ``loss_entropy``
    (when ``entropy_coeff > 0``), the diagnostics ``kl_approx`` (mean of old minus new log-prob) and
    ``clip_fraction``; and the gradients of the sum of the seeds' losses w.r.t. every slot, in layout order.

    Objective per sample: -min(r A, clip(r, 1 - eps, 1 + eps) A) with r = exp(log pi - log pi_old), the clip
    applied to the log ratio as ClipPPOLoss does; its derivative w.r.t. log pi is -r A where the unclipped
    term is the minimum (ties included), else 0. Critic: critic_coeff (target - V)^2. Means over the
    minibatch per seed.
    """
    layout = policy.layout
    k, b, _ = mb.obs.shape
    m, layers = layout.act_dim, layout.layers
    # the policy's forward pass, keeping every layer's input
    h: list[torch.Tensor] = []
    loc, log_scale, value = policy.forward(p, policy.normalize(mb.obs, norm), keep=h)  # log_scale (k, 1, m)
    inv_scale = torch.exp(-log_scale.expand(k, b, m))  # materialized (k, b, m): exp sees b * m per seed
    zs = (mb.action - loc) * inv_scale
    zz = zs * zs
    log_weight = (-0.5) * zz.sum(-1) - log_scale.sum(-1) - mb.log_prob
    clipped = log_weight.clamp(math.log1p(-clip_epsilon), math.log1p(clip_epsilon))
    gain1 = torch.exp(log_weight) * mb.advantage
    gain2 = torch.exp(clipped) * mb.advantage
    err = mb.value_target - value
    losses = {
        "loss_objective": -torch.minimum(gain1, gain2).mean(1),
        "loss_critic": critic_coeff * (err * err).mean(1),
        "kl_approx": (-log_weight).mean(1),
        "clip_fraction": (clipped != log_weight).to(torch.float32).mean(1),
    }
    if entropy_coeff > 0:  # the Gaussian's entropy is state-independent
        losses["loss_entropy"] = -entropy_coeff * (log_scale.sum(-1)[:, 0] + m * (0.5 + HALF_LOG_2PI))
    # backward
    d_logp = torch.where(gain1 <= gain2, gain1, 0.0) * (-1.0 / b)  # (k, b)
    d_logp = d_logp[..., None]
    d_mu = d_logp * (zs * inv_scale)
    if not policy.identity_scaling:
        d_mu = d_mu * policy.act_half
    d_log_std = (d_logp * (zz - 1.0)).sum(1, keepdim=True)  # (k, 1, m)
    if entropy_coeff > 0:
        d_log_std = d_log_std - entropy_coeff
    d_out = value.new_zeros(k, 2, b, layout.out)
    d_out[:, 0, :, :m] = d_mu
    d_out[:, 1, :, 0] = err * (-2.0 * critic_coeff / b)
    return losses, (*mlp_backward(p, h, d_out.view(2 * k, b, -1), layers), d_log_std)


def mlp_backward(p: dict[str, torch.Tensor], h: list[torch.Tensor], g: torch.Tensor, layers: int) -> list[torch.Tensor]:
    """The gradients (w0, b0, w1, b1, ...) of the stacked tanh MLPs (:func:`~barc_bench.rl.stacked.mlp`) from
    the gradient ``g`` (2K, B, out) at their output; ``h`` every layer's input, as ``mlp(keep=)`` records."""
    k2 = g.shape[0]
    grads: list[torch.Tensor] = []
    for i in reversed(range(layers)):
        grads.append(g.sum(1, keepdim=True))  # bias
        grads.append(torch.bmm(h[i].transpose(1, 2), g))  # weight
        if i > 0:
            w = p[f"w{i}"]
            g = torch.bmm(g, w.reshape(k2, *w.shape[2:]).transpose(1, 2)) * (1.0 - h[i] * h[i])
    grads.reverse()  # w0, b0, w1, b1, ...
    return grads


class StackedAdam:
    """Adam (torch.optim.Adam's update, no weight decay) for K seeds, one step count per seed.

    ``m``, ``v``: moments (K, size) in the rows layout of ``StackedPolicy.flat``; :meth:`step` works on a
    packed :class:`~barc_bench.rl.stacked.Working` vector, its moments packed alike."""

    def __init__(self, k: int, size: int, lr: float, eps: float, betas: tuple[float, float] = (0.9, 0.999)):
        self.lr, self.eps, self.betas = lr, eps, betas
        self.m = torch.zeros(k, size)
        self.v = torch.zeros(k, size)
        self.steps = [0] * k

    @torch.no_grad()
    def step(
        self,
        params: torch.Tensor,
        grad: torch.Tensor,
        m: torch.Tensor,
        v: torch.Tensor,
        steps: list[int],
        seed_of: torch.Tensor,
    ) -> None:
        """One update of the vector ``params`` in place; ``m``, ``v`` its moments, ``steps`` the step counts of
        its seeds (incremented here), ``seed_of`` each element's seed (index into ``steps``)."""
        b1, b2 = self.betas
        for i in range(len(steps)):
            steps[i] += 1
        # per-seed scalars in float32, the same numbers whether broadcast (equal step counts) or gathered
        sizes = np.array([self.lr / (1.0 - b1**t) for t in steps], dtype=np.float32)
        roots = np.array([math.sqrt(1.0 - b2**t) for t in steps], dtype=np.float32)
        step_size: float | torch.Tensor
        sqrt_bc2: float | torch.Tensor
        if len(set(steps)) == 1:
            step_size, sqrt_bc2 = float(sizes[0]), float(roots[0])
        else:
            step_size, sqrt_bc2 = torch.from_numpy(sizes)[seed_of], torch.from_numpy(roots)[seed_of]
        m.mul_(b1)
        m.add_(grad * (1.0 - b1))
        v.mul_(b2)
        v.add_((grad * grad) * (1.0 - b2))
        denom = v.sqrt() / sqrt_bc2 + self.eps
        params.sub_((m / denom) * step_size)


def clip_grad_norm(grad: torch.Tensor, max_norm: float, seed_of: torch.Tensor, k: int) -> None:
    """Scale each seed's part of the packed gradient ``grad`` to norm at most ``max_norm`` (seeds stay
    uncoupled); ``seed_of`` as in :meth:`StackedAdam.step`, ``k`` seeds."""
    sq = torch.stack([(grad[seed_of == j] ** 2).sum() for j in range(k)])
    grad.mul_((max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)[seed_of])
