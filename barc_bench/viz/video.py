"""Rollout videos of a run's deterministic policy (``barc-bench video``): offscreen MuJoCo rendering (EGL
when headless) of one rollout per start, written with mediapy at 1 / control_dt frames per s.

Starts: the first ``starts`` test starts of the task (car: "behind the goal", a camera framing the path and
the goal pose as an arrow; quad: its single start, rangefinder rays drawn). A rollout is the start frame plus
one frame per control step until the episode ends (goal, failure) or the horizon / ``max_steps``, with a
fading trail and a two-line caption: the policy's iteration (counted from 1), the start (from 1), the step,
the outcome and the return, then a legend of the colours. Rollouts play one after another (``pause`` copies
of a rollout's last frame between them) or side by side in a grid; the video's last frame is held for
``hold`` s, so a short rollout (a crash after 12 steps) does not end before it can be seen.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from barc_bench.kindbase import task_kind


@dataclass
class Rollouts:
    frames: list[np.ndarray]  # (H, W, 3) uint8 each, pauses included
    steps: list[int]  # control steps of each rollout
    success: list[bool]
    fps: float


LAYOUTS = ("sequence", "grid")
TRAIL = 150  # past positions drawn, fading
HOLD = 1.0  # s the video's last frame is held
RolloutDone = Callable[[int, int, int, str], object]  # (start index from 0, starts, steps, outcome)


def set_ffmpeg() -> None:
    """Point mediapy at the ffmpeg binary shipped by imageio-ffmpeg (no system ffmpeg needed)."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


def caption(frame: np.ndarray, text: str, legend: str = "") -> np.ndarray:
    """``frame`` with ``text`` (and a smaller grey ``legend`` line below it) on a dark band at the top."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    size = max(12, frame.shape[0] // 30)
    small = max(10, size * 3 // 4)
    font, font_small = _font(size), _font(small)
    band = size + 8 + (small + 4 if legend else 0)
    draw.rectangle([0, 0, frame.shape[1], band], fill=(20, 20, 20))
    draw.text((6, 3), text, fill=(255, 255, 255), font=font)
    if legend:
        draw.text((6, size + 7), legend, fill=(190, 190, 190), font=font_small)
    return np.asarray(img)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def _episode(env, policy, state, seed: int, horizon: int):
    """One deterministic rollout: (full physics states, curriculum states, rewards, success, failure)."""
    inner = env.unwrapped
    obs, _ = env.reset(seed=seed, options={"state": state})
    full, cs, rewards = [inner.sim.physics.state[0].copy()], [inner.curriculum_state()], []
    ok = failed = False
    for _ in range(horizon):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs[None])[0])
        full.append(inner.sim.physics.state[0].copy())
        cs.append(inner.curriculum_state())
        rewards.append(reward)
        ok, failed = bool(info["is_success"]), bool(info["is_failure"])
        if terminated or truncated:
            break
    return np.array(full), np.array(cs), np.array(rewards), ok, failed


class FilePolicy:
    """A ``barc-bench-mlp-v1`` policy file (an outside agent's, or an exported run's) on a task's protocol
    seed, shaped like a run's loaded policy for the video: ``act``, ``spec``, ``goal``, the seed."""

    def __init__(self, path: str | Path, task: str, seed: int):
        from barc_bench.rl.mlp_file import load_mlp
        from barc_bench.spec import goal_for_seed, load_spec

        self.spec = load_spec(task)
        self.goal = goal_for_seed(self.spec, seed)
        self.mlp = load_mlp(path)
        self.iteration = None
        self.config = {"run": {"seed": seed}}
        self.name = Path(path).name

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.mlp(np.asarray(obs, dtype=np.float64))


