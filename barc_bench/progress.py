"""Progress of long commands: a tqdm bar on stderr when stderr is a terminal, plain lines on stdout otherwise
(logs, CI, pipes keep one line per step)."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any


def bars_enabled() -> bool:
    """Whether progress bars are drawn: only when stderr is a terminal."""
    return sys.stderr.isatty()


class Progress:
    """``total`` steps of a command named ``desc``: :meth:`step` advances a bar on a terminal, or prints its
    line (``desc: line``) otherwise; :meth:`say` prints a line either way (above the bar on a terminal)."""

    def __init__(self, total: int | None, desc: str, unit: str = "it", enabled: bool | None = None):
        self.desc = desc
        self._bar: Any = None
        if bars_enabled() if enabled is None else enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=True)

    @property
    def bar(self) -> bool:
        """Whether a bar is drawn (else :meth:`step` prints lines)."""
        return self._bar is not None

    def set_total(self, total: int) -> None:
        """Change the number of steps (once it is known)."""
        if self._bar is not None and self._bar.total != total:
            self._bar.total = total
            self._bar.refresh()

    def step(self, line: str | None = None, n: int = 1, **postfix: Any) -> None:
        """Advance by ``n``; without a bar, print ``line`` (if any)."""
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(n)
        elif line:
            print(f"{self.desc}: {line}", flush=True)

    def say(self, line: str) -> None:
        """Print ``line`` on stdout, above the bar if there is one."""
        if self._bar is not None:
            self._bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, typ: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
