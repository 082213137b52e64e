"""The rule kinds a paper's claims are measured with (``rule = { kind = ..., ... }`` in a paper file).

Each kind is a parameters dataclass (the TOML keys besides ``kind``, checked by :func:`build_rule`) and a
function ``(claim, rule, board) -> Outcome | None``: the measured text and the verdict, or None when nothing
is there to measure yet (the table then says "not run yet"). A verdict on seeds still training is marked
"open, so far" by :mod:`barc_bench.paper.claims` unless the outcome says it is final already.

Every measured text gives a count of seeds k/n with its 95 % Clopper-Pearson interval and a per-seed metric
with its 95 % percentile-bootstrap interval of the mean. Every verdict is one of three words, from a stated
test (:mod:`barc_bench.benchmark.inference`):

- a count against the paper's (``reaches_within``, ``solves_in``, ``episode_outcome``): Fisher's exact test
  of k/n against the paper's runs (the claim's ``paper_runs``, all of which showed it); **inconsistent** when
  it rejects at 5 %, **consistent** when it does not and had power >= 0.8 against a true rate of ``p_alt``
  (default 0.5: a method that solves half the seeds), else **inconclusive**, with the power;
- a mean against the paper's range (``mean_success``, ``iteration_cost``): **inconsistent** when the interval
  misses the range, **consistent** when it lies within the range widened by ``tolerance``, else
  **inconclusive**;
- an ordering (``highest_mean``): one-sided exact Mann-Whitney tests of the first method against each other
  one, Holm-corrected; **consistent** when it beats every other at 5 %, **inconsistent** when another beats
  it, else **inconclusive**, with the power against a probability of improvement of 0.9.

Seeds count as logged runs (``reaches_within``, ``solves_in``, ``iteration_cost``) or as the records of
finished runs (``mean_success``, ``highest_mean``, ``episode_outcome``).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from barc_bench.benchmark import inference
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


def count(k: int, n: int, what: str) -> str:
    """``k/n what [lo, hi]``: a count of seeds with its 95 % Clopper-Pearson interval."""
    lo, hi = inference.clopper_pearson(k, n)
    return f"{k}/{n} {what} [{lo:.2f}, {hi:.2f}]"


def paper_count(claim: Claim, k: int, n: int, p_alt: float) -> str:
    """The verdict on our ``k`` of ``n`` against the paper's runs, all of which showed the claim."""
    if claim.paper_runs is None:
        raise SpecError(f"claim {claim.id!r}: its rule tests a count, so it needs paper_runs")
    return str(inference.count_verdict(k, n, claim.paper_runs, claim.paper_runs, p_alt))


def label(method: str) -> str:
    return CURRICULA[method].label


# -- reaches_within ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReachesWithin:
    """Each seed's best test success within its first ``iterations`` outer iterations reaches the threshold
    (default: the task's protocol ``solved_threshold``); the count is tested against the paper's runs."""

    iterations: int
    threshold: float | None = None
    solved_at: bool = False
    """Also list the outer iteration at which each seed first reaches the threshold (any iteration)."""
    p_alt: float = 0.5
    """The true rate the count test's power is stated against."""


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
    # a seed that spent its budget before the iteration never reached the threshold within it: censored
    short = sum(run.finished and len(run.rows) < n_it and b < threshold for run, b in zip(pop.runs, best, strict=True))
    verdict = paper_count(claim, k, n, rule.p_alt)
    if any(not run.finished and len(run.rows) < n_it for run in pop.runs):
        verdict = f"open: seeds still below {n_it} iterations"
    solved = ""
    if rule.solved_at:
        first = [_first_reaching(run.rows, threshold) for run in pop.runs]
        solved = " (solved at iterations " + ", ".join("never" if it is None else str(it) for it in first) + ")"
    censored = f"; {short} spent the budget before iteration {n_it}" if short else ""
    measured = (
        f"{count(k, n, f'seeds reach {threshold:g} by iteration {n_it}')}{solved}{censored}; best success by "
        f"then {interval(best)}" + pop.state()
    )
    return Outcome(measured, verdict, provisional=False)  # final once every seed has its first iterations


# -- mean_success ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MeanSuccess:
    """The mean final success over seeds lies in [``low``, ``high``], or in [0, ``below``]: its interval
    against that range, widened by ``tolerance`` for a consistent verdict."""

    low: float | None = None
    high: float | None = None
    below: float | None = None
    tolerance: float = 0.1


