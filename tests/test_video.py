"""Rollout videos: offscreen rendering of a tiny run's deterministic policy, read back with mediapy."""

from pathlib import Path

import mediapy
import numpy as np
import pytest

import barc_bench  # noqa: F401
from barc_bench.benchmark.protocol import protocol_starts
from barc_bench.cli import main
from barc_bench.experiment.rundir import load_policy
from barc_bench.experiment.runner import Run, RunConfig
from barc_bench.rl.rollouts import evaluate
from barc_bench.viz.video import HOLD, render_rollouts, render_video, set_ffmpeg

SIZE = 96
HELD = int(round(HOLD * 10))  # frames of the held last frame at the car's and quad's 10 frames per s
GOAL_GREEN = (0.1, 0.75, 0.2)  # car.xml's goal material


def _green(frame: np.ndarray) -> np.ndarray:
    """Pixels of the goal's green (disc, heading bar and arrow), lit or not: green well above red and blue."""
    f = frame.astype(int)
    return (f[..., 1] > 90) & (f[..., 1] > f[..., 0] + 50) & (f[..., 1] > f[..., 2] + 50)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for name, task in (("car", "barc_bench/Car-v0"), ("quad", "barc_bench/PlanarQuad-v0")):
        run = Run(
            root / name,
            RunConfig(
                task=task,
                curriculum="none",
                seed=0,
                max_iters=1,
                ppo={"num_envs": 4, "frames_per_iter": 256, "epochs": 1},
                curriculum_config={"ppo_iters": 1},
            ),
        )
        run.run(progress=False, verbose=False)
        run.close()
        out[name] = root / name
    return out


def _expected_frames(run_dir: Path, k: int, max_steps: int, pause: int) -> int:
    """Start frame + one per step of each rollout (from the protocol's own evaluation), pauses between, the
    last frame held."""
    policy = load_policy(run_dir)
    starts, _ = protocol_starts(policy.spec, policy.goal)
    lengths = evaluate(policy.act, policy.spec, starts[:k], goal=policy.goal, seed=0).lengths
    return int(np.minimum(lengths, max_steps).sum()) + len(lengths) + pause * (len(lengths) - 1) + HELD


def _read(path: Path):
    set_ffmpeg()
    return mediapy.read_video(path)


def test_car_video_frames_and_size(runs, tmp_path):
    out = render_video(runs["car"], tmp_path / "car.mp4", starts=2, width=SIZE, height=SIZE, max_steps=8, pause=3)
    video = _read(out)
    assert video.shape == (_expected_frames(runs["car"], 2, 8, 3), SIZE, SIZE, 3)
    assert video.metadata.fps == pytest.approx(10.0)
    assert video.std() > 5  # not a blank frame


def test_quad_video_has_its_single_start(runs, tmp_path):
    out = tmp_path / "quad.mp4"
    assert (
        main(
            [
                "video",
                str(runs["quad"]),
                "--out",
                str(out),
                "--starts",
                "3",
                "--width",
                str(SIZE),
                "--height",
                str(SIZE),
                "--max-steps",
                "200",
            ]
        )
        == 0
    )
    video = _read(out)
    assert video.shape == (_expected_frames(runs["quad"], 3, 200, 5), SIZE, SIZE, 3)


def test_odd_size_rejected(runs, tmp_path):
    with pytest.raises(ValueError, match="even"):
        render_video(runs["quad"], tmp_path / "x.mp4", width=95, height=96)


def test_grid_layout_tiles_rollouts_with_captions_and_a_framing_camera(runs, tmp_path):
    grid = render_rollouts(runs["car"], starts=3, width=SIZE, height=SIZE, max_steps=6, layout="grid", pause=2)
    frames = np.stack(grid.frames)
    assert frames.shape[1:] == (2 * SIZE, 2 * SIZE, 3)  # 3 rollouts in a 2 x 2 grid
    assert len(frames) == max(grid.steps) + 1 + 2 + HELD
    assert np.all(frames[:, 2 * SIZE - 4 :, SIZE:] == 0)  # the fourth tile is blank
    band = frames[0, :4, :SIZE].astype(int)  # the caption band of the first tile is dark
    assert band.mean() < 60
    # the car's default camera frames the path: it differs from the model's fixed top camera
    fixed = render_rollouts(runs["car"], starts=1, width=SIZE, height=SIZE, max_steps=2, camera="top")
    framed = render_rollouts(runs["car"], starts=1, width=SIZE, height=SIZE, max_steps=2)
    assert np.abs(fixed.frames[0][20:].astype(int) - framed.frames[0][20:].astype(int)).mean() > 5
    with pytest.raises(ValueError, match="layout"):
        render_rollouts(runs["car"], starts=1, layout="mosaic")


