"""``bench/`` and ``studies/`` run in CI (issue 25): every bench script at a tiny size, and every study's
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
    """The training command of every experiment of a study (its ``EXPERIMENTS`` and ``command``)."""
    module = runpy.run_path(str(REPO / "studies" / study))
    names = [*module["EXPERIMENTS"], *module.get("ABLATIONS", {})]
    out = [module["command"](name, Path("/tmp/barc-bench-study")) for name in names]
    assert out, f"{study} lists no experiment"
    return out


@pytest.mark.parametrize("study", ["car/experiments.py", "released/experiments.py"])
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


def _seed_counts(root: Path) -> tuple[dict[str, list[str]], str]:
    """``studies/released/seeds.py --root root``: its per-experiment rows (name -> the row's other fields), and
    its output."""
    script = REPO / "studies" / "released" / "seeds.py"
    res = subprocess.run(
        [sys.executable, str(script), "--root", str(root)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr[-2000:]
    rows = {line.split()[0]: line.split()[1:] for line in res.stdout.splitlines() if line.startswith("  ")}
    return rows, res.stdout


def test_the_seed_count_study_reads_the_committed_runs(tmp_path):
    """``studies/released/seeds.py`` over the committed runs: the profile's 4 of 5 with its Clopper-Pearson
    interval, and the finished env ablation's 0 of 5 with its Fisher exact p-value against 4 of 5."""
    rows, out = _seed_counts(tmp_path / "none")
    assert rows["barc_released"] == ["4/5", "[0.28,", "0.99]"], out
    # 0 of 5 against 4 of 5: p = 2 * C(5,4) / C(10,4) = 10 / 210
    assert rows["ablate_env"] == ["0/5", "[0.00,", "0.52]", f"{10 / 210:.3f}"], out


def test_the_seed_count_study_marks_a_seed_without_its_verdict(tmp_path):
    """A seed stopped before its 30 outer iterations and its budget (here: ablate_env seed 1's first 5 rows, no
    checkpoint) leaves its experiment's count "so far"; an experiment whose seeds all ended does not."""
    src = REPO / "studies" / "released" / "progress" / "ablate_env"
    for d in src.glob("seed*"):
        shutil.copytree(d, tmp_path / "ablate_env" / d.name, ignore=shutil.ignore_patterns("policies"))
    cut = tmp_path / "ablate_env" / "seed1"
    (cut / "checkpoint.pt").unlink()
    (cut / "log.jsonl").write_text("".join((cut / "log.jsonl").read_text().splitlines(keepends=True)[:5]))
    rows, out = _seed_counts(tmp_path)
    assert rows["ablate_env"][:2] == ["0/5", "so"], out
    assert rows["ablate_loop"][:2] == ["5/5", "[0.48,"], out  # read from the committed copy: finished


def test_the_released_summary_reads_the_committed_runs(tmp_path):
    """``studies/released/summary.py`` with nothing under ``--root`` reads the published barc_released runs
    and the committed progress: the released profile's 4 of 5 seeds solved within 30 outer iterations."""
    out = tmp_path / "summary.md"
    script = REPO / "studies" / "released" / "summary.py"
    res = subprocess.run(
        [sys.executable, str(script), "--root", str(tmp_path / "none"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    rows = {line.split(" | ")[0].strip("| `"): line for line in out.read_text().splitlines()[2:]}
    assert " 4 of 5 " in rows["barc_released"] and "0: **9** (0.61 M)" in rows["barc_released"]
    assert " 2 of 5 " in rows["ablate_ppo_init"]
    assert set(rows) == set(runpy.run_path(str(script.parent / "experiments.py"))["ABLATIONS"]) | {
        "barc_released",
        "barc_released_goals",
        "quad_released",
    }


def test_the_init_probe_runs_and_shows_the_orthogonal_first_layer_preserves_norms():
    """``studies/released/init_probe.py`` builds each seed's initial networks as a run does. With orthogonal
    columns (gain sqrt(2)) the first layer maps every observation x to |W x| = sqrt(2) |x|, so its RMS
    pre-activation is the same for every seed; normc's rows of norm 1 give a seed-dependent one."""
    script = REPO / "studies" / "released" / "init_probe.py"
    res = subprocess.run([sys.executable, str(script), "--seeds", "0,1"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = [line.split(" | ") for line in res.stdout.splitlines() if line.startswith(("| normc", "| orthogonal"))]
    assert len(rows) == 8  # 2 inits x 2 seeds x 2 observation sets
    pre1 = {(r[0].strip("| "), r[1], i // 4): float(r[2]) for i, r in enumerate(rows)}
    for where in (0, 1):
        assert pre1[("orthogonal", "0", where)] == pre1[("orthogonal", "1", where)]
        assert pre1[("normc", "0", where)] != pre1[("normc", "1", where)]


def test_the_released_publish_refuses_ablations_and_unfinished_runs(tmp_path):
    """``experiments.py publish`` puts only finished profile runs on the board: an ablation or a seed still
    training is refused with its reason, and nothing is written."""
    script = [sys.executable, str(REPO / "studies" / "released" / "experiments.py"), "publish", "--root", str(tmp_path)]
    res = subprocess.run([*script, "--only", "ablate_loop"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "ablate_loop is an ablation" in res.stderr, res.stderr[-2000:]
    res = subprocess.run([*script, "--only", "quad_released"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9] have not finished" in res.stderr, res.stderr
    assert not any(tmp_path.iterdir())
