"""The kept end states of a run's outer iterations (``states/iter_NNNN.pt``), full or thinned.

A training run keeps the state at the end of every outer iteration (:meth:`~barc_bench.experiment.member.Member.
save_state`), so that any one iteration can be retrained from the state before it and compared bit for bit
(:func:`barc_bench.benchmark.retrain.iteration_problems`). Those states are large (a car state is about 150 KB at
the first iteration and grows with BaRC's ``old_starts`` buffer, to about 900 KB by iteration 100), so a run folder
on the board keeps only some of them (:func:`thin`). A thinned folder stores the ``old_starts`` buffer once: the
curricula only ever append to it, so the buffer of an earlier state is a prefix of a later one's.
:func:`load_state` gives back the full state either way.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from barc_bench.experiment import checkpoint

STATES = "states"
SHARED = "old_starts.pt"  # a thinned folder's one copy of the largest kept old_starts buffer
PREFIX = "old_starts_prefix"  # in a thinned state: how many rows of SHARED its old_starts buffer holds
_KINDS = ("run", "run-open")


def state_path(run_dir: str | Path, iteration: int) -> Path:
    """The kept end state of outer iteration ``iteration``."""
    return Path(run_dir) / STATES / f"iter_{iteration:04d}.pt"


def kept_iterations(run_dir: str | Path) -> list[int]:
    """The outer iterations whose end states ``run_dir`` keeps, in order."""
    folder = Path(run_dir) / STATES
    if not folder.is_dir():
        return []
    kept = []
    for p in folder.glob("iter_*.pt"):
        stem = p.stem.removeprefix("iter_")
        if len(stem) == 4 and stem.isdigit():
            kept.append(int(stem))
    return sorted(kept)


def has_chain(run_dir: str | Path, n_rows: int) -> bool:
    """Whether ``run_dir`` keeps the end state of every one of its ``n_rows`` outer iterations (the full chain
    a training leaves, not a thinned folder)."""
    return n_rows > 0 and set(range(n_rows)) <= set(kept_iterations(run_dir)) and not is_thinned(run_dir)


def is_thinned(run_dir: str | Path) -> bool:
    return (Path(run_dir) / STATES / SHARED).is_file()


def load_state(run_dir: str | Path, iteration: int) -> dict[str, Any]:
    """The full end state of ``iteration`` (a thinned state gets its ``old_starts`` rows back); CheckpointError
    names a missing, damaged or inconsistent file."""
    path = state_path(run_dir, iteration)
    state = checkpoint.load(path, _KINDS)
    rows = state.pop(PREFIX, None)
    if rows is None:
        return state
    shared = checkpoint.load(Path(run_dir) / STATES / SHARED, "old-starts", required=("old_starts",))["old_starts"]
    if not isinstance(rows, int) or not 0 <= rows <= len(shared):
        raise checkpoint.CheckpointError(f"{path}: {PREFIX} {rows!r} is not a row count of {SHARED}")
    state["curriculum"] = {**state["curriculum"], "old_starts": shared[:rows].clone()}
    return state


def state_bytes(run_dir: str | Path, iteration: int) -> bytes:
    """The full end state of ``iteration`` as the bytes of a checkpoint file (what a resume reads)."""
    return _encode(load_state(run_dir, iteration))


def _encode(state: dict[str, Any]) -> bytes:
    """A loaded state (format tag and kind included) as the bytes of its checkpoint file."""
    import torch

    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def _old_starts(state: dict[str, Any]) -> Any:
    curriculum = state.get("curriculum")
    return curriculum.get("old_starts") if isinstance(curriculum, dict) else None


def thin(run_dir: str | Path, keep: Iterable[int]) -> list[int]:
    """Delete every kept state of ``run_dir`` but those of ``keep`` (iterations it has no state of are
    ignored), storing the ``old_starts`` buffer once (:data:`SHARED`) where each kept buffer is a prefix of the
    largest; returns the iterations kept. Every kept state reads back bit for bit through :func:`load_state`
    (checked before anything is deleted)."""
    import torch

    run_dir = Path(run_dir)
    have = set(kept_iterations(run_dir))
    keep = sorted(set(keep) & have)
    full = {i: load_state(run_dir, i) for i in keep}
    buffers = {i: _old_starts(s) for i, s in full.items()}
    tensors = {i: b for i, b in buffers.items() if isinstance(b, torch.Tensor) and b.ndim == 2}
    shared = max(tensors.values(), key=len) if tensors else None
    prefixed = {
        i
        for i, b in tensors.items()
        if shared is not None and b.dtype == shared.dtype and torch.equal(b, shared[: len(b)])
    }
    folder = run_dir / STATES
    if shared is not None and prefixed:
        checkpoint.save(folder / SHARED, {"old_starts": shared.clone()}, "old-starts")
    for i in keep:
        if i in prefixed:
            state = dict(full[i])
            b = tensors[i]
            state["curriculum"] = {**state["curriculum"], "old_starts": b[:0].clone()}
            state[PREFIX] = len(b)
            checkpoint.atomic_write_bytes(state_path(run_dir, i), _encode(state))
        if not same(load_state(run_dir, i), full[i]):
            raise checkpoint.CheckpointError(f"{state_path(run_dir, i)}: the thinned state does not read back")
    for i in sorted(have - set(keep)):
        state_path(run_dir, i).unlink()
    if not prefixed:
        (folder / SHARED).unlink(missing_ok=True)
    return keep


def same(x: Any, y: Any, ignore: tuple[str, ...] = ()) -> bool:
    """Whether two states hold the same values: tensors and arrays bit for bit (and of one dtype), everything
    else equal; dictionary entries named in ``ignore`` are not compared."""
    import torch

    if isinstance(x, torch.Tensor) or isinstance(y, torch.Tensor):
        return isinstance(x, torch.Tensor) and isinstance(y, torch.Tensor) and x.dtype == y.dtype and torch.equal(x, y)
    if isinstance(x, dict) and isinstance(y, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k], ignore) for k in x if k not in ignore)
    if isinstance(x, list | tuple) and isinstance(y, list | tuple):
        return len(x) == len(y) and all(same(a, b, ignore) for a, b in zip(x, y, strict=True))
    if hasattr(x, "dtype") and hasattr(y, "dtype"):  # numpy arrays
        import numpy as np

        return bool(x.dtype == y.dtype and np.array_equal(x, y))
    return bool(x == y)