def mean_success(claim: Claim, rule: MeanSuccess, board: Board) -> Outcome | None:
    pop = board.population(claim.task, claim.methods[0], claim.runs)
    got = pop.success()
    if not got:
        return None
    _, lo, hi = bounds(got)
    low = 0.0 if rule.low is None else rule.low
    high = rule.below if rule.below is not None else 1.0 if rule.high is None else rule.high
    verdict = str(inference.range_verdict(lo, hi, low, high, rule.tolerance))
    threshold = load_spec(claim.task)["protocol"]["solved_threshold"]
    solved = count(sum(s >= threshold for s in got), len(got), "seeds solve")
    return Outcome(f"final success {interval(got)}; {solved}{pop.state()}", verdict, pop.in_progress)


# -- highest_mean ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HighestMean:
    """The first method has the highest final success: one-sided exact Mann-Whitney tests against each other
    method, Holm-corrected; the power is stated against a probability of improvement of ``improvement``."""

    improvement: float = 0.9


def highest_mean(claim: Claim, rule: HighestMean, board: Board) -> Outcome | None:
    pops = {m: board.population(claim.task, m, claim.runs) for m in claim.methods}
    if not any(p.runs for p in pops.values()):
        return None
    threshold = load_spec(claim.task)["protocol"]["solved_threshold"]
    scores = {m: p.success() for m, p in pops.items() if p.records}
    cells = "; ".join(
        f"{m} {interval(s)} ({count(sum(x >= threshold for x in s), len(s), 'solve')})" for m, s in scores.items()
    )
    parts = [f"{m} {p.done} of {p.expected}" for m, p in pops.items() if p.in_progress]
    state = f" (in progress: {', '.join(parts)} seeds finished)" if parts else ""
    best, name = claim.methods[0], label(claim.methods[0])
    others = [m for m in scores if m != best]
    if best not in scores:
        return Outcome((cells or "no seed evaluated yet") + state, f"open: no {name} seed finished", bool(parts))
    if not others:
        return Outcome(cells + state, "open: no baseline finished", bool(parts))
    x = scores[best]
    better = inference.holm([inference.mann_whitney_greater(x, scores[m]) for m in others])
    worse = inference.holm([inference.mann_whitney_greater(scores[m], x) for m in others])
    poi = ", ".join(f"P({best} > {m}) = {inference.probability_of_improvement(x, scores[m]):.2f}" for m in others)
    tests = ", ".join(f"{m} p = {inference.p_text(p)}" for m, p in zip(others, better, strict=True))
    measured = f"{cells}; {poi}{state}"
    if all(p < inference.ALPHA for p in better):
        return Outcome(measured, f"consistent: {name} beats each (Holm-corrected Mann-Whitney, {tests})", bool(parts))
    beaten = [m for m, p in zip(others, worse, strict=True) if p < inference.ALPHA]
    if beaten:
        verdict = f"inconsistent: {', '.join(beaten)} beats {name} (Holm-corrected Mann-Whitney)"
        return Outcome(measured, verdict, bool(parts))
    power = min(inference.ordering_power(len(x), len(scores[m]), rule.improvement, len(others)) for m in others)
    verdict = (
        f"inconclusive: Holm-corrected Mann-Whitney {tests}; these seeds have power {power:.2f} against a "
        f"probability of improvement of {rule.improvement:g}"
    )
    return Outcome(measured, verdict, bool(parts))


# -- solves_in ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SolvesIn:
    """A seed counts when it solves the task (its run's own solved flag) after a number of outer iterations
    within ``iterations`` = [first, last]; the count is tested against the paper's runs."""

    iterations: tuple[int, int]
    p_alt: float = 0.5


def solves_in(claim: Claim, rule: SolvesIn, board: Board) -> Outcome | None:
    pop = board.population(claim.task, claim.methods[0], claim.runs)
    if not pop.runs:
        return None
    lo, hi = rule.iterations
    its = [next((r["iteration"] + 1 for r in run.rows if r["solved"]), None) for run in pop.runs]
    k, n = sum(i is not None and lo <= i <= hi for i in its), len(its)
    best = [max(r["test_return"] for r in run.rows[:hi]) for run in pop.runs]
    measured = (
        f"{count(k, n, f'seeds solve within {lo}-{hi} iterations')}; {sum(i is not None for i in its)}/{n} solve; "
        f"iterations to solve {', '.join(str(i) if i else 'never' for i in its)}; best return by iteration {hi} "
        f"{interval(best)}{pop.state()}"
    )
    return Outcome(measured, paper_count(claim, k, n, rule.p_alt), pop.in_progress)


# -- episode_outcome ---------------------------------------------------------------------------------------
OUTCOMES = {"goal": "reach the goal", "timeout": "stay airborne", "crash": "crash"}