def test_view_without_a_display_says_so(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "--task", "barc_bench/Car-v0"]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "Traceback" not in err


def test_last_frame_is_held_and_the_goal_is_in_every_frame(runs):
    """A short rollout does not end at once: its last frame is repeated for HOLD s. The car's framing camera
    keeps the goal (green disc and arrow) in frame from the first frame to the last, also in a frame that is
    narrower than it is tall."""
    done = []
    clip = render_rollouts(
        runs["car"], starts=2, width=SIZE, height=SIZE, max_steps=12, on_rollout=lambda *a: done.append(a)
    )
    frames = np.stack(clip.frames)
    assert len(frames) == sum(clip.steps) + 2 + 5 + HELD
    assert all((f == frames[-1]).all() for f in frames[-HELD - 1 :])
    assert not (frames[-HELD - 2] == frames[-1]).all()  # the hold starts at the end
    body = frames[:, SIZE // 4 :]  # below the caption
    assert all(_green(f).sum() >= 4 for f in body), [int(_green(f).sum()) for f in body]
    assert [(i, n) for i, n, _, _ in done] == [(0, 2), (1, 2)]
    assert [s for _, _, s, _ in done] == clip.steps
    assert all(o in ("success", "failure", "time out", "stopped (max steps)") for *_, o in done)
    narrow = render_rollouts(runs["car"], starts=1, width=48, height=SIZE, max_steps=12, hold=0)
    assert len(narrow.frames) == narrow.steps[0] + 1
    assert all(_green(f[SIZE // 4 :]).sum() >= 2 for f in narrow.frames)
    with pytest.raises(ValueError, match="hold"):
        render_rollouts(runs["car"], starts=1, hold=-1)


def test_caption_has_a_legend_line():
    from barc_bench.spec import KINDS
    from barc_bench.viz.video import caption

    blank = np.full((240, 240, 3), 255, dtype=np.uint8)
    one = caption(blank, "iteration 1  start 1/3")
    two = caption(blank, "iteration 1  start 1/3", KINDS["car"].legend)
    dark = lambda f: int((f.max(axis=-1) < 40).any(axis=1).sum())  # noqa: E731  rows of the dark band
    assert dark(two) > dark(one) > 0
    legend_rows = two[dark(one) + 1 : dark(two)]
    assert ((legend_rows > 120) & (legend_rows < 230)).any()  # grey legend text in the band's second line
    assert all(k.legend for k in KINDS.values())


def test_a_policy_file_renders_on_its_task_and_seed(tmp_path, capsys):
    """``barc-bench video POLICY.npz --task ID --seed K``: any barc-bench-mlp-v1 file (an outside agent's)
    rolls out from the seed's test starts; a policy file without its task and seed is one line of error."""
    import torch
    from torch import nn

    from barc_bench.rl.mlp_file import export_sequential

    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(6, 16), nn.Tanh(), nn.Linear(16, 2))
    policy = export_sequential(net, tmp_path / "agent.npz", act_low=-np.ones(2), act_high=np.ones(2))
    out = tmp_path / "agent.mp4"
    args = ["video", str(policy), "--out", str(out), "--starts", "2", "--width", str(SIZE), "--height", str(SIZE)]
    assert main([*args, "--task", "barc_bench/Car-v0", "--seed", "1", "--max-steps", "20"]) == 0
    video = _read(out)
    assert video.shape[1:] == (SIZE, SIZE, 3) and len(video) >= 2 * 20
    assert main(args) == 2 and "give --task and --seed" in capsys.readouterr().err
