"""``barc-bench sweep``: one population (all seeds of one task and curriculum, trained together in one
process, ``barc-bench train --seeds``) per (task, curriculum).

Launchers:

- ``local`` (default): a pool of ``--workers`` processes on this machine.
- ``ray``: every population is a Ray task with ``--threads`` CPUs, on a local Ray instance started for the
  sweep (``--workers`` CPUs), or on a running cluster (``--address auto`` or ``ray://...``). ``--out`` must be
  storage every node sees. A task whose process dies (a killed worker, a lost node) is retried up to
  ``--retries`` times and resumes from the population's checkpoints.

Every population is resumable, so a sweep run again continues where it stopped and skips finished runs.
Progress: one line per job state change (``sweep.jsonl`` in each population folder records them), and on a
terminal (both launchers) a bar of frames done against the frame budget.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from barc_bench.spec import load_spec

LAUNCHERS = ("local", "ray")
Jobs = Sequence[tuple[str, str]]  # the populations of a sweep: (task, curriculum) pairs


@dataclass
class SweepSettings:
    """What a sweep trains every population with (``barc-bench sweep``'s options; ``reproduce`` fills it from
    its own): the seeds, the root folder, the launcher, and the run settings each population's
    ``barc-bench train`` gets."""

    seeds: list[int]
    out: str = "runs"
    workers: int = 2
    launcher: str = "local"
    address: str | None = None
    retries: int = 3
    threads: int | None = None
    ppo: dict[str, Any] | None = None
    curriculum_config: dict[str, Any] | None = None
    max_iters: int | None = None
    max_frames: int | None = None
    stop_when_solved: bool | None = None

    def __post_init__(self) -> None:
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds lists a seed twice: {self.seeds}")
        if self.launcher not in LAUNCHERS:
            raise ValueError(f"--launcher must be one of {LAUNCHERS}, got {self.launcher!r}")
        if self.address and self.launcher != "ray":
            raise ValueError("--address needs --launcher ray")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers!r}")
        if not isinstance(self.retries, int) or self.retries < 0:
            raise ValueError(f"--retries must be 0 or more, got {self.retries!r}")


def population_root(root: str | Path, task: str, curriculum: str) -> Path:
    """``ROOT/<task name>/<curriculum>``: holds the population's run folders ``seed<k>``."""
    return Path(root) / load_spec(task).name / curriculum


def run_dir(root: str | Path, task: str, curriculum: str, seed: int) -> Path:
    return population_root(root, task, curriculum) / f"seed{seed}"


def run_queue(commands: dict[str, list[str]], root: Path, stop_on_failure: bool = True) -> int:
    """Run named ``barc-bench`` command lines one after the other, each writing ``root/<name>/train.out`` (the
    queue of a study on one core; each command resumes where a killed one stopped). Returns the first non-zero
    exit code (and stops there with ``stop_on_failure``), else 0."""
    first = 0
    for name, argv in commands.items():
        out = root / name
        out.mkdir(parents=True, exist_ok=True)
        print(f"{name}: {' '.join(argv)}", flush=True)
        with open(out / "train.out", "a") as log:
            rc = subprocess.call(argv, stdout=log, stderr=subprocess.STDOUT)
        print(f"{name}: exit {rc}", flush=True)
        first = first or rc
        if rc and stop_on_failure:
            break
    return first


def train_command(
    task: str,
    curriculum: str,
    seeds: list[int] | str,
    out: str | Path,
    *,
    threads: int = 1,
    ppo: dict[str, Any] | None = None,
    curriculum_config: dict[str, Any] | None = None,
    max_iters: int | None = None,
    max_frames: int | None = None,
    stop_when_solved: bool = True,
    portable: bool = False,
) -> list[str]:
    """The ``barc-bench train --resume`` command line that trains one population into ``out``
    (``out/seed<k>``); ``seeds`` is a list or a seed string such as ``"0-4"``."""
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "train",
        "--task",
        task,
        "--curriculum",
        curriculum,
        "--seeds",
        seeds if isinstance(seeds, str) else ",".join(str(s) for s in seeds),
        "--out",
        str(out),
        "--resume",
        "--threads",
        str(threads),
        "--ppo",
        json.dumps(ppo or {}),
        "--curriculum-config",
        json.dumps(curriculum_config or {}),
    ]
    for flag, value in (("--max-iters", max_iters), ("--max-frames", max_frames)):
        if value is not None:
            cmd += [flag, str(value)]
    if not stop_when_solved:
        cmd.append("--no-stop-when-solved")
    if portable:
        cmd.append("--portable")
    return cmd


