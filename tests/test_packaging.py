"""The installed package ships every subpackage, the MJCF assets and the task specs; the CLI lists tasks."""

import subprocess
import sys
import tomllib
from pathlib import Path

import barc_bench
from barc_bench.spec import all_specs, data_dir

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_lists_every_subpackage():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "barc_bench").rglob("__init__.py")}
    mapped = {f"barc_bench.{name}" for name in ("assets", "tasks")}
    assert listed == found | mapped
    assert cfg["package-dir"] == {"barc_bench.assets": "assets", "barc_bench.tasks": "tasks"}
    data = cfg["package-data"]
    assert "*.toml" in data["barc_bench.tasks"] and "*.xml" in data["barc_bench.assets"]
    assert "*.toml" in data["barc_bench.paper"] and (ROOT / "barc_bench" / "paper" / "barc.toml").is_file()
    assert data["barc_bench"] == ["py.typed"] and (ROOT / "barc_bench" / "py.typed").is_file()  # PEP 561


def test_every_spec_names_an_existing_asset():
    for spec in all_specs().values():
        assert (data_dir("assets") / spec["task"]["asset"]).is_file(), spec.path.name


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
