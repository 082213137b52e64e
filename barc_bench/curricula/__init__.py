"""Curricula: choose the start states ``rho`` the learner trains from.

:data:`CURRICULA` is the one registry of curricula: the CLI's choices, record validation, the leaderboard page
and the figures all read it. Adding a curriculum is one module here plus one entry below (with its loader function).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from barc_bench.curricula.base import Curriculum
    from barc_bench.kindbase import TaskLogic
    from barc_bench.spec import TaskSpec


@dataclass(frozen=True)
class CurriculumEntry:
    """One registered curriculum: how to import its class and config dataclass (``load``, called on use: the
    curricula import torch, the CLI's choices must not) and how pages and figures name it.

    A *named configuration* (``fixed_ppo`` or ``fixed_config`` not empty) is a curriculum with settings that
    belong to its name: a run of it has exactly these PPO and curriculum settings (it refuses other overrides),
    so its records on the board stand for one configuration."""

    name: str
    load: Callable[[], tuple[type[Curriculum], type]]
    label: str  # figure legends
    description: str  # the leaderboard page
    colour: str  # matplotlib colour on figures
    fixed_ppo: dict[str, Any] = field(default_factory=dict)  # PPOConfig settings of a named configuration
    fixed_config: dict[str, Any] = field(default_factory=dict)  # its curriculum config settings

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


def _alpgmm() -> tuple[type[Curriculum], type]:
    from barc_bench.curricula.alpgmm import ALPGMM, ALPGMMConfig

    return ALPGMM, ALPGMMConfig


def _none() -> tuple[type[Curriculum], type]:
    from barc_bench.curricula.none import NoCurriculum, NoneConfig

    return NoCurriculum, NoneConfig


# ppo1's learner as the released code ran it (original_code_facts.md section 4.1), where PPOConfig's defaults
# differ: one env with 2048-frame batches, Adam reset at every TrainPolicy, timeouts terminal, normc init.
RELEASED_PPO: dict[str, Any] = {
    "num_envs": 1,
    "frames_per_iter": 2048,
    "reset_adam": True,
    "timeout_terminal": True,
    "init": "normc",
}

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
        CurriculumEntry(
            "alp-gmm",
            _alpgmm,
            "ALP-GMM",
            "ALP-GMM (Portelas et al. 2019): starts drawn from a Gaussian mixture over (start, absolute learning "
            "progress), refit every round",
            "tab:gray",
        ),
        CurriculumEntry(
            "barc-released",
            _barc,
            "BaRC as released",
            "BaRC as the authors' code released it: the contour_edges sampler, the selected-fraction pass test "
            "with no round cap, and ppo1's learner (one env of 2048 frames, Adam reset per TrainPolicy, terminal "
            "timeouts, normc init)",
            "tab:purple",
            fixed_ppo=RELEASED_PPO,
            fixed_config={"sampler": "contour_edges", "pass_criterion": "selected", "max_rounds": 0},
        ),
        CurriculumEntry(
            "barc-reference",
            _barc,
            "BaRC (reference)",
            "BaRC as released with Algorithm 1's pass test: the contour_edges sampler and ppo1's learner as "
            "released; a stage passes when Evaluate(rho) >= C_pass, at most 10 TrainPolicy rounds",
            "tab:cyan",
            fixed_ppo=RELEASED_PPO,
            fixed_config={"sampler": "contour_edges"},
        ),
        CurriculumEntry(
            "barc-algorithm1",
            _barc,
            "BaRC (Algorithm 1, no round cap)",
            "the reference configuration without its round cap: a stage repeats TrainPolicy until Evaluate(rho) "
            ">= C_pass, as Algorithm 1 states it",
            "tab:pink",
            fixed_ppo=RELEASED_PPO,
            fixed_config={"sampler": "contour_edges", "max_rounds": 0},
        ),
        CurriculumEntry(
            "random-released",
            _random,
            "random curriculum as released",
            "the random curriculum as the BaRC authors' code ran it: good starts have a mean training success in "
            "[0.5, 1.0], and ppo1's learner as released",
            "tab:brown",
            fixed_ppo=RELEASED_PPO,
            fixed_config={"r_min": 0.5, "r_max": 1.0},
        ),
        CurriculumEntry(
            "none-released",
            _none,
            "PPO as released",
            "PPO only (from the task's own starts) with ppo1's learner as released",
            "tab:olive",
            fixed_ppo=RELEASED_PPO,
        ),
    )
}
NAMES = tuple(CURRICULA)  # in page and figure order


def entry(name: str) -> CurriculumEntry:
    if name not in CURRICULA:
        raise ValueError(f"unknown curriculum {name!r}; choose from {sorted(CURRICULA)}")
    return CURRICULA[name]


def fixed_settings(name: str, given: dict[str, Any] | None, fixed: dict[str, Any], what: str) -> dict[str, Any]:
    """``given`` overrides of a run of curriculum ``name`` merged over the settings its name fixes (``fixed``:
    ``fixed_ppo`` or ``fixed_config``); a named configuration refuses any other setting."""
    given = dict(given or {})
    if fixed:
        other = {k: v for k, v in given.items() if k not in fixed or fixed[k] != v}
        if other:
            raise ValueError(
                f"{name} is a named configuration: its {what} settings are fixed ({fixed}), got {other}; "
                f"train its base curriculum with overrides instead"
            )
    return {**fixed, **given}


def build_curriculum_config(name: str, config: dict | None = None) -> Any:
    """The config dataclass of curriculum ``name`` from overrides; bad keys, types or sizes fail here."""
    from barc_bench.spec import build_config

    e = entry(name)
    cfg = build_config(
        e.config, fixed_settings(name, config, e.fixed_config, "curriculum"), f"{name} curriculum config"
    )
    for key in ("n_new", "n_old", "ppo_iters", "brownian_steps", "visited"):
        if hasattr(cfg, key) and getattr(cfg, key) < (1 if key in ("ppo_iters", "n_new", "visited") else 0):
            raise ValueError(f"{name} curriculum config key {key!r} is {getattr(cfg, key)}: too small")
    for key, most in COUNT_LIMITS.items():
        if hasattr(cfg, key) and getattr(cfg, key) > most:
            raise ValueError(f"{name} curriculum config key {key!r} is {getattr(cfg, key)}: at most {most:,}")
    return cfg


# the largest counts a curriculum config takes (a typo like n_new = 1e12 fails before any folder is made)
COUNT_LIMITS = {
    "n_new": 100_000,
    "n_old": 100_000,
    "ppo_iters": 10_000,
    "max_rounds": 10_000,
    "brownian_steps": 10_000,
    "visited": 1_000_000,
    "fit_rate": 100_000,
    "max_components": 1_000,
    "em_iters": 10_000,
}


def make_curriculum(
    name: str, spec: TaskSpec, task: TaskLogic, rng: np.random.Generator, config: dict | None = None
) -> Curriculum:
    """Curriculum ``name`` for a task, with config overrides (dict of its config dataclass's fields)."""
    return entry(name).cls(spec, task, build_curriculum_config(name, config), rng)


__all__ = [
    "CURRICULA",
    "NAMES",
    "RELEASED_PPO",
    "CurriculumEntry",
    "build_curriculum_config",
    "entry",
    "fixed_settings",
    "make_curriculum",
]
