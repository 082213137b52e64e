"""Resident memory of N batched envs beyond the interpreter (target: N = 256 of any task under 200 MB).

Each task is measured in a fresh interpreter: RSS after the imports, then after building the native
VectorEnv, resetting it and stepping it for ``--steps`` control steps (peak RSS is reported too).

Usage: ``python bench/memory.py [--num-envs 256] [--tasks ...]``; ``--json`` measures one task in-process.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

from _summary import summary  # bench/ is on sys.path when a bench script runs


def measure(task_id: str, num_envs: int, steps: int) -> dict:
    import gymnasium as gym
    import numpy as np
    import psutil

    import barc_bench  # noqa: F401

    proc = psutil.Process()
    gym.make(task_id).close()  # imports the task's modules, so only the batch is counted
    before = proc.memory_info().rss
    env = gym.make_vec(task_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    built = proc.memory_info().rss
    rng = np.random.default_rng(0)
    space = env.action_space
    for _ in range(steps):
        env.step(rng.uniform(space.low, space.high).astype(np.float32))
    after = proc.memory_info().rss
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    env.close()
    mb = 1024 * 1024
    return {
        "task": task_id,
        "num_envs": num_envs,
        "steps": steps,
        "built_mb": (built - before) / mb,
        "stepped_mb": (after - before) / mb,
        "peak_over_baseline_mb": (peak - before) / mb,
    }


def measure_in_subprocess(task_id: str, num_envs: int, steps: int) -> dict:
    cmd = [sys.executable, __file__, "--json", "--tasks", task_id, "--num-envs", str(num_envs), "--steps", str(steps)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=250, help="control steps (past one episode horizon)")
    parser.add_argument("--tasks", nargs="+", default=["barc_bench/Car-v0", "barc_bench/PlanarQuad-v0"])
    parser.add_argument("--json", action="store_true", help="measure the one task in this process, print JSON")
    args = parser.parse_args()
    if args.json:
        print(json.dumps(measure(args.tasks[0], args.num_envs, args.steps)))
        return
    print(f"| task | N | built (MB) | after {args.steps} steps (MB) | peak over baseline (MB) |")
    print("|---|---:|---:|---:|---:|")
    for task_id in args.tasks:
        r = measure_in_subprocess(task_id, args.num_envs, args.steps)
        print(
            f"| {task_id} | {r['num_envs']} | {r['built_mb']:.1f} | {r['stepped_mb']:.1f} "
            f"| {r['peak_over_baseline_mb']:.1f} |"
        )
        summary("memory", f"{task_id}: peak over baseline, N={r['num_envs']}", r["peak_over_baseline_mb"], "MB")


if __name__ == "__main__":
    main()
