"""Where Evaluate(rho)'s steps go: train a BaRC population for some rounds and count, over every start of rho,
the episodes that reach the goal, that fail (a terminal failure: the car leaves the arena) and that run to the
horizon, with the control steps each kind takes; and the duplicate starts of rho (it replays old starts with
replacement), which the evaluation simulates once on a noise-free task. Counts only, no timings.

Usage: ``python bench/evaluate_rho.py [--task barc_bench/Car-v0] [--population 5] [--rounds 10] [--ppo-iters 20]``
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _summary import summary  # bench/ is on sys.path when a bench script runs

from barc_bench.experiment import runner
from barc_bench.rl import rollouts
from barc_bench.spec import load_spec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="barc_bench/Car-v0")
    ap.add_argument("--population", type=int, default=5, help="seeds trained together")
    ap.add_argument("--rounds", type=int, default=10, help="lock-step rounds of the population to count")
    ap.add_argument("--ppo-iters", type=int, default=20, help="PPO iterations per round (paper: 20)")
    args = ap.parse_args()
    horizon = load_spec(args.task)["time"]["horizon"]
    counts: list[dict[str, int]] = []
    evaluate = rollouts.evaluate_population

    def counted(policy, spec, items):  # the runner's first call of a round is Evaluate(rho), the next its test starts
        results = evaluate(policy, spec, items)
        if items and len(counts) < rounds_seen[0]:
            c = dict.fromkeys(("starts", "distinct", "dup_steps", "steps"), 0)
            for (_, starts, _, _), r in zip(items, results, strict=True):
                first, _ = rollouts.distinct_starts(starts)
                ends = {"success": r.success, "failure": ~r.success & (r.lengths < horizon)}
                ends["horizon"] = ~r.success & (r.lengths == horizon)
                for kind, mask in ends.items():
                    c[kind] = c.get(kind, 0) + int(mask.sum())
                    c[f"{kind}_steps"] = c.get(f"{kind}_steps", 0) + int(r.lengths[mask].sum())
                c["starts"] += len(starts)
                c["distinct"] += len(first)
                c["steps"] += int(r.lengths.sum())
                c["dup_steps"] += int(r.lengths.sum() - r.lengths[first].sum())
            counts.append(c)
        return results

    rounds_seen = [0]
    runner.evaluate_population = counted
    with tempfile.TemporaryDirectory() as tmp:
        seeds = list(range(args.population))
        cfgs = [
            runner.RunConfig(
                task=args.task,
                curriculum="barc",
                seed=s,
                threads=1,
                stop_when_solved=False,
                curriculum_config={"ppo_iters": args.ppo_iters},
            )
            for s in seeds
        ]
        pop = runner.Population(runner.population_dirs(Path(tmp), seeds), cfgs)
        try:
            for _ in range(args.rounds):
                rounds_seen[0] += 1
                pop.round()
        finally:
            pop.close()
    print(f"{args.task}, population of {args.population}: Evaluate(rho) of {len(counts)} rounds (horizon {horizon})\n")
    print(
        "| round | starts | distinct | success | failure | to horizon | steps | success / failure / horizon steps "
        "| steps of duplicates |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    total = {k: sum(c[k] for c in counts) for k in counts[0]}
    for name, c in [*((str(i + 1), c) for i, c in enumerate(counts)), ("all", total)]:
        split = " / ".join(f"{c[f'{k}_steps'] / c['steps']:.1%}" for k in ("success", "failure", "horizon"))
        print(
            f"| {name} | {c['starts']} | {c['distinct']} | {c['success']} | {c['failure']} | {c['horizon']} | "
            f"{c['steps']} | {split} | {c['dup_steps'] / c['steps']:.1%} |"
        )
    mean_len = total["success_steps"] / max(total["success"], 1)
    share = total["horizon"] / total["starts"]
    print(f"\nepisodes that reach the goal last {mean_len:.1f} steps on average; {share:.1%} of the starts run to the")
    print("horizon; the duplicates' steps are the ones the evaluation no longer simulates (a noise-free task)")
    summary(
        "evaluate_rho",
        f"{args.task}: Evaluate(rho) steps of duplicate starts (no longer simulated)",
        100 * total["dup_steps"] / total["steps"],
        "%",
    )
    summary("evaluate_rho", f"{args.task}: starts of rho that run to the horizon", 100 * share, "%")


if __name__ == "__main__":
    main()
