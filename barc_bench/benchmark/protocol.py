"""The evaluation protocol of a task (its spec's ``[protocol]`` table): which task a run is ranked on, the
method name of a record, and the test starts. The goal per seed and the solved rule live in
:mod:`barc_bench.spec` (:func:`~barc_bench.spec.goal_for_seed`, :func:`~barc_bench.spec.is_solved`)."""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Sequence

import numpy as np

from barc_bench.spec import TaskSpec, load_spec, load_spec_file


def benchmark_task(spec: TaskSpec) -> TaskSpec:
    """The task a run on ``spec`` is ranked on: the parent of a ``baseline``-tagged variant, else itself."""
    if "baseline" not in spec["task"]["tags"]:
        return spec
    parent = tomllib.loads(spec.path.read_text()).get("extends")
    return load_spec(load_spec_file(spec.path.parent / parent).name) if parent else spec


def solved_threshold(task: str) -> float:
    """The solved threshold a run trained on ``task`` (id or name) is judged by: its benchmark task's."""
    return float(benchmark_task(load_spec(task))["protocol"]["solved_threshold"])


def method_name(curriculum: str, train: TaskSpec, bench: TaskSpec) -> str:
    return curriculum if train.id == bench.id else f"{curriculum}@{train.name}"


@functools.cache
def _protocol_count(task_id: str, goal: tuple[float, ...] | None) -> int:
    from barc_bench.envs.core import task_class

    spec = load_spec(task_id)
    return len(task_class(spec)(spec, goal=goal).test_starts())


def protocol_count(spec: TaskSpec, goal: Sequence[float] | None) -> int:
    """How many test starts the protocol of ``spec`` has for ``goal``."""
    return _protocol_count(spec.id, None if goal is None else tuple(float(g) for g in goal))


def protocol_starts(spec: TaskSpec, goal: Sequence[float] | None) -> tuple[np.ndarray, int]:
    """The task's test starts for ``goal`` and its observation size."""
    from barc_bench.envs.core import TaskSimulator

    sim = TaskSimulator(spec, 1, goal=goal)
    try:
        starts = sim.task.test_starts()
        sim.set_states(np.array([0]), starts[0])
        return starts, int(sim.observe().shape[-1])
    finally:
        sim.physics.close()
