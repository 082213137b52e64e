"""Evaluate a run on its task's protocol and append one leaderboard record (``barc-bench evaluate``).

Protocol (the task spec's ``[protocol]`` table): the deterministic (mean-action) policy of the chosen outer
iteration (default: the last) is rolled out once from every test start of the task, with the run's goal
(car: the goal of its seed; quad: none), for at most the horizon. Runs that trained on a *baseline variant*
(a task tagged ``baseline`` that ``extends`` another task, e.g. PlanarQuadDense = PPO + smoothed reward) are
evaluated on, and ranked with, the task they extend: same dynamics, observation and test starts, the
original reward; their method is ``"<curriculum>@<TrainTaskName>"`` (``none@PlanarQuadDense``).

Policy files are read with ``torch.load(weights_only=True)`` (never executes code from the file); everything
is checked before the record is appended, so a bad file leaves the results folder untouched.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import json
import os
import platform
import re
import subprocess
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from barc_bench import checkpoint
from barc_bench.results import CURRICULA, append_record, validate_record
from barc_bench.spec import TaskSpec, load_spec, load_spec_file

SOURCE_ROOT = Path(__file__).resolve().parent.parent
POLICY_FIELDS = ("task", "iteration", "goal", "obs_dim", "act_dim", "ppo", "agent")
_POLICY_NAME = re.compile(r"iter_(\d{4,})\.pt")


class EvaluationError(ValueError):
    """A run folder or policy file cannot be evaluated; the message says which file and why."""


def default_results_dir() -> Path:
    """``leaderboard/results`` of the project in the working directory (a folder with ``leaderboard/``); a
    default never writes anywhere else: elsewhere, name the results folder."""
    here = Path.cwd() / "leaderboard"
    if not here.is_dir():
        raise EvaluationError(f"no leaderboard/ folder in {Path.cwd()}: pass --results-dir (where to append)")
    return here / "results"


# -- the run folder -----------------------------------------------------------------------------------------
def read_config(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "config.json"
    if not path.is_file():
        raise EvaluationError(f"{run_dir}: not a run folder (no config.json)")
    try:
        cfg = json.loads(path.read_text())
        run = cfg["run"]
        for key, typ in (("task", str), ("curriculum", str), ("seed", int)):
            if not isinstance(run[key], typ):
                raise TypeError(f"run.{key} is {run[key]!r}")
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise EvaluationError(f"{path}: malformed run config ({type(exc).__name__}: {exc})") from None
    if run["curriculum"] not in CURRICULA:
        raise EvaluationError(f"{path}: unknown curriculum {run['curriculum']!r}")
    return cfg


def read_log(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "log.jsonl"
    if not path.is_file():
        raise EvaluationError(f"{run_dir}: no log.jsonl (the run has not finished an outer iteration)")
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            for key in ("iteration", "frames", "solved", "wall_time"):
                row[key]  # noqa: B018  (presence check)
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise EvaluationError(f"{path}:{lineno}: malformed log row ({type(exc).__name__}: {exc})") from None
        rows.append(row)
    if not rows:
        raise EvaluationError(f"{path}: empty log")
    return rows


def policy_path(run_dir: Path, iteration: int | None = None) -> Path:
    """``policies/iter_NNNN.pt`` of ``iteration`` (default: the highest iteration present)."""
    folder = run_dir / "policies"
    if iteration is not None:
        path = folder / f"iter_{int(iteration):04d}.pt"
        if not path.is_file():
            have = sorted(p.name for p in folder.glob("iter_*.pt")) if folder.is_dir() else []
            raise EvaluationError(f"{path}: no policy for iteration {iteration}; the run has {have or 'none'}")
        return path
    found = sorted((int(m.group(1)), p) for p in folder.glob("iter_*.pt") if (m := _POLICY_NAME.fullmatch(p.name)))
    if not found:
        raise EvaluationError(f"{folder}: no policy files")
    return found[-1][1]


@dataclass
class LoadedPolicy:
    agent: Any  # barc_bench.rl.agent.Agent
    iteration: int
    path: Path
    sha256: str
    config: dict[str, Any]
    spec: TaskSpec  # the task the run trained on
    goal: tuple[float, float] | None

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.agent.act_deterministic(obs)


def _same_goal(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return len(a) == len(b) and np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=1e-12)


def load_policy(run_dir: str | Path, iteration: int | None = None) -> LoadedPolicy:
    """The run's policy after ``iteration`` (default: the last), checked against the run's config."""
    from barc_bench.rl.agent import Agent
    from barc_bench.rl.config import PPOConfig

    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    path = policy_path(run_dir, iteration)
    try:
        spec = load_spec(cfg["run"]["task"])
    except KeyError as exc:
        raise EvaluationError(f"{run_dir / 'config.json'}: {exc.args[0]}") from None
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    try:
        payload = checkpoint.load(path, "policy", required=POLICY_FIELDS)
    except checkpoint.CheckpointError as exc:
        raise EvaluationError(f"rejected policy file: {exc}") from None
    if payload["task"] != spec.id:
        raise EvaluationError(f"{path}: policy for task {payload['task']!r}, but the run is on {spec.id!r}")
    want_iter = int(_POLICY_NAME.fullmatch(path.name).group(1)) if _POLICY_NAME.fullmatch(path.name) else None
    if not isinstance(payload["iteration"], int) or payload["iteration"] != want_iter:
        raise EvaluationError(f"{path}: file holds iteration {payload['iteration']!r}, its name says {want_iter}")
    for key in ("curriculum", "seed"):  # policy files since the population runner carry the run's identity
        if key in payload and payload[key] != cfg["run"][key]:
            raise EvaluationError(f"{path}: policy of a run with {key}={payload[key]!r}, but {run_dir / 'config.json'} "
                                  f"says {cfg['run'][key]!r}")
    goal = cfg.get("goal")
    if not _same_goal(payload["goal"], goal):
        raise EvaluationError(f"{path}: policy goal {payload['goal']!r} differs from the run's goal {goal!r}")
    try:
        ppo = PPOConfig.from_dict(dict(payload["ppo"]))
        agent = Agent(int(payload["obs_dim"]), int(payload["act_dim"]), ppo)
        agent.load_state_dict(payload["agent"])
    except Exception as exc:  # wrong shapes, missing keys, non-tensors: not a policy of this code
        raise EvaluationError(f"{path}: policy does not fit the agent ({type(exc).__name__}: {exc})") from None
    agent.eval()
    return LoadedPolicy(agent, want_iter, path, digest, cfg, spec, None if goal is None else tuple(goal))


# -- protocol ----------------------------------------------------------------------------------------------
def benchmark_task(spec: TaskSpec) -> TaskSpec:
    """The task a run on ``spec`` is ranked on: the parent of a ``baseline``-tagged variant, else itself."""
    if "baseline" not in spec["task"]["tags"]:
        return spec
    parent = tomllib.loads(spec.path.read_text()).get("extends")
    return load_spec(load_spec_file(spec.path.parent / parent).name) if parent else spec


def method_name(curriculum: str, train: TaskSpec, bench: TaskSpec) -> str:
    return curriculum if train.id == bench.id else f"{curriculum}@{train.name}"


@functools.cache
def _protocol_count(task_id: str, goal: tuple | None) -> int:
    from barc_bench.envs.core import _task_class

    spec = load_spec(task_id)
    return len(_task_class(spec)(spec, goal=goal).test_starts())


def protocol_count(spec: TaskSpec, goal) -> int:
    """How many test starts the protocol of ``spec`` has for ``goal``."""
    return _protocol_count(spec.id, None if goal is None else tuple(float(g) for g in goal))


def protocol_starts(spec: TaskSpec, goal) -> tuple[np.ndarray, int]:
    """The task's test starts for ``goal`` and its observation size."""
    from barc_bench.envs.core import TaskSimulator

    sim = TaskSimulator(spec, 1, goal=goal)
    try:
        starts = sim.task.test_starts()
        sim.set_states(np.array([0]), starts[0])
        return starts, int(sim.observe().shape[-1])
    finally:
        sim.physics.close()


