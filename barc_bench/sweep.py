"""``barc-bench sweep``: one population (all seeds of one task and curriculum, trained together in one
process, ``barc-bench train --seeds``) per (task, curriculum), spread over a local process pool; every
population is resumable, so a sweep run again continues where it stopped and skips finished runs."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from barc_bench.spec import load_spec


def population_root(root: str | Path, task: str, curriculum: str) -> Path:
    """``ROOT/<task name>/<curriculum>``: holds the population's run folders ``seed<k>``."""
    return Path(root) / load_spec(task).name / curriculum


def run_dir(root: str | Path, task: str, curriculum: str, seed: int) -> Path:
    return population_root(root, task, curriculum) / f"seed{seed}"


def _command(args: argparse.Namespace, task: str, curriculum: str) -> list[str]:
    cmd = [sys.executable, "-m", "barc_bench.cli", "train", "--task", task, "--curriculum", curriculum,
           "--seeds", ",".join(str(s) for s in args.seeds), "--out", str(population_root(args.out, task, curriculum)),
           "--resume", "--threads", str(args.threads or 1), "--ppo", json.dumps(args.ppo or {}),
           "--curriculum-config", json.dumps(args.curriculum_config or {})]
    for flag, value in (("--max-iters", args.max_iters), ("--max-frames", args.max_frames)):
        if value is not None:
            cmd += [flag, str(value)]
    if args.stop_when_solved is False:
        cmd.append("--no-stop-when-solved")
    return cmd


def sweep(args: argparse.Namespace) -> int:
    if len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds lists a seed twice: {args.seeds}")
    jobs = [(t, c) for t in args.tasks for c in args.curricula]
    names = [(load_spec(t).name, c) for t, c in jobs]  # unknown ids fail before anything starts
    if len(set(names)) != len(names):
        raise ValueError(f"--tasks names a task twice: {args.tasks}")

    def one(job):
        task, curriculum = job
        out = population_root(args.out, task, curriculum)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "train.out", "a") as log:
            rc = subprocess.call(_command(args, task, curriculum), stdout=log, stderr=subprocess.STDOUT)
        print(f"{'done' if rc == 0 else f'FAILED (exit {rc})'}: {out} (seeds {args.seeds})", flush=True)
        return rc

    print(f"sweep: {len(jobs)} populations of {len(args.seeds)} seeds, {args.workers} at a time, under {args.out}",
          flush=True)
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        codes = list(pool.map(one, jobs))
    failed = sum(rc != 0 for rc in codes)
    print(f"sweep: {len(jobs) - failed} done, {failed} failed", flush=True)
    return 1 if failed else 0
