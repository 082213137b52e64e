"""``bench/`` and ``studies/`` run in CI: every bench script at a tiny size, and every study's
training command parsed by the CLI into a valid run config, so that a renamed option or internal breaks a
test instead of rotting unseen. The numbers they print are not checked (timings are never asserted)."""

import json
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from barc_bench.cli import build_parser
from barc_bench.experiment.runner import RunConfig

REPO = Path(__file__).resolve().parents[1]
CAR = "barc_bench/Car-v0"
QUAD = "barc_bench/PlanarQuad-v0"
BENCH = runpy.run_path(str(REPO / "bench" / "all.py"))["RUNS"]  # name -> (script, full args, tiny args)


def test_every_bench_script_is_smoke_tested():
    scripts = {script for script, _, _ in BENCH.values()}
    assert sorted(scripts) == sorted(
        p.name for p in (REPO / "bench").glob("*.py") if p.name not in ("all.py", "_summary.py")
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BENCH))
def test_bench_script_runs_tiny_and_reports_its_figures(name):
    script, _, tiny = BENCH[name]
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / script), *tiny],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("bench-summary: ")]
    assert lines, "a bench script ends with its bench-summary lines (bench/_summary.py), which make bench collects"
    assert all(json.loads(ln.split(": ", 1)[1])["script"] for ln in lines)


def test_make_bench_tables_the_summaries():
    module = runpy.run_path(str(REPO / "bench" / "all.py"))
    line = {"script": "x", "figure": "a / b", "value": 2.345, "unit": "x", "target": ">= 2"}
    assert module["table"]([line]).splitlines()[-1] == "| x | a / b | 2.35x | >= 2 |"
    out = "noise\nbench-summary: " + json.dumps(line) + "\n"
    assert runpy.run_path(str(REPO / "bench" / "_summary.py"))["parse"](out) == [line]


def _study_commands(study: str) -> list[list[str]]:
    """The training command of every experiment of a study (its ``EXPERIMENTS`` and ``command``, or its
    ``JOBS``)."""
    module = runpy.run_path(str(REPO / "studies" / study))
    root = Path("/tmp/barc-bench-study")
    if "JOBS" in module:
        out = [job.command(root) for job in module["JOBS"].values()]
    else:
        names = [*module["EXPERIMENTS"], *module.get("ABLATIONS", {})]
        out = [module["command"](name, root) for name in names]
    assert out, f"{study} lists no experiment"
    return out


@pytest.mark.parametrize("study", ["car/experiments.py", "released/experiments.py", "reference/experiments.py"])
def test_study_commands_parse_into_valid_run_configs(study):
    for cmd in _study_commands(study):
        i = cmd.index("train")
        args = build_parser().parse_args(cmd[i:])
        seeds = args.seeds or [args.seed or 0]
        for seed in seeds:
            RunConfig(
                task=args.task,
                curriculum=args.curriculum,
                seed=seed,
                ppo=args.ppo,
                curriculum_config=args.curriculum_config,
                threads=args.threads,
            ).resolved()


def test_the_car_study_measures_a_collapse_against_the_published_grid():
    """The guards' table reads the largest fall below a seed's best; the reference row is the published paper
    grid, whose seed 3 fell from 0.87 to 0.00 (the collapse the guards are tested against)."""
    study = runpy.run_path(str(REPO / "studies" / "car" / "experiments.py"))
    fall = study["largest_fall"]
    assert fall([0.1, 0.87, 0.5, 0.0, 0.3]) == 0.87
    assert fall([0.1, 0.2, 0.2, 0.9]) == 0.0
    assert fall([0.5, 0.4, 0.8, 0.7]) == pytest.approx(0.1)
    ((folder, _),) = study["REFERENCE"].values()
    logs = study["read_logs"](folder)
    assert sorted(logs) == [0, 1, 2, 3, 4]
    assert fall([r["test_success"] for r in logs[3]]) >= 0.85


