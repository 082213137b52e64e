"""Curricula: choose the start states ``rho`` the learner trains from.

:data:`CURRICULA` is the one registry of curricula: the CLI's choices, record validation, the leaderboard page
and the figures all read it. Adding a curriculum is one module here plus one entry below (with its loader function).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from barc_bench.curricula.base import Curriculum
    from barc_bench.kindbase import TaskLogic
    from barc_bench.spec import TaskSpec


@dataclass(frozen=True)
class CurriculumEntry:
    """One registered curriculum: how to import its class and config dataclass (``load``, called on use: the
    curricula import torch, the CLI's choices must not) and how pages and figures name it."""

    name: str
    load: Callable[[], tuple[type[Curriculum], type]]
    label: str  # figure legends
    description: str  # the leaderboard page
    colour: str  # matplotlib colour on figures

    @property
    def cls(self) -> type[Curriculum]:
        return self.load()[0]

    @property
    def config(self) -> type:
        return self.load()[1]


def _barc() -> tuple[type[Curriculum], type]:
    from barc_bench.curricula.barc import BaRC, BaRCConfig

    return BaRC, BaRCConfig


def _random() -> tuple[type[Curriculum], type]:
    from barc_bench.curricula.random import RandomConfig, RandomCurriculum

    return RandomCurriculum, RandomConfig


def _none() -> tuple[type[Curriculum], type]:
    from barc_bench.curricula.none import NoCurriculum, NoneConfig

    return NoCurriculum, NoneConfig


CURRICULA: dict[str, CurriculumEntry] = {
    e.name: e
    for e in (
        CurriculumEntry(
            "barc",
            _barc,
            "BaRC",
            "BaRC (backward reachability curriculum, Algorithm 1 of the paper)",
            "tab:blue",
        ),
        CurriculumEntry(
            "random",
            _random,
            "random curriculum",
            "random curriculum (Florensa et al. 2017: starts from random-action rollouts)",
            "tab:orange",
        ),
        CurriculumEntry(
            "none",
            _none,
            "PPO",
            "PPO only (from the task's own starts)",
            "tab:green",
        ),
    )
}
NAMES = tuple(CURRICULA)  # in page and figure order


def entry(name: str) -> CurriculumEntry:
    if name not in CURRICULA:
        raise ValueError(f"unknown curriculum {name!r}; choose from {sorted(CURRICULA)}")
    return CURRICULA[name]


def build_curriculum_config(name: str, config: dict | None = None) -> Any:
    """The config dataclass of curriculum ``name`` from overrides; bad keys, types or sizes fail here."""
    from barc_bench.spec import build_config

    cfg = build_config(entry(name).config, dict(config or {}), f"{name} curriculum config")
    for key in ("n_new", "n_old", "ppo_iters", "brownian_steps", "visited"):
        if hasattr(cfg, key) and getattr(cfg, key) < (1 if key in ("ppo_iters", "n_new", "visited") else 0):
            raise ValueError(f"{name} curriculum config key {key!r} is {getattr(cfg, key)}: too small")
    return cfg


def make_curriculum(
    name: str, spec: TaskSpec, task: TaskLogic, rng: np.random.Generator, config: dict | None = None
) -> Curriculum:
    """Curriculum ``name`` for a task, with config overrides (dict of its config dataclass's fields)."""
    return entry(name).cls(spec, task, build_curriculum_config(name, config), rng)


__all__ = ["CURRICULA", "NAMES", "CurriculumEntry", "build_curriculum_config", "entry", "make_curriculum"]
