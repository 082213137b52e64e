"""Trustworthy results and run folders: forged or inconsistent records are caught, nothing is overwritten or
written twice, bad inputs fail with one clear line naming the problem."""

import contextlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from log_rows import log_row

import barc_bench
from barc_bench.benchmark.results import ResultsError, encode, read_results
from barc_bench.benchmark.scoring import build_record, evaluate_run
from barc_bench.benchmark.verify import verify
from barc_bench.cli import main
from barc_bench.experiment.checkpoint import CheckpointError
from barc_bench.experiment.rundir import EvaluationError, read_log
from barc_bench.experiment.runner import Population, Run, RunConfig, RunLockedError, population_dirs
from barc_bench.spec import SpecError, load_spec_file

REPO = Path(__file__).resolve().parent.parent
TINY_PPO = {"num_envs": 4, "frames_per_iter": 128, "epochs": 1, "minibatch_size": 64}
CFG = dict(
    task="barc_bench/PlanarQuad-v0",
    curriculum="none",
    max_iters=2,
    ppo=TINY_PPO,
    curriculum_config={"ppo_iters": 1},
    threads=1,
)


def _train(out, seed=0, **kw):
    run = Run(out, RunConfig(seed=seed, **{**CFG, **kw}))
    try:
        return run.run(progress=False, verbose=False)
    finally:
        run.close()


@pytest.fixture(scope="module")
def quad_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "quad"
    _train(out)
    return out


# -- records and verification ------------------------------------------------------------------------------
def _results(tmp_path, run_dir):
    rec = evaluate_run(run_dir, results_dir=tmp_path / "results")
    return rec, tmp_path / "results" / "PlanarQuad.jsonl"


def _rewrite(path, **fields):
    rec = json.loads(path.read_text().splitlines()[0])
    rec.update(fields)
    path.write_bytes(encode(rec))


def test_verify_passes_an_honest_record_and_catches_a_forged_score(tmp_path, quad_run):
    rec, path = _results(tmp_path, quad_run)
    assert verify([path], update=True, out=lambda s: None) == 0
    assert json.loads((path.parent / "verified.json").read_text())["records"]["PlanarQuad.jsonl"]
    # a consistent forgery (return raised by hand): the schema accepts it, verification does not
    _rewrite(path, mean_return=rec["mean_return"] + 500.0)
    lines = []
    assert verify([path], out=lines.append) == 1
    assert "mean_return" in lines[0] and "FAIL" in lines[0]
    # the page marks the row of an edited record unverified
    page = tmp_path / "page.md"
    assert main(["leaderboard", "--results-dir", str(path.parent), "--out", str(page)]) == 0
    assert "**unverified**" in page.read_text()


def test_verify_catches_a_swapped_policy_file(tmp_path, quad_run):
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    _, path = _results(tmp_path, run)
    policies = sorted((run / "policies").glob("iter_*.pt"))
    shutil.copy(policies[0], policies[-1])
    lines = []
    assert verify([path], out=lines.append) == 1 and "SHA-256" in lines[0]


def test_verify_per_row_re_evaluates_drawn_records_and_checks_the_files_of_the_others(tmp_path, quad_run):
    runs = {0: tmp_path / "seed0", 1: tmp_path / "seed1"}
    shutil.copytree(quad_run, runs[0])
    _train(runs[1], seed=1)
    for run in runs.values():
        evaluate_run(run, results_dir=tmp_path / "results")
    path = tmp_path / "results" / "PlanarQuad.jsonl"  # one row (PlanarQuad, none) of two seeds
    lines: list[str] = []
    assert verify([path], out=lines.append, per_row=1, sample_seed=3) == 0
    assert "re-evaluating 1 of the 2 latest records (1 per row of 1 rows, drawn with seed 3)" in lines[0]
    assert [line.split()[0] for line in lines[1:]].count("ok") == 1
    (unevaluated,) = [line for line in lines if line.startswith("file ")]
    other = runs[int(re.search(r"seed (\d)\)", unevaluated).group(1))]
    # the record it does not re-evaluate still has its files checked: a swapped policy, a log cut short
    policies = sorted((other / "policies").glob("iter_*.pt"))
    good = policies[-1].read_bytes()
    shutil.copy(policies[0], policies[-1])
    lines = []
    assert verify([path], out=lines.append, per_row=1, sample_seed=3) == 1
    assert any(line.startswith("FAIL") and "SHA-256" in line for line in lines)
    policies[-1].write_bytes(good)
    log = other / "log.jsonl"
    log.write_text(log.read_text().splitlines(keepends=True)[0])
    lines = []
    assert verify([path], out=lines.append, per_row=1, sample_seed=3) == 1
    assert any(line.startswith("FAIL") and "total_iterations: recorded 2, the log has 1" in line for line in lines)
    with pytest.raises(ValueError, match="two ways to draw"):
        verify([path], out=lines.append, per_row=1, records_sample=1)
    with pytest.raises(ValueError, match="give --per-row too"):
        verify([path], out=lines.append, rows_sample=1)


