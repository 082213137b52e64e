"""Where the car curricula's start sets end up, against the test starts.

For every experiment and seed of ``experiments.py`` with a checkpoint: the replay set ``old_starts`` (every
start the curriculum selected, i.e. the policy mastered at the time) and the last stage's ``starts``, compared
with the task's test starts (Car-v0: the protocol's 100, at rest, behind the goal; CarReleased: 153):

- ``covered``: fraction of test starts with a selected start near them (within 0.3 m, 0.3 rad and 0.3 m/s),
- ``dist``: median distance (m) from a test start to the nearest selected start's position,
- ``reach``: median distance of the selected starts from the goal, and the 90th percentile,
- ``at rest``: fraction of selected starts with |v| < 0.1 m/s (the test starts all have v = 0),
- ``in BRS``: fraction of test starts inside the BRS expanded from the last stage's starts.

Writes ``studies/car/coverage.md`` (and prints it), or ``--out FILE``.

Usage: ``python studies/car/analyze.py [--root DIR] [--out FILE]`` (default ``runs/car_study``, as in
``experiments.py``); the released profile's runs: ``--root /work/runs/released --out studies/released/coverage.md``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

import barc_bench
from barc_bench.models import from_spec
from barc_bench.numerics import wrap_angle
from barc_bench.reach import expand_backwards
from barc_bench.spec import goal_for_seed

HERE = Path(__file__).resolve().parent
NEAR = np.array([0.3, 0.3, 0.3, 0.3])  # x, y (m), theta (rad), v (m/s)


def seed_stats(run: Path) -> dict | None:
    ckpt = run / "checkpoint.pt"
    if not ckpt.is_file():
        return None
    cfg = json.loads((run / "config.json").read_text())
    state = torch.load(ckpt, weights_only=True)
    cur = state["curriculum"]
    old = cur["old_starts"].numpy() if "old_starts" in cur else np.empty((0, 5))
    starts = cur["starts"].numpy()
    spec = barc_bench.load_spec(cfg["run"]["task"])
    goal = goal_for_seed(spec, cfg["run"]["seed"])
    task = barc_bench.make(spec.id, goal=goal).unwrapped.task
    test = task.test_starts()
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines() if line.strip()]
    out = {
        "seed": cfg["run"]["seed"],
        "iterations": len(rows),
        "final": rows[-1]["test_success"],
        "best": max(r["test_success"] for r in rows),
        "selected": len(old),
    }
    if len(old) == 0:
        return out
    dpos = cKDTree(old[:, :2]).query(test[:, :2])[0]
    near = []
    for s in test:
        d = np.abs(
            np.column_stack([old[:, 0] - s[0], old[:, 1] - s[1], wrap_angle(old[:, 2] - s[2]), old[:, 3] - s[3]])
        )
        near.append(bool(np.any(np.all(d <= NEAR, axis=1))))
    radius = np.hypot(old[:, 0], old[:, 1])
    out.update(
        covered=float(np.mean(near)),
        dist=float(np.median(dpos)),
        reach=float(np.median(radius)),
        reach90=float(np.percentile(radius, 90)),
        at_rest=float(np.mean(np.abs(old[:, 3]) < 0.1)),
    )
    if cfg["run"]["curriculum"] == "barc":
        brs = expand_backwards(from_spec(spec), starts)
        out["in_brs"] = float(np.mean(brs.contains(test)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=HERE.parent.parent / "runs" / "car_study")
    ap.add_argument("--out", type=Path, default=HERE / "coverage.md")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these experiment folders of --root (default: all)")
    args = ap.parse_args()
    lines = [
        "| experiment | seed | iterations | final (best) test success | selected starts | test starts covered "
        "| median distance to a selected start (m) | selected starts' distance from the goal, median / p90 (m) "
        "| selected at rest | test starts in the last BRS |",
        "|---|---:|---:|---|---:|---:|---:|---|---:|---:|",
    ]
    folders = sorted(p for p in args.root.iterdir() if p.is_dir() and not p.name.startswith("quad_"))
    unknown = sorted(set(args.only or []) - {p.name for p in folders})
    if unknown:
        ap.error(f"--only: no car experiment folder {unknown} under {args.root}")
    for exp in [p for p in folders if args.only is None or p.name in args.only]:
        for run in sorted(exp.glob("seed*")):
            s = seed_stats(run)
            if s is None or "covered" not in s:
                continue
            lines.append(
                f"| {exp.name} | {s['seed']} | {s['iterations']} | {s['final']:.2f} ({s['best']:.2f}) | "
                f"{s['selected']} | {s['covered']:.2f} | {s['dist']:.2f} | {s['reach']:.2f} / "
                f"{s['reach90']:.2f} | {s['at_rest']:.2f} | "
                f"{'-' if 'in_brs' not in s else format(s['in_brs'], '.2f')} |"
            )
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
