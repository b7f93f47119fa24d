"""Rows of Ĵ that missed data keep their own covariance (exact per-row least squares).

Each row i of Ĵ is its own exponentially weighted least-squares problem over the
steps k where it had data (w_ik = 1)::

    P_i⁻¹ = ρᴺ P0⁻¹ + Σ_k ρ^(N−k) w_ik Δθ_k Δθ_kᵀ

A row without data at a step only forgets (P_i ← P_i / ρ); a row with data takes
the update of eq. (5) with its own P_i. Rows that have had data at the same steps
share one P: all of them, as long as no row misses a step (then nothing here is
used). When some rows of a group miss a step, they leave it with a copy of its
covariance (:meth:`RowGroups.split`), and they return to the shared one once the
forgetting has made the two indistinguishable (:func:`same_information` within
``MERGE_RTOL``, :meth:`RowGroups.merge`). Rows move together per tracked point, so
there are at most as many groups as points. Why: docs/notes/trackers.md.

The shared covariance ("main") and its rows' part of Ĵ and of the error covariance
stay in the estimator; this module keeps the other groups. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sparedof.estimation.covariance import CovarianceForm, same_information
from sparedof.estimation.error_covariance import ErrorCovariance

__all__ = ["MERGE_RTOL", "RowGroup", "RowGroups"]

#: A group returns to the shared covariance when the two agree to this (relative, in
#: the metric of P): its gains would then differ by about 1e-8 relatively.
MERGE_RTOL = 1e-9


@dataclass(eq=False)
class RowGroup:
    """Rows of Ĵ with their own covariance.

    Attributes:
        rows: (m,) bool, the group's rows.
        index: the same as indices.
        covariance: its P (a covariance form, see covariance.py), rad⁻².
        error: its noise-error covariance C (None without a detector).
    """

    rows: np.ndarray
    index: np.ndarray
    covariance: CovarianceForm
    error: ErrorCovariance | None


def _clone_error(error: ErrorCovariance | None, n: int) -> ErrorCovariance | None:
    if error is None:
        return None
    copy = ErrorCovariance(n)
    copy.D[...] = error.D
    return copy


class RowGroups:
    """The row groups of an (m, n) estimate besides the shared one (module doc).

    Args:
        m, n: rows and joints.
    """

    def __init__(self, m: int, n: int) -> None:
        self._n = n
        #: (m,) bool, the rows on the shared covariance.
        self.main = np.ones(m, dtype=bool)
        #: The other groups.
        self.groups: list[RowGroup] = []

    def __bool__(self) -> bool:
        return bool(self.groups)

    def split(
        self, data: np.ndarray, main: CovarianceForm, main_error: ErrorCovariance | None
    ) -> None:
        """Give the rows without ``data`` ((m,) bool) of a group that has some their own
        group (a copy of its covariance); afterwards each group has data on all its
        rows or on none."""
        self.main = self._split(self.main, data, main, main_error)
        for g in list(self.groups):
            rows = self._split(g.rows, data, g.covariance, g.error)
            if rows is not g.rows:
                g.rows, g.index = rows, np.flatnonzero(rows)

    def _split(
        self,
        rows: np.ndarray,
        data: np.ndarray,
        covariance: CovarianceForm,
        error: ErrorCovariance | None,
    ) -> np.ndarray:
        lose = rows & ~data
        if not lose.any() or not (rows & data).any():
            return rows
        self.groups.append(
            RowGroup(lose, np.flatnonzero(lose), covariance.clone(), _clone_error(error, self._n))
        )
        return rows & data

    def one_minus_gain(self, h: np.ndarray, main_gain: np.ndarray) -> np.ndarray:
        """(m,) 1 − K_{k−1}ᵀ Δθ_k per row, each with its group's last gain (the noise
        estimate's weight of the previous innovation)."""
        c = np.full(self.main.shape, 1.0 - float(main_gain.dot(h)))
        for g in self.groups:
            c[g.index] = 1.0 - float(g.covariance.gain.dot(h))
        return c

    def learn(
        self, h: np.ndarray, e: np.ndarray, data: np.ndarray, d_max: float, J: np.ndarray
    ) -> None:
        """Each group with data takes eq. (4)–(5) with its own P (innovation ``e``, px;
        ``J`` the estimate, updated in place); a group without data only forgets."""
        for g in self.groups:
            if data[g.index[0]]:
                K = g.covariance.update(h, d_max)
                J[g.index] += np.multiply.outer(e[g.index], K)
                if g.error is not None:
                    g.error.update(h, K)
            else:
                g.covariance.forget(d_max)

    def merge(self, main: CovarianceForm) -> None:
        """Return to the shared covariance the groups whose P now agrees with it."""
        for g in list(self.groups):
            if same_information(g.covariance, main, MERGE_RTOL):
                self.main = self.main | g.rows
                self.groups.remove(g)

    def covariance_of(self, row: int, main: CovarianceForm) -> CovarianceForm:
        """The covariance form of ``row``."""
        for g in self.groups:
            if g.rows[row]:
                return g.covariance
        return main

    def mean_error(self, main_C: np.ndarray) -> np.ndarray:
        """(n, n) the rows' mean noise-error covariance C, rad⁻² (``main_C``: the shared
        rows'), so that m × it is the sum over the rows."""
        total = main_C * float(self.main.sum())
        for g in self.groups:
            if g.error is not None:
                total += g.error.matrix * float(g.index.size)
        return total / float(self.main.size)
