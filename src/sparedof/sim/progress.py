"""A one-line progress bar for long runs (stderr, terminals only)."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal.

    Args:
        total: number of steps.
        label: text before the bar.
        enabled: None: on when stderr is a terminal; True/False to force.
    """

    def __init__(self, total: int, label: str = "", enabled: bool | None = None) -> None:
        stream = sys.stderr
        self.enabled = bool(stream.isatty()) if enabled is None else bool(enabled)
        self.total = max(1, total)
        self.label = label
        self._stream = stream
        self._last = -1.0
        self._t0 = time.perf_counter()

    def update(self, done: int) -> None:
        """Redraw if at least 1% more is done (cheap when disabled)."""
        if not self.enabled:
            return
        frac = min(1.0, done / self.total)
        if frac - self._last < 0.01 and done < self.total:
            return
        self._last = frac
        width = 30
        filled = round(frac * width)
        elapsed = time.perf_counter() - self._t0
        bar = "#" * filled + "-" * (width - filled)
        self._stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}% {elapsed:5.1f} s")
        self._stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.update(self.total)
            self._stream.write("\n")
            self._stream.flush()
