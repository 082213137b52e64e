"""Carry a long study's unfinished runs to another machine through git, in one folder (``progress/``).

``save`` copies, for every seed folder under ``--root`` that holds a run not yet finished, what resuming it
needs: ``config.json``, ``log.jsonl``, ``checkpoint.pt`` (the latest full state) and the first policy
``policies/iter_0000.pt`` (publishing keeps it); of a finished seed it keeps what publishing needs
(config, log, first, solving and final policies: ``barc_bench.benchmark.publish.publish_run``).
With ``--published BOARD_RUNS`` (the board folder the study publishes into, e.g.
``leaderboard/runs/reference``), a finished seed that is on the board with the same log is dropped from
``progress/`` instead: the board holds it. ``restore`` copies them back under ``--root`` where the root has no
newer run; then the study's own ``run``
command resumes every unfinished seed bit for bit (and skips the finished ones). The per-iteration
``states/`` and the other policies stay behind (a 100-iteration car run keeps 51 MB of states). So a finished
seed restored this way cannot be bound to its training when it is published
(``barc_bench.benchmark.binding``): publish finished seeds from the disk that trained them, where their
states still are; a restored one is published "checked by evaluation only".

Usage::

    python studies/progress.py save --root /work/runs/reference --into progress/reference \
        --published leaderboard/runs/reference
    python studies/progress.py restore --root /work/runs/reference --into progress/reference
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from barc_bench.benchmark.publish import is_finished, publish_run
from barc_bench.experiment.rundir import read_log

FILES = ("config.json", "log.jsonl", "checkpoint.pt", "policies/iter_0000.pt")


def seed_dirs(root: Path) -> list[Path]:
    """Every run folder (``seed<k>`` with a ``config.json``) under ``root``, relative to it."""
    return sorted(p.parent.relative_to(root) for p in Path(root).rglob("seed*/config.json"))


def save(root: Path, into: Path, published: Path | None = None) -> list[str]:
    """Copy the unfinished runs' resume files from ``root`` into ``into``; keep of a finished run what publishing
    keeps, or nothing when it is under ``published`` with the same log (module docstring)."""
    lines = []
    for rel in seed_dirs(root):
        src, dst = root / rel, into / rel
        if is_finished(src):
            if dst.exists():
                shutil.rmtree(dst)
            on_board = published is not None and (published / rel / "log.jsonl").is_file()
            if on_board and read_log(published / rel) == read_log(src):
                lines.append(f"{rel}: finished and on the board, dropped")
                continue
            publish_run(src, dst, states=False)
            lines.append(f"{rel}: finished, kept as publishing keeps it")
            continue
        if not (src / "checkpoint.pt").is_file():
            continue  # not through its first outer iteration yet: nothing to carry
        for name in FILES:
            if (src / name).is_file():
                (dst / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src / name, dst / name)
        lines.append(f"{rel}: saved at {len(read_log(src, missing_ok=True, live=True))} outer iterations")
    return lines


def restore(root: Path, into: Path) -> list[str]:
    """Copy the saved runs back under ``root``, never over a run there that has come further."""
    lines = []
    for rel in seed_dirs(into):
        src, dst = into / rel, root / rel
        have = len(read_log(dst, missing_ok=True, live=True)) if dst.is_dir() else -1
        saved = len(read_log(src, missing_ok=True))
        if have >= saved:
            lines.append(f"{rel}: the root has {have} outer iterations (saved: {saved}); left as it is")
            continue
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(src, dst)
        lines.append(f"{rel}: restored at {saved} outer iterations")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["save", "restore"])
    ap.add_argument("--root", type=Path, required=True, help="the study's run root (outside the repository)")
    ap.add_argument("--into", type=Path, required=True, help="the progress folder in the repository")
    ap.add_argument("--published", type=Path, help="save: the board folder the study publishes into")
    args = ap.parse_args()
    if args.action == "save":
        lines = save(args.root, args.into, args.published)
    elif args.published is not None:
        ap.error("--published goes with save")
    else:
        lines = restore(args.root, args.into)
    print("\n".join(lines) or "nothing to do")
    return 0


if __name__ == "__main__":
    sys.exit(main())
