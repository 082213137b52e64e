"""One seed's run folder while a process trains it: the folder lock, the run's settings (new, or resumed and
checked against the stored ones), its progress, and its log."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from barc_bench.experiment import checkpoint, rundir
from barc_bench.experiment.iteration import OpenIteration
from barc_bench.experiment.logrow import LogRow, check_row
from barc_bench.experiment.runconfig import (
    CHANGEABLE,
    CURRICULUM_RNG_SALT,
    UNSPECIFIED_KEEPS,
    ResolvedRunConfig,
    RunConfig,
    config_hash,
)
from barc_bench.experiment.states import STATES, state_path  # states/iter_NNNN.pt: each outer iteration's end state
from barc_bench.spec import goal_for_seed, load_spec


def _rng_state(g: np.random.Generator) -> Mapping[str, Any]:
    return g.bit_generator.state


def _set_rng_state(g: np.random.Generator, state: Mapping[str, Any]) -> None:
    g.bit_generator.state = state


if TYPE_CHECKING:
    from barc_bench.curricula.base import Curriculum
    from barc_bench.rl.train import PopulationTrainer

RUN_FILES = ("config.json", "log.jsonl", "checkpoint.pt", "policies", "states", "train.out", LOCK_NAME := ".lock")


class RunLockedError(ValueError):
    """Another process is writing into this run folder."""


class Member:
    """One seed of a population: its run folder (locked for the life of the process), config, curriculum,
    progress and log.

    Resuming checks the stored config against the given one: task, curriculum and seed must match; budgets
    (``max_iters``, ``max_frames``) may change and are written back into ``config.json``; any other change
    (PPO or curriculum settings, threads, stop rule) is refused unless ``allow_changes`` is set, and then
    recorded in ``config.json`` under ``changes``."""

    curriculum: Curriculum  # set by Population (needs the trainer's task)
    test_starts: np.ndarray  # set by Population: the task's test starts

    def __init__(self, out: str | Path, config: RunConfig | None, resume: bool, allow_changes: bool = False):
        self.out = Path(out)
        mine = None if config is None else config.resolved()  # a bad config fails before anything is written
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"{self.out}: not a folder")
        self.out.mkdir(parents=True, exist_ok=True)
        busy = f"{self.out}: another barc-bench process is writing this run folder"
        self.lock = rundir.FolderLock(self.out / LOCK_NAME, busy, RunLockedError).acquire()
        with self.lock.released_on_error():
            self.changes: list[dict[str, Any]] = []
            self.starts: list[dict[str, Any]] = []  # config.json's record of every start and resume
            self.config: ResolvedRunConfig
            self.stored_hash: str | None  # the config hash of the stored run (None: a new run)
            if resume and (self.out / "config.json").is_file():
                self.config, self.stored_hash = self._resumed_config(config, mine, allow_changes)
            else:
                self.config, self.stored_hash = self._new_config(mine), None
            self.resume = resume
            self.spec = load_spec(self.config.task)
            self.goal = goal_for_seed(self.spec, self.config.seed)
            self.iteration = 0
            self.wall_time = 0.0
            self.solved_at: dict[str, Any] | None = None
            self.rng = np.random.default_rng([self.config.seed, CURRICULUM_RNG_SALT])
            self.open: OpenIteration | None = None  # the outer iteration in progress
            self.last_row: LogRow | None = None  # the last finished iteration's row, kept in checkpoints
            if not (self.out / "checkpoint.pt").is_file():
                self.refuse_without_checkpoint()
        self._clean_temporaries()

    # -- the settings -----------------------------------------------------------------------------------------
    def _resumed_config(
        self, config: RunConfig | None, mine: ResolvedRunConfig | None, allow_changes: bool
    ) -> tuple[ResolvedRunConfig, str]:
        """The stored run's config, with the budgets (and, if allowed, the settings) of ``mine``, and the hash
        of the stored one."""
        cfg_path = self.out / "config.json"
        try:
            stored = json.loads(cfg_path.read_text())
            stored_cfg = RunConfig(**stored["run"])
            self.changes = list(stored.get("changes", []))
            self.starts = list(stored.get("starts", []))
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{cfg_path}: malformed run config ({type(exc).__name__}: {exc})") from None
        stored_hash = config_hash(stored_cfg)
        if mine is None:
            return ResolvedRunConfig.stored(stored_cfg), stored_hash
        for key in UNSPECIFIED_KEEPS:  # not given: the run's own
            if getattr(config, key) is None:
                setattr(mine, key, getattr(stored_cfg, key))
        for key in ("task", "curriculum", "seed"):
            if getattr(mine, key) != getattr(stored_cfg, key):
                raise ValueError(f"{cfg_path}: run has {key}={getattr(stored_cfg, key)!r}, not {getattr(mine, key)!r}")
        changed = {
            k: [getattr(stored_cfg, k), getattr(mine, k)]
            for k in asdict(mine)
            if k not in CHANGEABLE and getattr(mine, k) != getattr(stored_cfg, k)
        }
        if changed and not allow_changes:
            raise ValueError(
                f"{cfg_path}: the run was started with other settings: "
                + "; ".join(f"{k} {v[0]!r} -> {v[1]!r}" for k, v in changed.items())
                + " (pass --allow-config-change to continue with the new ones; it is recorded)"
            )
        budget = {
            k: [getattr(stored_cfg, k), getattr(mine, k)]
            for k in CHANGEABLE
            if getattr(mine, k) != getattr(stored_cfg, k)
        }
        if changed or budget:
            self.changes.append({"changed": {**changed, **budget}})
        return mine, stored_hash

    def _new_config(self, mine: ResolvedRunConfig | None) -> ResolvedRunConfig:
        """``mine`` for a new run, in a folder that holds no run and nothing foreign."""
        if mine is None:
            raise ValueError(f"{self.out}: no run to resume (config.json missing)")
        held = [n for n in ("config.json", "log.jsonl", "checkpoint.pt") if (self.out / n).exists()]
        if (self.out / "policies").is_dir() and any((self.out / "policies").iterdir()):
            held.append("policies/")
        if (self.out / STATES).is_dir() and any((self.out / STATES).iterdir()):
            held.append(f"{STATES}/")
        if held:
            raise ValueError(
                f"{self.out} already holds a run ({', '.join(held)}); pass --resume to continue it, or "
                "choose a new folder"
            )
        foreign = sorted(p.name for p in self.out.iterdir() if p.name not in RUN_FILES)
        if foreign:
            raise ValueError(
                f"{self.out} holds files that are not a barc-bench run ({', '.join(foreign[:3])}); "
                f"choose an empty or new folder"
            )
        return mine

    # -- the folder lock --------------------------------------------------------------------------------------
    def release(self) -> None:
        if getattr(self, "lock", None) is not None:
            self.lock.release()

    def __del__(self) -> None:
        self.release()

    def _clean_temporaries(self) -> None:
        """Temporary files of atomic writes that a killed process left behind (no writer holds them now)."""
        for folder in (self.out, self.out / "policies", self.out / STATES):
            if folder.is_dir():
                for tmp in folder.glob(checkpoint.TEMP_GLOB):
                    tmp.unlink(missing_ok=True)

    # -- checkpoints and policy files ------------------------------------------------------------------------
    def state(self, trainer: PopulationTrainer, j: int) -> dict[str, Any]:
        """Everything a checkpoint holds to continue this seed exactly (``j``: its index in ``trainer``)."""
        return {
            "iteration": self.iteration,
            "wall_time": self.wall_time,
            "solved_at": self.solved_at,
            "identity": {
                "task": self.config.task,
                "curriculum": self.config.curriculum,
                "seed": self.config.seed,
                "config_hash": config_hash(self.config),
            },
            "trainer": trainer.member_state(j),
            "curriculum": self.curriculum.state_dict(),
            "rng": {"curriculum": _rng_state(self.rng)},
        }

    def restore(self, trainer: PopulationTrainer, j: int) -> None:
        """Continue from ``checkpoint.pt``: the trainer's seed ``j``, the curriculum, the RNG, the progress, an
        outer iteration left between rounds; the log is cut back to the checkpoint (repaired from it)."""
        path = self.out / "checkpoint.pt"
        state = checkpoint.load(path, ("run", "run-open"), required=("iteration", "trainer", "curriculum", "rng"))
        try:
            ident = state.get("identity")
            if not isinstance(ident, dict):
                raise ValueError("no run identity (task, curriculum, seed, config hash)")
            for key in ("task", "curriculum", "seed"):
                if ident.get(key) != getattr(self.config, key):
                    raise ValueError(
                        f"checkpoint of {key}={ident.get(key)!r}, but the run has {getattr(self.config, key)!r}"
                    )
            if ident.get("config_hash") != self.stored_hash:
                raise ValueError("checkpoint of a run with other settings (config hash differs)")
            trainer.load_member_state(j, state["trainer"])
            self.curriculum.load_state_dict(state["curriculum"])
            _set_rng_state(self.rng, state["rng"]["curriculum"])
            if state["kind"] == "run-open":  # killed between two rounds of an outer iteration
                held = dict(state["open"])
                self.open = OpenIteration.resumed(
                    self.curriculum.outer_iteration(resume=held["curriculum"]), held["sums"]
                )
        except (KeyError, ValueError, RuntimeError, TypeError) as exc:
            raise checkpoint.CheckpointError(f"{path}: checkpoint does not fit this run ({exc})") from None
        self.iteration = int(state["iteration"])
        self.wall_time = float(state["wall_time"])
        self.solved_at = state["solved_at"]
        last_row = state.get("last_row")
        self.last_row = cast(LogRow, last_row) if isinstance(last_row, dict) else None  # a row this runner wrote
        self.truncate_log(self.iteration, last_row)
        row = self.last_row
        if state["kind"] == "run" and row is not None and row.get("iteration") == self.iteration - 1:
            if not self.state_path(self.iteration - 1).is_file():  # killed after the checkpoint
                self.save_state(self.iteration - 1)
            if not self.policy_path(self.iteration - 1).is_file():  # killed after the checkpoint
                self.save_policy(trainer, j, row)  # the restored weights are that iteration's

    def state_path(self, iteration: int) -> Path:
        return state_path(self.out, iteration)

    def save_state(self, iteration: int) -> None:
        """Keep the checkpoint just written, the state at the end of outer iteration ``iteration``: any one
        iteration of the run can then be retrained from the state before it and compared bit for bit."""
        path = self.state_path(iteration)
        path.parent.mkdir(exist_ok=True)
        checkpoint.atomic_write_bytes(path, (self.out / "checkpoint.pt").read_bytes())

    def policy_path(self, iteration: int) -> Path:
        return rundir.policy_file(self.out, iteration)

    def save_policy(self, trainer: PopulationTrainer, j: int, row: LogRow) -> None:
        """The policy of the outer iteration ``row`` just ended (``trainer`` holds its weights as seed ``j``)."""
        agent = trainer.policy
        checkpoint.save(
            self.policy_path(row["iteration"]),
            {
                "task": self.spec.id,
                "iteration": row["iteration"],
                "goal": self.goal,
                "curriculum": self.config.curriculum,
                "seed": self.config.seed,
                "frames": row["frames"],
                "obs_dim": agent.obs_dim,
                "act_dim": agent.act_dim,
                "ppo": trainer.cfg.to_dict(),
                "agent": agent.export_agent(j),
            },
            kind="policy",
        )

    # -- the log ----------------------------------------------------------------------------------------------
    def rows(self) -> list[LogRow]:
        return rundir.read_log(self.out, missing_ok=True)

    def refuse_without_checkpoint(self) -> None:
        """A folder without ``checkpoint.pt`` must hold no finished iteration: the checkpoint is written before
        an iteration's log row, so log rows or policies without it are a published or pruned run folder (or
        someone else's files), which a resume would overwrite. Refuse, naming what is there."""
        rows = rundir.read_log(self.out, missing_ok=True, live=True)
        folder = self.out / "policies"
        temporaries = set(folder.glob(checkpoint.TEMP_GLOB)) if folder.is_dir() else set()
        policies = sorted(p.name for p in folder.iterdir() if p not in temporaries) if folder.is_dir() else []
        if rows or policies:
            what = [f"{len(rows)} log row(s)"] if rows else []
            what += [f"{len(policies)} policy file(s)"] if policies else []
            raise ValueError(
                f"{self.out} holds {' and '.join(what)} but no checkpoint.pt (a published or pruned run folder): "
                "it cannot be continued exactly, and resuming would overwrite it; train into a new folder"
            )

    def truncate_log(self, keep: int, last_row: LogRow | None = None) -> None:
        """Keep the log rows of the ``keep`` checkpointed iterations: drop rows written after the last
        checkpoint (including a torn last line of a killed write), and put back the checkpoint's own last row
        (``last_row``) when a kill came between the checkpoint and the log append; any other damage is an
        error naming the file and line."""
        log = self.out / "log.jsonl"
        if not log.exists() and keep == 0:
            return
        try:
            lines = log.read_bytes().decode("utf-8").splitlines() if log.exists() else []  # none: killed before
        except UnicodeDecodeError as exc:
            raise ValueError(f"{log}: not a text log (byte {exc.start} is not UTF-8): damaged or foreign") from None
        rows: list[tuple[int, str]] = []
        for lineno, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                iteration = row["iteration"]
                if isinstance(iteration, int) and iteration < keep:
                    check_row(row)  # a kept row must follow the schema: damage stops the resume before training
            except (json.JSONDecodeError, KeyError, TypeError) as exc:
                if lineno == len(lines) and len(rows) >= keep:  # an append cut short: never checkpointed
                    break
                raise ValueError(f"{log}:{lineno}: damaged log row ({type(exc).__name__}: {exc})") from None
            rows.append((iteration, line))
        kept = [line for it, line in rows if it < keep]
        have = [it for it, _ in rows if it < keep]
        if last_row is not None and have == list(range(keep - 1)) and last_row.get("iteration") == keep - 1:
            kept.append(json.dumps(last_row, sort_keys=True))  # checkpointed, then killed before the append
            have.append(keep - 1)
        if have != list(range(keep)):
            raise ValueError(
                f"{log}: rows {[it for it, _ in rows]} do not match the checkpoint's {keep} "
                f"iterations (two writers, or an edited log)"
            )
        if len(kept) != len(lines):
            checkpoint.atomic_write_bytes(log, "".join(r + "\n" for r in kept).encode())

    def append_row(self, row: LogRow) -> None:
        with open(self.out / "log.jsonl", "a") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())
