"""What a run is: its settings (:class:`RunConfig` as asked, :class:`ResolvedRunConfig` as it trains and as
``config.json`` stores them), the hash of those that define its trajectory (carried by checkpoints), its stopping
rule, and which log fields may differ between identical runs."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from barc_bench.curricula import build_curriculum_config, entry, fixed_settings
from barc_bench.rl.config import PPOConfig
from barc_bench.spec import load_spec

CURRICULUM_RNG_SALT = 2019  # a seed's curriculum RNG is default_rng([seed, salt]): apart from its torch seed
TIMING_KEYS = ("wall_time", "time")  # log fields that legitimately differ between identical runs
SHARED_KEYS = ("task", "curriculum", "ppo", "curriculum_config", "threads", "portable")  # equal within a population


@dataclass
class RunConfig:
    """A run as asked for: None leaves a setting to the task's protocol, the defaults, or (on resume) the run's
    own; :meth:`resolved` checks it and fills them in."""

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

    def resolved(self) -> ResolvedRunConfig:
        spec = load_spec(self.task)
        named = entry(self.curriculum)  # an unknown name fails here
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
        # a named configuration's own settings are stored with the run, so config.json says what it ran
        ppo = fixed_settings(self.curriculum, self.ppo, named.fixed_ppo, "PPO")
        curriculum_config = fixed_settings(self.curriculum, self.curriculum_config, named.fixed_config, "curriculum")
        if self.seed is not None and isinstance(self.seed, int) and self.seed >= 2**31:
            raise ValueError(f"seed must be below 2**31, got {self.seed}")
        PPOConfig.from_dict(dict(ppo))  # bad settings fail here, before any folder is touched
        build_curriculum_config(self.curriculum, curriculum_config)
        return ResolvedRunConfig(
            task=spec.id,
            curriculum=self.curriculum,
            seed=int(self.seed),
            max_iters=self.max_iters if self.max_iters is not None else spec["protocol"]["max_outer_iters"],
            max_frames=self.max_frames if self.max_frames is not None else spec["protocol"]["max_frames"],
            ppo=ppo,
            curriculum_config=curriculum_config,
            threads=1 if self.portable else self.threads,
            stop_when_solved=True if self.stop_when_solved is None else bool(self.stop_when_solved),
            portable=bool(self.portable),
        )


@dataclass
class ResolvedRunConfig:
    """A run's settings as it trains them and as ``config.json``'s ``run`` table stores them: the fields of
    :class:`RunConfig` (in its order, so both give the same ``config.json`` and :func:`config_hash`) with its
    Nones resolved by :meth:`RunConfig.resolved`, or those of the stored run on resume (:meth:`stored`)."""

    task: str
    curriculum: str
    seed: int
    max_iters: int
    """Outer iterations at most."""
    max_frames: int
    """Environment frames at most."""
    ppo: dict[str, Any]
    """PPOConfig overrides (:meth:`ppo_config`: the config)."""
    curriculum_config: dict[str, Any]
    """Curriculum config overrides."""
    threads: int | None
    """Torch and MuJoCo threads (None: all cores)."""
    stop_when_solved: bool | None
    """End the run once solved (None only in a run stored before the option, and read as False)."""
    portable: bool | None
    """Train with CPU-independent kernels on one thread (None only in a run stored before the option: False)."""

    @classmethod
    def stored(cls, run: RunConfig) -> ResolvedRunConfig:
        """A stored run's settings (``config.json``'s ``run`` table, read as a :class:`RunConfig`) as they are: the
        runner wrote them resolved."""
        return cls(**{f.name: getattr(run, f.name) for f in fields(RunConfig)})

    def ppo_config(self) -> PPOConfig:
        """The run's PPO config (:attr:`ppo`'s overrides over the defaults)."""
        return PPOConfig.from_dict(self.ppo)


def stops(run: ResolvedRunConfig | dict[str, Any], iterations: int, frames: int, solved: bool) -> bool:
    """The stopping rule of a run (``run``: its config, or config.json's ``run`` table): the outer-iteration or
    frame budget is spent, or the run is solved and stops when solved."""
    rule: tuple[Any, Any, Any]  # a table's values as they are (a missing budget: None, which fails to compare)
    if isinstance(run, dict):
        rule = run.get("max_iters"), run.get("max_frames"), run.get("stop_when_solved", True)
    else:
        rule = run.max_iters, run.max_frames, run.stop_when_solved
    max_iters, max_frames, when_solved = rule
    return bool(iterations >= max_iters or frames >= max_frames or (when_solved and solved))


CHANGEABLE = ("max_iters", "max_frames")  # settings a resume may change without --allow-config-change
UNSPECIFIED_KEEPS = ("max_iters", "max_frames", "ppo", "curriculum_config", "threads", "stop_when_solved", "portable")


def config_hash(cfg: RunConfig | ResolvedRunConfig) -> str:
    """Hash of what defines a run's trajectory (not its budget): checkpoints carry it."""
    ident = {k: v for k, v in asdict(cfg).items() if k not in (*CHANGEABLE, "threads", "stop_when_solved")}
    if not ident["portable"]:
        del ident["portable"]  # runs from before the option hash as they did
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def strip_timing(row: Mapping[str, Any]) -> dict[str, Any]:
    """A log row without the fields that depend on the machine's speed."""
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}
