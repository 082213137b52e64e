"""The experiment runner: outer iterations of a curriculum around TrainPolicy for a population of seeds
trained together, each seed in its own run folder with a log row and an atomic checkpoint per outer
iteration; a killed population resumes where each seed stopped and writes the same rows.

Each seed writes its own run folder (layout: :mod:`barc_bench.experiment.rundir`; the folder while a process
trains it: :mod:`~barc_bench.experiment.member`; its settings: :mod:`~barc_bench.experiment.runconfig`).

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

import datetime as _dt
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch

from barc_bench.curricula import make_curriculum
from barc_bench.curricula.base import RoundEnd, Train, Trained
from barc_bench.experiment import checkpoint, rundir
from barc_bench.experiment.iteration import OpenIteration
from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.member import LOCK_NAME, RUN_FILES, Member, RunLockedError
from barc_bench.experiment.runconfig import (
    CHANGEABLE,
    CURRICULUM_RNG_SALT,
    SHARED_KEYS,
    TIMING_KEYS,
    UNSPECIFIED_KEEPS,
    ResolvedRunConfig,
    RunConfig,
    config_hash,
    stops,
    strip_timing,
)
from barc_bench.rl.rollouts import EvalResult, evaluate_population
from barc_bench.rl.success import SuccessMap
from barc_bench.rl.train import PopulationTrainer
from barc_bench.sim.core import set_thread_cap
from barc_bench.spec import is_solved

__all__ = [  # the runner's public names (the settings and the run folder live in their own modules)
    "CHANGEABLE",
    "CURRICULUM_RNG_SALT",
    "LOCK_NAME",
    "RUN_FILES",
    "SHARED_KEYS",
    "TIMING_KEYS",
    "UNSPECIFIED_KEEPS",
    "Member",
    "Population",
    "ResolvedRunConfig",
    "Run",
    "RunConfig",
    "RunLockedError",
    "config_hash",
    "population_dirs",
    "stops",
    "strip_timing",
]

_Yield = TypeVar("_Yield", Train, RoundEnd)


def _yielded(value: Train | RoundEnd, kind: type[_Yield]) -> _Yield:
    """``value``, checked to be what a curriculum's outer iteration yields there: a :class:`Train` when stepped to
    its next request, a :class:`RoundEnd` when sent the :class:`Trained` answer."""
    if not isinstance(value, kind):
        raise TypeError(f"a curriculum's outer iteration yielded {type(value).__name__}, not {kind.__name__}")
    return value


class Population:
    """Seeds of one (task, curriculum, PPO config) trained together; ``outs[j]`` is seed j's run folder.

    ``configs`` (one per folder, differing in ``seed`` and budgets only) start or extend runs; with
    ``resume`` a folder that holds a run continues it (``configs`` may then be None)."""

    def __init__(
        self,
        outs: Sequence[str | Path],
        configs: Sequence[RunConfig] | None = None,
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
        self.ppo_cfg = first.ppo_config()
        nthread = None if not first.threads else (0 if first.threads == 1 else first.threads)
        self.trainer = PopulationTrainer(self.spec, self.ppo_cfg, seeds, [m.goal for m in self.members], nthread)
        for j, m in enumerate(self.members):
            m.curriculum = make_curriculum(
                first.curriculum, self.spec, self.trainer.tasks[j], m.rng, first.curriculum_config
            )
            m.test_starts = self.trainer.tasks[j].test_starts()
            if m.resume and (m.out / "checkpoint.pt").is_file():
                m.restore(self.trainer, j)
            else:
                m.truncate_log(0)  # a torn first row of a run killed in its first iteration
            # which code trained which iterations: the commit of this start (or resume) and where it began
            m.starts.append(
                {
                    "commit": rundir.git_commit(),
                    "iteration": m.iteration,
                    "frames": int(self.trainer.frames[j]),
                    "time": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
                }
            )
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
                    "starts": m.starts,
                },
            )
        self.verbose = False

    # -- state --------------------------------------------------------------------------------------------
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
        on_row: Callable[[int, LogRow], object] | None = None,
    ) -> list[list[LogRow]]:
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
        while self.active() or self._spent_open():
            for j, row in self._close_spent() or self.round():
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

    def round(self) -> list[tuple[int, LogRow]]:
        """One lock-step round: every active seed trains once; returns the log rows of the outer iterations
        that ended in it."""
        t_round = time.perf_counter()
        active = self.active()
        own: dict[int, float] = {}  # each seed's own curriculum time this round
        requests = [self._request(j, own) for j in active]
        smaps = self._train(active, requests)
        rho_success = self._evaluate_rho(active, requests, smaps)
        ended = [j for i, j in enumerate(active) if self._answer(j, smaps[i], rho_success.get(i), own)]
        tests, t_test = self._test(ended)
        # the round's wall time not spent in a seed's own curriculum work is split evenly
        shared = (time.perf_counter() - t_round - sum(own.values())) / len(active)
        for j in active:
            self._open(j).time["curriculum"] += own[j]
            self._open(j).time["total"] += own[j] + shared
        rows = []
        for j, ev in zip(ended, tests, strict=True):
            self._open(j).time["evaluation"] += t_test / len(ended)
            rows.append((j, self._end_iteration(j, ev)))
        for j in active:
            if j not in ended:
                self._save_open(j)
        return rows

    def _open(self, j: int) -> OpenIteration:
        """Seed ``j``'s outer iteration in progress (from :meth:`_request` to :meth:`_end_iteration`)."""
        it = self.members[j].open
        if it is None:
            raise RuntimeError(f"{self.members[j].out}: no outer iteration in progress")
        return it

    def _spent_open(self) -> list[int]:
        """Seeds resumed in the middle of an outer iteration whose frame budget is already spent (a resume that
        lowered ``max_frames``, a setting a resume may change): their stage may not outlive the budget."""
        held = [j for j, m in enumerate(self.members) if m.open is not None and m.iteration < m.config.max_iters]
        return [j for j in held if self.trainer.frames[j] >= self.members[j].config.max_frames]

    def _test(self, seeds: list[int]) -> tuple[list[EvalResult], float]:
        """The test-start evaluation of the seeds ``seeds`` (indices of the population), batched, and its time."""
        t0 = time.perf_counter()
        tests = evaluate_population(
            self.trainer.policy,
            self.spec,
            [(j, self.members[j].test_starts, self.members[j].goal, self.members[j].config.seed) for j in seeds],
        )
        return tests, time.perf_counter() - t0

    def _close_spent(self) -> list[tuple[int, LogRow]]:
        """End the outer iterations of :meth:`_spent_open` where they stopped, without training, as when a run
        spends its budget mid-stage: the last round's policy meets the test starts. Returns their log rows."""
        spent = self._spent_open()
        if not spent:
            return []
        for j in spent:
            self._open(j).outer.close()
        tests, t_test = self._test(spent)
        rows = []
        for j, ev in zip(spent, tests, strict=True):
            self._open(j).time["evaluation"] += t_test / len(spent)
            self._open(j).time["total"] += t_test / len(spent)
            rows.append((j, self._end_iteration(j, ev)))
        return rows

    def _request(self, j: int, own: dict[int, float]) -> Train:
        """Seed ``j``'s curriculum, up to its next TrainPolicy request (opening an outer iteration if none is)."""
        m = self.members[j]
        t0 = time.perf_counter()
        if m.open is None:
            m.open = OpenIteration(m.curriculum.outer_iteration())
        request = _yielded(next(m.open.outer), Train)
        own[j] = time.perf_counter() - t0
        return request

    def _train(self, active: list[int], requests: list[Train]) -> list[SuccessMap]:
        """TrainPolicy, one batch for every active seed."""
        iters = self.members[active[0]].curriculum.config.ppo_iters
        before = [dict(self.trainer.timings[j]) for j in active]
        smaps = self.trainer.train_policy(active, [r.rho for r in requests], iters)
        for j, b in zip(active, before, strict=True):
            t = {key: self.trainer.timings[j][key] - b[key] for key in b}
            self._open(j).time["simulation"] += t["simulation"]
            self._open(j).time["learning"] += t["inference"] + t["update"]
        return smaps

    def _evaluate_rho(self, active: list[int], requests: list[Train], smaps: list[SuccessMap]) -> dict[int, np.ndarray]:
        """Evaluate(rho, pi) of the seeds whose curriculum asks for it, batched: success per start, by the
        seed's index in ``active``."""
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
        for i in need:
            self._open(active[i]).time["evaluation"] += t_eval / len(need)
            self._open(active[i]).time["evaluate_rho"] += t_eval / len(need)
        return {i: r.success for i, r in zip(need, evals, strict=True)}

    def _answer(self, j: int, smap: SuccessMap, evaluated: np.ndarray | None, own: dict[int, float]) -> bool:
        """Seed ``j``'s curriculum, from TrainPolicy to the end of its round; True when its outer iteration
        ends (its stage is done, or its frame budget is spent: a stage may not outlive the budget)."""
        m, it = self.members[j], self._open(j)
        t0 = time.perf_counter()
        result = _yielded(it.outer.send(Trained(smap, evaluated)), RoundEnd)
        own[j] += time.perf_counter() - t0
        entry = it.add_round(result, smap, dict(self.trainer.last_stats[j]))
        if self.verbose:
            print(
                f"  seed {m.config.seed} iteration {m.iteration + 1} round {len(it.rounds)}: "
                f"{entry['train_episodes']} episodes, success {entry['train_success']:.2f}, frames "
                f"{self.trainer.frames[j]}"
                + (f", selected {entry['frac_selected']:.2f}" if "frac_selected" in entry else "")
                + (f", evaluate {entry['frac_successful']:.2f}" if "frac_successful" in entry else ""),
                flush=True,
            )
        if result.done or self.trainer.frames[j] >= m.config.max_frames:
            it.outer.close()
            return True
        return False

    def _save_open(self, j: int) -> None:
        """Checkpoint seed ``j`` between two rounds of its outer iteration (when its curriculum can resume
        one), so that a kill loses at most the round in progress."""
        m = self.members[j]
        held = m.curriculum.open_state()
        if held is None:
            return
        payload = {
            **m.state(self.trainer, j),
            "last_row": m.last_row,
            "open": {"sums": self._open(j).sums(), "curriculum": held},
        }
        checkpoint.save(m.out / "checkpoint.pt", payload, kind="run-open")

    def _end_iteration(self, j: int, ev: EvalResult) -> LogRow:
        m = self.members[j]
        it, m.open = self._open(j), None
        frames = self.trainer.frames[j]
        m.wall_time += it.time["total"]
        if m.solved_at is None and is_solved(self.spec, ev.success_rate):
            m.solved_at = {"iteration": m.iteration, "frames": frames}
        row = it.row(m.iteration, frames, ev, m.solved_at is not None, m.wall_time)
        m.iteration += 1
        # The checkpoint (holding the row) comes first, then the iteration's policy, then the log row: a kill
        # after the checkpoint is repaired from it on resume (policy and row), so a folder without a
        # checkpoint never holds a policy or row from a kill of this run.
        checkpoint.save(m.out / "checkpoint.pt", {**m.state(self.trainer, j), "last_row": row}, kind="run")
        m.save_state(row["iteration"])
        m.last_row = row
        m.save_policy(self.trainer, j, row)
        m.append_row(row)
        return row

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

    def run(self, progress: bool | None = None, verbose: bool = True) -> list[LogRow]:
        """Outer iterations until the budget is spent or the task is solved; returns the log rows."""
        return self.population.run(progress, verbose)[0]

    def rows(self) -> list[LogRow]:
        return self.member.rows()

    def close(self) -> None:
        self.population.close()


def population_dirs(out: str | Path, seeds: list[int]) -> list[Path]:
    """Run folders of a population trained with ``--seeds``: ``OUT/seed<k>``."""
    return [Path(out) / f"seed{s}" for s in seeds]
