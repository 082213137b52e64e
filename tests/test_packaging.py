"""The installed package ships every subpackage, the kinds' MJCF models and the task specs; the CLI lists tasks."""

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import barc_bench
from barc_bench.sim.core import asset_file
from barc_bench.spec import all_specs, load_spec, task_kind

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_lists_every_subpackage():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "barc_bench").rglob("__init__.py")}
    mapped = {f"barc_bench.{name}" for name in ("tasks", "leaderboard")}
    assert listed == found | mapped
    assert cfg["package-dir"] == {
        "barc_bench.tasks": "tasks",
        "barc_bench.leaderboard": "leaderboard",
    }
    data = cfg["package-data"]
    assert "*.toml" in data["barc_bench.tasks"]
    for kind in ("car", "planar_quad"):  # a kind's MJCF ships in its folder
        assert "*.xml" in data[f"barc_bench.kinds.{kind}"] and list(
            (ROOT / "barc_bench" / "kinds" / kind).glob("*.xml")
        )
    assert "*.toml" in data["barc_bench.paper"] and (ROOT / "barc_bench" / "paper" / "barc.toml").is_file()
    assert data["barc_bench"] == ["py.typed"] and (ROOT / "barc_bench" / "py.typed").is_file()  # PEP 561


def test_every_spec_names_an_existing_asset():
    for spec in all_specs().values():
        folder = Path(str(sys.modules[type(task_kind(spec)).__module__].__file__)).parent  # the kind's folder
        assert asset_file(folder, spec).is_file(), spec.path.name


def test_an_asset_outside_the_kind_folder_is_refused():
    spec = load_spec("Car")
    folder = ROOT / "barc_bench" / "kinds" / "car"
    for name in ("../planar_quad/planar_quad.xml", "nowhere.xml"):
        bad = dataclasses.replace(spec, data={**spec.data, "task": {**spec["task"], "asset": name}})
        with pytest.raises(
            FileNotFoundError, match=r"key 'task.asset' is .*not a model of this kind; known: \['car.xml'\]"
        ):
            asset_file(folder, bad)


def test_cli_tasks_lists_every_id_with_a_description():
    out = subprocess.run(
        [sys.executable, "-m", "barc_bench.cli", "tasks"], capture_output=True, text=True, check=True
    ).stdout
    lines = out.strip().splitlines()
    assert len(lines) == len(barc_bench.task_ids())
    for env_id in barc_bench.task_ids():
        line = next(ln for ln in lines if ln.startswith(env_id + " "))
        assert barc_bench.get_spec(env_id)["task"]["description"] in line


def test_cli_help_and_bad_input():
    res = subprocess.run([sys.executable, "-m", "barc_bench.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0
    for cmd in ("tasks", "train", "sweep", "evaluate", "leaderboard", "video", "plot", "demo"):
        assert cmd in res.stdout
    res = subprocess.run(
        [sys.executable, "-m", "barc_bench.cli", "tasks", "--tag", "boats"], capture_output=True, text=True
    )
    assert res.returncode == 2 and "boats" in res.stderr


WHEEL_CHECK = """
import os, sys, tempfile
import gymnasium as gym
import barc_bench
assert barc_bench.__file__.startswith(sys.argv[1]), barc_bench.__file__  # the wheel's copy, not the checkout
ids = barc_bench.task_ids()
for env_id in ids:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()
from barc_bench.cli import main
out = tempfile.mkdtemp()
code = main(["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--seed", "0", "--out", out,
             "--max-iters", "1", "--ppo", '{"frames_per_iter": 256, "num_envs": 2, "epochs": 1}',
             "--curriculum-config", '{"ppo_iters": 1}', "--threads", "1"])
assert code == 0, code
from barc_bench import published_policy
policy = published_policy("Car", "barc", 1)  # a published policy, from the records shipped in the wheel
assert policy.path.is_relative_to(sys.argv[1]), policy.path
video = os.path.join(out, "published.mp4")
code = main(["video", "--published", "Car", "barc", "1", "--out", video, "--starts", "1", "--max-steps", "5",
             "--width", "64", "--height", "64"])
assert code == 0 and os.path.getsize(video) > 0, code
print("wheel ok", len(ids))
"""


def test_the_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    """A wheel built from the checkout carries the tasks, assets and paper data: installed (without its
    dependencies, which the test environment has) into a folder outside the checkout and run from there, it
    lists the tasks, makes and steps every registered id, and trains one outer iteration."""
    dist = tmp_path / "dist"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = dist.glob("barc_bench-*.whl")
    site = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert install.returncode == 0, install.stderr[-2000:]
    env = {**__import__("os").environ, "PYTHONPATH": str(site)}
    run = dict(capture_output=True, text=True, timeout=900, cwd=tmp_path, env=env)
    tasks = subprocess.run([sys.executable, "-m", "barc_bench.cli", "tasks"], **run)
    assert tasks.returncode == 0 and "barc_bench/Car-v0" in tasks.stdout, tasks.stderr[-2000:]
    check = subprocess.run([sys.executable, "-c", WHEEL_CHECK, str(site)], **run)
    assert check.returncode == 0 and "wheel ok" in check.stdout, check.stdout[-2000:] + check.stderr[-3000:]


def test_metadata_asks_for_ranges_and_constraints_pin_them():
    """The package's dependencies are ranges (it shares an environment with other RL code); the tested set is
    pinned in constraints.txt, which `make` installs with, and every pin lies inside its range."""
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["requires-python"] == ">=3.11"
    deps = {Requirement(d).name: Requirement(d) for d in project["dependencies"]}
    assert not [d for d in deps.values() if str(d.specifier).startswith("==")]
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[name.strip()] = version.strip()
    for name in ("torch", "mujoco", "dm-control", "gymnasium", "torchrl"):
        assert name in pins and deps[name].specifier.contains(pins[name], prereleases=True), name
    assert "-c constraints.txt" in (ROOT / "Makefile").read_text()
