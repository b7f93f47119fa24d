"""The damped step kernel against its plain reference, and the SPAREDOF_KERNELS switch."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.resolve import Stack
from sparedof.resolve.damped_kernel import damped_solve, damped_solve_reference, damped_step
from sparedof.resolve.free_space import svd_full, svd_thin
from sparedof.tasks import LinearTask, Posture, State


@pytest.mark.parametrize(("m", "n"), [(1, 1), (3, 1), (2, 7), (6, 7), (12, 7), (20, 18)])
def test_kernel_is_the_reference(rng: np.random.Generator, m: int, n: int) -> None:
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m)
    U, s, Vt = svd_thin(A) if m >= n else svd_full(A)
    exact = np.linalg.solve(A.T @ A + 0.01 * np.eye(n), A.T @ b)  # λ = 0.1, untruncated
    for rank in range(min(m, n) + 1):
        fast = damped_solve(U, s, Vt, rank, b, 0.1)
        ref = damped_solve_reference(U, s, Vt, rank, b, 0.1)
        if n > 1:  # the same operations, in the same order: the same bits
            np.testing.assert_array_equal(fast, ref)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ref, exact, rtol=1e-9, atol=1e-12)


def test_svd_matches_numpy(rng: np.random.Generator) -> None:
    for shape in [(3, 7), (12, 7), (1, 5), (8, 4)]:
        A = rng.normal(size=shape)
        for ours, full in ((svd_full(A), True), (svd_thin(A), False)):
            ref = np.linalg.svd(A, full_matrices=full)
            for x, y in zip(ours, ref, strict=True):
                np.testing.assert_array_equal(x, y)
                assert x.flags.c_contiguous


def test_switch_selects_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SPAREDOF_KERNELS", "reference")
    assert damped_step() is damped_solve_reference
    monkeypatch.setenv("SPAREDOF_KERNELS", "fast")
    assert damped_step() is damped_solve


def test_both_kernels_give_the_same_commands(
    monkeypatch: pytest.MonkeyPatch, rng: np.random.Generator
) -> None:
    n = 6
    J, e = rng.normal(size=(3, n)), rng.normal(size=3)
    out = {}
    for kind in ("fast", "reference"):
        monkeypatch.setenv("SPAREDOF_KERNELS", kind)  # read once, when the stack is built
        stack = Stack([LinearTask(J, e, name="t"), Posture(n, np.ones(n))])
        out[kind] = stack.solve(State(0.0, np.zeros(n)), 0.01)
    np.testing.assert_allclose(out["fast"], out["reference"], rtol=1e-12, atol=1e-14)
