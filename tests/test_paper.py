"""The paper layer: the claims engine regenerates the committed claims table byte for byte from the committed
runs and records; a paper file loads strictly; a second paper's claims need a data file and no code."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from test_reproduce import _fake_run

from barc_bench.paper.report import CLAIMS_BEGIN, CLAIMS_END, claim_tables
from barc_bench.paper.spec import load_paper
from barc_bench.spec import SpecError

REPO = Path(__file__).resolve().parents[1]


def test_the_claims_command_rebuilds_the_table_and_its_figures(tmp_path, capsys):
    """``barc-bench claims`` (what a board that gained records runs) regenerates ``leaderboard/claims.md`` and the
    README's claims section, as committed, byte for byte from the committed runs and records, and one
    Kaplan-Meier and performance-profile figure per task of a claim with a horizon that has records."""
    from barc_bench.cli import main

    shutil.copytree(REPO / "leaderboard", tmp_path / "leaderboard", ignore=shutil.ignore_patterns("*.mp4", "*.png"))
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    assert main(["claims", "--board", str(tmp_path / "leaderboard")]) == 0
    assert (tmp_path / "leaderboard" / "claims.md").read_bytes() == (REPO / "leaderboard" / "claims.md").read_bytes()
    readme = (tmp_path / "README.md").read_text()
    assert readme.count(CLAIMS_BEGIN) == readme.count(CLAIMS_END) == 1
    assert (tmp_path / "README.md").read_bytes() == (REPO / "README.md").read_bytes()
    made = sorted(p.name for p in (tmp_path / "leaderboard" / "figures").glob("claims_*.png"))
    assert made and made == sorted(p.name for p in (REPO / "leaderboard" / "figures").glob("claims_*.png"))
    capsys.readouterr()
    assert main(["claims", "--board", str(tmp_path / "nowhere")]) == 2
    assert "no results folder" in capsys.readouterr().err


def test_every_claim_of_the_barc_paper_names_its_task_methods_and_a_rule():
    paper = load_paper()
    assert len({c.id for c in paper.claims}) == len(paper.claims) >= 12
    grid = paper.grid()
    for claim in paper.claims:
        in_grid = all((claim.task, m) in grid for m in claim.methods)
        assert in_grid or claim.runs != paper.runs, claim.id  # a claim off the grid names where its runs are


PAPER = """
[paper]
title = "A second paper"
runs = "runs/second"

[experiments.car]
what = "the car, two methods"
jobs = [{ task = "Car", methods = ["barc", "none"] }]
brs_horizons = [0.5]

[[claims]]
id = "barc-4-of-5"
where = "Sec. 1"
claim = "Car: BaRC reaches 0.5 within 3 iterations on every seed"
paper = ">= 0.5"
task = "Car"
methods = ["barc"]
paper_runs = 5
rule = { kind = "reaches_within", iterations = 3, threshold = 0.5, p_alt = 0.2 }

[[claims]]
id = "cost"
where = "Sec. 2"
claim = "Car: a BaRC iteration costs at most 2x a PPO one"
paper = "<= 2x"
task = "Car"
methods = ["barc", "none"]
rule = { kind = "iteration_cost", ratio = [0, 2] }

[[claims]]
id = "quad"
where = "Sec. 3"
claim = "PlanarQuad: BaRC solves it in 1-2 iterations"
paper = "1-2"
task = "PlanarQuad"
methods = ["barc"]
paper_runs = 2
rule = { kind = "solves_in", iterations = [1, 2] }
"""


def test_a_second_paper_is_a_data_file(tmp_path):
    path = tmp_path / "second.toml"
    path.write_text(PAPER)
    paper = load_paper(path)
    assert list(paper.experiments) == ["car"] and paper.experiments["car"].seeds() == [0, 1, 2, 3, 4]
    board = tmp_path / "board"
    for seed in range(5):  # four seeds reach 0.5 by iteration 3, one never; BaRC iterations take 1.5x PPO's
        _fake_run(board, "barc_bench/Car-v0", "barc", seed, [0.1, 0.6 if seed else 0.2, 0.3], 15.0, max_iters=3)
        _fake_run(board, "barc_bench/Car-v0", "none", seed, [0.0] * 3, 10.0, max_iters=3)
    (board / "runs" / "reproduce").rename(board / "runs" / "second")
    rows, costs = claim_tables(board, tmp_path, paper)
    assert rows == [
        [
            "Car: BaRC reaches 0.5 within 3 iterations on every seed",
            ">= 0.5",
            "4/5 seeds reach 0.5 by iteration 3 [0.28, 0.99]; best success by then 0.54 [0.42, 0.60]",
            "inconclusive: Fisher p = 1.00 against the paper's 5/5, but 5 seeds have power 0.74 against a true "
            "rate of 0.2",
        ],
        [
            "Car: a BaRC iteration costs at most 2x a PPO one",
            "<= 2x",
            "each seed's median outer iteration over PPO's median: 1.50 [1.50, 1.50]; 5/5 seeds' median ratio "
            "within 0-2x [0.48, 1.00]; pooled, 15 s vs 10 s per outer iteration: 1.5x; per TrainPolicy round 15 s "
            "(1.5x); longest 15 s (2x, 1 rounds)",
            "consistent: the interval lies within the paper's [0, 2] +- 0.5",
        ],
    ]  # the quad claim's runs are not in this paper's experiments and do not exist: no row
    assert [c[:3] for c in costs[:-1]] == [["Car", "barc", "5/5"], ["Car", "none", "5/5"]]


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('title = "A second paper"', 'titel = "A second paper"', "unknown key 'titel'"),
        ('where = "Sec. 1"', 'where = "Sec. 1"\nwhen = 1', "unknown key 'when'"),
        ('kind = "reaches_within"', 'kind = "reaches_by"', "needs a kind"),
        ("iterations = 3,", 'iterations = "3",', "key 'iterations' must be"),
        ("p_alt = 0.2", "p_alts = 0.2", "unknown key 'p_alts'"),
        ("paper_runs = 5", "paper_runs = 0", "'paper_runs' must be a positive integer"),
        ('methods = ["barc", "none"]\nrule', 'methods = ["barc"]\nrule', "takes 2 methods"),
        ('task = "PlanarQuad"', 'task = "Boat"', "no task 'Boat'"),
        (
            'methods = ["barc"]\npaper_runs = 2',
            'methods = ["ppo"]\npaper_runs = 2',
            "methods",
        ),
        ('id = "cost"', 'id = "quad"', "claim ids must differ"),
        ("brs_horizons = [0.5]", 'brs_horizons = [0.5]\nfigure = { kind = "bars" }', "kind must be one of"),
    ],
)
def test_a_paper_file_loads_strictly(tmp_path, old, new, message):
    assert old in PAPER
    path = tmp_path / "bad.toml"
    path.write_text(PAPER.replace(old, new, 1))
    with pytest.raises(SpecError, match=message.replace("(", r"\(")) as exc:
        load_paper(path)
    assert "bad.toml" in str(exc.value)
