"""The experiment runner: outer iterations of a curriculum around TrainPolicy, with a log row and an atomic
checkpoint per outer iteration; a killed run resumes where it stopped and writes the same rows.

Run folder: ``config.json`` (everything that defines the run), ``log.jsonl`` (one row per outer
iteration), ``checkpoint.pt`` (latest full state), ``policies/iter_NNNN.pt`` (policy after each iteration).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from barc_bench import checkpoint
from barc_bench.curricula import CURRICULA, make_curriculum
from barc_bench.protocol import goal_for_seed, is_solved
from barc_bench.rl.config import PPOConfig
from barc_bench.rl.evaluate import evaluate
from barc_bench.rl.train import Trainer
from barc_bench.spec import load_spec

TIMING_KEYS = ("wall_time", "time")  # log fields that legitimately differ between identical runs


@dataclass
class RunConfig:
    task: str
    curriculum: str
    seed: int
    max_iters: int | None = None
    """Outer iterations at most (None: the task's protocol.max_outer_iters)."""
    max_frames: int | None = None
    """Environment frames at most (None: the task's protocol.max_frames)."""
    ppo: dict[str, Any] = field(default_factory=dict)
    """PPOConfig overrides."""
    curriculum_config: dict[str, Any] = field(default_factory=dict)
    """Curriculum config overrides (e.g. ppo_iters, n_new)."""
    threads: int | None = None
    """Torch and MuJoCo threads (None: all cores)."""
    stop_when_solved: bool = True

    def resolved(self) -> RunConfig:
        spec = load_spec(self.task)
        if self.curriculum not in CURRICULA:
            raise ValueError(f"unknown curriculum {self.curriculum!r}; choose from {sorted(CURRICULA)}")
        return RunConfig(
            task=spec.id, curriculum=self.curriculum, seed=int(self.seed),
            max_iters=self.max_iters if self.max_iters is not None else spec["protocol"]["max_outer_iters"],
            max_frames=self.max_frames if self.max_frames is not None else spec["protocol"]["max_frames"],
            ppo=dict(self.ppo), curriculum_config=dict(self.curriculum_config), threads=self.threads,
            stop_when_solved=self.stop_when_solved,
        )


def _rng_state(g: np.random.Generator) -> dict:
    return g.bit_generator.state


def _set_rng_state(g: np.random.Generator, state: dict) -> None:
    g.bit_generator.state = state


class Run:
    """One training run in a folder."""

    def __init__(self, out: str | Path, config: RunConfig | None = None, resume: bool = False):
        self.out = Path(out)
        cfg_path = self.out / "config.json"
        if resume and cfg_path.is_file():
            stored = json.loads(cfg_path.read_text())
            stored_cfg = RunConfig(**stored["run"])
            if config is not None:
                mine = config.resolved()
                for key in ("task", "curriculum", "seed"):
                    if getattr(mine, key) != getattr(stored_cfg, key):
                        raise ValueError(f"{cfg_path}: run has {key}={getattr(stored_cfg, key)!r}, "
                                         f"not {getattr(mine, key)!r}")
                # budgets may be extended on resume; everything else comes from the stored config
                stored_cfg.max_iters, stored_cfg.max_frames = mine.max_iters, mine.max_frames
            self.config = stored_cfg
        else:
            if config is None:
                raise ValueError(f"{self.out}: no run to resume (config.json missing)")
            if (self.out / "log.jsonl").exists() or (self.out / "checkpoint.pt").exists():
                raise ValueError(f"{self.out} already holds a run; pass --resume to continue it")
            self.config = config.resolved()
        cfg = self.config
        self.spec = load_spec(cfg.task)
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        self.goal = goal_for_seed(self.spec, cfg.seed)
        self.ppo_cfg = PPOConfig(**cfg.ppo)
        nthread = None if not cfg.threads else (0 if cfg.threads == 1 else cfg.threads)
        self.trainer = Trainer(cfg.task, self.ppo_cfg, seed=cfg.seed, goal=self.goal, nthread=nthread)
        self.task = self.trainer.env.vector_env.task
        self.rng = np.random.default_rng([cfg.seed, 2019])
        self.curriculum = make_curriculum(cfg.curriculum, self.spec, self.task, self.rng, cfg.curriculum_config)
        self.test_starts = self.task.test_starts()
        self.iteration = 0
        self.wall_time = 0.0
        self.solved_at: dict[str, Any] | None = None
        self.verbose = False
        if resume and (self.out / "checkpoint.pt").is_file():
            self._restore()
        else:
            self._truncate_log(0)  # a run killed before its first checkpoint starts over cleanly
            self.out.mkdir(parents=True, exist_ok=True)
            checkpoint.atomic_write_json(cfg_path, {
                "run": asdict(cfg), "ppo": self.ppo_cfg.to_dict(),
                "curriculum": asdict(self.curriculum.config), "goal": self.goal,
                "gamma": self.trainer.gamma, "spec_file": self.spec.path.name,
            })

    # -- state --------------------------------------------------------------------------------------------
    def _state(self) -> dict[str, Any]:
        venv = self.trainer.env.vector_env
        return {
            "iteration": self.iteration, "wall_time": self.wall_time, "solved_at": self.solved_at,
            "trainer": self.trainer.state_dict(), "curriculum": self.curriculum.state_dict(),
            "rng": {"curriculum": _rng_state(self.rng), "torch": torch.get_rng_state(),
                    "envs": [_rng_state(g) for g in venv.sim.rngs],
                    "pending_seeds": list(self.trainer.env._pending_seeds)},
        }

    def _restore(self) -> None:
        path = self.out / "checkpoint.pt"
        state = checkpoint.load(path, "run", required=("iteration", "trainer", "curriculum", "rng"))
        try:
            self.trainer.load_state_dict(state["trainer"])
            self.curriculum.load_state_dict(state["curriculum"])
            _set_rng_state(self.rng, state["rng"]["curriculum"])
            torch.set_rng_state(state["rng"]["torch"])
            for g, s in zip(self.trainer.env.vector_env.sim.rngs, state["rng"]["envs"], strict=True):
                _set_rng_state(g, s)
            self.trainer.env._pending_seeds = list(state["rng"]["pending_seeds"])
        except (KeyError, ValueError, RuntimeError, TypeError) as exc:
            raise checkpoint.CheckpointError(f"{path}: checkpoint does not fit this run ({exc})") from None
        self.iteration = int(state["iteration"])
        self.wall_time = float(state["wall_time"])
        self.solved_at = state["solved_at"]
        self._truncate_log(self.iteration)

    def _truncate_log(self, keep: int) -> None:
        """Drop log rows past the checkpoint (written by an iteration whose checkpoint never landed)."""
        log = self.out / "log.jsonl"
        if not log.exists():
            return
        rows = [line for line in log.read_text().splitlines() if line.strip()]
        kept = [r for r in rows if json.loads(r)["iteration"] < keep]
        if len(kept) != len(rows):
            checkpoint.atomic_write_bytes(log, "".join(r + "\n" for r in kept).encode())

    def rows(self) -> list[dict[str, Any]]:
        log = self.out / "log.jsonl"
        return [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []

    # -- the loop -----------------------------------------------------------------------------------------
    def finished(self) -> bool:
        cfg = self.config
        return (self.iteration >= cfg.max_iters or self.trainer.frames >= cfg.max_frames
                or (cfg.stop_when_solved and self.solved_at is not None))

    def run(self, progress: bool | None = None, verbose: bool = True) -> list[dict[str, Any]]:
        """Outer iterations until the budget is spent or the task is solved; returns the log rows."""
        progress = sys.stderr.isatty() if progress is None else progress
        self.verbose = not progress and verbose
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=self.config.max_iters, initial=self.iteration, desc=f"{self.config.curriculum}")
        while not self.finished():
            row = self.outer_iteration()
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=f"{row['test_success']:.2f}", frames=row["frames"])
            else:
                print(f"[{self.config.curriculum} {self.spec.name} seed {self.config.seed}] iteration "
                      f"{row['iteration']}: test success {row['test_success']:.3f}, return {row['test_return']:.1f}, "
                      f"frames {row['frames']}, {row['time']['total']:.1f} s", flush=True)
        if bar is not None:
            bar.close()
        return self.rows()

    def outer_iteration(self) -> dict[str, Any]:
        t_start = time.perf_counter()
        sim0, learn0 = self.trainer.timings["simulation"], self.trainer.timings["learning"]
        t0 = time.perf_counter()
        stage = self.curriculum.begin_iteration()
        t_curr = time.perf_counter() - t0
        rounds, episodes, returns = [], 0, 0.0
        self._t_stage_eval = 0.0
        iters = self.curriculum.config.ppo_iters
        while True:
            t0 = time.perf_counter()
            rho = self.curriculum.propose()
            t_curr += time.perf_counter() - t0
            smap = self.trainer.train_policy(rho, iters)
            episodes += smap.total_episodes
            returns += float(smap.returns.sum())
            t0 = time.perf_counter()
            result = self.curriculum.update(smap, self._evaluate_starts)
            t_curr += time.perf_counter() - t0
            rounds.append({**result.log, "rho": len(rho), "train_episodes": smap.total_episodes,
                           "train_success": float(np.nansum(smap.successes) / max(smap.total_episodes, 1))})
            if self.verbose:
                r = rounds[-1]
                print(f"  iteration {self.iteration} round {len(rounds)}: {r['train_episodes']} episodes, "
                      f"success {r['train_success']:.2f}, frames {self.trainer.frames}"
                      + (f", selected {r['frac_selected']:.2f}" if "frac_selected" in r else "")
                      + (f", evaluate {r['frac_successful']:.2f}" if "frac_successful" in r else ""), flush=True)
            if result.done:
                break
        t0 = time.perf_counter()
        ev = evaluate(self.trainer.agent.act_deterministic, self.spec, self.test_starts, goal=self.goal,
                      seed=self.config.seed)
        t_eval = time.perf_counter() - t0
        total = time.perf_counter() - t_start
        self.wall_time += total
        if self.solved_at is None and is_solved(self.spec, ev.success_rate):
            self.solved_at = {"iteration": self.iteration, "frames": self.trainer.frames}
        last = rounds[-1]
        row = {
            "iteration": self.iteration,
            "frames": self.trainer.frames,
            "test_success": ev.success_rate,
            "test_return": ev.mean_return,
            "train_episode_return": returns / max(episodes, 1),
            "train_episodes": episodes,
            "rounds": len(rounds),
            "round_log": rounds,
            "n_starts": last.get("n_starts"),
            "n_old_starts": last.get("n_old_starts"),
            "brs_bounds": stage.get("brs_bounds"),
            "solved": self.solved_at is not None,
            "wall_time": self.wall_time,
            "time": {
                "total": total,
                "simulation": self.trainer.timings["simulation"] - sim0,
                "learning": self.trainer.timings["learning"] - learn0,
                # reachability + BRS sampling + selection for BaRC, random rollouts for random
                "curriculum": t_curr - self._t_stage_eval,
                "evaluation": t_eval + self._t_stage_eval,  # test starts + BaRC's Evaluate(rho)
            },
        }
        self.iteration += 1
        self._append_row(row)
        agent = self.trainer.agent
        checkpoint.save(self.out / "policies" / f"iter_{row['iteration']:04d}.pt",
                        {"task": self.spec.id, "iteration": row["iteration"], "goal": self.goal,
                         "obs_dim": agent.obs_dim, "act_dim": agent.act_dim, "ppo": self.ppo_cfg.to_dict(),
                         "agent": agent.state_dict()}, kind="policy")
        checkpoint.save(self.out / "checkpoint.pt", self._state(), kind="run")
        return row

    def _evaluate_starts(self, starts: np.ndarray) -> np.ndarray:
        """The paper's Evaluate: does the current (deterministic) policy reach the goal from each start?"""
        t0 = time.perf_counter()
        success = evaluate(self.trainer.agent.act_deterministic, self.spec, starts, goal=self.goal,
                           seed=self.config.seed).success
        self._t_stage_eval += time.perf_counter() - t0
        return success

    def _append_row(self, row: dict[str, Any]) -> None:
        import os

        with open(self.out / "log.jsonl", "a") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def close(self) -> None:
        self.trainer.close()


def strip_timing(row: dict[str, Any]) -> dict[str, Any]:
    """A log row without the fields that depend on the machine's speed."""
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}
