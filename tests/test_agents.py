"""A benchmark for everyone's agent: ``barc_bench.evaluate_agent``, the ``barc-bench-mlp-v1`` policy file
(exporters, strict loading), outside-agent records that ``verify`` re-runs, and ``submit`` as the only way onto
the leaderboard (``evaluate`` writes ``./results``)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_files import save_npz as _save
from policy_files import valid_arrays as _valid_arrays
from torch import nn

import barc_bench
from barc_bench.benchmark import page
from barc_bench.benchmark.agents import build_agent_record
from barc_bench.benchmark.results import ResultsError, encode, read_results, validate_record
from barc_bench.benchmark.submit import submit
from barc_bench.benchmark.verify import read_verified, verify
from barc_bench.cli import main
from barc_bench.experiment.rundir import export_run_policy
from barc_bench.rl.mlp_file import (
    MlpPolicy,
    PolicyFileError,
    export_sb3,
    export_sequential,
    file_sha256,
    load_mlp,
)

REPO = Path(__file__).resolve().parent.parent
QUAD = "barc_bench/PlanarQuad-v0"
SOURCE = "https://example.org/my-ppo"


# -- the SB3 round trip, end to end ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sb3_policy(tmp_path_factory):
    """A tiny SB3 PPO (256 steps) on the quad, exported (what docs/agents.md shows)."""
    from stable_baselines3 import PPO

    env = barc_bench.make(QUAD)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=128,
        batch_size=64,
        n_epochs=1,
        policy_kwargs={"net_arch": [16, 16]},
        seed=0,
        device="cpu",
    )
    with pytest.MonkeyPatch.context() as patch:  # SB3's logger makes a folder, by default in the system's temp
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3_log")))
        model.learn(total_timesteps=256)
    path = export_sb3(model, tmp_path_factory.mktemp("agent") / "policy.npz")
    obs = np.stack([env.observation_space.sample() for _ in range(64)])
    return model, path, obs


def test_sb3_export_is_sb3s_deterministic_action(sb3_policy):
    model, path, obs = sb3_policy
    policy = load_mlp(path)
    want, _ = model.predict(obs, deterministic=True)  # float32 in SB3, float64 here
    np.testing.assert_allclose(policy(obs), want, rtol=0, atol=1e-5)
    assert policy.activations == ["tanh", "tanh", "identity"] and policy.act_low is not None  # SB3's clip


def test_sb3_agent_scores_verifies_and_submits(sb3_policy, tmp_path, monkeypatch):
    _, path, _ = sb3_policy
    monkeypatch.chdir(tmp_path)
    shutil.copyfile(path, tmp_path / "policy.npz")
    fields = barc_bench.evaluate_agent(tmp_path / "policy.npz", QUAD, 0)
    assert fields == barc_bench.evaluate_agent(load_mlp(path), QUAD, 0)  # a path or a callable, same numbers
    argv = ["evaluate-agent", "policy.npz", "--task", QUAD, "--seed", "0", "--method", "my-ppo"]
    assert main([*argv, "--source", SOURCE, "--frames", "256", "--cpu-hours", "0.01"]) == 0
    results = tmp_path / "results" / "PlanarQuad.jsonl"
    (rec,) = read_results(results)
    assert {k: rec[k] for k in fields} == fields
    assert rec["curriculum"] == "external" and rec["method"] == "my-ppo"
    assert rec["agent"] == {
        "format": "barc-bench-mlp-v1",
        "policy_file": "policy.npz",
        "source": SOURCE,
        "declared": {"frames": 256, "cpu_hours": 0.01},
    }
    assert rec["policy_sha256"] == file_sha256(path) and "budget" not in rec and "run_dir" not in rec
    assert verify([results], tmp_path, out=lambda s: None) == 0

    # a tampered score, hash or policy file fails verify
    for field, value in (("mean_return", rec["mean_return"] + 1e-9), ("policy_sha256", "0" * 64)):
        bad = tmp_path / "bad" / "PlanarQuad.jsonl"
        bad.parent.mkdir(exist_ok=True)
        bad.write_bytes(encode({**rec, field: value}))
        lines = []
        assert verify([bad], tmp_path, out=lines.append) == 1, field
        assert ("mean_return: recorded" if field == "mean_return" else "SHA-256") in lines[0]
    policy = load_mlp(tmp_path / "policy.npz").arrays()
    policy["bias_0"] = policy["bias_0"] + 1e-3
    _save(tmp_path / "policy.npz", policy)
    lines = []
    assert verify([results], tmp_path, out=lines.append) == 1 and "SHA-256" in lines[0]
    shutil.copyfile(path, tmp_path / "policy.npz")

    # submit: a board gets the record and a copy of the policy file, verified; the page lists the method
    board = tmp_path / "leaderboard"
    (board / "results").mkdir(parents=True)
    assert submit([results], board, tmp_path, out=lambda s: None) == 0
    (on_board,) = read_results(board / "results" / "PlanarQuad.jsonl")
    assert on_board["agent"]["policy_file"] == "leaderboard/submissions/PlanarQuad/my-ppo/seed0.npz"
    assert file_sha256(board / "submissions" / "PlanarQuad" / "my-ppo" / "seed0.npz") == rec["policy_sha256"]
    assert verify([board / "results"], tmp_path, out=lambda s: None) == 0
    assert len(read_verified(board / "results")["PlanarQuad.jsonl"]) == 1
    assert submit([results], board, tmp_path, out=lambda s: None) == 0  # again: already there, nothing added
    assert len(read_results(board / "results" / "PlanarQuad.jsonl")) == 1

    # on the board the agent is apart from our runs, and its video renders from its submitted policy file
    from barc_bench.benchmark.published import published_agent, published_runs

    assert published_runs("PlanarQuad", board=board) == []
    assert published_agent("PlanarQuad", "my-ppo", 0, board=board)["policy_sha256"] == rec["policy_sha256"]
    video = tmp_path / "agent.mp4"
    argv = ["video", "--published", "PlanarQuad", "my-ppo", "0", "--board", str(board), "--out", str(video)]
    assert main([*argv, "--max-steps", "3", "--width", "64", "--height", "64"]) == 0 and video.stat().st_size > 0
    if not hasattr(page, "is_external"):
        pytest.skip("this checkout's leaderboard page predates outside-agent rows")
    text = page.write_leaderboard(board / "results", tmp_path / "README.md").read_text()
    assert "`my-ppo`" in text and SOURCE in text


@pytest.mark.parametrize("link", ["submissions", "submissions/PlanarQuad", "submissions/PlanarQuad/linked"])
def test_submit_refuses_a_symbolic_link_under_submissions(sb3_policy, tmp_path, link):
    """A link anywhere under ``submissions/`` would send the policy's copy outside the board: refused, and
    nothing written (neither the record nor a copy where the link points)."""
    _, path, _ = sb3_policy
    rec = build_agent_record(path, QUAD, 0, "linked", SOURCE, frames=256)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "PlanarQuad.jsonl").write_bytes(encode(rec))
    board, outside = tmp_path / "board", tmp_path / "outside"
    (board / "results").mkdir(parents=True)
    outside.mkdir()
    (board / link).parent.mkdir(parents=True, exist_ok=True)
    (board / link).symlink_to(outside, target_is_directory=True)
    lines = []
    assert submit([tmp_path / "mine"], board, tmp_path, out=lines.append) == 1
    assert f"{board / link} is a symbolic link" in lines[0], lines
    assert list(outside.rglob("*")) == [] and not (board / "results" / "PlanarQuad.jsonl").exists()


def test_submit_refuses_declared_frames_over_the_budget(sb3_policy, tmp_path):
    _, path, _ = sb3_policy
    max_frames = barc_bench.get_spec(QUAD)["protocol"]["max_frames"]
    rec = build_agent_record(path, QUAD, 0, "greedy", SOURCE, frames=max_frames + 1)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "PlanarQuad.jsonl").write_bytes(encode(rec))
    (tmp_path / "board" / "results").mkdir(parents=True)
    lines = []
    assert submit([tmp_path / "mine"], tmp_path / "board", tmp_path, out=lines.append) == 1
    assert "more than the protocol's" in lines[0]
    assert not (tmp_path / "board" / "results" / "PlanarQuad.jsonl").exists()
    assert not (tmp_path / "board" / "submissions").exists()


def _mine(tmp_path: Path, name: str, *records: dict) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "PlanarQuad.jsonl").write_bytes(b"".join(encode(r) for r in records))
    return folder


def test_the_board_takes_protocol_seeds_owned_methods_and_one_seed_per_policy(sb3_policy, tmp_path):
    """submit refuses a seed outside the protocol, another submitter's method name, and a policy file already
    counted for another seed or method (a relabelled or byte-copied policy)."""
    _, path, _ = sb3_policy
    board = tmp_path / "board"
    (board / "results").mkdir(parents=True)
    seeds = barc_bench.get_spec(QUAD)["protocol"]["seeds"]
    outside = max(seeds) + 1
    cases = {
        "seed": (build_agent_record(path, QUAD, outside, "mine", SOURCE, frames=10), "not one of"),
    }
    lines = []
    assert submit([_mine(tmp_path, "seed", cases["seed"][0])], board, tmp_path, out=lines.append) == 1
    assert f"seed {outside} is not one of" in lines[0]
    first = build_agent_record(path, QUAD, 0, "mine", SOURCE, frames=10)
    assert submit([_mine(tmp_path, "first", first)], board, tmp_path, out=lambda s: None) == 0
    thief = build_agent_record(path, QUAD, 1, "mine", "https://example.org/not-mine", frames=10)
    copy = build_agent_record(path, QUAD, 1, "also-mine", SOURCE, frames=10)
    for name, record, message in (
        ("thief", thief, "belongs to the submitter of https://example.org/my-ppo"),
        ("copy", copy, "already on the board as barc_bench/PlanarQuad-v0 mine seed 0"),
    ):
        lines = []
        assert submit([_mine(tmp_path, name, record)], board, tmp_path, out=lines.append) == 1, name
        assert message in lines[0], lines
    twice = [build_agent_record(path, QUAD, s, "twice", SOURCE + "/2", frames=10) for s in (2, 3)]
    lines = []
    assert submit([_mine(tmp_path, "twice", *twice)], board, tmp_path, out=lines.append) >= 1
    assert any("the same policy file as" in line for line in lines)
    assert len(read_results(board / "results" / "PlanarQuad.jsonl")) == 1  # only the first went on


@pytest.mark.parametrize(
    "source", ["https://x.org/a) <img src=x onerror=alert(1)>", "https://x.org/a\n## fake", "not a url", ""]
)
def test_a_source_is_one_url_or_commit(sb3_policy, source):
    _, path, _ = sb3_policy
    with pytest.raises(ValueError, match="source"):
        build_agent_record(path, QUAD, 0, "mine", source, frames=10)


def test_the_page_escapes_what_it_prints():
    from barc_bench.benchmark.provenance import md_link, md_text

    assert md_text("a|b <img onerror=1>\n## x") == "a\\|b \\<img onerror=1\\> \\#\\# x"
    assert md_link("https://x.org/a_b") == "[https://x.org/a\\_b](https://x.org/a_b)"
    assert md_link("https://x.org/a) <img>").startswith("`") and "\n" not in md_link("x\ny")


def test_a_killed_submission_is_all_or_nothing(tmp_path):
    """The journal: staged files without a journal are dropped (the kill came first, nothing changed);
    with one, the next submit or verify finishes the replacement."""
    from barc_bench.benchmark.results import JOURNAL, commit_files, recover

    folder = tmp_path / "results"
    folder.mkdir()
    a, b = folder / "A.jsonl", folder / "verified.json"
    a.write_bytes(b"old a\n")
    b.write_bytes(b"old b\n")
    (folder / ".A.jsonl.barc-bench-submit.tmp").write_bytes(b"new a\n")  # staged, then killed: no journal
    assert recover(folder) == [] and a.read_bytes() == b"old a\n" and not list(folder.glob(".*tmp"))
    import json as _json

    staged = {str(p): str(p.with_name(f".{p.name}.barc-bench-submit.tmp")) for p in (a, b)}
    for target, tmp in staged.items():
        Path(tmp).write_bytes(b"new " + Path(target).name.encode() + b"\n")
    (folder / JOURNAL).write_text(_json.dumps({"replace": staged}))
    os.replace(staged[str(a)], a)  # killed after the first rename
    assert recover(folder) == [str(b)]
    assert a.read_bytes() == b"new A.jsonl\n" and b.read_bytes() == b"new verified.json\n"
    assert not (folder / JOURNAL).exists()
    commit_files(folder, {a: b"final a\n"})
    assert a.read_bytes() == b"final a\n" and sorted(p.name for p in folder.iterdir()) == ["A.jsonl", "verified.json"]


def test_evaluate_agent_does_not_write_into_a_board(sb3_policy, tmp_path):
    _, path, _ = sb3_policy
    board = tmp_path / "board" / "results"
    board.mkdir(parents=True)
    (board / "verified.json").write_text('{"records": {}}')
    argv = ["evaluate-agent", str(path), "--task", QUAD, "--seed", "0", "--method", "mine", "--source", SOURCE]
    assert main([*argv, "--frames", "10", "--results-dir", str(board)]) == 2
    assert sorted(p.name for p in board.iterdir()) == ["verified.json"]


# -- our own published policies, through the same door -------------------------------------------------------------
def test_a_published_policy_exported_scores_its_committed_record(tmp_path):
    run = "leaderboard/runs/reproduce/Car/barc/seed1"
    records = [json.loads(line) for line in (REPO / "leaderboard" / "results" / "Car.jsonl").read_text().splitlines()]
    rec = [r for r in records if r["run_dir"] == run][-1]
    path = export_run_policy(REPO / run, tmp_path / "seed1.npz", rec["evaluated_iteration"])
    got = barc_bench.evaluate_agent(path, rec["task"], rec["seed"])
    assert got["goal"] == rec["goal"]  # seed 1's own goal, not gym.make's (seed 0's)
    assert (got["success_rate"], got["mean_return"]) == (rec["success_rate"], rec["mean_return"])  # bit for bit


# -- nothing lands on the published board by accident ----------------------------------------------------------------
def test_evaluate_writes_results_here_and_submit_checks_budget_and_folder(tmp_path, monkeypatch):
    board = tmp_path / "leaderboard"
    (board / "results").mkdir(parents=True)
    shutil.copyfile(REPO / "leaderboard" / "results" / "PlanarQuad.jsonl", board / "results" / "PlanarQuad.jsonl")
    files = [*board.rglob("*.*"), *(REPO / "leaderboard" / "results").glob("*")]
    before = {p: p.read_bytes() for p in files}
    monkeypatch.chdir(tmp_path)
    run = REPO / "leaderboard" / "runs" / "PlanarQuad" / "none" / "seed0"  # a budget below the protocol's
    assert main(["evaluate", str(run)]) == 0
    assert len(read_results(tmp_path / "results" / "PlanarQuad.jsonl")) == 1
    assert {p: p.read_bytes() for p in files} == before and sorted(board.rglob("*.*")) == sorted(files[:1])
    lines = []
    assert submit([tmp_path / "results"], board, tmp_path, out=lines.append) == 1
    assert "budget below the protocol's" in lines[0] and "barc-bench publish" in lines[0]
    assert (board / "results" / "PlanarQuad.jsonl").read_bytes() == before[board / "results" / "PlanarQuad.jsonl"]


def test_a_protocol_run_that_cannot_be_bound_stays_off_the_board(tmp_path, monkeypatch):
    """A run trained under the protocol's budget, solved and published, but before runs were portable and kept
    their end states: its record verifies, yet ``submit`` cannot bind it to its training and refuses it
    (the whole door for a bindable run: tests/test_binding.py)."""
    run = Path("leaderboard/runs/PlanarQuad/barc/seed0")  # trained under the protocol's budget, solved
    shutil.copytree(REPO / run, tmp_path / run)
    (tmp_path / "leaderboard" / "results").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", str(tmp_path / run)]) == 0
    assert main(["verify", "results"]) == 0
    lines = []
    assert submit([tmp_path / "results"], tmp_path / "leaderboard", tmp_path, out=lines.append) == 1
    assert "not bound to its training" in lines[0] and "not a portable run" in lines[0], lines
    assert not (tmp_path / "leaderboard" / "results" / "PlanarQuad.jsonl").exists()


# -- the policy file: strict, no code, clear errors -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a: a.pop("weight_1"), "missing array 'weight_1'"),
        (lambda a: a.pop("format"), "missing array 'format'"),
        (lambda a: a.update(format=np.array("onnx")), "format is 'onnx'"),
        (lambda a: a.update(bias_0=np.zeros(7)), "bias_0 has shape (7,)"),
        (lambda a: a.update(weight_1=np.zeros((2, 9))), "weight_1 takes 9 inputs, layer 0 gives 8"),
        (lambda a: a.update(activations=np.array(["gelu", "identity"])), "unknown activation 'gelu'"),
        (lambda a: a["weight_0"].__setitem__((0, 0), np.nan), "'weight_0' holds NaN"),
        (lambda a: a.update(weight_2=np.zeros((2, 2))), "unknown array 'weight_2'"),
        (lambda a: a.update(obs_mean=np.zeros(11)), "'obs_mean' and 'obs_std' come together"),
        (lambda a: a.update(obs_mean=np.zeros(11), obs_std=np.zeros(11)), "'obs_std' must be positive"),
        (lambda a: a.update(act_low=np.ones(2), act_high=np.zeros(2)), "must not exceed"),
        (lambda a: a.update(squash=np.array("sigmoid")), "unknown squash 'sigmoid'"),
        (lambda a: a.update(weight_0=np.zeros((8, 11), dtype=np.int64)), "must be 2-D floats"),
    ],
)
def test_malformed_policy_files_fail_with_one_line(tmp_path, change, message):
    arrays = _valid_arrays()
    change(arrays)
    with pytest.raises(PolicyFileError) as err:
        load_mlp(_save(tmp_path / "p.npz", arrays))
    assert message in str(err.value) and str(tmp_path / "p.npz") in str(err.value) and "\n" not in str(err.value)


def test_pickles_and_non_archives_are_refused(tmp_path):
    arrays = {**_valid_arrays(), "activations": np.array(["tanh", "identity"], dtype=object)}
    with pytest.raises(PolicyFileError, match="not a barc-bench-mlp-v1 file"):
        load_mlp(_save(tmp_path / "pickle.npz", arrays))
    (tmp_path / "text.npz").write_text("not an archive")
    with pytest.raises(PolicyFileError, match="not a barc-bench-mlp-v1 file"):
        load_mlp(tmp_path / "text.npz")
    with pytest.raises(PolicyFileError, match="no such policy file"):
        load_mlp(tmp_path / "absent.npz")
    np.save(tmp_path / "single.npy", np.zeros(3))
    with pytest.raises(PolicyFileError, match="a single array"):
        load_mlp(tmp_path / "single.npy")
    policy = load_mlp(_save(tmp_path / "ok.npz", _valid_arrays()))
    obs = np.random.default_rng(0).normal(size=(3, 11))
    np.testing.assert_array_equal(policy(obs[0]), policy(obs)[0])  # one observation or a batch


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _npy(array: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def test_policy_files_are_bounded_before_they_are_read(tmp_path):
    """Memory and compute bombs are refused from the zip directory and the .npy headers, before any array is
    decompressed: an array too large for memory (here a compressed 20 MB of zeros, a 3 GiB header), a header
    that lies about its data, a layer too wide to evaluate, too many weights in all."""
    arrays = {k: _npy(v) for k, v in _valid_arrays().items()}
    cases = {
        "zeros": ({**arrays, "weight_0.npy": b"\0" * (20 * 2**20)}, "holds 20,971,520 bytes"),
        "header": ({**arrays, "weight_0.npy": b"\x93NUMPY\x01\x00\x10\x00{'descr': broken}"}, "no valid .npy header"),
        "lie": ({**arrays, "weight_0.npy": _npy(np.zeros((8, 11)))[:-80]}, "declares 704 bytes of data but holds 624"),
        "wide": ({**arrays, "weight_0.npy": _npy(np.zeros((2048, 11)))}, "layers are at most 1024 wide"),
    }
    big = {f"{k}.npy": _npy(v) for k, v in _valid_arrays().items() if not k.startswith(("weight", "bias"))}
    big["activations.npy"] = _npy(np.array(["tanh"] * 3 + ["identity"]))
    for i, shape in enumerate([(1000, 11), (1000, 1000), (1000, 1000), (2, 1000)]):
        big[f"weight_{i}.npy"], big[f"bias_{i}.npy"] = _npy(np.zeros(shape)), _npy(np.zeros(shape[0]))
    cases["params"] = (big, "2,013,000 weights, more than the 1,100,000")
    for name, (members, message) in cases.items():
        with pytest.raises(PolicyFileError) as err:
            load_mlp(
                _zip(tmp_path / f"{name}.npz", {k if k.endswith(".npy") else k + ".npy": v for k, v in members.items()})
            )
        assert message in str(err.value) and "\n" not in str(err.value), name
    huge = {**arrays, "weight_0.npy": _npy(np.zeros(1)).replace(b"(1,)", b"(400000000,)")}
    with pytest.raises(PolicyFileError, match="declares shape"):
        load_mlp(_zip(tmp_path / "huge.npz", {k if k.endswith(".npy") else k + ".npy": v for k, v in huge.items()}))


def test_a_policy_must_fit_the_task(tmp_path):
    obs_dim = barc_bench.make(QUAD).observation_space.shape[0]
    quad_policy = load_mlp(_save(tmp_path / "p.npz", _valid_arrays(obs_dim)))  # the quad's observations -> 2 actions
    car_dims = barc_bench.make("barc_bench/Car-v0").observation_space.shape[0]
    with pytest.raises(ValueError, match=f"barc_bench/Car-v0 has {car_dims} observations"):
        barc_bench.evaluate_agent(quad_policy, "barc_bench/Car-v0", 0)
    with pytest.raises(ValueError, match=f"barc_bench/PlanarQuad-v0 has {obs_dim} observations"):
        barc_bench.evaluate_agent(load_mlp(_save(tmp_path / "q.npz", _valid_arrays(obs_dim + 1))), QUAD, 0)
    with pytest.raises(ValueError, match="returned actions of shape"):
        barc_bench.evaluate_agent(lambda obs: np.zeros(2), QUAD, 0)
    with pytest.raises(ValueError, match="training variant"):
        barc_bench.evaluate_agent(lambda obs: np.zeros((len(obs), 2)), "barc_bench/PlanarQuadDense-v0", 0)


def test_sequential_export_matches_torch_in_float64(tmp_path):
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(5, 7), nn.ReLU(), nn.Linear(7, 7), nn.Tanh(), nn.Linear(7, 3))
    path = export_sequential(net, tmp_path / "s.npz", act_low=-np.ones(3), act_high=np.ones(3))
    x = np.random.default_rng(1).normal(size=(20, 5))
    want = net.double()(torch.from_numpy(x)).detach().clamp(-1, 1).numpy()
    np.testing.assert_allclose(load_mlp(path)(x), want, rtol=0, atol=1e-12)
    assert load_mlp(path).activations == ["relu", "tanh", "identity"]
    with pytest.raises(PolicyFileError, match="Sigmoid is not Linear"):
        export_sequential(nn.Sequential(nn.Linear(5, 3), nn.Sigmoid()), tmp_path / "x.npz")
    policy = MlpPolicy([(np.eye(2), np.zeros(2))], ["identity"], squash="tanh", act_scale=np.full(2, 2.0))
    np.testing.assert_array_equal(policy(np.zeros((1, 2))), [[0.0, 0.0]])


# -- outside-agent records: their own strict checks -----------------------------------------------------------------
def test_outside_agent_records_are_checked_strictly(sb3_policy):
    _, path, _ = sb3_policy
    rec = build_agent_record(path, QUAD, 0, "my-ppo", SOURCE, frames=256)
    assert validate_record(rec) is rec
    declared = {**rec["agent"], "declared": {"frames": -1, "cpu_hours": None}}
    for change, message in [
        ({"method": "barc"}, "not a built-in curriculum"),
        ({"method": "none@PlanarQuadDense"}, "field 'method'"),
        ({"budget": None}, "unknown field 'budget'"),
        ({"agent": {**rec["agent"], "format": "onnx"}}, "field 'agent'"),
        ({"agent": declared}, "field 'agent'"),
        ({"task": "barc_bench/PlanarQuadDense-v0"}, "not a baseline variant"),
        ({"seed": 1, "goal": [0.0, 0.0]}, "field 'goal'"),
        ({"solved": not rec["solved"]}, "field 'solved'"),
    ]:
        with pytest.raises(ResultsError, match=message):
            validate_record({**rec, **change})
    missing = dict(rec)
    del missing["agent"]
    with pytest.raises(ResultsError, match="missing field 'agent'"):
        validate_record(missing)


def test_import_stays_cheap_and_suite_alias():
    code = "import sys, barc_bench; print('torch' in sys.modules, 'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
    from barc_bench import suite
    from barc_bench.envs import suite as envs_suite

    assert suite.load is envs_suite.load and suite.BENCHMARKING == envs_suite.BENCHMARKING


def test_a_cleanrl_shaped_agent_with_infinite_action_bounds_exports_and_scores(tmp_path):
    """CleanRL's continuous PPO: an ``actor_mean`` Sequential whose env's ClipAction wrapper reports bounds of
    +-inf. Infinite bounds mean no clip on that side; NaN bounds are still refused."""
    import torch
    from torch import nn

    from barc_bench.rl.mlp_file import export_sequential

    torch.manual_seed(0)
    actor_mean = nn.Sequential(nn.Linear(15, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 2))
    inf = np.full(2, np.inf)
    path = export_sequential(actor_mean, tmp_path / "cleanrl.npz", act_low=-inf, act_high=inf)
    policy = load_mlp(path)
    obs = np.random.default_rng(0).normal(size=(4, 15))
    with torch.no_grad():
        want = actor_mean(torch.as_tensor(obs, dtype=torch.float32)).double().numpy()
    np.testing.assert_allclose(policy(obs), want, rtol=1e-5, atol=1e-6)  # unclipped
    assert 0.0 <= barc_bench.evaluate_agent(path, QUAD, 0)["success_rate"] <= 1.0
    arrays = {**load_mlp(path).arrays(), "act_low": np.array([np.nan, -1.0])}
    with pytest.raises(PolicyFileError, match="'act_low' holds NaN"):
        load_mlp(_save(tmp_path / "nan.npz", arrays))
