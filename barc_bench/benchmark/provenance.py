"""A leaderboard row's provenance: where its records come from (commits, dates, machines, CPU-hours, frames,
run folders or an outside agent's source), for the page (:mod:`barc_bench.benchmark.page`)."""

from __future__ import annotations

import posixpath
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

PAGE_DIR = "leaderboard"  # the page's folder, relative to the repository root (run folders are relative to it)
EXTERNAL = "external"  # ``curriculum`` of a record from an outside agent
DASH = "—"


def is_external(record: Mapping[str, Any]) -> bool:
    """Whether a record is an outside agent's (``curriculum`` "external" or an ``agent`` block)."""
    return record.get("curriculum") == EXTERNAL or isinstance(record.get("agent"), dict)


_MD_SPECIAL = str.maketrans({c: "\\" + c for c in "\\`*_[]<>|#!~"} | {"\n": " ", "\r": " "})


def md_text(text: str) -> str:
    """``text`` on one line with Markdown's and HTML's special characters escaped, so that it prints as itself."""
    return str(text).translate(_MD_SPECIAL).replace("&", "&amp;")


def md_link(target: str, text: str | None = None) -> str:
    """A markdown link for a URL, else the text in backticks; both escaped (:func:`md_text`), and a target with
    characters a link cannot hold is shown as text."""
    if target.startswith(("https://", "http://")) and not any(c in target for c in " ()<>[]\"'`\n"):
        return f"[{md_text(text or target)}]({target})"
    return f"`{str(text or target).replace('`', '').splitlines()[0] if (text or target) else ''}`"


def _short_commit(commit: Any) -> str:
    text = str(commit or "unknown")
    base, dirty, _ = text.partition("-dirty")
    return (base[:7] if len(base) >= 7 and all(c in "0123456789abcdef" for c in base) else base) + (
        "-dirty" if dirty else ""
    )


def declared(record: Mapping[str, Any]) -> dict[str, Any]:
    return (record.get("agent") or {}).get("declared") or {}


def _frames(record: Mapping[str, Any]) -> float | None:
    """Training frames: the run log's, or an outside agent's declaration."""
    return declared(record).get("frames") if is_external(record) else record.get("total_frames")


def _hours(record: Mapping[str, Any]) -> float | None:
    """Training hours: the run log's wall time / 3600, or an outside agent's declared CPU-hours."""
    if is_external(record):
        return declared(record).get("cpu_hours")
    wall = record.get("wall_time")
    return None if wall is None else wall / 3600


def _run_folders(records: Sequence[Mapping[str, Any]], page_dir: str) -> str:
    """Links to the run folders (the parent folder when several seeds' folders share it; absolute paths only
    named) and to outside agents' sources (a link for a URL, else the first 12 characters, a commit)."""
    cells: list[str] = []
    sources = sorted({str(r["agent"]["source"]) for r in records if (r.get("agent") or {}).get("source")})
    cells += [md_link(s, None if s.startswith("http") else s[:12]) for s in sources]
    dirs = sorted({str(r["run_dir"]) for r in records if not is_external(r) and r.get("run_dir")})
    for d in sorted({posixpath.dirname(d) or d for d in dirs}) if len(dirs) > 1 else dirs:
        if posixpath.isabs(d):
            cells.append(f"`{d}`")
        else:
            rel = posixpath.relpath(d, page_dir)
            cells.append(f"[{rel}]({rel})")
    return ", ".join(cells) or DASH


def provenance(records: Sequence[Mapping[str, Any]], page_dir: str = PAGE_DIR) -> dict[str, str]:
    """The provenance cells of one row: Frames (median over seeds), CPU-hours (sum over seeds, with the CPU
    models), Commit, Date (first to last evaluation) and Runs (links). Outside agents' frames and hours are
    their declarations, marked "(declared)"; a value some record lacks is a dash."""
    mark = " (declared)" if any(is_external(r) for r in records) else ""
    frames = [f for r in records if (f := _frames(r)) is not None]
    frames_cell = DASH if len(frames) < len(records) else f"{float(np.median(frames)):,.0f}"
    hours = [h for r in records if (h := _hours(r)) is not None]
    all_hours = len(hours) == len(records)
    hours_cell = DASH if not all_hours else f"{sum(hours):.2f}"
    cpus = sorted({str(r["machine"]["cpu_model"]) for r in records if not is_external(r) and r.get("machine")})
    if cpus and all_hours:
        hours_cell += f" ({', '.join(cpus)})"
    commits = sorted({_short_commit(r.get("git_commit")) for r in records})
    dates = sorted({str(r["timestamp"])[:10] for r in records if r.get("timestamp")})
    date_cell = DASH if not dates else dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"
    return {
        "Frames (median)": frames_cell + mark,
        "CPU-hours": hours_cell + mark,
        "Commit": ", ".join(f"`{c}`" for c in commits),
        "Date": date_cell,
        "Runs": _run_folders(records, page_dir),
    }
