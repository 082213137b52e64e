"""Leaderboard page and statistics from hand-written fixture results (tests/fixtures/leaderboard_results)."""

import random
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

import barc_bench  # noqa: F401
from barc_bench.benchmark import stats
from barc_bench.benchmark.page import build_page, write_leaderboard
from barc_bench.benchmark.results import latest, read_all
from barc_bench.cli import main

FIXTURES = Path(__file__).parent / "fixtures" / "leaderboard_results"
BARC_CAR = [1.0, 0.97, 0.99, 0.90, 0.96]  # seeds 0-4 (line 1's older seed-3 record, 0.5, is superseded)
QUAD_RETURNS = [900.0, 960.0, 940.0, 980.0, 600.0]


@pytest.fixture(scope="module")
def page() -> str:
    return build_page(read_all(FIXTURES))


def _row(page: str, section: str, method: str) -> dict[str, str]:
    block = page.split(f"## {section} ")[1].split("\n## ")[0]
    lines = [line for line in block.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == f"`{method}`":
            return dict(zip(header, cells, strict=True))
    raise AssertionError(f"no row {method} in {section}")


def test_mean_and_iqm_match_hand_computed_numbers(page):
    assert stats.mean(np.array(BARC_CAR)) == pytest.approx(4.82 / 5)
    assert stats.iqm(np.array(BARC_CAR)) == pytest.approx((0.96 + 0.97 + 0.99) / 3)  # middle three of five
    assert stats.iqm(np.arange(8.0)) == pytest.approx(np.mean([2, 3, 4, 5]))
    row = _row(page, "Car", "barc")
    assert row["Seeds"] == "5"
    assert row["Success mean [95% CI]"].startswith("0.964 [")
    assert row["Success IQM [95% CI]"].startswith("0.973 [")
    assert row["Solved"] == "4/5"
    assert row["Frames to solve (median)"] == "200,000"  # [1e5, 1.5e5, 2e5, 3e5, never]
    assert row["Iterations to solve (median)"] == "10"
    assert row["Notes"] == "**unverified** (5 of 5 records)"  # the fixtures have no run folders to verify
    rnd = _row(page, "Car", "random")
    assert rnd["Success mean [95% CI]"].startswith("0.300 [") and rnd["Success IQM [95% CI]"].startswith("0.300 [")
    assert rnd["Frames to solve (median)"] == "not reached"
    quad = _row(page, "PlanarQuad", "barc")
    assert quad["Return mean [95% CI]"].startswith("876.0 [")
    assert quad["Return IQM [95% CI]"].startswith("933.3 [")  # (900 + 940 + 960) / 3
    assert quad["Frames to solve (median)"] == "150,000"
    dense = _row(page, "PlanarQuad", "none@PlanarQuadDense")
    assert dense["Return mean [95% CI]"].startswith("-610.0 [")


def test_few_seeds_are_marked(page):
    row = _row(page, "Car", "none")
    assert row["Seeds"] == "2" and "(n=2 < 5 seeds)" in row["Notes"]


def test_intervals_contain_the_estimate_and_are_reproducible():
    for statistic in (stats.mean, stats.iqm):
        point, lo, hi = stats.bootstrap_ci(BARC_CAR, statistic)
        assert lo <= point <= hi and lo < hi
        assert stats.bootstrap_ci(BARC_CAR, statistic) == (point, lo, hi)
        assert stats.bootstrap_ci(BARC_CAR, statistic, seed=1) != (point, lo, hi)
    assert stats.bootstrap_ci([0.5], stats.mean) == (0.5, 0.5, 0.5)


def test_interval_agrees_with_scipy_bootstrap():
    _, lo, hi = stats.bootstrap_ci(QUAD_RETURNS, stats.mean, reps=20000)
    ref = sps.bootstrap(
        (np.array(QUAD_RETURNS),),
        np.mean,
        n_resamples=20000,
        method="percentile",
        confidence_level=0.95,
        rng=np.random.default_rng(0),
    ).confidence_interval
    assert lo == pytest.approx(ref.low, abs=15) and hi == pytest.approx(ref.high, abs=15)


def test_bootstrap_is_stratified_by_task():
    # resampling within each task keeps one 0 and one 1 task mean per replicate: the pooled mean never moves
    point, lo, hi = stats.stratified_bootstrap([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], stats.mean)
    assert (point, lo, hi) == (0.5, 0.5, 0.5)
    _, lo, hi = stats.bootstrap_ci([0.0, 0.0, 0.0, 1.0, 1.0, 1.0], stats.mean)  # unstratified: it does
    assert lo < 0.5 < hi


def test_aggregate_table(page):
    row = _row(page, "All tasks", "barc")
    assert row["Tasks"] == "2" and row["Runs"] == "10"
    assert row["Success mean [95% CI]"].startswith(f"{(sum(BARC_CAR) + 5) / 10:.3f} [")


def test_page_is_idempotent_and_independent_of_line_order(tmp_path, page):
    d = tmp_path / "res"
    shutil.copytree(FIXTURES, d)
    a = write_leaderboard(d, tmp_path / "a.md").read_bytes()
    b = write_leaderboard(d, tmp_path / "b.md").read_bytes()
    assert a == b == page.encode()
    lines = (d / "Car.jsonl").read_text().splitlines(keepends=True)
    rest = lines[1:]  # keep the superseded record first: only duplicates depend on order
    random.Random(0).shuffle(rest)
    (d / "Car.jsonl").write_text(lines[0] + "".join(rest))
    assert write_leaderboard(d, tmp_path / "c.md").read_bytes() == a


def test_no_results_yet_and_cli(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "README.md"
    assert main(["leaderboard", "--results-dir", str(empty), "--out", str(out)]) == 0
    assert "No results yet" in out.read_text()
    bad = tmp_path / "bad"
    shutil.copytree(FIXTURES, bad)
    (bad / "Car.jsonl").write_text((bad / "Car.jsonl").read_text() + "{oops\n")
    assert main(["leaderboard", "--results-dir", str(bad), "--out", str(out)]) == 2
    assert "Car.jsonl:14" in capsys.readouterr().err
    assert "No results yet" in out.read_text()  # unchanged


def test_committed_page_matches_committed_results():
    from barc_bench.benchmark.verify import read_verified

    root = Path(__file__).resolve().parent.parent / "leaderboard"
    verified = {d for ds in read_verified(root / "results").values() for d in ds}
    assert (root / "README.md").read_text() == build_page(read_all(root / "results"), verified)


def test_committed_results_verify():
    """CI re-derives every committed record the page shows from its committed run folder and policy, and
    every one of them is in the committed verification list."""
    from barc_bench.benchmark.verify import read_verified, record_digest, verify

    repo = Path(__file__).resolve().parent.parent
    lines = []
    assert verify([repo / "leaderboard" / "results"], root=repo, out=lines.append) == 0, lines
    listed = {d for ds in read_verified(repo / "leaderboard" / "results").values() for d in ds}
    # every record the page shows (the latest per task, method and seed) is listed; superseded ones are skipped
    assert all(
        record_digest(r) in listed for rs in read_all(repo / "leaderboard" / "results").values() for r in latest(rs)
    )
