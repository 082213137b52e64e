"""Task specifications: one TOML file per registered task in ``tasks/``.

A spec file may start with ``extends = "other.toml"``: its tables are merged key by key over the parent's
(the variant files only state what differs). Every number that defines a task lives in these files; the
simulators, curricula, tests and docs read it from a :class:`TaskSpec`.

The optional ``[paper]`` table is what the BaRC paper reports for the task (the leaderboard's paper column);
it is the one table a variant does not inherit (a variant's setting is not the paper's experiment unless its
own file says so). Its form is :data:`PAPER_KEYS`: ``reference`` (section and figure), ``metric`` (which of
``METRICS`` of :mod:`barc_bench.specchecks` the statements are about), ``methods`` (method name -> the
paper's statement, short text as the paper gives it: most results are curves, so a statement may be a bound
or a comparison, never a number read off a plot), and optional ``note``; or ``same_as = "<TaskName>"`` (plus
optional ``note``) to show another task's statements (that task states its own).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from barc_bench.kindbase import KINDS, TaskKind, add_kind, task_folders, task_kind  # noqa: F401 (re-exported)
from barc_bench.specbase import _LIST, _NUM, NAMESPACE, SpecError, _numbers, _positive, build_config, data_dir  # noqa: F401
from barc_bench.specchecks import NOT_INHERITED, _check_paper, _check_sane

MAX_SUBSTEPS = 10_000  # physics steps per control step at most (a typo like physics_dt = 1e-12 fails here)

# Required keys and their types, per table; "kind"-specific tables are checked below.
_COMMON: dict[str, dict[str, Any]] = {
    "task": {"name": str, "version": int, "description": str, "kind": str, "asset": str, "tags": _LIST},
    "time": {"control_dt": _NUM, "physics_dt": _NUM, "horizon": int},
    "protocol": {
        "seeds": _LIST,
        "metric": str,
        "solved_threshold": _NUM,
        "max_outer_iters": int,
        "max_frames": int,
    },
    "disturbance": {"kind": str},
}


def disturbance_keys() -> dict[str, Mapping[str, Any]]:
    """Model-mismatch disturbances (``[disturbance]`` table) that some registered kind supports: kind -> its
    keys and their types (the class's constructor arguments; the classes live with the kinds)."""
    return {name: cls.keys for k in KINDS.values() for name, cls in k.disturbances.items()}


def _dotted(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out += _dotted(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]
    return out


def _check_known(where: str, data: dict, kind: str) -> None:
    known = {f"{t}.{k}" for t, keys in (*_COMMON.items(), *KINDS[kind].tables.items()) for k in keys}
    disturbances = disturbance_keys()
    known |= {f"disturbance.{k}" for keys in disturbances.values() for k in keys} | KINDS[kind].optional
    tables = {k.split(".")[0] for k in known} | {"paper"}
    for key in _dotted({k: v for k, v in data.items() if k != "paper"}):  # [paper]: _check_paper
        if key not in known:
            table = key.split(".")[0]
            what = f"table [{table}]" if table not in tables else f"key '{key}'"
            raise SpecError(f"{where}: unknown {what} (a typo? known tables: {sorted(tables)})")
    dist = data["disturbance"]
    extra = sorted(set(dist) - {"kind"} - set(disturbances[dist["kind"]]))
    if extra:
        raise SpecError(f"{where}: key 'disturbance.{extra[0]}' does not belong to disturbance kind {dist['kind']!r}")


def _check_values(where: str, data: dict, kind: str) -> None:
    """Semantic checks: values that load but would fail later, or silently mean nonsense."""
    model = data.get("curriculum", {}).get("model")
    if model is not None and model not in KINDS[kind].models:
        raise SpecError(
            f"{where}: key 'curriculum.model' is {model!r}; a {kind} task offers {list(KINDS[kind].models)}"
        )
    t = data["time"]
    if t["control_dt"] / t["physics_dt"] > MAX_SUBSTEPS:
        raise SpecError(
            f"{where}: key 'time.physics_dt' = {t['physics_dt']} gives more than {MAX_SUBSTEPS} "
            "physics steps per control step"
        )
    p = data["protocol"]
    seeds = p["seeds"]
    if (
        not seeds
        or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in seeds)
        or len(set(seeds)) != len(seeds)
    ):
        raise SpecError(f"{where}: key 'protocol.seeds' must be distinct non-negative integers, got {seeds!r}")
    _positive(where, data, ["protocol.max_outer_iters", "protocol.max_frames"])
    if "std" in data["disturbance"]:
        _positive(where, data, ["disturbance.std"], allow_zero=True)
    KINDS[kind].check(where, data)


@dataclass(frozen=True)
class TaskSpec:
    """A validated task spec. ``spec["dynamics"]["mass"]`` reads a value; ``id`` is the gymnasium id."""

    path: Path
    data: dict[str, Any] = field(repr=False)

    @property
    def name(self) -> str:
        return self.data["task"]["name"]

    @property
    def id(self) -> str:
        return f"{NAMESPACE}/{self.name}-v{self.data['task']['version']}"

    @property
    def kind(self) -> str:
        return self.data["task"]["kind"]

    @property
    def substeps(self) -> int:
        t = self.data["time"]
        return round(t["control_dt"] / t["physics_dt"])

    def __getitem__(self, table: str) -> dict[str, Any]:
        try:
            return self.data[table]
        except KeyError:
            raise SpecError(f"{self.path.name}: no table [{table}]") from None

    def get(self, table: str, default: Any = None) -> Any:
        return self.data.get(table, default)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _read(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    if path in seen:
        raise SpecError(f"{path.name}: 'extends' cycle through {', '.join(p.name for p in seen)}")
    if not path.is_file():
        raise SpecError(f"task spec {path} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path.name}: not valid TOML: {exc}") from None
    parent = raw.pop("extends", None)
    if parent is None:
        return raw
    if not isinstance(parent, str):
        raise SpecError(f"{path.name}: key 'extends' must be a file name string")
    if Path(parent).name != parent or parent in ("", ".", ".."):
        raise SpecError(f"{path.name}: key 'extends' = {parent!r} must name a spec file in the same folder")
    inherited = {k: v for k, v in _read(path.parent / parent, (*seen, path)).items() if k not in NOT_INHERITED}
    return _merge(inherited, raw)


def _check_table(where: str, table: str, data: dict, required: dict[str, Any]) -> None:
    values = data.get(table)
    if not isinstance(values, dict):
        raise SpecError(f"{where}: missing table [{table}]")
    for key, typ in required.items():
        if key not in values:
            raise SpecError(f"{where}: missing key '{table}.{key}'")
        value = values[key]
        if isinstance(value, bool) or not isinstance(value, typ):
            raise SpecError(f"{where}: key '{table}.{key}' has the wrong type ({type(value).__name__})")
        if isinstance(value, float) and not math.isfinite(value):
            raise SpecError(f"{where}: key '{table}.{key}' is not finite")


def validate(path: Path, data: dict[str, Any]) -> TaskSpec:
    """Check a merged spec; raise :class:`SpecError` naming the file and the bad key."""
    where = path.name
    for table, required in _COMMON.items():
        _check_table(where, table, data, required)
    kind = data["task"]["kind"]
    if kind not in KINDS:
        raise SpecError(f"{where}: key 'task.kind' is {kind!r}; known kinds: {sorted(KINDS)}")
    for table, required in KINDS[kind].tables.items():
        _check_table(where, table, data, required)
    dist = data["disturbance"]["kind"]
    disturbances = disturbance_keys()
    if dist not in disturbances:
        raise SpecError(f"{where}: key 'disturbance.kind' is {dist!r}; known: {sorted(disturbances)}")
    supported = KINDS[kind].disturbances
    if dist not in supported:
        raise SpecError(
            f"{where}: key 'disturbance.kind' is {dist!r}, which the {kind} kind does not support "
            f"(it supports {list(supported)})"
        )
    _check_table(where, "disturbance", data, dict(disturbances[dist]))
    _check_known(where, data, kind)
    t = data["time"]
    for key in ("control_dt", "physics_dt"):
        if t[key] <= 0:
            raise SpecError(f"{where}: key 'time.{key}' must be positive")
    ratio = t["control_dt"] / t["physics_dt"]
    if abs(ratio - round(ratio)) > 1e-9:
        raise SpecError(f"{where}: key 'time.physics_dt' must divide 'time.control_dt'")
    if t["horizon"] <= 0:
        raise SpecError(f"{where}: key 'time.horizon' must be positive")
    if not (0 < data["protocol"]["solved_threshold"] <= 1):
        raise SpecError(f"{where}: key 'protocol.solved_threshold' must be in (0, 1]")
    _check_values(where, data, kind)
    _check_sane(where, data)
    _check_paper(where, data)
    return TaskSpec(path=path, data=data)


def paper_claims(spec: TaskSpec) -> dict[str, Any] | None:
    """The ``[paper]`` statements shown for ``spec`` (``same_as`` resolved, its ``note`` kept), or None."""
    paper = spec.get("paper")
    if paper is None:
        return None
    if "same_as" not in paper:
        return paper
    own = all_specs()[paper["same_as"]]["paper"]
    return {**own, "note": paper["note"]} if "note" in paper else dict(own)


def load_spec_file(path: str | Path) -> TaskSpec:
    """Load, merge (``extends``) and validate one spec file."""
    path = Path(path).resolve()
    return validate(path, _read(path))


def all_specs() -> dict[str, TaskSpec]:
    """Every task spec in ``tasks/`` and in the task folders of registered kinds, keyed by task name."""
    return _specs_in((data_dir("tasks"), *task_folders()))


@cache
def _specs_in(folders: tuple[Path, ...]) -> dict[str, TaskSpec]:
    specs: dict[str, TaskSpec] = {}
    for path in (p for folder in folders for p in sorted(folder.glob("*.toml"))):
        spec = load_spec_file(path)
        if spec.name in specs:
            other = specs[spec.name].path
            raise SpecError(
                f"{path.name}: task name {spec.name!r} also used by "
                f"{other.name if other.parent == path.parent else other}"
            )
        suite = spec["task"].get("suite_task")
        clash = next(
            (o for o in specs.values() if suite and o.kind == spec.kind and o["task"].get("suite_task") == suite), None
        )
        if clash is not None:
            raise SpecError(
                f"{path.name}: suite task {spec.kind}/{suite} is also {clash.path.name}'s; suite names must be unique"
            )
        specs[spec.name] = spec
    for spec in specs.values():
        same = spec.get("paper", {}).get("same_as")
        target = specs.get(same) if same is not None else None
        if same is not None and (target is None or "methods" not in target.get("paper", {})):
            raise SpecError(
                f"{spec.path.name}: key 'paper.same_as' = {same!r} must name a task whose [paper] table states "
                "its own methods"
            )
    return specs


def register_kind(kind: TaskKind, tasks: str | Path | None = None) -> list[str]:
    """Register a task kind (a :class:`~barc_bench.kindbase.TaskKind`) and, with ``tasks``, the folder of its
    spec files; the folder's tasks are then registered with gymnasium too (their ids are returned). Calling
    it again with the same kind and folder changes nothing. The built-in kinds call it at import
    (:mod:`barc_bench.kinds`)."""
    folder = None if tasks is None else Path(tasks).resolve()
    add_kind(kind, folder)
    if folder is None:
        return []
    register_all()
    return [s.id for s in all_specs().values() if s.path.parent == folder]


def load_spec(name_or_id: str | TaskSpec) -> TaskSpec:
    """Spec by task name (``"Car"``) or gymnasium id (``"barc_bench/Car-v0"``); a TaskSpec is returned as it is
    (a run resolves its task once, at the top, and passes the spec down)."""
    if isinstance(name_or_id, TaskSpec):
        return name_or_id
    specs = all_specs()
    for spec in specs.values():
        if name_or_id in (spec.name, spec.id):
            return spec
    valid = ", ".join(s.id for s in specs.values())
    raise KeyError(f"unknown task {name_or_id!r}; registered ids: {valid}")


# -- the protocol ------------------------------------------------------------------------------------------
def goal_for_seed(spec: TaskSpec, seed: int) -> Any:
    """The task goal a run with ``seed`` uses: the protocol's goal list is one goal per protocol seed (seeds
    outside the list cycle through it); tasks without a goal list (the quad) return None."""
    goals = spec["protocol"].get("goals")
    if not goals:
        return None
    seeds = spec["protocol"]["seeds"]
    i = seeds.index(seed) if seed in seeds else seed % len(goals)
    return tuple(goals[i])


def is_solved(spec: TaskSpec, success_rate: float) -> bool:
    """Whether a test-start success rate meets the task's solved threshold."""
    return success_rate >= spec["protocol"]["solved_threshold"]


# -- gymnasium registration (built from the spec files, no second list) ------------------------------------
ENTRY_POINT = "barc_bench.envs.env:BarcEnv"
VECTOR_ENTRY_POINT = "barc_bench.envs.vector:BarcVectorEnv"


def is_goal_conditioned(spec: TaskSpec) -> bool:
    """Whether the task observes its goal and draws one per episode (``goal.conditioned``, CarGoal): one agent
    then serves every protocol seed, each seed's record scoring it on that seed's goal."""
    return bool(spec.data.get("goal", {}).get("conditioned", False))


def register_all() -> list[str]:
    """Register every spec with gymnasium (idempotent); returns the ids."""
    import gymnasium as gym

    ids = []
    for spec in all_specs().values():
        if spec.id not in gym.registry:
            # a goal-conditioned task draws a goal per episode, which the native vector env does not:
            # gymnasium.make_vec vectorizes it with its own SyncVectorEnv instead
            conditioned = is_goal_conditioned(spec)
            gym.register(
                id=spec.id,
                entry_point=ENTRY_POINT,
                vector_entry_point=None if conditioned else VECTOR_ENTRY_POINT,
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


def make(env_id: str, **kwargs) -> Any:
    """``gymnasium.make`` with a clear error naming every valid id for an unknown one."""
    import gymnasium as gym

    get_spec(env_id)
    return gym.make(env_id, **kwargs)
