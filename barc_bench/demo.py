"""The main job (``barc-bench demo``): a short BaRC run on the car (learning curve, leaderboard rows, a video
of its rollouts), then a video of a published, verified BaRC policy that solves the car."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from barc_bench.experiment.logrow import LogRow

DEMO_MARKER = ".barc-bench-demo"  # written into a demo folder; --fresh deletes only folders that hold it
DEMO_LOCK = ".demo.lock"  # flock of the demo writing the folder; --fresh takes it before deleting anything
PUBLISHED_METHOD = "barc"  # the demo's second video: a published, verified policy of this method that solved


@dataclass
class Demo:
    """The demo's settings (the CLI's options, same defaults)."""

    out: Path = Path("runs/demo")
    task: str = "barc_bench/Car-v0"
    seeds: list[int] = field(default_factory=lambda: [0, 1])
    max_iters: int = 3
    ppo_iters: int = 5
    max_rounds: int = 2
    run_video_starts: int = 1
    video_starts: int = 3
    published: bool = True
    fresh: bool = False
    threads: int = 1


def published_for(task: str) -> tuple[str, Any] | None:
    """(task id, Published) of the best verified solved BaRC record of ``task``, else of another task of the same
    kind with committed records (e.g. the released profile's car), else None."""
    from barc_bench.benchmark.published import solved_verified
    from barc_bench.spec import all_specs, load_spec

    spec = load_spec(task)
    others = [s.id for s in all_specs().values() if s["task"]["kind"] == spec["task"]["kind"] and s.id != spec.id]
    for candidate in [spec.id, *others]:
        try:
            pub = solved_verified(candidate, PUBLISHED_METHOD)
        except FileNotFoundError:  # no committed records of that task
            continue
        if pub is not None:
            return candidate, pub
    return None


def tally(outcomes: list[str]) -> int:
    return sum(o == "success" for o in outcomes)


def _check(d: Demo) -> None:
    out = d.out
    if out.is_symlink():
        raise ValueError(f"{out} is a symbolic link; pass the folder it points to ({out.resolve()})")
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / DEMO_MARKER).is_file():
        raise ValueError(f"{out} holds files that are not a barc-bench demo; choose another --out")
    for name in ("run_video_starts", "video_starts"):
        if getattr(d, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(d, name)}")


def run_demo(d: Demo) -> int:
    """The whole demo into ``d.out`` (a demo folder, locked while it runs)."""
    from barc_bench.experiment.rundir import FolderLock

    d = Demo(**{**d.__dict__, "out": Path(d.out)})
    _check(d)
    print(
        f"demo: BaRC on {d.task}, seeds {d.seeds} trained together, {d.max_iters} outer iterations of "
        f"at most {d.max_rounds} x {d.ppo_iters} PPO iterations (a smoke-sized budget, not the paper's)",
        flush=True,
    )
    d.out.mkdir(parents=True, exist_ok=True)
    # Held until the demo ends: a second demo (with --fresh or not) stops here, before deleting anything.
    with FolderLock(d.out / DEMO_LOCK, f"{d.out}: another barc-bench demo is running in this folder"):
        if d.fresh:
            _delete_unheld(d.out)
        (d.out / DEMO_MARKER).write_text("written by barc-bench demo; --fresh may delete this folder\n")
        runs, logs = _train(d)
        records, short = _score_and_render(d, runs)
        published = _render_published(d) if d.published else None
        _report(d, records, logs, short, published)
    return 0


def _delete_unheld(out: Path) -> None:
    """Empty the demo folder ``out`` (its demo lock aside), unless a process holds the lock of a run folder
    in it (a ``train`` or ``train --resume`` into it): then nothing is deleted. The run folders' locks are held
    while their folders go, so no trainer can start in between."""
    from barc_bench.experiment.member import LOCK_NAME
    from barc_bench.experiment.rundir import FolderLock

    held = []
    try:
        for lock in sorted(out.rglob(LOCK_NAME)):
            busy = f"{lock.parent}: a barc-bench process is training in this run folder; --fresh deleted nothing"
            held.append(FolderLock(lock, busy).acquire())
        for entry in out.iterdir():
            if entry.name != DEMO_LOCK:
                shutil.rmtree(entry) if entry.is_dir() and not entry.is_symlink() else entry.unlink()
    finally:
        for lock in held:
            lock.release()


