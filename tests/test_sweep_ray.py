"""The Ray launcher: a sweep through a local Ray instance (2 CPUs) writes the folders the local launcher
writes, and a worker killed mid-run is retried and resumes; the sweep still completes."""

import json
import os
import signal
import subprocess
import sys
import time

from barc_bench.experiment.runner import strip_timing

TINY = [
    "--ppo",
    json.dumps({"num_envs": 4, "frames_per_iter": 128, "epochs": 1, "minibatch_size": 64}),
    "--curriculum-config",
    json.dumps({"ppo_iters": 1}),
    "--threads",
    "1",
    "--no-stop-when-solved",
]
TASKS = ["barc_bench/Car-v0", "barc_bench/PlanarQuad-v0"]
FOLDERS = [f"{t}/none/seed{s}" for t in ("Car", "PlanarQuad") for s in (0, 1)]


def _sweep(out, launcher, iters, **kw):
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "sweep",
        "--tasks",
        *TASKS,
        "--curricula",
        "none",
        "--seeds",
        "0-1",
        "--workers",
        "2",
        "--launcher",
        launcher,
        "--out",
        str(out),
        "--max-iters",
        str(iters),
        *TINY,
    ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def _rows(folder):
    path = folder / "log.jsonl"
    return [strip_timing(json.loads(line)) for line in path.read_text().splitlines()] if path.is_file() else []


def test_ray_sweep_equals_local_and_survives_a_killed_worker(tmp_path):
    local = _sweep(tmp_path / "local", "local", 2)
    out, _ = local.communicate(timeout=600)
    assert local.returncode == 0, out
    expected = {f: _rows(tmp_path / "local" / f) for f in FOLDERS}
    assert all(len(rows) == 2 for rows in expected.values())

    proc = _sweep(tmp_path / "ray", "ray", 2)
    events = tmp_path / "ray" / "Car" / "none" / "sweep.jsonl"
    deadline, killed = time.time() + 300, None
    while time.time() < deadline and proc.poll() is None and killed is None:
        if events.is_file() and _rows(tmp_path / "ray" / "Car" / "none" / "seed0"):
            worker = next(
                json.loads(line)["pid"]
                for line in events.read_text().splitlines()
                if json.loads(line)["state"] == "running"
            )
            os.kill(worker, signal.SIGKILL)  # the Ray worker running the Car population, mid-run
            killed = worker
        time.sleep(0.05)
    out, _ = proc.communicate(timeout=600)
    assert killed is not None, "the Car population finished before a worker could be killed:\n" + out
    assert proc.returncode == 0, out
    assert "submitted:" in out and "running:" in out and "done:" in out
    states = [json.loads(line)["state"] for line in events.read_text().splitlines()]
    assert states.count("running") == 2 and states[-1] == "done"  # retried once, then finished
    assert {f: _rows(tmp_path / "ray" / f) for f in FOLDERS} == expected
