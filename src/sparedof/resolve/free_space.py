"""Free spaces: the joint directions a level leaves to the levels below it.

Every basis here is orthonormal, (n, r), and every new free space lies exactly
inside the previous one (it is Z_{k-1} times something), so a lower level can
never leak into a higher level's task, whatever the tolerances.

The SVDs call LAPACK's gesdd through ``scipy.linalg.lapack`` (public, the same
routine and results as ``numpy.linalg.svd`` without its ~4 µs of checks per call;
scipy loads at the first call).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sparedof.errors import NonFiniteError

_gesdd: Any = None


def _lapack_gesdd() -> Any:
    global _gesdd
    if _gesdd is None:
        from scipy.linalg.lapack import dgesdd

        _gesdd = dgesdd
    return _gesdd


def _svd(A: np.ndarray, full: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if A.size:
        U, s, Vt, info = _lapack_gesdd()(A, compute_uv=1, full_matrices=int(full))
        if info == 0:  # LAPACK's factors are Fortran-ordered: C order, as numpy's
            return np.ascontiguousarray(U), s, np.ascontiguousarray(Vt)
    if not math.isfinite(A.sum()):
        raise NonFiniteError(f"a task's Jacobian holds non-finite values: {A.tolist()}")
    return np.linalg.svd(A, full_matrices=full)  # empty, or gesdd did not converge


def svd_full(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD A = U diag(s) Vt (U m×m, Vt n×n), s descending.

    Raises:
        NonFiniteError: A holds NaN or inf.
    """
    return _svd(A, True)


def svd_thin(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thin SVD A = U diag(s) Vt (U m×k, Vt k×n, k = min(m, n)), s descending.

    Cheaper than :func:`svd_full` (no m×m U); its Vt is the full n×n one when m ≥ n.
    Raises NonFiniteError as :func:`svd_full`.
    """
    return _svd(A, False)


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
