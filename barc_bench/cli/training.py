"""``barc-bench`` commands that train: train, sweep, reproduce, demo."""

from __future__ import annotations

import argparse

from barc_bench.cli import _ARGV, CURRICULA, RUN_SETTINGS, add_run_args, add_train_args, command, seeds_arg


@command("train", f"train one run: a curriculum ({', '.join(CURRICULA)}) around PPO on a task")
def _train(p: argparse.ArgumentParser):
    add_train_args(p)

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        seeds = args.seeds if args.seeds is not None else [0 if args.seed is None else args.seed]
        if args.tensorboard:  # before any training: a missing package fails at once
            from barc_bench.experiment.logexport import require_tensorboard

            require_tensorboard()
        from barc_bench.experiment.runner import RunConfig, population_dirs
        from barc_bench.experiment.training import train

        outs = population_dirs(args.out, seeds) if args.seeds is not None else [args.out]
        from barc_bench.experiment import portable

        if (args.portable or (args.resume and portable.stored_portable(outs))) and portable.problems():
            return portable.rerun_pinned(_ARGV)
        tb = Path(args.tensorboard) if args.tensorboard else None
        settings = {k: getattr(args, k) for k in RUN_SETTINGS}
        cfgs = [
            RunConfig(
                task=args.task,
                curriculum=args.curriculum,
                seed=s,
                stop_when_solved=args.stop_when_solved,
                portable=args.portable,
                **settings,
            )
            for s in seeds
        ]
        dirs = None if tb is None else ([tb / f"seed{s}" for s in seeds] if args.seeds is not None else [tb])
        results = train(outs, cfgs, args.resume, args.allow_config_change, dirs)
        if tb is not None:
            print(f"tensorboard: {args.tensorboard} (tensorboard --logdir {args.tensorboard})")
        for out, (rows, solved_at) in zip(outs, results, strict=True):
            if rows:
                last = rows[-1]
                print(
                    f"{out}: {len(rows)} iterations, {last['frames']} frames, test success "
                    f"{last['test_success']:.3f}, solved: {solved_at}"
                )
        return 0

    return run


@command("sweep", "train one population of seeds per (task, curriculum), on local processes or Ray; resumable")
def _sweep(p: argparse.ArgumentParser):
    p.add_argument("--tasks", nargs="+", required=True, help="task ids or names")
    p.add_argument("--curricula", nargs="+", required=True, choices=list(CURRICULA))
    p.add_argument("--seeds", type=seeds_arg, default=[0], help="seeds of every population, e.g. 0-4")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="populations trained at once (local: processes; ray: CPUs of the local Ray instance)",
    )
    p.add_argument(
        "--launcher",
        choices=["local", "ray"],
        default="local",
        help="local processes, or Ray tasks (pip install 'barc-bench[ray]')",
    )
    p.add_argument("--address", help="with --launcher ray: join this cluster ('auto': the running one)")
    p.add_argument("--retries", type=int, default=3, help="with --launcher ray: re-runs of a population that died")
    p.add_argument("--out", default="runs", help="root folder: OUT/<task>/<curriculum>/seed<k>")
    add_run_args(p)

    def run(args: argparse.Namespace) -> int:
        from barc_bench.experiment.sweep import SweepSettings, sweep

        names = ("seeds", "out", "workers", "launcher", "address", "retries", *RUN_SETTINGS, "stop_when_solved")
        return sweep(SweepSettings(**{k: getattr(args, k) for k in names}), args.tasks, args.curricula)

    return run


@command(
    "reproduce",
    "one paper experiment on the full protocol: train the grid (resumable), evaluate, verify, "
    "rebuild the leaderboard page, figures and claims table",
)
def _reproduce(p: argparse.ArgumentParser):
    from barc_bench.paper.spec import load_paper  # light: torch is imported only by its runners

    exps = load_paper(claims=False).experiments
    p.add_argument("experiment", choices=list(exps), help="; ".join(f"{k}: {e.what}" for k, e in exps.items()))
    p.add_argument("--out", default="runs/reproduce", help="root of the grid's run folders (with checkpoints)")
    p.add_argument(
        "--board",
        default="leaderboard",
        help="leaderboard folder: runs/reproduce (published runs), results, figures, claims.md",
    )
    p.add_argument("--root", help="folder the records' run_dir fields start from (default: the board's parent)")
    p.add_argument("--seeds", type=seeds_arg, help="seeds (default: the experiment's, from the task spec)")
    p.add_argument("--methods", nargs="+", help="only these curricula of the experiment (default: all)")
    p.add_argument("--workers", type=int, default=1, help="populations trained at once")
    p.add_argument("--launcher", choices=["local", "ray"], default="local", help="local processes, or Ray tasks")
    p.add_argument("--address", help="with --launcher ray: join this cluster")
    p.add_argument("--retries", type=int, default=3, help="with --launcher ray: re-runs of a population that died")
    p.add_argument(
        "--no-train",
        dest="train",
        action="store_false",
        help="only publish, evaluate, verify and rebuild the page, figures and claims",
    )
    p.add_argument("--no-verify", dest="verify", action="store_false", help="skip barc-bench verify --update")
    p.add_argument("--no-brs", dest="brs", action="store_false", help="skip the BRS evolution figure")
    add_run_args(p)
    p.set_defaults(threads=1)

    def run(args: argparse.Namespace) -> int:
        from dataclasses import fields

        from barc_bench.paper.reproduce import ReproduceSettings, reproduce

        return reproduce(ReproduceSettings(**{f.name: getattr(args, f.name) for f in fields(ReproduceSettings)}))

    return run


@command(
    "demo",
    "the main job: a short BaRC run on the car (learning curve, leaderboard rows, video), then a video of a "
    "published BaRC policy that solves the car",
)
def _demo(p: argparse.ArgumentParser):
    p.add_argument("--out", default="runs/demo", help="folder for the runs, figures, result rows and video")
    p.add_argument("--task", default="barc_bench/Car-v0", help="task id or name")
    p.add_argument("--seeds", type=seeds_arg, default=[0, 1], help="seeds trained together")
    p.add_argument("--max-iters", type=int, default=3, help="outer iterations (short on purpose)")
    p.add_argument("--ppo-iters", type=int, default=5, help="PPO iterations per TrainPolicy round (paper: 20)")
    p.add_argument("--max-rounds", type=int, default=2, help="TrainPolicy rounds per outer iteration at most")
    p.add_argument("--run-video-starts", type=int, default=1, help="test starts in the short run's video")
    p.add_argument("--video-starts", type=int, default=3, help="test starts in the published policy's video")
    p.add_argument(
        "--no-published",
        dest="published",
        action="store_false",
        help="skip the video of the published, verified BaRC policy",
    )
    p.add_argument("--fresh", action="store_true", help="delete an earlier demo in --out first (only a demo folder)")
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch and MuJoCo threads (threads that wait for a core another process keeps busy slow training "
        "several-fold: with one training process beside it, the demo took 19.5 min on 2 threads, 2.0 on 1)",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.demo import Demo, run_demo

        names = ("task", "seeds", "max_iters", "ppo_iters", "max_rounds", "run_video_starts", "video_starts")
        return run_demo(
            Demo(
                out=args.out,
                published=args.published,
                fresh=args.fresh,
                threads=args.threads,
                **{k: getattr(args, k) for k in names},
            )
        )

    return run
