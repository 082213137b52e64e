"""Cost of portable training (``barc-bench train --portable``: MKL_CBWR=COMPATIBLE, ATen default kernels, NumPy
dispatch off, one thread) against default training on one thread, measured side by side: the same short run is
trained alternately in both modes, each in a fresh process, and the training wall time (the log's wall_time, so
process start-up is left out) is compared.

    python bench/portable_cost.py [--task barc_bench/Car-v0] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _summary import summary  # bench/ is on sys.path when a bench script runs

PPO = {"num_envs": 16, "frames_per_iter": 2048}


def _train(out: Path, task: str, portable: bool, ppo_iters: int) -> float:
    cmd = [sys.executable, "-m", "barc_bench.cli", "train", "--task", task, "--curriculum", "none", "--seed", "0"]
    cmd += ["--out", str(out), "--max-iters", "1", "--threads", "1", "--no-stop-when-solved", "--ppo", json.dumps(PPO)]
    cmd += ["--curriculum-config", json.dumps({"ppo_iters": ppo_iters})]
    if portable:
        cmd.append("--portable")
    subprocess.run(cmd, check=True, capture_output=True)
    return json.loads((out / "log.jsonl").read_text().splitlines()[-1])["wall_time"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="barc_bench/Car-v0")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ppo-iters", type=int, default=5, help="PPO iterations of the one outer iteration")
    args = ap.parse_args()
    times: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for portable in (False, True):
                t = _train(Path(tmp) / f"{r}-{portable}", args.task, portable, args.ppo_iters)
                times[portable].append(t)
                print(f"repeat {r} {'portable' if portable else 'default '}: {t:.2f} s", flush=True)
    a, b = statistics.median(times[False]), statistics.median(times[True])
    print(
        f"{args.task}, {args.ppo_iters} PPO iterations of {PPO['frames_per_iter']} frames, one thread: "
        f"default {a:.2f} s, "
        f"portable {b:.2f} s, ratio portable/default {b / a:.2f}x (medians of {args.repeats})"
    )
    summary("portable_cost", f"{args.task}: --portable / default training time", b / a)


if __name__ == "__main__":
    main()