def render_rollouts(
    run_dir: str | Path | FilePolicy,
    starts: int = 3,
    iteration: int | None = None,
    width: int = 480,
    height: int = 480,
    max_steps: int | None = None,
    pause: int = 5,
    camera: str | None = None,
    layout: str = "sequence",
    hold: float = HOLD,
    on_rollout: RolloutDone | None = None,
) -> Rollouts:
    """Frames of deterministic rollouts of the run's policy from its first ``starts`` test starts.

    Each rollout is first simulated, then drawn: the car with a top-down camera that frames its whole path
    and the goal (unless ``camera`` names one of the model's cameras), the goal pose as a green arrow; both
    tasks with a fading trail of the path and a caption (start index, step, success / failure / running,
    return so far). ``layout``: "sequence" plays the rollouts one after another (``pause`` frames between),
    "grid" plays them side by side in tiles of ``width`` x ``height``. The last frame is held for ``hold`` s.
    ``on_rollout(i, starts, steps, outcome)`` is called after each rollout is drawn (progress)."""
    import gymnasium as gym

    from barc_bench.experiment.rundir import load_policy

    _check_video_args(starts, layout, hold)
    policy = run_dir if isinstance(run_dir, FilePolicy) else load_policy(run_dir, iteration)
    spec = policy.spec
    env = gym.make(spec.id, render_mode="rgb_array", width=width, height=height, goal=policy.goal, camera=camera)
    clips: list[list[np.ndarray]] = []
    steps, success = [], []
    try:
        inner = env.unwrapped
        task = inner.task
        renderer = inner.renderer()
        horizon = spec["time"]["horizon"] if max_steps is None else min(max_steps, spec["time"]["horizon"])
        seed, chosen = int(policy.config["run"]["seed"]), inner.test_starts()[:starts]
        legend = task_kind(spec).legend
        for i, state in enumerate(chosen):
            full, cs, rewards, ok, failed = _episode(env, policy, state, seed + i, horizon)
            framing = None if camera is not None else task.video_framing(cs)
            renderer.free_camera = None
            if framing is not None:
                renderer.frame(*framing)
            renderer.extra = task.video_decorations()
            cut = len(full) - 1 < spec["time"]["horizon"] and not (ok or failed)  # stopped by max_steps
            outcome = "success" if ok else "failure" if failed else "stopped (max steps)" if cut else "time out"
            what = policy.name if policy.iteration is None else f"iteration {policy.iteration + 1}"
            head = f"{what}  start {i + 1}/{len(chosen)}"
            clip = _draw(task, renderer, full, cs, rewards, outcome, head, horizon, legend)
            clips.append(clip)
            steps.append(len(full) - 1)
            success.append(ok)
            if on_rollout is not None:
                on_rollout(i, len(chosen), len(full) - 1, outcome)
        fps = 1.0 / spec["time"]["control_dt"]
    finally:
        env.close()
    frames = _layout(clips, layout, pause)
    frames += [frames[-1]] * int(round(hold * fps))
    return Rollouts(frames, steps, success, fps)


def _check_video_args(starts: int, layout: str, hold: float) -> None:
    if starts < 1:
        raise ValueError(f"starts must be >= 1, got {starts}")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if hold < 0:
        raise ValueError(f"hold must be >= 0 s, got {hold}")


def _draw(task, renderer, full, cs, rewards, outcome: str, head: str, horizon: int, legend: str) -> list[np.ndarray]:
    """The frames of one simulated rollout: each state with the fading trail of its path and its caption."""
    points = np.array([task.world_point(c) for c in cs])
    clip = []
    for t in range(len(full)):
        past = points[max(0, t - TRAIL) : t + 1]
        alpha = np.linspace(0.15, 0.9, len(past))
        trail = [("sphere", p, 0.025, [0.95, 0.55, 0.1, a]) for p, a in zip(past, alpha, strict=True)]
        status = "running" if t < len(full) - 1 else outcome
        text = f"{head}  step {t}/{horizon}  {status}  return {rewards[:t].sum():.1f}"
        frame = task.render(renderer, full[t]) if not trail else renderer.render(full[t], extra=trail, **_mocap(task))
        clip.append(caption(frame, text, legend))
    return clip


def _mocap(task) -> dict:
    """The mocap pose a task's own render would set (the car's goal marker)."""
    if task.goal is not None:
        half = task.goal[0] / 2
        return {"mocap_quat": [np.cos(half), 0.0, 0.0, np.sin(half)]}
    return {}


def _layout(clips: list[list[np.ndarray]], layout: str, pause: int) -> list[np.ndarray]:
    if layout == "sequence":
        frames: list[np.ndarray] = []
        for i, clip in enumerate(clips):
            if i:
                frames += [frames[-1]] * pause
            frames += clip
        return frames
    n = len(clips)
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    length = max(len(c) for c in clips) + pause
    h, w, _ = clips[0][0].shape
    blank = np.zeros((h, w, 3), dtype=np.uint8)
    frames = []
    for t in range(length):
        tiles = [c[min(t, len(c) - 1)] for c in clips] + [blank] * (rows * cols - n)
        frames.append(np.vstack([np.hstack(tiles[r * cols : (r + 1) * cols]) for r in range(rows)]))
    return frames


def render_video(
    run_dir: str | Path | FilePolicy,
    out_mp4: str | Path,
    starts: int = 3,
    iteration: int | None = None,
    width: int = 480,
    height: int = 480,
    max_steps: int | None = None,
    pause: int = 5,
    camera: str | None = None,
    layout: str = "sequence",
    hold: float = HOLD,
    on_rollout: RolloutDone | None = None,
) -> Path:
    """Write the rollouts of :func:`render_rollouts` to ``out_mp4`` (H.264); returns the path."""
    import mediapy

    if width < 2 or height < 2:
        raise ValueError(f"video width and height must be at least 2 pixels, got {width}x{height}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}")
    if Path(out_mp4).is_dir():
        raise ValueError(
            f"{out_mp4} is a folder; --out takes the video's file name, e.g. {Path(out_mp4) / 'rollouts.mp4'}"
        )
    if width % 2 or height % 2:
        raise ValueError(f"video width and height must be even (H.264), got {width}x{height}")
    rollouts = render_rollouts(
        run_dir, starts, iteration, width, height, max_steps, pause, camera, layout, hold, on_rollout
    )
    set_ffmpeg()
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(out, rollouts.frames, fps=rollouts.fps)
    return out
