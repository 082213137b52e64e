"""Curricula: choose the start states ``rho`` the learner trains from.

``barc`` (backward reachability curriculum, Algorithm 1 of the paper), ``random`` (Florensa et al. 2017's
reverse curriculum by random-action rollouts) and ``none`` (plain PPO from the task's own starts).
"""

from barc_bench.curricula.barc import BaRC, BaRCConfig
from barc_bench.curricula.base import Curriculum, StageResult
from barc_bench.curricula.none import NoCurriculum, NoneConfig
from barc_bench.curricula.random import RandomConfig, RandomCurriculum

CURRICULA = {"barc": (BaRC, BaRCConfig), "random": (RandomCurriculum, RandomConfig), "none": (NoCurriculum, NoneConfig)}


def make_curriculum(name: str, spec, task, rng, config: dict | None = None) -> Curriculum:
    """Curriculum ``name`` for a task, with config overrides (dict of its config dataclass's fields)."""
    if name not in CURRICULA:
        raise ValueError(f"unknown curriculum {name!r}; choose from {sorted(CURRICULA)}")
    from barc_bench.configs import build

    cls, cfg_cls = CURRICULA[name]
    cfg = build(cfg_cls, dict(config or {}), f"{name} curriculum config")
    for key in ("n_new", "n_old", "ppo_iters", "brownian_steps", "visited"):
        if hasattr(cfg, key) and getattr(cfg, key) < (1 if key in ("ppo_iters", "n_new", "visited") else 0):
            raise ValueError(f"{name} curriculum config key {key!r} is {getattr(cfg, key)}: too small")
    return cls(spec, task, cfg, rng)


__all__ = ["CURRICULA", "BaRC", "BaRCConfig", "Curriculum", "NoCurriculum", "RandomCurriculum", "StageResult",
           "make_curriculum"]
