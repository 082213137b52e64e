"""Rollout videos of a run's deterministic policy (``barc-bench video``): offscreen MuJoCo rendering (EGL
when headless) of one rollout per start, concatenated, written with mediapy at 1 / control_dt frames per s.

Starts: the first ``starts`` test starts of the task (car: "behind the goal", goal pose drawn; quad: its
single start, rangefinder rays drawn). A rollout is the start frame plus one frame per control step until
the episode ends (goal, failure) or the horizon / ``max_steps``; ``pause`` copies of a rollout's last frame
separate it from the next one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Rollouts:
    frames: list[np.ndarray]  # (H, W, 3) uint8 each, pauses included
    steps: list[int]  # control steps of each rollout
    success: list[bool]
    fps: float


def set_ffmpeg() -> None:
    """Point mediapy at the ffmpeg binary shipped by imageio-ffmpeg (no system ffmpeg needed)."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


def render_rollouts(run_dir: str | Path, starts: int = 3, iteration: int | None = None, width: int = 480,
                    height: int = 480, max_steps: int | None = None, pause: int = 5,
                    camera: str | None = None) -> Rollouts:
    """Frames of deterministic rollouts of the run's policy from its first ``starts`` test starts."""
    import gymnasium as gym

    from barc_bench.evaluation import load_policy

    if starts < 1:
        raise ValueError(f"starts must be >= 1, got {starts}")
    policy = load_policy(run_dir, iteration)
    spec = policy.spec
    env = gym.make(spec.id, render_mode="rgb_array", width=width, height=height, goal=policy.goal, camera=camera)
    frames: list[np.ndarray] = []
    steps, success = [], []
    try:
        inner = env.unwrapped
        horizon = spec["time"]["horizon"] if max_steps is None else min(max_steps, spec["time"]["horizon"])
        chosen = inner.test_starts()[:starts]
        seed = int(policy.config["run"]["seed"])
        for i, state in enumerate(chosen):
            if i:
                frames += [frames[-1]] * pause
            obs, _ = env.reset(seed=seed + i, options={"state": state})
            frames.append(env.render())
            n, ok = 0, False
            for n in range(1, horizon + 1):  # noqa: B007  (n is the step count after the loop)
                obs, _, terminated, truncated, info = env.step(policy.act(obs[None])[0])
                frames.append(env.render())
                ok = info["is_success"]
                if terminated or truncated:
                    break
            steps.append(n)
            success.append(bool(ok))
        fps = 1.0 / spec["time"]["control_dt"]
    finally:
        env.close()
    return Rollouts(frames, steps, success, fps)


def render_video(run_dir: str | Path, out_mp4: str | Path, starts: int = 3, iteration: int | None = None,
                 width: int = 480, height: int = 480, max_steps: int | None = None, pause: int = 5,
                 camera: str | None = None) -> Path:
    """Write the rollouts of :func:`render_rollouts` to ``out_mp4`` (H.264); returns the path."""
    import mediapy

    if width % 2 or height % 2:
        raise ValueError(f"video width and height must be even (H.264), got {width}x{height}")
    rollouts = render_rollouts(run_dir, starts, iteration, width, height, max_steps, pause, camera)
    set_ffmpeg()
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(out, rollouts.frames, fps=rollouts.fps)
    return out
