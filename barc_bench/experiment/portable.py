"""Portable training: the same training bits on any x86-64 CPU, so ``verify --retrain`` holds across machines.

By default, training runs float32 torch kernels that the libraries choose by CPU: MKL's GEMM branch (AVX2,
AVX-512, ...), ATen's vectorized kernels (``ATEN_CPU_CAPABILITY``) and NumPy's SIMD dispatch (its float64
``sin``/``cos`` use SVML kernels on AVX-512). A run trained on an Intel Xeon then does not retrain bit for bit
on an AMD EPYC. A *portable* run pins each choice before the libraries load:

- ``MKL_CBWR=COMPATIBLE``: MKL's conditional-numerical-reproducibility branch that gives the same results on
  every x86-64 CPU;
- ``ATEN_CPU_CAPABILITY=default``: ATen's non-vectorized kernels;
- ``NPY_DISABLE_CPU_FEATURES``: every SIMD target NumPy dispatches to above its baseline (:data:`NPY_TARGETS`);
- one thread (torch, MKL, OpenMP, MuJoCo), since reduction orders follow the thread count.

What stays machine-dependent: the C library's ``libm`` (glibc picks FMA variants of ``sin``, ``exp``, ...), which
MuJoCo and scalar kernels call. Portable runs are bit-identical on x86-64 CPUs with AVX2 and FMA, the same
limit as the protocol evaluation (docs/leaderboard.md, "Same numbers on every machine").

These settings are read once, when torch, MKL and NumPy load, so a portable run is a process started with
:func:`pinned_env`; ``barc-bench train --portable`` re-executes itself that way, and :func:`problems` lets the
runner refuse to train a portable config in a process that is not pinned.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

# NumPy's dispatch targets above the x86-64 wheels' X86_V2 baseline (numpy._core._multiarray_umath.__cpu_dispatch__)
NPY_TARGETS = ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR")
PINNED = {
    "MKL_CBWR": "COMPATIBLE",
    "ATEN_CPU_CAPABILITY": "default",
    "NPY_DISABLE_CPU_FEATURES": " ".join(NPY_TARGETS),
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}


def pinned_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with the portable settings."""
    return {**(dict(os.environ) if base is None else base), **PINNED}


def problems() -> list[str]:
    """Why this process cannot train a portable run (empty when it can): a setting missing from its
    environment, or a library that loaded with another choice."""
    out = [f"{k}={os.environ.get(k)!r} (needs {v!r})" for k, v in PINNED.items() if os.environ.get(k) != v]
    import torch

    capability = torch.backends.cpu.get_cpu_capability()
    if capability != "DEFAULT":
        out.append(f"torch loaded with CPU capability {capability} (needs DEFAULT)")
    from numpy._core._multiarray_umath import __cpu_features__

    on = [t for t in NPY_TARGETS if __cpu_features__.get(t)]
    if on:
        out.append(f"NumPy dispatches to {', '.join(on)}")
    return out


def stored_portable(outs: Sequence[str | Path]) -> bool:
    """Whether a run folder to resume was started as a portable run (its config.json says so)."""
    for out in outs:
        try:
            if json.loads((Path(out) / "config.json").read_text())["run"].get("portable"):
                return True
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            continue  # no or malformed config: the runner names the problem
    return False


def rerun_pinned(argv: list[str]) -> int:
    """Run ``barc-bench argv`` again in a process started with the portable settings: replace this process
    when it is that ``barc-bench`` command itself, else wait for a child (the CLI's main() called from Python)."""
    cmd = [sys.executable, "-m", "barc_bench.cli", *argv]
    sys.stdout.flush()
    sys.stderr.flush()
    if sys.argv[1:] == argv:
        os.execve(sys.executable, cmd, pinned_env())
    return subprocess.call(cmd, env=pinned_env())
