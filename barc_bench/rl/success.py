"""Per-start training statistics: the success map TrainPolicy returns and curricula select from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

_ZEROS: Any = None  # the default of the counts: zeros, one per start (made by __post_init__)


@dataclass
class SuccessMap:
    """Episodes, successes and summed returns of every start of rho (index = row of ``starts``)."""

    starts: np.ndarray
    episodes: np.ndarray = _ZEROS
    successes: np.ndarray = _ZEROS
    returns: np.ndarray = _ZEROS

    def __post_init__(self) -> None:
        k = len(self.starts)
        if self.episodes is None:
            self.episodes = np.zeros(k, dtype=np.int64)
            self.successes = np.zeros(k, dtype=np.int64)
            self.returns = np.zeros(k, dtype=np.float64)

    def record(self, index: np.ndarray, success: np.ndarray, ret: np.ndarray) -> None:
        """Add finished episodes (start index, success flag, undiscounted return)."""
        index = np.asarray(index, dtype=np.int64)
        ok = index >= 0
        np.add.at(self.episodes, index[ok], 1)
        np.add.at(self.successes, index[ok], np.asarray(success, dtype=np.int64)[ok])
        np.add.at(self.returns, index[ok], np.asarray(ret, dtype=np.float64)[ok])

    @property
    def success_rate(self) -> np.ndarray:
        """Success fraction per start (NaN where no episode finished)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.episodes > 0, self.successes / np.maximum(self.episodes, 1), np.nan)

    @property
    def mean_return(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.episodes > 0, self.returns / np.maximum(self.episodes, 1), np.nan)

    @property
    def total_episodes(self) -> int:
        return int(self.episodes.sum())
