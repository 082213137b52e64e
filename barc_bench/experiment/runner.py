"""The experiment runner: outer iterations of a curriculum around TrainPolicy for a population of seeds
trained together, each seed in its own run folder with a log row and an atomic checkpoint per outer
iteration; a killed population resumes where each seed stopped and writes the same rows.

Each seed writes its own run folder (layout: :mod:`barc_bench.experiment.rundir`).

A population advances in lock-step *rounds*. Each seed's curriculum is its outer iteration written as a
generator (``Curriculum.outer_iteration``; BaRC's is Algorithm 1 top to bottom): the runner steps every active
seed's generator to its next ``Train(rho)`` request, trains all of them in one batched TrainPolicy, runs
Evaluate(rho) batched for the requests that ask for it, and sends each answer back; the generator's
``RoundEnd`` says whether that seed's outer iteration ends (a seed that passes its stage expands its BRS next
round while another retrains). Seeds whose outer iteration ended in the same round are evaluated on their
test starts together. A seed that is solved or out of budget stops costing anything. Nothing a seed computes
depends on the others, so its log rows (timings aside) are those it writes alone.

Checkpoints: at the end of every outer iteration, and after every round of an outer iteration that goes on
(BaRC's repeat loop, which may last hundreds of rounds before its stage passes): such a checkpoint (kind
``"run-open"``) also holds the open iteration (its round logs and sums, and the curriculum's
``open_state``), and a resume goes on with the next round. Earlier barc-bench versions refuse it by its
kind instead of restarting the iteration from a changed curriculum state.

Timings: in a population, work shared by several seeds (a round of TrainPolicy, a batched evaluation) is
split evenly between them in each seed's ``time`` split and ``wall_time``.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from barc_bench.curricula import build_curriculum_config, entry, make_curriculum
from barc_bench.curricula.base import Trained
from barc_bench.experiment import checkpoint, rundir
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.rollouts import evaluate_population
from barc_bench.rl.train import PopulationTrainer
from barc_bench.sim.core import set_thread_cap
from barc_bench.spec import goal_for_seed, is_solved, load_spec

CURRICULUM_RNG_SALT = 2019  # a seed's curriculum RNG is default_rng([seed, salt]): apart from its torch seed
TIMING_KEYS = ("wall_time", "time")  # log fields that legitimately differ between identical runs
SHARED_KEYS = ("task", "curriculum", "ppo", "curriculum_config", "threads", "portable")  # equal within a population


@dataclass
class RunConfig:
    task: str
    curriculum: str
    seed: int
    max_iters: int | None = None
    """Outer iterations at most (None: the task's protocol.max_outer_iters)."""
    max_frames: int | None = None
    """Environment frames at most (None: the task's protocol.max_frames)."""
    ppo: dict[str, Any] | None = None
    """PPOConfig overrides (None: none; on resume: the run's own)."""
    curriculum_config: dict[str, Any] | None = None
    """Curriculum config overrides, e.g. ppo_iters, n_new (None: none; on resume: the run's own)."""
    threads: int | None = None
    """Torch and MuJoCo threads (None: all cores; on resume: the run's own)."""
    stop_when_solved: bool | None = None
    """End the run once solved (None: True; on resume: the run's own)."""
    portable: bool | None = None
    """Train with CPU-independent kernels on one thread (:mod:`barc_bench.experiment.portable`), so that the
    run retrains bit for bit on any x86-64 CPU (None: False; on resume: the run's own)."""

    def resolved(self) -> RunConfig:
        spec = load_spec(self.task)
        entry(self.curriculum)  # an unknown name fails here
        for key in ("seed", "max_iters", "max_frames", "threads"):
            value = getattr(self, key)
            if key == "threads" and self.portable and value not in (None, 1):
                raise ValueError(f"a portable run trains on one thread, got threads={value!r}")
            if value is not None and (
                not isinstance(value, int) or isinstance(value, bool) or value < 0 or (key != "seed" and value < 1)
            ):
                raise ValueError(
                    f"{key} must be a {'non-negative' if key == 'seed' else 'positive'} integer, got {value!r}"
                )
        PPOConfig.from_dict(dict(self.ppo or {}))  # bad settings fail here, before any folder is touched
        build_curriculum_config(self.curriculum, self.curriculum_config)
        return RunConfig(
            task=spec.id,
            curriculum=self.curriculum,
            seed=int(self.seed),
            max_iters=self.max_iters if self.max_iters is not None else spec["protocol"]["max_outer_iters"],
            max_frames=self.max_frames if self.max_frames is not None else spec["protocol"]["max_frames"],
            ppo=dict(self.ppo or {}),
            curriculum_config=dict(self.curriculum_config or {}),
            threads=1 if self.portable else self.threads,
            stop_when_solved=True if self.stop_when_solved is None else bool(self.stop_when_solved),
            portable=bool(self.portable),
        )


def _rng_state(g: np.random.Generator) -> dict:
    return g.bit_generator.state


def stops(run: RunConfig | dict[str, Any], iterations: int, frames: int, solved: bool) -> bool:
    """The stopping rule of a run (``run``: its config, or config.json's ``run`` table): the outer-iteration or
    frame budget is spent, or the run is solved and stops when solved."""
    get = run.get if isinstance(run, dict) else lambda key, default=None: getattr(run, key)
    return bool(
        iterations >= get("max_iters") or frames >= get("max_frames") or (get("stop_when_solved", True) and solved)
    )


def _set_rng_state(g: np.random.Generator, state: dict) -> None:
    g.bit_generator.state = state


RUN_FILES = ("config.json", "log.jsonl", "checkpoint.pt", "policies", "train.out", LOCK_NAME := ".lock")
CHANGEABLE = ("max_iters", "max_frames")  # settings a resume may change without --allow-config-change
UNSPECIFIED_KEEPS = ("max_iters", "max_frames", "ppo", "curriculum_config", "threads", "stop_when_solved", "portable")


def config_hash(cfg: RunConfig) -> str:
    """Hash of what defines a run's trajectory (not its budget): checkpoints carry it."""
    ident = {k: v for k, v in asdict(cfg).items() if k not in (*CHANGEABLE, "threads", "stop_when_solved")}
    if not ident["portable"]:
        del ident["portable"]  # runs from before the option hash as they did
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


class RunLockedError(ValueError):
    """Another process is writing into this run folder."""


class Member:
    """One seed of a population: its run folder (locked for the life of the process), config, curriculum,
    progress and log.

    Resuming checks the stored config against the given one: task, curriculum and seed must match; budgets
    (``max_iters``, ``max_frames``) may change and are written back into ``config.json``; any other change
    (PPO or curriculum settings, threads, stop rule) is refused unless ``allow_changes`` is set, and then
    recorded in ``config.json`` under ``changes``."""

    def __init__(self, out: str | Path, config: RunConfig | None, resume: bool, allow_changes: bool = False):
        self.out = Path(out)
        cfg_path = self.out / "config.json"
        mine = None if config is None else config.resolved()  # a bad config fails before anything is written
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"{self.out}: not a folder")
        self._lock_fd = None
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock()
        self.changes: list[dict[str, Any]] = []
        if resume and cfg_path.is_file():
            try:
                stored = json.loads(cfg_path.read_text())
                stored_cfg = RunConfig(**stored["run"])
                self.changes = list(stored.get("changes", []))
            except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
                self.release()
                raise ValueError(f"{cfg_path}: malformed run config ({type(exc).__name__}: {exc})") from None
            self.stored_hash = config_hash(stored_cfg)
            if mine is not None:
                for key in UNSPECIFIED_KEEPS:  # not given: the run's own
                    if getattr(config, key) is None:
                        setattr(mine, key, getattr(stored_cfg, key))
                for key in ("task", "curriculum", "seed"):
                    if getattr(mine, key) != getattr(stored_cfg, key):
                        self.release()
                        raise ValueError(
                            f"{cfg_path}: run has {key}={getattr(stored_cfg, key)!r}, not {getattr(mine, key)!r}"
                        )
                changed = {
                    k: [getattr(stored_cfg, k), getattr(mine, k)]
                    for k in asdict(mine)
                    if k not in CHANGEABLE and getattr(mine, k) != getattr(stored_cfg, k)
                }
                if changed and not allow_changes:
                    self.release()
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
                stored_cfg = mine
            self.config = stored_cfg
        else:
            if config is None:
                self.release()
                raise ValueError(f"{self.out}: no run to resume (config.json missing)")
            held = [n for n in ("config.json", "log.jsonl", "checkpoint.pt") if (self.out / n).exists()]
            if (self.out / "policies").is_dir() and any((self.out / "policies").iterdir()):
                held.append("policies/")
            if held:
                self.release()
                raise ValueError(
                    f"{self.out} already holds a run ({', '.join(held)}); pass --resume to continue it, or "
                    "choose a new folder"
                )
            foreign = sorted(p.name for p in self.out.iterdir() if p.name not in RUN_FILES)
            if foreign:
                self.release()
                raise ValueError(
                    f"{self.out} holds files that are not a barc-bench run ({', '.join(foreign[:3])}); "
                    f"choose an empty or new folder"
                )
            self.config = mine
            self.stored_hash = None
        self.resume = resume
        self.spec = load_spec(self.config.task)
        self.goal = goal_for_seed(self.spec, self.config.seed)
        self.iteration = 0
        self.wall_time = 0.0
        self.solved_at: dict[str, Any] | None = None
        self.curriculum = None  # set by Population (needs the trainer's task)
        self.rng = np.random.default_rng([self.config.seed, CURRICULUM_RNG_SALT])
        self.open: dict[str, Any] | None = None  # the outer iteration in progress
        self.last_row: dict[str, Any] | None = None  # the last finished iteration's row, kept in checkpoints
        if not (self.out / "checkpoint.pt").is_file():
            try:
                self.refuse_without_checkpoint()
            except ValueError:
                self.release()
                raise
        self._clean_temporaries()

    # -- the folder lock --------------------------------------------------------------------------------------
    def _lock(self) -> None:
        busy = f"{self.out}: another barc-bench process is writing this run folder"
        self._lock_fd = rundir.hold_folder_lock(self.out / LOCK_NAME, busy, RunLockedError)

    def release(self) -> None:
        if getattr(self, "_lock_fd", None) is not None:
            os.close(self._lock_fd)  # closing the descriptor drops the flock
            self._lock_fd = None

    def __del__(self):
        self.release()

    def _clean_temporaries(self) -> None:
        """Temporary files of atomic writes that a killed process left behind (no writer holds them now)."""
        for folder in (self.out, self.out / "policies"):
            if folder.is_dir():
                for tmp in folder.glob(checkpoint.TEMP_GLOB):
                    tmp.unlink(missing_ok=True)

    # -- the log ----------------------------------------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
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

    def truncate_log(self, keep: int, last_row: dict[str, Any] | None = None) -> None:
        """Keep the log rows of the ``keep`` checkpointed iterations: drop rows written after the last
        checkpoint (including a torn last line of a killed write), and put back the checkpoint's own last row
        (``last_row``) when a kill came between the checkpoint and the log append; any other damage is an
        error naming the file and line."""
        log = self.out / "log.jsonl"
        if not log.exists() and keep == 0:
            return
        lines = log.read_text().splitlines() if log.exists() else []  # a kill before the first row's append
        rows = []
        for lineno, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                iteration = row["iteration"]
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

    def append_row(self, row: dict[str, Any]) -> None:
        with open(self.out / "log.jsonl", "a") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


