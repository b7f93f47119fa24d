"""The covariance P of the recursive least-squares estimate, in three forms.

Every form keeps P (rad⁻², the inverse of the information Σ ρ^(k−i) Δθ Δθᵀ) and
does one step of eq. (5) per accepted update::

    K = P h / (ρ + hᵀ P h)          (the gain of eq. (4), rad⁻¹; h = Δθ, rad)
    P ← (P − K hᵀ P) / ρ

``update(h, d_max)`` writes K into :attr:`gain` and returns it; ``forget(d_max)`` is
the step without data (P ← P / ρ: a row that missed a step, docs/notes/trackers.md);
``clone()`` is an independent copy; ``P``, ``U``, ``d`` read the state out.
:func:`same_information` says when two copies have become interchangeable. The
forms (``make_covariance(kind, ...)``):

- ``"ud"`` (:class:`UDCovariance`): Bierman's P = U diag(d) Uᵀ, positive definite by
  construction. The default.
- ``"plain"`` (:class:`PlainCovariance`): P as a matrix, updated in Joseph form and
  kept exactly symmetric; equal to exact exponentially weighted least squares. The
  reference.
- ``"literal"`` (:class:`LiteralCovariance`): eq. (5) as printed (corrected), no
  symmetrisation. On long runs its antisymmetric rounding error grows by 1/ρ per
  step and P loses positiveness (the paper's argument for UD); kept to show that.

Wind-up bound ``d_max`` (rad⁻²): UD clamps each pivot after forgetting; the matrix
forms skip the division by ρ in a step that would push a diagonal element of P past
it. ``inf`` disables it.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Literal, Protocol

import numpy as np

from sparedof.errors import ConfigurationError
from sparedof.estimation.ud import bierman_update, ud_compose, ud_factor
from sparedof.estimation.ud_kernel import (
    UNROLL_MAX_N,
    BiermanWork,
    bierman_update_array,
    cols_from_flat,
    flat_from_cols,
    unrolled_bierman,
)
from sparedof.kernels import use_reference

__all__ = [
    "COVARIANCES",
    "CovarianceForm",
    "LiteralCovariance",
    "PlainCovariance",
    "UDCovariance",
    "make_covariance",
    "same_information",
]

CovarianceKind = Literal["ud", "plain", "literal"]
COVARIANCES: tuple[str, ...] = ("ud", "plain", "literal")
#: Up to this many joints (and UNROLL_MAX_N), the UD update runs on plain floats.
PYTHON_MAX_N = 10


class CovarianceForm(Protocol):
    """What the estimator needs of a covariance form (see the module doc)."""

    kind: str
    gain: np.ndarray  # (n,) K of the last update, rad⁻¹, rewritten in place

    def update(self, h: np.ndarray, d_max: float) -> np.ndarray: ...
    def forget(self, d_max: float) -> None: ...
    def clone(self) -> CovarianceForm: ...
    @property
    def P(self) -> np.ndarray: ...
    def factor(self) -> tuple[np.ndarray, np.ndarray]: ...
    @property
    def pivots(self) -> np.ndarray: ...


class UDCovariance:
    """P = U diag(d) Uᵀ updated by Bierman's algorithm (:mod:`sparedof.estimation.ud`).

    The storage follows the kernel: up to ``python_max_n`` joints (≤ UNROLL_MAX_N),
    the unrolled kernel on a flat list; up to ``python_max_n`` beyond that, the
    reference loop on column lists; above, the numpy form. With
    ``SPAREDOF_KERNELS=reference`` (read here, once) always the reference loop.

    Args:
        U, d: the initial factors ((n, n) unit upper triangular, (n,) > 0, rad⁻²).
        rho: forgetting factor in (0, 1].
        python_max_n: largest n for the plain-float storage.
    """

    kind = "ud"

    def __init__(self, U: np.ndarray, d: np.ndarray, rho: float, python_max_n: int) -> None:
        n = d.size
        self.rho = float(rho)
        self.gain = np.zeros(n)
        reference = use_reference()
        self.storage = (
            "loop"
            if reference or UNROLL_MAX_N < n <= python_max_n
            else "unrolled"
            if n <= python_max_n
            else "array"
        )
        self._n = n
        if self.storage == "array":
            self._U, self._d = np.array(U, dtype=float), np.array(d, dtype=float)
            self._work = BiermanWork(n)
            self._work.K = self.gain
        else:
            cols = [[float(U[i, j]) for i in range(j)] for j in range(n)]
            self._cols = cols
            self._flat = flat_from_cols(cols) if self.storage == "unrolled" else []
            self._dl = [float(x) for x in d]
        self._link()

    def _link(self) -> None:
        # generated code does not pickle: looked up again (cached) after a copy
        self._kernel = unrolled_bierman(self._n) if self.storage == "unrolled" else None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("_kernel", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._link()

    def update(self, h: np.ndarray, d_max: float) -> np.ndarray:
        """One step of eq. (5) in UD form (h = Δθ, rad; pivots clamped to d_max,
        rad⁻²); returns K (:attr:`gain`), rad⁻¹."""
        if self._kernel is not None:
            self.gain[:] = self._kernel(self._flat, self._dl, h.tolist(), self.rho, d_max)
        elif self.storage == "loop":
            self.gain[:] = bierman_update(self._cols, self._dl, h.tolist(), self.rho, d_max)
        else:
            bierman_update_array(self._U, self._d, h, self.rho, d_max, self._work)
        return self.gain

    def forget(self, d_max: float) -> None:
        """A step without data: P ← P / ρ, each pivot clamped to d_max (rad⁻²)."""
        rho = self.rho
        if self.storage == "array":
            np.minimum(self._d / rho, d_max, out=self._d)
        else:
            self._dl = [dj if dj < d_max else d_max for dj in (x / rho for x in self._dl)]

    def clone(self) -> UDCovariance:
        """An independent copy (its own factors and gain)."""
        new = copy.copy(self)
        new.gain = self.gain.copy()
        if self.storage == "array":
            new._U, new._d = self._U.copy(), self._d.copy()
            new._work = BiermanWork(self._n)
            new._work.K = new.gain
        else:
            new._cols = [col[:] for col in self._cols]
            new._flat = self._flat[:]
            new._dl = self._dl[:]
        return new

    @property
    def d(self) -> np.ndarray:
        """(n,) pivots, rad⁻² (a new array)."""
        return self._d.copy() if self.storage == "array" else np.array(self._dl)

    @property
    def U(self) -> np.ndarray:
        """(n, n) unit upper-triangular factor (a new array)."""
        if self.storage == "array":
            return self._U.copy()
        U = np.eye(self._n)
        cols = cols_from_flat(self._flat, self._n) if self.storage == "unrolled" else self._cols
        for j, col in enumerate(cols):
            U[:j, j] = col
        return U

    @property
    def P(self) -> np.ndarray:
        """(n, n) P = U diag(d) Uᵀ, rad⁻² (a new array)."""
        return ud_compose(self.U, self.d)

    def factor(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, d)."""
        return self.U, self.d

    @property
    def pivots(self) -> np.ndarray:
        """(n,) d, rad⁻² (a new array)."""
        return self.d