def _train(d: Demo) -> tuple[list[Path], list[list[LogRow]]]:
    from barc_bench.experiment.runner import Population, RunConfig, population_dirs

    runs = population_dirs(d.out / "run", d.seeds)
    cfgs = [
        RunConfig(
            task=d.task,
            curriculum="barc",
            seed=s,
            max_iters=d.max_iters,
            curriculum_config={"ppo_iters": d.ppo_iters, "max_rounds": d.max_rounds},
            threads=d.threads,
        )
        for s in d.seeds
    ]
    population = Population(runs, cfgs, resume=True)
    try:
        logs = population.run()
    finally:
        population.close()
    return runs, logs


def _score_and_render(d: Demo, runs: list[Path]) -> tuple[list[dict], tuple[str, list[str]]]:
    """The learning curve, each seed's leaderboard row, and the video of the first seed's rollouts."""
    from barc_bench.benchmark.scoring import evaluate_run
    from barc_bench.viz.curves import plot_runs
    from barc_bench.viz.watch import write_video

    print("demo: 1/4 drawing the learning curve ...", flush=True)
    (curve,) = plot_runs([d.out / "run"], d.out)
    shutil.move(curve, d.out / "curve.png")
    print("demo: 2/4 evaluating each seed on the protocol's test starts (leaderboard rows) ...", flush=True)
    records = [evaluate_run(r, results_dir=d.out / "results") for r in runs]
    n = d.run_video_starts
    print(f"demo: 3/4 rendering seed {d.seeds[0]}'s rollouts from {n} test start{'s' * (n > 1)} ...")
    short = write_video(str(runs[0]), str(d.out / "rollouts.mp4"), starts=n, say_prefix="demo: video")
    return records, short


def _render_published(d: Demo) -> tuple[Any, str, list[str]] | None:
    """The video of the best published, verified BaRC policy that solved (None: none is committed)."""
    from barc_bench.viz.watch import write_video

    found = published_for(d.task)
    if found is None:
        print(f"demo: 4/4 skipped: no verified, solved {PUBLISHED_METHOD} record of the car is committed")
        return None
    task_id, published = found
    rec = published.record
    print(
        f"demo: 4/4 rendering the published {rec['method']} policy ({task_id}, seed {rec['seed']}, "
        f"{published.run_dir}) from its first {d.video_starts} test starts ...",
        flush=True,
    )
    video, outcomes = write_video(
        str(published.run_dir),
        str(d.out / "published.mp4"),
        iteration=published.iteration,
        starts=d.video_starts,
        say_prefix="demo: video",
    )
    return published, video, outcomes


def _report(d: Demo, records: list[dict], logs: list[list[LogRow]], short: tuple, published: tuple | None) -> None:
    print("demo: done.")
    print(f"demo: learning curve {d.out / 'curve.png'}")
    for rec in records:
        print(
            f"demo: leaderboard row ({rec['method']}, seed {rec['seed']}, success {rec['success_rate']:.3f}) "
            f"in {d.out / 'results'}"
        )
    for s, rows in zip(d.seeds, logs, strict=True):
        print(
            f"demo: the short run, seed {s}: {len(rows)} outer iteration{'s' * (len(rows) != 1)}, "
            f"{rows[-1]['frames']} frames, test "
            f"success {rows[-1]['test_success']:.3f} (a smoke-sized budget: not expected to solve)"
        )
    video, outcomes = short
    print(
        f"demo: video {video}: seed {d.seeds[0]} of the short run, "
        f"{tally(outcomes)} of {len(outcomes)} test starts reached the goal"
    )
    if published is not None:
        pub, video, outcomes = published
        rec = pub.record
        print(
            f"demo: video {video}: the published {rec['method']} policy ({rec['task']}, "
            f"seed {rec['seed']}, after {pub.iteration + 1} outer iterations), {tally(outcomes)} of "
            f"{len(outcomes)} test starts reached the goal; its verified record: success "
            f"{rec['success_rate']:.3f} on all {rec['n_test_starts']} test starts"
        )
