"""The one schema of a leaderboard result record (schema ``barc-bench-result-v1``): the fields as a
``TypedDict`` (:class:`Record`, an outside agent's :class:`AgentRecord`) and, field by field, the check of a
valid value (:data:`FIELDS`, :data:`EXTERNAL_FIELDS`), which a test pins to the TypedDicts' keys.
:func:`barc_bench.benchmark.results.validate_record` applies them; the page, verify and the readers use the
types. A record is one evaluated run (one JSON line, keys sorted).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypedDict

from barc_bench.curricula import CURRICULA
from barc_bench.experiment.logrow import is_count as _nonneg_int
from barc_bench.experiment.logrow import is_finite as _num

if TYPE_CHECKING:
    from typing_extensions import TypeIs


class Budget(TypedDict):
    max_iters: int
    max_frames: int
    stop_when_solved: bool
    ppo_iters: int | None
    protocol: bool  # the run's budget is at least the task protocol's (max_outer_iters, max_frames)


class _Evaluated(TypedDict):
    """The fields every record has: the evaluation and its provenance."""

    schema: str  # "barc-bench-result-v1"
    task: str  # id of the task the policy was evaluated on (the leaderboard table it belongs to)
    method: str  # see Record and AgentRecord
    curriculum: str
    seed: int
    goal: list[float] | None  # [theta_g, v_g] (car) or null (quad)
    success_rate: float  # share of the protocol's test starts that reached the goal (deterministic policy)
    mean_return: float  # mean undiscounted return over the test starts (of ``task``'s reward)
    n_test_starts: int
    solved: bool  # success_rate >= the protocol's solved threshold
    policy_sha256: str  # hash of the evaluated policy file
    versions: dict[str, str]  # {barc_bench, torch, torchrl, mujoco, gymnasium, numpy}
    git_commit: str  # commit of the source checkout ("-dirty" suffix: uncommitted changes; "unknown")
    machine: dict[str, Any]  # {platform, cpu_count, cpu_model}
    timestamp: str  # UTC time of the evaluation, ISO 8601


class Record(_Evaluated):
    """One of our runs, evaluated. ``method`` is the curriculum name (barc, random, none), or
    "<curriculum>@<TrainTaskName>" when the run trained on a baseline variant of ``task``
    (``none@PlanarQuadDense`` = PPO + smoothed reward); ``curriculum`` the run's curriculum."""

    train_task: str  # id of the task the run trained on (differs for baseline variants: PlanarQuadDense)
    evaluated_iteration: int  # outer iteration (0-based) whose policy was evaluated
    iterations_to_solve: int | None  # outer iterations done when the log first reported solved (null: never)
    frames_to_solve: int | None  # environment frames at that point (null: never)
    total_iterations: int  # outer iterations in the run's log
    total_frames: int  # environment frames in the run's log
    wall_time: float  # seconds of training (the log's cumulative wall_time)
    budget: Budget
    run_dir: str  # the run folder as given to the evaluator


class AgentRecord(_Evaluated):
    """An outside agent's policy file, evaluated (``docs/agents.md``): ``curriculum`` is "external",
    ``method`` the agent's name (not a built-in curriculum); the training fields the suite cannot know are
    absent, and ``agent`` says what was evaluated: {format: "barc-bench-mlp-v1", policy_file (relative: from the
    repository root), source (commit or URL of the method), declared: {frames, cpu_hours} (the submitter's
    declaration: the suite cannot re-derive it)}."""

    agent: dict[str, Any]


AnyRecord = Record | AgentRecord

SCHEMA = "barc-bench-result-v1"
VERSION_KEYS = ("barc_bench", "torch", "torchrl", "mujoco", "gymnasium", "numpy")


class ResultsError(ValueError):
    """A result record or results file is malformed; the message names the file, line and field."""


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _opt(check: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: v is None or check(v)


def _str(v: Any) -> bool:
    return isinstance(v, str) and v != ""


def _goal(v: Any) -> bool:
    return v is None or (isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v))


def _keys(required: dict[str, Callable[[Any], bool]]) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, dict) and set(v) == set(required) and all(c(v[k]) for k, c in required.items())


def _task_id(v: Any) -> bool:
    from barc_bench.spec import load_spec

    try:
        return isinstance(v, str) and load_spec(v).id == v
    except KeyError:
        return False


