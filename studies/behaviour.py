"""The behaviour check of a layout change: the same seed-0 runs before and after give identical log rows
(timings aside) and policy files, tensor for tensor.

The runs: the car with each curriculum, two mismatch variants (BaRC), quad BaRC and quad dense-reward PPO,
3 outer iterations each, with a small PPO batch so the check takes minutes on one thread.

Usage::

    python studies/behaviour.py record --out /tmp/before      # at the old commit (or its worktree)
    python studies/behaviour.py record --out /tmp/after       # at the new one
    python studies/behaviour.py compare /tmp/before /tmp/after
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

RUNS: dict[str, tuple[str, str]] = {  # name -> (task, curriculum)
    "car_barc": ("barc_bench/Car-v0", "barc"),
    "car_random": ("barc_bench/Car-v0", "random"),
    "car_none": ("barc_bench/Car-v0", "none"),
    "car_velocity_noise_barc": ("barc_bench/CarVelocityNoise-v0", "barc"),
    "car_oversteer_barc": ("barc_bench/CarOversteer-v0", "barc"),
    "quad_barc": ("barc_bench/PlanarQuad-v0", "barc"),
    "quad_dense_none": ("barc_bench/PlanarQuadDense-v0", "none"),
}
PPO = {"num_envs": 4, "frames_per_iter": 256, "epochs": 2, "minibatch_size": 64}
CURRICULUM = {"barc": {"ppo_iters": 2, "max_rounds": 3, "n_new": 40, "n_old": 20}, "random": {"ppo_iters": 2}}
ITERS = 3


def record(out: Path, only: list[str] | None = None) -> None:
    from barc_bench.experiment.runner import Run, RunConfig

    for name, (task, curriculum) in RUNS.items():
        if only and name not in only:
            continue
        cfg = RunConfig(
            task=task,
            curriculum=curriculum,
            seed=0,
            max_iters=ITERS,
            ppo=PPO,
            curriculum_config=CURRICULUM.get(curriculum, {"ppo_iters": 2}),
            threads=1,
            stop_when_solved=False,
        )
        run = Run(out / name, cfg)
        try:
            run.run(progress=False, verbose=False)
        finally:
            run.close()
        print(f"{name}: {ITERS} outer iterations in {out / name}", flush=True)


def compare(a: Path, b: Path) -> list[str]:
    """The differences between two recordings (empty: identical behaviour)."""
    import torch

    from barc_bench.experiment.rundir import read_log
    from barc_bench.experiment.runner import strip_timing

    problems = []
    names = [n for n in RUNS if (a / n).is_dir()]
    if not names:
        return [f"{a}: no recorded run"]
    for name in names:
        if not (b / name).is_dir():
            problems.append(f"{name}: not recorded in {b}")
            continue
        rows_a, rows_b = ([strip_timing(r) for r in read_log(root / name)] for root in (a, b))
        if json.dumps(rows_a, sort_keys=True) != json.dumps(rows_b, sort_keys=True):
            problems.append(f"{name}: log rows differ")
        pa, pb = (sorted(p.name for p in (root / name / "policies").glob("iter_*.pt")) for root in (a, b))
        if pa != pb:
            problems.append(f"{name}: policy files {pa} against {pb}")
            continue
        for fname in pa:
            sa, sb = (torch.load(root / name / "policies" / fname, weights_only=True) for root in (a, b))
            if sa.keys() != sb.keys() or sa["agent"].keys() != sb["agent"].keys():
                problems.append(f"{name}/{fname}: other keys")
                continue
            if any(not torch.equal(sa["agent"][k], sb["agent"][k]) for k in sa["agent"]):
                problems.append(f"{name}/{fname}: weights differ")
            if {k: v for k, v in sa.items() if k != "agent"} != {k: v for k, v in sb.items() if k != "agent"}:
                problems.append(f"{name}/{fname}: metadata differ")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="action", required=True)
    rec = sub.add_parser("record", help="train the seed-0 runs into --out")
    rec.add_argument("--out", type=Path, required=True)
    rec.add_argument("--only", nargs="*", choices=list(RUNS), help="a subset of the runs")
    cmp = sub.add_parser("compare", help="compare two recordings")
    cmp.add_argument("a", type=Path)
    cmp.add_argument("b", type=Path)
    args = ap.parse_args()
    if args.action == "record":
        record(args.out, args.only)
        return 0
    problems = compare(args.a, args.b)
    for p in problems:
        print(p)
    print("identical behaviour" if not problems else f"{len(problems)} difference(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
