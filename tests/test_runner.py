"""The runner: log rows, atomic checkpoints, SIGKILL + resume gives the same rows, clear errors."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from barc_bench.experiment.checkpoint import CheckpointError
from barc_bench.experiment.rundir import read_log
from barc_bench.experiment.runner import Run, RunConfig, strip_timing

TINY_PPO = {"num_envs": 4, "frames_per_iter": 128, "epochs": 1, "minibatch_size": 64}
TINY_CUR = {"ppo_iters": 1, "max_rounds": 2, "n_new": 20, "n_old": 10}
ARGS = [
    "--task",
    "barc_bench/Car-v0",
    "--curriculum",
    "barc",
    "--seeds",
    "3-4",
    "--threads",
    "1",
    "--ppo",
    json.dumps(TINY_PPO),
    "--curriculum-config",
    json.dumps(TINY_CUR),
]


def _train(out, iters, *extra):
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "train",
        *ARGS,
        "--out",
        str(out),
        "--max-iters",
        str(iters),
        "--no-stop-when-solved",
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def _rows(out):
    path = out / "log.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_sigkill_and_resume_reproduce_the_same_rows(tmp_path):
    """A population of two seeds (BaRC, whose seeds need different numbers of rounds) killed mid-run resumes
    each seed from its own checkpoint and ends with the rows of an uninterrupted population."""
    full = tmp_path / "full"
    res = _train(full, 4)
    assert res.returncode == 0, res.stderr
    expected = {s: [strip_timing(r) for r in _rows(full / f"seed{s}")] for s in (3, 4)}
    assert all([r["iteration"] for r in rows] == [0, 1, 2, 3] for rows in expected.values())

    killed = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "train",
        *ARGS,
        "--out",
        str(killed),
        "--max-iters",
        "4",
        "--no-stop-when-solved",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 200
    while time.time() < deadline and proc.poll() is None:
        if len(_rows(killed / "seed3")) + len(_rows(killed / "seed4")) >= 3:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 3 <= len(_rows(killed / "seed3")) + len(_rows(killed / "seed4")) < 8
    res = _train(killed, 4, "--resume")
    assert res.returncode == 0, res.stderr
    assert {s: [strip_timing(r) for r in _rows(killed / f"seed{s}")] for s in (3, 4)} == expected


def _run(out, cfg, **kw):
    run = Run(out, cfg, **kw)
    try:
        return run.run(progress=False, verbose=False)
    finally:
        run.close()


def test_log_rows_have_the_documented_fields(tmp_path):
    run = Run(
        tmp_path / "r",
        RunConfig(
            task="barc_bench/Car-v0", curriculum="barc", seed=0, max_iters=1, ppo=TINY_PPO, curriculum_config=TINY_CUR
        ),
    )
    rows = run.run(progress=False, verbose=False)
    run.close()
    row = rows[0]
    for key in (
        "iteration",
        "frames",
        "wall_time",
        "test_success",
        "test_return",
        "train_episode_return",
        "n_starts",
        "n_old_starts",
        "brs_bounds",
        "rounds",
    ):
        assert key in row
    assert set(row["time"]) == {"total", "simulation", "learning", "curriculum", "evaluation", "evaluate_rho"}
    assert 0 < row["time"]["evaluate_rho"] < row["time"]["evaluation"]
    assert row["frames"] == row["rounds"] * TINY_CUR["ppo_iters"] * TINY_PPO["frames_per_iter"]
    lo, hi = row["brs_bounds"]
    assert len(lo) == len(hi) == 5
    assert (tmp_path / "r" / "policies" / "iter_0000.pt").is_file()
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert cfg["run"]["seed"] == 0 and cfg["goal"] is not None and cfg["gamma"] == 0.998


def test_existing_run_needs_resume_and_matching_config(tmp_path):
    out = tmp_path / "r"
    cfg = RunConfig(
        task="barc_bench/Car-v0",
        curriculum="none",
        seed=0,
        max_iters=1,
        ppo=TINY_PPO,
        curriculum_config={"ppo_iters": 1},
    )
    _run(out, cfg)
    with pytest.raises(ValueError, match="--resume"):
        Run(out, cfg)
    with pytest.raises(ValueError, match="seed"):
        Run(out, RunConfig(task="barc_bench/Car-v0", curriculum="none", seed=1), resume=True)


def test_corrupt_checkpoint_is_reported(tmp_path):
    out = tmp_path / "r"
    cfg = RunConfig(
        task="barc_bench/Car-v0",
        curriculum="none",
        seed=0,
        max_iters=1,
        ppo=TINY_PPO,
        curriculum_config={"ppo_iters": 1},
    )
    _run(out, cfg)
    log_before = (out / "log.jsonl").read_bytes()
    (out / "checkpoint.pt").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="corrupt"):
        Run(out, cfg, resume=True)
    assert (out / "log.jsonl").read_bytes() == log_before  # nothing already written is lost
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "barc_bench.cli",
            "train",
            "--task",
            "barc_bench/Car-v0",
            "--curriculum",
            "none",
            "--seed",
            "0",
            "--out",
            str(out),
            "--resume",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode != 0 and "checkpoint.pt" in res.stderr and "corrupt" in res.stderr


def test_unknown_task_and_curriculum(tmp_path):
    with pytest.raises(KeyError, match="registered ids"):
        Run(tmp_path / "a", RunConfig(task="barc_bench/Nope-v0", curriculum="barc", seed=0))
    with pytest.raises(ValueError, match="unknown curriculum"):
        Run(tmp_path / "b", RunConfig(task="barc_bench/Car-v0", curriculum="magic", seed=0))


def test_sweep_runs_every_combination_and_resumes(tmp_path):
    def sweep(iters):
        cmd = [
            sys.executable,
            "-m",
            "barc_bench.cli",
            "sweep",
            "--tasks",
            "barc_bench/Car-v0",
            "--curricula",
            "none",
            "random",
            "--seeds",
            "0-1",
            "--workers",
            "2",
            "--out",
            str(tmp_path),
            "--max-iters",
            str(iters),
            "--ppo",
            json.dumps(TINY_PPO),
            "--curriculum-config",
            json.dumps({"ppo_iters": 1}),
        ]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600)

    res = sweep(1)
    assert res.returncode == 0, res.stdout + res.stderr
    dirs = sorted(tmp_path.glob("Car/*/seed*"))
    assert [d.relative_to(tmp_path).as_posix() for d in dirs] == [
        "Car/none/seed0",
        "Car/none/seed1",
        "Car/random/seed0",
        "Car/random/seed1",
    ]
    assert all(len(_rows(d)) == 1 for d in dirs)
    # a second sweep with a larger budget continues each run instead of starting over
    res = sweep(2)
    assert res.returncode == 0, res.stdout + res.stderr
    assert all([r["iteration"] for r in _rows(d)] == [0, 1] for d in dirs)


ONE_ITERATION = RunConfig(
    task="barc_bench/Car-v0", curriculum="none", seed=0, max_iters=1, ppo=TINY_PPO, curriculum_config={"ppo_iters": 1}
)  # one outer iteration of PPO alone, for the kill-and-resume tests


def test_resume_after_a_kill_between_checkpoint_and_log_row(tmp_path):
    out = tmp_path / "r"
    cfg = ONE_ITERATION
    expected = [strip_timing(r) for r in _run(out, cfg)]
    (out / "log.jsonl").write_text("")  # as if killed after the checkpoint was written, before the log row
    rows = _run(out, cfg, resume=True)
    assert [strip_timing(r) for r in rows] == expected  # the row comes back from the checkpoint
    assert [strip_timing(r) for r in read_log(out)] == expected


def test_resume_after_a_kill_between_checkpoint_and_policy(tmp_path):
    """The checkpoint is written first: a kill before the iteration's policy and log row leaves a folder
    holding config and checkpoint only, and the resume writes back the same policy and row."""
    out = tmp_path / "r"
    cfg = ONE_ITERATION
    expected = [strip_timing(r) for r in _run(out, cfg)]
    policy = out / "policies" / "iter_0000.pt"
    written = torch.load(policy, weights_only=True)
    policy.unlink()
    (out / "log.jsonl").unlink()  # the first iteration: no log file yet
    rows = _run(out, cfg, resume=True)
    assert [strip_timing(r) for r in rows] == expected and [strip_timing(r) for r in read_log(out)] == expected
    again = torch.load(policy, weights_only=True)
    assert again.keys() == written.keys()
    for key, value in written.items():
        if key == "agent":
            assert all(torch.equal(value[k], again[key][k]) for k in value), key
        else:
            assert again[key] == value, key


BETWEEN_ROUNDS = RunConfig(
    task="barc_bench/Car-v0",
    curriculum="barc",
    seed=0,
    max_iters=2,
    ppo=TINY_PPO,
    curriculum_config={"ppo_iters": 1, "max_rounds": 3, "c_pass": 1.0, "n_new": 20, "n_old": 10},
    stop_when_solved=False,
)  # BaRC whose stages run to the 3-round cap


def _stop_after_rounds(out, cfg, rounds):
    """Train ``rounds`` lock-step rounds into ``out``, then release the folder as a stopped process would."""
    run = Run(out, cfg)
    try:
        for _ in range(rounds):
            run.population.round()
    finally:
        run.close()


def test_resume_between_rounds_of_an_outer_iteration(tmp_path):
    """BaRC checkpoints after every round of a stage that goes on: a run stopped in the middle of a stage (no
    log row yet) resumes with the stage's next round, not its first, and writes the uninterrupted run's rows."""
    cfg = BETWEEN_ROUNDS
    expected = [strip_timing(r) for r in _run(tmp_path / "full", cfg)]
    assert [r["rounds"] for r in expected] == [3, 3]
    out = tmp_path / "stopped"
    _stop_after_rounds(out, cfg, 2)  # two of the first stage's three rounds, then the process is gone
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["kind"] == "run-open" and state["iteration"] == 0
    assert [r["round"] for r in state["open"]["sums"]["rounds"]] == [1, 2]
    assert state["open"]["curriculum"]["rounds"] == 2
    assert read_log(out, missing_ok=True) == []
    resumed = Run(out, cfg, resume=True)
    try:
        assert len(resumed.member.open.rounds) == 2  # the stage goes on where it stopped
        rows = resumed.run(progress=False, verbose=False)
    finally:
        resumed.close()
    assert [strip_timing(r) for r in rows] == expected
    assert [strip_timing(r) for r in read_log(out)] == expected
    assert torch.load(out / "checkpoint.pt", weights_only=True)["kind"] == "run"  # the run ended on an iteration


def test_a_resume_that_lowers_the_frame_budget_below_an_open_stage_ends_that_stage(tmp_path):
    """A run stopped in the middle of a stage and resumed with a frame budget it has already spent (max_frames is
    a setting a resume may change) ends the stage where it stopped, without training: its row is the one a run
    with that budget from the start writes, and the run is finished by the scoring's rule."""
    from dataclasses import replace

    from barc_bench.benchmark.publish import is_finished

    two_rounds = 2 * TINY_PPO["frames_per_iter"]  # ppo_iters 1: one PPO batch per round
    expected = [strip_timing(r) for r in _run(tmp_path / "budget", replace(BETWEEN_ROUNDS, max_frames=two_rounds))]
    assert [(r["rounds"], r["frames"]) for r in expected] == [(2, two_rounds)]
    out = tmp_path / "stopped"
    _stop_after_rounds(out, BETWEEN_ROUNDS, 2)  # the protocol's budget: the stage goes on after round 2
    assert read_log(out, missing_ok=True) == [] and not is_finished(out)
    lowered = replace(BETWEEN_ROUNDS, max_frames=1)  # below the frames spent
    rows = _run(out, lowered, resume=True)
    assert [strip_timing(r) for r in rows] == expected
    assert [strip_timing(r) for r in read_log(out)] == expected
    assert torch.load(out / "checkpoint.pt", weights_only=True)["kind"] == "run" and is_finished(out)
    assert _run(out, lowered, resume=True) == rows  # nothing left to do


def test_an_open_iteration_checkpoint_is_refused_by_name_where_it_does_not_fit(tmp_path):
    """A between-rounds checkpoint of one run does not resume another (its config hash is checked as ever)."""
    cfg = BETWEEN_ROUNDS
    out = tmp_path / "stopped"
    _stop_after_rounds(out, cfg, 1)
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    state["identity"]["config_hash"] = "0" * 16
    torch.save(state, out / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="config hash differs"):
        Run(out, cfg, resume=True)