# field -> (check, what a valid value looks like)
FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "schema": (lambda v: v == SCHEMA, f"the string {SCHEMA!r}"),
    "task": (_task_id, "a registered task id such as 'barc_bench/Car-v0'"),
    "train_task": (_task_id, "a registered task id"),
    "method": (_str, "a non-empty string"),
    "curriculum": (lambda v: v in CURRICULA, f"one of {list(CURRICULA)}"),  # the curricula registry
    "seed": (_int, "an integer"),
    "goal": (_goal, "null or [theta_g, v_g] (finite numbers)"),
    "success_rate": (lambda v: _num(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "mean_return": (_num, "a finite number"),
    "n_test_starts": (lambda v: _int(v) and v > 0, "a positive integer"),
    "solved": (lambda v: isinstance(v, bool), "true or false"),
    "evaluated_iteration": (_nonneg_int, "a non-negative integer"),
    "iterations_to_solve": (_opt(lambda v: _int(v) and v > 0), "null or a positive integer"),
    "frames_to_solve": (_opt(_nonneg_int), "null or a non-negative integer"),
    "total_iterations": (lambda v: _int(v) and v > 0, "a positive integer"),
    "total_frames": (_nonneg_int, "a non-negative integer"),
    "wall_time": (lambda v: _num(v) and v >= 0, "a non-negative number of seconds"),
    "budget": (
        _keys(
            {
                "max_iters": _nonneg_int,
                "max_frames": _nonneg_int,
                "stop_when_solved": lambda v: isinstance(v, bool),
                "ppo_iters": _opt(_nonneg_int),
                "protocol": lambda v: isinstance(v, bool),
            }
        ),
        "an object {max_iters, max_frames, stop_when_solved, ppo_iters, protocol}",
    ),
    "policy_sha256": (
        lambda v: isinstance(v, str) and len(v) == 64 and all(c in "0123456789abcdef" for c in v),
        "64 lowercase hex digits",
    ),
    "run_dir": (_str, "a non-empty string"),
    "versions": (_keys({k: _str for k in VERSION_KEYS}), f"an object of version strings {list(VERSION_KEYS)}"),
    "git_commit": (_str, "a commit hash, optionally with '-dirty', or 'unknown'"),
    "machine": (
        _keys({"platform": _str, "cpu_count": lambda v: _int(v) and v > 0, "cpu_model": _str}),
        "an object {platform, cpu_count, cpu_model}",
    ),
    "timestamp": (_str, "an ISO 8601 time string"),
}


EXTERNAL = "external"  # ``curriculum`` of an outside agent's record
_METHOD_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
# an outside method's source: an http(s) URL of URL characters (no spaces, quotes, brackets or parentheses, so
# that it prints on the page as itself), or a git commit
_SOURCE = re.compile(r"https?://[A-Za-z0-9._~:/?#@!$&*+,;=%-]{1,200}|[0-9a-f]{7,40}")


def is_source(v: Any) -> bool:
    """Whether ``v`` may be an outside agent's ``source``: one URL or commit (:data:`_SOURCE`)."""
    return isinstance(v, str) and bool(_SOURCE.fullmatch(v))


def is_agent_method(v: Any) -> bool:
    """Whether ``v`` may name an outside agent: a short plain name, not a built-in curriculum."""
    reserved = {n.lower() for n in (*CURRICULA, EXTERNAL)}
    return isinstance(v, str) and bool(_METHOD_NAME.fullmatch(v)) and v.lower() not in reserved  # BARC is barc


def is_agent_record(record: AnyRecord) -> TypeIs[AgentRecord]:
    """Whether a (validated) record is an outside agent's: its ``curriculum`` is :data:`EXTERNAL`."""
    return record["curriculum"] == EXTERNAL


def run_record(record: AnyRecord) -> Record:
    """``record`` as the record of one of our runs, which names its run folder; an outside agent's record has
    none: KeyError ``'run_dir'``, as reading the field raises."""
    if is_agent_record(record):
        raise KeyError("run_dir")
    return record


def _benchmark_task_id(v: Any) -> bool:
    from barc_bench.benchmark.protocol import benchmark_task
    from barc_bench.spec import load_spec

    return _task_id(v) and benchmark_task(load_spec(v)).id == v


def _agent_block(v: Any) -> bool:
    from barc_bench.rl.mlp_file import FORMAT

    declared = _keys({"frames": _nonneg_int, "cpu_hours": _opt(lambda h: _num(h) and h >= 0)})
    return _keys({"format": lambda f: f == FORMAT, "policy_file": _str, "source": is_source, "declared": declared})(v)


_EXTERNAL_KEYS = (
    "schema",
    "task",
    "seed",
    "goal",
    "success_rate",
    "mean_return",
    "n_test_starts",
    "solved",
    "policy_sha256",
    "versions",
    "git_commit",
    "machine",
    "timestamp",
)
# an outside agent's record: the evaluation and provenance fields of FIELDS, its name and the agent block
EXTERNAL_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    **{k: FIELDS[k] for k in _EXTERNAL_KEYS},
    "task": (_benchmark_task_id, "a registered task id that records are ranked on (not a baseline variant)"),
    "seed": (_nonneg_int, "a non-negative integer"),
    "method": (
        is_agent_method,
        f"the agent's name: letters, digits, '_.+-', at most 64, not a built-in curriculum ({', '.join(CURRICULA)})",
    ),
    "curriculum": (lambda v: v == EXTERNAL, repr(EXTERNAL)),
    "agent": (
        _agent_block,
        "an object {format: 'barc-bench-mlp-v1', policy_file, source (an http(s) URL without spaces, quotes, "
        "brackets or parentheses, or a git commit), declared: {frames, cpu_hours}} "
        "(frames a non-negative integer, cpu_hours null or a non-negative number)",
    ),
}
