"""``barc-bench`` command line: list tasks, train, sweep, evaluate, build the leaderboard, render videos.

Startup stays light: this module imports only the standard library and the task registry; torch, mujoco,
torchrl, matplotlib and ray are imported inside the command that needs them (``--help`` and argument errors
return at once; ``tests/test_cli.py`` checks it). Long commands show a progress bar on stderr when it
is a terminal (:mod:`barc_bench.progress`) and print one line per step otherwise. Text for people counts
outer iterations from 1; data (``log.jsonl`` rows, ``policies/iter_NNNN.pt``, records, ``--iteration``)
counts from 0.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from barc_bench.curricula import CURRICULA

Runner = Callable[[argparse.Namespace], int]
MAX_SEEDS = 256  # seeds of one population or sweep (each holds num_envs environments and a network)
# name -> (help, function that adds the sub-command's arguments and returns its runner)
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], Runner]]] = {}


def command(name: str, help: str) -> Callable[[Callable], Callable]:
    """Register a sub-command: the decorated function adds its arguments and returns the runner."""

    def wrap(fn):
        COMMANDS[name] = (help, fn)
        return fn

    return wrap


@command("tasks", "list the registered task ids with a one-line description each")
def _tasks(p: argparse.ArgumentParser):
    p.add_argument("--tag", help="only tasks with this tag (e.g. car, quad, mismatch, benchmark)")

    def run(args: argparse.Namespace) -> int:
        from barc_bench.spec import all_specs

        specs = [s for s in all_specs().values() if args.tag is None or args.tag in s["task"]["tags"]]
        if not specs:
            print(f"no task has tag {args.tag!r}", file=sys.stderr)
            return 2
        width = max(len(s.id) for s in specs)
        for s in specs:
            print(f"{s.id:<{width}}  {s['task']['description']}")
        return 0

    return run


class HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to an option's help when it has a default worth showing (not None or False) and
    the help does not state one already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        shown = default not in (None, False, argparse.SUPPRESS) and not isinstance(default, bool)
        if shown and "default" not in text and (action.option_strings or action.nargs in ("?", "*")):
            if isinstance(default, list):
                default = ",".join(map(str, default)) if default else "none"
            text += f" (default: {default})"
        return text


ITERATION_HELP = "0-based, as in log.jsonl and policies/iter_NNNN.pt; printed text counts from 1"


def _json_arg(text: str) -> dict:
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object")
    return value


def _seeds_arg(text: str) -> list[int]:
    """``0-4`` or ``0,2,5``."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            if hi - lo + 1 > MAX_SEEDS:
                raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds at once, got {hi - lo + 1} ({text!r})")
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must look like 0-4 or 0,2,5, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds must be a non-empty range of non-negative integers, got {text!r}")
    if len(seeds) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds at once, got {len(seeds)} ({text!r})")
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must differ, got {text!r}")
    return seeds


RUN_SETTINGS = ("max_iters", "max_frames", "ppo", "curriculum_config", "threads")  # options of _add_run_args