@dataclass(frozen=True)
class EpisodeOutcome:
    """A seed counts when its final policy's episode from the start ends in ``outcome`` (goal, timeout or
    crash), within ``near_obstacle`` (m) of an obstacle if given, and never in ``never``; the count is tested
    against the paper's runs. ``says`` words the counted seeds (``{near_obstacle}`` is filled in).
    ``report``: ``"places"`` (the outcomes, final gaps to the obstacles and distance to the goal: a quadrotor
    task) or ``"outcomes"`` (the counts only)."""

    outcome: str
    says: str
    near_obstacle: float | None = None
    never: str | None = None
    report: str = "places"
    p_alt: float = 0.5

    def __post_init__(self) -> None:
        for key, value, allowed in (
            ("outcome", self.outcome, OUTCOMES),
            ("never", self.never, (None, *OUTCOMES)),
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
    tally = {o: sum(e["outcome"] == o for e in ends) for o in OUTCOMES}
    k = sum(
        e["outcome"] == rule.outcome and (rule.near_obstacle is None or e["obstacle_gap"] <= rule.near_obstacle)
        for e in ends
    )
    n = len(ends)
    says = rule.says.format(near_obstacle=rule.near_obstacle)
    if rule.report == "outcomes":
        order = [rule.outcome, *(o for o in OUTCOMES if o != rule.outcome)]
        measured = f"{n} seeds: " + ", ".join(f"{tally[o]} {OUTCOMES[o]}" for o in order)
    else:
        measured = _places(ends, tally, load_spec(pop.records[0]["task"]))
    measured = f"{count(k, n, says)}; {measured}"
    return Outcome(measured + pop.state(), paper_count(claim, k, n, rule.p_alt), pop.in_progress)


def _places(ends: list[dict[str, Any]], count: dict[str, int], spec: Any) -> str:
    from barc_bench.kinds.planar_quad.geometry import quad_place, start_xy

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
    ``ratio`` = [low, high]: each seed's median over the second method's pooled median, its interval against
    the range widened by ``tolerance``; the longest iteration is shown beside it."""

    ratio: tuple[float, float]
    tolerance: float = 0.5


def _iteration_seconds(runs: list[SeedRun]) -> tuple[list[list[float]], list[int]]:
    """Wall seconds of every outer iteration of each run of ``runs``, and the TrainPolicy rounds of all."""
    seconds, rounds = [], []
    for run in runs:
        seconds.append(list(np.diff([0.0] + [r["wall_time"] for r in run.rows])))
        rounds += [int(r.get("rounds", 1)) for r in run.rows]
    return seconds, rounds


def iteration_cost(claim: Claim, rule: IterationCost, board: Board) -> Outcome | None:
    first, second = (board.population(claim.task, m, claim.runs) for m in claim.methods)
    b_seeds, b_rounds = _iteration_seconds(first.runs)
    p_seeds, _ = _iteration_seconds(second.runs)
    b_it, p_it = sum(b_seeds, []), sum(p_seeds, [])
    if not (b_it and p_it):
        return None
    p_med = float(np.median(p_it))
    ratio = float(np.median(b_it)) / p_med
    per_seed = [float(np.median(s)) / p_med for s in b_seeds if s]
    per_round = float(np.median(np.divide(b_it, b_rounds)))
    longest = int(np.argmax(b_it))
    low, high = rule.ratio
    within = count(
        sum(low <= r <= high for r in per_seed), len(per_seed), f"seeds' median ratio within {low:g}-{high:g}x"
    )
    measured = (
        f"each seed's median outer iteration over PPO's median: {interval(per_seed)}; {within}; pooled, "
        f"{np.median(b_it):.0f} s vs {p_med:.0f} s per outer iteration: {ratio:.1f}x; per TrainPolicy round "
        f"{per_round:.0f} s ({per_round / p_med:.1f}x); longest {b_it[longest]:.0f} s ({b_it[longest] / p_med:.0f}x, "
        f"{b_rounds[longest]} rounds)"
        + first.state()
        + second.state().replace("(in progress: ", f"(in progress: {label(second.method)} ")
    )
    _, lo, hi = bounds(per_seed)
    verdict = str(inference.range_verdict(lo, hi, low, high, rule.tolerance))
    return Outcome(measured, verdict, first.in_progress or second.in_progress)


# -- the registry ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RuleKind:
    """A rule kind: its parameters, its measure, and how many methods a claim of it names (None: two or more)."""

    params: type
    measure: Callable[[Claim, Any, Board], Outcome | None]
    methods: int | None = 1
    counts: bool = False  # its verdict tests a count of seeds against the paper's runs (needs paper_runs)


RULES: dict[str, RuleKind] = {
    "reaches_within": RuleKind(ReachesWithin, reaches_within, counts=True),
    "mean_success": RuleKind(MeanSuccess, mean_success),
    "highest_mean": RuleKind(HighestMean, highest_mean, methods=None),
    "solves_in": RuleKind(SolvesIn, solves_in, counts=True),
    "episode_outcome": RuleKind(EpisodeOutcome, episode_outcome, counts=True),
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
