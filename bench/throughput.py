"""Collection throughput with a 2x64 tanh MLP policy in the loop, measured side by side in one run.

(a) TorchRL ``GymWrapper`` over a gymnasium ``SyncVectorEnv`` of 16 ``gym.make`` envs (the stock route);
(b) ``make_torchrl_env`` with N = 64 (the native batched env); (c) the physics limit: open-loop
``mujoco.rollout`` of the same model, N = 64 states, the same substeps per control step, fixed controls.
Also (v): the bare ``BarcVectorEnv`` with a numpy policy-free loop, to separate env from TorchRL overhead.
Prints frames/s (control steps of one env) and the ratios b/a and b/c. Timings are printed, never asserted.

Usage: ``python bench/throughput.py [--seconds 3] [--tasks barc_bench/Car-v0 ...]``
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from _summary import summary  # bench/ is on sys.path when a bench script runs
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs import GymWrapper

import barc_bench
from barc_bench.envs import make_torchrl_env
from barc_bench.envs.vector import BarcVectorEnv

N_NATIVE, N_STOCK = 64, 16


class Policy(torch.nn.Module):
    """The PPO actor's shape (rl/config.py defaults): 2x64 tanh MLP, mean action (casts float64 observations)."""

    def __init__(self, obs_dim: int, act_dim: int):
        super().__init__()
        self.net = torch.nn.Sequential(
            torch.nn.Linear(obs_dim, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, act_dim),
            torch.nn.Tanh(),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs.float())


def timed(fn, seconds: float) -> float:
    """Calls ``fn`` (returns frames done) once to warm up, then for ``seconds``; frames per second."""
    fn()
    frames, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        frames += fn()
    return frames / elapsed


def collector_fps(env, seconds: float, batches_of: int) -> float:
    obs_dim = env.observation_spec["observation"].shape[-1]
    act_dim = env.action_spec.shape[-1]
    policy = TensorDictModule(Policy(obs_dim, act_dim), in_keys=["observation"], out_keys=["action"])
    frames = batches_of * env.batch_size.numel()
    collector = Collector(env, policy, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    it = iter(collector)
    with torch.no_grad():
        fps = timed(lambda: next(it).numel(), seconds)
    collector.shutdown()
    return fps


def stock_fps(task_id: str, seconds: float) -> float:
    vec = gym.vector.SyncVectorEnv(  # TorchRL's GymWrapper needs SAME_STEP or DISABLED
        [lambda: gym.make(task_id) for _ in range(N_STOCK)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    env = GymWrapper(vec)
    env.set_seed(0)
    fps = collector_fps(env, seconds, batches_of=64)
    env.close()
    return fps


def native_fps(task_id: str, seconds: float) -> float:
    env = make_torchrl_env(task_id, num_envs=N_NATIVE, seed=0)
    fps = collector_fps(env, seconds, batches_of=32)
    env.close()
    return fps


def vector_fps(task_id: str, seconds: float) -> float:
    env = gym.make_vec(task_id, num_envs=N_NATIVE, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    actions = np.zeros(env.action_space.shape, dtype=np.float32)

    def run() -> int:
        for _ in range(20):
            env.step(actions)
        return 20 * N_NATIVE

    fps = timed(run, seconds)
    env.close()
    return fps


def physics_fps(task_id: str, seconds: float) -> float:
    """Open-loop rollout: BatchedPhysics.step (one mujoco.rollout call, 2 threads) with fixed controls."""
    vec: BarcVectorEnv = gym.make_vec(task_id, num_envs=N_NATIVE, vectorization_mode="vector_entry_point", nthread=2)
    vec.reset(seed=0)
    physics = vec.sim.physics
    ctrl = physics.controls(np.zeros((N_NATIVE, vec.sim.action_dim)))
    start = physics.state.copy()

    def run() -> int:
        physics.state[:] = start
        for _ in range(20):
            physics.step(ctrl)
        return 20 * N_NATIVE

    fps = timed(run, seconds)
    vec.close()
    return fps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time box of each measurement")
    default = [t for t in ("barc_bench/Car-v0", "barc_bench/PlanarQuad-v0") if t in barc_bench.task_ids()]
    parser.add_argument("--tasks", nargs="+", default=default)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for task_id in args.tasks:
        try:
            gym.make(task_id).close()
        except ModuleNotFoundError as e:
            print(f"skipping {task_id}: {e}")
            continue
        a = stock_fps(task_id, args.seconds)
        b = native_fps(task_id, args.seconds)
        v = vector_fps(task_id, args.seconds)
        c = physics_fps(task_id, args.seconds)
        rows.append((task_id, a, b, v, c))
        print(f"measured {task_id}", flush=True)
    print()
    print(
        f"| task | (a) GymWrapper(SyncVectorEnv x{N_STOCK}) | (b) make_torchrl_env N={N_NATIVE} "
        f"| (v) BarcVectorEnv N={N_NATIVE}, no policy | (c) mujoco.rollout N={N_NATIVE} | b/a | b/c | c/a |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for task_id, a, b, v, c in rows:
        print(f"| {task_id} | {a:,.0f} | {b:,.0f} | {v:,.0f} | {c:,.0f} | {b / a:.1f} | {b / c:.2f} | {c / a:.1f} |")
    for task_id, a, b, _v, c in rows:
        summary("throughput", f"{task_id}: make_torchrl_env / GymWrapper(SyncVectorEnv) (b/a)", b / a, target=">= 8")
        summary("throughput", f"{task_id}: make_torchrl_env / mujoco.rollout (b/c)", b / c, target=">= 0.3")
    print(
        "\nframes/s = control steps of one env per second (targets: b/a >= 8, b/c >= 0.3); "
        "c/a bounds what any env over this physics can gain over (a)"
    )


if __name__ == "__main__":
    main()
