"""Stuck joints found from the encoders and the command only (issue 16 item 5)."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof import errors
from sparedof.estimation import CertifiedEstimator
from sparedof.estimation.stuck_joints import StuckJointDetector
from sparedof.resolve import Stack
from sparedof.scenario import find_task_file, load_scenario
from sparedof.sim import JointFault, JointRepair, Plant, Simulation
from sparedof.subspace import largest_angle_deg, null_space
from sparedof.tasks import LinearTask, Posture
from sparedof.tasks.base import State
from sparedof.tasks.joint_guard import JointGuard


def _feed(det: StuckJointDetector, steps: int, follow: np.ndarray, rng: np.random.Generator):
    events = []
    for _ in range(steps):
        c = rng.normal(0.0, 3e-3, det.n)
        events += det.update(c, c * follow)
    return events


def test_a_braked_joint_is_found_and_taken_back_when_it_moves_again() -> None:
    rng = np.random.default_rng(0)
    det = StuckJointDetector(3, window=8)
    assert _feed(det, 50, np.ones(3), rng) == []  # healthy: nothing
    found = _feed(det, 8, np.array([1.0, 0.0, 1.0]), rng)  # joint 1 braked
    assert [(e.joint, e.kind) for e in found] == [(1, "stuck")]
    assert det.stuck.tolist() == [False, True, False]
    assert _feed(det, 30, np.array([1.0, 0.0, 1.0]), rng) == []  # stays held
    back = _feed(det, 8, np.ones(3), rng)
    assert [(e.joint, e.kind) for e in back] == [(1, "moving")]
    assert not det.stuck.any()


def test_no_judgement_without_commanded_motion_and_bad_options() -> None:
    det = StuckJointDetector(2, window=4, min_step=1e-3)
    for _ in range(20):
        det.update(np.full(2, 1e-5), np.zeros(2))  # too small to tell
    assert not det.stuck.any()
    with pytest.raises(errors.ConfigurationError, match="release_ratio"):
        StuckJointDetector(2, stuck_ratio=0.1, release_ratio=0.2)
    with pytest.raises(errors.ShapeError):
        det.update(np.zeros(3), np.zeros(2))


def _linear_stack(guard: JointGuard) -> Stack:
    # a rank-2 task on 3 joints, null space given (as an adaptive task reports it)
    J = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    N = np.array([[1.0], [1.0], [-1.0]]) / np.sqrt(3.0)
    task = LinearTask(J, np.array([0.3, -0.2]), null_space=N, gain=2.0, name="task")
    return Stack([guard, task, Posture(3, [0.5, 0.5, 0.5], name="posture")])


def test_the_guard_holds_a_locked_joint_and_the_stack_spares_nothing_through_it() -> None:
    guard = JointGuard(3, probe=0.05)
    stack = _linear_stack(guard)
    plant = Plant(np.zeros(3), np.full(3, 2.0))
    dt = 0.01
    for k in range(200):
        if k == 50:
            plant.fault(2, 0.0)
        if k == 150:
            plant.repair(2)
        v = stack.solve(State(k * dt, plant.q.copy()), dt)
        if 70 <= k < 150:
            assert guard.stuck.tolist() == [False, False, True]
            # below the guard nothing moves joint 2 but its probe, and the task's
            # null space (which needs joint 2) is no room for the posture
            assert abs(abs(v[2]) - 0.05) < 1e-6
            assert stack.report[1].free_space.shape[1] == 0
        plant.move(v, dt)
    kinds = [(e.joint, e.kind) for e in guard.events]
    assert kinds == [(2, "stuck"), (2, "moving")]
    assert 50 < guard.events[0].step <= 60 and 150 < guard.events[1].step <= 160
    assert not guard.stuck.any() and stack.report[1].free_space.shape[1] == 1


def _paper(joint: str, mode: str = "lock", **extra: object) -> dict:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    params = {"case": "2", "fault_joint": joint, "fault_at": 15.0, "fault_mode": mode, **extra}
    (run,) = sf.build(params).runs
    log = run.execute(progress=False)
    e = np.asarray(log.tasks["servo"]["error"]).reshape(len(log), -1)

    def rms(a: float, b: float) -> float:
        m = (log.t >= a) & (log.t < b)
        return float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else float("nan")

    from sparedof.report import summarize_run

    s = summarize_run(log)
    return {"ratio": rms(25, 50.1) / rms(5, 15), "red": s["tasks"]["servo"]["redundancy"],
            "held": s["tasks"]["joint_guard"]["held_joints"], "log": log}  # fmt: skip


@pytest.mark.parametrize("joint", ["joint2", "joint4"])
def test_paper_arm_a_locked_joint_keeps_the_image_error(joint: str) -> None:
    out = _paper(joint)
    assert out["ratio"] <= 1.5
    assert out["red"]["count"] == 0 and out["red"]["true_count"] == 0  # 0 left
    assert out["red"]["feasible"] and out["red"]["true_feasible"]
    assert out["held"][0]["joint"] == joint and 15.0 < out["held"][0]["from_s"] < 15.5


def test_paper_arm_joint1_locked_is_infeasible_and_spares_nothing_wrong() -> None:
    out = _paper("joint1")
    red = out["red"]
    assert red["feasible"] is False and red["true_feasible"] is False
    # what is spared lies in the true null space of the joints left
    assert red["count"] <= red["true_count"]
    assert red["count"] == 0 or red["null_angle_deg"] < 5.0


def test_paper_arm_a_repaired_joint_is_taken_back_and_free_differs_from_lock() -> None:
    out = _paper("joint2", repair_at=30.0)
    assert out["held"][0]["to_s"] is not None and 30.0 < out["held"][0]["to_s"] < 31.0
    assert out["red"]["count"] == 1 and out["red"]["null_angle_deg"] < 5.0
    free = _paper("joint3", "free", duration=18.0)["log"]
    locked = _paper("joint3", "lock", duration=18.0)["log"]
    k = int(np.searchsorted(locked.t, 16.0))
    assert np.all(locked.q[k:, 2] == locked.q[k, 2])
    assert np.ptp(free.q[k:, 2]) > 0.01  # moved by the arm's dynamics


def test_a_free_joint_sags_under_gravity_in_a_plain_simulation(arm4dof) -> None:
    q0 = np.array([0.0, -0.3, 0.5, 0.3])
    stack = Stack([Posture(arm4dof, q0, gain=1.0)])
    log = Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(0.1, 1, "free")]).run(1.0)
    assert log.q[-1, 1] > q0[1] + 0.01  # a positive pitch turns +x towards -z: it falls
    repaired = [JointFault(0.1, 1, "free"), JointRepair(0.5, 1)]
    log2 = Simulation(arm4dof, stack, dt=0.01, q0=q0, events=repaired).run(1.0)
    assert abs(log2.q[-1, 1] - q0[1]) < abs(log.q[-1, 1] - q0[1])
    with pytest.raises(errors.ConfigurationError, match="friction"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(0.1, 1, "free", friction=-1)])


def test_the_guard_refuses_an_estimator_it_cannot_pause() -> None:
    with pytest.raises(errors.ConfigurationError, match="pause_detection"):
        JointGuard(4, estimators=[object()])


def _plant_rank3(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(8, 8)))
    V, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    return U[:, :3] @ np.diag([1400.0, 1100.0, 600.0]) @ V[:, :3].T


def _drive(est: CertifiedEstimator, J: np.ndarray, steps: int, seed: int, held: int = -1) -> None:
    """Random motion plus the requested excitation on a linear plant; joint ``held`` braked."""
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        D, a = est.excitation_request()
        step = 0.005 * rng.normal(size=J.shape[1])
        if D.shape[1]:
            step += D @ (a * rng.choice((-1.0, 1.0), size=D.shape[1]))
        if held >= 0:
            step[held] = 0.0
        est.update(step, J @ step)


def test_certified_estimator_pauses_its_detection_while_a_joint_is_held() -> None:
    J = _plant_rank3(7)
    est = CertifiedEstimator(np.zeros((8, 4)))
    _drive(est, J, 300, 3)
    N = est.redundant_directions.copy()
    assert N.shape[1] == 1 and largest_angle_deg(N, null_space(J)) < 4.0
    before = est.excitation_request()
    assert before[0].shape[1] > 0  # it keeps exciting the latched direction (maintain)
    JointGuard(4, estimators=[est])  # accepted: it has pause_detection
    est.pause_detection(True)
    assert est.detection_paused
    assert est.excitation_request()[0].shape == (4, 0)  # nothing asked of a held joint
    np.testing.assert_array_equal(est.J, est.control.J)  # untruncated while paused
    # the plant changes (rank 4) while joint 0 is held: no statement, the latch stays
    J2 = J + 300.0 * np.outer(np.random.default_rng(0).normal(size=8) / 3, N[:, 0])
    events = len(est.detections)
    _drive(est, J2, 300, 4, held=0)
    assert len(est.detections) == events
    np.testing.assert_array_equal(est.redundant_directions, N)
    est.pause_detection(False)
    assert not est.detection_paused
    np.testing.assert_array_equal(est.excitation_request()[0], before[0])
    assert np.allclose(est.J @ N, 0.0)  # truncated again
    _drive(est, J2, 300, 5)  # judged again on the arm as it is now: released
    assert [e.kind for e in est.detections][events:][:1] == ["release"]


def test_paper_arm_certified_detector_a_locked_joint_keeps_the_image_error() -> None:
    out = _paper("joint2", detector="certified")
    assert out["ratio"] <= 1.5  # 3.1 without pause_detection (excitation of the held joint)
    assert out["held"][0]["joint"] == "joint2"
    assert out["red"]["feasible"]
