"""End-to-end behaviour with tiny real budgets: the demo command, the runner's stop rules (frame budget,
solved), BaRC stages over real outer iterations, and the model-mismatch variants under training."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mediapy
import numpy as np
import pytest
import torch
from png_helpers import read_png

import barc_bench
from barc_bench.benchmark.protocol import protocol_starts
from barc_bench.benchmark.published import solved_verified
from barc_bench.benchmark.results import read_results
from barc_bench.experiment.rundir import load_policy
from barc_bench.experiment.runner import Run, RunConfig, strip_timing
from barc_bench.rl import PPOConfig
from barc_bench.rl.rollouts import evaluate
from barc_bench.viz.video import HOLD, set_ffmpeg

CAR = "barc_bench/Car-v0"
QUAD = "barc_bench/PlanarQuad-v0"
TINY_PPO = {"frames_per_iter": 256, "num_envs": 8, "epochs": 1, "minibatch_size": 64}
FRAMES = TINY_PPO["frames_per_iter"]
REPO = Path(__file__).resolve().parent.parent


def _run(out: Path, cfg: RunConfig, **kw) -> list[dict]:
    run = Run(out, cfg, **kw)
    try:
        return run.run(progress=False, verbose=False)
    finally:
        run.close()


def _agent(run_dir: Path, iteration: int = 0) -> dict[str, torch.Tensor]:
    return torch.load(run_dir / "policies" / f"iter_{iteration:04d}.pt", weights_only=True)["agent"]


# -- the demo command -------------------------------------------------------------------------------------
@pytest.mark.slow
def test_demo_end_to_end(tmp_path):
    """``barc-bench demo`` with the smallest budget: both seeds' run folders (one outer iteration of one
    TrainPolicy round of one PPO iteration each), the learning-curve figure, valid leaderboard records and a
    readable video of three rollouts of seed 0's policy, then a video of the published, verified BaRC policy
    from three test starts, with both outcomes printed."""
    out = tmp_path / "demo"
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "demo",
        "--out",
        str(out),
        "--max-iters",
        "1",
        "--ppo-iters",
        "1",
        "--max-rounds",
        "1",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    spec = barc_bench.load_spec(CAR)
    seeds = [0, 1]
    runs = [out / "run" / f"seed{s}" for s in seeds]
    frames = PPOConfig().frames_per_iter  # the demo keeps the default PPO settings
    for s, run in zip(seeds, runs, strict=True):
        cfg = json.loads((run / "config.json").read_text())
        assert cfg["run"]["seed"] == s and cfg["run"]["curriculum"] == "barc" and cfg["run"]["max_iters"] == 1
        assert cfg["curriculum"]["ppo_iters"] == 1 and cfg["curriculum"]["max_rounds"] == 1
        rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
        assert [r["iteration"] for r in rows] == [0] and rows[0]["rounds"] == 1 and rows[0]["frames"] == frames
        assert (run / "policies" / "iter_0000.pt").is_file() and (run / "checkpoint.pt").is_file()
    # the figure: four panels of 17 x 3.8 in at 90 dpi, not blank (a one-iteration run draws no visible curve
    # yet: test_evaluation.py::test_curves_of_one_iteration_runs_are_visible)
    read_png(out / "curve.png", (342, 1530))
    # one valid leaderboard record per seed, of the runs' own frames and iterations
    records = read_results(out / "results" / "Car.jsonl")
    assert sorted(r["seed"] for r in records) == seeds
    for rec in records:
        assert rec["task"] == rec["train_task"] == spec.id and rec["method"] == rec["curriculum"] == "barc"
        assert rec["evaluated_iteration"] == 0 and rec["total_iterations"] == 1 and rec["total_frames"] == frames
        assert rec["n_test_starts"] == spec["test_starts"]["count"] and 0.0 <= rec["success_rate"] <= 1.0
    # the video: the start frame plus one per step of the rollout from the first test start (--run-video-starts
    # 1 by default), the last frame held for HOLD s
    set_ffmpeg()
    held = int(round(HOLD / spec["time"]["control_dt"]))
    video = mediapy.read_video(out / "rollouts.mp4")
    policy = load_policy(runs[0])
    starts, _ = protocol_starts(policy.spec, policy.goal)
    lengths = evaluate(policy.act, policy.spec, starts[:1], goal=policy.goal, seed=0).lengths
    assert video.shape == (int(lengths.sum()) + 1 + held, 480, 480, 3)
    assert video.dtype == np.uint8 and len(np.unique(video[0].reshape(-1, 3), axis=0)) > 50
    assert np.abs(video[0].astype(int) - video[int(lengths[0])].astype(int)).mean() > 0.1  # the car moved
    # the published policy's video: the verified, solved BaRC record's evaluated policy, from its first 3 starts,
    # 5 pause frames between them
    pub = solved_verified(CAR, "barc", board=REPO / "leaderboard")
    assert pub is not None
    solver = load_policy(pub.run_dir, pub.iteration)
    own, _ = protocol_starts(solver.spec, solver.goal)  # the test starts of the published seed's goal
    ev = evaluate(solver.act, solver.spec, own[:3], goal=solver.goal, seed=pub.record["seed"])
    video = mediapy.read_video(out / "published.mp4")
    assert video.shape == (int(ev.lengths.sum()) + 3 + 5 * 2 + held, 480, 480, 3)
    text = res.stdout
    for s in seeds:
        assert f"demo: the short run, seed {s}: 1 outer iteration," in text
    assert f"{int(ev.success.sum())} of 3 test starts reached the goal; its verified record: success" in text
    assert f"success {pub.record['success_rate']:.3f} on all {pub.record['n_test_starts']} test starts" in text


# -- the runner's stop rules ------------------------------------------------------------------------------
def test_frame_budget_stops_the_run(tmp_path):
    """max_frames = 600 with 256 frames per outer iteration: three iterations (768 frames), the last one
    reaching the budget, although max_iters allows ten; a resumed run trains no further."""
    cfg = RunConfig(
        task=CAR,
        curriculum="none",
        seed=0,
        max_iters=10,
        max_frames=600,
        ppo=TINY_PPO,
        curriculum_config={"ppo_iters": 1},
        threads=1,
        stop_when_solved=False,
    )
    rows = _run(tmp_path / "r", cfg)
    assert [r["frames"] for r in rows] == [FRAMES, 2 * FRAMES, 3 * FRAMES]
    assert rows[-2]["frames"] < 600 <= rows[-1]["frames"]
    again = _run(tmp_path / "r", cfg, resume=True)
    assert [strip_timing(r) for r in again] == [strip_timing(r) for r in rows]
    assert not (tmp_path / "r" / "policies" / "iter_0003.pt").exists()


def test_frame_budget_ends_a_barc_stage_that_has_not_passed(tmp_path):
    """A BaRC stage that never passes (C_pass = 1) and may take 10 rounds ends with the frame budget: one
    outer iteration of 3 rounds, after which the run stops."""
    cfg = RunConfig(
        task=CAR,
        curriculum="barc",
        seed=0,
        max_iters=5,
        max_frames=600,
        ppo=TINY_PPO,
        threads=1,
        curriculum_config={"ppo_iters": 1, "max_rounds": 10, "c_pass": 1.0, "n_new": 20, "n_old": 10},
        stop_when_solved=False,
    )
    rows = _run(tmp_path / "r", cfg)
    assert len(rows) == 1
    assert rows[0]["rounds"] == 3 and rows[0]["frames"] == 3 * FRAMES
    assert not any(r["passed"] for r in rows[0]["round_log"])


def _solvable_quad_run(out: Path, stop_when_solved: bool) -> Run:
    """A quad run whose test start is the curriculum's goal state (inside the goal region, at rest): any policy
    reaches the goal at the first step, so the task's real solved rule (success 1.0 >= threshold) holds after
    the first outer iteration."""
    run = Run(
        out,
        RunConfig(
            task=QUAD,
            curriculum="none",
            seed=0,
            max_iters=3,
            ppo=TINY_PPO,
            threads=1,
            curriculum_config={"ppo_iters": 1},
            stop_when_solved=stop_when_solved,
        ),
    )
    member = run.population.members[0]
    member.test_starts = run.trainer.tasks[0].goal_state()[None]
    return run


@pytest.mark.parametrize("stop", [True, False], ids=["stop_when_solved", "no_stop_when_solved"])
def test_solved_run_stops_only_when_asked(tmp_path, stop):
    run = _solvable_quad_run(tmp_path / "r", stop)
    try:
        rows = run.run(progress=False, verbose=False)
        solved_at = run.solved_at
    finally:
        run.close()
    assert all(r["test_success"] == 1.0 and r["solved"] for r in rows)
    assert solved_at == {"iteration": 0, "frames": FRAMES}
    assert [r["iteration"] for r in rows] == ([0] if stop else [0, 1, 2])
    assert rows[-1]["frames"] == len(rows) * FRAMES


# -- BaRC over real outer iterations ----------------------------------------------------------------------
def test_barc_stages_grow_over_outer_iterations(tmp_path):
    """C_pass = 0: every stage passes after one round. The replay buffer grows by each round's selected starts;
    the first stage is the BRS of the goal alone, the next ones are expanded from starts selected inside it
    (further from the goal): their boxes are wider."""
    cur = {"ppo_iters": 1, "max_rounds": 1, "c_pass": 0.0, "n_new": 50, "n_old": 20}
    rows = _run(
        tmp_path / "r",
        RunConfig(
            task=CAR,
            curriculum="barc",
            seed=0,
            max_iters=4,
            ppo=TINY_PPO,
            threads=1,
            curriculum_config=cur,
            stop_when_solved=False,
        ),
    )
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3]
    assert all(r["rounds"] == 1 and r["round_log"][0]["passed"] for r in rows)
    selected = [round(r["round_log"][0]["frac_selected"] * r["round_log"][0]["rho"]) for r in rows]
    assert selected[0] > 0
    assert [r["n_old_starts"] for r in rows] == np.cumsum(selected).tolist()
    assert rows[-1]["n_old_starts"] > rows[0]["n_old_starts"]
    assert [r["round_log"][0]["rho"] for r in rows] == [cur["n_new"]] + [cur["n_new"] + cur["n_old"]] * 3
    widths = [np.subtract(*np.array(r["brs_bounds"])[::-1]) for r in rows]
    assert np.all(widths[1] >= widths[0]) and widths[1].sum() > widths[0].sum()
    assert all(w.sum() > widths[0].sum() for w in widths[1:])


# -- model mismatch under training ------------------------------------------------------------------------
MISMATCH = ["barc_bench/CarVelocityNoise-v0", "barc_bench/CarControlBias-v0", "barc_bench/CarOversteer-v0"]


def _one_iteration(out: Path, task: str) -> dict:
    cfg = RunConfig(
        task=task, curriculum="none", seed=0, max_iters=1, ppo=TINY_PPO, curriculum_config={"ppo_iters": 1}, threads=1
    )
    (row,) = _run(out, cfg)
    return strip_timing(row)


@pytest.fixture(scope="module")
def nominal(tmp_path_factory) -> tuple[dict, dict]:
    out = tmp_path_factory.mktemp("nominal") / "car"
    return _one_iteration(out, CAR), _agent(out)


@pytest.mark.parametrize("task", MISMATCH)
def test_mismatch_variant_trains_under_its_disturbance(tmp_path, nominal, task):
    """One tiny training iteration on the variant: its PPO statistics and trained policy differ from the
    same seed on Car-v0 (the disturbance acts on the training episodes: the test starts, the policy's
    initialization and the goal are the same), and a second run of the variant reproduces it exactly."""
    car_row, car_agent = nominal
    row = _one_iteration(tmp_path / "a", task)
    assert row["iteration"] == 0 and row["frames"] == FRAMES
    assert row["round_log"][0]["ppo"] != car_row["round_log"][0]["ppo"]
    agent = _agent(tmp_path / "a")
    assert any(not torch.equal(agent[k], car_agent[k]) for k in car_agent)
    assert _one_iteration(tmp_path / "b", task) == row
    again = _agent(tmp_path / "b")
    assert all(torch.equal(agent[k], again[k]) for k in agent)
