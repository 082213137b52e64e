"""Every record of our curricula on the board bound to its training: the chain of end states a run keeps, the
binding ``submit`` and ``publish`` run (first, solving, final and drawn iterations retrained), the thinned folder
the board keeps and the re-checks it allows (``barc_bench/benchmark/binding.py``)."""

import json
import shutil
from pathlib import Path

import pytest
import torch

from barc_bench.benchmark import submit as submit_module
from barc_bench.benchmark.binding import (
    bind,
    check_plan,
    drop_progress,
    escape_odds,
    is_bound,
    keep_for_rechecks,
    read_binding,
)
from barc_bench.benchmark.page import bound_digests
from barc_bench.benchmark.publish import publish_run
from barc_bench.benchmark.results import read_all, read_results
from barc_bench.benchmark.retrain import checkable_iterations, iteration_problems
from barc_bench.benchmark.scoring import evaluate_run
from barc_bench.benchmark.submit import submit
from barc_bench.benchmark.verify import verify
from barc_bench.cli import main
from barc_bench.experiment import checkpoint
from barc_bench.experiment.rundir import read_log
from barc_bench.experiment.runner import Run, RunConfig
from barc_bench.experiment.states import SHARED, has_chain, is_thinned, kept_iterations, load_state, state_path, thin

PPO = {"num_envs": 4, "frames_per_iter": 128, "epochs": 1, "minibatch_size": 64}
CUR = {"ppo_iters": 1, "max_rounds": 2, "n_new": 20, "n_old": 10, "c_pass": 0.0}  # every stage passes: old_starts grows
CFG = dict(task="barc_bench/Car-v0", curriculum="barc", max_iters=4, ppo=PPO, curriculum_config=CUR, threads=1)


