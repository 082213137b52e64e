"""The rule kinds a paper's claims are measured with (``rule = { kind = ..., ... }`` in a paper file).

Each kind is a parameters dataclass (the TOML keys besides ``kind``, checked by :func:`build_rule`) and a
function ``(claim, rule, board) -> Outcome | None``: the measured text and the verdict, or None when nothing
is there to measure yet (the table then says "not run yet"). Verdicts say "reproduced", "partly" or "not
reproduced" with the numbers behind them; a verdict on seeds still training is marked "open, so far" by
:mod:`barc_bench.paper.claims` unless the outcome says it is final already.

Seeds count as logged runs (``reaches_within``, ``solves_in``, ``iteration_cost``) or as the records of
finished runs (``mean_success``, ``highest_mean``, ``episode_outcome``). Intervals are 95 % percentile-
bootstrap intervals of the mean over seeds (:mod:`barc_bench.benchmark.stats`).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from barc_bench.curricula import CURRICULA
from barc_bench.spec import SpecError, load_spec

if TYPE_CHECKING:
    from barc_bench.paper.evidence import Board, SeedRun
    from barc_bench.paper.spec import Claim


@dataclass(frozen=True)
class Outcome:
    """A measured claim: the "Measured here" text, the verdict, and whether more training can change it."""

    measured: str
    verdict: str
    provisional: bool


def bounds(values: list[float]) -> tuple[float, float, float]:
    """The mean of ``values`` and its 95 % percentile-bootstrap interval."""
    from barc_bench.benchmark import stats

    point, lo, hi = stats.bootstrap_ci(values, stats.STATISTICS["mean"], confidence=0.95)
    return float(point), float(lo), float(hi)


def interval(values: list[float]) -> str:
    """``mean [lo, hi]`` of ``values`` (``-`` for none)."""
    if not values:
        return "-"
    point, lo, hi = bounds(values)
    return f"{point:.2f} [{lo:.2f}, {hi:.2f}]"


def majority(k: int, n: int) -> str:
    """The verdict on a behaviour the paper reports that ``k`` of ``n`` seeds show: reproduced for most
    seeds, partly for some, not reproduced for none."""
    return "reproduced" if k > n / 2 else "partly" if k else "not reproduced"


def every(k: int, n: int) -> str:
    """The verdict on a statement about every seed: reproduced for all ``n``, partly for some, else not."""
    return "reproduced" if k == n else "partly" if k else "not reproduced"


def label(method: str) -> str:
    return CURRICULA[method].label


# -- reaches_within ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReachesWithin:
    """Each seed's best test success within its first ``iterations`` outer iterations reaches the threshold
    (default: the task's protocol ``solved_threshold``) on ``min_seeds`` seeds (default: every seed)."""

    iterations: int
    threshold: float | None = None
    min_seeds: int | None = None
    solved_at: bool = False
    """Also list the outer iteration at which each seed first reaches the threshold (any iteration)."""


def _first_reaching(rows: list[dict[str, Any]], threshold: float) -> int | None:
    """The outer iterations (1-based) after which test success first reaches ``threshold``; None: never."""
    return next((row["iteration"] + 1 for row in rows if row["test_success"] >= threshold), None)


def reaches_within(claim: Claim, rule: ReachesWithin, board: Board) -> Outcome | None:
    pop = board.population(claim.task, claim.methods[0], claim.runs)
    if not pop.runs:
        return None
    n_it = rule.iterations
    threshold = load_spec(claim.task)["protocol"]["solved_threshold"] if rule.threshold is None else rule.threshold
    best = [max(row["test_success"] for row in run.rows[:n_it]) for run in pop.runs]
    k, n = sum(b >= threshold for b in best), len(best)
    needed = n if rule.min_seeds is None else rule.min_seeds
    status = "reproduced" if k >= needed else "partly" if k else "not reproduced"
    by = f" by iteration {n_it}" if rule.solved_at else ""
    verdict = status if k == n else f"{status}: {n - k} of {n} seeds stay below {threshold:g}{by}"
    if any(not run.finished and len(run.rows) < n_it for run in pop.runs):
        verdict = f"open: seeds still below {n_it} iterations"
    solved = ""
    if rule.solved_at:
        first = [_first_reaching(run.rows, threshold) for run in pop.runs]
        solved = " (solved at iterations " + ", ".join("never" if it is None else str(it) for it in first) + ")"
    measured = (
        f"{k}/{n} seeds reach {threshold:g} by iteration {n_it}{solved}; best success by then {interval(best)}"
        + pop.state()
    )
    return Outcome(measured, verdict, provisional=False)  # final once every seed has its first iterations


# -- mean_success ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MeanSuccess:
    """The mean final success over seeds lies in [``low``, ``high``] and strictly ``below`` (each optional)."""

    low: float | None = None
    high: float | None = None
    below: float | None = None


def mean_success(claim: Claim, rule: MeanSuccess, board: Board) -> Outcome | None:
    pop = board.population(claim.task, claim.methods[0], claim.runs)
    got = pop.success()
    if not got:
        return None
    mean = float(np.mean(got))
    ok = (
        (rule.low is None or mean >= rule.low)
        and (rule.high is None or mean <= rule.high)
        and (rule.below is None or mean < rule.below)
    )
    verdict = ("reproduced" if ok else "not reproduced") + f": mean {mean:.2f}"
    return Outcome(f"final success {interval(got)}, {len(got)} seeds{pop.state()}", verdict, pop.in_progress)


# -- highest_mean ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HighestMean:
    """The first method has the highest mean final success: reproduced when its interval lies above every
    other method's, partly when only its mean is the highest."""


def highest_mean(claim: Claim, rule: HighestMean, board: Board) -> Outcome | None:
    pops = {m: board.population(claim.task, m, claim.runs) for m in claim.methods}
    if not any(p.runs for p in pops.values()):
        return None
    found = {m: bounds(p.success()) for m, p in pops.items() if p.records}  # (mean, lo, hi)
    cells = ", ".join(f"{m} {point:.2f} [{lo:.2f}, {hi:.2f}]" for m, (point, lo, hi) in found.items())
    parts = [f"{m} {p.done} of {p.expected}" for m, p in pops.items() if p.in_progress]
    state = f" (in progress: {', '.join(parts)} seeds finished)" if parts else ""
    best, name = claim.methods[0], label(claim.methods[0])
    others = {m: b for m, b in found.items() if m != best}
    if best not in found:
        verdict = f"open: no {name} seed finished"
    elif not others:
        verdict = "open: no baseline finished"
    elif found[best][0] <= max(b[0] for b in others.values()):
        verdict = f"not reproduced: {max(others, key=lambda m: others[m][0])} has the higher mean"
    elif found[best][1] > max(b[2] for b in others.values()):
        verdict = f"reproduced: {name}'s interval lies above every baseline's"
    else:
        verdict = f"partly: {name} has the highest mean, but the intervals overlap"
    return Outcome((cells or "no seed evaluated yet") + state, verdict, bool(parts))


# -- solves_in ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SolvesIn:
    """Every seed solves the task (its run's own solved flag) after a number of outer iterations within
    ``iterations`` = [first, last]."""

    iterations: tuple[int, int]


def solves_in(claim: Claim, rule: SolvesIn, board: Board) -> Outcome | None:
    pop = board.population(claim.task, claim.methods[0], claim.runs)
    if not pop.runs:
        return None
    lo, hi = rule.iterations
    its = [next((r["iteration"] + 1 for r in run.rows if r["solved"]), None) for run in pop.runs]
    solved = [i for i in its if i is not None]
    in_range = sum(lo <= i <= hi for i in solved)
    measured = (
        f"solved {len(solved)}/{len(its)} seeds; iterations to solve "
        f"{', '.join(str(i) if i else 'never' for i in its)}{pop.state()}"
    )
    status = "reproduced" if len(solved) == len(its) and in_range == len(solved) else "partly" if solved else None
    verdict = (status or "not reproduced") + f": {in_range} of {len(its)} seeds solve within {lo}-{hi} iterations"
    return Outcome(measured, verdict, pop.in_progress)


# -- episode_outcome ---------------------------------------------------------------------------------------
OUTCOMES = {"goal": "reach the goal", "timeout": "stay airborne", "crash": "crash"}


@dataclass(frozen=True)
class EpisodeOutcome:
    """The final policy's episode from the start ends in ``outcome`` (goal, timeout or crash) on most seeds
    (``seeds = "most"``) or on all (``"all"``); ``near_obstacle`` (m) counts only the episodes that end within
    that gap of an obstacle; any seed ending in ``never`` makes it not reproduced. ``says`` words the counted
    seeds in the verdict (``{near_obstacle}`` is filled in). ``report``: ``"places"`` (the outcomes, final
    gaps to the obstacles and distance to the goal: a quadrotor task) or ``"outcomes"`` (the counts only)."""

    outcome: str
    says: str
    seeds: str = "most"
    near_obstacle: float | None = None
    never: str | None = None
    report: str = "places"

    def __post_init__(self) -> None:
        for key, value, allowed in (
            ("outcome", self.outcome, OUTCOMES),
            ("never", self.never, (None, *OUTCOMES)),
            ("seeds", self.seeds, ("most", "all")),
            ("report", self.report, ("places", "outcomes")),
        ):
            if value not in allowed:
                raise ValueError(f"{key} must be one of {list(allowed)}, got {value!r}")


def episode_outcome(claim: Claim, rule: EpisodeOutcome, board: Board) -> Outcome | None:
    from barc_bench.paper.evidence import behaviour

    pop = board.population(claim.task, claim.methods[0], claim.runs)
    if not pop.records:
        return None
    ends = [behaviour(r, board.root) for r in pop.records]
    count = {o: sum(e["outcome"] == o for e in ends) for o in OUTCOMES}
    k = sum(
        e["outcome"] == rule.outcome and (rule.near_obstacle is None or e["obstacle_gap"] <= rule.near_obstacle)
        for e in ends
    )
    n = len(ends)
    if rule.never is not None and count[rule.never]:
        status = "not reproduced"
    else:
        status = majority(k, n) if rule.seeds == "most" else every(k, n)
    verdict = f"{status}: {k}/{n} " + rule.says.format(near_obstacle=rule.near_obstacle)
    if rule.report == "outcomes":
        order = [rule.outcome, *(o for o in OUTCOMES if o != rule.outcome)]
        measured = f"{n} seeds: " + ", ".join(f"{count[o]} {OUTCOMES[o]}" for o in order)
    else:
        measured = _places(ends, count, load_spec(pop.records[0]["task"]))
    return Outcome(measured + pop.state(), verdict, pop.in_progress)


def _places(ends: list[dict[str, Any]], count: dict[str, int], spec: Any) -> str:
    from barc_bench.paper.evidence import quad_place, start_xy

    start_gap, start_to_goal = quad_place(spec, *start_xy(spec))
    airborne = [e["goal_distance"] for e in ends if e["outcome"] == "timeout"]
    gaps = ", ".join(f"{e['obstacle_gap']:.2f}" for e in ends)
    return (
        f"{len(ends)} seeds: {count['goal']} reach the goal, {count['timeout']} stay airborne to the horizon, "
        f"{count['crash']} crash; final gap to the nearest obstacle (m): {gaps}; "
        + (f"the airborne end a median {np.median(airborne):.2f} m from the goal region " if airborne else "")
        + f"(the start: {start_to_goal:.2f} m, {start_gap:.2f} m from an obstacle)"
    )


# -- iteration_cost ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IterationCost:
    """The median wall time of an outer iteration of the first method over the second's lies within
    ``ratio`` = [low, high]; the longest iteration is shown beside it."""

    ratio: tuple[float, float]


def _iteration_seconds(runs: list[SeedRun]) -> tuple[list[float], list[int]]:
    """Wall seconds and TrainPolicy rounds of every outer iteration of ``runs``."""
    seconds, rounds = [], []
    for run in runs:
        seconds += list(np.diff([0.0] + [r["wall_time"] for r in run.rows]))
        rounds += [int(r.get("rounds", 1)) for r in run.rows]
    return seconds, rounds


def iteration_cost(claim: Claim, rule: IterationCost, board: Board) -> Outcome | None:
    first, second = (board.population(claim.task, m, claim.runs) for m in claim.methods)
    b_it, b_rounds = _iteration_seconds(first.runs)
    p_it, _ = _iteration_seconds(second.runs)
    if not (b_it and p_it):
        return None
    p_med = float(np.median(p_it))
    ratio = float(np.median(b_it)) / p_med
    per_round = float(np.median(np.divide(b_it, b_rounds)))
    longest = int(np.argmax(b_it))
    measured = (
        f"median {np.median(b_it):.0f} s vs {p_med:.0f} s per outer iteration: {ratio:.1f}x; "
        f"per TrainPolicy round {per_round:.0f} s ({per_round / p_med:.1f}x); longest "
        f"{b_it[longest]:.0f} s ({b_it[longest] / p_med:.0f}x, {b_rounds[longest]} rounds)"
        + first.state()
        + second.state().replace("(in progress: ", f"(in progress: {label(second.method)} ")
    )
    low, high = rule.ratio
    verdict = ("reproduced" if low <= ratio <= high else "not reproduced") + f": {ratio:.1f}x"
    return Outcome(measured, verdict, first.in_progress or second.in_progress)


# -- the registry ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RuleKind:
    """A rule kind: its parameters, its measure, and how many methods a claim of it names (None: two or more)."""

    params: type
    measure: Callable[[Claim, Any, Board], Outcome | None]
    methods: int | None = 1


RULES: dict[str, RuleKind] = {
    "reaches_within": RuleKind(ReachesWithin, reaches_within),
    "mean_success": RuleKind(MeanSuccess, mean_success),
    "highest_mean": RuleKind(HighestMean, highest_mean, methods=None),
    "solves_in": RuleKind(SolvesIn, solves_in),
    "episode_outcome": RuleKind(EpisodeOutcome, episode_outcome),
    "iteration_cost": RuleKind(IterationCost, iteration_cost, methods=2),
}


def _typed(where: str, key: str, value: Any, typ: Any) -> Any:
    """``value`` as the annotated type ``typ`` (int, float, bool, str, tuple[X, X], X | None)."""
    args = typing.get_args(typ)
    if isinstance(typ, types.UnionType):
        return None if value is None else _typed(where, key, value, next(a for a in args if a is not type(None)))
    if typing.get_origin(typ) is tuple:
        if isinstance(value, list) and len(value) == len(args):
            return tuple(_typed(where, key, v, a) for v, a in zip(value, args, strict=True))
    elif typ is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    elif isinstance(value, typ) and not (typ is int and isinstance(value, bool)):
        return value
    raise SpecError(f"{where}: key {key!r} must be {typ}, got {value!r}")


def build_rule(where: str, table: Any, n_methods: int) -> Any:
    """The parameters dataclass of the rule ``table`` (``kind`` and its keys), checked strictly."""
    if not isinstance(table, dict) or table.get("kind") not in RULES:
        raise SpecError(f"{where}: needs a kind, one of {sorted(RULES)}; got {table!r}")
    kind = RULES[table["kind"]]
    if (n_methods < 2) if kind.methods is None else (n_methods != kind.methods):
        raise SpecError(f"{where}: kind {table['kind']!r} takes {kind.methods or 'two or more'} methods")
    hints = typing.get_type_hints(kind.params)
    fields = {f.name: f for f in dataclasses.fields(kind.params)}
    values = {}
    for key, value in table.items():
        if key == "kind":
            continue
        if key not in fields:
            raise SpecError(f"{where}: unknown key {key!r} for kind {table['kind']!r} (known: {sorted(fields)})")
        values[key] = _typed(where, key, value, hints[key])
    try:
        return kind.params(**values)
    except (TypeError, ValueError) as exc:
        raise SpecError(f"{where}: {exc}") from None


def kind_of(rule: Any) -> RuleKind:
    """The registered kind of a rule's parameters."""
    return next(k for k in RULES.values() if isinstance(rule, k.params))
