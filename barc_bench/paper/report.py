"""The claims report: the claims table and what the grid cost, as ``claims.md`` in the leaderboard folder and
between the ``<!-- claims:begin -->`` and ``<!-- claims:end -->`` markers of the project's README."""

from __future__ import annotations

import re
from pathlib import Path

from barc_bench.paper.claims import evaluate
from barc_bench.paper.evidence import Board, Population, SeedRun
from barc_bench.paper.spec import Paper, load_paper
from barc_bench.spec import load_spec

CLAIMS_BEGIN, CLAIMS_END = "<!-- claims:begin -->", "<!-- claims:end -->"
COST_HEADER = ["Task", "Method", "Finished seeds", "Frames", "Wall time", "Per seed", "CPU hours", "Frames left"]


def seed_budget(task: str, curriculum: str) -> int:
    """The most frames one grid seed of ``curriculum`` on ``task`` trains (default settings): the protocol's
    frame budget, or its outer iterations times the most frames one outer iteration takes (``ppo_iters`` PPO
    iterations per round; BaRC repeats a round up to ``max_rounds`` times, the other curricula run one)."""
    from barc_bench.curricula import build_curriculum_config
    from barc_bench.rl.config import PPOConfig

    protocol = load_spec(task)["protocol"]
    cfg = build_curriculum_config(curriculum)
    rounds = getattr(cfg, "max_rounds", 1)
    if not rounds:  # no cap on the rounds: only the frame budget bounds the run
        return int(protocol["max_frames"])
    per_iteration = rounds * cfg.ppo_iters * PPOConfig().frames_per_iter
    return int(min(protocol["max_frames"], protocol["max_outer_iters"] * per_iteration))


def cost_rows(pops: list[Population], budgets: dict[tuple[str, str], int] | None = None) -> list[list[str]]:
    """Per population (sorted by task and method; populations not started get a row too): seeds finished,
    frames, wall time (one thread), per seed, CPU hours, and the frames still allowed by the budget
    (``budgets``: frames per seed; unfinished seeds may stop sooner, solved); then the totals."""
    budgets = budgets or {}
    out = []
    tot_frames = tot_wall = tot_left = 0.0
    for pop in sorted(pops, key=lambda p: (p.task, p.method)):
        n = max(pop.expected, len(pop.runs))
        frames = sum(run.rows[-1]["frames"] for run in pop.runs)
        wall = sum(run.rows[-1]["wall_time"] for run in pop.runs)  # shared work is split evenly between seeds
        budget = budgets.get((pop.task, pop.method))
        left = None
        if budget is not None:
            unfinished = sum(max(budget - run.rows[-1]["frames"], 0) for run in pop.runs if not run.finished)
            left = budget * (n - len(pop.runs)) + unfinished
        tot_frames, tot_wall, tot_left = tot_frames + frames, tot_wall + wall, tot_left + (left or 0)
        out.append(
            [
                pop.task,
                pop.method,
                f"{pop.done}/{n}",
                f"{frames / 1e6:.1f} M",
                f"{wall / 3600:.2f} h" if pop.runs else "not started",
                f"{wall / len(pop.runs) / 60:.0f} min" if pop.runs else "",
                f"{wall / 3600:.2f}",
                "" if left is None else f"{left / 1e6:.1f} M",
            ]
        )
    total_left = f"{tot_left / 1e6:.1f} M" if budgets else ""
    out.append(
        [
            "all",
            "",
            "",
            f"{tot_frames / 1e6:.1f} M",
            f"{tot_wall / 3600:.2f} h",
            "",
            f"{tot_wall / 3600:.2f}",
            total_left,
        ]
    )
    return out


def claim_tables(board_dir: Path, root: Path, paper: Paper | None = None) -> tuple[list[list[str]], list[list[str]]]:
    """(claim rows, cost rows) of ``paper`` (default the BaRC paper) from the leaderboard folder ``board_dir``;
    ``root`` resolves the records' relative run folders."""
    return _tables(_board(board_dir, root, paper))


