"""``barc-bench`` command line: list tasks, train, sweep, evaluate, build the leaderboard, render videos."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

Runner = Callable[[argparse.Namespace], int]
# name -> (help, function that adds the sub-command's arguments and returns its runner)
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], Runner]]] = {}


def command(name: str, help: str):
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


def _add_extra_commands() -> None:
    """Sub-commands implemented in other modules register themselves on import."""
    import importlib

    for module in ("barc_bench.runner", "barc_bench.leaderboard_cli"):
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise


def build_parser() -> argparse.ArgumentParser:
    _add_extra_commands()
    parser = argparse.ArgumentParser(
        prog="barc-bench",
        description="MuJoCo benchmark suite for curriculum RL: BaRC (backward reachability curriculum) and baselines.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help, add_args) in COMMANDS.items():
        p = sub.add_parser(name, help=help, description=help)
        p.set_defaults(_run=add_args(p))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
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
