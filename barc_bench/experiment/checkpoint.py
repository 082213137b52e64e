"""Atomic, pickle-free checkpoints: ``torch.save`` of tensors, numbers, strings, lists and dicts only,
loaded with ``torch.load(weights_only=True)`` so a file can never execute code."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


class CheckpointError(ValueError):
    """A checkpoint or policy file is missing, corrupt, or not one of ours."""


FORMAT = "barc-bench-checkpoint-v1"
TEMP_MARK = ".barc-bench-"  # in every temporary file name barc-bench makes, and only in those
TEMP_GLOB = f".*{TEMP_MARK}*.tmp"  # what a resume may delete: never a file of the user's own


def _temp_prefix(path: Path) -> str:
    return f".{path.name}{TEMP_MARK}"


def temporaries_of(path: Path) -> list[Path]:
    """The temporary files that killed :func:`atomic_write_bytes` calls for ``path`` left beside it."""
    path = Path(path)
    return sorted(path.parent.glob(f"{_temp_prefix(path)}*.tmp"))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_temp_prefix(path), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def save(path: Path, payload: dict[str, Any], kind: str) -> None:
    """Save ``payload`` atomically with a format tag and ``kind`` ("run" or "policy")."""
    import io

    import torch  # lazily: reading run folders (configs, logs) needs no torch

    buf = io.BytesIO()
    torch.save({"format": FORMAT, "kind": kind, **payload}, buf)
    atomic_write_bytes(path, buf.getvalue())


def load(path: Path, kind: str | tuple[str, ...], required: tuple[str, ...] = ()) -> dict[str, Any]:
    """Load a file written by :func:`save` of ``kind`` (or one of several); CheckpointError names the file and
    what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    import torch

    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, foreign pickle with code, random bytes ...
        raise CheckpointError(f"{path}: corrupt or foreign checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a barc-bench checkpoint (format tag missing)")
    kinds = (kind,) if isinstance(kind, str) else kind
    if obj.get("kind") not in kinds:
        expected = " or ".join(repr(k) for k in kinds)
        raise CheckpointError(f"{path}: holds a {obj.get('kind')!r} checkpoint, expected {expected}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing}")
    return obj