def _command(args: SweepSettings, task: str, curriculum: str) -> list[str]:
    return train_command(
        task,
        curriculum,
        args.seeds,
        population_root(args.out, task, curriculum),
        threads=args.threads or 1,
        ppo=args.ppo,
        curriculum_config=args.curriculum_config,
        max_iters=args.max_iters,
        max_frames=args.max_frames,
        stop_when_solved=args.stop_when_solved is not False,
    )


def _die_with_parent() -> None:
    """In the training process: die when the launching process dies (no orphan keeps the run locked)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_job(cmd: list[str], out: str) -> int:
    """One population: the training process, its output appended to ``OUT/train.out``; job events go to
    ``OUT/sweep.jsonl``. Returns the exit code."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    _event(folder, "running", pid=os.getpid(), host=os.uname().nodename)
    with open(folder / "train.out", "a") as log:
        rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
    _event(folder, "done" if rc == 0 else "failed", exit=rc)
    return rc


def failure_reason(out: str | Path) -> str:
    """The last line a failed population's training printed (``OUT/train.out``): its one-line error."""
    path = Path(out) / "train.out"
    if not path.is_file():
        return "no train.out"
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - 4096))
        lines = [line.strip() for line in f.read().decode(errors="replace").splitlines() if line.strip()]
    return lines[-1] if lines else f"nothing in {path}"


def _event(folder: Path, state: str, **extra: Any) -> None:
    with open(folder / "sweep.jsonl", "a") as f:
        f.write(json.dumps({"time": time.time(), "state": state, **extra}) + "\n")


def _frames(args: SweepSettings, jobs: Jobs) -> tuple[int, int]:
    """Frames done (from the run folders' logs) and the frame budget of the whole sweep."""
    done = budget = 0
    for task, curriculum in jobs:
        spec = load_spec(task)
        per_seed = args.max_frames if args.max_frames is not None else spec["protocol"]["max_frames"]
        for seed in args.seeds:
            budget += per_seed
            log = run_dir(args.out, task, curriculum, seed) / "log.jsonl"
            if log.is_file():
                lines = [line for line in log.read_text().splitlines() if line.strip()]
                try:
                    done += min(json.loads(lines[-1])["frames"], per_seed) if lines else 0
                except (json.JSONDecodeError, KeyError):
                    pass
    return done, budget


def sweep(args: SweepSettings, tasks: list[str], curricula: list[str]) -> int:
    """Train one population per (task, curriculum) of ``tasks`` x ``curricula``; returns 1 if any failed."""
    names = [load_spec(t).name for t in tasks]  # unknown ids fail before anything starts
    if len(set(names)) != len(names):
        raise ValueError(f"--tasks names a task twice: {tasks}")
    return launch(args, [(t, c) for t in tasks for c in curricula])


def launch(args: SweepSettings, jobs: list[tuple[str, str]]) -> int:
    """Train the populations ``jobs`` ((task, curriculum) pairs) with the settings of ``args`` (those of
    ``barc-bench sweep``); returns 1 if any failed."""
    launcher = args.launcher
    names = [(load_spec(t).name, c) for t, c in jobs]  # unknown ids fail before anything starts
    if len(set(names)) != len(names):
        raise ValueError(f"a (task, curriculum) population is listed twice: {names}")
    print(
        f"sweep: {len(jobs)} populations of {len(args.seeds)} seeds ({launcher} launcher) under {args.out}", flush=True
    )
    if launcher == "local":
        codes = _run_local(args, jobs)
    else:
        codes = _run_ray(args, jobs)
    failed = sum(rc != 0 for rc in codes)
    print(f"sweep: {len(jobs) - failed} done, {failed} failed", flush=True)
    return 1 if failed else 0


