"""``bench/`` and ``studies/`` run in CI (issue 25): every bench script at a tiny size, and every study's
training command parsed by the CLI into a valid run config, so that a renamed option or internal breaks a
test instead of rotting unseen. The numbers they print are not checked (timings are never asserted)."""

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from barc_bench.cli import build_parser
from barc_bench.experiment.runner import RunConfig

REPO = Path(__file__).resolve().parents[1]
CAR = "barc_bench/Car-v0"
QUAD = "barc_bench/PlanarQuad-v0"
BENCH = {
    "throughput.py": ["--seconds", "0.05", "--tasks", CAR, QUAD],
    "reach_speed.py": ["--repeats", "1"],
    "memory.py": ["--num-envs", "4", "--steps", "5", "--tasks", CAR],
    "barc_overhead.py": ["--ppo-iters", "1"],
    "evaluate_rho.py": ["--population", "2", "--rounds", "2", "--ppo-iters", "1"],
    "eval_cost.py": ["--repeats", "1"],
    "portable_cost.py": ["--repeats", "1", "--ppo-iters", "1"],
    "learner_speed.py": ["--iters", "1", "--population", "2", "--tasks", QUAD],
}


def test_every_bench_script_is_smoke_tested():
    assert sorted(BENCH) == sorted(p.name for p in (REPO / "bench").glob("*.py"))


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(BENCH))
def test_bench_script_runs_tiny(script):
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / script), *BENCH[script]],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert res.stdout.strip(), "a bench script prints its measurements"


def _study_commands(study: str) -> list[list[str]]:
    """The training command of every experiment of a study (its ``EXPERIMENTS`` and ``command``)."""
    module = runpy.run_path(str(REPO / "studies" / study))
    names = [*module["EXPERIMENTS"], *module.get("ABLATIONS", {})]
    out = [module["command"](name, Path("/tmp/barc-bench-study")) for name in names]
    assert out, f"{study} lists no experiment"
    return out


@pytest.mark.parametrize("study", ["car/experiments.py", "released/profile.py"])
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
