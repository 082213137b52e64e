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
import errno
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


def json_arg(text: str) -> dict:
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object")
    return value


def seeds_arg(text: str) -> list[int]:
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


RUN_SETTINGS = ("max_iters", "max_frames", "ppo", "curriculum_config", "threads")  # options of add_run_args


def add_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-iters", type=int, help="outer iterations at most (default: the task's protocol)")
    p.add_argument("--max-frames", type=int, help="environment frames at most (default: the task's protocol)")
    p.add_argument(
        "--ppo",
        type=json_arg,
        help="PPO config overrides as JSON, e.g. '{\"num_envs\": 8}' (on --resume: default the run's own)",
    )
    p.add_argument(
        "--curriculum-config", type=json_arg, help="curriculum config overrides as JSON, e.g. '{\"ppo_iters\": 5}'"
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


def add_train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="task id or name, e.g. barc_bench/Car-v0")
    p.add_argument("--curriculum", required=True, choices=list(CURRICULA))
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, help="one seed: --out is its run folder (default: seed 0)")
    seeds.add_argument(
        "--seeds",
        type=seeds_arg,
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
    add_run_args(p)


def build_parser() -> argparse.ArgumentParser:
    from barc_bench import __version__

    parser = argparse.ArgumentParser(
        prog="barc-bench",
        description="MuJoCo benchmark suite for curriculum RL: BaRC (backward reachability curriculum) and baselines.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in sorted(COMMANDS, key=lambda n: HELP_ORDER.index(n) if n in HELP_ORDER else len(HELP_ORDER)):
        help, add_args = COMMANDS[name]
        p = sub.add_parser(name, help=help, description=help, formatter_class=HelpFormatter)
        p.set_defaults(_run=add_args(p))
    return parser


_ARGV: list[str] = []  # the command line main() parsed


_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EFBIG}  # writes that fail, no path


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
    except OSError as exc:  # a path the command cannot read or write (a folder given for a file, a full disk)
        if exc.filename is None and exc.errno not in _WRITE_ERRNOS:
            raise
        where = f"{exc.filename}: " if exc.filename is not None else "cannot write its output: "
        print(f"barc-bench {args.command}: error: {where}{exc.strerror}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # mujoco refuses an unknown MUJOCO_GL when it is first imported
        if "MUJOCO_GL" not in str(exc):
            raise
        print(f"barc-bench {args.command}: error: {exc} (headless machines render with MUJOCO_GL=egl)", file=sys.stderr)
        return 2


# the commands register themselves on import (cli/training.py, board.py, viewing.py); --help lists them so:
HELP_ORDER = (
    "tasks", "train", "sweep", "reproduce", "demo", "publish", "evaluate", "evaluate-agent", "submit",
    "leaderboard", "claims", "verify", "video", "view", "plot", "log-csv",
)  # fmt: skip
from barc_bench.cli import board as _board  # noqa: E402, F401
from barc_bench.cli import training as _training  # noqa: E402, F401
from barc_bench.cli import viewing as _viewing  # noqa: E402, F401
