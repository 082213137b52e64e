"""What a leaderboard folder holds for a claim: the published runs and the latest records of a population
(a task and method), and how an evaluated quadrotor policy's episode from the start ends.

A population of the paper's experiments is read on the seeds its job trains; a population published
elsewhere (a claim's ``runs``) on every ``seed<k>`` folder found.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from barc_bench.experiment.rundir import read_log
from barc_bench.spec import load_spec

if TYPE_CHECKING:
    from barc_bench.paper.spec import Paper


@dataclass(frozen=True)
class SeedRun:
    """One published seed: its log rows and whether the run is finished (budget spent or solved)."""

    seed: int
    rows: list[dict[str, Any]]
    finished: bool


@dataclass
class Population:
    """A population's evidence: its logged seeds, the latest records of its runs, the seeds it should have."""

    task: str
    method: str
    runs: list[SeedRun]
    records: list[dict[str, Any]]
    expected: int

    @property
    def done(self) -> int:
        """Seeds whose runs are finished."""
        return sum(r.finished for r in self.runs)

    @property
    def in_progress(self) -> bool:
        return self.done < self.expected

    def state(self) -> str:
        """`` (in progress: k of n seeds finished)``, or nothing once every expected seed has finished."""
        return f" (in progress: {self.done} of {self.expected} seeds finished)" if self.in_progress else ""

    def success(self) -> list[float]:
        """The final success rates of its records."""
        return [r["success_rate"] for r in self.records]


def published_records(board: Path, runs: str) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Latest records of the runs published under ``board/runs`` by (training task name, curriculum)."""
    from barc_bench.benchmark.results import latest, read_all

    out: dict[tuple[str, str], list] = {}
    for recs in read_all(board / "results").values():
        for r in latest(recs):
            if f"{runs}/" in r["run_dir"].replace("\\", "/"):
                out.setdefault((load_spec(r["train_task"]).name, r["curriculum"]), []).append(r)
    return out


@dataclass
class Board:
    """A leaderboard folder read for a paper's claims; ``root`` resolves the records' relative run folders."""

    path: Path
    root: Path
    paper: Paper
    _cache: dict[tuple, Population] = field(default_factory=dict, repr=False)
    _records: dict[str, dict] = field(default_factory=dict, repr=False)

    def in_grid(self, task: str, method: str, runs: str) -> bool:
        """Whether the paper's experiments train this population (and publish it to ``runs``)."""
        return runs == self.paper.runs and (task, method) in self.paper.grid()

    def population(self, task: str, method: str, runs: str | None = None, seeds: list[int] | None = None) -> Population:
        """The evidence of ``method`` on ``task`` published under ``runs`` (default the paper's), on ``seeds``
        (default: the seeds the paper's job trains; outside the experiments every seed found)."""
        runs = self.paper.runs if runs is None else runs
        key = (task, method, runs, None if seeds is None else tuple(seeds))
        if key not in self._cache:
            self._cache[key] = self._read(task, method, runs, seeds)
        return self._cache[key]

    def _read(self, task: str, method: str, runs: str, seeds: list[int] | None) -> Population:
        from barc_bench.benchmark.publish import is_finished

        folder = self.path / runs / task / method
        if seeds is None and self.in_grid(task, method, runs):
            seeds = self.paper.grid()[(task, method)].seed_list()
        elif seeds is None:
            found = [int(d.name[4:]) for d in folder.glob("seed*") if d.name[4:].isdigit()]
            seeds = sorted(s for s in found if (folder / f"seed{s}" / "log.jsonl").is_file())
        found_runs = []
        for seed in seeds:
            rows = read_log(folder / f"seed{seed}", missing_ok=True, live=True)
            if rows:
                found_runs.append(SeedRun(seed, rows, is_finished(folder / f"seed{seed}", rows)))
        if runs not in self._records:
            self._records[runs] = published_records(self.path, runs)
        records = self._records[runs].get((task, method), [])
        return Population(task, method, found_runs, records, len(seeds))


# -- how a quadrotor episode from the start ends -------------------------------------------------------------
def behaviour(record: dict[str, Any], root: Path) -> dict[str, Any]:
    """How the evaluated quad policy's episode from the start ends: outcome (goal / timeout / crash) and the
    final gap between the body disc and the nearest obstacle."""
    from barc_bench.benchmark.protocol import benchmark_task, protocol_starts
    from barc_bench.experiment.rundir import load_policy
    from barc_bench.kinds.planar_quad.geometry import quad_place, state_xy
    from barc_bench.rl.rollouts import evaluate

    policy = load_policy(root / record["run_dir"])  # an absolute run_dir stays as it is
    bench = benchmark_task(policy.spec)
    starts, _ = protocol_starts(bench, policy.goal)
    ev = evaluate(policy.act, bench, starts, goal=policy.goal, seed=int(policy.config["run"]["seed"]))
    horizon = bench["time"]["horizon"]
    x, y = state_xy(ev.final_states[0])
    gap, to_goal = quad_place(bench, x, y)
    outcome = "goal" if ev.success[0] else "timeout" if ev.lengths[0] >= horizon else "crash"
    return {"outcome": outcome, "obstacle_gap": gap, "goal_distance": to_goal, "final_xy": (x, y)}
