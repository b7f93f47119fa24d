"""Linear plants shared by the estimator tests (not a test module)."""

from __future__ import annotations

import numpy as np


def plant(m: int, n: int, singular_values: list[float], seed: int = 0) -> np.ndarray:
    """A random (m, n) Jacobian U S Vᵀ with these leading singular values, px/rad."""
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    S = np.zeros((m, n))
    k = len(singular_values)
    S[np.arange(k), np.arange(k)] = singular_values
    return U @ S @ V.T
