"""Where the stacked PPO update's time goes, and how far it is from its floor.

One minibatch step of the population learner, K seeds of the car's networks (obs 6, actions 2, 2x64 tanh
MLPs for policy and critic, minibatch 64), split into its parts and timed on one thread, side by side in one
run:

- **forward**: the stacked MLPs with every layer's input kept (``stacked.mlp(keep=)``);
- **loss + backward**: ClipPPO's loss and the hand-written backward pass (``ppo.ppo_losses_and_grads``,
  which includes the forward above);
- **gather, clip, Adam**: packing the gradients, the per-seed gradient-norm clip (off by default: not in the
  step, timed alone), the stacked Adam step.

And two reference figures, measured in the same run:

- **the matmul floor**: the same eight batched matmuls (three forward, five backward) alone, on tensors
  allocated once: what the step costs if everything but the floating-point work of the layers were free;
- **the machine's matmul peak**: GFLOP/s of one large float32 matmul (512 x 512 x 512) on one thread.

The projection: with the update's share ``u`` of a K=5 round and the learner's c/a from the README's speed
table (``--update-share``, ``--ca``), c/a if the update ran at its matmul floor is c/a / (1 - u (1 - f)),
f = floor / step. Timings are printed, never asserted.

Usage: ``python bench/update_profile.py [--population 5] [--steps 2000] [--repeats 3]``
"""

from __future__ import annotations

import argparse

import torch
from _summary import median_time, summary  # bench/ is on sys.path when a bench script runs

from barc_bench.rl import PPOConfig
from barc_bench.rl.ppo import Minibatch, StackedAdam, clip_grad_norm, ppo_losses_and_grads
from barc_bench.rl.stacked import StackedPolicy, Working

OBS, ACT, BATCH = 6, 2, 64


def _setup(k: int):
    cfg = PPOConfig()
    policy = StackedPolicy(OBS, ACT, cfg, k)
    for j in range(k):
        policy.init_seed(j, seed=j)
    work = Working(policy.flat.clone(), policy.layout)
    gen = torch.Generator().manual_seed(0)
    mb = Minibatch(
        obs=torch.randn(k, BATCH, OBS, generator=gen),
        action=torch.randn(k, BATCH, ACT, generator=gen),
        log_prob=torch.randn(k, BATCH, generator=gen) - 2.0,
        advantage=torch.randn(k, BATCH, generator=gen),
        value_target=torch.randn(k, BATCH, generator=gen),
    )
    norm = policy.norms.of(list(range(k)))
    adam = StackedAdam(k, policy.layout.size, cfg.lr, cfg.adam_eps)
    m, v = torch.zeros_like(work.data), torch.zeros_like(work.data)
    return cfg, policy, work, mb, norm, adam, m, v


def _time(fn, steps: int) -> float:
    """Median of three runs of ``steps`` calls, seconds per call."""
    fn()  # warm-up

    def run() -> None:
        for _ in range(steps):
            fn()

    return median_time(run, 3) / steps


def _matmuls(policy: StackedPolicy, k: int):
    """The step's batched matmuls alone, on preallocated tensors; returns (the call, its FLOPs)."""
    dims = [OBS, *policy.cfg.hidden, policy.layout.out]
    ws = [torch.randn(2 * k, dims[i], dims[i + 1]) for i in range(len(dims) - 1)]
    bs = [torch.randn(2 * k, 1, dims[i + 1]) for i in range(len(dims) - 1)]
    hs = [torch.randn(2 * k, BATCH, d) for d in dims]
    flops = 0
    for i in range(len(ws)):
        one = 2 * 2 * k * BATCH * dims[i] * dims[i + 1]
        flops += one * (3 if i > 0 else 2)  # forward, weight gradient, input gradient (not for layer 0)

    def run() -> None:
        for i in range(len(ws)):
            torch.baddbmm(bs[i], hs[i], ws[i])
        for i in reversed(range(len(ws))):
            torch.bmm(hs[i].transpose(1, 2), hs[i + 1])
            if i > 0:
                torch.bmm(hs[i + 1], ws[i].transpose(1, 2))

    return run, flops


def profile(k: int, steps: int) -> dict[str, float]:
    cfg, policy, work, mb, norm, adam, m, v = _setup(k)
    grads = ppo_losses_and_grads(policy, work.views, norm, mb, cfg.clip_epsilon, cfg.critic_coeff)[1]
    grad = work.gather(grads)
    steps_k = [0] * k
    floor, flops = _matmuls(policy, k)

    def whole() -> None:
        _, gs = ppo_losses_and_grads(policy, work.views, norm, mb, cfg.clip_epsilon, cfg.critic_coeff)
        g = work.gather(gs)
        if cfg.max_grad_norm is not None:  # off in the default settings, as in training
            clip_grad_norm(g, cfg.max_grad_norm, work.seed_of, k)
        adam.step(work.data, g, m, v, steps_k, work.seed_of)

    x = policy.normalize(mb.obs, norm)
    out = {
        "step": _time(whole, steps),
        "forward": _time(lambda: policy.forward(work.views, x, keep=[]), steps),
        "loss_backward": _time(
            lambda: ppo_losses_and_grads(policy, work.views, norm, mb, cfg.clip_epsilon, cfg.critic_coeff), steps
        ),
        "gather": _time(lambda: work.gather(grads), steps),
        "clip": _time(lambda: clip_grad_norm(grad.clone(), 0.5, work.seed_of, k), steps),  # when it is on
        "adam": _time(lambda: adam.step(work.data, grad, m, v, steps_k, work.seed_of), steps),
        "matmul_floor": _time(floor, steps),
    }
    out["matmul_gflops"] = flops / out["matmul_floor"] / 1e9
    a, b = torch.randn(512, 512), torch.randn(512, 512)
    out["peak_gflops"] = 2 * 512**3 / _time(lambda: torch.mm(a, b), max(1, steps // 100)) / 1e9
    out["step_gflops"] = flops / out["step"] / 1e9
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=int, default=5, help="seeds K")
    ap.add_argument("--steps", type=int, default=2000, help="minibatch steps per timing")
    ap.add_argument("--repeats", type=int, default=3, help="profiles (the table lists each)")
    ap.add_argument("--update-share", type=float, default=0.37, help="the update's share of a K=5 round")
    ap.add_argument("--ca", type=float, default=5.2, help="the learner's c/a today (README speed table)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = [profile(args.population, args.steps) for _ in range(args.repeats)]
    us = lambda s: f"{1e6 * s:7.1f} us"  # noqa: E731
    print(f"K={args.population}, minibatch {BATCH}, one thread; per minibatch step (median of 3 x {args.steps}):")
    for key in ("step", "forward", "loss_backward", "gather", "clip", "adam", "matmul_floor"):
        print(f"  {key:14s} " + "  ".join(us(r[key]) for r in rows))
    for key in ("matmul_gflops", "step_gflops", "peak_gflops"):
        print(f"  {key:14s} " + "  ".join(f"{r[key]:7.2f} GF/s" for r in rows))
    best = min(rows, key=lambda r: r["step"])
    f = best["matmul_floor"] / best["step"]
    bound = args.ca / (1 - args.update_share * (1 - f))
    print(
        f"matmul floor / step = {f:.2f}; with the update at {args.update_share:.0%} of a round, c/a "
        f"{args.ca} would reach at most {bound:.2f} if the update cost only its matmuls"
    )
    summary("update_profile", "matmul floor / minibatch step", f, "fraction")
    summary("update_profile", "c/a bound with the update at its matmul floor", bound, "x", ">= 6.5")


if __name__ == "__main__":
    main()
