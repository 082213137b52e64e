"""Evaluation of tiny real runs into leaderboard records; rejection of corrupt or foreign policy files;
learning-curve figures."""

import json
import pickle
import shutil
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from png_helpers import pixels_per_panel, read_png

import barc_bench  # noqa: F401
from barc_bench.benchmark.results import read_results, validate_record
from barc_bench.benchmark.scoring import evaluate_run
from barc_bench.cli import main
from barc_bench.experiment import checkpoint
from barc_bench.experiment.rundir import EvaluationError
from barc_bench.experiment.runner import Run, RunConfig
from barc_bench.spec import goal_for_seed, load_spec
from barc_bench.viz.curves import plot_run, plot_runs

TINY_PPO = {"num_envs": 4, "frames_per_iter": 256, "epochs": 1}
REPO = Path(__file__).resolve().parent.parent


def _train(path: Path, task: str, iters: int, seed: int = 0) -> Path:
    run = Run(
        path,
        RunConfig(
            task=task, curriculum="none", seed=seed, max_iters=iters, ppo=TINY_PPO, curriculum_config={"ppo_iters": 1}
        ),
    )
    run.run(progress=False, verbose=False)
    run.close()
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    return {
        "car": _train(root / "car", "barc_bench/Car-v0", 1, seed=1),
        "quad": _train(root / "quad", "barc_bench/PlanarQuad-v0", 2),
        "dense": _train(root / "dense", "barc_bench/PlanarQuadDense-v0", 1),
    }


@pytest.fixture
def quad_copy(runs, tmp_path) -> Path:
    return Path(shutil.copytree(runs["quad"], tmp_path / "quad"))


def test_car_record(runs, tmp_path):
    rec = evaluate_run(runs["car"], results_dir=tmp_path)
    assert validate_record(rec) is rec
    assert read_results(tmp_path / "Car.jsonl") == [rec]
    spec = load_spec("Car")
    row = json.loads((runs["car"] / "log.jsonl").read_text().splitlines()[-1])
    assert rec["task"] == rec["train_task"] == spec.id and rec["method"] == rec["curriculum"] == "none"
    assert rec["seed"] == 1 and rec["goal"] == list(goal_for_seed(spec, 1))
    assert rec["n_test_starts"] == spec["test_starts"]["count"]
    assert rec["success_rate"] == row["test_success"]  # the same deterministic protocol as the run's log
    assert rec["evaluated_iteration"] == 0 and rec["total_iterations"] == 1 and rec["total_frames"] == 256
    assert rec["budget"]["protocol"] is False and rec["iterations_to_solve"] is None
    assert set(rec["versions"]) == {"barc_bench", "torch", "torchrl", "mujoco", "gymnasium", "numpy"}
    assert rec["machine"]["cpu_count"] >= 1 and rec["git_commit"]


def test_quad_record_chosen_iteration_and_cli(runs, tmp_path, capsys):
    last = evaluate_run(runs["quad"], results_dir=tmp_path)
    first = evaluate_run(runs["quad"], iteration=0, results_dir=tmp_path)
    assert (last["evaluated_iteration"], first["evaluated_iteration"]) == (1, 0)
    assert last["goal"] is None and last["n_test_starts"] == 1
    rows = [json.loads(line) for line in (runs["quad"] / "log.jsonl").read_text().splitlines()]
    assert first["mean_return"] == pytest.approx(rows[0]["test_return"])
    assert last["mean_return"] == pytest.approx(rows[1]["test_return"])
    assert main(["evaluate", str(runs["quad"]), "--results-dir", str(tmp_path)]) == 0
    assert len(read_results(tmp_path / "PlanarQuad.jsonl")) == 3
    assert main(["evaluate", str(runs["quad"]), "--iteration", "7", "--results-dir", str(tmp_path)]) == 2
    assert "no policy for iteration 7" in capsys.readouterr().err


def test_dense_variant_is_ranked_on_its_parent_task(runs, tmp_path):
    rec = evaluate_run(runs["dense"], results_dir=tmp_path)
    assert rec["task"] == "barc_bench/PlanarQuad-v0" and rec["train_task"] == "barc_bench/PlanarQuadDense-v0"
    assert rec["method"] == "none@PlanarQuadDense" and rec["curriculum"] == "none"
    assert [p.name for p in tmp_path.iterdir()] == ["PlanarQuad.jsonl"]


class Boom:
    def __reduce__(self):
        return (Path.touch, (Path("/tmp/barc_bench_pwned"),))