def _board(board_dir: Path, root: Path, paper: Paper | None) -> Board:
    """The leaderboard folder ``board_dir`` read for ``paper``'s claims (default the BaRC paper)."""
    return Board(Path(board_dir), Path(root), load_paper() if paper is None else paper)


def _tables(board: Board) -> tuple[list[list[str]], list[list[str]]]:
    """(claim rows, cost rows) of a board's evidence."""
    grid = board.paper.grid()
    pops = [board.population(task, method) for task, method in grid]
    budgets = {key: seed_budget(job.task, job.curriculum) for key, job in grid.items()}
    return evaluate(board), cost_rows(pops, budgets)


PAIRED_HEADER = [
    "Task",
    "a vs b",
    "Seeds",
    "Solved by the horizon: both / a only / b only / neither",
    "McNemar (exact)",
    "Best success by the horizon: a - b",
    "Wilcoxon",
    "Log-rank",
]


def paired_rows(board: Board) -> list[list[str]]:
    """Every pair of arms of a task with a horizon claim (:func:`~barc_bench.paper.figures.survival_populations`),
    matched by seed on the seeds both have decided by the horizon (finished, or past it): the solved-by-the-
    horizon table with its exact McNemar p (and the smallest p its discordant seeds allow), the mean per-seed
    difference in best success by the horizon with its bootstrap interval and Wilcoxon p, and the log-rank p."""
    from barc_bench.paper.figures import survival_populations

    rows = []
    for task, (horizon, pops) in survival_populations(board).items():
        threshold = load_spec(task)["protocol"]["solved_threshold"]
        decided = [{r.seed: r for r in pop.runs if r.finished or len(r.rows) >= horizon} for pop in pops]
        for i in range(len(pops)):
            for j in range(i + 1, len(pops)):
                seeds = sorted(decided[i].keys() & decided[j].keys())
                if len(seeds) >= 2:
                    pair = [[d[s] for s in seeds] for d in (decided[i], decided[j])]
                    rows.append([task, f"{pops[i].method} vs {pops[j].method}", *_pair(pair, threshold, horizon)])
    return rows


def _pair(pair: list[list[SeedRun]], threshold: float, horizon: int) -> list[str]:
    """The cells of :func:`paired_rows` for two arms' runs on the same seeds, in seed order."""
    from barc_bench.benchmark import inference
    from barc_bench.paper.figures import time_to_solve
    from barc_bench.paper.rules import interval

    times = [[time_to_solve(run.rows, threshold, horizon) for run in arm] for arm in pair]
    solved = [[e for _, e in arm] for arm in times]
    cells = list(zip(*solved, strict=True))
    both, only_a = sum(x and y for x, y in cells), sum(x and not y for x, y in cells)
    only_b, neither = sum(y and not x for x, y in cells), sum(not (x or y) for x, y in cells)
    floor = inference.mcnemar_floor(only_a + only_b)
    can = f"can never reach {inference.ALPHA:g}" if floor > inference.ALPHA else f"at least {inference.p_text(floor)}"
    best = [[max(r["test_success"] for r in run.rows[:horizon]) for run in arm] for arm in pair]
    log_rank = inference.log_rank([[t for t, _ in arm] for arm in times], solved)
    return [
        str(len(cells)),
        f"{both} / {only_a} / {only_b} / {neither} (by iteration {horizon})",
        f"p = {inference.p_text(inference.mcnemar_exact(only_a, only_b))} ({only_a + only_b} discordant: {can})",
        interval([x - y for x, y in zip(*best, strict=True)]),
        f"p = {inference.p_text(inference.wilcoxon_signed_rank(*best))}",
        f"p = {inference.p_text(log_rank)}",
    ]


def _md(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"] + [
        "| " + " | ".join(c.replace("|", "/") for c in r) + " |" for r in rows
    ]


def claims_markdown(board_dir: Path, root: Path, paper: Paper | None = None) -> str:
    """The claims table and the cost table as markdown (the text between the README's markers)."""
    return _markdown(_board(board_dir, root, paper))[0]


