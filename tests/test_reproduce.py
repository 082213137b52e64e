"""``barc-bench reproduce``: the grid trains, resumes, publishes small run folders, evaluates each finished
run once, verifies, and the claims table follows the logs (the paper file and the claims engine themselves:
``tests/test_paper.py``)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from log_rows import log_row

from barc_bench.benchmark.publish import is_finished
from barc_bench.benchmark.results import read_all
from barc_bench.experiment.rundir import read_log
from barc_bench.kinds.planar_quad.geometry import quad_place
from barc_bench.paper.report import claim_tables
from barc_bench.paper.spec import load_paper
from barc_bench.spec import load_spec

EXPERIMENTS = load_paper().experiments
TINY = [
    "--max-iters",
    "1",
    "--ppo",
    '{"frames_per_iter": 256, "num_envs": 8, "minibatch_size": 64, "epochs": 1}',
    "--curriculum-config",
    '{"ppo_iters": 1}',
    "--no-brs",
]


def _reproduce(tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "reproduce",
        "car",
        "--seeds",
        "0",
        "--out",
        str(tmp / "runs"),
        "--board",
        str(tmp / "board"),
        "--root",
        str(tmp),
        *TINY,
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp)


def test_experiments_cover_the_paper_grid():
    car = {job.task for job in EXPERIMENTS["car-mismatch"].jobs}
    kinds = {load_spec(t)["disturbance"]["kind"] for t in car}
    assert kinds == {"velocity_noise", "control_noise", "oversteer"}  # the bias variant is biased control noise
    assert {job.curriculum for job in EXPERIMENTS["car"].jobs} == {"barc", "random", "none"}
    quad = EXPERIMENTS["quad"]
    assert len(quad.seeds()) == 10  # "every time" is a claim about many runs
    assert ("barc_bench/PlanarQuadDense-v0", "none") in {(job.task, job.curriculum) for job in quad.jobs}


def test_reproduce_end_to_end_resumes_and_publishes_once(tmp_path):
    res = _reproduce(tmp_path, "--methods", "barc", "none")
    assert res.returncode == 0, res.stdout + res.stderr
    board = tmp_path / "board"
    records = read_all(board / "results")["Car"]
    assert sorted(r["curriculum"] for r in records) == ["barc", "none"]
    for r in records:
        run = tmp_path / r["run_dir"]
        assert run.is_relative_to(board / "runs" / "reproduce")
        assert sorted(p.name for p in run.iterdir()) == ["config.json", "log.jsonl", "policies", "states"]
        assert len(list((run / "policies").iterdir())) == 1  # no checkpoint; the states: the binding's
        assert sorted(p.name for p in (run / "states").iterdir()) == ["binding.json"]  # iteration 1 needs none
        assert not r["budget"]["protocol"]  # the tiny budget is marked as below the protocol's
    verified = json.loads((board / "results" / "verified.json").read_text())["records"]["Car.jsonl"]
    assert len(verified) == 2
    assert (board / "figures" / "reproduce_car.png").is_file()
    text = (board / "claims.md").read_text()
    assert "| Car: PPO alone stays near 0 | ~0 | final success 0.00 [0.00, 0.00]; 0/1 seeds solve [0.00, 0.97]" in text
    assert (board / "figures" / "claims_Car.png").is_file()  # Kaplan-Meier and performance profile

    # Again with a larger budget: the runs resume (the first row is unchanged) and the new final policies get
    # new records; a report-only pass adds nothing.
    first = read_log(tmp_path / "runs" / "Car" / "none" / "seed0")
    res = _reproduce(tmp_path, "--methods", "none", "--max-iters", "2")
    assert res.returncode == 0, res.stdout + res.stderr  # the earlier records still verify
    rows = read_log(tmp_path / "runs" / "Car" / "none" / "seed0")
    assert len(rows) == 2 and rows[0] == first[0]
    assert len(read_all(board / "results")["Car"]) == 3
    res = _reproduce(tmp_path, "--methods", "none", "--no-train")
    assert res.returncode == 0, res.stdout + res.stderr
    assert len(read_all(board / "results")["Car"]) == 3
    res = _reproduce(tmp_path, "--methods", "ppo")
    assert res.returncode == 2 and "has no method 'ppo'" in res.stderr


def _fake_run(
    board: Path,
    task: str,
    curriculum: str,
    seed: int,
    successes: list[float],
    seconds: float,
    max_iters: int = 100,
    runs: str = "reproduce",
) -> None:
    spec = load_spec(task)
    d = board / "runs" / runs / spec.name / curriculum / f"seed{seed}"
    d.mkdir(parents=True)
    threshold = spec["protocol"]["solved_threshold"]
    cfg = {
        "run": {
            "task": spec.id,
            "curriculum": curriculum,
            "seed": seed,
            "max_iters": max_iters,
            "max_frames": 8_000_000,
            "stop_when_solved": True,
        }
    }
    (d / "config.json").write_text(json.dumps(cfg))
    rows = [
        log_row(
            iteration=i,
            frames=40960 * (i + 1),
            test_success=s,
            test_return=s,
            solved=s >= threshold,
            wall_time=seconds * (i + 1),
        )
        for i, s in enumerate(successes)
    ]
    (d / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_claims_follow_the_logs(tmp_path):
    board = tmp_path / "board"
    # Quad BaRC: 10 seeds, solved at iteration 5 each (within 4-8): 10/10 fits the paper's 10/10, but ten seeds
    # cannot tell it from a coin flip (power 0.62 against a rate of 0.5) -> inconclusive.
    for seed in range(10):
        _fake_run(board, "barc_bench/PlanarQuad-v0", "barc", seed, [0.0] * 4 + [1.0], 60.0)
    # Car BaRC: 5 seeds, one solves by iteration 30, the others do not -> 1/5 against the paper's 5/5 is
    # inconsistent (Fisher p = 0.048); iterations take 3x PPO's -> consistent with 2-3x.
    for seed in range(5):
        _fake_run(board, "barc_bench/Car-v0", "barc", seed, [0.96 if seed == 0 else 0.5] * 30, 30.0, max_iters=30)
        _fake_run(board, "barc_bench/Car-v0", "none", seed, [0.0] * 30, 10.0, max_iters=30)
    rows, costs = claim_tables(board, tmp_path)
    by = {r[0]: r for r in rows}
    quad = by["PlanarQuad: BaRC solves the task every time, in 4-8 outer iterations"]
    assert quad[3].startswith("inconclusive: Fisher p = 1.00 against the paper's 10/10, but 10 seeds have power 0.62")
    assert "10/10 seeds solve within 4-8 iterations [0.69, 1.00]" in quad[2]
    car = by["Car: BaRC reaches > 95 % test success within 30 outer iterations"]
    assert car[3] == "inconsistent: Fisher p = 0.048 against the paper's 5/5" and "1/5 seeds reach 0.95" in car[2]
    ratio = by["Car: a BaRC outer iteration costs 2-3x a PPO iteration"]
    assert (
        ratio[3].startswith("consistent")
        and "per TrainPolicy round 30 s (3.0x); longest 30 s (3x, 1 rounds)" in ratio[2]
    )
    assert by["CarOversteer: BaRC has the highest success"][2] == "not run yet"
    assert by["PlanarQuad: the random curriculum never learns a non-colliding behaviour"][2] == "not run yet"
    by_pop = {(c[0], c[1]): c for c in costs}
    assert by_pop[("Car", "random")][2:5] == ["0/5", "0.0 M", "not started"]
    # not started: 5 seeds x 100 outer iterations x 20 PPO iterations x 2048 frames (below 8 M); finished: none left
    assert by_pop[("Car", "random")][7] == "20.5 M" and by_pop[("Car", "barc")][7] == "0.0 M"
    assert by_pop[("CarOversteer", "barc")][7] == "40.0 M"  # 5 x 8 M: up to 10 rounds an iteration
    assert by_pop[("CarOversteer", "none")][2] == "0/5" and by_pop[("PlanarQuadDense", "none")][2] == "0/10"
    total = costs[-1]
    assert total[0] == "all" and total[4] == f"{(10 * 5 * 60 + 5 * 30 * 30 + 5 * 30 * 10) / 3600:.2f} h"


def test_arms_on_the_same_seeds_are_compared_seed_for_seed(tmp_path):
    """On CarReleased (15 protocol seeds), the reference configuration solves seeds 0-5 by iteration 30 and the
    released profile none: 6 discordant seeds, McNemar p = 0.031 (the smallest 6 allow). Seed 6 of the
    reference has not reached the horizon, so it is left out of the pairs."""
    from barc_bench.benchmark import inference
    from barc_bench.paper.evidence import Board
    from barc_bench.paper.report import paired_rows

    board, task = tmp_path / "board", "barc_bench/CarReleased-v1"
    for seed in range(6):
        _fake_run(board, task, "barc-reference", seed, [0.5] * 9 + [0.96], 30.0, 30, runs="reference")
        _fake_run(board, task, "barc-released", seed, [0.1 * (seed % 2)] * 30, 10.0, 30, runs="reference")
    _fake_run(board, task, "barc-reference", 6, [0.5] * 12, 30.0, 30, runs="reference")  # still training
    _fake_run(board, task, "barc-released", 6, [0.0] * 30, 10.0, 30, runs="reference")
    (row,) = paired_rows(Board(board, tmp_path, load_paper()))
    assert row[:4] == ["CarReleased", "barc-released vs barc-reference", "6", "0 / 0 / 6 / 0 (by iteration 30)"]
    assert row[4] == "p = 0.031 (6 discordant: at least 0.031)"
    assert row[5].startswith("-0.91 [") and row[6] == "p = 0.031" and row[7].startswith("p = ")
    assert inference.mcnemar_exact(5, 0) == pytest.approx(0.0625) and inference.mcnemar_floor(5) > 0.05
    assert inference.mcnemar_exact(3, 3) == 1.0 and inference.mcnemar_exact(0, 0) == 1.0
    assert inference.wilcoxon_signed_rank([1, 2, 3], [1, 2, 3]) == 1.0


@pytest.mark.parametrize(
    "rows,max_iters,finished",
    [
        ([{"frames": 10, "solved": False}], 1, True),
        ([{"frames": 10, "solved": False}], 2, False),
        ([{"frames": 10, "solved": True}], 5, True),
        ([], 5, False),
    ],
)
def test_is_finished_is_the_runners_rule(tmp_path, rows, max_iters, finished):
    run = {"task": "barc_bench/Car-v0", "curriculum": "none", "seed": 0, "max_iters": max_iters, "max_frames": 100}
    (tmp_path / "config.json").write_text(json.dumps({"run": run}))
    assert is_finished(tmp_path, rows) is finished


def test_claims_on_seeds_still_training_are_open(tmp_path):
    board = tmp_path / "board"
    for seed in range(10):  # two solved at iteration 5, eight still training (10 of 40 iterations, unsolved)
        _fake_run(board, "barc_bench/PlanarQuad-v0", "barc", seed, [0.0] * 4 + [1.0] if seed < 2 else [0.0] * 10, 60.0)
    rows, _ = claim_tables(board, tmp_path)
    quad = next(r for r in rows if r[0].startswith("PlanarQuad: BaRC solves"))
    assert "in progress: 2 of 10 seeds finished" in quad[2]
    assert quad[3].startswith("open, so far inconsistent")


def test_mismatch_verdicts_weigh_the_intervals(tmp_path, monkeypatch):
    import barc_bench.paper.evidence as evidence

    board = tmp_path / "board"
    success = {
        "CarOversteer": {"barc": [0.9, 0.95, 0.92, 0.91, 0.93], "random": [0.1, 0.2, 0.1, 0.3, 0.2], "none": [0.0] * 5},
        "CarControlBias": {"barc": [0.5, 0.1, 0.9, 0.2, 0.6], "random": [0.4, 0.3, 0.2, 0.5, 0.1]},
        "CarVelocityNoise": {"barc": [0.1] * 5, "random": [0.3] * 5, "none": [0.0] * 5},
    }
    for variant, methods in success.items():
        for method, values in methods.items():
            for seed, v in enumerate(values):
                _fake_run(board, f"barc_bench/{variant}-v0", method, seed, [v], 10.0, max_iters=1)
    records = {(t, m): [{"success_rate": v} for v in vs] for t, ms in success.items() for m, vs in ms.items()}
    monkeypatch.setattr(evidence, "published_records", lambda _board, _runs: records)
    by = {r[0]: r for r in claim_tables(board, tmp_path)[0]}
    over = by["CarOversteer: BaRC has the highest success"]
    assert over[3] == "consistent: BaRC beats each (Holm-corrected Mann-Whitney, random p = 0.007, none p = 0.007)"
    assert "P(barc > random) = 1.00, P(barc > none) = 1.00" in over[2]
    bias = by["CarControlBias: BaRC has the highest success"]
    assert bias[3].startswith("open, so far inconclusive: Holm-corrected Mann-Whitney random p = 0.")
    assert "power" in bias[3]
    assert "(in progress: none 0 of 5 seeds finished)" in bias[2]  # PPO has not run on this variant
    noise = by["CarVelocityNoise: BaRC has the highest success"]
    assert noise[3] == "inconsistent: random beats BaRC (Holm-corrected Mann-Whitney)"
    assert "barc 0.10 [0.10, 0.10] (0/5 solve [0.00, 0.52])" in noise[2]

    def still_training(variant, method):  # its seeds now have 5 outer iterations to go, and no records
        records.pop((variant, method), None)
        for seed_dir in (board / "runs" / "reproduce" / variant / method).iterdir():
            run = {"task": f"barc_bench/{variant}-v0", "curriculum": method, "seed": int(seed_dir.name[4:])}
            run |= {"max_iters": 5, "max_frames": 8_000_000, "stop_when_solved": True}
            (seed_dir / "config.json").write_text(json.dumps({"run": run}))

    # A baseline finished, BaRC's seeds still training: the row shows the baseline and stays open.
    still_training("CarVelocityNoise", "barc")
    noise = next(r for r in claim_tables(board, tmp_path)[0] if r[0].startswith("CarVelocityNoise"))
    assert noise[3] == "open: no BaRC seed finished"
    assert noise[2].startswith("random 0.30 [0.30, 0.30] (0/5 solve [0.00, 0.52]); none 0.00 [0.00, 0.00]")
    assert "(in progress: barc 0 of 5 seeds finished)" in noise[2]
    # Two methods short of seeds: one note names both.
    shutil.rmtree(board / "runs" / "reproduce" / "CarOversteer" / "none")
    shutil.rmtree(board / "runs" / "reproduce" / "CarOversteer" / "random" / "seed4")
    over = next(r for r in claim_tables(board, tmp_path)[0] if r[0].startswith("CarOversteer"))
    assert over[2].endswith("(in progress: random 4 of 5, none 0 of 5 seeds finished)")
    # No records yet: the row says so.
    for method in ("barc", "random"):
        still_training("CarOversteer", method)
    records.pop(("CarOversteer", "none"))  # its runs were removed above
    over = next(r for r in claim_tables(board, tmp_path)[0] if r[0].startswith("CarOversteer"))
    assert over[2:] == [
        "no seed evaluated yet (in progress: barc 1 of 5, random 0 of 5, none 0 of 5 seeds finished)",
        "open: no BaRC seed finished",
    ]


def test_a_claim_about_seeds_needs_the_paper_s_count(tmp_path):
    """A rule that tests a count of seeds (reaches_within, solves_in, episode_outcome) needs the claim's
    paper_runs: without it the paper file does not load."""
    from barc_bench.paper.spec import HERE, PaperError

    text = (HERE / "barc.toml").read_text()
    bad = text.replace('paper_runs = 5\nrule = { kind = "reaches_within"', 'rule = { kind = "reaches_within"', 1)
    assert bad != text
    (tmp_path / "paper.toml").write_text(bad)
    with pytest.raises(PaperError, match="tests a count: it needs paper_runs"):
        load_paper(tmp_path / "paper.toml")


def test_where_a_quad_is_against_the_spec_geometry():
    spec = load_spec("barc_bench/PlanarQuad-v0")
    arena, (x_min, x_max, y_min, y_max) = spec["arena"], spec["goal"]["region"]
    ox, oy, r = arena["obstacles"][0]
    y = oy - r - arena["body_radius"] - 0.25  # 0.25 m below the first obstacle
    gap, to_goal = quad_place(spec, ox, y)
    assert gap == pytest.approx(0.25)
    assert to_goal == pytest.approx(np.hypot(max(x_min - ox, 0.0, ox - x_max), y_min - y))
    assert quad_place(spec, (x_min + x_max) / 2, (y_min + y_max) / 2)[1] == 0.0  # inside the goal region


def test_mismatch_figure_marks_variants_not_run(tmp_path):
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from barc_bench.paper.figures import figures

    board = tmp_path / "board"
    for seed in range(2):
        _fake_run(board, "barc_bench/CarVelocityNoise-v0", "random", seed, [0.1, 0.2], 10.0, max_iters=2)
    texts = []
    orig = plt.Axes.text
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an empty legend warns "No artists with labels"
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(plt.Axes, "text", lambda ax, *a, **k: texts.append(a[2]) or orig(ax, *a, **k))
            (path,) = figures(EXPERIMENTS["car-mismatch"], board, load_paper())
    assert path.is_file() and texts.count("not run yet") == 2  # control bias and oversteer have no runs
