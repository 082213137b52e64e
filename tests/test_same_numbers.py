"""The protocol's evaluation gives the same bits under every CPU-feature setting this machine can emulate.

Each setting runs ``barc-bench verify`` in a subprocess over a sample of committed records (quad records,
whose return amplifies the last bit of every action, and car records, nominal and disturbed), with torch's
ATen kernels, MKL's code branch or NumPy's SIMD dispatch forced down to another processor's. Every record must
re-derive exactly (verify has no tolerance), which is the nearest one machine gets to running on another CPU.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from barc_bench.benchmark.results import encode, latest, read_results

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "leaderboard" / "results"


def _cpu_flags() -> set[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _numpy_dispatch_found() -> list[str]:
    """NumPy's dispatched SIMD targets that this CPU runs (NPY_DISABLE_CPU_FEATURES takes their names)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]


KNOBS = ("ATEN_CPU_CAPABILITY", "MKL_CBWR", "NPY_DISABLE_CPU_FEATURES")


def _native() -> dict[str, str]:
    """This process's environment without the CPU-feature knobs (the suite itself may run under one)."""
    return {k: v for k, v in os.environ.items() if k not in KNOBS}


def emulated_settings() -> list[tuple[str, dict[str, str]]]:
    """(name, environment) of every CPU-feature setting this machine can emulate besides its own."""
    flags = _cpu_flags()
    avx512 = {"avx512f", "avx512bw", "avx512vl", "avx512dq"} <= flags
    out = [("ATEN_CPU_CAPABILITY=default", {"ATEN_CPU_CAPABILITY": "default"})]
    if "avx2" in flags:
        out.append(("ATEN_CPU_CAPABILITY=avx2", {"ATEN_CPU_CAPABILITY": "avx2"}))
    if avx512:
        out.append(("ATEN_CPU_CAPABILITY=avx512", {"ATEN_CPU_CAPABILITY": "avx512"}))
    branches = ["COMPATIBLE", "SSE4_2"] + (["AVX"] if "avx" in flags else []) + (["AVX2"] if "avx2" in flags else [])
    branches += ["AVX512"] if avx512 else []
    out += [(f"MKL_CBWR={b}", {"MKL_CBWR": b}) for b in branches]
    found = _numpy_dispatch_found()
    if found:
        out.append((f"NPY_DISABLE_CPU_FEATURES={' '.join(found)}", {"NPY_DISABLE_CPU_FEATURES": " ".join(found)}))
    lowest = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}
    if found:
        lowest["NPY_DISABLE_CPU_FEATURES"] = " ".join(found)
    out.append(("all at their lowest", lowest))
    return out


def sample_records() -> dict[str, list[dict]]:
    """Per results file, a few of the records the page shows: for the quad a solved BaRC seed, a plain PPO seed
    and a smoothed-reward seed (continuous returns); for the car the best BaRC seed; for a disturbed car variant
    its best record (the env's noise stream in the loop)."""
    quad = latest(read_results(RESULTS / "PlanarQuad.jsonl"))
    pick = [
        next(r for r in quad if r["method"] == "barc" and r["solved"]),
        next(r for r in quad if r["method"] == "none"),
        next(r for r in quad if "@" in r["method"]),
    ]
    car = latest(read_results(RESULTS / "Car.jsonl"))
    noisy = latest(read_results(RESULTS / "CarVelocityNoise.jsonl"))
    return {
        "PlanarQuad.jsonl": pick,
        "Car.jsonl": [max((r for r in car if r["method"] == "barc"), key=lambda r: r["success_rate"])],
        "CarVelocityNoise.jsonl": [max(noisy, key=lambda r: r["success_rate"])],
    }


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sample")
    for name, records in sample_records().items():
        (folder / name).write_bytes(b"".join(encode(r) for r in records))
    return folder


@pytest.mark.parametrize("name,env", emulated_settings(), ids=[n for n, _ in emulated_settings()])
def test_committed_records_rederive_bit_identically(sample, name, env):
    result = subprocess.run(
        [sys.executable, "-m", "barc_bench.cli", "verify", str(sample), "--root", str(REPO)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**_native(), **env},
        cwd=REPO,
    )
    assert result.returncode == 0, f"{name}:\n{result.stdout}\n{result.stderr[-2000:]}"
    assert result.stdout.count("\nok ") + result.stdout.startswith("ok ") == sum(
        len(v) for v in sample_records().values()
    ), result.stdout


def test_the_settings_take_effect():
    """Each knob really switches kernels: torch's float32 tanh and matrix product (the training path, and the
    evaluation's before it went float64) change bits under them, NumPy drops its SIMD targets (else the test
    above would prove nothing)."""
    code = (
        "import hashlib, json, numpy, torch\n"
        "from numpy._core._multiarray_umath import __cpu_dispatch__ as d, __cpu_features__ as f\n"
        "g = torch.Generator().manual_seed(0)\n"
        "x, w = torch.randn(256, 64, generator=g), torch.randn(64, 64, generator=g)\n"
        "h = lambda t: hashlib.sha256(t.numpy().tobytes()).hexdigest()\n"
        "print(json.dumps([torch.backends.cpu.get_cpu_capability(), h(torch.tanh(x)), h(x @ w), "
        "[k for k in d if f.get(k)]]))"
    )

    def probe(env: dict[str, str]) -> list:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**_native(), **env})
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    native = probe({})
    default = probe({"ATEN_CPU_CAPABILITY": "default"})
    assert default[0] == "DEFAULT"
    if native[0] != "DEFAULT":
        assert default[1] != native[1], "ATen's vectorized tanh should round differently from its scalar one"
    if "avx2" in _cpu_flags():
        assert probe({"MKL_CBWR": "COMPATIBLE"})[2] != native[2], "MKL's compatible branch should change a matmul"
    found = _numpy_dispatch_found()
    if found:
        assert probe({"NPY_DISABLE_CPU_FEATURES": " ".join(found)})[3] == []
