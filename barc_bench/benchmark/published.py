"""Published runs: the committed run folders behind the leaderboard's records (``leaderboard/runs/...``),
found from the records of ``leaderboard/results/<task name>.jsonl`` (their ``run_dir`` fields), never from
paths written into the code. ``barc-bench video --published`` and the demo render them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from barc_bench.benchmark.record import AgentRecord, Record, is_agent_record, run_record
from barc_bench.benchmark.results import latest, read_results, results_path
from barc_bench.spec import load_spec
from barc_bench.specbase import SOURCE_ROOT


@dataclass(frozen=True)
class Published:
    """One record and its run folder."""

    record: Record
    run_dir: Path
    verified: bool  # listed in the results folder's verified.json (``barc-bench verify --update``)

    @property
    def iteration(self) -> int:
        """The evaluated policy's iteration (0-based, as in the log and the policy file name)."""
        return int(self.record["evaluated_iteration"])


def default_board() -> Path:
    """``./leaderboard`` when the working directory has one, else the checkout's, else the one shipped inside
    the installed package (its records and the policy files they evaluated: ``barc_bench/leaderboard``)."""
    here = Path.cwd() / "leaderboard"
    if (here / "results").is_dir():
        return here
    for board in (SOURCE_ROOT / "leaderboard", Path(__file__).resolve().parents[1] / "leaderboard"):
        if (board / "results").is_dir():
            return board
    return SOURCE_ROOT / "leaderboard"


def published_runs(
    task: str, method: str | None = None, seed: int | None = None, board: str | Path | None = None
) -> list[Published]:
    """The current records of ``task`` (a task id or name; superseded records left out), filtered by method
    and seed, with their run folders (a relative ``run_dir`` starts from the board's parent folder)."""
    from barc_bench.benchmark.verify import read_verified, record_digest

    board = Path(board) if board is not None else default_board()
    spec = load_spec(task)
    path = results_path(board / "results", spec.id)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no published records of {spec.id}")
    digests = set(read_verified(path.parent).get(path.name, []))
    out = []
    for rec in latest(read_results(path)):
        if is_agent_record(rec):  # an outside agent's record names a policy file, no run folder
            continue
        if (method is None or rec["method"] == method) and (seed is None or rec["seed"] == seed):
            ours = run_record(rec)
            run_dir = Path(ours["run_dir"])
            run_dir = run_dir if run_dir.is_absolute() else board.resolve().parent / run_dir
            out.append(Published(ours, run_dir, record_digest(ours) in digests))
    return out


def published_agent(task: str, method: str, seed: int, board: str | Path | None = None) -> AgentRecord | None:
    """The current record of an outside agent's (task, method, seed) on the board, or None."""
    board = Path(board) if board is not None else default_board()
    path = results_path(board / "results", load_spec(task).id)
    if not path.is_file():
        return None
    found = [r for r in latest(read_results(path)) if is_agent_record(r) and (r["method"], r["seed"]) == (method, seed)]
    return found[-1] if found and is_agent_record(found[-1]) else None


def published_run(task: str, method: str, seed: int, board: str | Path | None = None) -> Published:
    """The current record of (task, method, seed); a clear error naming what exists otherwise."""
    found = published_runs(task, method, seed, board)
    if not found:
        others = sorted({(r.record["method"], r.record["seed"]) for r in published_runs(task, board=board)})
        listing = ", ".join(f"{m} seed {s}" for m, s in others) or "none"
        raise ValueError(f"no published record of {load_spec(task).id} {method} seed {seed}; published: {listing}")
    pub = found[-1]
    if not (pub.run_dir / "config.json").is_file():
        raise FileNotFoundError(f"{pub.run_dir}: the record's run folder is not here (no config.json)")
    return pub


def solved_verified(task: str, method: str, board: str | Path | None = None) -> Published | None:
    """The best verified, solved current record of (task, method) whose run folder is here (highest success
    rate, then lowest seed), or None."""
    found = [
        p
        for p in published_runs(task, method, board=board)
        if p.verified and p.record["solved"] and (p.run_dir / "config.json").is_file()
    ]
    found.sort(key=lambda p: (-p.record["success_rate"], p.record["seed"]))
    return found[0] if found else None
