"""Small ``barc-bench-mlp-v1`` policy files for the tests (one tanh layer of 8 units)."""

from pathlib import Path

import numpy as np


def valid_arrays(obs_dim: int = 11) -> dict:
    rng = np.random.default_rng(0)
    return {
        "format": np.array("barc-bench-mlp-v1"),
        "activations": np.array(["tanh", "identity"]),
        "weight_0": rng.normal(size=(8, obs_dim)),
        "bias_0": np.zeros(8),
        "weight_1": rng.normal(size=(2, 8)),
        "bias_1": np.zeros(2),
    }


def save_npz(path: Path, arrays: dict) -> Path:
    with open(path, "wb") as f:
        np.savez(f, **arrays)  # object arrays go in as pickles: the loader must refuse them
    return path
