"""The released profile's table (issue 24): per experiment of ``studies/released/experiments.py``, per seed, when it
reached the task's solved threshold, its best test success within 30 outer iterations, and how many rounds its
stages took, read from the run folders (log rows, and a run-open checkpoint for a stage still running).

    python studies/released/summary.py [--root /work/runs/released] [--out studies/released/summary.md]

A folder missing under ``--root`` is read from the committed copies instead: ``studies/released/progress/<name>``
and, for the published ``barc_released``, ``leaderboard/runs/released/CarReleased/barc``.
"""

from __future__ import annotations

import argparse
import json
import math
import runpy
import sys
from pathlib import Path

from barc_bench.experiment import checkpoint
from barc_bench.experiment.rundir import read_log

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
PROFILE = runpy.run_path(str(HERE / "experiments.py"))
WITHIN = 30  # the claim's outer iterations
COMMITTED = {"barc_released": REPO / "leaderboard" / "runs" / "released" / "CarReleased" / "barc"}


def folder(name: str, root: Path) -> Path | None:
    for where in (root / name, HERE / "progress" / name, COMMITTED.get(name)):
        if where is not None and (any(where.glob("seed*/log.jsonl")) or any(where.glob("seed*/checkpoint.pt"))):
            return where
    return None


def open_stage(seed_dir: Path) -> tuple[int, int] | None:
    """Rounds done in the stage a run-open checkpoint holds, and the frames spent up to its last round (None: the
    last checkpoint ended an iteration)."""
    path = seed_dir / "checkpoint.pt"
    if not path.is_file():
        return None
    state = checkpoint.load(path, ("run", "run-open"), required=("iteration",))
    held = state.get("open")
    return (int(held["curriculum"]["rounds"]), int(state["trainer"]["frames"])) if held else None


def seed_line(seed_dir: Path) -> dict:
    rows = read_log(seed_dir, missing_ok=True)
    first = [r for r in rows if r["iteration"] < WITHIN]
    solved = next((r for r in rows if r["solved"]), None)
    stages = [r["rounds"] for r in rows]
    held = open_stage(seed_dir)
    running = held[0] if held else None
    run = json.loads((seed_dir / "config.json").read_text())["run"] if (seed_dir / "config.json").is_file() else {}
    frames = held[1] if held else (rows[-1]["frames"] if rows else None)
    budget = (run.get("max_iters") or math.inf, run.get("max_frames") or math.inf)
    ended = bool(rows) and not held and (len(rows) >= budget[0] or frames >= budget[1])
    return {
        "seed": int(seed_dir.name[4:]),
        "iterations": len(rows),
        "frames": frames,
        "solved_at": None if solved is None else (solved["iteration"] + 1, solved["frames"]),
        "best": max((r["test_success"] for r in first), default=None),
        "final": rows[-1]["test_success"] if rows else None,
        "stage0": stages[0] if stages else None,
        "most_rounds": max([*stages, running or 0]) if stages or running else None,
        "running": running,
        # the claim's verdict on this seed is known: solved within 30, past 30, or the run ended (its budget)
        "decided": bool(solved and solved["iteration"] < WITHIN) or len(rows) >= WITHIN or ended,
    }


def _cell(line: dict) -> str:
    if line["solved_at"] is not None:
        it, frames = line["solved_at"]
        return f"**{it}** ({frames / 1e6:.2f} M)"
    frames = "" if line["frames"] is None else f", {line['frames'] / 1e6:.2f} M"
    state = f"{line['iterations']} it.{frames}" + (
        f", stage {line['iterations']} at round {line['running']}" if line["running"] else ""
    )
    best = "-" if line["best"] is None else f"{line['best']:.2f}"
    return f"no ({state}; best {best})"


def seed_lines(name: str, root: Path) -> list[dict]:
    """One ``seed_line`` per seed of experiment ``name`` (none where it has not run)."""
    where = folder(name, root)
    return [] if where is None else [seed_line(d) for d in sorted(where.glob("seed*"), key=lambda d: int(d.name[4:]))]


def solved_within(lines: list[dict]) -> int:
    return sum(1 for ln in lines if ln["solved_at"] and ln["solved_at"][0] <= WITHIN)


def table(root: Path) -> str:
    names = [*PROFILE["EXPERIMENTS"], *PROFILE["ABLATIONS"]]
    out = [
        "| experiment | switched back | seeds | solved within 30 | solved at outer iteration (frames), or not yet |"
        " stage-0 rounds | most rounds in one stage |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in names:
        what = PROFILE["ABLATIONS"][name].what if name in PROFILE["ABLATIONS"] else PROFILE["EXPERIMENTS"][name]
        lines = seed_lines(name, root)
        if not lines:
            out.append(f"| `{name}` | {what} | - | not run yet | | | |")
            continue
        within = solved_within(lines)
        cells = "; ".join(f"{ln['seed']}: {_cell(ln)}" for ln in lines)
        stage0 = ", ".join("-" if ln["stage0"] is None else str(ln["stage0"]) for ln in lines)
        most = ", ".join("-" if ln["most_rounds"] is None else str(ln["most_rounds"]) for ln in lines)
        out.append(f"| `{name}` | {what} | {len(lines)} | {within} of {len(lines)} | {cells} | {stage0} | {most} |")
    return "\n".join(out) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("/work/runs/released"))
    ap.add_argument("--out", type=Path, help="write the table there too (markdown)")
    args = ap.parse_args()
    text = table(args.root)
    print(text, end="")
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