def _add_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-iters", type=int, help="outer iterations at most (default: the task's protocol)")
    p.add_argument("--max-frames", type=int, help="environment frames at most (default: the task's protocol)")
    p.add_argument(
        "--ppo",
        type=_json_arg,
        help="PPO config overrides as JSON, e.g. '{\"num_envs\": 8}' (on --resume: default the run's own)",
    )
    p.add_argument(
        "--curriculum-config", type=_json_arg, help="curriculum config overrides as JSON, e.g. '{\"ppo_iters\": 5}'"
    )
    p.add_argument("--threads", type=int, help="torch and MuJoCo threads (default: all cores)")
    p.add_argument(
        "--no-stop-when-solved",
        dest="stop_when_solved",
        action="store_const",
        const=False,
        default=None,
        help="spend the whole budget even once solved",
    )


def _add_train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="task id or name, e.g. barc_bench/Car-v0")
    p.add_argument("--curriculum", required=True, choices=list(CURRICULA))
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, help="one seed: --out is its run folder (default: seed 0)")
    seeds.add_argument(
        "--seeds",
        type=_seeds_arg,
        help="a population trained together, e.g. 0-4: --out holds one run folder seed<k> per seed",
    )
    p.add_argument("--out", required=True, help="run folder (config.json, log.jsonl, checkpoints)")
    p.add_argument("--resume", action="store_true", help="continue the run(s) in --out (starts them if absent)")
    p.add_argument(
        "--allow-config-change",
        action="store_true",
        help="on --resume, continue with PPO / curriculum settings other than the run's (recorded)",
    )
    p.add_argument(
        "--portable",
        action="store_true",
        default=None,
        help="train with CPU-independent kernels on one thread, so the run retrains bit for bit on any x86-64 "
        "CPU (slower; the process re-executes itself with the settings; on --resume: the run's own)",
    )
    p.add_argument(
        "--tensorboard",
        metavar="DIR",
        help="also write each outer iteration's log scalars as TensorBoard events to DIR (DIR/seed<k> with "
        "--seeds); needs pip install 'barc-bench[tensorboard]'",
    )
    _add_run_args(p)


@command("train", f"train one run: a curriculum ({', '.join(CURRICULA)}) around PPO on a task")
def _train(p: argparse.ArgumentParser):
    _add_train_args(p)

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
    p.add_argument("--seeds", type=_seeds_arg, default=[0], help="seeds of every population, e.g. 0-4")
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
    _add_run_args(p)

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
    p.add_argument("--seeds", type=_seeds_arg, help="seeds (default: the experiment's, from the task spec)")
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
    _add_run_args(p)
    p.set_defaults(threads=1)

    def run(args: argparse.Namespace) -> int:
        from barc_bench.paper.reproduce import reproduce

        return reproduce(args)

    return run


@command(
    "demo",
    "the main job: a short BaRC run on the car (learning curve, leaderboard rows, video), then a video of a "
    "published BaRC policy that solves the car",
)
def _demo(p: argparse.ArgumentParser):
    p.add_argument("--out", default="runs/demo", help="folder for the runs, figures, result rows and video")
    p.add_argument("--task", default="barc_bench/Car-v0", help="task id or name")
    p.add_argument("--seeds", type=_seeds_arg, default=[0, 1], help="seeds trained together")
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


@command("publish", "copy a finished run folder for the leaderboard: config, log, first, solving and final policies")
def _publish(p: argparse.ArgumentParser):
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (with its checkpoint)")
    p.add_argument("dest", metavar="DEST", help="new folder to create, e.g. leaderboard/runs/mine/Car/barc/seed0")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.experiment.rundir import publish_run

        src, dst = Path(args.run_dir), Path(args.dest)
        if not (src / "config.json").is_file():
            raise ValueError(f"{src}: not a run folder (no config.json)")
        if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
            raise ValueError(f"{dst} exists and is not an empty folder; publishing never overwrites")
        copied = publish_run(src, dst)
        print(f"publish: {dst}: config.json, log.jsonl, " + ", ".join(f"policies/{p.name}" for p in copied))
        return 0

    return run