@pytest.mark.slow
def test_the_behaviour_check_passes_twice_the_same_code_and_fails_an_edited_row(tmp_path):
    script = [sys.executable, str(REPO / "studies" / "behaviour.py")]
    for name in ("a", "b"):
        res = subprocess.run(
            [*script, "record", "--out", str(tmp_path / name), "--only", "car_none"],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert res.returncode == 0, res.stderr[-3000:]
    res = subprocess.run([*script, "compare", str(tmp_path / "a"), str(tmp_path / "b")], capture_output=True, text=True)
    assert res.returncode == 0 and "identical behaviour" in res.stdout, res.stdout + res.stderr
    log = tmp_path / "b" / "car_none" / "log.jsonl"
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    rows[2]["train_episodes"] += 1  # a valid row (the reader refuses a malformed one) that differs
    log.write_text("".join(json.dumps(r) + "\n" for r in rows))
    res = subprocess.run([*script, "compare", str(tmp_path / "a"), str(tmp_path / "b")], capture_output=True, text=True)
    assert res.returncode == 1 and "car_none: log rows differ" in res.stdout, res.stdout + res.stderr


def test_the_released_publish_refuses_ablations_and_unfinished_runs(tmp_path):
    """``experiments.py publish`` puts only finished profile runs on the board: an ablation or a seed still
    training is refused with its reason, and nothing is written."""
    script = [sys.executable, str(REPO / "studies" / "released" / "experiments.py"), "publish", "--root", str(tmp_path)]
    res = subprocess.run([*script, "--only", "ablate_sampler"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "ablate_sampler is an ablation" in res.stderr, res.stderr[-2000:]
    res = subprocess.run([*script, "--only", "quad_released"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9] have not finished" in res.stderr, res.stderr
    assert not any(tmp_path.iterdir())


def test_progress_carries_unfinished_runs_and_drops_finished_ones(tmp_path):
    """``studies/progress.py``: ``save`` copies an unfinished seed's resume files (not its other policies or
    per-iteration states) and keeps of a finished seed what publishing keeps, or nothing once the board holds it;
    ``restore`` puts them back and never over a run that has come further."""
    from log_rows import log_row

    progress = runpy.run_path(str(REPO / "studies" / "progress.py"))
    root, into = tmp_path / "runs", tmp_path / "progress"

    def run(seed: int, iterations: int) -> Path:
        d = root / "Task" / "method" / f"seed{seed}"
        (d / "policies").mkdir(parents=True, exist_ok=True)
        (d / "states").mkdir(exist_ok=True)
        config = {"task": "barc_bench/Car-v0", "curriculum": "none", "seed": seed, "max_iters": 3, "max_frames": 10**6}
        (d / "config.json").write_text(json.dumps({"run": config}))
        rows = [log_row(iteration=i, frames=100 * (i + 1)) for i in range(iterations)]
        (d / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        names = ["checkpoint.pt", "states/iter_0000.pt", *(f"policies/iter_{i:04d}.pt" for i in range(iterations))]
        for name in names:
            (d / name).write_bytes(f"{name} {iterations}".encode())
        return d

    run(0, 2), run(1, 3)  # seed 1 has spent its 3 outer iterations
    progress["save"](root, into)
    saved = into / "Task" / "method" / "seed0"
    assert sorted(str(p.relative_to(saved)) for p in saved.rglob("*") if p.is_file()) == sorted(progress["FILES"])
    done = into / "Task" / "method" / "seed1"  # finished: what publishing keeps (no checkpoint, no states)
    assert (done / "log.jsonl").is_file() and not (done / "checkpoint.pt").exists() and not (done / "states").exists()
    shutil.rmtree(done)
    shutil.rmtree(root)
    progress["restore"](root, into)
    assert (root / "Task" / "method" / "seed0" / "checkpoint.pt").read_bytes() == b"checkpoint.pt 2"
    run(0, 3)  # the run went on after the save: a restore leaves it alone, a save drops its finished copy
    assert "left as it is" in progress["restore"](root, into)[0]
    assert (root / "Task" / "method" / "seed0" / "checkpoint.pt").read_bytes() == b"checkpoint.pt 3"
    progress["save"](root, into)
    assert not (saved / "checkpoint.pt").exists() and (saved / "log.jsonl").is_file()  # finished now
    board = tmp_path / "board"  # published with this log: the board holds it, progress drops it
    progress["publish_run"](root / "Task" / "method" / "seed0", board / "Task" / "method" / "seed0")
    run(1, 2)  # seed 1's board copy (below) has a shorter log than the root's: it stays in progress
    progress["publish_run"](root / "Task" / "method" / "seed1", board / "Task" / "method" / "seed1")
    run(1, 3)
    lines = progress["save"](root, into, board)
    assert "Task/method/seed0: finished and on the board, dropped" in lines and not saved.exists(), lines
    assert (into / "Task" / "method" / "seed1" / "log.jsonl").is_file()


def test_the_reference_status_counts_solved_unsolved_and_open_seeds(tmp_path):
    """``studies/reference/experiments.py status``: a line per seed, then per started job the seeds that
    solved, finished unsolved and are still open."""
    study = runpy.run_path(str(REPO / "studies" / "reference" / "experiments.py"))
    job = study["JOBS"]["car_reference"]
    solved = REPO / "leaderboard" / "runs" / "reproduce" / "Car" / "barc" / "seed1"  # a finished run that solved
    shutil.copytree(solved, job.run_dir(tmp_path, 1))
    lines = study["status"](tmp_path)
    assert any(line.startswith("car_reference seed 1:") and line.endswith("(finished)") for line in lines)
    others = [s for s in job.seed_list() if s != 1]
    assert f"car_reference: 15 seeds, solved [1], finished unsolved [], open {others}" in lines
    assert not any(line.startswith("car_released:") for line in lines)  # a job with no seed started
