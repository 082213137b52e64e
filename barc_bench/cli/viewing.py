"""``barc-bench`` commands that show runs: video, view, plot, log-csv."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from barc_bench.cli import ITERATION_HELP, command


def _published_arg(values: list[str]) -> tuple[str, str, int]:
    task, method, seed = values
    try:
        return task, method, int(seed)
    except ValueError:
        raise ValueError(f"--published TASK METHOD SEED: SEED must be an integer, got {seed!r}") from None


@command("video", "render deterministic rollouts of a run's policy (or a published run's) to an mp4 (offscreen MuJoCo)")
def _video(p: argparse.ArgumentParser):
    p.add_argument(
        "run_dir",
        nargs="?",
        metavar="RUN_DIR",
        help="run folder, or a barc-bench-mlp-v1 policy file (.npz, with --task and --seed), or give --published",
    )
    p.add_argument("--task", help="the task of a policy file, e.g. barc_bench/PlanarQuad-v0")
    p.add_argument("--seed", type=int, help="the protocol seed of a policy file (its goal and rollout seeds)")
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
        from barc_bench.viz.watch import video_suffix

        video_suffix(args.out)  # before any rollout
        run_dir, iteration = args.run_dir, args.iteration
        if run_dir is not None and Path(run_dir).is_file():
            from barc_bench.viz.video import FilePolicy

            if args.task is None or args.seed is None:
                raise ValueError(f"{run_dir} is a policy file: give --task and --seed (a protocol seed)")
            run_dir = FilePolicy(run_dir, args.task, args.seed)
        elif args.task is not None or args.seed is not None:
            raise ValueError("--task and --seed go with a policy file, not a run folder")
        if args.published is not None:
            from barc_bench.benchmark.published import default_board, published_agent, published_run

            task, method, seed = _published_arg(args.published)
            agent = published_agent(task, method, seed, board=args.board)
            if agent is not None:  # an outside agent: its submitted policy file, on its seed's protocol
                from barc_bench.viz.video import FilePolicy

                board = Path(args.board) if args.board is not None else default_board()
                policy_file = board.resolve().parent / agent["agent"]["policy_file"]
                run_dir = FilePolicy(str(policy_file), task, seed)
                print(
                    f"video: published {agent['task']} {method} seed {seed} (an outside agent): success "
                    f"{agent['success_rate']:.3f} on {agent['n_test_starts']} test starts, "
                    f"{agent['agent']['policy_file']}"
                )
            else:
                pub = published_run(task, method, seed, board=args.board)
                rec = pub.record
                run_dir = str(pub.run_dir)
                iteration = pub.iteration if iteration is None else iteration
                print(
                    f"video: published {rec['task']} {rec['method']} seed {rec['seed']}: success "
                    f"{rec['success_rate']:.3f} on {rec['n_test_starts']} test starts "
                    f"({'verified' if pub.verified else 'not verified'}), "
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