@command("evaluate", "evaluate a run's policy on its task's protocol and append a result record (./results)")
def _evaluate(p: argparse.ArgumentParser):
    p.add_argument("run_dir", metavar="RUN_DIR", help="run folder (config.json, log.jsonl, policies/)")
    p.add_argument(
        "--iteration", type=int, help=f"outer iteration whose policy to evaluate ({ITERATION_HELP}; default: the last)"
    )
    p.add_argument(
        "--results-dir",
        help="folder of <task name>.jsonl files (default: ./results; the leaderboard: barc-bench submit)",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.results import results_path
        from barc_bench.benchmark.scoring import evaluate_run, user_results_dir

        results_dir = args.results_dir or user_results_dir()
        rec = evaluate_run(args.run_dir, iteration=args.iteration, results_dir=results_dir)
        path = results_path(results_dir, rec["task"])
        print(
            f"{rec['task']} {rec['method']} seed {rec['seed']} iteration {rec['evaluated_iteration'] + 1} "
            f"(policies/iter_{rec['evaluated_iteration']:04d}.pt): success "
            f"{rec['success_rate']:.3f}, return {rec['mean_return']:.2f} over {rec['n_test_starts']} test starts "
            f"-> {path}"
        )
        return 0

    return run


@command("evaluate-agent", "score an outside agent's barc-bench-mlp-v1 policy file and append its record (./results)")
def _evaluate_agent(p: argparse.ArgumentParser):
    p.add_argument("policy_file", metavar="POLICY", help="a barc-bench-mlp-v1 file (.npz; docs/agents.md)")
    p.add_argument("--task", required=True, help="task id or name, e.g. barc_bench/Car-v0")
    p.add_argument("--seed", type=int, required=True, help="protocol seed (the seed's goal and test starts)")
    p.add_argument("--method", required=True, help="the agent's name on the board (not barc, random or none)")
    p.add_argument("--source", required=True, help="commit or URL of the method's code")
    p.add_argument("--frames", type=int, required=True, help="environment frames trained (declared)")
    p.add_argument("--cpu-hours", type=float, help="CPU-hours of training (declared)")
    p.add_argument("--results-dir", help="folder of <task name>.jsonl files (default: ./results)")

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.agents import evaluate_agent_file

        a = args
        rec, path = evaluate_agent_file(
            a.policy_file, a.task, a.seed, a.method, a.source, a.frames, a.cpu_hours, a.results_dir
        )
        print(
            f"{rec['task']} {rec['method']} seed {rec['seed']}: success {rec['success_rate']:.3f}, return "
            f"{rec['mean_return']:.2f} over {rec['n_test_starts']} test starts -> {path}"
        )
        return 0

    return run


@command("submit", "append verified records within the protocol's budget to the leaderboard (all or nothing)")
def _submit(p: argparse.ArgumentParser):
    p.add_argument("results", nargs="+", metavar="RESULTS", help="results files or folders, e.g. results/Car.jsonl")
    p.add_argument("--board", default="leaderboard", help="leaderboard folder (results/, runs/, submissions/)")
    p.add_argument("--root", help="folder that relative run_dir / policy_file fields start from (default: here)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.benchmark.agents import submit

        return 1 if submit(args.results, args.board, Path(args.root) if args.root else None) else 0

    return run


@command("leaderboard", "rebuild the leaderboard page from the result records")
def _leaderboard(p: argparse.ArgumentParser):
    p.add_argument(
        "--results-dir", help="folder of <task name>.jsonl files (default: ./leaderboard/results of the project here)"
    )
    p.add_argument(
        "--out",
        help="page to write (default: leaderboard/README.md, only from the default results; "
        "with --results-dir, --out is required)",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.page import write_leaderboard
        from barc_bench.benchmark.scoring import default_results_dir

        if args.results_dir and not args.out:
            raise ValueError("--results-dir needs --out: the default page is built from the default results only")
        results = args.results_dir or default_results_dir()
        out = write_leaderboard(results, args.out or default_results_dir().parent / "README.md")
        print(f"leaderboard: {out}")
        return 0

    return run


@command("verify", "re-derive every result record from its run folder and policy file; non-zero exit on a mismatch")
def _verify(p: argparse.ArgumentParser):
    p.add_argument(
        "results",
        nargs="*",
        metavar="RESULTS",
        help="results files or folders (default: ./leaderboard/results of the project here)",
    )
    p.add_argument(
        "--update",
        action="store_true",
        help="write verified.json beside each results file (the leaderboard marks the rest unverified)",
    )
    p.add_argument("--root", help="folder that relative run_dir fields start from (default: the working directory)")
    p.add_argument(
        "--rederive",
        action="store_true",
        help="append a fresh record after each one that differs only in its evaluated fields (success, return, "
        "solve), as written by an earlier version of the protocol's evaluation; other differences still fail",
    )
    p.add_argument(
        "--retrain",
        type=int,
        nargs="?",
        const=1,
        default=0,
        metavar="N",
        help="also re-train the first N outer iterations (default 1) of each record's run from its config and "
        "compare log rows and policies (bit-identical only on the trainer's CPU type)",
    )

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.benchmark.results import ResultsError, read_results
        from barc_bench.benchmark.scoring import default_results_dir
        from barc_bench.benchmark.verify import results_files, verify
        from barc_bench.progress import Progress

        root = Path(args.root) if args.root else None
        if args.retrain < 0:
            raise ValueError(f"--retrain takes a number of iterations >= 1, got {args.retrain}")
        results = args.results or [default_results_dir()]
        total = 0
        for path in results_files(results):
            try:
                total += len(read_results(path))
            except ResultsError:
                pass  # verify reports it
        with Progress(total, "verify", unit="record") as bar:

            def out(line: str) -> None:  # one line per record: above the bar on a terminal
                bar.say(line)
                if line.startswith(("ok ", "FAIL ", "new ", "skip ")) and " record " in line:
                    bar.step()

            failed = verify(results, root, args.update, out=out, rederive_records=args.rederive, retrain=args.retrain)
        print(f"verify: {'all records verified' if not failed else f'{failed} record(s) failed'}")
        return 1 if failed else 0

    return run


def _published_arg(values: list[str]) -> tuple[str, str, int]:
    task, method, seed = values
    try:
        return task, method, int(seed)
    except ValueError:
        raise ValueError(f"--published TASK METHOD SEED: SEED must be an integer, got {seed!r}") from None


@command("video", "render deterministic rollouts of a run's policy (or a published run's) to an mp4 (offscreen MuJoCo)")
def _video(p: argparse.ArgumentParser):
    p.add_argument("run_dir", nargs="?", metavar="RUN_DIR", help="run folder (or give --published)")
    p.add_argument(
        "--published",
        nargs=3,
        metavar=("TASK", "METHOD", "SEED"),
        help="render the committed run behind a leaderboard record instead, e.g. --published Car barc 1 "
        "(its evaluated policy; the record's run_dir names the folder)",
    )
    p.add_argument("--board", help="leaderboard folder of --published (default: ./leaderboard, else the checkout's)")
    p.add_argument("--out", required=True, help="video file, e.g. rollouts.mp4")
    p.add_argument("--starts", type=int, default=3, help="first K test starts (the quad has one)")
    p.add_argument(
        "--iteration", type=int, help=f"outer iteration whose policy to roll out ({ITERATION_HELP}; default: the last)"
    )
    p.add_argument("--width", type=int, default=480, help="frame width in pixels (even)")
    p.add_argument("--height", type=int, default=480, help="frame height in pixels (even)")
    p.add_argument("--max-steps", type=int, help="control steps per rollout at most (default: the horizon)")
    p.add_argument("--camera", help="a camera of the model (default: car: one framing the path; quad: the side view)")
    p.add_argument(
        "--layout",
        choices=["sequence", "grid"],
        default="sequence",
        help="rollouts one after another, or side by side in tiles",
    )

    def run(args: argparse.Namespace) -> int:
        if (args.run_dir is None) == (args.published is None):
            raise ValueError("give a run folder or --published TASK METHOD SEED (one of them)")
        run_dir, iteration = args.run_dir, args.iteration
        if args.published is not None:
            from barc_bench.benchmark.published import published_run

            pub = published_run(*_published_arg(args.published), board=args.board)
            rec = pub.record
            run_dir = str(pub.run_dir)
            iteration = pub.iteration if iteration is None else iteration
            print(
                f"video: published {rec['task']} {rec['method']} seed {rec['seed']}: success {rec['success_rate']:.3f}"
                f" on {rec['n_test_starts']} test starts ({'verified' if pub.verified else 'not verified'}), "
                f"policies/iter_{iteration:04d}.pt of {rec['run_dir']}"
            )
        from barc_bench.viz.watch import write_video

        out, _ = write_video(
            run_dir,
            args.out,
            iteration,
            args.starts,
            args.width,
            args.height,
            args.max_steps,
            args.camera,
            args.layout,
        )
        print(f"video: {out}")
        return 0

    return run


@command("view", "watch a run's policy (or a random policy on --task) in MuJoCo's interactive viewer, in real time")
def _view(p: argparse.ArgumentParser):
    p.add_argument("run_dir", nargs="?", metavar="RUN_DIR", help="run folder whose policy to watch")
    p.add_argument("--task", help="watch a random policy on this task instead")
    p.add_argument(
        "--iteration", type=int, help=f"outer iteration whose policy to watch ({ITERATION_HELP}; default: the last)"
    )
    p.add_argument("--episodes", type=int, default=3, help="episodes from the first test starts")
    p.add_argument(
        "--video-out",
        metavar="FILE",
        help="without a display, the video written instead (default: RUN_DIR/view.mp4)",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.viz.watch import view

        return view(args.run_dir, args.task, args.iteration, args.episodes, args.video_out)

    return run


@command("plot", "learning curves of runs (mean and bootstrap CI over seeds per method), or a task's BRS figure")
def _plot(p: argparse.ArgumentParser):
    p.add_argument(
        "runs", nargs="*", metavar="RUNS", help="sweep root(s) (ROOT/<task>/<curriculum>/seed<k>) or run folders"
    )
    p.add_argument("--out", default="leaderboard/figures", help="folder for the PNGs")
    p.add_argument(
        "--brs",
        metavar="TASK",
        action="append",
        default=[],
        help="also draw the BRS evolution figure of TASK's curriculum model (repeatable)",
    )
    p.add_argument(
        "--horizons",
        type=float,
        nargs="+",
        default=[0.5, 1.0, 2.0],
        help="BRS horizons in s (the quad's sets grow fast: try 0.1 0.2 0.4)",
    )

    def run(args: argparse.Namespace) -> int:
        if not args.runs and not args.brs:
            print("barc-bench plot: error: give run folders and/or --brs TASK", file=sys.stderr)
            return 2
        from barc_bench.viz.curves import plot_runs, plot_task_brs  # matplotlib: only once there is work

        written = plot_runs(args.runs, args.out) if args.runs else []
        written += [plot_task_brs(task, args.out, args.horizons) for task in args.brs]
        for path in written:
            print(f"figure: {path}")
        return 0

    return run


@command("log-csv", "a run's log.jsonl as CSV: one line per outer iteration, nested numbers as time/total etc.")
def _log_csv(p: argparse.ArgumentParser):
    p.add_argument("run_dir", metavar="RUN_DIR", help="run folder (its log.jsonl)")
    p.add_argument("--out", help="CSV file to write (default: standard output)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.experiment.logexport import log_csv, write_log_csv
        from barc_bench.experiment.rundir import read_log

        if not (Path(args.run_dir) / "log.jsonl").is_file():
            raise FileNotFoundError(f"{args.run_dir}: no log.jsonl (not a run folder, or no iteration finished)")
        if args.out:
            print(f"log-csv: {write_log_csv(args.run_dir, args.out)}")
        else:
            sys.stdout.write(log_csv(read_log(Path(args.run_dir))))
        return 0

    return run


def build_parser() -> argparse.ArgumentParser:
    from barc_bench import __version__

    parser = argparse.ArgumentParser(
        prog="barc-bench",
        description="MuJoCo benchmark suite for curriculum RL: BaRC (backward reachability curriculum) and baselines.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help, add_args) in COMMANDS.items():
        p = sub.add_parser(name, help=help, description=help, formatter_class=HelpFormatter)
        p.set_defaults(_run=add_args(p))
    return parser


_ARGV: list[str] = []  # the command line main() parsed


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    _ARGV[:] = sys.argv[1:] if argv is None else list(argv)  # to re-run this command in a pinned process
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"barc-bench {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
