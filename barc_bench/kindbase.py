"""What a task kind is (:class:`TaskKind`, a ``typing.Protocol``) and the one registry of kinds (:data:`KINDS`).

A task kind (``task.kind`` of a spec: ``car``, ``planar_quad``) is one plug-in object. It names its curriculum
state layout, its spec tables and their value checks, and it builds its parts: the MuJoCo simulator (a
:class:`~barc_bench.sim.core.BatchedPhysics`), the task logic (:class:`TaskLogic`: observation, reward, starts,
episode end, video framing) and its analytic curriculum models (for the BRS). A kind registers itself where
it is defined (:func:`barc_bench.spec.register_kind`), as dm_control's domains do; the built-in kinds are the
modules of :mod:`barc_bench.kinds`, and a kind from outside is one module plus its task TOML and MJCF files.

This module sits below every part: it imports nothing of barc-bench's at run time. Nothing a kind is made of
(its simulator, task logic, model, disturbances) reads the registry: a kind's parts share its layout module.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np
    from gymnasium import spaces

    from barc_bench.reach.system import DecomposedSystem
    from barc_bench.sim.core import BatchedPhysics
    from barc_bench.sim.disturbances import Disturbance
    from barc_bench.spec import TaskSpec


class TaskLogic(Protocol):
    """The task logic of one kind, for one goal: what the simulator, the curricula and the videos ask of it.

    States are curriculum states, rows ``(k, len(state_names))`` in the kind's layout."""

    def __init__(self, spec: TaskSpec, goal: Any = None) -> None:
        """How :meth:`TaskKind.task_class` builds one: for ``spec`` and ``goal`` (None: the spec's own)."""

    # Its data, read-only members (plain attributes in a task class):

    @property
    def spec(self) -> TaskSpec:
        """The task spec it judges."""

    @property
    def state_names(self) -> tuple[str, ...]:
        """The kind's curriculum state layout."""

    @property
    def outcome_uses_substeps(self) -> bool:
        """Whether ``outcome()`` needs every substep's state (collisions), not only the step's end."""

    @property
    def observation_groups(self) -> Sequence[tuple[str, int | None]]:
        """Named parts of the observation (None: the rest)."""

    @property
    def blocked_reason(self) -> str:
        """Why ``start_blocked()`` refuses a state (error messages)."""

    @property
    def state_low(self) -> np.ndarray:
        """The curriculum-state box a reset accepts."""

    @property
    def state_high(self) -> np.ndarray:
        """The upper corner of that box."""

    @property
    def action_space(self) -> spaces.Box[Any]:
        """The env's action space."""

    @property
    def observation_space(self) -> spaces.Box[Any]:
        """The env's observation space."""

    @property
    def goal(self) -> Any:
        """The goal this instance judges (None for a kind with one goal region)."""

    def observe(self, physics: Any, rows: np.ndarray | None = None) -> np.ndarray: ...
    def outcome(
        self, cs: np.ndarray, substep_cs: np.ndarray | None, controls: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...  # (reward, success, failure)
    def start_blocked(self, cs: np.ndarray) -> np.ndarray: ...
    def default_starts(self) -> np.ndarray: ...
    def test_starts(self) -> np.ndarray: ...
    def goal_state(self) -> np.ndarray: ...
    def configure_renderer(self, renderer: Any) -> None: ...
    def world_point(self, cs: np.ndarray) -> np.ndarray: ...
    def video_decorations(self) -> list[tuple[Any, ...]]: ...
    def video_framing(self, states: np.ndarray) -> tuple[list[float], float, float, float] | None: ...
    def render(self, renderer: Any, state: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class GoalConditioned(Protocol):
    """Task logic whose goal may change between episodes (``goal.conditioned``, CarGoal): the goal is part of
    the observation, and the gymnasium env draws one per episode."""

    conditioned: bool

    def sample_goal(self, rng: np.random.Generator) -> Any: ...
    def set_goal(self, goal: Any) -> None: ...


def goal_conditioned(task: object) -> GoalConditioned | None:
    """``task`` where its goal changes per episode, else None."""
    return task if isinstance(task, GoalConditioned) and task.conditioned else None


@runtime_checkable
class TaskKind(Protocol):
    """One kind of task, as a plug-in: its data (read when a spec is validated, without importing MuJoCo) and
    the builders of its parts (imported on use)."""

    # Its data, read-only members (a kind may give them as plain class attributes):

    @property
    def name(self) -> str:
        """``task.kind`` of its specs; the suite's domain name."""

    @property
    def state(self) -> tuple[str, ...]:
        """The curriculum state layout: simulator, task logic and models all use it."""

    @property
    def subsystems(self) -> tuple[str, ...]:
        """The BRS subsystems of its models: keys of ``[curriculum.grid]``."""

    @property
    def models(self) -> tuple[str, ...]:
        """The curriculum models it offers (``curriculum.model``)."""

    @property
    def default_task(self) -> str:
        """The task (spec name) a model is built from when none is given."""

    @property
    def tables(self) -> Mapping[str, Mapping[str, Any]]:
        """The spec tables it needs: required keys and their types."""

    @property
    def optional(self) -> frozenset[str]:
        """Dotted keys a spec may add, beyond the common ones."""

    @property
    def legend(self) -> str:
        """A video caption's second line: what the colours of a frame mean."""

    @property
    def disturbances(self) -> Mapping[str, type[Disturbance]]:
        """The disturbances its physics and actions support: spec ``[disturbance] kind`` -> the class (a
        :class:`~barc_bench.sim.disturbances.Disturbance`; "none" for the nominal system). A spec asking for
        another is refused at load."""

    def check(self, where: str, data: dict[str, Any]) -> None:
        """The kind's value checks of a merged spec (SpecError naming ``where`` and the key)."""
        ...

    def physics(self, spec: TaskSpec, num_envs: int, nthread: int | None) -> BatchedPhysics:
        """The batched simulator of ``num_envs`` envs of ``spec``."""
        ...

    def task_class(self) -> type[TaskLogic]:
        """The task logic class (constructed as ``cls(spec, goal=...)``)."""
        ...

    def model(self, name: str, spec: TaskSpec) -> DecomposedSystem:
        """Curriculum model ``name`` (one of :attr:`models`) built from ``spec``."""
        ...


# The optional spec keys every kind with a curriculum model accepts (``optional_keys`` adds the per-state ones).
CURRICULUM_OPTIONAL = frozenset(
    {
        "task.suite_task",
        "ppo.gamma",
        "curriculum.model",
        "curriculum.horizon",
        "curriculum.mode",
        "curriculum.scheme",
        "curriculum.dtype",
        "curriculum.sampler",
        "curriculum.certify",
        "curriculum.target",
    }
)


def optional_keys(
    state: Sequence[str], subsystems: Sequence[str], extra: set[str] | frozenset[str] = frozenset()
) -> frozenset[str]:
    """The optional keys of a kind: the common curriculum keys, a radius per state component, a grid per
    subsystem, and the kind's ``extra`` keys."""
    return (
        CURRICULUM_OPTIONAL
        | {f"curriculum.radius.{n}" for n in state}
        | {f"curriculum.grid.{n}" for n in subsystems}
        | frozenset(extra)
    )


_KINDS: dict[str, TaskKind] = {}
_FOLDERS: list[Path] = []  # task folders beyond the package's own ``tasks/``
KINDS: Mapping[str, TaskKind] = MappingProxyType(_KINDS)  # name -> kind, a read-only view for callers


def add_kind(kind: TaskKind, tasks: Path | None = None) -> None:
    """Put ``kind`` in the registry (and ``tasks``, a folder of its spec files). Use
    :func:`barc_bench.spec.register_kind`, which also registers the folder's tasks."""
    if not isinstance(kind, TaskKind):
        members = vars(TaskKind)  # the protocol's data (properties) and methods
        missing = [n for n in members if not n.startswith("_") and not hasattr(kind, n)]
        raise TypeError(f"{type(kind).__name__} is not a TaskKind: it lacks {missing}")
    if not (isinstance(kind.name, str) and kind.name.isidentifier()):
        raise ValueError(f"a task kind's name must be an identifier, got {kind.name!r}")
    for what in ("state", "subsystems", "models"):
        names = getattr(kind, what)
        if not (isinstance(names, tuple) and names and all(isinstance(n, str) for n in names)):
            raise ValueError(f"task kind {kind.name!r}: {what} must be a non-empty tuple of names, got {names!r}")
        if len(set(names)) != len(names):
            raise ValueError(f"task kind {kind.name!r}: {what} has a name twice: {names}")
    old = _KINDS.get(kind.name)
    same = old is not None and (type(old).__module__, type(old).__qualname__) == (
        type(kind).__module__,
        type(kind).__qualname__,
    )
    if old is not None and not same:  # the same class again (a module imported anew) replaces it
        raise ValueError(
            f"task kind {kind.name!r} is already registered by {type(old).__module__}.{type(old).__name__}"
        )
    _KINDS[kind.name] = kind
    if tasks is not None:
        if not tasks.is_dir():
            raise FileNotFoundError(f"task kind {kind.name!r}: task folder {tasks} does not exist")
        if tasks not in _FOLDERS:
            _FOLDERS.append(tasks)


def task_folders() -> tuple[Path, ...]:
    """The task folders registered by kinds from outside the package (in registration order)."""
    return tuple(_FOLDERS)


def disturbance_of(spec: TaskSpec) -> Disturbance:
    """The disturbance of a spec's ``[disturbance]`` table, built by the class its kind names for it."""
    table = spec["disturbance"]
    cls = task_kind(spec).disturbances[table["kind"]]  # spec validation refused any other kind
    return cls(**{k: table[k] for k in cls.keys})


def task_kind(spec_or_kind: TaskSpec | str) -> TaskKind:
    """The :class:`TaskKind` of a spec (or a kind name); ValueError naming the known kinds."""
    name = spec_or_kind if isinstance(spec_or_kind, str) else spec_or_kind.kind
    if name not in _KINDS:
        raise ValueError(f"unknown task kind {name!r}; known: {sorted(_KINDS)}")
    return _KINDS[name]
