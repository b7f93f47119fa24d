"""Redundancy detection in closed loop, on the paper's plant and on random plants.

The loop sees only (Δθ, Δx): a proportional controller, damped least squares on the
estimate (damping 20), tracks a moving target in the range of the true J. The true
J is used only to simulate the sensor and to score the result.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from sparedof.estimation import DetectionEvent, GapDetector, JacobianEstimator, PivotDetector
from sparedof.estimation.paper import PAPER_JACOBIAN, PAPER_PRIOR

# The paper's true Jacobian (§3.1, the matrix mislabelled Ĵ(0)): 8×4, rank 3.
J_PAPER = PAPER_JACOBIAN
J0_PAPER = PAPER_PRIOR


def null_space(J: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    _, s, Vt = np.linalg.svd(J)
    rank = int(np.sum(s > tol * s[0]))
    return Vt[rank:].T


def max_angle_deg(A: np.ndarray, B: np.ndarray) -> float:
    """Largest principal angle between span(A) and span(B) (same dimension), degrees."""
    c = np.linalg.svd(A.T @ B, compute_uv=False)
    return float(np.degrees(np.arccos(np.clip(c.min(), -1.0, 1.0))))


def closed_loop(
    est: JacobianEstimator,
    plant: Callable[[float], np.ndarray],
    dt: float,
    duration: float,
    *,
    amp: float = 0.1,
    secondary: Callable[[float, np.ndarray], np.ndarray] | None = None,
    probe: Callable[[float], np.ndarray] | None = None,
    seed: int = 0,
) -> dict:
    """Run the adaptive loop on the linear plant Δx = J(t) Δθ; returns traces."""
    n = est.shape[1]
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, 1.5, size=n) * 2 * np.pi / 5.0
    ph = rng.uniform(0, 2 * np.pi, size=n)
    theta = np.zeros(n)
    x = plant(0.0) @ theta
    err, rank = [], []
    for k in range(round(duration / dt)):
        t = k * dt
        x_d = plant(t) @ (amp * np.sin(w * t + ph))  # a moving target in the range of J
        Jh = est.J
        e = x_d - x
        v = np.linalg.solve(Jh.T @ Jh + 400.0 * np.eye(n), Jh.T @ (10.0 * e))
        if secondary is not None:  # a lower task, confined to the spared directions
            N = est.redundant_directions
            v = v + N @ (N.T @ secondary(t, theta))
        dtheta = v * dt
        if probe is not None:
            dtheta = dtheta + probe(t)
        x_new = x + plant(t) @ dtheta
        est.update(dtheta, x_new - x)
        theta, x = theta + dtheta, x_new
        err.append(float(np.linalg.norm(e)))
        rank.append(est.rank)
    return {"err": np.array(err), "rank": np.array(rank), "theta": theta}


@pytest.mark.parametrize("dt", [0.01, 0.033])
def test_paper_plant_gap_finds_the_null_direction(dt):
    est = JacobianEstimator(J0_PAPER, rho=0.8, P0=np.eye(4), detector="gap")
    pivot = JacobianEstimator(J0_PAPER, rho=0.8, P0=np.eye(4), detector="pivot")
    n_true = null_space(J_PAPER)
    assert n_true.shape == (4, 1)
    for e in (est, pivot):
        closed_loop(e, lambda t: J_PAPER, dt, 8.0)
    detects = [ev for ev in est.detections if ev.kind == "detect"]
    assert len(detects) == 1, est.detections
    ev = detects[0]
    assert isinstance(ev, DetectionEvent) and ev.detector == "gap"
    assert ev.directions.shape == (4, 1)
    angle = max_angle_deg(ev.directions, n_true)
    assert angle < 2.0
    assert max_angle_deg(est.redundant_directions, n_true) < 2.0
    assert est.rank == 3
    # truncated: J N = 0 exactly as exposed, and never refilled
    assert np.linalg.norm(est.J @ est.redundant_directions) < 1e-9 * np.linalg.norm(est.J)
    # the detection time and the angle of both detectors, for the record (-s shows them)
    line = f"dt={dt}: gap at {ev.step * dt:.2f} s, {angle:.4f} deg"
    for pe in pivot.detections:
        k = pe.directions.shape[1]
        # angle from the true null direction to the detected span
        a = np.degrees(np.arccos(min(1.0, np.linalg.norm(pe.directions.T @ n_true))))
        line += f"; pivot {pe.kind} at {pe.step * dt:.2f} s, k={k}" + (
            f", null vector {a:.1f} deg from span(N)" if k else ""
        )
    print(line)
    # the paper's observation holds: detection only after the estimate converged
    assert ev.step * dt > 0.5


def test_pivot_detector_uses_u_columns_and_orthogonal_projector():
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="pivot")
    closed_loop(est, lambda t: J_PAPER, 0.01, 4.0)
    events = [ev for ev in est.detections if ev.kind == "detect"]
    assert events, "the pivots never triggered"
    N = events[0].directions
    np.testing.assert_allclose(N.T @ N, np.eye(N.shape[1]), atol=1e-12)
    if est.rank < 4:  # still latched: the exposed estimate is Ĵ (I − N Nᵀ)
        Nl = est.redundant_directions
        np.testing.assert_allclose(est.J @ Nl, 0.0, atol=1e-9 * np.abs(est.J).max())


def random_plant(m: int, n: int, r: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.zeros(min(m, n))
    s[:r] = rng.uniform(300.0, 1500.0, size=r)
    S = np.zeros((m, n))
    S[: s.size, : s.size] = np.diag(s)
    return U @ S @ V.T


@pytest.mark.parametrize(
    "m,n,r",
    [(8, 4, 4), (8, 4, 3), (6, 5, 3), (10, 6, 3), (12, 7, 4), (8, 7, 7), (14, 6, 5)],
)
def test_random_plants_exactly_n_minus_r_directions(m, n, r):
    J = random_plant(m, n, r, seed=m * 100 + n * 10 + r)
    J0 = 100.0 * np.vstack([np.eye(n)] * (m // n + 1))[:m]
    est = JacobianEstimator(J0, rho=0.8, detector="gap")
    out = closed_loop(est, lambda t: J, 0.01, 6.0, seed=r)
    assert np.all(np.isfinite(est.J))
    if n == r:
        assert est.detections == []
        assert est.rank == n
        return
    # the redundancy may be found in steps (null directions converge one by one),
    # never released, never more than n - r
    ks = [ev.directions.shape[1] for ev in est.detections]
    assert [ev.kind for ev in est.detections] == ["detect"] * len(ks)
    assert ks == sorted(ks) and ks[-1] == n - r, ks
    assert est.rank == r
    assert max_angle_deg(est.redundant_directions, null_space(J)) < 2.0
    assert out["rank"][-1] == r


def test_unknown_is_not_redundant_wide_prior():
    """A 4×7 prior drives only 4 joints: the other 3 are unknown, never called redundant."""
    m, n = 4, 7
    J = random_plant(m, n, 4, seed=11)  # genuinely redundant: a 3-dim null space
    J0 = 100.0 * np.eye(m, n)
    est = JacobianEstimator(J0, rho=0.8, detector="gap")
    closed_loop(est, lambda t: J, 0.01, 5.0)
    assert est.detections == []
    assert est.rank == n
    unknown = est.unknown_directions
    assert unknown.shape == (n, 3)
    assert max_angle_deg(unknown, np.eye(n)[:, 4:]) < 1e-6  # exactly the unexcited joints
    # the pivot detector sees those directions wind up, and must not call them redundant
    # (it does flag excited directions whose information collapsed: the paper's D is a
    # trigger, not a direction; see test_paper_plant_gap_finds_the_null_direction)
    piv = JacobianEstimator(J0, rho=0.8, detector="pivot")
    closed_loop(piv, lambda t: J, 0.01, 5.0)
    for ev in piv.detections:
        assert np.linalg.norm(ev.directions[4:, :], 2) < 0.1  # nothing of joints 5-7
    # probing makes them known: then the true 3-dim null space is found
    rng = np.random.default_rng(4)
    probed = JacobianEstimator(J0, rho=0.8, detector="gap")
    closed_loop(
        probed,
        lambda t: J,
        0.01,
        6.0,
        probe=lambda t: np.r_[np.zeros(4), 2e-3 * rng.normal(size=3)] if t < 2.0 else np.zeros(n),
    )
    assert probed.redundant_directions.shape == (n, 3)
    assert max_angle_deg(probed.redundant_directions, null_space(J)) < 2.0


def test_latch_holds_while_a_lower_task_moves_along_n():
    """Hysteresis: the spared direction is used, the estimate stays truncated."""
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    closed_loop(est, lambda t: J_PAPER, 0.01, 2.0)
    assert est.rank == 3
    N0 = est.redundant_directions.copy()
    target = np.array([0.0, 0.3, -np.pi / 3, 0.3])
    sigma4 = []

    def secondary(t, theta):
        sigma4.append(est.singular_values[-1] / est.singular_values[-2])
        return 2.0 * (target - theta)

    out = closed_loop(est, lambda t: J_PAPER, 0.01, 4.0, secondary=secondary, seed=1)
    assert not [ev for ev in est.detections if ev.kind == "release"]
    assert np.all(out["rank"] == 3)
    assert max(sigma4) < 1e-9  # never refilled
    assert max_angle_deg(est.redundant_directions, null_space(J_PAPER)) < 1.0
    assert max_angle_deg(est.redundant_directions, N0) < 1.0
    # the lower task really moved along N
    assert abs(out["theta"] @ N0[:, 0]) > 0.1


def test_release_when_the_rank_grows():
    """A plant whose rank grows from 3 to 4 at t = 3 s: motion along N releases the latch."""
    n_true = null_space(J_PAPER)[:, 0]
    bump = np.linalg.svd(J_PAPER)[0][:, 3] * 800.0  # a new gain along the old null direction
    J_after = J_PAPER + np.outer(bump, n_true)
    switch = 3.0

    def plant(t):
        return J_PAPER if t < switch else J_after

    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    steps_at_switch = []

    def secondary(t, theta):
        if t >= switch and not steps_at_switch:
            steps_at_switch.append(est.steps)
        return np.array([0.0, 0.5, -1.0, 1.0]) * 0.2 * np.cos(2.0 * t)

    out = closed_loop(est, plant, 0.01, 6.0, secondary=secondary)
    kinds = [(ev.kind, ev.step) for ev in est.detections]
    assert kinds[0][0] == "detect" and kinds[0][1] < steps_at_switch[0]
    releases = [s for k, s in kinds if k == "release"]
    assert len(releases) == 1 and releases[0] >= steps_at_switch[0]
    assert releases[0] - steps_at_switch[0] < 50  # within half a second at 10 ms
    assert est.rank == 4 and out["rank"][-1] == 4
    assert not [s for k, s in kinds if k == "detect" and s > releases[0]]
    # and the estimate then learns the new rank-4 plant
    assert np.linalg.svd(est.J, compute_uv=False)[-1] > 100.0


def test_explicit_release_and_detector_objects():
    det = GapDetector(gap=0.05, refresh=5)
    est = JacobianEstimator(J0_PAPER, rho=0.8, detector=det)
    closed_loop(est, lambda t: J_PAPER, 0.01, 2.0)
    assert est.rank == 3
    twin = est.copy()
    est.release()
    assert est.rank == 4 and est.redundant_directions.shape == (4, 0)
    assert est.detections[-1].kind == "release"
    assert est.detections[-1].directions.shape == (4, 0)
    assert twin.rank == 3  # the copy is independent
    est.release()  # nothing latched: no new event
    assert [ev.kind for ev in est.detections] == ["detect", "release"]
    # the rank is still 3, so it is found again after the quiet period
    closed_loop(est, lambda t: J_PAPER, 0.01, 1.0)
    assert est.rank == 3
    assert isinstance(JacobianEstimator(J0_PAPER, detector=PivotDetector()).detector, PivotDetector)


def test_rest_is_not_redundancy():
    """A robot at rest winds every direction up together: no pivot collapses relative to
    the others, and the dead zone freezes the estimate, so nothing is detected."""
    for kind in ("gap", "pivot"):
        est = JacobianEstimator(J0_PAPER, rho=0.8, detector=kind)
        for _ in range(5000):
            est.update(np.zeros(4), np.zeros(8))
        assert est.detections == [] and est.steps == 0


def test_detector_object_is_not_shared_and_plain_covariance_works():
    det = GapDetector()
    a = JacobianEstimator(J0_PAPER, detector=det)
    b = JacobianEstimator(J0_PAPER, detector=det)
    closed_loop(a, lambda t: J_PAPER, 0.01, 2.0)
    assert a.rank == 3 and b.rank == 4 and not det.latched
    assert a.detector is not det and b.detector is not det
    # the plain P loses definiteness on degenerate runs; a detector on it must not raise
    for kind in ("gap", "pivot"):
        est = JacobianEstimator(
            J0_PAPER, covariance="plain", detector=kind, d_max=np.inf, dead_zone=0.0
        )
        with np.errstate(all="ignore"):
            for _ in range(400):
                est.update(np.array([1e-3, -1e-3, 0.0, 0.0]), np.zeros(8))
        assert est.steps == 400


def test_latched_directions_track_a_moving_null_space():
    """J(t) = J R(t): the null direction turns by 20° over 4 s; N follows it."""
    n0 = null_space(J_PAPER)[:, 0]
    other = np.array([1.0, 0.0, 0.0, 0.0])  # orthogonal to n0 (its first entry is 0)
    A = np.outer(other, n0) - np.outer(n0, other)  # generator of the turn in that plane

    def R(t):
        a = np.radians(20.0) * min(max(t - 2.0, 0.0), 4.0) / 4.0
        return np.eye(4) + np.sin(a) * A + (1 - np.cos(a)) * (A @ A)

    def plant(t):
        return J_PAPER @ R(t)

    est = JacobianEstimator(J0_PAPER, rho=0.8, detector="gap")
    closed_loop(est, plant, 0.01, 7.0, secondary=lambda t, th: 0.2 * np.cos(2 * t) * n0)
    truth = null_space(plant(7.0))
    assert max_angle_deg(truth, n0[:, None]) > 19.0  # it did turn
    assert est.rank == 3
    assert max_angle_deg(est.redundant_directions, truth) < 2.0
