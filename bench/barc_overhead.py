"""BaRC overhead: one BaRC outer iteration beside one plain-PPO outer iteration, measured in one run.

Both use the same PPO settings and the same number of PPO iterations (one TrainPolicy round each). Prints
the time split of each and the BaRC overhead share: (reachability + BRS sampling + evaluation) / total,
and the ratio of the two iterations' wall times (the paper's BaRC iteration cost 2-3x a PPO iteration).
Also summarizes the split of existing run folders passed with --runs. Timings are printed, never asserted.

Usage: ``python bench/barc_overhead.py [--task barc_bench/Car-v0] [--ppo-iters 20] [--runs DIR ...]``
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from barc_bench.runner import Run, RunConfig

TARGET_SHARE = 0.10


def one_iteration(task: str, curriculum: str, ppo_iters: int, out: Path) -> dict:
    cfg = RunConfig(task=task, curriculum=curriculum, seed=0, max_iters=1, threads=1,
                    curriculum_config={"ppo_iters": ppo_iters, **({"max_rounds": 1} if curriculum == "barc" else {})})
    run = Run(out, cfg)
    try:
        return run.run(progress=False, verbose=False)[0]["time"]
    finally:
        run.close()


def share(t: dict) -> float:
    return (t["curriculum"] + t["evaluation"]) / t["total"]


def summarize_runs(paths: list[str]) -> None:
    print("\n| run | iterations | total s | curriculum s | evaluation s | overhead share |")
    print("|---|---:|---:|---:|---:|---:|")
    for p in paths:
        rows = [json.loads(line) for line in (Path(p) / "log.jsonl").read_text().splitlines() if line.strip()]
        tot = {k: sum(r["time"][k] for r in rows) for k in ("total", "curriculum", "evaluation")}
        print(f"| {p} | {len(rows)} | {tot['total']:.1f} | {tot['curriculum']:.1f} | {tot['evaluation']:.1f} "
              f"| {share(tot):.1%} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="barc_bench/Car-v0")
    ap.add_argument("--ppo-iters", type=int, default=20, help="PPO iterations in the round (paper: 20)")
    ap.add_argument("--runs", nargs="*", default=[], help="run folders whose log.jsonl to summarize too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        barc = one_iteration(args.task, "barc", args.ppo_iters, Path(tmp) / "barc")
        ppo = one_iteration(args.task, "none", args.ppo_iters, Path(tmp) / "none")
    print(f"{args.task}, one outer iteration with one TrainPolicy round of {args.ppo_iters} PPO iterations\n")
    print("| method | total s | simulation s | learning s | curriculum s | evaluation s | overhead share |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, t in (("barc", barc), ("none (PPO)", ppo)):
        print(f"| {name} | {t['total']:.2f} | {t['simulation']:.2f} | {t['learning']:.2f} | {t['curriculum']:.3f} "
              f"| {t['evaluation']:.2f} | {share(t):.1%} |")
    print(f"\nBaRC / PPO iteration wall time: {barc['total'] / ppo['total']:.2f}x; BaRC overhead share "
          f"{share(barc):.1%} (target < {TARGET_SHARE:.0%}: {'met' if share(barc) < TARGET_SHARE else 'missed'})")
    if args.runs:
        summarize_runs(args.runs)


if __name__ == "__main__":
    main()
