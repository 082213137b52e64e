"""The quad's rangefinders: the batched read against the per-env loop it replaced, side by side in one run.

Three configurations of the same simulator, timed in interleaved rounds on one thread:

- **loop**: the earlier per-env code: ``ranges`` reads env by env in Python (``ranges_per_env``), and
  the rollouts compute every substep's sensors (eight ray casts per substep, never read);
- **read**: the batched read (one ``mujoco.batch`` call per step), rollouts still with sensors;
- **new**: the code as it is: the batched read, and rollouts that skip the sensors.

(p) is bench/learner_speed.py's physics bound: the batched simulator stepping K x 16 envs with zero actions
from the task's start. ``--learner`` also times (c), the trainer with a population of K seeds, in the loop
and new configurations (and SB3's (a) once, if stable-baselines3 is installed), and checks that both end
with the same weights. Prints frames/s and ratios; timings are printed, never asserted.

Usage: ``python bench/quad_sensors.py [--seconds 1] [--rounds 5] [--population 5] [--learner [--iters 3]]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np
import torch
from _summary import summary  # bench/ is on sys.path when a bench script runs

import barc_bench
from barc_bench.envs.core import TaskSimulator
from barc_bench.kinds.planar_quad.physics import QuadPhysics, ranges_per_env
from barc_bench.rl import PopulationTrainer, PPOConfig
from barc_bench.sim.core import set_thread_cap
from barc_bench.spec import goal_for_seed

TASK = "barc_bench/PlanarQuad-v0"
CFG = PPOConfig()
CONFIGS = ("loop", "read", "new")


def configure(physics: QuadPhysics, config: str) -> None:
    """Give ``physics`` one of the configurations (module docstring); "new" leaves it as built."""
    if config in ("loop", "read"):
        physics._models = [physics.model] * physics.num_envs  # rollouts with the sensors on
    if config == "loop":
        data = mujoco.MjData(physics.model)  # one MjData for every call, as the loop had
        physics.ranges = lambda state=None: ranges_per_env(physics, physics.state if state is None else state, data)


def simulator(k: int, config: str) -> tuple[TaskSimulator, np.ndarray]:
    spec = barc_bench.load_spec(TASK)
    n = k * CFG.num_envs
    sim = TaskSimulator(spec, n, goals=[goal_for_seed(spec, s) for s in range(k)], nthread=0)
    configure(sim.physics, config)
    sim.set_states(np.arange(n), np.repeat(sim.task.default_starts()[:1], n, axis=0))
    zero = np.zeros((n, sim.action_dim))
    sim.step(zero)  # warm-up
    return sim, zero


def physics_rounds(k: int, seconds: float, rounds: int) -> dict[str, list[float]]:
    """frames/s of each configuration per round; the configurations take turns within every round."""
    sims = {c: simulator(k, c) for c in CONFIGS}
    fps: dict[str, list[float]] = {c: [] for c in CONFIGS}
    for r in range(rounds):
        for c in CONFIGS[r % 3 :] + CONFIGS[: r % 3]:  # who goes first rotates
            sim, zero = sims[c]
            steps, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                sim.step(zero)
                steps += 1
            fps[c].append(steps * sim.num_envs / (time.perf_counter() - t0))
    return fps


def learner(k: int, iters: int) -> dict[str, float]:
    """(c) frames/s in the loop and new configurations, one PPO iteration each in turn; checks equal weights."""
    spec = barc_bench.load_spec(TASK)
    seeds = list(range(k))
    trainers = {}
    for c in ("loop", "new"):
        tr = PopulationTrainer(spec, CFG, seeds, [goal_for_seed(spec, s) for s in seeds], nthread=0)
        configure(tr.sim.physics, c)
        trainers[c] = tr
    starts = [task.default_starts() for task in trainers["new"].tasks]
    wall = dict.fromkeys(trainers, 0.0)
    for it in range(iters + 1):  # the first is the warm-up
        for c, tr in trainers.items():
            t0 = time.perf_counter()
            tr.train_policy(seeds, starts, 1)
            if it:
                wall[c] += time.perf_counter() - t0
    same = torch.equal(trainers["loop"].policy.flat, trainers["new"].policy.flat)
    print(f"(c) loop and new end with the same weights: {same}")
    for tr in trainers.values():
        tr.close()
    return {c: k * iters * CFG.frames_per_iter / w for c, w in wall.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="time box of one configuration in one round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--population", type=int, default=5, help="K: the simulator steps K x 16 envs")
    ap.add_argument("--learner", action="store_true", help="also time (c) and SB3's (a)")
    ap.add_argument("--iters", type=int, default=3, help="PPO iterations of (c) per configuration")
    args = ap.parse_args()
    torch.set_num_threads(1)
    set_thread_cap(1)
    k = args.population
    fps = physics_rounds(k, args.seconds, args.rounds)
    print(f"(p) {TASK}, {k} x {CFG.num_envs} envs, one thread, {args.rounds} interleaved rounds of {args.seconds} s")
    for c in CONFIGS:
        ratio = [new / old for new, old in zip(fps[c], fps["loop"], strict=True)]
        print(
            f"  {c:<5} median {statistics.median(fps[c]):>8,.0f} frames/s   x{statistics.median(ratio):.2f} loop "
            f"(per round {min(ratio):.2f} to {max(ratio):.2f})"
        )
        if c != "loop":
            summary(
                "quad_sensors", f"{TASK} simulator (p), {c} / per-env loop", statistics.median(ratio), target=">= 2"
            )
    if args.learner:
        from learner_speed import sb3_fps  # bench/ is on sys.path when this script runs

        c = learner(k, args.iters)
        a = sb3_fps(TASK, args.iters)
        print(f"(c) K={k}: loop {c['loop']:,.0f}, new {c['new']:,.0f} frames/s, new/loop {c['new'] / c['loop']:.2f}")
        if a is not None:
            print(f"(a) SB3 {a:,.0f} frames/s: c/a loop {c['loop'] / a:.2f}, new {c['new'] / a:.2f}")


if __name__ == "__main__":
    main()