class Population:
    """Seeds of one (task, curriculum, PPO config) trained together; ``outs[j]`` is seed j's run folder.

    ``configs`` (one per folder, differing in ``seed`` and budgets only) start or extend runs; with
    ``resume`` a folder that holds a run continues it (``configs`` may then be None)."""

    def __init__(
        self,
        outs: list[str | Path],
        configs: list[RunConfig] | None = None,
        resume: bool = False,
        allow_changes: bool = False,
    ):
        if configs is not None and len(configs) != len(outs):
            raise ValueError(f"{len(outs)} run folders but {len(configs)} configs")
        if len({Path(o).resolve() for o in outs}) != len(outs):
            raise ValueError(f"run folders must differ: {[str(o) for o in outs]}")
        self.members: list[Member] = []
        try:
            for j, o in enumerate(outs):
                self.members.append(Member(o, None if configs is None else configs[j], resume, allow_changes))
            self._setup()
        except BaseException:
            for m in self.members:
                m.release()
            raise

    def _setup(self) -> None:
        first = self.members[0].config
        for m in self.members[1:]:
            for key in SHARED_KEYS:
                if getattr(m.config, key) != getattr(first, key):
                    raise ValueError(
                        f"a population shares {key}: {m.out} has {getattr(m.config, key)!r}, "
                        f"{self.members[0].out} has {getattr(first, key)!r}"
                    )
        seeds = [m.config.seed for m in self.members]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds of a population must differ, got {seeds}")
        self.spec = self.members[0].spec
        if first.portable:
            from barc_bench.experiment import portable

            unpinned = portable.problems()
            if unpinned:
                raise ValueError(
                    "a portable run needs a process started with the portable settings (barc-bench train "
                    f"--portable re-executes itself with them): {'; '.join(unpinned)}"
                )
        if first.threads:
            torch.set_num_threads(first.threads)
            set_thread_cap(first.threads)
        self.ppo_cfg = PPOConfig.from_dict(first.ppo)
        nthread = None if not first.threads else (0 if first.threads == 1 else first.threads)
        self.trainer = PopulationTrainer(self.spec, self.ppo_cfg, seeds, [m.goal for m in self.members], nthread)
        for j, m in enumerate(self.members):
            m.curriculum = make_curriculum(
                first.curriculum, self.spec, self.trainer.tasks[j], m.rng, first.curriculum_config
            )
            m.test_starts = self.trainer.tasks[j].test_starts()
            if m.resume and (m.out / "checkpoint.pt").is_file():
                self._restore(j)
            else:
                m.truncate_log(0)  # a torn first row of a run killed in its first iteration
            checkpoint.atomic_write_json(
                m.out / "config.json",
                {
                    "run": asdict(m.config),
                    "ppo": self.ppo_cfg.to_dict(),
                    "curriculum": asdict(m.curriculum.config),
                    "goal": m.goal,
                    "gamma": self.trainer.gamma,
                    "spec_file": self.spec.path.name,
                    "changes": m.changes,
                },
            )
        self.verbose = False

    # -- state --------------------------------------------------------------------------------------------
    def _state(self, j: int) -> dict[str, Any]:
        m = self.members[j]
        return {
            "iteration": m.iteration,
            "wall_time": m.wall_time,
            "solved_at": m.solved_at,
            "identity": {
                "task": m.config.task,
                "curriculum": m.config.curriculum,
                "seed": m.config.seed,
                "config_hash": config_hash(m.config),
            },
            "trainer": self.trainer.member_state(j),
            "curriculum": m.curriculum.state_dict(),
            "rng": {"curriculum": _rng_state(m.rng)},
        }

    def _restore(self, j: int) -> None:
        m = self.members[j]
        path = m.out / "checkpoint.pt"
        state = checkpoint.load(path, ("run", "run-open"), required=("iteration", "trainer", "curriculum", "rng"))
        try:
            ident = state.get("identity")
            if not isinstance(ident, dict):
                raise ValueError("no run identity (task, curriculum, seed, config hash)")
            for key in ("task", "curriculum", "seed"):
                if ident.get(key) != getattr(m.config, key):
                    raise ValueError(
                        f"checkpoint of {key}={ident.get(key)!r}, but the run has {getattr(m.config, key)!r}"
                    )
            if ident.get("config_hash") != m.stored_hash:
                raise ValueError("checkpoint of a run with other settings (config hash differs)")
            self.trainer.load_member_state(j, state["trainer"])
            m.curriculum.load_state_dict(state["curriculum"])
            _set_rng_state(m.rng, state["rng"]["curriculum"])
            if state["kind"] == "run-open":  # killed between two rounds of an outer iteration
                held = dict(state["open"])
                m.open = {**held["sums"], "outer": m.curriculum.outer_iteration(resume=held["curriculum"])}
        except (KeyError, ValueError, RuntimeError, TypeError) as exc:
            raise checkpoint.CheckpointError(f"{path}: checkpoint does not fit this run ({exc})") from None
        m.iteration = int(state["iteration"])
        m.wall_time = float(state["wall_time"])
        m.solved_at = state["solved_at"]
        last_row = state.get("last_row")
        m.last_row = last_row if isinstance(last_row, dict) else None
        m.truncate_log(m.iteration, last_row)
        if state["kind"] == "run" and isinstance(last_row, dict) and last_row.get("iteration") == m.iteration - 1:
            if not self._policy_path(j, m.iteration - 1).is_file():  # killed after the checkpoint
                self._save_policy(j, last_row)  # the restored weights are that iteration's

    # -- the loop -----------------------------------------------------------------------------------------
    def finished(self, j: int) -> bool:
        m = self.members[j]
        return stops(m.config, m.iteration, self.trainer.frames[j], m.solved_at is not None)

    def active(self) -> list[int]:
        return [j for j in range(len(self.members)) if not self.finished(j)]

    def run(
        self,
        progress: bool | None = None,
        verbose: bool = True,
        on_row: Callable[[int, dict[str, Any]], object] | None = None,
    ) -> list[list[dict[str, Any]]]:
        """Rounds until every seed has spent its budget or solved the task; returns each seed's log rows.

        ``progress``: a tqdm bar on stderr (default: when stderr is a terminal), else one line per outer
        iteration (and round, with ``verbose``), iterations counted from 1. ``on_row(j, row)`` is called with
        each log row of seed ``j`` as it is written (e.g. a TensorBoard writer)."""
        progress = sys.stderr.isatty() if progress is None else progress
        self.verbose = not progress and verbose
        bar = None
        if progress:
            from tqdm import tqdm

            total = sum(m.config.max_iters for m in self.members)
            bar = tqdm(
                total=total,
                initial=sum(m.iteration for m in self.members),
                desc=f"{self.members[0].config.curriculum} x{len(self.members)}",
            )
        while self.active():
            for j, row in self.round():
                m = self.members[j]
                if on_row is not None:
                    on_row(j, row)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(seed=m.config.seed, success=f"{row['test_success']:.2f}", frames=row["frames"])
                elif verbose:
                    print(
                        f"[{m.config.curriculum} {self.spec.name} seed {m.config.seed}] iteration "
                        f"{row['iteration'] + 1}/{m.config.max_iters}: test success {row['test_success']:.3f}, return "
                        f"{row['test_return']:.1f}, frames {row['frames']}, {row['time']['total']:.1f} s",
                        flush=True,
                    )
        if bar is not None:
            bar.update(bar.total - bar.n)
            bar.close()
        return [m.rows() for m in self.members]

    def round(self) -> list[tuple[int, dict[str, Any]]]:
        """One lock-step round: every active seed trains once; returns the log rows of the outer iterations
        that ended in it."""
        t_round = time.perf_counter()
        active = self.active()
        own: dict[int, float] = {}  # each seed's own curriculum time this round
        requests = []
        for j in active:  # each seed's curriculum, up to its next TrainPolicy
            m = self.members[j]
            t0 = time.perf_counter()
            if m.open is None:
                m.open = {
                    "outer": m.curriculum.outer_iteration(),
                    "stage": {},
                    "rounds": [],
                    "episodes": 0,
                    "returns": 0.0,
                    "curriculum": 0.0,
                    "evaluation": 0.0,
                    "evaluate_rho": 0.0,
                    "simulation": 0.0,
                    "learning": 0.0,
                    "total": 0.0,
                }
            requests.append(next(m.open["outer"]))
            own[j] = time.perf_counter() - t0
        # TrainPolicy, one batch for every active seed
        iters = self.members[active[0]].curriculum.config.ppo_iters
        before = [dict(self.trainer.timings[j]) for j in active]
        smaps = self.trainer.train_policy(active, [r.rho for r in requests], iters)
        for j, b in zip(active, before, strict=True):
            t = {key: self.trainer.timings[j][key] - b[key] for key in b}
            self.members[j].open["simulation"] += t["simulation"]
            self.members[j].open["learning"] += t["inference"] + t["update"]
        # Evaluate(rho, pi) of the seeds whose curriculum asks for it, batched
        need = [i for i, r in enumerate(requests) if r.evaluate]
        t0 = time.perf_counter()
        evals = evaluate_population(
            self.trainer.policy,
            self.spec,
            [
                (active[i], smaps[i].starts, self.members[active[i]].goal, self.members[active[i]].config.seed)
                for i in need
            ],
        )
        t_eval = time.perf_counter() - t0
        rho_success = {i: r.success for i, r in zip(need, evals, strict=True)}
        ended = []
        for i, j in enumerate(active):  # each seed's curriculum, from TrainPolicy to the end of its round
            m = self.members[j]
            smap = smaps[i]
            if i in rho_success:
                m.open["evaluation"] += t_eval / len(need)
                m.open["evaluate_rho"] += t_eval / len(need)
            t0 = time.perf_counter()
            result = m.open["outer"].send(Trained(smap, rho_success.get(i)))
            own[j] += time.perf_counter() - t0
            m.open["stage"] = result.stage
            m.open["episodes"] += smap.total_episodes
            m.open["returns"] += float(smap.returns.sum())
            stats = dict(self.trainer.last_stats[j])
            m.open["rounds"].append(
                {
                    **result.log,
                    "rho": len(smap.starts),
                    "train_episodes": smap.total_episodes,
                    "train_success": float(np.nansum(smap.successes) / max(smap.total_episodes, 1)),
                    "ppo": stats,
                }
            )
            if self.verbose:
                r = m.open["rounds"][-1]
                print(
                    f"  seed {m.config.seed} iteration {m.iteration + 1} round {len(m.open['rounds'])}: "
                    f"{r['train_episodes']} episodes, success {r['train_success']:.2f}, frames "
                    f"{self.trainer.frames[j]}"
                    + (f", selected {r['frac_selected']:.2f}" if "frac_selected" in r else "")
                    + (f", evaluate {r['frac_successful']:.2f}" if "frac_successful" in r else ""),
                    flush=True,
                )
            if result.done or self.trainer.frames[j] >= m.config.max_frames:  # a stage may not outlive the budget
                m.open["outer"].close()
                ended.append(j)
        t0 = time.perf_counter()
        tests = evaluate_population(
            self.trainer.policy,
            self.spec,
            [(j, self.members[j].test_starts, self.members[j].goal, self.members[j].config.seed) for j in ended],
        )
        t_test = time.perf_counter() - t0
        # the round's wall time not spent in a seed's own curriculum work is split evenly
        shared = (time.perf_counter() - t_round - sum(own.values())) / len(active)
        for j in active:
            m = self.members[j]
            m.open["curriculum"] += own[j]
            m.open["total"] += own[j] + shared
        rows = []
        for j, ev in zip(ended, tests, strict=True):
            self.members[j].open["evaluation"] += t_test / len(ended)
            rows.append((j, self._end_iteration(j, ev)))
        for j in active:
            if j not in ended:
                self._save_open(j)
        return rows

    def _save_open(self, j: int) -> None:
        """Checkpoint seed ``j`` between two rounds of its outer iteration (when its curriculum can resume
        one), so that a kill loses at most the round in progress."""
        m = self.members[j]
        held = m.curriculum.open_state()
        if held is None:
            return
        sums = {k: v for k, v in m.open.items() if k != "outer"}
        payload = {**self._state(j), "last_row": m.last_row, "open": {"sums": sums, "curriculum": held}}
        checkpoint.save(m.out / "checkpoint.pt", payload, kind="run-open")

    def _end_iteration(self, j: int, ev) -> dict[str, Any]:
        m = self.members[j]
        it = m.open
        m.open = None
        frames = self.trainer.frames[j]
        m.wall_time += it["total"]
        if m.solved_at is None and is_solved(self.spec, ev.success_rate):
            m.solved_at = {"iteration": m.iteration, "frames": frames}
        last = it["rounds"][-1]
        row = {
            "iteration": m.iteration,
            "frames": frames,
            "test_success": ev.success_rate,
            "test_return": ev.mean_return,
            "train_episode_return": it["returns"] / max(it["episodes"], 1),
            "train_episodes": it["episodes"],
            "rounds": len(it["rounds"]),
            "round_log": it["rounds"],
            "n_starts": last.get("n_starts"),
            "n_old_starts": last.get("n_old_starts"),
            "brs_bounds": it["stage"].get("brs_bounds"),
            "solved": m.solved_at is not None,
            "wall_time": m.wall_time,
            "time": {
                "total": it["total"],
                "simulation": it["simulation"],
                "learning": it["learning"],
                # reachability + BRS sampling + selection for BaRC, random rollouts for random
                "curriculum": it["curriculum"],
                "evaluation": it["evaluation"],  # test starts + BaRC's Evaluate(rho)
                "evaluate_rho": it["evaluate_rho"],  # BaRC's Evaluate(rho) alone
            },
        }
        m.iteration += 1
        # The checkpoint (holding the row) comes first, then the iteration's policy, then the log row: a kill
        # after the checkpoint is repaired from it on resume (policy and row), so a folder without a
        # checkpoint never holds a policy or row from a kill of this run.
        checkpoint.save(m.out / "checkpoint.pt", {**self._state(j), "last_row": row}, kind="run")
        m.last_row = row
        self._save_policy(j, row)
        m.append_row(row)
        return row

    def _policy_path(self, j: int, iteration: int) -> Path:
        return self.members[j].out / "policies" / f"iter_{iteration:04d}.pt"

    def _save_policy(self, j: int, row: dict[str, Any]) -> None:
        """The policy of the outer iteration ``row`` just ended (the trainer holds its weights)."""
        m, agent = self.members[j], self.trainer.policy
        checkpoint.save(
            self._policy_path(j, row["iteration"]),
            {
                "task": self.spec.id,
                "iteration": row["iteration"],
                "goal": m.goal,
                "curriculum": m.config.curriculum,
                "seed": m.config.seed,
                "frames": row["frames"],
                "obs_dim": agent.obs_dim,
                "act_dim": agent.act_dim,
                "ppo": self.ppo_cfg.to_dict(),
                "agent": agent.export_agent(j),
            },
            kind="policy",
        )

    def close(self) -> None:
        self.trainer.close()
        for m in self.members:
            m.release()


