"""Watching a policy: a rollout video with progress output (``barc-bench video``, the demo, and ``view``
without a display), and MuJoCo's passive viewer in real time (``barc-bench view``)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any


def write_video(
    run_dir: Any,
    out: str,
    iteration: int | None = None,
    starts: int = 3,
    width: int = 480,
    height: int = 480,
    max_steps: int | None = None,
    camera: str | None = None,
    layout: str = "sequence",
    say_prefix: str = "video",
) -> tuple[str, list[str]]:
    """Render ``run_dir``'s rollouts to ``out`` with progress (a bar on a terminal, a line per rollout
    otherwise); returns the path and each rollout's outcome."""
    from barc_bench.progress import Progress
    from barc_bench.viz.video import render_video

    outcomes: list[str] = []
    with Progress(starts, say_prefix, unit="rollout") as bar:
        if not bar.bar:
            print(f"{say_prefix}: rendering {run_dir} to {out} ...", flush=True)

        def done(i: int, n: int, steps: int, outcome: str) -> None:
            outcomes.append(outcome)
            bar.set_total(n)
            bar.step(f"start {i + 1}/{n}: {outcome} after {steps} steps", outcome=outcome)

        path = render_video(
            run_dir,
            out,
            starts=starts,
            iteration=iteration,
            width=width,
            height=height,
            max_steps=max_steps,
            camera=camera,
            layout=layout,
            on_rollout=done,
        )
    return str(path), outcomes


VIDEO_SUFFIXES = (".mp4", ".gif", ".webm", ".mkv", ".avi", ".mov")  # what ffmpeg writes from the file name


def video_suffix(out: str, flag: str = "--out") -> str:
    """The suffix of video file ``out``; ValueError unless ffmpeg can tell the format from it."""
    if Path(out).is_dir():
        raise ValueError(f"{out} is a folder; {flag} takes the video's file name, e.g. {Path(out) / 'rollouts.mp4'}")
    suffix = Path(out).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"{flag} {out!r} is not a video file name: end it in one of {list(VIDEO_SUFFIXES)}")
    return suffix


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(run_dir: str | None, task: str | None, iteration: int | None, episodes: int, video_out: str | None) -> int:
    """Watch ``run_dir``'s policy (or a random policy on ``task``) from the first test starts in MuJoCo's
    viewer; without a display, write a video of the run instead (a random policy: exit status 2)."""
    if (run_dir is None) == (task is None):
        raise ValueError("give a run folder or --task ID (one of them)")
    if task is not None:
        from barc_bench.spec import load_spec

        load_spec(task)  # an unknown id fails here, naming the known ones, display or not
    if video_out is not None:
        video_suffix(video_out, "--video-out")
    if has_display():
        return _watch(run_dir, task, iteration, episodes)
    if run_dir is None:
        print(
            "barc-bench view: no display on this machine (DISPLAY and WAYLAND_DISPLAY are unset); "
            "`barc-bench video RUN_DIR --out FILE.mp4` renders a run offscreen instead",
            file=sys.stderr,
        )
        return 2
    out = Path(video_out or Path(run_dir) / "view.mp4")
    print(
        f"view: no display on this machine (DISPLAY and WAYLAND_DISPLAY are unset); writing a video of "
        f"the first {episodes} test starts to {out} instead",
        file=sys.stderr,
    )
    path, _ = write_video(run_dir, str(out), iteration, episodes)
    print(f"view: video {path}")
    return 0


def _watch(run_dir: str | None, task: str | None, iteration: int | None, episodes: int) -> int:
    """The passive viewer, one control step per ``control_dt`` of wall time."""
    import mujoco.viewer
    import numpy as np

    import barc_bench

    if run_dir:
        from barc_bench.experiment.rundir import load_policy

        policy = load_policy(run_dir, iteration)
        env, act = barc_bench.make(policy.spec.id, goal=policy.goal), lambda obs: policy.act(obs[None])[0]
    else:
        env = barc_bench.make(task)
        act = lambda obs: env.action_space.sample()  # noqa: E731
    inner = env.unwrapped
    model, dt = inner.sim.physics.model, inner.spec_data["time"]["control_dt"]
    data = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        for i, state in enumerate(inner.test_starts()[:episodes]):
            obs, _ = env.reset(seed=i, options={"state": state})
            done = False
            while viewer.is_running() and not done:
                t0 = time.perf_counter()
                obs, _, terminated, truncated, _ = env.step(act(obs))
                done = terminated or truncated
                state = np.asarray(inner.sim.physics.state[0])
                mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                mujoco.mj_forward(model, data)
                viewer.sync()
                time.sleep(max(0.0, dt - (time.perf_counter() - t0)))
    env.close()
    return 0
