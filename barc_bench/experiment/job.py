"""One population to train, described once: the type every experiment grid uses (the paper's grid of
``barc-bench reproduce``, the car study of ``studies/car/experiments.py``).

A job is all seeds of one task and curriculum, trained together by one ``barc-bench train --seeds`` process,
with the changes it makes against the defaults. Its seeds' run folders are ``ROOT/<folder>/seed<k>``, where
the folder is the job's ``name`` or, without one, the sweep layout ``<task name>/<curriculum>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from barc_bench.spec import load_spec


@dataclass(frozen=True)
class Job:
    """One population: a task, a curriculum, seeds, budgets and config overrides (none: the defaults)."""

    task: str
    """Task id the population trains on, e.g. ``barc_bench/Car-v0``."""
    curriculum: str
    """Curriculum name (``barc_bench.curricula.CURRICULA``)."""
    seeds: tuple[int, ...] | None = None
    """Seeds of the population; None: the task's protocol seeds."""
    ppo: dict[str, Any] = field(default_factory=dict)
    """PPO config overrides (``--ppo``)."""
    curriculum_config: dict[str, Any] = field(default_factory=dict)
    """Curriculum config overrides (``--curriculum-config``)."""
    max_iters: int | None = None
    """Outer iterations per seed at most; None: the task's protocol budget."""
    max_frames: int | None = None
    """Environment frames per seed at most; None: the task's protocol budget."""
    portable: bool = False
    """Train with CPU-independent kernels (``--portable``), so that ``verify --retrain`` binds its records on
    any CPU."""
    name: str | None = None
    """Folder of its run folders under a root; None: the sweep layout ``<task name>/<curriculum>``."""
    what: str = ""
    """What the job changes against the defaults, in a sentence (tables and ``--help``)."""
    hypothesis: str = "-"
    """The hypothesis of a study the job tests (``-``: none, a baseline)."""

    @property
    def task_name(self) -> str:
        return load_spec(self.task).name

    def seed_list(self) -> list[int]:
        """The job's seeds: its own, or its task's protocol seeds."""
        return list(self.seeds) if self.seeds is not None else list(load_spec(self.task)["protocol"]["seeds"])

    def folder(self) -> Path:
        """Where its run folders are under a root (relative): ``<name>`` or ``<task name>/<curriculum>``."""
        return Path(self.name) if self.name else Path(self.task_name) / self.curriculum

    def run_dir(self, root: Path, seed: int) -> Path:
        """The run folder of ``seed`` under ``root``."""
        return Path(root) / self.folder() / f"seed{seed}"

    def command(self, root: Path, threads: int = 1, seeds: list[int] | None = None) -> list[str]:
        """The ``barc-bench train --resume`` command line that trains the job (or ``seeds`` of it: a seed trains
        bit-identically alone and in a population) into ``root``."""
        from barc_bench.experiment.sweep import train_command

        return train_command(
            self.task,
            self.curriculum,
            self.seed_list() if seeds is None else seeds,
            Path(root) / self.folder(),
            threads=threads,
            ppo=self.ppo,
            curriculum_config=self.curriculum_config,
            max_iters=self.max_iters,
            max_frames=self.max_frames,
            portable=self.portable,
        )