class Run:
    """One training run in a folder: a population of one seed."""

    def __init__(
        self, out: str | Path, config: RunConfig | None = None, resume: bool = False, allow_changes: bool = False
    ):
        self.population = Population([out], None if config is None else [config], resume, allow_changes)
        self.member = self.population.members[0]
        self.out, self.config, self.spec = self.member.out, self.member.config, self.population.spec
        self.trainer = self.population.trainer

    @property
    def solved_at(self) -> dict[str, Any] | None:
        return self.member.solved_at

    @property
    def iteration(self) -> int:
        return self.member.iteration

    def run(self, progress: bool | None = None, verbose: bool = True) -> list[dict[str, Any]]:
        """Outer iterations until the budget is spent or the task is solved; returns the log rows."""
        return self.population.run(progress, verbose)[0]

    def rows(self) -> list[dict[str, Any]]:
        return self.member.rows()

    def close(self) -> None:
        self.population.close()


def population_dirs(out: str | Path, seeds: list[int]) -> list[Path]:
    """Run folders of a population trained with ``--seeds``: ``OUT/seed<k>``."""
    return [Path(out) / f"seed{s}" for s in seeds]


def strip_timing(row: dict[str, Any]) -> dict[str, Any]:
    """A log row without the fields that depend on the machine's speed."""
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}