def test_verify_rows_draws_a_fixed_number_of_rows_and_every_row_comes_round():
    """``--per-row K --rows N`` re-evaluates K records in each of N drawn (task, method) rows: a fixed cost
    whatever the board's size. The row draw does not depend on K, and over the seeds (the dates) every row
    of the committed board is drawn."""
    from barc_bench.benchmark.results import read_results
    from barc_bench.benchmark.verify import _per_row_records, latest_lines, results_files

    board = [Path(__file__).resolve().parent.parent / "leaderboard" / "results"]
    row_of = {}
    for path in results_files(board):
        records = read_results(path)
        for i in latest_lines(records):
            row_of[(path, i + 1)] = (path.name, records[i]["task"], records[i]["method"])
    n_rows = len(set(row_of.values()))
    assert n_rows > 4

    def rows(chosen):
        return sorted({row_of[c] for c in chosen})

    lines: list[str] = []
    one = _per_row_records(board, 1, 20261225, lines.append, n_rows=3)
    assert len(one) == 3 and len(rows(one)) == 3
    assert f"(1 per row of 3 of the {n_rows} rows, drawn with seed 20261225)" in lines[0]
    two = _per_row_records(board, 2, 20261225, lines.append, n_rows=3)
    assert rows(two) == rows(one) and len(two) == 6 and one <= set(row_of)
    everyone = _per_row_records(board, 1, 20261225, lines.append)
    assert len(rows(everyone)) == n_rows == len(everyone)
    seen: set = set()
    for day in range(20261201, 20261201 + 4 * n_rows):
        seen.update(rows(_per_row_records(board, 1, day, lines.append, n_rows=3)))
    assert len(seen) == n_rows
    with pytest.raises(ValueError, match="--rows takes a number of rows >= 1"):
        _per_row_records(board, 1, 0, lines.append, n_rows=0)


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"solved": True}, "'solved'"),
        ({"iterations_to_solve": 9, "frames_to_solve": 100}, "'iterations_to_solve' 9 exceeds"),
        ({"n_test_starts": 2}, "'n_test_starts'"),
        ({"goal": [0.5, 0.5]}, "'goal'"),
        ({"method": "barc"}, "does not start with the curriculum"),
        (
            {"budget": {"max_iters": 2, "max_frames": 256, "stop_when_solved": True, "ppo_iters": 1, "protocol": True}},
            "'budget'",
        ),
    ],
)
def test_inconsistent_records_are_rejected_with_their_line(tmp_path, quad_run, fields, message):
    _, path = _results(tmp_path, quad_run)
    good = path.read_bytes()
    _rewrite(path, **fields)
    path.write_bytes(good + path.read_bytes())
    with pytest.raises(ResultsError, match=r"PlanarQuad.jsonl:2: .*" + message):
        read_results(path)


def test_duplicate_keys_and_foreign_task_rows_are_rejected(tmp_path, quad_run):
    _, path = _results(tmp_path, quad_run)
    line = path.read_text().strip()
    path.write_text(line[:-1] + ', "seed": 5}\n')
    with pytest.raises(ResultsError, match="duplicate key 'seed'"):
        read_results(path)
    car = tmp_path / "results" / "Car.jsonl"
    car.write_text(line + "\n")
    with pytest.raises(ResultsError, match="Car.jsonl:1: field 'task'"):
        read_results(car)


def test_a_log_edited_to_claim_a_solve_does_not_survive_evaluation(tmp_path, quad_run):
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    rows[0].update(test_success=1.0, solved=True)
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(EvaluationError, match="logged as solving"):
        build_record(run)
    cfg = json.loads((run / "config.json").read_text())
    cfg["run"]["curriculum"] = "barc"  # relabelled: the policy files say otherwise
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(EvaluationError, match="curriculum"):
        build_record(run)


def test_a_forged_solve_in_a_pruned_folder_is_refused(tmp_path, quad_run):
    """The publish flow keeps the final policy only: a row edited to claim a solve earlier cannot be checked
    against its policy, so the record is refused (it used to verify as 'solved in 1 iteration')."""
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    for p in sorted((run / "policies").glob("iter_*.pt"))[:-1]:
        p.unlink()
    (run / "checkpoint.pt").unlink()
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    rows[0].update(test_success=1.0, solved=True)
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(EvaluationError, match="logged as solving, but its policy cannot be re-checked"):
        build_record(run)


def test_log_frames_must_match_the_policy_files(tmp_path, quad_run):
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    rows[-1]["frames"] //= 10
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(EvaluationError, match="was saved after"):
        build_record(run)


def test_a_raised_budget_in_config_does_not_earn_the_protocol_mark(tmp_path, quad_run):
    """A run that stopped at its own small budget, with config.json edited to the protocol's: the record's
    budget flag is re-derived from where the run stopped, so it stays 'below the protocol'."""
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    proto = load_spec_file(REPO / "tasks" / "planar_quad.toml")["protocol"]
    cfg = json.loads((run / "config.json").read_text())
    cfg["run"].update(max_iters=proto["max_outer_iters"], max_frames=proto["max_frames"])
    (run / "config.json").write_text(json.dumps(cfg))
    rec = build_record(run)
    assert rec["budget"]["max_iters"] == proto["max_outer_iters"] and rec["budget"]["protocol"] is False


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda c: c["curriculum"].update(ppo_iters=99), "curriculum.ppo_iters is 99, but the run asked for 1"),
        (lambda c: c["ppo"].update(epochs=7), "ppo.epochs is 7, but the run asked for"),
        (lambda c: c.update(spec_file="car.toml"), "spec_file is 'car.toml', but barc_bench/PlanarQuad-v0 is"),
        (lambda c: c.update(goal=[0.0, 0.5]), "policy goal None differs from the run's goal [0.0, 0.5]"),
        (lambda c: c.update(gamma=0.5), "gamma is 0.5, but the run's discount is"),
    ],
)
def test_resolved_blocks_that_contradict_the_run_are_refused(tmp_path, quad_run, edit, message):
    """config.json's resolved blocks say what ran (budget.ppo_iters is read from them): edited to disagree with
    the run's own settings, the folder is not evaluated, and verify names the key."""
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    cfg = json.loads((run / "config.json").read_text())
    edit(cfg)
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(EvaluationError, match=re.escape(message)):
        build_record(run)


