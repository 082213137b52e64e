"""A run folder on disk: its config, log rows and per-iteration policy files, read and checked.

Run folder (one per seed): ``config.json`` (everything that defines the run), ``log.jsonl`` (one row per outer
iteration), ``checkpoint.pt`` (latest full state), ``policies/iter_NNNN.pt`` (policy after each iteration).
Policy files are read with ``torch.load(weights_only=True)`` (never executes code from the file).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from barc_bench.experiment import checkpoint
from barc_bench.experiment.logrow import LogRow, check_row
from barc_bench.spec import TaskSpec, load_spec
from barc_bench.specbase import SOURCE_ROOT

if TYPE_CHECKING:
    from barc_bench.rl.agent import Agent
    from barc_bench.rl.mlp_file import MlpPolicy

POLICY_FIELDS = ("task", "iteration", "goal", "obs_dim", "act_dim", "ppo", "agent")
_POLICY_NAME = re.compile(r"iter_(\d{4,})\.pt")
_Row = TypeVar("_Row", bound=Mapping[str, Any])  # a log row: a LogRow, or a row read as a plain dict


class EvaluationError(ValueError):
    """A run folder or policy file cannot be read or evaluated; the message says which file and why."""


def git_commit(root: Path = SOURCE_ROOT) -> str:
    """HEAD of the checkout at ``root`` ("-dirty" if tracked files changed), "unknown" outside git."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}-dirty" if dirty else head or "unknown"