def _run_local(args: SweepSettings, jobs: Jobs) -> list[int]:
    import threading

    bar = _frames_bar(args, jobs)
    say = (lambda line: bar.write(line)) if bar is not None else (lambda line: print(line, flush=True))

    def one(job: tuple[str, str]) -> int:
        task, curriculum = job
        out = population_root(args.out, task, curriculum)
        say(f"running: {out} (seeds {args.seeds})")
        rc = run_job(_command(args, task, curriculum), str(out))
        say(f"done: {out}" if rc == 0 else f"FAILED (exit {rc}): {out}: {failure_reason(out)}")
        return rc

    stop = threading.Event()

    def watch() -> None:  # the children write their logs; the bar follows the frames they report
        while not stop.wait(2.0):
            bar.n = _frames(args, jobs)[0]
            bar.refresh()

    watcher = threading.Thread(target=watch, daemon=True) if bar is not None else None
    if watcher is not None:
        watcher.start()
    try:
        with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
            return list(pool.map(one, jobs))
    finally:
        stop.set()
        if bar is not None:
            if watcher is not None:
                watcher.join()
            bar.n = _frames(args, jobs)[0]
            bar.close()


def _frames_bar(args: SweepSettings, jobs: Jobs) -> Any:
    """A tqdm bar of frames done against the sweep's frame budget, on stderr when it is a terminal (else None)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    done, budget = _frames(args, jobs)
    return tqdm(total=budget, initial=done, unit="frames", unit_scale=True, desc="sweep", file=sys.stderr)


def _run_ray(args: SweepSettings, jobs: Jobs) -> list[int]:
    try:
        import ray
    except ImportError:
        raise ValueError("--launcher ray needs Ray: pip install 'barc-bench[ray]'") from None

    if args.address:
        ray.init(address=args.address, log_to_driver=False)
    else:
        ray.init(num_cpus=max(1, args.workers), include_dashboard=False, log_to_driver=False)
    try:
        task_fn = ray.remote(num_cpus=args.threads or 1, max_retries=args.retries, retry_exceptions=True)(_ray_job)
        futures: dict[Any, tuple[str, str, Path]] = {}  # the Ray task of each population
        for task, curriculum in jobs:
            out = population_root(args.out, task, curriculum)
            out.mkdir(parents=True, exist_ok=True)
            futures[task_fn.remote(_command(args, task, curriculum), str(out))] = (task, curriculum, out)
            print(f"submitted: {out} (seeds {args.seeds})", flush=True)
        return _watch(args, jobs, futures)
    finally:
        ray.shutdown()


def _ray_job(cmd: list[str], out: str) -> int:
    rc = run_job(cmd, out)
    if rc != 0:
        raise RuntimeError(f"{out}: training exited with {rc}")  # Ray retries; the retry resumes
    return rc


def _watch(args: SweepSettings, jobs: Jobs, futures: dict[Any, tuple[str, str, Path]]) -> list[int]:
    """Wait for the Ray tasks; print each job state change (from ``sweep.jsonl``) and a progress bar."""
    import ray

    seen = {out: 0 for _, _, out in futures.values()}
    codes: dict[Path, int] = {}
    bar = _frames_bar(args, jobs)
    pending = list(futures)
    while pending:
        ready, pending = ray.wait(pending, timeout=2.0)
        for out in seen:
            events = (out / "sweep.jsonl").read_text().splitlines() if (out / "sweep.jsonl").is_file() else []
            for line in events[seen[out] :]:
                e = json.loads(line)
                print(f"{e['state']}: {out}" + (f" (exit {e['exit']})" if "exit" in e else ""), flush=True)
            seen[out] = len(events)
        for ref in ready:
            out = futures[ref][2]
            try:
                codes[out] = ray.get(ref)
            except Exception as exc:  # retries exhausted
                print(f"FAILED: {out} ({type(exc).__name__})", flush=True)
                codes[out] = 1
        if bar is not None:
            bar.n = _frames(args, jobs)[0]
            bar.refresh()
    if bar is not None:
        bar.close()
    return [codes[out] for _, _, out in futures.values()]