def _train(out: Path, seed: int = 0, **kw) -> Path:
    run = Run(out, RunConfig(seed=seed, stop_when_solved=False, **{**CFG, **kw}))
    try:
        run.run(progress=False, verbose=False)
    finally:
        run.close()
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two 4-iteration BaRC car runs (seeds 0 and 1), each with its full chain of end states."""
    root = tmp_path_factory.mktemp("binding")
    return _train(root / "seed0"), _train(root / "seed1", seed=1)


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_a_thinned_folder_reads_back_bit_for_bit_with_old_starts_stored_once(tmp_path, runs):
    run = _copy(runs[0], tmp_path / "run")
    full = {i: load_state(run, i) for i in range(4)}
    lengths = [len(full[i]["curriculum"]["old_starts"]) for i in range(4)]
    assert lengths == sorted(lengths) and lengths[1] > 0, lengths  # the buffer only grows
    before = {i: state_path(run, i).stat().st_size for i in (1, 3)}
    assert thin(run, [1, 3, 7]) == [1, 3] and kept_iterations(run) == [1, 3] and is_thinned(run)
    for i in (1, 3):
        assert checkpoint.load(state_path(run, i), "run")["curriculum"]["old_starts"].shape[0] == 0
        again = load_state(run, i)
        assert again.keys() == full[i].keys()
        assert torch.equal(again["curriculum"]["old_starts"], full[i]["curriculum"]["old_starts"])
        assert torch.equal(again["trainer"]["generator"], full[i]["trainer"]["generator"])
    for i in (1, 3):  # each kept state lost its buffer; the one shared copy holds the largest
        buffer = full[i]["curriculum"]["old_starts"]
        assert state_path(run, i).stat().st_size <= before[i] - buffer.numel() * buffer.element_size() + 512
    shared = checkpoint.load(run / "states" / SHARED, "old-starts")["old_starts"]
    assert torch.equal(shared, full[3]["curriculum"]["old_starts"])
    assert not has_chain(run, 4) and has_chain(runs[0], 4)
    assert has_chain(runs[0], 3)  # one state more than the log has rows (a kill between the two): still a chain


def test_a_drawn_plan_always_holds_the_fixed_points_and_states_its_odds():
    assert check_plan(10, [0, 9], 3, seed=1) == sorted(check_plan(10, [0, 9], 3, seed=1))
    plan = check_plan(10, [0, 9], 3, seed=1)
    assert {0, 9} <= set(plan) and len(plan) == 5
    assert check_plan(5, [0, 4], 9, seed=0) == [0, 1, 2, 3, 4] and escape_odds(5, [0, 4], 9) == 0.0
    assert escape_odds(10, [0, 9], 3) == pytest.approx(1 - 3 / 8)


def test_binding_passes_an_honest_run_and_keeps_what_rechecks_need(tmp_path, runs):
    run = _copy(runs[0], tmp_path / "run")
    lines = []
    problems, summary = bind(run, k=1, seed=0, require_portable=False, say=lines.append)
    assert problems == [] and {0, 3} <= set(summary["checked"]) and len(summary["checked"]) == 3, summary
    assert "retraining iterations" in lines[0] and "escapes with probability 0.50" in lines[0], lines
    kept = keep_for_rechecks(run, summary)
    drawn = [i for i in summary["checked"] if i not in summary["fixed"]][0]
    assert set(kept) == {2, drawn - 1, drawn} - {-1}, (kept, drawn)
    binding = read_binding(run)
    assert binding["rechecks"] == sorted({0, 3, drawn}) and binding["kept_states"] == kept
    assert set(binding["rechecks"]) <= set(checkable_iterations(run, 4))
    assert all(iteration_problems(run, i) == [] for i in binding["rechecks"])
    # the page counts a folder as bound only while it keeps what its re-checks need, and its summary parses
    assert is_bound(run)
    state_path(run, 2).unlink()  # the state the final iteration retrains from
    assert not is_bound(run)
    (run / "states" / "binding.json").write_text('{"rechecks": "all", "iterations": 4}')
    assert not is_bound(run)


def test_binding_refuses_a_run_without_its_chain_or_not_portable(tmp_path, runs):
    run = _copy(runs[0], tmp_path / "run")
    problems, _ = bind(run, k=1, seed=0)
    assert len(problems) == 1 and "not a portable run" in problems[0]
    state_path(run, 2).unlink()
    problems, _ = bind(run, k=1, seed=0, require_portable=False)
    assert "keeps no full chain of end states" in problems[0] and "barc-bench publish" in problems[0]


@pytest.mark.parametrize("case", ["relabelled", "transplanted", "final swapped", "frames forged"])
def test_binding_catches_the_four_forgeries_at_a_fixed_point(tmp_path, runs, case):
    """The board's four ways to put a record on it that its training did not give: each fails at the first or
    the final iteration, which every binding retrains (whatever the draw)."""
    ours, other = runs
    if case == "relabelled":  # seed 0's run relabelled seed 1
        run = _copy(ours, tmp_path / "run")
        cfg = json.loads((run / "config.json").read_text())
        cfg["run"]["seed"] = 1
        (run / "config.json").write_text(json.dumps(cfg))
    elif case == "transplanted":  # a fresh 1-iteration run given another run's solved-looking last iteration
        run = _train(tmp_path / "run", max_iters=1)
        shutil.copyfile(other / "policies" / "iter_0003.pt", run / "policies" / "iter_0000.pt")
        shutil.copyfile(state_path(other, 3), state_path(run, 0))
    elif case == "final swapped":
        run = _copy(ours, tmp_path / "run")
        shutil.copyfile(other / "policies" / "iter_0003.pt", run / "policies" / "iter_0003.pt")
        shutil.copyfile(state_path(other, 3), state_path(run, 3))
    else:  # every logged frame count divided by 10
        run = _copy(ours, tmp_path / "run")
        rows = read_log(run)
        (run / "log.jsonl").write_text("".join(json.dumps({**r, "frames": r["frames"] // 10}) + "\n" for r in rows))
    problems, summary = bind(run, k=0, seed=0, require_portable=False, say=lambda s: None)
    fixed = sorted({0, len(read_log(run)) - 1})
    assert summary["checked"] == fixed
    assert problems and all(p.startswith(tuple(f"iteration {i + 1}:" for i in fixed)) for p in problems), problems


def test_a_splice_in_the_middle_escapes_only_when_not_drawn(tmp_path, runs):
    """A run whose end state 3 was edited and whose iteration 4 was then trained on from it: only iteration 3
    (where the splice went in) fails; a plan that draws it catches the run, one that does not lets it pass, as
    :func:`escape_odds` says."""
    from barc_bench.benchmark.retrain import resume_into

    run = _copy(runs[0], tmp_path / "run")
    state = checkpoint.load(state_path(run, 2), "run")
    key = next(k for k in sorted(state["trainer"]["agent"]) if k.endswith("net.0.weight"))  # a trained weight
    state["trainer"]["agent"][key].add_(1e-3)  # in place: the modules that share this tensor see it too
    checkpoint.save(state_path(run, 2), {k: v for k, v in state.items() if k not in ("format", "kind")}, "run")
    on = tmp_path / "on"  # iteration 4 trained from the edited state
    on.mkdir()
    shutil.copyfile(run / "config.json", on / "config.json")
    (on / "log.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in read_log(run)[:3]))
    shutil.copyfile(state_path(run, 2), on / "checkpoint.pt")
    resume_into(on)
    shutil.copyfile(state_path(on, 3), state_path(run, 3))
    shutil.copyfile(on / "policies" / "iter_0003.pt", run / "policies" / "iter_0003.pt")
    (run / "log.jsonl").write_text((on / "log.jsonl").read_text())
    assert iteration_problems(run, 2) and iteration_problems(run, 3) == [] and iteration_problems(run, 1) == []
    plans = {seed: check_plan(4, [0, 3], 1, seed) for seed in range(20)}
    caught = next(s for s, plan in plans.items() if 2 in plan)
    missed = next(s for s, plan in plans.items() if 2 not in plan)
    problems, _ = bind(run, k=1, seed=caught, require_portable=False, say=lambda s: None)
    assert problems and all(p.startswith("iteration 3:") for p in problems), problems
    problems, _ = bind(run, k=1, seed=missed, require_portable=False, say=lambda s: None)
    assert problems == [] and escape_odds(4, [0, 3], 1) == 0.5


def _portable_run(out: Path) -> Path:
    """A 2-iteration portable quad run (no curriculum: the cheapest run whose every iteration retrains)."""
    args = ["train", "--task", "barc_bench/PlanarQuad-v0", "--curriculum", "none", "--seed", "0", "--out", str(out)]
    args += ["--ppo", json.dumps(PPO), "--curriculum-config", json.dumps({"ppo_iters": 1}), "--max-iters", "2"]
    assert main([*args, "--portable", "--no-stop-when-solved"]) == 0
    return out


def test_submit_binds_a_portable_run_thins_it_and_the_board_rechecks_it(tmp_path, monkeypatch):
    """The whole door: a portable run published into the board with its chain, evaluated, submitted (protocol
    rules aside: tested in test_agents.py), bound, thinned; the page marks it bound, the rotating re-check
    retrains a kept iteration, and an edited kept state fails it."""
    board = tmp_path / "leaderboard"
    (board / "results").mkdir(parents=True)
    src = _portable_run(tmp_path / "train" / "seed0")
    dst = board / "runs" / "mine" / "PlanarQuad" / "none" / "seed0"
    publish_run(src, dst)
    assert has_chain(dst, 2)
    evaluate_run(dst, results_dir=tmp_path / "results")
    monkeypatch.setattr(submit_module, "submission_problems", lambda record, board, root: [])
    lines = []
    assert submit([tmp_path / "results"], board, tmp_path, out=lines.append, sample_seed=0) == 0
    assert any(line.startswith("bind ") for line in lines) and any(line.startswith("added") for line in lines)
    assert any(line.startswith("kept ") for line in lines), lines
    assert kept_iterations(dst) == [0] and read_binding(dst)["rechecks"] == [0, 1]  # the state before the final
    records = read_all(board / "results")
    assert records["PlanarQuad"][0]["run_dir"] == str(dst.relative_to(tmp_path))  # any checkout verifies it
    assert len(bound_digests(records, tmp_path)) == 1
    out = []
    assert verify([board / "results"], tmp_path, out=out.append, retrain_sample=1, records_sample=1, sample_seed=0) == 0
    assert "re-checking 1 of the 1 records bound" in out[0] and out[-1].startswith("ok"), out
    # the record is on the board: submitting it again binds nothing and adds nothing
    lines = []
    assert submit([tmp_path / "results"], board, tmp_path, out=lines.append) == 0
    assert not any(line.startswith("bind ") for line in lines) and "already on the board" in lines[-1], lines
    # a kill after the append, before the thinning (the folder keeps its whole chain, no binding.json): the next
    # submit of the same record binds and thins it, and appends nothing
    publish_run(src, dst)
    assert has_chain(dst, 2) and read_binding(dst) is None
    lines = []
    assert submit([tmp_path / "results"], board, tmp_path, out=lines.append) == 0
    assert any(line.startswith("bind ") for line in lines) and any("already on the board" in x for x in lines)
    assert kept_iterations(dst) == [0] and read_binding(dst)["rechecks"] == [0, 1]
    assert len(read_all(board / "results")["PlanarQuad"]) == 1
    # an edited kept state fails the re-check of the iteration that starts from it (the final)
    state = checkpoint.load(state_path(dst, 0), "run")
    key = next(k for k in sorted(state["trainer"]["agent"]) if k.endswith("net.0.weight"))  # a trained weight
    state["trainer"]["agent"][key].add_(1e-3)  # in place: the modules that share this tensor see it too
    checkpoint.save(state_path(dst, 0), {k: v for k, v in state.items() if k not in ("format", "kind")}, "run")
    out = []
    assert verify([board / "results"], tmp_path, out=out.append, retrain_sample=2, sample_seed=0) == 1, out
    assert out[-1].startswith("FAIL") and "iteration 1: iter_0000.pt: differs" in out[-1], out
    assert "iteration 2: log row 1" in out[-1], out


def test_submit_refuses_an_unbound_run_and_appends_nothing(tmp_path, monkeypatch, runs):
    """A run that is not portable cannot be bound (nobody on another CPU could check it): refused, nothing on
    the board, its folder untouched."""
    board = tmp_path / "leaderboard"
    (board / "results").mkdir(parents=True)
    dst = board / "runs" / "Car" / "barc" / "seed0"
    publish_run(runs[0], dst)
    evaluate_run(dst, results_dir=tmp_path / "results")
    monkeypatch.setattr(submit_module, "submission_problems", lambda record, board, root: [])
    before = sorted(p.name for p in (dst / "states").iterdir())
    lines = []
    assert submit([tmp_path / "results"], board, tmp_path, out=lines.append) == 1
    assert "not bound to its training" in lines[0] and "not a portable run" in lines[0], lines
    assert not (board / "results" / "Car.jsonl").exists()
    assert sorted(p.name for p in (dst / "states").iterdir()) == before
    assert read_results(tmp_path / "results" / "Car.jsonl")


class _Killed(Exception):
    """Stands in for a kill of the publishing process."""


def test_a_killed_binding_goes_on_with_its_draw_and_the_retrain_in_progress(tmp_path, monkeypatch):
    """``bind(resume=True)``, which publishing uses: killed in the middle of a retrain (right after one of its
    between-round checkpoints), it keeps the draw, skips nothing it did not match and goes on from that
    checkpoint; the result is the binding an unbroken call gives (same plan, no problems)."""
    from barc_bench.benchmark import retrain
    from barc_bench.experiment.runner import Population

    # stages that never pass run to their 2-round cap, so every outer iteration checkpoints between rounds
    src = _train(tmp_path / "src", max_iters=2, curriculum_config={**CUR, "c_pass": 1.01})
    run = _copy(src, tmp_path / "run")
    save_open, opened = Population._save_open, []

    def killed_after_checkpoint(self, j):
        save_open(self, j)
        opened.append(j)
        if len(opened) == 2:  # the second outer iteration retrained: iteration 1 matched before it
            raise _Killed

    monkeypatch.setattr(Population, "_save_open", killed_after_checkpoint)
    lines = []
    with pytest.raises(_Killed):
        bind(run, k=None, seed=7, require_portable=False, say=lines.append, resume=True)
    progress = json.loads((run / ".binding" / "progress.json").read_text())
    assert progress["sample_seed"] == 7 and progress["matched"] == [0], progress
    left = run / ".binding" / "iter_0001" / "run" / "checkpoint.pt"
    assert checkpoint.load(left, ("run", "run-open"))["kind"] == "run-open"  # the kill came between two rounds
    monkeypatch.setattr(Population, "_save_open", save_open)

    replayed = []
    replay = retrain._replay

    def counted(out, portable):
        replayed.append((out.parent.name, checkpoint.load(out / "checkpoint.pt", ("run", "run-open"))["kind"]))
        return replay(out, portable)

    monkeypatch.setattr(retrain, "_replay", counted)
    lines = []
    problems, summary = bind(run, k=None, seed=99, require_portable=False, say=lines.append, resume=True)
    assert problems == [] and summary["sample_seed"] == 7 and summary["checked"] == [0, 1], (problems, summary)
    assert "going on from a killed binding: 1 matched" in lines[0], lines
    assert replayed == [("iter_0001", "run-open")], replayed  # iteration 1 not redone, iteration 2 went on
    assert not (run / ".binding" / "iter_0001").exists()  # each retrain folder goes once compared
    drop_progress(run)
    assert not (run / ".binding").exists()


def test_a_binding_starts_over_when_its_folder_changed_or_its_progress_is_unreadable(tmp_path, runs):
    """The progress holds for the folder's contents it was made from (and its sample size): an edited log starts
    the binding over, and the forgery is caught as without progress; so does an unreadable progress file."""
    run = _copy(runs[0], tmp_path / "run")
    progress = run / ".binding" / "progress.json"
    problems, _ = bind(run, k=0, seed=0, require_portable=False, say=lambda s: None, resume=True)
    assert problems == [] and json.loads(progress.read_text())["matched"] == [0, 3]
    rows = read_log(run)
    (run / "log.jsonl").write_text("".join(json.dumps({**r, "frames": r["frames"] // 10}) + "\n" for r in rows))
    lines = []
    problems, _ = bind(run, k=0, seed=0, require_portable=False, say=lines.append, resume=True)
    assert "other contents of the folder" in lines[0] and problems, (lines, problems)
    assert json.loads(progress.read_text())["matched"] == []  # nothing of the forged run matched
    progress.write_text("{not json")
    lines = []
    bind(run, k=0, seed=0, require_portable=False, say=lines.append, resume=True)
    assert "unreadable" in lines[0] and "starting over" in lines[0], lines
