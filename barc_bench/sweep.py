"""``barc-bench sweep``: many runs in a local process pool; each run is a resumable ``barc-bench train``."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from barc_bench.spec import load_spec


def run_dir(root: str | Path, task: str, curriculum: str, seed: int) -> Path:
    return Path(root) / load_spec(task).name / curriculum / f"seed{seed}"


def _command(args: argparse.Namespace, task: str, curriculum: str, seed: int) -> list[str]:
    cmd = [sys.executable, "-m", "barc_bench.cli", "train", "--task", task, "--curriculum", curriculum,
           "--seed", str(seed), "--out", str(run_dir(args.out, task, curriculum, seed)), "--resume",
           "--threads", str(args.threads or 1), "--ppo", json.dumps(args.ppo),
           "--curriculum-config", json.dumps(args.curriculum_config)]
    for flag, value in (("--max-iters", args.max_iters), ("--max-frames", args.max_frames)):
        if value is not None:
            cmd += [flag, str(value)]
    if args.no_stop_when_solved:
        cmd.append("--no-stop-when-solved")
    return cmd


def sweep(args: argparse.Namespace) -> int:
    jobs = [(t, c, s) for t in args.tasks for c in args.curricula for s in args.seeds]
    for t, _, _ in jobs:
        load_spec(t)  # unknown ids fail before anything starts

    def one(job):
        task, curriculum, seed = job
        out = run_dir(args.out, task, curriculum, seed)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "train.out", "a") as log:
            rc = subprocess.call(_command(args, task, curriculum, seed), stdout=log, stderr=subprocess.STDOUT)
        print(f"{'done' if rc == 0 else f'FAILED (exit {rc})'}: {out}", flush=True)
        return rc

    print(f"sweep: {len(jobs)} runs, {args.workers} at a time, under {args.out}", flush=True)
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        codes = list(pool.map(one, jobs))
    failed = sum(rc != 0 for rc in codes)
    print(f"sweep: {len(jobs) - failed} done, {failed} failed", flush=True)
    return 1 if failed else 0
