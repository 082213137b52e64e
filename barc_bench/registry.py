"""Gymnasium registration of every task in ``tasks/`` (built from the spec files, no second list)."""

from __future__ import annotations

import gymnasium as gym

from barc_bench.spec import TaskSpec, all_specs, load_spec

ENTRY_POINT = "barc_bench.envs.env:BarcEnv"
VECTOR_ENTRY_POINT = "barc_bench.envs.vector:BarcVectorEnv"


def register_all() -> list[str]:
    """Register every spec with gymnasium (idempotent); returns the ids."""
    ids = []
    for spec in all_specs().values():
        if spec.id not in gym.registry:
            gym.register(
                id=spec.id,
                entry_point=ENTRY_POINT,
                vector_entry_point=VECTOR_ENTRY_POINT,
                max_episode_steps=spec["time"]["horizon"],
                kwargs={"task": spec.name},
            )
        ids.append(spec.id)
    return ids


def task_ids(tag: str | None = None) -> list[str]:
    """Registered ids, optionally only those whose spec has ``tag`` in ``task.tags``."""
    return [s.id for s in all_specs().values() if tag is None or tag in s["task"]["tags"]]


def get_spec(env_id: str) -> TaskSpec:
    """Spec of a registered id; ``KeyError`` listing the valid ids for an unknown one."""
    return load_spec(env_id)


def make(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` with a clear error naming every valid id for an unknown one."""
    get_spec(env_id)
    return gym.make(env_id, **kwargs)