def read_config(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "config.json"
    if not path.is_file():
        raise EvaluationError(f"{run_dir}: not a run folder (no config.json)")
    try:
        cfg: dict[str, Any] = json.loads(path.read_text())
        run = cfg["run"]
        for key, typ in (("task", str), ("curriculum", str), ("seed", int)):
            if not isinstance(run[key], typ):
                raise TypeError(f"run.{key} is {run[key]!r}")
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise EvaluationError(f"{path}: malformed run config ({type(exc).__name__}: {exc})") from None
    from barc_bench.curricula import CURRICULA

    if run["curriculum"] not in CURRICULA:
        raise EvaluationError(f"{path}: unknown curriculum {run['curriculum']!r}")
    return cfg


def resolved_block_problems(cfg: dict[str, Any]) -> list[str]:
    """Where ``config.json``'s resolved blocks (``ppo``, ``curriculum``, ``gamma``, ``goal``, ``spec_file``)
    contradict its ``run`` table: an override the run asked for that its block does not hold, another task's
    spec file, a goal or discount that is not the run's. (A block may hold values the run did not ask for:
    the defaults of the code that trained it.)"""
    from barc_bench.spec import goal_for_seed, load_spec

    run, problems = cfg["run"], []
    for block, asked in (("ppo", run.get("ppo")), ("curriculum", run.get("curriculum_config"))):
        held = cfg.get(block)
        if not isinstance(held, dict):
            problems.append(f"block '{block}' is {held!r}, not a table")
            continue
        problems += [
            f"{block}.{k} is {held.get(k)!r}, but the run asked for {v!r}"
            for k, v in (asked or {}).items()
            if json.loads(json.dumps(held.get(k))) != json.loads(json.dumps(v))
        ]
    spec = load_spec(run["task"])
    if cfg.get("spec_file") != spec.path.name:
        problems.append(f"spec_file is {cfg.get('spec_file')!r}, but {spec.id} is {spec.path.name!r}")
    goal = goal_for_seed(spec, run["seed"])
    if cfg.get("goal") != (None if goal is None else list(goal)):
        problems.append(f"goal is {cfg.get('goal')!r}, but seed {run['seed']}'s protocol goal is {goal}")
    held_ppo = cfg.get("ppo")
    ppo: dict[str, Any] = held_ppo if isinstance(held_ppo, dict) else {}
    gamma = ppo.get("gamma") if ppo.get("gamma") is not None else spec.data.get("ppo", {}).get("gamma")
    if cfg.get("gamma") != gamma:
        problems.append(f"gamma is {cfg.get('gamma')!r}, but the run's discount is {gamma!r}")
    return problems


def read_log(run_dir: Path, *, missing_ok: bool = False, live: bool = False) -> list[LogRow]:
    """The rows of ``run_dir/log.jsonl``, one per outer iteration; the one reader of run logs.

    A missing or empty log is an :class:`EvaluationError` unless ``missing_ok`` (then ``[]``). ``live``: the
    run may be writing now (or was killed mid-write), so a torn last line (one that does not parse) is left out.
    Any other damage is an error naming the file and line.
    """
    path = Path(run_dir) / "log.jsonl"
    if not path.is_file():
        if missing_ok:
            return []
        raise EvaluationError(f"{run_dir}: no log.jsonl (the run has not finished an outer iteration)")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise EvaluationError(f"{path}: not a text log (byte {exc.start} is not UTF-8): damaged or foreign") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    rows = []
    for i, (lineno, line) in enumerate(lines):
        try:
            row = check_row(json.loads(line))
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            if live and i == len(lines) - 1 and isinstance(exc, json.JSONDecodeError):
                break  # torn by a kill mid-write (a whole line that parses but breaks the schema is damage)
            raise EvaluationError(f"{path}:{lineno}: malformed log row ({type(exc).__name__}: {exc})") from None
        rows.append(row)
    if not rows and not missing_ok:
        raise EvaluationError(f"{path}: empty log")
    return rows


def policy_file(run_dir: Path, iteration: int) -> Path:
    """Where the policy of outer iteration ``iteration`` is kept (``policies/iter_NNNN.pt``), present or not."""
    return Path(run_dir) / "policies" / f"iter_{int(iteration):04d}.pt"


def policy_path(run_dir: Path, iteration: int | None = None) -> Path:
    """``policies/iter_NNNN.pt`` of ``iteration`` (default: the highest iteration present)."""
    folder = run_dir / "policies"
    if iteration is not None:
        path = policy_file(run_dir, iteration)
        if not path.is_file():
            have = sorted(p.name for p in folder.glob("iter_*.pt")) if folder.is_dir() else []
            raise EvaluationError(f"{path}: no policy for iteration {iteration}; the run has {have or 'none'}")
        return path
    found = sorted((int(m.group(1)), p) for p in folder.glob("iter_*.pt") if (m := _POLICY_NAME.fullmatch(p.name)))
    if not found:
        raise EvaluationError(f"{folder}: no policy files")
    return found[-1][1]


def first_solving_row(rows: Sequence[_Row], threshold: float) -> _Row | None:
    """The first log row whose test success meets the solved threshold (None: the log never says solved)."""
    return next((r for r in rows if r["test_success"] >= threshold), None)


def published_iterations(rows: Sequence[Mapping[str, Any]], threshold: float) -> list[int]:
    """The iterations whose policies a published run folder keeps: the first (what ``verify --retrain``
    re-trains to), the first logged as solving (so the solve is re-checked), and the last (the record's)."""
    if not rows:
        return []
    solving = first_solving_row(rows, threshold)
    return sorted({rows[0]["iteration"], rows[-1]["iteration"]} | ({solving["iteration"]} if solving else set()))


class FolderLock:
    """An exclusive ``flock`` on ``path`` (created if missing), held from :meth:`acquire` until
    :meth:`release`, the end of a ``with`` block, or the process's exit. Acquiring raises ``error(busy)`` when
    another process holds it."""

    def __init__(self, path: Path, busy: str, error: type[ValueError] = ValueError):
        self.path, self.busy, self.error = Path(path), busy, error
        self._fd: int | None = None
        self._created = False  # this lock made the file: a refused call takes it away again

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> FolderLock:
        import fcntl

        while self._fd is None:
            created = not self.path.exists()
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise self.error(self.busy) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # a refused holder removed the file meanwhile: lock the file that is there now
                os.close(fd)
                continue
            self._fd, self._created = fd, created
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()

    @contextmanager
    def released_on_error(self) -> Iterator[None]:
        """Keep the lock after the block, unless the block raises: then release it and re-raise."""
        try:
            yield
        except BaseException:
            if self._created and self._fd is not None:  # refused: leave the folder as it was found
                self.path.unlink(missing_ok=True)
            self.release()
            raise


@dataclass
class LoadedPolicy:
    agent: Agent
    iteration: int
    path: Path
    sha256: str
    config: dict[str, Any]
    spec: TaskSpec  # the task the run trained on
    goal: tuple[float, float] | None

    frames: int | None = None  # frames trained when it was saved (policy files since the population runner)
    exact: MlpPolicy = field(init=False)  # the float64 policy of the agent's weights (barc_bench.rl.exact)

    def __post_init__(self) -> None:
        from barc_bench.rl.exact import of_agent

        self.exact = of_agent(self.agent)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The protocol's deterministic action: float64, the same bits on every CPU (:mod:`barc_bench.rl.exact`)."""
        return self.exact(obs)


def _same_goal(a: Sequence[float] | None, b: Sequence[float] | None) -> bool:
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
    named = _POLICY_NAME.fullmatch(path.name)
    want_iter = int(named.group(1)) if named else None
    if not isinstance(payload["iteration"], int) or payload["iteration"] != want_iter:
        raise EvaluationError(f"{path}: file holds iteration {payload['iteration']!r}, its name says {want_iter}")
    for key in ("curriculum", "seed"):  # policy files since the population runner carry the run's identity
        if key in payload and payload[key] != cfg["run"][key]:
            raise EvaluationError(
                f"{path}: policy of a run with {key}={payload[key]!r}, but {run_dir / 'config.json'} "
                f"says {cfg['run'][key]!r}"
            )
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
    frames = payload.get("frames")
    if frames is not None and (not isinstance(frames, int) or isinstance(frames, bool) or frames < 0):
        raise EvaluationError(f"{path}: frames {frames!r} is not a frame count")
    goal = None if goal is None else tuple(goal)
    return LoadedPolicy(agent, want_iter, path, digest, cfg, spec, goal, frames)


def export_run_policy(run_dir: str | Path, path: str | Path, iteration: int | None = None) -> Path:
    """Write one of our own runs' policies (``RUN_DIR/policies/iter_NNNN.pt``) as a policy file: the same
    actions, bit for bit, as the protocol's float64 policy of it (:func:`barc_bench.rl.exact.of_agent`)."""
    from barc_bench.rl.mlp_file import save_mlp

    policy = load_policy(run_dir, iteration).exact
    return save_mlp(policy, path)