# -- defaults never write outside the project -----------------------------------------------------------------
def test_defaults_write_only_into_the_project_here(tmp_path, quad_run, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = (REPO / "leaderboard" / "results" / "PlanarQuad.jsonl").read_bytes()
    assert main(["evaluate", str(quad_run)]) == 0  # ./results here, never a leaderboard
    assert len(read_results(tmp_path / "results" / "PlanarQuad.jsonl")) == 1
    assert main(["leaderboard", "--results-dir", str(tmp_path)]) == 2  # a page from other results needs --out
    assert (REPO / "leaderboard" / "results" / "PlanarQuad.jsonl").read_bytes() == before
    assert not (tmp_path / "leaderboard").exists()


def test_demo_refuses_a_folder_it_did_not_write(tmp_path):
    (tmp_path / "thesis.tex").write_text("precious")
    assert main(["demo", "--out", str(tmp_path), "--fresh"]) == 2
    assert (tmp_path / "thesis.tex").read_text() == "precious"


# -- run folders -------------------------------------------------------------------------------------------------
def test_a_second_writer_is_refused(tmp_path):
    out = tmp_path / "r"
    first = Run(out, RunConfig(seed=0, **CFG))
    try:
        with pytest.raises(RunLockedError, match="another barc-bench process"):
            Run(out, RunConfig(seed=0, **CFG), resume=True)
        with pytest.raises(ValueError, match="run folders must differ"):
            Population([out, out / "."], [RunConfig(seed=0, **CFG), RunConfig(seed=1, **CFG)])
    finally:
        first.close()
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "barc_bench.cli",
            "sweep",
            "--tasks",
            "PlanarQuad",
            "barc_bench/PlanarQuad-v0",
            "--curricula",
            "none",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "names a task twice" in res.stderr


def test_resume_refuses_changed_settings_and_records_allowed_ones(tmp_path):
    out = tmp_path / "r"
    _train(out, max_iters=1)
    with pytest.raises(ValueError, match=r"other settings: ppo"):
        Run(out, RunConfig(seed=0, **{**CFG, "ppo": {**TINY_PPO, "lr": 1e-3}}), resume=True)
    rows = _train_resume(out, max_iters=2)  # a longer budget is fine, and recorded
    assert [r["iteration"] for r in rows] == [0, 1]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["run"]["max_iters"] == 2 and cfg["changes"] == [{"changed": {"max_iters": [1, 2]}}]
    run = Run(
        out,
        RunConfig(seed=0, **{**CFG, "max_iters": 3, "ppo": {**TINY_PPO, "lr": 1e-3}}),
        resume=True,
        allow_changes=True,
    )
    run.close()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["run"]["ppo"]["lr"] == 1e-3 and "ppo" in cfg["changes"][-1]["changed"]


def _train_resume(out, **kw):
    run = Run(out, RunConfig(seed=0, **{**CFG, **kw}), resume=True)
    try:
        return run.run(progress=False, verbose=False)
    finally:
        run.close()


def test_a_checkpoint_from_another_run_is_refused(tmp_path):
    a, b = population_dirs(tmp_path, [0, 1])
    pop = Population([a, b], [RunConfig(seed=s, **{**CFG, "max_iters": 1}) for s in (0, 1)])
    pop.run(progress=False, verbose=False)
    pop.close()
    shutil.copy(a / "checkpoint.pt", b / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="seed=0"):
        Run(b, RunConfig(seed=1, **CFG), resume=True)


def test_a_torn_log_line_is_repaired_and_temporaries_cleaned(tmp_path):
    out = tmp_path / "r"
    expected = _train(out, max_iters=2)
    with open(out / "log.jsonl", "a") as f:
        f.write('{"iteration": 2, "frames": 3')  # a write killed half-way
    (out / ".checkpoint.pt.barc-bench-abc123.tmp").write_bytes(b"partial")  # an atomic write killed half-way
    (out / ".notes.tmp").write_text("the user's own")
    rows = _train_resume(out, max_iters=2)
    assert [r["iteration"] for r in rows] == [0, 1] and len(rows) == len(expected)
    assert [p.name for p in out.glob(".*.tmp")] == [".notes.tmp"]  # only barc-bench's temporaries go
    lines = (out / "log.jsonl").read_text().splitlines()
    (out / "log.jsonl").write_text(lines[0][:20] + "\n" + lines[1] + "\n")  # damage that is not a torn append
    with pytest.raises(ValueError, match=r"log.jsonl:1: damaged log row"):
        Run(out, RunConfig(seed=0, **CFG), resume=True)
    # a whole row that parses but breaks the schema (a NaN score) stops the resume before it trains anything
    bad = json.loads(lines[0])
    bad["test_success"] = float("nan")
    (out / "log.jsonl").write_text(json.dumps(bad) + "\n" + lines[1] + "\n")
    before = sorted(p.name for p in out.rglob("*"))
    with pytest.raises(ValueError, match=r"log.jsonl:1: damaged log row \(TypeError: field 'test_success' is nan"):
        Run(out, RunConfig(seed=0, **{**CFG, "max_iters": 3}), resume=True)
    assert sorted(p.name for p in out.rglob("*")) == before
    (out / "log.jsonl").write_text(lines[0] + "\n" + json.dumps({**json.loads(lines[1]), "frames": "x"}) + "\n")
    with pytest.raises(EvaluationError, match=r"log.jsonl:2: malformed log row"):
        read_log(out, live=True)  # the last line parses: damage, not a torn append


def test_a_refused_resume_leaves_no_lock_file_it_made(tmp_path):
    out = tmp_path / "r"
    _train(out, max_iters=1)
    (out / ".lock").unlink()
    before = sorted(p.name for p in out.rglob("*"))
    with pytest.raises(ValueError, match="run has curriculum='none', not 'random'"):
        Run(out, RunConfig(seed=0, **{**CFG, "curriculum": "random"}), resume=True)
    assert sorted(p.name for p in out.rglob("*")) == before  # no .lock left behind
    (out / ".lock").write_text("")  # a lock file that was there stays
    with pytest.raises(ValueError, match="run has curriculum='none', not 'random'"):
        Run(out, RunConfig(seed=0, **{**CFG, "curriculum": "random"}), resume=True)
    assert (out / ".lock").is_file()


def test_the_log_reader_names_damage_and_leaves_out_only_a_live_torn_line(tmp_path):
    (tmp_path / "log.jsonl").write_text("")
    with pytest.raises(EvaluationError, match="empty log"):
        read_log(tmp_path)
    assert read_log(tmp_path, missing_ok=True) == [] and read_log(tmp_path / "absent", missing_ok=True) == []
    with pytest.raises(EvaluationError, match="no log.jsonl"):
        read_log(tmp_path / "absent")
    row = log_row(frames=10, wall_time=1.0)
    (tmp_path / "log.jsonl").write_text(json.dumps(row) + '\n{"iteration": 1, "fra')  # a run writing now
    assert read_log(tmp_path, live=True) == [row]
    with pytest.raises(EvaluationError, match=r"log.jsonl:2: malformed log row"):
        read_log(tmp_path)
    (tmp_path / "log.jsonl").write_text('{"iteration": 0}\n' + json.dumps(row) + "\n")  # damage, not a torn append
    with pytest.raises(EvaluationError, match=r"log.jsonl:1: malformed log row \(KeyError"):
        read_log(tmp_path, live=True)
    (tmp_path / "log.jsonl").write_bytes(b"\x80\x04\x95binary")  # e.g. a checkpoint copied over the log
    with pytest.raises(EvaluationError, match=r"log.jsonl: not a text log \(byte 0 is not UTF-8\)"):
        read_log(tmp_path, live=True)


# -- command-line errors are one line, never a traceback ----------------------------------------------------------
@pytest.mark.parametrize(
    "extra, message",
    [
        (["--threads", "-1"], "threads must be a positive integer"),
        (["--ppo", '{"num_envs": 0}'], "num_envs must be a positive integer"),
        (["--ppo", '{"learning_rate": 1}'], "unknown PPO config keys"),
        (["--curriculum-config", '{"ppo_iters": "many"}'], "'ppo_iters' must be"),
        (["--max-iters", "-5"], "max_iters must be a positive integer"),
        (["--max-frames", "-5"], "max_frames must be a positive integer"),
        (["--seeds", "4-0"], "seeds must be a non-empty range"),
        (["--seeds", "0-1000000000"], "at most 256 seeds"),
    ],
)
def test_bad_training_arguments(tmp_path, extra, message, capsys):
    with pytest.raises(SystemExit) if extra[0] == "--seeds" else _nothing():
        code = main(["train", "--task", "PlanarQuad", "--curriculum", "none", "--out", str(tmp_path / "r"), *extra])
        assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_out_must_be_a_folder_of_our_own(tmp_path, capsys):
    file = tmp_path / "file"
    file.write_text("x")
    assert main(["train", "--task", "PlanarQuad", "--curriculum", "none", "--out", str(file)]) == 2
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["train", "--task", "PlanarQuad", "--curriculum", "none", "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and "not a barc-bench run" in err
    # the refused call leaves the folder as it found it: not even its lock file
    assert (other / "notes.txt").read_text() == "mine" and sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_corrupt_config_is_named(tmp_path, capsys):
    out = tmp_path / "r"
    _train(out, max_iters=1)
    (out / "config.json").write_text("{not json")
    assert main(["train", "--task", "PlanarQuad", "--curriculum", "none", "--out", str(out), "--resume"]) == 2
    assert "config.json: malformed run config" in capsys.readouterr().err


# -- env API -----------------------------------------------------------------------------------------------------
def test_env_rejects_wrong_shapes_and_non_real_actions():
    env = barc_bench.make("barc_bench/Car-v0")
    env.reset(seed=0)
    for bad in (np.zeros((1, 2)), np.zeros(3), np.array([1 + 2j, 0]), np.array(["1", "0"])):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    env.close()


def test_stepping_after_termination_raises_until_reset():
    env = barc_bench.make("barc_bench/PlanarQuad-v0")
    spec = env.unwrapped.spec_data
    x0, x1, y0, y1 = spec["arena"]["walls"]
    r = spec["arena"]["body_radius"]
    env.reset(seed=0, options={"state": [x0 + r + 0.01, -1.0, 2.5, 0.0, 0.0, 0.0]})  # flying into the wall
    terminated = False
    for _ in range(5):
        _, _, terminated, _, info = env.step(np.zeros(2))
        if terminated:
            break
    assert terminated and info["is_failure"]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    env.step(np.zeros(2))
    env.close()


# -- strict specs ------------------------------------------------------------------------------------------------
def _variant(tmp_path, body, name="bad.toml"):
    for f in (REPO / "tasks").glob("*.toml"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / name).write_text(f'extends = "car.toml"\n[task]\nname = "Bad"\n{body}\n')
    return tmp_path / name


@pytest.mark.parametrize(
    "body, message",
    [
        ("[dynamics]\nacel_limit = 3.0", "unknown key 'dynamics.acel_limit'"),
        ("[dynamcs]\naccel_limit = 3.0", r"unknown table \[dynamcs\]"),
        ("[dynamics]\nwheelbase = -0.25", "'dynamics.wheelbase' must be positive"),
        ("[dynamics]\nchassis_mass = 0.0", "'dynamics.chassis_mass' must be positive"),
        ('[disturbance]\nkind = "control_noise"\nmean = 0.0\nstd = -1.0', "'disturbance.std' must be non-negative"),
        ("[test_starts]\ncount = 0", "'test_starts.count' must be positive"),
        ("[goal]\nv_range = [0.1]", "'goal.v_range' must be a list of 2"),
        ("[time]\nphysics_dt = 1e-12", "'time.physics_dt' = 1e-12 gives more than"),
        ("[protocol]\nseeds = [0, 1.5, 2, 3, 4]", "'protocol.seeds' must be distinct non-negative integers"),
        ("[protocol]\nmax_frames = -1", "'protocol.max_frames' must be positive"),
        (
            '[disturbance]\nkind = "oversteer"\nkappa_rate_scale = 1.5\nstd = 1.0',
            "'disturbance.std' does not belong to disturbance kind 'oversteer'",
        ),
    ],
)
def test_spec_typos_and_bad_values_fail_in_the_loader(tmp_path, body, message):
    with pytest.raises(SpecError, match="bad.toml: .*" + message):
        load_spec_file(_variant(tmp_path, body))


def test_spec_quad_geometry_and_extends_outside_the_folder(tmp_path):
    for f in (REPO / "tasks").glob("*.toml"):
        shutil.copy(f, tmp_path / f.name)
    head = 'extends = "planar_quad.toml"\n[task]\n'
    (tmp_path / "q.toml").write_text(head + 'name = "Q"\n[goal]\nregion = [4, 6, 4, 5]\n')
    with pytest.raises(SpecError, match="'goal.region'.*inside the walls"):
        load_spec_file(tmp_path / "q.toml")
    (tmp_path / "o.toml").write_text(head + 'name = "O"\n[arena]\nobstacles = [[1, 1]]\n')
    with pytest.raises(SpecError, match=r"'arena.obstacles\[0\]' must be a list of 3"):
        load_spec_file(tmp_path / "o.toml")
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "x.toml").write_text('extends = "../car.toml"\n[task]\nname = "X"\n')
    with pytest.raises(SpecError, match="same folder"):
        load_spec_file(sub / "x.toml")


# -- nothing a user made is deleted or rewritten ---------------------------------------
def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _published(tmp_path) -> Path:
    """A copy of a committed published run folder: config, log and final policy, no checkpoint."""
    src = REPO / "leaderboard" / "runs" / "reproduce" / "PlanarQuad" / "none" / "seed0"
    dst = tmp_path / "P"
    shutil.copytree(src, dst)
    assert not (dst / "checkpoint.pt").exists() and len(read_log(dst)) > 1
    return dst


def _same_files(before: dict[str, bytes], after: dict[str, bytes]) -> bool:
    """Every file that was there is there, byte for byte; at most the (empty) run-folder lock was added."""
    return {k: v for k, v in after.items() if k != ".lock"} == before and after.get(".lock", b"") == b""


def test_resume_into_a_published_folder_is_refused_and_changes_nothing(tmp_path, capsys):
    out = _published(tmp_path)
    before = _snapshot(out)
    args = ["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--seed", "0"]
    assert main([*args, "--out", str(out), "--resume", "--max-iters", "1"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint.pt" in err and "log row" in err and "policy file" in err
    assert _same_files(before, _snapshot(out))


def test_a_sweep_over_published_folders_changes_nothing(tmp_path, capsys):
    seed = tmp_path / "tree" / "PlanarQuad" / "none" / "seed0"
    seed.parent.mkdir(parents=True)
    shutil.move(_published(tmp_path), seed)
    before = _snapshot(seed)
    sweep = ["sweep", "--tasks", "barc_bench/PlanarQuad-v0", "--curricula", "none", "--seeds", "0"]
    assert main([*sweep, "--out", str(tmp_path / "tree"), "--max-iters", "1", "--threads", "1"]) != 0
    assert _same_files(before, _snapshot(seed))


def test_plain_train_refuses_a_half_run(tmp_path, capsys):
    out = _published(tmp_path)
    (out / "log.jsonl").unlink()  # config.json and policies/ only
    before = _snapshot(out)
    args = ["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--seed", "0", "--out", str(out)]
    assert main([*args, "--max-iters", "1"]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "config.json" in err and "policies/" in err
    assert _same_files(before, _snapshot(out))
    assert main([*args, "--max-iters", "1", "--resume"]) == 2  # and a resume cannot overwrite its policies either
    assert "no checkpoint.pt" in capsys.readouterr().err and _same_files(before, _snapshot(out))


def test_demo_fresh_never_deletes_a_running_demo(tmp_path, capsys):
    out = tmp_path / "d"
    out.mkdir()
    (out / ".barc-bench-demo").write_text("a demo folder\n")
    (out / "run" / "seed0").mkdir(parents=True)
    (out / "run" / "seed0" / "config.json").write_text("{}")
    with _holding(out / ".demo.lock"):  # the running demo: it holds the demo folder's lock
        before = _snapshot(out)
        demo = ["demo", "--out", str(out), "--task", "barc_bench/PlanarQuad-v0", "--max-iters", "1", "--seeds", "0"]
        assert main([*demo, "--fresh"]) == 2
        assert "another barc-bench demo is running" in capsys.readouterr().err
        assert _snapshot(out) == before


@contextlib.contextmanager
def _holding(lock: Path):
    """Another process holding the flock of ``lock`` for the block."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)",
            str(lock),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield
    finally:
        holder.kill()
        holder.wait()


def test_demo_fresh_never_deletes_a_run_folder_a_trainer_holds(tmp_path, capsys):
    """A ``train --resume`` into a run folder of the demo holds that folder's lock: ``demo --fresh`` then
    deletes nothing at all (not even the other files), and says which folder is busy."""
    out = tmp_path / "d"
    (out / "run" / "seed0").mkdir(parents=True)
    (out / ".barc-bench-demo").write_text("a demo folder\n")
    (out / "run" / "seed0" / "config.json").write_text("{}")
    (out / "curve.png").write_bytes(b"png")
    with _holding(out / "run" / "seed0" / ".lock"):  # the trainer: it holds the run folder's lock
        before = _snapshot(out)
        demo = ["demo", "--out", str(out), "--task", "barc_bench/PlanarQuad-v0", "--max-iters", "1", "--seeds", "0"]
        assert main([*demo, "--fresh"]) == 2
        err = capsys.readouterr().err
        assert "training in this run folder; --fresh deleted nothing" in err and "run/seed0" in err
        after = _snapshot(out)
        after.pop(".demo.lock")  # the demo's own lock, taken before anything else
        assert after == before


def test_demo_refuses_a_symlinked_out(tmp_path, capsys):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    assert main(["demo", "--out", str(tmp_path / "link"), "--fresh", "--max-iters", "1"]) == 2
    assert "symbolic link" in capsys.readouterr().err


# -- verify --retrain: training claims re-derived from the seed's own training ---------------------------------
def _publish_and_record(tmp_path, src, name):
    from barc_bench.benchmark.publish import publish_run

    dst = tmp_path / "pub" / name
    publish_run(src, dst)
    evaluate_run(dst, results_dir=tmp_path / name / "results")
    return dst, tmp_path / name / "results"


def _edit_policy(path, **fields):
    from barc_bench.experiment import checkpoint

    payload = checkpoint.load(path, "policy", required=("agent",))
    payload.update(fields)
    checkpoint.save(path, payload, kind="policy")


def test_verify_retrain_passes_an_honest_run(tmp_path, quad_run):
    _, results = _publish_and_record(tmp_path, quad_run, "honest")
    lines = []
    assert verify([results], root=tmp_path, out=lines.append, retrain=1) == 0, lines


def test_verify_retrain_catches_a_relabelled_policy(tmp_path, quad_run):
    """The issue's case 6: one seed's policies relabelled as another seed's verify as a record, but the first
    iteration does not follow from the claimed seed's training."""
    dst, results = _publish_and_record(tmp_path, quad_run, "relabelled")
    for p in (dst / "policies").glob("iter_*.pt"):
        _edit_policy(p, seed=3)
    cfg = json.loads((dst / "config.json").read_text())
    cfg["run"]["seed"] = 3
    (dst / "config.json").write_text(json.dumps(cfg))
    (results / "PlanarQuad.jsonl").unlink()
    evaluate_run(dst, results_dir=results)
    assert verify([results], root=tmp_path, out=[].append) == 0  # the record alone verifies
    lines = []
    assert verify([results], root=tmp_path, out=lines.append, retrain=1) == 1
    assert "retrain: " in lines[-1] and "weights differ" in lines[-1], lines


def test_verify_retrain_catches_a_transplanted_policy(tmp_path, quad_run):
    """The issue's case 7: a trained policy saved as iteration 0 of a fresh one-iteration run."""
    fresh = tmp_path / "fresh"
    _train(fresh, max_iters=1)
    (fresh / "checkpoint.pt").unlink()
    donor = sorted((quad_run / "policies").glob("iter_*.pt"))[-1]
    shutil.copy(donor, fresh / "policies" / "iter_0000.pt")
    _edit_policy(fresh / "policies" / "iter_0000.pt", iteration=0, frames=read_log(fresh)[0]["frames"])
    _, results = _publish_and_record(tmp_path, fresh, "transplanted")
    assert verify([results], root=tmp_path, out=[].append) == 0
    lines = []
    assert verify([results], root=tmp_path, out=lines.append, retrain=1) == 1
    assert "weights differ" in lines[-1], lines


def test_publish_copies_the_policies_records_need_and_never_overwrites(tmp_path, quad_run, capsys):
    dst = tmp_path / "pub"
    assert main(["publish", str(quad_run), str(dst)]) == 0
    have = sorted(p.name for p in (dst / "policies").iterdir())
    assert have == ["iter_0000.pt", "iter_0001.pt"] and not (dst / "checkpoint.pt").exists()
    assert read_log(dst) == read_log(quad_run)
    before = _snapshot(dst)
    assert main(["publish", str(quad_run), str(dst)]) == 2
    assert "never overwrites" in capsys.readouterr().err and _snapshot(dst) == before


# -- bad input gets one line naming the problem ---------------------------------------------
def test_bad_command_lines_fail_with_one_line(tmp_path, quad_run, capsys):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    train = ["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--out", str(tmp_path / "t")]
    cases = [
        (
            ["leaderboard", "--results-dir", str(REPO / "leaderboard" / "results"), "--out", str(tmp_path / "a_dir")],
            "is a folder",
        ),
        (
            ["leaderboard", "--results-dir", str(tmp_path / "nowhere"), "--out", str(tmp_path / "p.md")],
            "no such results folder",
        ),
        (["evaluate", str(quad_run), "--results-dir", str(tmp_path / "a_file")], "is a file"),
        (["video", str(quad_run), "--out", str(tmp_path / "v.mp4"), "--width", "0"], "at least 2 pixels"),
        (["video", str(quad_run), "--out", str(tmp_path / "a_dir")], "is a folder"),
        (
            ["video", str(quad_run), "--out", str(tmp_path / "v.mp4"), "--max-steps", "-1"],
            "max_steps must be at least 1",
        ),
        ([*train, "--max-iters", "0"], "max_iters must be a positive integer"),
        ([*train, "--max-frames", "0"], "max_frames must be a positive integer"),
        ([*train, "--seed", str(10**20)], "seed must be below 2**31"),
        ([*train, "--ppo", '{"epochs": 1000000000}'], "PPO epochs = 1000000000 exceeds 1,000"),
        ([*train, "--ppo", '{"hidden": [100000]}'], "PPO hidden must be at most 16 layers"),
        (["verify", "--retrain", "0"], "--retrain takes a number of iterations >= 1"),
        (["verify", "--per-row", "0"], "--per-row takes a number of records >= 1"),
        (["verify", "--per-row", "1", "--update"], "does not go with --update"),
        (["verify", "--rows", "2"], "--rows takes a number of rows >= 1 and goes with --per-row"),
        (["verify", "--per-row", "1", "--rows", "0"], "--rows takes a number of rows >= 1"),
        (
            ["sweep", "--tasks", "barc_bench/PlanarQuad-v0", "--curricula", "none", "--workers", "0"],
            "--workers must be at least 1",
        ),
        (
            ["sweep", "--tasks", "barc_bench/PlanarQuad-v0", "--curricula", "none", "--retries", "-1"],
            "--retries must be 0 or more",
        ),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, (argv, err)
    assert not (tmp_path / "t").exists() and not (tmp_path / "p.md").exists() and not (tmp_path / "v.mp4").exists()
    assert list((tmp_path / "a_dir").iterdir()) == [] and (tmp_path / "a_file").read_text() == "x"


@pytest.mark.parametrize("value", ['"1.0"', "NaN", "1.5"])
def test_a_log_with_a_bad_test_success_is_named(tmp_path, quad_run, value):
    run = tmp_path / "run"
    shutil.copytree(quad_run, run)
    lines = (run / "log.jsonl").read_text().splitlines()
    row = json.loads(lines[0])
    row["test_success"] = "__X__"
    lines[0] = json.dumps(row).replace('"__X__"', value)
    (run / "log.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(EvaluationError, match=r"log.jsonl:1: malformed log row .*test_success"):
        build_record(run)


def test_complex_states_and_batched_single_actions_are_refused():
    import gymnasium as gym

    from barc_bench.envs import suite

    env = gym.make("barc_bench/Car-v0")
    with pytest.raises(ValueError, match="real numbers"):
        env.reset(options={"state": np.array([0.5 + 1j, 0.0, 0.0, 0.0, 0.0])})
    env.close()
    dm = suite.load("car", "nominal")
    dm.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        dm.step(np.zeros((1, 2)))


# -- any one outer iteration retrained from the kept state before it ------------------------------------------------
def test_each_iteration_retrains_alone_and_a_splice_fails_where_it_went_in(tmp_path):
    """A run keeps each outer iteration's end state (states/iter_NNNN.pt), so iteration k retrains from the
    state of k - 1 and must give the same row, policy and end state. A solved policy (here: another seed's
    iteration) spliced in at iteration 2 fails there, while iterations 1 and 3 of the same run still pass."""
    from barc_bench.benchmark.retrain import iteration_problems, sample_iterations, state_path

    run, other = tmp_path / "run", tmp_path / "other"
    _train(run, max_iters=3)
    _train(other, seed=1, max_iters=3)
    assert [iteration_problems(run, k) for k in range(3)] == [[], [], []]
    _, results = _results(tmp_path, run)
    assert verify([results], tmp_path, out=lambda s: None, retrain_sample=3, sample_seed=0) == 0
    shutil.copyfile(other / "policies" / "iter_0001.pt", run / "policies" / "iter_0001.pt")
    shutil.copyfile(state_path(other, 1), state_path(run, 1))
    lines = []
    assert verify([results], tmp_path, out=lines.append) == 0  # the final policy and its score are untouched
    assert verify([results], tmp_path, out=lines.append, retrain_sample=3, sample_seed=0) == 1
    assert "iteration 2:" in lines[-1] and lines[-1].startswith("FAIL")
    found = [iteration_problems(run, k) for k in range(3)]
    assert found[0] == [] and found[1] and any("iter_0001.pt" in p for p in found[1])
    assert found[2] and "does not resume this run" in found[2][0]  # iteration 3 starts from another seed's state
    assert iteration_problems(run, 5)[0].endswith("no outer iteration 6 (the log has 3)")
    (state_path(run, 0)).unlink()
    assert "no kept state iter_0000.pt" in iteration_problems(run, 1)[0]
    assert sample_iterations(3, 5, seed=0) == [0, 1, 2] and len(sample_iterations(30, 4, seed=7)) == 4


def test_outside_agents_declarations_names_and_actions_are_checked(tmp_path):
    """A method name that is a built-in curriculum in other letters, CPU-hours or frames beyond any real run,
    and actions that are strings or complex numbers: each refused with its reason."""
    import numpy as np

    from barc_bench.benchmark.agents import build_agent_record, evaluate_agent
    from barc_bench.benchmark.record import is_agent_method

    assert not is_agent_method("BARC") and not is_agent_method("None") and is_agent_method("my-ppo")
    policy = tmp_path / "p.npz"
    rng = np.random.default_rng(0)
    np.savez(
        policy,
        format=np.array("barc-bench-mlp-v1"),
        activations=np.array(["identity"]),
        weight_0=rng.normal(size=(2, 15)),
        bias_0=np.zeros(2),
    )
    quad = "barc_bench/PlanarQuad-v0"
    with pytest.raises(ValueError, match="CPU-hours must be in"):
        build_agent_record(policy, quad, 0, "mine", "https://example.org/x", frames=10, cpu_hours=1e300)
    with pytest.raises(ValueError, match="frames must be an integer in"):
        build_agent_record(policy, quad, 0, "mine", "https://example.org/x", frames=10**15)
    for bad in (lambda o: np.full((len(o), 2), "1.0"), lambda o: np.ones((len(o), 2)) * (1 + 1j)):
        with pytest.raises(ValueError, match="they must be real numbers"):
            evaluate_agent(bad, quad, 0)


def test_a_disturbance_beyond_any_real_noise_is_refused_at_load(tmp_path):
    """A disturbance mean of 1e300 would load and then blow the simulation up: the spec is refused instead."""
    (tmp_path / "car.toml").write_text((REPO / "tasks" / "car.toml").read_text())
    (tmp_path / "huge.toml").write_text(
        'extends = "car.toml"\n[task]\nname = "Huge"\n[disturbance]\nkind = "control_noise"\nmean = 1e300\nstd = 0.1\n'
    )
    with pytest.raises(SpecError, match="'disturbance.mean' = 1e\\+300 exceeds 100"):
        load_spec_file(tmp_path / "huge.toml")


def test_a_kind_refuses_a_disturbance_it_does_not_have(tmp_path):
    """The quad has no drive speed to shift and no curvature command to scale: a quad spec with the car's
    velocity noise or oversteer is refused at load, in one line (it used to crash on its first step)."""
    (tmp_path / "planar_quad.toml").write_text((REPO / "tasks" / "planar_quad.toml").read_text())
    for dist in ('kind = "velocity_noise"\nmean = 0.0\nstd = 1.0', 'kind = "oversteer"\nkappa_rate_scale = 1.5'):
        (tmp_path / "q.toml").write_text(f'extends = "planar_quad.toml"\n[task]\nname = "Q"\n[disturbance]\n{dist}\n')
        with pytest.raises(SpecError, match="which the planar_quad kind does not support") as err:
            load_spec_file(tmp_path / "q.toml")
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("backend", ["bogus", "osmesa"])
def test_an_unusable_rendering_backend_is_one_line(tmp_path, backend):
    """``MUJOCO_GL`` naming no backend (mujoco refuses it on import) or one whose library is missing (OSMesa
    here): one line naming the variable and the headless default, no traceback, no video file."""
    import os
    import subprocess
    import sys

    out = tmp_path / "v.mp4"
    cmd = [sys.executable, "-m", "barc_bench.cli", "video", "--published", "Car", "barc", "1", "--out", str(out)]
    res = subprocess.run(cmd, env={**os.environ, "MUJOCO_GL": backend}, capture_output=True, text=True, cwd=REPO)
    err = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(err) == 1 and "Traceback" not in res.stderr, res.stderr
    assert "MUJOCO_GL" in err[0] and "MUJOCO_GL=egl" in err[0] and not out.exists(), err
