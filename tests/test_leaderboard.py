"""Leaderboard page and statistics from hand-written fixture results (tests/fixtures/leaderboard_results)."""

import random
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

import barc_bench  # noqa: F401
from barc_bench.benchmark import stats
from barc_bench.benchmark.page import build_details, build_page, write_leaderboard
from barc_bench.benchmark.results import latest, read_all
from barc_bench.cli import main

FIXTURES = Path(__file__).parent / "fixtures" / "leaderboard_results"
BARC_CAR = [1.0, 0.97, 0.99, 0.90, 0.96]  # seeds 0-4 (line 1's older seed-3 record, 0.5, is superseded)
QUAD_RETURNS = [900.0, 960.0, 940.0, 980.0, 600.0]


@pytest.fixture(scope="module")
def page() -> str:
    return build_page(read_all(FIXTURES))


@pytest.fixture(scope="module")
def details() -> str:
    return build_details(read_all(FIXTURES))


def _block(page: str, section: str) -> str:
    """A section of the ranking page (``## Car (`id`)``) or of the details page (``## Car``)."""
    found = re.search(rf"^## {re.escape(section)}[ \n]", page, re.M)
    assert found, f"no section {section}"
    return page[found.end() :].split("\n## ")[0]


def _row(page: str, section: str, method: str) -> dict[str, str]:
    block = _block(page, section)
    lines = [line for line in block.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[header.index("Method")] == f"`{method}`":
            return dict(zip(header, cells, strict=True))
    raise AssertionError(f"no row {method} in {section}")


def test_mean_and_iqm_match_hand_computed_numbers(page, details):
    assert stats.mean(np.array(BARC_CAR)) == pytest.approx(4.82 / 5)
    assert stats.iqm(np.array(BARC_CAR)) == pytest.approx((0.96 + 0.97 + 0.99) / 3)  # middle three of five
    assert stats.iqm(np.arange(8.0)) == pytest.approx(np.mean([2, 3, 4, 5]))
    row = _row(page, "Car", "barc")
    assert row["Seeds"] == "5"
    assert row["Success mean [95% CI]"].startswith("0.964 [")
    assert row["Success IQM [95% CI]"].startswith("0.973 [")
    assert row["Solved"] == "4 of 5"
    assert row["Notes"] == "**unverified** (5 of 5 records)"  # the fixtures have no run folders to verify
    more = _row(details, "Car", "barc")  # the times to solve are on the details page, beside the same count
    assert more["Solved"] == "4 of 5"
    assert more["Frames to solve (median of solved)"] == "175,000"  # [1e5, 1.5e5, 2e5, 3e5]; seed 3 never solved
    assert more["Iterations to solve (median of solved)"] == "9"  # [5, 8, 10, 15]
    rnd = _row(page, "Car", "random")
    assert rnd["Success mean [95% CI]"].startswith("0.300 [") and rnd["Success IQM [95% CI]"].startswith("0.300 [")
    assert _row(details, "Car", "random")["Frames to solve (median of solved)"] == "—" and rnd["Solved"] == "0 of 5"
    quad = _row(page, "PlanarQuad", "barc")
    assert quad["Return mean [95% CI]"].startswith("876.0 [")
    assert quad["Return IQM [95% CI]"].startswith("933.3 [")  # (900 + 940 + 960) / 3
    assert _row(details, "PlanarQuad", "barc")["Frames to solve (median of solved)"] == "150,000"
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
    from barc_bench.benchmark.page import DETAILS_NAME, bound_digests

    a = write_leaderboard(d, tmp_path / "a.md").read_bytes()
    more = (tmp_path / DETAILS_NAME).read_bytes()  # the details page, beside the ranking page
    b = write_leaderboard(d, tmp_path / "b.md").read_bytes()
    records = read_all(d)
    assert a == b == build_page(records, None, bound=bound_digests(records, d.parent.parent)).encode()
    assert more == (tmp_path / DETAILS_NAME).read_bytes() == build_details(records, None).encode()
    lines = (d / "Car.jsonl").read_text().splitlines(keepends=True)
    rest = lines[1:]  # keep the superseded record first: only duplicates depend on order
    random.Random(0).shuffle(rest)
    (d / "Car.jsonl").write_text(lines[0] + "".join(rest))
    assert write_leaderboard(d, tmp_path / "c.md").read_bytes() == a


def test_a_killed_page_write_leaves_no_temp_file_after_the_next_write(tmp_path):
    """A write killed between its temporary file and the rename leaves ``.<page>.barc-bench-*.tmp``; the next
    write of the pages removes it (and nothing of anyone else's)."""
    from barc_bench.benchmark.html import write_html

    d = tmp_path / "res"
    shutil.copytree(FIXTURES, d)
    stale = [tmp_path / ".README.md.barc-bench-k1ll3d.tmp", tmp_path / ".index.html.barc-bench-x.tmp"]
    mine = [tmp_path / ".README.md.mine.tmp", tmp_path / "notes.tmp"]
    for p in stale + mine:
        p.write_text("partial")
    write_leaderboard(d, tmp_path / "README.md")
    write_html(d, tmp_path / "index.html")
    assert [p for p in stale if p.exists()] == [] and all(p.read_text() == "partial" for p in mine)
    assert sorted(p.name for p in tmp_path.glob(".*barc-bench*")) == []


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
    from barc_bench.benchmark.page import bound_digests
    from barc_bench.benchmark.verify import read_verified

    root = Path(__file__).resolve().parent.parent / "leaderboard"
    verified = {d for ds in read_verified(root / "results").values() for d in ds}
    records = read_all(root / "results")
    page = build_page(records, verified, bound=bound_digests(records, root.parent))
    assert (root / "README.md").read_text() == page
    assert "training checked by evaluation only" in page  # no committed run keeps its per-iteration states
    assert (root / "details.md").read_text() == build_details(records, verified, bound=bound_digests(records, root))


def test_committed_results_verify():
    """Every committed record the page shows is in the committed verification list, its policy file has the
    recorded hash and its log the recorded length; one record in each of ``ROWS`` (task, method) rows, drawn
    by the date (every row comes round), is re-derived from its committed run folder and policy (all of them:
    ``barc-bench verify leaderboard/results``, which the studies' ``publish`` runs). A fixed number of rows, so
    the check does not grow with the board."""
    import datetime

    from barc_bench.benchmark.verify import read_verified, record_digest, verify

    repo = Path(__file__).resolve().parent.parent
    seed = int(datetime.datetime.now(datetime.UTC).strftime("%Y%m%d"))
    rows = 8
    lines: list[str] = []
    got = verify(
        [repo / "leaderboard" / "results"], root=repo, out=lines.append, per_row=1, rows_sample=rows, sample_seed=seed
    )
    assert got == 0, (
        f"barc-bench verify leaderboard/results --per-row 1 --rows {rows} --sample-seed {seed}:",
        [line for line in lines if line.startswith("FAIL")],
    )
    assert sum(line.startswith("ok ") for line in lines) == rows
    listed = {d for ds in read_verified(repo / "leaderboard" / "results").values() for d in ds}
    # every record the page shows (the latest per task, method and seed) is listed; superseded ones are skipped
    assert all(
        record_digest(r) in listed for rs in read_all(repo / "leaderboard" / "results").values() for r in latest(rs)
    )


def test_publish_verifies_the_results_files_its_jobs_are_in(tmp_path):
    """A publish re-verifies the files holding its jobs' records (an earlier, interrupted publish's included)
    and any file that does not parse, not the rest of the board."""
    import json

    from barc_bench.benchmark.publish import results_files_of
    from barc_bench.experiment.job import Job

    results = tmp_path / "board" / "results"
    results.mkdir(parents=True)
    lines = (FIXTURES / "Car.jsonl").read_text().splitlines()
    moved = [json.loads(line) for line in lines]
    for r in moved:
        r["run_dir"] = f"board/runs/x/Car/{r['method']}/seed{r['seed']}"
    (results / "Car.jsonl").write_text("".join(json.dumps(r) + "\n" for r in moved))
    shutil.copy(FIXTURES / "PlanarQuad.jsonl", results / "PlanarQuad.jsonl")
    board, car = tmp_path / "board", Job("barc_bench/Car-v0", "barc")
    assert results_files_of([car], board, "runs/x", tmp_path) == [results / "Car.jsonl"]
    assert results_files_of([car], board, "runs/y", tmp_path) == []  # its runs are elsewhere
    assert results_files_of([Job("barc_bench/PlanarQuad-v0", "barc")], board, "runs/x", tmp_path) == []
    (results / "PlanarQuad.jsonl").write_text("not a record\n")
    assert results_files_of([car], board, "runs/x", tmp_path) == [results / "Car.jsonl", results / "PlanarQuad.jsonl"]


# -- ranking, provenance, paper column, to-solve, like-with-like, outside agents ------------------------
TEMPLATE = read_all(FIXTURES)["Car"][1]  # a complete, valid record to vary (Car, barc, seed 0)


def _rec(task: str, method: str, seed: int, success: float, **over) -> dict:
    """A record built in memory from the fixture template (never validated: outside agents' records may not be)."""
    from barc_bench.spec import goal_for_seed, load_spec

    spec = load_spec(task)
    r = {
        **TEMPLATE,
        "task": spec.id,
        "train_task": spec.id,
        "method": method,
        "curriculum": method.split("@")[0],
        "seed": seed,
        "goal": list(g) if (g := goal_for_seed(spec, seed)) else None,
        "success_rate": success,
        "mean_return": success,
        "solved": success >= spec["protocol"]["solved_threshold"],
        "iterations_to_solve": None,
        "frames_to_solve": None,
        "run_dir": f"leaderboard/runs/{spec.name}/{method}/seed{seed}",
    }
    r.update(over)
    return r


def _board(*groups: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for g in groups:
        for r in g:
            out.setdefault(r["task"], []).append(r)
    return out


def _rows(page: str, section: str) -> list[dict[str, str]]:
    block = _block(page, section)
    lines = [line for line in block.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(header, [c.strip() for c in line.strip("|").split("|")], strict=True)) for line in lines[2:]]


def _seeds(task: str, method: str, successes: list[float], **over) -> list[dict]:
    return [_rec(task, method, s, v, **over) for s, v in enumerate(successes)]


def test_rank_rule_counts_the_intervals_entirely_above():
    from barc_bench.benchmark.ranking import ranked, ranks

    # a is clearly ahead of c only; b overlaps both: ranks 1, 1, 2 (a tie at the top)
    cis = {"a": (0.9, 0.8, 1.0), "b": (0.6, 0.3, 0.85), "c": (0.4, 0.2, 0.5)}
    assert ranks(cis) == {"a": 1, "b": 1, "c": 2}
    assert ranked(cis) == [("a", "=1"), ("b", "=1"), ("c", "2")]
    # two methods clearly ahead of the third: the rank skips (=1, =1, 3)
    cis = {"a": (0.9, 0.8, 1.0), "b": (0.85, 0.7, 0.95), "c": (0.1, 0.0, 0.2)}
    assert ranked(cis) == [("a", "=1"), ("b", "=1"), ("c", "3")]
    assert ranked({"x": (1.0, 1.0, 1.0), "y": (0.0, 0.0, 0.0)}) == [("x", "1"), ("y", "2")]


def test_rows_are_ranked_by_the_primary_metric_best_first():
    # the user's CarControlBias case: the method with the higher mean comes first, even when it is a built-in
    # listed later in the registry
    board = _board(
        _seeds("Car", "barc", [0.0, 0.05, 0.1, 0.05, 0.1]),
        _seeds("Car", "random", [0.2, 0.1, 0.15, 0.1, 0.2]),
        _seeds("Car", "none", [0.9, 1.0, 0.95, 1.0, 0.97]),
    )
    rows = _rows(build_page(board), "Car")
    assert [r["Method"] for r in rows] == ["`none`", "`random`", "`barc`"]
    assert [r["Rank"] for r in rows] == ["1", "2", "3"]  # seeds separate all three
    # the quad ranks by the return (its protocol metric), not by the success rate
    quad = _board(
        _seeds("PlanarQuad", "barc", [1.0] * 10, mean_return=-100.0),
        _seeds("PlanarQuad", "none", [0.0] * 10, mean_return=-50.0),
    )
    rows = _rows(build_page(quad), "PlanarQuad")
    assert [r["Method"] for r in rows] == ["`none`", "`barc`"]
    assert list(rows[0])[3] == "Return mean [95% CI]"  # the ranking metric is the first number of a row


def test_overlapping_intervals_are_ties():
    board = _board(
        _seeds("Car", "barc", [0.0, 1.0, 0.0, 1.0, 0.5]),  # wide interval
        _seeds("Car", "random", [0.4, 0.5, 0.45, 0.5, 0.4]),
        _seeds("Car", "none", [0.0, 0.0, 0.0, 0.0, 0.0]),
    )
    rows = _rows(build_page(board), "Car")
    # barc and random overlap (a tie, ordered by the mean); both intervals lie above none's
    assert [(r["Method"], r["Rank"]) for r in rows] == [("`barc`", "=1"), ("`random`", "=1"), ("`none`", "3")]


def test_committed_page_rows_are_in_rank_order():
    root = Path(__file__).resolve().parent.parent / "leaderboard"
    page = (root / "README.md").read_text()
    for section in [s.split(" ")[0] for s in page.split("\n## ")[1:]]:
        ranks_ = [int(r["Rank"].lstrip("=")) for r in _rows(page, section)]
        assert ranks_ == sorted(ranks_), section
    ccb = [r["Method"] for r in _rows(page, "CarControlBias")]
    assert ccb.index("`none`") < ccb.index("`barc`")  # none's 0.180 above barc's 0.060


def test_provenance_columns():
    recs = [
        _rec(
            "Car",
            "barc",
            s,
            0.5,
            total_frames=f,
            wall_time=1800.0,
            git_commit="0123456789abcdef0123456789abcdef01234567" + ("-dirty" if s == 0 else ""),
            timestamp=f"2026-01-0{1 + s % 2}T12:00:00+00:00",
            machine={"cpu_count": 2, "cpu_model": "Test CPU", "platform": "test"},
        )
        for s, f in enumerate([100, 300, 200, 400])
    ]
    row = _rows(build_details(_board(recs)), "Car")[0]
    assert "Commit" not in _rows(build_page(_board(recs)), "Car")[0]  # provenance is on the details page only
    assert row["Frames (median)"] == "250"
    assert row["CPU-hours"] == "2.00 (Test CPU)"  # 4 x 1800 s
    assert row["Commit"] == "`0123456`, `0123456-dirty`"
    assert row["Date"] == "2026-01-01 to 2026-01-02"
    assert row["Runs"] == "[runs/Car/barc](runs/Car/barc)"  # relative to the page, leaderboard/README.md
    one = _rows(build_details(_board(recs[:1])), "Car")[0]
    assert one["Runs"] == "[runs/Car/barc/seed0](runs/Car/barc/seed0)" and one["Date"] == "2026-01-01"


def test_committed_page_links_resolve_to_run_folders():
    root = Path(__file__).resolve().parent.parent / "leaderboard"
    links = re.findall(r"\]\(((?!https?://)[^)]+)\)", (root / "details.md").read_text())
    links = [x for x in links if x != "README.md"]
    assert links and all((root / link).is_dir() for link in links), [x for x in links if not (root / x).is_dir()]
    # the ranking page links its companions, and each task's section of the details page
    links = re.findall(r"\]\(((?!https?://)[^)]+)\)", (root / "README.md").read_text())
    assert {"details.md", "index.html"} <= set(links)
    details = (root / "details.md").read_text()
    for link in links:
        path, _, anchor = link.partition("#")
        assert (root / path).is_file(), link
        assert not anchor or re.search(rf"^## {anchor}$", details, re.M | re.I), link


def test_paper_column_comes_from_the_task_files():
    from barc_bench.spec import load_spec, paper_claims

    board = _board(_seeds("Car", "barc", [1.0] * 5), _seeds("Car", "random", [0.3] * 5))
    board |= _board(_seeds("CarReleased", "barc", [1.0] * 5), _seeds("CarWideControl", "barc", [1.0] * 5))
    page = build_details(board)  # the paper's statements are on the details page
    car = load_spec("Car")["paper"]
    for method in ("barc", "random"):
        assert _row(page, "Car", method)[f"Paper ({car['metric']})"] == car["methods"][method]
    assert car["reference"] in _block(page, "Car")
    assert not any(c.startswith("Paper") for c in _row(build_page(board), "Car", "barc"))
    # CarReleased shows Car's statements (same_as) with its own note; CarWideControl has none
    released = paper_claims(load_spec("CarReleased"))
    assert released["methods"] == car["methods"] and released["note"] == load_spec("CarReleased")["paper"]["note"]
    assert _row(page, "CarReleased", "barc")["Paper (success)"] == car["methods"]["barc"]
    assert not any(c.startswith("Paper") for c in _row(page, "CarWideControl", "barc"))
    quad = load_spec("PlanarQuad")["paper"]["methods"]
    assert "none@PlanarQuadDense" in quad  # the smoothed-reward baseline is a row of the PlanarQuad table


def test_to_solve_medians_count_solved_seeds_only():
    solved = {"iterations_to_solve": 10, "frames_to_solve": 1000}
    recs = [_rec("Car", "barc", s, 0.5) for s in range(5)]
    recs[1] |= solved
    recs[3] |= {"iterations_to_solve": 20, "frames_to_solve": 3000}
    page = build_details(_board(recs, _seeds("Car", "none", [0.0] * 5)))
    row = _row(page, "Car", "barc")
    assert row["Solved"] == "2 of 5"
    assert row["Iterations to solve (median of solved)"] == "15"
    assert row["Frames to solve (median of solved)"] == "2,000"
    assert _row(page, "Car", "none")["Iterations to solve (median of solved)"] == "—"
    # nothing solved in a table: no to-solve columns at all
    row = _row(build_details(_board(_seeds("Car", "none", [0.0] * 5))), "Car", "none")
    assert row["Solved"] == "0 of 5" and not any("to solve" in c for c in row)
    assert stats.median_of_solved([None, 3, None, 1]) == (2.0, 2) and stats.median_of_solved([None]) == (None, 0)


def test_all_tasks_table_compares_like_with_like():
    from barc_bench.benchmark.alltasks import compared_tasks
    from barc_bench.benchmark.ranking import method_key

    board = _board(
        _seeds("Car", "barc", [1.0] * 5),
        _seeds("CarOversteer", "barc", [1.0] * 5),
        _seeds("CarReleased", "barc", [1.0] * 5),  # barc only: not in the comparison
        _seeds("Car", "none", [0.0] * 5),
        _seeds("CarOversteer", "none", [0.0] * 5),
        _seeds("CarWideControl", "random", [0.5] * 5),  # one task: left out
    )
    by_task = {}
    for recs in board.values():
        for r in recs:
            by_task.setdefault(r["task"].split("/")[1].split("-")[0], {}).setdefault(r["method"], []).append(r)
    assert compared_tasks(by_task) == (["barc", "none"], ["Car", "CarOversteer"])
    page = build_page(board)
    row = _row(page, "All tasks", "barc")
    assert row["Tasks"] == "2" and row["Runs"] == "10" and row["Success mean [95% CI]"].startswith("1.000 [")
    assert "Car, CarOversteer." in page and "Not in this table: `random` (1 task)." in page
    # methods with disjoint tasks: the one with fewest tasks (the later one among equals) leaves
    disjoint = {"Car": {"barc": []}, "CarOversteer": {"barc": []}, "PlanarQuad": {"none": []}, "CarReleased": {}}
    disjoint["CarReleased"]["none"] = []
    assert compared_tasks(disjoint) == (["barc"], ["Car", "CarOversteer"])
    assert compared_tasks({"Car": {"barc": []}}) == ([], [])
    # a method on two of five tasks does not shrink the others' comparison to two tasks (15 cells beat 8) ...
    five = ["Car", "CarControlBias", "CarOversteer", "CarVelocityNoise", "PlanarQuad"]
    wide = {t: {m: [] for m in ("barc", "random", "none")} for t in five}
    wide["Car"]["alp-gmm"] = wide["PlanarQuad"]["alp-gmm"] = []
    assert compared_tasks(wide) == (sorted(["barc", "random", "none"], key=method_key), sorted(five))
    # ... but joins when its cells outnumber what leaving costs (4 methods x 2 tasks beat 2 x 3)
    few = {"Car": {m: [] for m in "abcd"}, "PlanarQuad": {m: [] for m in "abcd"}, "CarOversteer": {"a": [], "b": []}}
    assert compared_tasks(few) == (["a", "b", "c", "d"], ["Car", "PlanarQuad"])


def _external(task: str, method: str, seed: int, success: float, source: str, cpu_hours: float | None) -> dict:
    r = _rec(task, method, seed, success, curriculum="external")
    for key in ("iterations_to_solve", "frames_to_solve", "total_iterations", "wall_time", "budget", "run_dir"):
        r.pop(key)
    r["agent"] = {
        "format": "onnx",
        "policy_file": f"agents/{method}/seed{seed}.onnx",
        "source": source,
        "declared": {"frames": 1_000_000 * (seed + 1), "cpu_hours": cpu_hours},
    }
    return r


def test_outside_agents_render_with_declared_compute():
    from barc_bench.benchmark.page import describe_method

    url = "https://example.org/my-agent"
    ext = [_external("Car", "my-agent", s, 0.9, url, 1.25) for s in range(5)]
    commit = [_external("Car", "their_ppo", s, 0.1, "abcdef0123456789abcdef0123456789abcdef01", None) for s in range(5)]
    board = _board(ext, commit, _seeds("Car", "barc", [0.5] * 5))
    page, more = build_page(board), build_details(board)
    row = _row(page, "Car", "my-agent")
    assert row["Rank"] == "1" and row["Solved"] == "—"
    row = _row(more, "Car", "my-agent")
    assert row["Frames (median)"] == "3,000,000 (declared)"  # median of 1e6 .. 5e6
    assert row["CPU-hours"] == "6.25 (declared)" and row["Runs"] == f"[{url}]({url})"
    assert row["Paper (success)"] == "—"  # the paper has no statement for an outside agent
    other = _row(more, "Car", "their_ppo")
    assert other["CPU-hours"] == "— (declared)" and other["Runs"] == "`abcdef012345`"
    assert f"- `my-agent`: outside agent, policy format `onnx`, source [{url}]({url})" in page
    # unknown names never crash the descriptions
    assert "not a built-in curriculum" in describe_method("someone-else")
    assert "not a registered task" in describe_method("none@NoSuchTask")
    # a declared budget above the protocol's is noted
    big = [_external("Car", "big", s, 1.0, url, 1.0) | {"agent": {**ext[0]["agent"]}} for s in range(5)]
    for r in big:
        r["agent"]["declared"] = {"frames": 10**9, "cpu_hours": 1.0}
    assert "declare more frames than the protocol's" in _row(build_page(_board(big)), "Car", "big")["Notes"]


def test_rebuild_is_byte_identical_and_order_free():
    url = "https://example.org/my-agent"
    recs = [
        *_seeds("Car", "barc", [0.2, 0.4, 0.6, 0.8, 1.0]),
        *_seeds("Car", "none", [0.0, 0.1, 0.0, 0.1, 0.0]),
        *[_external("Car", "my-agent", s, 0.5, url, 2.0) for s in range(5)],
        *_seeds("PlanarQuad", "barc", [1.0] * 10, mean_return=900.0),
        *_seeds("PlanarQuad", "none", [0.0] * 10, mean_return=-400.0),
    ]
    a = build_page(_board(recs)).encode()
    shuffled = recs[:]
    random.Random(1).shuffle(shuffled)
    b = build_page(dict(reversed(_board(shuffled).items()))).encode()
    assert a == b == build_page(_board(recs)).encode()
    assert build_details(_board(recs)) == build_details(dict(reversed(_board(shuffled).items())))


def test_only_methods_with_every_protocol_seed_are_ranked():
    """A method short of the protocol's seeds, or with its seeds outside them, is listed after the ranked ones
    as unranked and pushes nobody down; the ranked methods are ranked on their protocol seeds only."""
    from barc_bench.benchmark.page import UNRANKED

    board = _board(
        _seeds("Car", "barc", [0.9] * 5),
        _seeds("Car", "none", [0.1] * 5),
        _seeds("Car", "random", [1.0]),  # one seed with a perfect score: it would tie for the lead
    )
    rows = _rows(build_page(board, set()), "Car")
    assert [(r["Method"], r["Rank"]) for r in rows] == [("`barc`", "1"), ("`none`", "2"), ("`random`", UNRANKED)]