# -- provenance --------------------------------------------------------------------------------------------
def versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import torch
    import torchrl

    import barc_bench

    return {"barc_bench": barc_bench.__version__, "torch": torch.__version__, "torchrl": torchrl.__version__,
            "mujoco": mujoco.__version__, "gymnasium": gymnasium.__version__, "numpy": np.__version__}


def git_commit(root: Path = SOURCE_ROOT) -> str:
    """HEAD of the checkout at ``root`` ("-dirty" if tracked files changed), "unknown" outside git."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}-dirty" if dirty else head or "unknown"


def machine() -> dict[str, Any]:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"platform": platform.platform(), "cpu_count": os.cpu_count() or 1,
            "cpu_model": model or platform.processor() or "unknown"}


# -- the record --------------------------------------------------------------------------------------------
def build_record(run_dir: str | Path, iteration: int | None = None) -> dict[str, Any]:
    """Evaluate the policy and return the validated record (nothing is written)."""
    from barc_bench.rl.evaluate import evaluate

    run_dir = Path(run_dir)
    policy = load_policy(run_dir, iteration)
    rows = read_log(run_dir)
    cfg, train = policy.config, policy.spec
    bench = benchmark_task(train)
    starts, obs_dim = protocol_starts(bench, policy.goal)
    if policy.agent.obs_dim != obs_dim:
        raise EvaluationError(f"{policy.path}: policy takes {policy.agent.obs_dim} observations, {bench.id} has "
                              f"{obs_dim}")
    seed = int(cfg["run"]["seed"])
    ev = evaluate(policy.act, bench, starts, goal=policy.goal, seed=seed)
    threshold = bench["protocol"]["solved_threshold"]
    if [r["iteration"] for r in rows] != list(range(len(rows))):
        raise EvaluationError(f"{run_dir / 'log.jsonl'}: iterations {[r['iteration'] for r in rows][:10]} are not "
                              "0, 1, 2, ... (two writers, or an edited log)")
    if policy.iteration >= len(rows):
        raise EvaluationError(f"{policy.path}: iteration {policy.iteration} is past the log's {len(rows)} rows")
    # Solved and frames-to-solve: the first iteration whose *policy* meets the threshold. The log names the
    # candidate; its policy is evaluated here (a log edited to claim a solve does not survive this).
    solved_row = next((r for r in rows if r["test_success"] >= threshold), None)
    if solved_row is not None:
        if solved_row["iteration"] == policy.iteration:
            solve_success = ev.success_rate
        else:
            try:
                solver = load_policy(run_dir, solved_row["iteration"])
            except EvaluationError:
                solver = None  # a pruned run folder keeps its last policy only: the log's claim stands unchecked
            solve_success = None if solver is None else evaluate(solver.act, bench, starts, goal=policy.goal,
                                                                 seed=seed).success_rate
        if solve_success is not None and solve_success < threshold:
            raise EvaluationError(f"{run_dir / 'log.jsonl'}: iteration {solved_row['iteration']} is logged as "
                                  f"solving (test success {solved_row['test_success']}), but its policy scores "
                                  f"{solve_success:.3f} < {threshold}")
    if ev.success_rate >= threshold and (solved_row is None or solved_row["iteration"] > policy.iteration):
        solved_row = rows[policy.iteration]  # the evaluated policy solves although the log never said so
    run, proto = cfg["run"], bench["protocol"]
    record = {
        "schema": "barc-bench-result-v1",
        "task": bench.id,
        "train_task": train.id,
        "method": method_name(run["curriculum"], train, bench),
        "curriculum": run["curriculum"],
        "seed": seed,
        "goal": None if policy.goal is None else [float(g) for g in policy.goal],
        "success_rate": ev.success_rate,
        "mean_return": ev.mean_return,
        "n_test_starts": int(len(starts)),
        "solved": bool(ev.success_rate >= proto["solved_threshold"]),
        "evaluated_iteration": policy.iteration,
        "iterations_to_solve": None if solved_row is None else int(solved_row["iteration"]) + 1,
        "frames_to_solve": None if solved_row is None else int(solved_row["frames"]),
        "total_iterations": len(rows),
        "total_frames": int(rows[-1]["frames"]),
        "wall_time": float(rows[-1]["wall_time"]),
        "budget": {
            "max_iters": int(run["max_iters"]), "max_frames": int(run["max_frames"]),
            "stop_when_solved": bool(run.get("stop_when_solved", True)),
            "ppo_iters": (cfg.get("curriculum") or {}).get("ppo_iters"),
            "protocol": bool(run["max_iters"] >= proto["max_outer_iters"] and run["max_frames"] >= proto["max_frames"]),
        },
        "policy_sha256": policy.sha256,
        "run_dir": str(run_dir),
        "versions": versions(),
        "git_commit": git_commit(),
        "machine": machine(),
        "timestamp": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
    }
    try:
        return validate_record(record, f"record of {run_dir}")
    except ValueError as exc:
        raise EvaluationError(str(exc)) from None


def evaluate_run(run_dir: str | Path, iteration: int | None = None, results_dir: str | Path | None = None) -> dict:
    """Evaluate ``run_dir`` on the protocol and append the record to ``results_dir/<task name>.jsonl``
    (default: the repository's ``leaderboard/results``); returns the record."""
    record = build_record(run_dir, iteration)
    append_record(default_results_dir() if results_dir is None else results_dir, record)
    return record