def _markdown(board: Board) -> tuple[str, list[list[str]]]:
    """(``claims.md``'s text, the claim rows) of a board's evidence, read once."""
    paper = board.paper
    rows, costs = _tables(board)
    lines = [
        f"Generated by `barc-bench reproduce` from the published grid runs (`leaderboard/{paper.runs}`) and",
        "their verified records. A count of seeds k/n carries its 95 % Clopper-Pearson interval, a per-seed",
        "metric (mean [lo, hi]) its 95 % percentile-bootstrap interval of the mean over seeds. A verdict is",
        "consistent, inconsistent or inconclusive by the test it names: Fisher's exact test of the count against",
        "the paper's runs (power stated against a true rate of 0.5), the interval against the paper's range, or",
        "Holm-corrected one-sided Mann-Whitney tests of an ordering (`docs/reproducing.md`).",
        "",
        *_md(["Claim", "Paper", "Measured here", "Verdict"], rows),
        "",
        *_paired_section(board),
        "What the grid cost (one CPU thread per population, wall time as logged; work shared by a population's",
        "seeds is split evenly between them), and the frames its protocol budget still allows (at most: a seed",
        "that solves stops sooner):",
        "",
        *_md(COST_HEADER, costs),
        "",
    ]
    return "\n".join(lines), rows


def _paired_section(board: Board) -> list[str]:
    """The section on arms run on the same seeds (nothing without such arms)."""
    rows = paired_rows(board)
    if not rows:
        return []
    return [
        "Arms on the same seeds, matched by seed (the seeds both arms have decided by the claim's horizon:",
        "finished, or past it). The exact McNemar test of the seeds only one arm solved by the horizon, with the",
        "smallest p its discordant seeds allow (five or fewer can never reach 0.05); the mean per-seed difference",
        "in best success by the horizon with its 95 % percentile-bootstrap interval and the Wilcoxon signed-rank",
        "test; the log-rank test of the times to solve. All two-sided, at 5 %; no verdict words: these compare",
        "arms with each other, not with a value of the paper.",
        "",
        *_md(PAIRED_HEADER, rows),
        "",
    ]


def _short(measured: str) -> str:
    """A measured text's headline: its first clause (a count and its interval), or the per-method means of an
    ordering claim, without parenthesized details."""
    parts = [re.sub(r" \([^()]*(\([^()]*\)[^()]*)*\)", "", part) for part in measured.split("; ")]
    methods = [part for part in parts if re.match(r"^[a-z][a-z-]* \d", part)]
    return "; ".join(methods) if len(methods) > 1 else parts[0]


def compact_markdown(rows: list[list[str]]) -> str:
    """The README's claims table: each claim's headline number (:func:`_short`) and verdict word."""
    short = [[claim, paper, _short(measured), verdict.split(":")[0]] for claim, paper, measured, verdict in rows]
    lines = [
        "The claims engine's verdicts, each from a stated test; the measured numbers, intervals and tests are in",
        "[leaderboard/claims.md](leaderboard/claims.md), the report by claim in [docs/results.md](docs/results.md).",
        "",
        *_md(["Claim", "Paper", "Measured here", "Verdict"], short),
        "",
    ]
    return "\n".join(lines)


def write_claims(board_dir: Path, root: Path, readme: Path | None, paper: Paper | None = None) -> Path:
    """Write ``board_dir/claims.md`` and, when ``readme`` has the claims markers, its compact table between
    them; returns the path of ``claims.md``."""
    text, rows = _markdown(_board(board_dir, root, paper))
    path = Path(board_dir) / "claims.md"
    path.write_text("# The paper's claims, measured\n\n" + text)
    if readme is not None and readme.is_file():
        page = readme.read_text()
        if CLAIMS_BEGIN in page and CLAIMS_END in page:
            compact = compact_markdown(rows)
            page = re.sub(
                re.escape(CLAIMS_BEGIN) + ".*?" + re.escape(CLAIMS_END),
                lambda _: f"{CLAIMS_BEGIN}\n{compact}{CLAIMS_END}",
                page,
                flags=re.S,
            )
            readme.write_text(page)
    return path
