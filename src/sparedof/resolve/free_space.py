"""Free spaces: the joint directions a level leaves to the levels below it.

Every basis here is orthonormal, (n, r), and every new free space lies exactly
inside the previous one (it is Z_{k-1} times something), so a lower level can
never leak into a higher level's task, whatever the tolerances.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sparedof.errors import NonFiniteError

_svd_f: Any = None
_svd_s: Any = None
try:  # numpy's own SVD kernels, without the ~9 µs of checks of np.linalg.svd
    from numpy.linalg import _umath_linalg

    _svd_f, _svd_s = _umath_linalg.svd_f, _umath_linalg.svd_s
except (ImportError, AttributeError):  # pragma: no cover - other numpy versions
    pass


def svd_full(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD A = U diag(s) Vt (U m×m, Vt n×n), s descending.

    NaN or inf in A give NaN singular values (numpy may warn), which ``rank_of``
    turns into a NonFiniteError.
    """
    if _svd_f is not None and A.size:
        # no finiteness check here (it costs a reduction per level): NaN or inf in A
        # turns s into NaN, which rank_of reports
        U, s, Vt = _svd_f(A, signature="d->ddd")
        return U, s, Vt
    if not math.isfinite(A.sum()):
        raise NonFiniteError(f"a task's Jacobian holds non-finite values: {A.tolist()}")
    return np.linalg.svd(A, full_matrices=True)


def svd_thin(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thin SVD A = U diag(s) Vt (U m×k, Vt k×n, k = min(m, n)), s descending.

    Cheaper than :func:`svd_full` (no m×m U); its Vt is the full n×n one when m ≥ n.
    The same NaN handling as :func:`svd_full`.
    """
    if _svd_s is not None and A.size:
        U, s, Vt = _svd_s(A, signature="d->ddd")
        return U, s, Vt
    if not math.isfinite(A.sum()):
        raise NonFiniteError(f"a task's Jacobian holds non-finite values: {A.tolist()}")
    return np.linalg.svd(A, full_matrices=False)


def rank_of(s: np.ndarray, rtol: float, atol: float) -> int:
    """Number of singular values above max(rtol·σ_max, atol)."""
    if s.size == 0:
        return 0
    values = s.tolist()  # sorted descending and short (≤ n): plain floats are fastest
    if not values[0] < math.inf:  # NaN or inf: the level's Jacobian was not finite
        raise NonFiniteError(f"singular values {values}: a task's Jacobian is not finite")
    tol = max(rtol * values[0], atol)
    r = 0
    for x in values:
        if x > tol:
            r += 1
        else:
            break
    return r


_EMPTY: dict[int, np.ndarray] = {}


def empty_basis(n: int) -> np.ndarray:
    """The (n, 0) basis of a zero free space: one shared read-only array per n."""
    E = _EMPTY.get(n)
    if E is None:
        E = _EMPTY[n] = np.zeros((n, 0))
        E.flags.writeable = False
    return E


def null_from_svd(Z: np.ndarray | None, Vt: np.ndarray, rank: int) -> np.ndarray:
    """Z · null(A) from the full SVD A = U S Vᵀ of A = J Z (Z None means the identity)."""
    if rank >= Vt.shape[0]:
        return empty_basis(Vt.shape[1] if Z is None else Z.shape[0])
    N = Vt[rank:].T
    return np.ascontiguousarray(N) if Z is None else Z.dot(N)


def intersect(Z: np.ndarray | None, N: np.ndarray, cos_tol: float = 1e-6) -> np.ndarray:
    """span(Z) ∩ span(N) for orthonormal bases, from the principal angles.

    The directions of span(Z) whose principal angle to span(N) has
    cos θ > 1 − ``cos_tol`` form the intersection. The result is Z·U_sel, so it
    lies exactly in span(Z). Z None means the identity (then the result is N).
    """
    n = N.shape[0]
    if N.shape[1] == 0:
        return empty_basis(n)
    if Z is None:
        if N.dtype == np.float64 and not N.flags.writeable and N.base is None:
            return N  # owns its data, read-only (an estimator's fresh copy): no copy needed
        return np.array(N, dtype=float)
    if Z.shape[1] == 0:
        return empty_basis(n)
    U, c, _ = np.linalg.svd(Z.T @ N, full_matrices=False)
    k = int(np.count_nonzero(c > 1.0 - cos_tol))
    return Z @ U[:, :k]
