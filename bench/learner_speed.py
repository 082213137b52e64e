"""Learner speed: PPO frames per second of (a) Stable-Baselines3, (b) our trainer with one seed, (c) our
trainer with a population of K seeds (total frames/s), on one thread, side by side in one run.

All three use the released code's PPO settings: 16 environments x 128 steps = 2048 frames per iteration,
10 epochs of minibatches of 64, Adam 3e-4, clip 0.2, gamma from the task spec, lambda 0.95, no entropy bonus,
value-loss weight 1, separate 2x64 tanh MLPs, running observation normalization, state-independent
log-std (initial std 1). (a) is SB3's PPO over a ``DummyVecEnv`` of 16 ``gym.make`` envs with
``VecNormalize(norm_reward=False)`` (SB3 standardizes advantages per minibatch and clips gradients only if
asked: ``max_grad_norm`` is set out of reach). Episodes start from the task's own starts (the car's test
starts, the quad's start). Each measurement runs one warm-up iteration first.

Prints frames/s, the ratios b/a and c/a, our time split (simulation = physics + env logic, inference =
policy forward while collecting, update = GAE + PPO epochs) and what one test-start evaluation (the
per-outer-iteration evaluation; for (c) all K seeds at once) costs. Also (p): the physics alone (the
batched simulator stepping K x 16 envs with zero actions), the bound on (c). Timings are printed, never
asserted. ``pip install -e '.[bench]'`` installs stable-baselines3; without it (a) is skipped.

Usage: ``python bench/learner_speed.py [--iters 5] [--population 5] [--tasks barc_bench/Car-v0 ...]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from _summary import summary  # bench/ is on sys.path when a bench script runs

import barc_bench
from barc_bench.envs.core import TaskSimulator
from barc_bench.rl import PopulationTrainer, PPOConfig
from barc_bench.rl.rollouts import evaluate_population
from barc_bench.sim.core import set_thread_cap
from barc_bench.spec import goal_for_seed

CFG = PPOConfig()


def sb3_fps(task_id: str, iters: int) -> float | None:
    try:
        import gymnasium as gym
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError:
        return None
    spec = barc_bench.load_spec(task_id)
    env = VecNormalize(
        DummyVecEnv([lambda: gym.make(task_id) for _ in range(CFG.num_envs)]),
        norm_obs=True,
        norm_reward=False,
        clip_obs=CFG.obs_clip,
        gamma=spec["ppo"]["gamma"],
    )
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=CFG.steps_per_iter,
        batch_size=CFG.minibatch_size,
        n_epochs=CFG.epochs,
        learning_rate=CFG.lr,
        gamma=spec["ppo"]["gamma"],
        gae_lambda=CFG.gae_lambda,
        clip_range=CFG.clip_epsilon,
        ent_coef=0.0,
        vf_coef=CFG.critic_coeff,
        max_grad_norm=1e10,
        policy_kwargs=dict(
            net_arch=dict(pi=list(CFG.hidden), vf=list(CFG.hidden)),
            activation_fn=torch.nn.Tanh,
            log_std_init=CFG.init_log_std,
        ),
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(CFG.frames_per_iter)  # warm-up
    t0 = time.perf_counter()
    model.learn(iters * CFG.frames_per_iter, reset_num_timesteps=False)
    fps = iters * CFG.frames_per_iter / (time.perf_counter() - t0)
    env.close()
    return fps


def ours(task_id: str, k: int, iters: int, nthread: int = 0) -> dict:
    spec = barc_bench.load_spec(task_id)
    seeds = list(range(k))
    tr = PopulationTrainer(spec, CFG, seeds, [goal_for_seed(spec, s) for s in seeds], nthread=nthread)
    members = list(range(k))
    starts = [task.default_starts() for task in tr.tasks]
    tr.train_policy(members, starts, 1)  # warm-up
    before = {key: sum(t[key] for t in tr.timings) for key in tr.timings[0]}
    t0 = time.perf_counter()
    tr.train_policy(members, starts, iters)
    wall = time.perf_counter() - t0
    split = {key: sum(t[key] for t in tr.timings) - before[key] for key in before}
    t0 = time.perf_counter()
    evaluate_population(
        tr.policy, spec, [(j, task.test_starts(), getattr(task, "goal", None), j) for j, task in enumerate(tr.tasks)]
    )
    t_eval = time.perf_counter() - t0
    tr.close()
    return {
        "fps": k * iters * CFG.frames_per_iter / wall,
        "wall": wall,
        "eval": t_eval,
        **{key: v / wall for key, v in split.items()},
    }


def physics_fps(task_id: str, k: int, seconds: float = 2.0) -> float:
    spec = barc_bench.load_spec(task_id)
    n = k * CFG.num_envs
    sim = TaskSimulator(spec, n, goals=[goal_for_seed(spec, s) for s in range(k)], nthread=0)
    sim.set_states(np.arange(n), np.repeat(sim.task.default_starts()[:1], n, axis=0))
    zero = np.zeros((n, sim.action_dim))
    sim.step(zero)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        sim.step(zero)
        steps += 1
    return steps * n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iters", type=int, default=5, help="PPO iterations measured per configuration")
    ap.add_argument("--population", type=int, default=5, help="K of (c)")
    ap.add_argument("--tasks", nargs="+", default=["barc_bench/Car-v0", "barc_bench/PlanarQuad-v0"])
    ap.add_argument(
        "--mujoco-threads",
        type=int,
        default=0,
        help="also measure (c) with this many MuJoCo threads (torch stays on one thread)",
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    set_thread_cap(1)  # the evaluations' simulators too
    k = args.population
    print(
        f"one thread; {args.iters} PPO iterations of {CFG.frames_per_iter} frames per configuration (after one "
        f"warm-up); (c) and (p): K = {k} seeds x {CFG.num_envs} envs"
    )
    head = (
        f"{'task':<16} {'(a) SB3':>9} {'(b) K=1':>9} {'(c) K=' + str(k):>9} {'(p) phys':>9} {'b/a':>5} "
        f"{'c/a':>5} {'c/p':>5}  split of (b) | (c): sim / infer / update   eval (b) | (c)"
    )
    print(head)
    for task in args.tasks:
        a = sb3_fps(task, args.iters)
        b = ours(task, 1, args.iters)
        c = ours(task, k, args.iters)
        p = physics_fps(task, k)
        name = barc_bench.load_spec(task).name
        ra = "-" if a is None else f"{b['fps'] / a:.1f}"
        rc = "-" if a is None else f"{c['fps'] / a:.1f}"

        def split(r):
            return f"{r['simulation']:.0%} / {r['inference']:.0%} / {r['update']:.0%}"

        print(
            f"{name:<16} {'-' if a is None else f'{a:,.0f}':>9} {b['fps']:>9,.0f} {c['fps']:>9,.0f} {p:>9,.0f} "
            f"{ra:>5} {rc:>5} {c['fps'] / p:>5.2f}  {split(b)} | {split(c)}   "
            f"{b['eval']:.2f} s | {c['eval']:.2f} s",
            flush=True,
        )
        if a is not None:
            summary("learner_speed", f"{name}: trainer K=1 / SB3 PPO (b/a)", b["fps"] / a)
            summary("learner_speed", f"{name}: trainer K={k} / SB3 PPO (c/a)", c["fps"] / a, target=">= 6.5 (car)")
        summary("learner_speed", f"{name}: trainer K={k} / its physics alone (c/p)", c["fps"] / p)
        if args.mujoco_threads > 1:
            c2 = ours(task, k, args.iters, nthread=args.mujoco_threads)
            r2 = "-" if a is None else f"{c2['fps'] / a:.1f}"
            print(
                f"{'':<16} (c) with {args.mujoco_threads} MuJoCo threads: {c2['fps']:,.0f} frames/s, c/a {r2}, "
                f"split {split(c2)}",
                flush=True,
            )


if __name__ == "__main__":
    main()
