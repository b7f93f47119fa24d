"""The sensor noise σ̂ on x (px), given or estimated online from the innovations.

With e_k = Δx_k − Ĵ_{k−1} Δθ_k the innovation and c = 1 − K_{k−1}ᵀ Δθ_k, the
sample s_k = c e_{k−1} − e_k is the second difference of the measurements minus one
estimate's prediction: its noise is 2 n_{k−1} − n_{k−2} − n_k (variance 6 σ² per
coordinate), while a model error that persists over two steps (the estimate still
wrong, the plant's J turning) cancels. σ̂² is the median of |s_k|² / (6 m) over the
samples of the last ``window`` updates (an update without a sample, e.g. rows without
data, still moves the window on; at least the 8 newest samples), corrected to the mean
of a χ²_m (Wilson–Hilferty); below ``floor_px`` it is taken as 0. Measurements:
docs/notes/estimation.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NoiseEstimate"]

#: Samples needed before the online estimate is anything but 0.
MIN_SAMPLES = 8


class NoiseEstimate:
    """σ̂² of the sensor noise on x, px² per coordinate.

    Args:
        m: task coordinates.
        given_px: the caller's noise standard deviation, px (used as is), or None.
        online: estimate it from the innovations (only when ``given_px`` is None).
        window: samples in the median, ≥ 8.
        floor_px: an online estimate below this is 0, px.
    """

    def __init__(
        self, m: int, given_px: float | None, online: bool, window: int, floor_px: float
    ) -> None:
        self.given = None if given_px is None else float(given_px) ** 2
        self.online = bool(online) and given_px is None
        self._m = m
        self._floor2 = float(floor_px) ** 2
        self._samples = [0.0] * int(window)
        self._stamps = [0] * int(window)  # the update count of each sample
        self._updates = 0  # updates recorded after the first (with or without a sample)
        self._last_gap = -int(window)  # the last update without a sample
        self._filled = 0
        self._next = 0
        self._variance: float | None = None  # cached median, None: stale
        # the previous and current innovation, alternating rows, combined by one product
        self._pair = np.zeros((2, m))
        self._pair_rows = list(self._pair)
        self._weights = (np.array([-1.0, 0.0]), np.array([0.0, -1.0]))  # by current row
        self._row = 0
        self._has_previous = False
        self._diff = np.empty(m)
        self._masks: list[np.ndarray | None] = [None, None]  # rows with data, by pair row

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_pair_rows"]  # views: a copy would not share the rows
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._pair_rows = list(self._pair)

    def share(self, innovations: np.ndarray) -> None:
        """Read the innovations from ``innovations`` (2, m) in place (the estimator's
        rows, written in turn) instead of copying them (see :meth:`record_shared`)."""
        self._pair = innovations
        self._pair_rows = list(innovations)

    def record(self, e: np.ndarray, c: float, rows: np.ndarray | None = None) -> None:
        """Add the innovation e (m,), px, with c = 1 − K_{k−1}ᵀ Δθ_k (``rows``: as
        :meth:`record_shared`)."""
        row = self._row
        np.copyto(self._pair_rows[row], e)
        self.record_shared(row, c, rows)

    def record_shared(
        self, row: int, c: float | np.ndarray, rows: np.ndarray | None = None
    ) -> None:
        """Add the innovation already in row ``row`` of the shared pair (the other row
        holds the previous one), with c = 1 − K_{k−1}ᵀ Δθ_k (a float, or (m,) per row
        when rows have gains of their own); ``rows``: the rows with data (None: all).
        A sample is taken over the rows with data in both innovations, per row (none
        when no row has)."""
        self._masks[row] = rows
        if self._has_previous:
            if isinstance(c, np.ndarray):
                np.multiply(self._pair[1 - row], c, out=self._diff)
                self._diff -= self._pair[row]  # c e_{k−1} − e_k, row by row
            else:
                w = self._weights[row]
                w[1 - row] = c
                w.dot(self._pair, out=self._diff)  # c e_{k−1} − e_k
            i = self._next
            both = _both(rows, self._masks[1 - row])
            if both is None:
                self._samples[i] = float(self._diff.dot(self._diff)) / (6.0 * self._m)
            else:
                k = int(both.sum())
                if k == 0:  # no sample, but the window moves on (older samples age out)
                    self._updates += 1
                    self._last_gap = self._updates
                    self._variance = None
                    self._row = 1 - row
                    return
                d = self._diff[both]
                self._samples[i] = float(d.dot(d)) / (6.0 * k)
            self._updates += 1
            self._stamps[i] = self._updates
            self._next = i + 1 if i + 1 < len(self._samples) else 0
            if self._filled < len(self._samples):
                self._filled += 1
            if self._filled < 16 or not i % 8:  # the median is refreshed every 8 samples
                self._variance = None
        self._row = 1 - row
        self._has_previous = True

    def variance(self) -> float:
        """σ̂², px²: the given value, else the online median (0 below the floor or
        before 8 samples, and when not estimated)."""
        if self.given is not None:
            return self.given
        if self._variance is None:
            k = self._filled
            if k < MIN_SAMPLES:
                self._variance = 0.0
            else:
                srt = sorted(self._recent(k))
                k = len(srt)
                med = 0.5 * (srt[(k - 1) // 2] + srt[k // 2])
                var = med / (1.0 - 2.0 / (9.0 * self._m)) ** 3
                self._variance = var if var > self._floor2 else 0.0
        return self._variance

    def _recent(self, k: int) -> list[float]:
        """The samples of the last ``window`` updates (a step without a sample counts),
        or the MIN_SAMPLES newest when fewer are that recent."""
        oldest = self._updates - len(self._samples)
        if self._last_gap <= oldest:  # no update without a sample in the window: all
            return self._samples[:k]
        stamps = self._stamps
        recent = [v for v, t in zip(self._samples[:k], stamps[:k], strict=True) if t > oldest]
        if len(recent) >= MIN_SAMPLES:
            return recent
        order = sorted(range(k), key=stamps.__getitem__)[-MIN_SAMPLES:]
        return [self._samples[j] for j in order]


def _both(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """The rows with data in both masks (None: all rows)."""
    if a is None:
        return b
    return a if b is None else a & b