class _MatrixCovariance:
    """P kept as a matrix (the two matrix forms share storage and read-outs)."""

    kind = "matrix"

    def __init__(self, P0: np.ndarray, rho: float) -> None:
        n = P0.shape[0]
        self.rho = float(rho)
        self.gain = np.zeros(n)
        self._P = np.array(P0, dtype=float)
        self._Ph = np.empty(n)
        self._outer = np.empty((n, n))

    def _forget(self, d_max: float) -> None:
        P = self._P
        if math.isinf(d_max) or float(P.diagonal().max()) / self.rho <= d_max:
            P /= self.rho

    def forget(self, d_max: float) -> None:
        """A step without data: P ← P / ρ (skipped past d_max, rad⁻², as in update)."""
        self._forget(d_max)

    def clone(self) -> Any:
        """An independent copy (its own P and gain)."""
        new = copy.copy(self)
        new.gain = self.gain.copy()
        new._P = self._P.copy()
        new._Ph = np.empty_like(self._Ph)
        new._outer = np.empty_like(self._outer)
        return new

    @property
    def P(self) -> np.ndarray:
        """(n, n) P, rad⁻² (a new array)."""
        return self._P.copy()

    def factor(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, d) of the symmetric part of P; if that is no longer positive definite,
        (I, |diag P|): a detector then sees the diagonal rather than an exception."""
        try:
            return ud_factor(0.5 * (self._P + self._P.T))
        except ConfigurationError:
            return np.eye(self._P.shape[0]), np.maximum(np.abs(np.diag(self._P)), 1e-300)

    @property
    def pivots(self) -> np.ndarray:
        """(n,) d of :meth:`factor`, rad⁻²."""
        return self.factor()[1]


class PlainCovariance(_MatrixCovariance):
    """Eq. (5) on the matrix P in Joseph form, exactly symmetric: the reference.

    P ← [(I − K hᵀ) P (I − K hᵀ)ᵀ + ρ K Kᵀ] / ρ (algebraically eq. (5)), then
    (P + Pᵀ)/2. A sum of positive semidefinite terms: no antisymmetric drift.
    """

    kind = "plain"

    def update(self, h: np.ndarray, d_max: float) -> np.ndarray:
        """One step of eq. (5); returns K (:attr:`gain`), rad⁻¹."""
        P, K = self._P, self.gain
        P.dot(h, out=self._Ph)
        np.divide(self._Ph, self.rho + float(h.dot(self._Ph)), out=K)
        A = np.eye(K.size) - np.multiply.outer(K, h)
        Q = A @ P @ A.T + self.rho * np.multiply.outer(K, K)
        np.add(Q, Q.T, out=P)
        P *= 0.5
        self._forget(d_max)
        return K


class LiteralCovariance(_MatrixCovariance):
    """Eq. (5) as printed (corrected): P ← (P − K (P h)ᵀ) / ρ, never symmetrised.

    Not a reference: rounding makes P slightly asymmetric and the asymmetry grows
    by 1/ρ per step, until P is indefinite (the paper's reason for the UD form).
    """

    kind = "literal"

    def update(self, h: np.ndarray, d_max: float) -> np.ndarray:
        """One step of eq. (5) as printed; returns K (:attr:`gain`), rad⁻¹."""
        P, K = self._P, self.gain
        P.dot(h, out=self._Ph)
        np.divide(self._Ph, self.rho + float(h.dot(self._Ph)), out=K)
        np.multiply.outer(self._Ph, K, out=self._outer)
        P -= self._outer
        self._forget(d_max)
        return K


def make_covariance(
    kind: str, P0: np.ndarray, rho: float, python_max_n: int = PYTHON_MAX_N
) -> UDCovariance | PlainCovariance | LiteralCovariance:
    """The covariance form ``kind`` (``"ud"``, ``"plain"``, ``"literal"``) from P0.

    Raises:
        ConfigurationError: unknown kind, or P0 not symmetric positive definite.
    """
    if kind not in COVARIANCES:
        raise ConfigurationError(f"unknown covariance {kind!r}; valid: {COVARIANCES}")
    U, d = ud_factor(P0)  # validates symmetry and definiteness for every form
    if kind == "ud":
        return UDCovariance(U, d, rho, python_max_n)
    if kind == "plain":
        return PlainCovariance(P0, rho)
    return LiteralCovariance(P0, rho)


def same_information(a: CovarianceForm, b: CovarianceForm, rtol: float) -> bool:
    """Whether P_a and P_b agree to ``rtol`` in the metric of P_b.

    With P = U diag(d) Uᵀ and L_b = U_b diag(d_b)^½: L_b⁻¹ P_a L_b⁻ᵀ = M Mᵀ with
    M = diag(d_b)^-½ (U_b⁻¹ U_a) diag(d_a)^½, so every entry of M − I within ``rtol``
    puts every generalised eigenvalue of (P_a, P_b) within about 2 n ``rtol`` of 1:
    gains computed from either differ by about that, relatively, whatever the
    conditioning of P (a wound-up direction does not hide a tight one).
    """
    da, db = a.pivots, b.pivots
    if not float(np.abs(np.sqrt(da / db) - 1.0).max()) <= rtol:  # the cheap test first
        return False
    Ua, Ub = a.factor()[0], b.factor()[0]
    M = np.linalg.solve(Ub, Ua) * np.sqrt(da)[None, :] / np.sqrt(db)[:, None]
    M[np.diag_indices_from(M)] -= 1.0
    return bool(np.abs(M).max() <= rtol)
