"""Portable training (``verify --retrain`` in CI on committed records): a run trained with
``--portable`` retrains bit for bit in a pinned process on any x86-64 CPU with AVX2 and FMA.

The committed runs under ``tests/fixtures/portable/`` (one per task kind: BaRC on Car-v0 and PlanarQuad-v0, two
outer iterations of a small configuration) were trained on an AMD EPYC; CI retrains them on whatever CPU it
has. How they were made: ``tests/fixtures/portable/README.md``."""

import json
import shutil
from pathlib import Path

import pytest

from barc_bench.benchmark.verify import verify
from barc_bench.cli import main
from barc_bench.experiment import checkpoint, portable
from barc_bench.experiment.runner import Run, RunConfig, config_hash

FIXTURES = Path(__file__).parent / "fixtures" / "portable"
REPO = Path(__file__).resolve().parents[1]


def test_committed_portable_runs_verify_and_retrain_bit_for_bit():
    lines = []
    assert verify([FIXTURES / "results"], root=REPO, out=lines.append, retrain=2) == 0, lines
    assert len(lines) == 2 and all(line.startswith("ok") for line in lines), lines


def test_committed_portable_runs_are_bound_and_retrain_from_their_kept_state():
    """Each fixture keeps the end state before its final iteration (bound, then thinned): the final iteration
    retrains alone from it, on whatever CPU this is, bit for bit; this is what CI's rotating re-check does."""
    from barc_bench.benchmark.binding import read_binding
    from barc_bench.experiment.states import kept_iterations

    for task in ("Car", "PlanarQuad"):
        run = FIXTURES / "runs" / task / "barc" / "seed0"
        assert kept_iterations(run) == [0] and read_binding(run)["rechecks"] == [0, 1]
    lines = []
    assert verify([FIXTURES / "results"], root=REPO, out=lines.append, retrain_sample=2, sample_seed=0) == 0, lines
    assert [line.split(":")[0] for line in lines] == [
        "ok   Car.jsonl record 1 (barc, seed 0)",
        "ok   PlanarQuad.jsonl record 1 (barc, seed 0)",
    ], lines


def test_retrain_of_a_portable_run_catches_an_edited_first_policy(tmp_path):
    runs = tmp_path / "tests" / "fixtures" / "portable"
    shutil.copytree(FIXTURES, runs)
    first = runs / "runs" / "PlanarQuad" / "barc" / "seed0" / "policies" / "iter_0000.pt"
    payload = checkpoint.load(first, "policy", required=("agent",))
    key = sorted(payload["agent"])[0]
    payload["agent"][key] = payload["agent"][key].clone()
    payload["agent"][key].view(-1)[0] += 1e-6  # not the evaluated policy: the record alone still verifies
    checkpoint.save(first, payload, kind="policy")
    results = [runs / "results" / "PlanarQuad.jsonl"]
    assert verify(results, root=tmp_path, out=[].append) == 0
    lines = []
    assert verify(results, root=tmp_path, out=lines.append, retrain=1) == 1
    assert "weights differ" in lines[-1] and "not a portable run" not in lines[-1], lines


def test_a_portable_run_refuses_an_unpinned_process(tmp_path):
    assert portable.problems(), "the test process must not be pinned"
    cfg = RunConfig(task="barc_bench/PlanarQuad-v0", curriculum="none", seed=0, max_iters=1, portable=True)
    with pytest.raises(ValueError, match="portable run needs a process started with the portable settings"):
        Run(tmp_path / "r", cfg)
    with pytest.raises(ValueError, match="one thread"):
        RunConfig(task="barc_bench/PlanarQuad-v0", curriculum="none", seed=0, portable=True, threads=2).resolved()


def test_train_portable_reexecutes_pinned_and_records_it(tmp_path):
    out = tmp_path / "r"
    args = ["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--seed", "1", "--out", str(out)]
    tiny = ["--ppo", json.dumps({"num_envs": 2, "frames_per_iter": 64, "epochs": 1, "minibatch_size": 64})]
    tiny += ["--curriculum-config", json.dumps({"ppo_iters": 1}), "--max-iters", "1"]
    assert main([*args, *tiny, "--portable"]) == 0
    stored = json.loads((out / "config.json").read_text())["run"]
    assert stored["portable"] is True and stored["threads"] == 1
    # the resume needs no flag: the stored config says portable, and the resume is pinned again
    assert main([*args, "--resume", "--max-iters", "2"]) == 0
    assert len((out / "log.jsonl").read_text().splitlines()) == 2


def test_the_option_leaves_earlier_runs_hashes_alone():
    """Checkpoints carry the config hash; a run from before ``portable`` existed must still resume."""
    old = Path(__file__).parent / "fixtures" / "pre_portable"
    run = json.loads((old / "config.json").read_text())["run"]
    assert "portable" not in run
    identity = json.loads((old / "identity.json").read_text())
    assert config_hash(RunConfig(**run)) == identity["config_hash"]
