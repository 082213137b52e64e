"""The reference result: BaRC on the car as the authors' code ran it, at 15 protocol seeds, in two named
configurations told apart on the board.

- ``barc-released``: the released profile (the released sampler, the released selected-fraction pass test
  with no round cap, ppo1's learner), on ``barc_bench/CarReleased-v1``.
- ``barc-reference``: the same with Algorithm 1's pass test (Evaluate(rho) >= C_pass, at most 10 rounds).
- The paper's mismatch experiment (velocity noise, control bias, oversteer) on the released car, with
  ``barc-reference`` against ``random-released`` and ``none-released`` (the baselines with the same learner).
  The variants' protocols list ten seeds: every job trains all ten (seeds 0-4 of every job first, then 5-9),
  since the board ranks a method only at the protocol's seed count and the claim ("BaRC has the highest
  success", Holm-corrected one-sided Mann-Whitney tests, ``barc_bench/paper/rules.py``) reads "in progress"
  until every protocol seed has finished. The claims table reads them at ten seeds only.

Every job trains ``--portable`` at its task's protocol budget from the start (one budget, no extension), so
each seed's record can be retrained bit for bit on any CPU. The runs live outside the repository
(``--root``); a killed run resumes where it stopped (the same command again). Train from a git worktree of a
fixed commit (``config.json``'s ``starts`` records the commit of every start and resume).

Usage::

    python studies/reference/experiments.py list
    python studies/reference/experiments.py run --root /work/runs/reference --only car_reference [--seeds 0-7]
    python studies/reference/experiments.py status --root /work/runs/reference
    python studies/reference/experiments.py publish --root /work/runs/reference --only car_reference

``publish`` puts finished jobs on the board the benchmark's one way (:func:`barc_bench.benchmark.publish.publish`)
into ``leaderboard/runs/reference/<Task>/<method>``, where the claims read them (``runs = "runs/reference"`` in
``barc_bench/paper/barc.toml``); a job with a seed still training is refused whole.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from barc_bench.cli import seeds_arg
from barc_bench.experiment.job import Job
from barc_bench.experiment.sweep import run_queue

CAR = "barc_bench/CarReleased-v1"
JOBS: dict[str, Job] = {
    "car_reference": Job(CAR, "barc-reference", portable=True, what="Algorithm 1's pass test in the released profile"),
    "car_released": Job(CAR, "barc-released", portable=True, what="the released profile"),
    # the reference's 10-round cap binds on some seeds (stages of 10 rounds that did not pass): Algorithm 1
    # exactly, with no cap, on the same seeds
    "car_algorithm1": Job(CAR, "barc-algorithm1", portable=True, what="Algorithm 1's pass test with no round cap"),
}
# a modern teacher beside BaRC, random and none: ALP-GMM at each task's protocol seeds and budget (its
# defaults are Portelas et al.'s: barc_bench/curricula/alpgmm.py)
for task in ("barc_bench/Car-v0", CAR, "barc_bench/PlanarQuad-v0"):
    JOBS[f"alpgmm_{task.split('/')[1].split('-')[0]}"] = Job(task, "alp-gmm", portable=True, what=f"ALP-GMM on {task}")
# the paper's robustness claims (Fig. 5) under the reference configuration, against the baselines with the same
# learner: the protocol's ten seeds of every job, 0-4 of each variant first (module docstring)
for variant in ("VelocityNoise", "ControlBias", "Oversteer"):
    for method in ("barc-reference", "random-released", "none-released"):
        JOBS[f"mismatch_{variant}_{method}"] = Job(
            f"barc_bench/CarReleased{variant}-v0", method, portable=True, what=f"{method} under {variant}"
        )


def status(root: Path) -> list[str]:
    """One line per seed: outer iterations, frames, best and last test success, and whether it has finished;
    then one line per started job: how many seeds solved, finished unsolved, and are still open."""
    from barc_bench.benchmark.publish import is_finished
    from barc_bench.experiment.rundir import read_log

    lines, totals = [], []
    for name, job in JOBS.items():
        solved, unsolved, open_ = [], [], []
        for seed in job.seed_list():
            run = job.run_dir(root, seed)
            rows = read_log(run, missing_ok=True, live=True)
            if not rows:
                lines.append(f"{name} seed {seed}: not started")
                open_.append(seed)
                continue
            best = max(r["test_success"] for r in rows)
            finished = is_finished(run)
            (solved if any(r["solved"] for r in rows) else unsolved if finished else open_).append(seed)
            lines.append(
                f"{name} seed {seed}: {len(rows)} outer iterations, {rows[-1]['frames'] / 1e6:.2f} M frames, "
                f"best {best:.2f}, last {rows[-1]['test_success']:.2f}, rounds max {max(r['rounds'] for r in rows)}"
                f" ({'finished' if finished else 'running or stopped'})"
            )
        if solved or unsolved or len(open_) < len(job.seed_list()):
            totals.append(
                f"{name}: {len(job.seed_list())} seeds, solved {solved}, finished unsolved {unsolved}, open {open_}"
            )
    return lines + totals


REPO = Path(__file__).resolve().parents[2]


def publish(names: list[str], root: Path, repo: Path = REPO) -> int:
    """Publish the finished jobs ``names`` from ``root`` onto the board (config, log and the published policies
    of every seed, one record per final policy; then verify and rebuild the page). Refuses a job with a seed
    still training. Returns the number of records that do not verify."""
    from barc_bench.benchmark.publish import is_finished
    from barc_bench.benchmark.publish import publish as publish_jobs

    jobs = []
    for name in names:
        job = JOBS[name]
        open_seeds = [s for s in job.seed_list() if not is_finished(job.run_dir(root, s))]
        if open_seeds:
            raise SystemExit(f"{name}: seeds {open_seeds} have not finished (under {root}); nothing published")
        jobs.append(job)
    return publish_jobs(jobs, root, repo / "leaderboard", "runs/reference", repo)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["list", "run", "status", "publish"])
    ap.add_argument("--only", nargs="*", help="job names (default: all, in order)")
    ap.add_argument("--seeds", type=seeds_arg, help="a subset of the jobs' seeds, e.g. 0-7 (default: all of them)")
    ap.add_argument("--root", type=Path, default=Path("/work/runs/reference"))
    args = ap.parse_args()
    names = args.only or list(JOBS)
    unknown = [n for n in names if n not in JOBS]
    if unknown:
        ap.error(f"unknown jobs {unknown}; choose from {list(JOBS)}")
    if args.action == "status":
        print("\n".join(status(args.root)))
        return 0
    if args.action == "publish":
        if not args.only:
            ap.error("publish takes --only JOB [JOB ...]: the finished jobs to put on the board")
        return 1 if publish(names, args.root) else 0
    from barc_bench.benchmark.publish import is_finished

    commands = {}
    for n in names:
        seeds = JOBS[n].seed_list()
        if args.seeds:
            seeds = [s for s in args.seeds if s in seeds]
        if args.action == "run":  # finished seeds stay as they are (a restored one has no checkpoint)
            seeds = [s for s in seeds if not is_finished(JOBS[n].run_dir(args.root, s))]
            if not seeds:
                continue
        commands[n] = JOBS[n].command(args.root, seeds=seeds)
    if args.action == "list":
        for n, argv in commands.items():
            print(n, " ".join(argv))
        return 0
    return run_queue(commands, args.root)


if __name__ == "__main__":
    sys.exit(main())
