"""Cost of the protocol's CPU-independent evaluation (float64 fixed-order policy, barc_bench.rl.exact) against the
float32 torch forward pass it replaced, measured side by side in one process on committed records.

    python bench/eval_cost.py            # prints seconds per record evaluation and the ratio
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from _summary import summary  # bench/ is on sys.path when a bench script runs

from barc_bench.benchmark.protocol import benchmark_task, protocol_starts
from barc_bench.benchmark.results import latest, read_results
from barc_bench.experiment.rundir import load_policy
from barc_bench.rl.rollouts import evaluate

REPO = Path(__file__).resolve().parent.parent


def main(repeats: int = 3) -> None:
    torch.set_num_threads(1)  # one thread for both: the float64 path is single-threaded numpy
    rows = []
    for task in ("Car", "PlanarQuad"):
        rec = latest(read_results(REPO / "leaderboard" / "results" / f"{task}.jsonl"))[0]
        policy = load_policy(REPO / rec["run_dir"], rec["evaluated_iteration"])
        bench = benchmark_task(policy.spec)
        starts, _ = protocol_starts(bench, policy.goal)
        seed = int(policy.config["run"]["seed"])
        times = {"float32 torch": [], "float64 exact": []}
        for _ in range(repeats):  # interleaved, so both see the same machine load
            for name, act in (("float32 torch", policy.agent.act_deterministic), ("float64 exact", policy.exact)):
                t = time.perf_counter()
                evaluate(act, bench, starts, goal=policy.goal, seed=seed)
                times[name].append(time.perf_counter() - t)
        old, new = min(times["float32 torch"]), min(times["float64 exact"])
        rows.append((task, len(starts), old, new))
    print(f"{'task':<12}{'starts':>7}{'float32 torch s':>17}{'float64 exact s':>17}{'ratio':>8}")
    for task, n, old, new in rows:
        print(f"{task:<12}{n:>7}{old:>17.3f}{new:>17.3f}{new / old:>8.2f}")
        summary("eval_cost", f"{task}: float64 exact / float32 torch evaluation time", new / old)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="interleaved evaluations per path (the minimum counts)")
    main(ap.parse_args().repeats)
