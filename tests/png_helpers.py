"""Figures read back: a PNG test checks the picture (its size in pixels, that it is not blank, where a colour
was drawn), never the file's size in bytes."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import numpy as np
from matplotlib.colors import to_rgb

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def read_png(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """The PNG's pixels as (H, W, 3) integers 0-255; asserts it is a PNG of ``shape`` (H, W) that is not
    blank: many distinct colours (text, axes, anti-aliased lines) and a share of non-white pixels."""
    path = Path(path)
    assert path.read_bytes()[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4), img.shape
    assert img.shape[:2] == shape, f"{path.name}: {img.shape[:2]} pixels, expected {shape}"
    rgb = np.round(img[..., :3] * 255).astype(np.int16)
    colours = len(np.unique(rgb.reshape(-1, 3), axis=0))
    assert colours >= 50, f"{path.name}: only {colours} distinct colours (blank?)"
    inked = float((rgb.min(axis=-1) < 200).mean())
    assert inked > 0.005, f"{path.name}: {inked:.4f} of the pixels are not near white"
    return rgb


def colour_mask(rgb: np.ndarray, colour: str | tuple, tol: int = 12) -> np.ndarray:
    """Pixels within ``tol`` (0-255, per channel) of a matplotlib colour."""
    want = np.round(np.asarray(to_rgb(colour)) * 255)
    return np.abs(rgb - want).max(axis=-1) <= tol


def pixels_per_panel(rgb: np.ndarray, colour: str | tuple, panels: int, rows: slice = slice(None)) -> list[int]:
    """Pixels of ``colour`` in each of ``panels`` equal-width vertical strips (side-by-side subplots),
    within ``rows``."""
    mask = colour_mask(rgb, colour)[rows]
    return [int(strip.sum()) for strip in np.array_split(mask, panels, axis=1)]
