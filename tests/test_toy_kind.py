"""A task kind from outside the package is one module plus its TOML and MJCF: the example point
mass of ``examples/point_mass/`` (CONTRIBUTING, "A new kind"), copied to a temporary folder, registers itself
and then works with ``gymnasium.make``, the dm_control suite, the BRS and one BaRC training round, with no
other file touched. It runs in a subprocess: the kind stays out of this process's registry, which the other
tests read."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "point_mass"

SCRIPT = r"""
import hashlib, importlib.util, json, sys
from pathlib import Path

import numpy as np

import barc_bench
from barc_bench.spec import data_dir

folder, out = Path(sys.argv[1]), Path(sys.argv[2])
def digests():
    kinds = Path(barc_bench.__file__).parent / "kinds"
    own = [p for p in kinds.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    files = [*data_dir("tasks").iterdir(), *own]
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


package = digests()
result = {"before": sorted(barc_bench.task_ids())}
spec = importlib.util.spec_from_file_location("point_mass", folder / "point_mass.py")
module = importlib.util.module_from_spec(spec)
sys.modules["point_mass"] = module
spec.loader.exec_module(module)  # registers the kind and its task
result["after"] = sorted(barc_bench.task_ids())
toml = barc_bench.load_spec("PointMass")
result["spec"] = {"control_dt": toml["time"]["control_dt"], "horizon": toml["time"]["horizon"],
                  "mass": toml["dynamics"]["mass"], "success": toml["reward"]["success"]}

import gymnasium as gym

env = gym.make("barc_bench/PointMass-v0")
obs, _ = env.reset(seed=0)
result["obs"] = obs.tolist()
steps, done = 0, False
while not done:  # a PD controller stops at the origin
    obs, reward, term, trunc, _ = env.step(np.clip([-2.0 * obs[0] - 2.0 * obs[1]], -1, 1).astype(np.float32))
    steps, done = steps + 1, term or trunc
result["pd"] = {"steps": steps, "reward": float(reward), "terminated": bool(term)}
vec = gym.make_vec("barc_bench/PointMass-v0", num_envs=3, vectorization_mode="vector_entry_point")
result["vec_obs_shape"] = list(vec.reset(seed=1)[0].shape)

from barc_bench import suite

dm = suite.load("point_mass", "nominal")
ts = dm.reset()
result["suite_obs"] = {k: v.tolist() for k, v in ts.observation.items()}
result["suite_step"] = float(dm.step(np.array([0.5])).observation["velocity"][0])

from barc_bench import models
from barc_bench.reach.brs import expand_backwards

brs = expand_backwards(models.get("point_mass"), np.zeros((1, 2)))
result["brs"] = brs.contains(np.array([[-0.05, 0.15], [-0.05, -0.3], [0.5, 0.0]])).tolist()

from barc_bench.experiment.runconfig import RunConfig
from barc_bench.experiment.training import train

cfg = RunConfig(
    task="barc_bench/PointMass-v0", curriculum="barc", seed=0, max_iters=1, threads=1,
    ppo={"frames_per_iter": 256, "num_envs": 4, "epochs": 1, "minibatch_size": 64},
    curriculum_config={"ppo_iters": 1, "max_rounds": 2, "n_new": 20, "n_old": 10},
)
[(rows, solved_at)] = train([out], [cfg])
result["rows"] = [{k: r[k] for k in ("iteration", "frames", "rounds", "test_success", "brs_bounds")} for r in rows]
result["policies"] = sorted(p.name for p in (out / "policies").iterdir())
result["package_untouched"] = package == digests()
print(json.dumps(result))
"""


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("toy") / "point_mass"
    shutil.copytree(EXAMPLE, folder)
    out = folder.parent / "run"
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(folder), str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"},
        cwd=folder.parent,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_toy_kind_registers_its_task_from_its_own_folder(toy):
    assert "barc_bench/PointMass-v0" not in toy["before"]
    assert sorted(toy["after"]) == sorted([*toy["before"], "barc_bench/PointMass-v0"])
    assert toy["package_untouched"]


def test_the_toy_kind_steps_in_gymnasium_and_in_the_suite(toy):
    assert len(toy["obs"]) == 2 and toy["obs"][1] == 0.0  # a test start: at rest
    spec = toy["spec"]  # the task's numbers, read from its TOML
    assert toy["pd"]["terminated"] and toy["pd"]["reward"] == spec["success"] and toy["pd"]["steps"] < spec["horizon"]
    assert toy["vec_obs_shape"] == [3, 2]
    assert list(toy["suite_obs"]) == ["position", "velocity"] and toy["suite_obs"]["velocity"] == [0.0]
    assert toy["suite_step"] == pytest.approx(0.5 * spec["control_dt"] / spec["mass"], rel=1e-6)  # 0.5 N, one step


def test_the_toy_kind_has_a_brs_and_trains_one_barc_round(toy):
    assert toy["brs"] == [True, False, False]  # braking into the goal within T; moving away; far off
    [row] = toy["rows"]
    assert row["iteration"] == 0 and row["frames"] > 0 and 0.0 <= row["test_success"] <= 1.0
    assert 1 <= row["rounds"] <= 2 and row["brs_bounds"] is not None  # BaRC expanded a BRS of the toy model
    assert toy["policies"] == ["iter_0000.pt"]


def test_the_cli_trains_the_toy_kind_named_by_barc_bench_kinds(tmp_path):
    """``BARC_BENCH_KINDS`` names the module for every process: the CLI lists and trains its task."""
    folder = tmp_path / "point_mass"
    shutil.copytree(EXAMPLE, folder)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl", "BARC_BENCH_KINDS": str(folder / "point_mass.py")}
    cli = [sys.executable, "-m", "barc_bench.cli"]
    tasks = subprocess.run([*cli, "tasks"], capture_output=True, text=True, env=env, timeout=120)
    assert tasks.returncode == 0 and "barc_bench/PointMass-v0" in tasks.stdout
    ppo = '{"frames_per_iter": 128, "num_envs": 2, "epochs": 1, "minibatch_size": 64}'
    train = [*cli, "train", "--task", "barc_bench/PointMass-v0", "--curriculum", "none", "--seeds", "0"]
    train += ["--out", str(tmp_path / "run"), "--max-iters", "1", "--threads", "1", "--ppo", ppo]
    train += ["--curriculum-config", '{"ppo_iters": 1}']
    done = subprocess.run(train, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "run" / "seed0" / "policies" / "iter_0000.pt").is_file()
    missing = subprocess.run(
        [*cli, "tasks"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**env, "BARC_BENCH_KINDS": str(tmp_path / "absent.py")},
    )
    assert missing.returncode != 0 and "BARC_BENCH_KINDS: task-kind module" in missing.stderr
