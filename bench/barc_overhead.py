"""BaRC overhead: one BaRC outer iteration beside one plain-PPO outer iteration, measured in one run.

Both use the same PPO settings and the same number of PPO iterations (one TrainPolicy round each), with a
population of ``--population`` seeds (default 1) on one thread. Prints each time split and two shares of
the BaRC iteration's wall time: the *BaRC overhead* (reachability + BRS sampling + selection + Evaluate(rho),
the work plain PPO does not do) and that plus the test-start evaluation (the benchmark's metric, which
every method pays each outer iteration); and the ratio of the two iterations' wall times (the paper's BaRC
iteration cost 2-3x a PPO iteration). Also summarizes the split of existing run folders (``--runs``).
Timings are printed, never asserted.

Usage: ``python bench/barc_overhead.py [--task barc_bench/Car-v0] [--ppo-iters 20] [--population 1] [--runs DIR ...]``
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from _summary import summary  # bench/ is on sys.path when a bench script runs

from barc_bench.experiment.runner import Population, RunConfig, population_dirs

TARGET_SHARE = 0.10


def one_iteration(task: str, curriculum: str, ppo_iters: int, out: Path, k: int) -> dict:
    cur = {"ppo_iters": ppo_iters, **({"max_rounds": 1} if curriculum == "barc" else {})}
    seeds = list(range(k))
    cfgs = [
        RunConfig(task=task, curriculum=curriculum, seed=s, max_iters=1, threads=1, curriculum_config=cur)
        for s in seeds
    ]
    pop = Population(population_dirs(out, seeds), cfgs)
    try:
        logs = pop.run(progress=False, verbose=False)
    finally:
        pop.close()
    return {key: sum(log[0]["time"][key] for log in logs) for key in logs[0][0]["time"]}


def barc_share(t: dict) -> float:
    return (t["curriculum"] + t["evaluate_rho"]) / t["total"]


def share(t: dict) -> float:
    return (t["curriculum"] + t["evaluation"]) / t["total"]


def summarize_runs(paths: list[str]) -> None:
    print(
        "\n| run | iterations | total s | curriculum s | Evaluate(rho) s | test evaluation s | BaRC share "
        "| with test eval |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for p in paths:
        rows = [json.loads(line) for line in (Path(p) / "log.jsonl").read_text().splitlines() if line.strip()]
        keys = ("total", "curriculum", "evaluation", "evaluate_rho")
        tot = {k: sum(r["time"].get(k, 0.0) for r in rows) for k in keys}
        print(
            f"| {p} | {len(rows)} | {tot['total']:.1f} | {tot['curriculum']:.1f} | {tot['evaluate_rho']:.1f} | "
            f"{tot['evaluation'] - tot['evaluate_rho']:.1f} | {barc_share(tot):.1%} | {share(tot):.1%} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="barc_bench/Car-v0")
    ap.add_argument("--ppo-iters", type=int, default=20, help="PPO iterations in the round (paper: 20)")
    ap.add_argument("--population", type=int, default=1, help="seeds trained together")
    ap.add_argument("--runs", nargs="*", default=[], help="run folders whose log.jsonl to summarize too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        barc = one_iteration(args.task, "barc", args.ppo_iters, Path(tmp) / "barc", args.population)
        ppo = one_iteration(args.task, "none", args.ppo_iters, Path(tmp) / "none", args.population)
    print(
        f"{args.task}, population of {args.population}, one outer iteration with one TrainPolicy round of "
        f"{args.ppo_iters} PPO iterations (seconds summed over the seeds)\n"
    )
    print(
        "| method | total s | simulation s | learning s | curriculum s | Evaluate(rho) s | test evaluation s "
        "| BaRC share | with test eval |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, t in (("barc", barc), ("none (PPO)", ppo)):
        print(
            f"| {name} | {t['total']:.2f} | {t['simulation']:.2f} | {t['learning']:.2f} | {t['curriculum']:.3f} "
            f"| {t['evaluate_rho']:.2f} | {t['evaluation'] - t['evaluate_rho']:.2f} | {barc_share(t):.1%} "
            f"| {share(t):.1%} |"
        )
    ok = barc_share(barc) < TARGET_SHARE
    print(
        f"\nBaRC / PPO iteration wall time: {barc['total'] / ppo['total']:.2f}x; BaRC overhead share "
        f"{barc_share(barc):.1%} (target < {TARGET_SHARE:.0%}: {'met' if ok else 'missed'}); with the test-start "
        f"evaluation {share(barc):.1%}"
    )
    summary(
        "barc_overhead",
        f"{args.task}, population {args.population}: BaRC / PPO iteration",
        barc["total"] / ppo["total"],
    )
    summary(
        "barc_overhead",
        f"{args.task}, population {args.population}: BaRC's own share of an iteration",
        100 * barc_share(barc),
        "%",
        f"< {TARGET_SHARE:.0%}",
    )
    if args.runs:
        summarize_runs(args.runs)


if __name__ == "__main__":
    main()
