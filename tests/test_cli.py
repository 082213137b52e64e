"""The command line's conventions: a light start (no torch, mujoco, torchrl, matplotlib or ray for --help and
argument errors), --version, defaults in help, 1-based iterations in printed text, progress lines, log export
(CSV, TensorBoard), pretrained and published policies, and view's fallback without a display."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import barc_bench
from barc_bench.cli import main
from barc_bench.experiment.runner import Run, RunConfig

HEAVY = ("torch", "mujoco", "torchrl", "matplotlib", "ray")
TINY = {"num_envs": 4, "frames_per_iter": 256, "epochs": 1}
REPO = Path(__file__).resolve().parent.parent


def _modules_after(argv: list[str]) -> tuple[int, list[str], str]:
    """(exit code, heavy modules imported, stderr) of ``barc-bench ARGV`` in a fresh interpreter."""
    code = (
        "import json, sys\n"
        "from barc_bench.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as exc:\n"
        "    rc = exc.code\n"
        f"print(json.dumps([rc, sorted(m for m in {HEAVY!r} if m in sys.modules)]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    rc, loaded = json.loads(res.stdout.strip().splitlines()[-1])
    return rc, loaded, res.stderr


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["video", "--help"], ["reproduce", "--help"], ["train"], ["plot"], ["demo", "--seeds", "x"]],
)
def test_help_and_argument_errors_import_nothing_heavy(argv):
    rc, loaded, err = _modules_after(argv)
    assert loaded == [], f"barc-bench {' '.join(argv)} imported {loaded}"
    assert rc == (0 if "--help" in argv else 2)
    if rc:
        assert "error" in err and "Traceback" not in err


def test_version_and_defaults_in_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"barc-bench {barc_bench.__version__}"
    with pytest.raises(SystemExit):
        main(["video", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 480)" in text and "(default: 3)" in text and "(default: sequence)" in text
    assert "(default: None)" not in text and "(default: False)" not in text
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 0,1)" in text and "(default: runs/demo)" in text


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "car"
    r = Run(out, RunConfig(task="barc_bench/Car-v0", curriculum="none", seed=0, max_iters=2, ppo=TINY))
    r.run(progress=False, verbose=False)
    r.close()
    return out


def _rows(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]


def test_printed_iterations_count_from_one(tmp_path, capsys):
    r = Run(tmp_path / "r", RunConfig(task="barc_bench/Car-v0", curriculum="none", seed=0, max_iters=2, ppo=TINY))
    try:
        r.run(progress=False, verbose=True)
    finally:
        r.close()
    out = capsys.readouterr().out
    assert "iteration 1/2: test success" in out and "iteration 2/2: test success" in out
    assert "iteration 0" not in out
    assert [row["iteration"] for row in _rows(tmp_path / "r")] == [0, 1]  # the log stays 0-based


def test_log_csv(run, tmp_path, capsys):
    assert main(["log-csv", str(run)]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    rows = _rows(run)
    assert [int(t["iteration"]) for t in table] == [r["iteration"] for r in rows] == [0, 1]
    for t, r in zip(table, rows, strict=True):
        assert int(t["frames"]) == r["frames"]
        assert float(t["test_success"]) == r["test_success"] and float(t["time/total"]) == r["time"]["total"]
        assert t["solved"] == str(int(r["solved"]))
    assert main(["log-csv", str(run), "--out", str(tmp_path / "log.csv")]) == 0
    assert (tmp_path / "log.csv").read_text().splitlines()[0].startswith("iteration,")
    assert main(["log-csv", str(tmp_path)]) == 2
    assert "no log.jsonl" in capsys.readouterr().err


def test_tensorboard_scalars_per_outer_iteration(tmp_path, capsys):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = tmp_path / "tb"
    argv = ["train", "--task", "barc_bench/Car-v0", "--curriculum", "none", "--seeds", "0-1", "--max-iters", "2"]
    argv += ["--out", str(tmp_path / "runs"), "--ppo", json.dumps(TINY), "--tensorboard", str(tb)]
    assert main(argv) == 0
    assert f"tensorboard: {tb}" in capsys.readouterr().out
    for seed in (0, 1):
        acc = EventAccumulator(str(tb / f"seed{seed}"))
        acc.Reload()
        rows = _rows(tmp_path / "runs" / f"seed{seed}")
        events = acc.Scalars("test_success")
        assert [e.step for e in events] == [1, 2]  # outer iterations done
        assert [e.value for e in events] == pytest.approx([r["test_success"] for r in rows])
        assert [e.value for e in acc.Scalars("frames")] == [r["frames"] for r in rows]
        assert "time/total" in acc.Tags()["scalars"] and "iteration" not in acc.Tags()["scalars"]


def test_tensorboard_missing_is_one_clear_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails as if not installed
    argv = ["train", "--task", "barc_bench/Car-v0", "--curriculum", "none", "--out", str(tmp_path / "r")]
    assert main([*argv, "--tensorboard", str(tmp_path / "tb")]) == 2
    err = capsys.readouterr().err
    assert "pip install 'barc-bench[tensorboard]'" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()  # nothing trained


def test_load_policy_from_a_run_folder_or_a_policy_file(run, tmp_path):
    last = barc_bench.load_policy(run)
    first = barc_bench.load_policy(run / "policies" / "iter_0000.pt")
    assert (last.iteration, first.iteration) == (1, 0)
    assert barc_bench.load_policy(run, 0).sha256 == first.sha256
    obs = np.zeros((1, first.agent.obs_dim))
    assert first.act(obs).shape == (1, first.agent.act_dim)
    stray = tmp_path / "policy.pt"
    stray.write_bytes((run / "policies" / "iter_0000.pt").read_bytes())
    with pytest.raises(ValueError, match="not a policy file of a run folder"):
        barc_bench.load_policy(stray)
    with pytest.raises(FileNotFoundError, match="no such run folder"):
        barc_bench.load_policy(tmp_path / "nothing")
    assert "load_policy" in dir(barc_bench)
    with pytest.raises(AttributeError):
        barc_bench.no_such_name  # noqa: B018


def test_published_runs_are_found_from_the_records():
    from barc_bench.benchmark.published import published_run, solved_verified
    from barc_bench.benchmark.results import latest, read_results

    records = latest(read_results(REPO / "leaderboard" / "results" / "Car.jsonl"))
    rec = next(r for r in records if r["method"] == "barc" and r["seed"] == 1)
    pub = published_run("Car", "barc", 1, board=REPO / "leaderboard")
    assert pub.record == rec and pub.run_dir == REPO / rec["run_dir"] and pub.iteration == rec["evaluated_iteration"]
    best = solved_verified("barc_bench/Car-v0", "barc", board=REPO / "leaderboard")
    assert best is not None and best.verified and best.record["solved"]
    assert best.record["success_rate"] == max(r["success_rate"] for r in records if r["method"] == "barc")
    with pytest.raises(ValueError, match="no published record of barc_bench/Car-v0 barc seed 99; published: "):
        published_run("Car", "barc", 99, board=REPO / "leaderboard")


def test_video_of_a_published_run(tmp_path, capsys):
    out = tmp_path / "pub.mp4"
    argv = ["video", "--published", "Car", "barc", "1", "--board", str(REPO / "leaderboard"), "--out", str(out)]
    assert main([*argv, "--starts", "1", "--max-steps", "3", "--width", "64", "--height", "64"]) == 0
    text = capsys.readouterr().out
    assert "video: published barc_bench/Car-v0 barc seed 1" in text and "verified" in text
    assert "video: start 1/1: stopped (max steps) after 3 steps" in text  # one line per rollout, no TTY
    assert out.is_file() and out.stat().st_size > 0
    assert main(["video", "--out", str(out)]) == 2
    assert "give a run folder or --published" in capsys.readouterr().err


def test_view_without_a_display_writes_a_video(run, tmp_path, monkeypatch, capsys):
    import barc_bench.viz.watch as watch

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    calls = []

    def fake(run_dir, out, iteration=None, starts=3, *rest, **kw):
        calls.append((run_dir, out, iteration, starts))
        Path(out).write_bytes(b"mp4")
        return out, ["time out"] * starts

    monkeypatch.setattr(watch, "write_video", fake)
    assert main(["view", str(run), "--episodes", "2"]) == 0
    captured = capsys.readouterr()
    assert calls == [(str(run), str(run / "view.mp4"), None, 2)]
    assert f"writing a video of the first 2 test starts to {run / 'view.mp4'}" in captured.err
    assert f"view: video {run / 'view.mp4'}" in captured.out


def test_progress_bar_on_a_terminal_lines_otherwise(capsys):
    from barc_bench.progress import Progress

    with Progress(2, "work", enabled=False) as p:
        assert not p.bar
        p.step("start 1/2: success")
        p.say("above")
    assert capsys.readouterr().out == "work: start 1/2: success\nabove\n"
    with Progress(3, "work", enabled=True) as p:  # as on a terminal: the bar goes to stderr, lines to stdout
        assert p.bar
        p.set_total(2)
        p.step("not printed", outcome="success")
        p.say("above the bar")
        p.step()
    captured = capsys.readouterr()
    assert captured.out == "above the bar\n" and "not printed" not in captured.out + captured.err
    assert "2/2" in captured.err and "outcome=success" in captured.err


RUN = str(Path(__file__).resolve().parents[1] / "leaderboard" / "runs" / "Car" / "barc" / "seed0")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["log-csv", RUN, "--out", "{tmp}"], "barc-bench log-csv: error: {tmp}: Is a directory"),
        (["log-csv", RUN, "--out", "/dev/full"], "barc-bench log-csv: error: cannot write its output: No space left"),
        (["video", RUN, "--out", "{tmp}/x.txt"], "--out '{tmp}/x.txt' is not a video file name: end it in one of"),
        (["view", "--task", "barc_bench/Nope-v0"], "barc-bench view: error: unknown task 'barc_bench/Nope-v0'"),
        (["view", "--task", "barc_bench/Car-v0", "--video-out", "v.png"], "--video-out 'v.png' is not a video file"),
    ],
)
def test_bad_output_paths_and_names_end_in_one_line(argv, message, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message.replace("{tmp}", str(tmp_path)) in err and len(err.splitlines()) == 1, err


def test_tensorboard_on_a_file_is_one_line_and_leaves_no_run_folder(tmp_path, capsys):
    (tmp_path / "afile").write_text("mine")
    out = tmp_path / "run"
    argv = ["train", "--task", "barc_bench/Car-v0", "--curriculum", "none", "--seeds", "0", "--out", str(out)]
    assert main([*argv, "--max-iters", "1", "--tensorboard", str(tmp_path / "afile")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("barc-bench train: error: ") and "Not a directory" in err and len(err.splitlines()) == 1
    assert (tmp_path / "afile").read_text() == "mine" and not out.exists()


def test_a_failed_sweep_population_says_why(tmp_path):
    from barc_bench.experiment.sweep import failure_reason

    (tmp_path / "train.out").write_text("training...\n" * 2000 + "barc-bench train: error: PPO epochs must be ...\n\n")
    assert failure_reason(tmp_path) == "barc-bench train: error: PPO epochs must be ..."
    assert failure_reason(tmp_path / "none") == "no train.out"
