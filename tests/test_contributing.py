"""CONTRIBUTING's worked examples run as they stand there: the
understeering car variant ("Adding a task") and the uniform curriculum ("Adding a curriculum"). The code is
read from the fenced blocks whose first line names the file (``# tasks/car_understeer.toml``). The new-kind
example is a folder of its own, ``examples/point_mass/``, run by ``tests/test_toy_kind.py``."""

from __future__ import annotations

import ast
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import barc_bench.curricula as curricula
from barc_bench.spec import data_dir, load_spec, load_spec_file

REPO = Path(__file__).resolve().parent.parent


def _blocks() -> dict[str, str]:
    """Fenced code blocks of CONTRIBUTING.md, keyed by the path their first comment line names."""
    text = (REPO / "CONTRIBUTING.md").read_text()
    out = {}
    for body in re.findall(r"```(?:python|toml)\n(.*?)```", text, flags=re.S):
        first = body.splitlines()[0]
        m = re.match(r"# (\S+)", first)
        if m:
            out[m.group(1).rstrip(":")] = body
    return out


def test_the_examples_are_found():
    assert {"tasks/car_understeer.toml", "barc_bench/curricula/uniform.py", "barc_bench/curricula/__init__.py"} <= set(
        _blocks()
    )


def test_the_variant_example_loads_and_understeers(tmp_path):
    from barc_bench.envs.env import BarcEnv

    (tmp_path / "car.toml").write_text((data_dir("tasks") / "car.toml").read_text())
    (tmp_path / "car_understeer.toml").write_text(_blocks()["tasks/car_understeer.toml"])
    spec = load_spec_file(tmp_path / "car_understeer.toml")
    car = load_spec("Car")
    assert spec.name == "CarUndersteer" and spec.id == "barc_bench/CarUndersteer-v0"
    assert spec["disturbance"] == {"kind": "oversteer", "kappa_rate_scale": 0.5}
    assert spec["dynamics"] == car["dynamics"] and spec["protocol"] == car["protocol"]
    kappas = []
    for s in (car, spec):
        env = BarcEnv(task=s)
        env.reset(seed=0, options={"state": [0.0, 0.0, 0.0, 1.0, 0.0]})
        obs = env.step(np.array([0.0, 0.4], dtype=np.float32))[0]
        kappas.append(obs[5])
        env.close()
    assert kappas[1] == pytest.approx(0.5 * kappas[0], rel=0.05) and kappas[0] > 0.01


def _install_uniform(monkeypatch) -> curricula.CurriculumEntry:
    blocks = _blocks()
    module = types.ModuleType("barc_bench.curricula.uniform")
    monkeypatch.setitem(sys.modules, "barc_bench.curricula.uniform", module)  # dataclasses look it up
    exec(compile(blocks["barc_bench/curricula/uniform.py"], "uniform.py", "exec"), module.__dict__)
    tree = ast.parse(blocks["barc_bench/curricula/__init__.py"])
    *defs, last = tree.body
    namespace = dict(vars(curricula))
    from barc_bench.curricula.base import Curriculum

    namespace["Curriculum"] = Curriculum
    exec(compile(ast.Module(defs, []), "__init__.py", "exec"), namespace)
    entry = eval(compile(ast.Expression(last.value), "__init__.py", "eval"), namespace)
    monkeypatch.setitem(curricula.CURRICULA, entry.name, entry)
    return entry


def test_the_curriculum_example_proposes_valid_uniform_starts(monkeypatch):
    from barc_bench.curricula.base import valid_starts
    from barc_bench.envs.core import task_class

    entry = _install_uniform(monkeypatch)
    assert entry.name == "uniform" and entry.cls.__name__ == "UniformCurriculum"
    spec = load_spec("Car")
    task = task_class(spec)(spec)
    cur = curricula.make_curriculum("uniform", spec, task, np.random.default_rng(0), {"n_new": 50})
    request = next(cur.outer_iteration())
    assert request.rho.shape == (50, 5) and valid_starts(task, request.rho).all()
    assert np.ptp(request.rho[:, 0]) > spec["arena"]["half_width"]  # spread over the box, not near the goal


def test_the_curriculum_example_trains_one_outer_iteration(monkeypatch, tmp_path):
    from barc_bench.experiment.runconfig import RunConfig
    from barc_bench.experiment.training import train

    _install_uniform(monkeypatch)
    cfg = RunConfig(
        task="barc_bench/Car-v0",
        curriculum="uniform",
        seed=0,
        max_iters=1,
        threads=1,
        ppo={"frames_per_iter": 256, "num_envs": 4, "epochs": 1, "minibatch_size": 64},
        curriculum_config={"ppo_iters": 1, "n_new": 20},
    )
    [(rows, _)] = train([tmp_path / "run"], [cfg])
    assert [r["iteration"] for r in rows] == [0] and rows[0]["n_starts"] == 20 and rows[0]["frames"] == 256
