"""The claims engine: every claim of a paper file measured on a leaderboard folder by its rule's kind.

A claim yields one row ``[claim, paper, measured here, verdict]``. A claim with nothing to measure yet says
"not run yet" when the paper's experiments train its runs, and has no row when its runs come from elsewhere
(a claim's ``runs``) until they exist. A verdict on seeds still training becomes "open, so far ..." unless
the rule's outcome is final already or says "open" itself.
"""

from __future__ import annotations

from barc_bench.paper.evidence import Board
from barc_bench.paper.rules import kind_of
from barc_bench.paper.spec import Claim

NOT_RUN = "not run yet"


def measure(claim: Claim, board: Board) -> list[str] | None:
    """The table row of ``claim`` on ``board`` (None: no row)."""
    outcome = kind_of(claim.rule).measure(claim, claim.rule, board)
    if outcome is None:
        if all(board.in_grid(claim.task, m, claim.runs) for m in claim.methods):
            return [claim.claim, claim.paper, NOT_RUN, "-"]
        return None
    verdict = outcome.verdict
    if outcome.provisional and not verdict.startswith("open"):
        verdict = "open, so far " + verdict
    return [claim.claim, claim.paper, outcome.measured, verdict]


def evaluate(board: Board) -> list[list[str]]:
    """The claim rows of the board's paper, in the paper's order."""
    return [row for claim in board.paper.claims if (row := measure(claim, board)) is not None]