def _bad_files(runs) -> dict[str, bytes]:
    import io

    def saved(obj) -> bytes:
        buf = io.BytesIO()
        torch.save(obj, buf)
        return buf.getvalue()

    policy = checkpoint.load(runs["quad"] / "policies" / "iter_0001.pt", "policy")
    return {
        "random bytes": np.random.default_rng(0).bytes(4096),
        "pickle of a non-tensor object": pickle.dumps(Boom()),
        "torch file of a code object": saved(Boom()),
        "foreign dict": saved({"weights": torch.zeros(3)}),
        "run checkpoint": (runs["quad"] / "checkpoint.pt").read_bytes(),
        "policy for another task": (runs["car"] / "policies" / "iter_0000.pt").read_bytes(),
        "non-tensor agent": saved({**policy, "agent": [1, 2, 3]}),
        "wrong shapes": saved({**policy, "obs_dim": 3}),
        "wrong iteration": saved({**policy, "iteration": 5}),
    }


EXPECTED = {
    "random bytes": "corrupt or foreign",
    "pickle of a non-tensor object": "corrupt or foreign",
    "torch file of a code object": "corrupt or foreign",
    "foreign dict": "not a barc-bench checkpoint",
    "run checkpoint": "holds a 'run' checkpoint",
    "policy for another task": "policy for task 'barc_bench/Car-v0'",
    "non-tensor agent": "does not fit the agent",
    "wrong shapes": "does not fit the agent",
    "wrong iteration": "holds iteration 5",
}


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_bad_policy_files_are_rejected_and_results_unchanged(runs, quad_copy, tmp_path):
    results = tmp_path / "results"
    evaluate_run(runs["quad"], results_dir=results)
    before = {p.name: p.read_bytes() for p in results.iterdir()}
    target = quad_copy / "policies" / "iter_0001.pt"
    Path("/tmp/barc_bench_pwned").unlink(missing_ok=True)
    for name, data in _bad_files(runs).items():
        target.write_bytes(data)
        with pytest.raises(EvaluationError, match=EXPECTED[name]):
            evaluate_run(quad_copy, results_dir=results)
        assert {p.name: p.read_bytes() for p in results.iterdir()} == before, name
    assert not Path("/tmp/barc_bench_pwned").exists()  # nothing from a file was executed


def test_not_a_run(tmp_path):
    with pytest.raises(EvaluationError, match="no config.json"):
        evaluate_run(tmp_path, results_dir=tmp_path / "r")
    (tmp_path / "config.json").write_text("{nope")
    with pytest.raises(EvaluationError, match="malformed run config"):
        evaluate_run(tmp_path, results_dir=tmp_path / "r")
    assert not (tmp_path / "r").exists()


CURVES_SHAPE = (342, 1530)  # 17 x 3.8 in at 90 dpi: four panels side by side
PPO_GREEN = "tab:green"  # the "none" curriculum's colour (barc_bench.curricula.CURRICULA)


def test_curves(runs, tmp_path):
    """The figures read back: four panels, each with the run's curve in its curriculum's colour (plot_run
    marks every row; the quad runs have two rows, so plot_runs draws a line in every panel)."""
    png = plot_run(runs["quad"], tmp_path / "quad.png")
    assert min(pixels_per_panel(read_png(png, CURVES_SHAPE), PPO_GREEN, 4)) >= 100
    png = plot_run(runs["car"], tmp_path / "car.png")  # one row: one marker per panel
    assert min(pixels_per_panel(read_png(png, CURVES_SHAPE), PPO_GREEN, 4)) >= 5
    root = tmp_path / "sweep"
    for k in range(2):  # the sweep layout ROOT/<task>/<curriculum>/seed<k>
        shutil.copytree(runs["quad"], root / "PlanarQuad" / "none" / f"seed{k}")
    pngs = plot_runs([root, runs["car"]], tmp_path / "figures")
    assert [p.name for p in pngs] == ["Car_curves.png", "PlanarQuad_curves.png"]
    read_png(pngs[0], CURVES_SHAPE)
    assert min(pixels_per_panel(read_png(pngs[1], CURVES_SHAPE), PPO_GREEN, 4)) >= 100
    with pytest.raises(ValueError, match="no run folders"):
        plot_runs([tmp_path / "figures"], tmp_path / "x")


def test_curves_of_one_iteration_runs_are_visible(runs, tmp_path):
    (png,) = plot_runs([runs["car"]], tmp_path / "figures")
    assert min(pixels_per_panel(read_png(png, CURVES_SHAPE), PPO_GREEN, 4)) >= 5


def test_brs_figure_cli(tmp_path):
    """Both car panels show the zero contour of each horizon and the orange BRS samples below the legend."""
    assert main(["plot", "--brs", "Car", "--horizons", "0.5", "1.0", "--out", str(tmp_path)]) == 0
    rgb = read_png(tmp_path / "Car_brs.png", (400, 900))
    for colour in [*(plt.cm.viridis(x)[:3] for x in (0.0, 0.9)), "tab:orange"]:
        counts = pixels_per_panel(rgb, colour, 2, slice(200, 400))
        assert min(counts) >= 20, (colour, counts)
