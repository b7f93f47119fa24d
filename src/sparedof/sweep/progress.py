"""The one-line progress display of a sweep: done / total, failures, elapsed, rate."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["SweepProgress"]


class SweepProgress:
    """Redrawn on stderr at most every 0.2 s, only when stderr is a terminal.

    Args:
        total: points of the sweep.
        skipped: points already complete (counted as done, not in the rate).
        enabled: None: on when stderr is a terminal; True/False to force.
        stream: where to draw (default: stderr).
    """

    def __init__(
        self,
        total: int,
        skipped: int = 0,
        enabled: bool | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self._stream = stream or sys.stderr
        self.enabled = bool(self._stream.isatty()) if enabled is None else bool(enabled)
        self.total = total
        self.skipped = skipped
        self.ran = 0
        self.failed = 0
        self._t0 = time.perf_counter()
        self._drawn = 0.0

    def line(self) -> str:
        """The text of the display: ``12/40 done (3 resumed), 1 failed, 5.2 s, 2.1 runs/s``."""
        elapsed = time.perf_counter() - self._t0
        done = self.skipped + self.ran
        rate = self.ran / elapsed if elapsed > 0 else 0.0
        text = f"sweep {done}/{self.total} done"
        if self.skipped:
            text += f" ({self.skipped} resumed)"
        text += f", {self.failed} failed, {elapsed:.1f} s, {rate:.2f} runs/s"
        left = self.total - done
        if self.ran and left:
            text += f", ~{left / rate:.0f} s left"
        return text

    def update(self, ok: bool) -> None:
        """One more point finished (``ok``: not failed or lost)."""
        self.ran += 1
        self.failed += 0 if ok else 1
        now = time.perf_counter()
        if self.enabled and (now - self._drawn > 0.2 or self.skipped + self.ran == self.total):
            self._drawn = now
            self._stream.write("\r" + self.line() + "\033[K")
            self._stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self._stream.write("\r" + self.line() + "\033[K\n")
            self._stream.flush()
