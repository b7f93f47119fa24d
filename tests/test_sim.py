"""The simulator: plant integration, velocity limits, faults, task switches, sensors, log."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sparedof import errors
from sparedof.log import Log
from sparedof.resolve import Stack
from sparedof.robot import Robot
from sparedof.sim import (
    TRUE_NULL_RTOL,
    FeatureSensor,
    JointFault,
    Progress,
    Simulation,
    Switchable,
    TaskSwitch,
    TaskTruth,
)
from sparedof.subspace import null_space
from sparedof.tasks import Posture
from sparedof.tasks.base import State

GOAL = -math.pi / 3


def _posture_sim(robot: Robot, gain: float = 1.0, events=(), wrap: bool = False, **kw):
    task = Posture(robot, {"joint3": GOAL}, gain=gain)
    stack = Stack([Switchable(task, on=False) if wrap else task])
    q0 = np.array([0.0, -0.9, math.pi / 6, 1.5])
    return Simulation(robot, stack, dt=0.01, q0=q0, events=events, **kw)


def test_plant_integrates_the_clipped_command(arm4dof: Robot) -> None:
    log = _posture_sim(arm4dof, gain=1.0).run(1.0, progress=False)
    assert len(log) == 100
    np.testing.assert_allclose(log.t, np.arange(100) * 0.01)
    applied = np.clip(log.command, -arm4dof.v_max, arm4dof.v_max)
    np.testing.assert_allclose(np.diff(log.q, axis=0), applied[:-1] * 0.01, atol=1e-15)
    # the posture alone: theta3 error decays like exp(-t) with the step's Euler factor
    e = log.q[:, 2] - GOAL
    np.testing.assert_allclose(e[1:] / e[:-1], 1 - 0.01, rtol=1e-7)  # damping 1e-3: 1e-8
    assert log.joint_names == list(arm4dof.joint_names)
    assert log.meta["robot"]["name"] == "arm4dof"
    assert log.tasks["posture"]["error"].shape == (100, 1)


def test_velocity_is_clipped_to_v_max(arm4dof: Robot) -> None:
    log = _posture_sim(arm4dof, gain=100.0).run(0.2, progress=False)
    speed = np.abs(np.diff(log.q, axis=0)) / 0.01
    assert np.all(speed <= arm4dof.v_max + 1e-9)
    assert speed[:, 2].max() == pytest.approx(arm4dof.v_max[2])
    assert np.abs(log.command[0, 2]) > arm4dof.v_max[2]  # the stack asked for more


def test_joint_lock_and_free_fault(arm4dof: Robot) -> None:
    locked = _posture_sim(arm4dof, events=[JointFault(0.5, "joint3", "lock")]).run(1.0)
    k = 50
    assert locked.q[k - 1, 2] != locked.q[k - 2, 2]  # it moved before
    assert np.all(locked.q[k + 1 :, 2] == locked.q[k, 2])  # held from the fault on
    free = _posture_sim(arm4dof, events=[JointFault(0.5, 2, "free", velocity=0.2)]).run(1.0)
    np.testing.assert_allclose(np.diff(free.q[k:, 2]), 0.2 * 0.01, rtol=1e-12)
    assert free.meta["events"][0]["mode"] == "free"


def test_task_switch_on_at_t(arm4dof: Robot) -> None:
    sim = _posture_sim(arm4dof, wrap=True, events=[TaskSwitch(0.3, "posture", on=True)])
    log = sim.run(0.6, progress=False)
    k = 30
    assert np.all(log.q[: k + 1, 2] == log.q[0, 2])  # off: nothing moves
    assert log.q[-1, 2] < log.q[k, 2] - 0.01  # on: theta3 heads to -pi/3
    np.testing.assert_array_equal(log.tasks["posture"]["active"][:k], 0.0)
    np.testing.assert_array_equal(log.tasks["posture"]["active"][k:], 1.0)


def test_bad_input_raises_and_names_the_value(arm4dof: Robot) -> None:
    stack = Stack([Posture(arm4dof, {"joint3": GOAL})])
    q0 = np.zeros(4)
    with pytest.raises(errors.ConfigurationError, match="dt"):
        Simulation(arm4dof, stack, dt=0.0, q0=q0)
    with pytest.raises(errors.ShapeError, match=r"\(4,\)"):
        Simulation(arm4dof, stack, dt=0.01, q0=np.zeros(3))
    with pytest.raises(errors.NonFiniteError):
        Simulation(arm4dof, stack, dt=0.01, q0=[0, np.nan, 0, 0])
    with pytest.raises(errors.JointNotFound, match="joint3"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(1.0, "elbow")])
    with pytest.raises(errors.JointNotFound):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(1.0, 7)])
    with pytest.raises(errors.ConfigurationError, match="lock"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(1.0, 0, "melt")])
    with pytest.raises(errors.NameNotFound, match="posture"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[TaskSwitch(1.0, "servo")])
    with pytest.raises(errors.ConfigurationError, match="Switchable"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[TaskSwitch(1.0, "posture")])
    with pytest.raises(errors.ConfigurationError, match="t >= 0"):
        Simulation(arm4dof, stack, dt=0.01, q0=q0, events=[JointFault(-1.0, 0)])
    sim = Simulation(arm4dof, stack, dt=0.01, q0=q0)
    with pytest.raises(errors.ConfigurationError, match="duration"):
        sim.run(-1.0)


def test_saved_run_round_trips(arm4dof: Robot, tmp_path) -> None:
    log = _posture_sim(arm4dof, meta={"name": "posture-only"}).run(0.2, progress=False)
    back = Log.load(log.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.q, log.q)
    np.testing.assert_array_equal(back.tasks["posture"]["error"], log.tasks["posture"]["error"])
    assert back.meta["name"] == "posture-only"
    assert back.meta["robot"] == log.meta["robot"]


def test_progress_bar_only_when_asked(capsys: pytest.CaptureFixture[str]) -> None:
    bar = Progress(10, "x")  # pytest's stderr is not a terminal
    assert not bar.enabled
    bar.update(5)
    bar.close()
    assert capsys.readouterr().err == ""
    bar = Progress(10, "case2", enabled=True)
    for k in range(1, 11):
        bar.update(k)
    bar.close()
    err = capsys.readouterr().err
    assert "case2" in err and "100.0%" in err and err.endswith("\n")


def test_true_null_space_of_the_papers_jacobian() -> None:
    # the true J printed in the paper's §3.1: rank 3, null vector ∝ (0, 2/3, -1, 1)
    from sparedof.estimation.paper import PAPER_JACOBIAN

    N = null_space(PAPER_JACOBIAN, rtol=TRUE_NULL_RTOL)
    assert N.shape == (4, 1)
    ref = np.array([0.0, 2 / 3, -1.0, 1.0])
    assert abs(float(N[:, 0] @ ref)) / np.linalg.norm(ref) == pytest.approx(1.0, abs=1e-12)
    assert null_space(np.eye(3), rtol=TRUE_NULL_RTOL).shape == (3, 0)


# ----------------------------------------------------------------- sensors (need features)
@pytest.fixture(scope="module")
def rig():
    from sparedof.features import paper_rig

    return paper_rig()


def test_feature_sensor_is_the_true_projection(rig) -> None:
    sensor = FeatureSensor(rig.features)
    state = State(0.0, np.asarray(rig.q0, dtype=float))
    np.testing.assert_array_equal(sensor(state), rig.features.value(rig.q0))
    assert sensor.size == 8


def test_feature_sensor_noise_and_quantisation(rig) -> None:
    state = State(0.0, np.asarray(rig.q0, dtype=float))
    truth = rig.features.value(rig.q0)
    noisy = FeatureSensor(rig.features, noise_px=0.5, seed=3)
    samples = np.array([noisy(state) for _ in range(4000)]) - truth
    assert abs(samples.mean()) < 0.02
    assert samples.std() == pytest.approx(0.5, rel=0.03)
    again = FeatureSensor(rig.features, noise_px=0.5, seed=3)
    np.testing.assert_array_equal(again(state), samples[0] + truth)  # seeded: reproducible
    grid = FeatureSensor(rig.features, quantize_px=1.0)(state)
    np.testing.assert_array_equal(grid, np.round(truth))
    with pytest.raises(errors.ConfigurationError, match="noise_px"):
        FeatureSensor(rig.features, noise_px=-1.0)
    with pytest.raises(errors.ConfigurationError, match="quantize_px"):
        FeatureSensor(rig.features, quantize_px=0.0)


def test_point_behind_a_camera_raises(rig) -> None:
    from sparedof.camera import PinholeCamera
    from sparedof.features import ImageFeatures

    # a camera between the cameras of the rig and the arm, looking away from the arm
    away = PinholeCamera.looking_at(eye=(1.0, 0.0, 0.55), target=(2.0, 0.0, 0.55), name="away")
    sensor = FeatureSensor(ImageFeatures([away], rig.points))
    with pytest.raises(errors.NotVisibleError):
        sensor(State(0.0, np.asarray(rig.q0, dtype=float)))


def test_live_view_runs_in_real_time(arm4dof: Robot) -> None:
    import time
    import urllib.request

    sim = _posture_sim(arm4dof, viz=True)
    t0 = time.perf_counter()
    log = sim.run(0.3, progress=False)
    try:
        assert time.perf_counter() - t0 >= 0.25  # paced to the simulated time
        assert len(log) == 30
        assert "127.0.0.1" in sim.live.url
        with urllib.request.urlopen(sim.live.url, timeout=5) as page:
            assert page.status == 200
    finally:
        sim.live.close()


# ----------------------------------------------------------------- truth, passed explicitly
def _servo_sim(rig, truth, seconds=0.33):
    from sparedof.estimation import JacobianEstimator
    from sparedof.tasks import AdaptiveVisualServo

    est = JacobianEstimator(100.0 * np.vstack([np.eye(4), np.eye(4)]), detector="gap")
    servo = AdaptiveVisualServo(FeatureSensor(rig.features), rig.target, est, gain=10.0)
    sim = Simulation(rig.robot, Stack([servo]), dt=0.033, q0=rig.q0, truth=truth)
    return sim.run(seconds, progress=False)


def test_truth_is_recorded_only_when_given(rig) -> None:
    log = _servo_sim(rig, [TaskTruth("servo", rig.features, rig.target)])
    servo = log.tasks["servo"]
    np.testing.assert_allclose(servo["points_world"][3], rig.features.points_world(log.q[3]))
    np.testing.assert_allclose(servo["targets_world"][3], rig.target.points(log.t[3]))
    assert [c["name"] for c in log.meta["cameras"]] == [c.name for c in rig.cameras]
    final = log.meta["final"]["servo"]
    truth = null_space(rig.features.jacobian(log.q[-1]), rtol=TRUE_NULL_RTOL)
    np.testing.assert_allclose(np.abs(np.asarray(final["true_null_space"])), np.abs(truth))
    assert np.asarray(final["redundant_directions"]).shape[0] == 4
    # without truth: the controller's own view only (its detected directions), no world
    bare = _servo_sim(rig, [])
    assert "points_world" not in bare.tasks["servo"] and "cameras" not in bare.meta
    assert set(bare.meta["final"]["servo"]) == {"redundant_directions", "feasible", "feasibility"}
    np.testing.assert_array_equal(bare.q, log.q)  # truth changes nothing in the run


def test_truth_names_a_task_of_the_stack(rig) -> None:
    with pytest.raises(errors.NameNotFound, match="servo"):
        _servo_sim(rig, [TaskTruth("camera", rig.features)])
    with pytest.raises(errors.ConfigurationError, match="two TaskTruth"):
        _servo_sim(rig, [TaskTruth("servo", rig.features), TaskTruth("servo")])
    with pytest.raises(errors.ConfigurationError, match="TaskTruth"):
        _servo_sim(rig, [("servo", rig.features)])


# ----------------------------------------------------------------- the parts, alone
def test_plant_clips_and_faulty_joints_ignore_their_command() -> None:
    from sparedof.sim import Plant

    plant = Plant(np.zeros(3), np.array([1.0, np.inf, 0.0]))  # 0: no limit
    plant.move(np.array([5.0, -5.0, 7.0]), 0.1)
    np.testing.assert_allclose(plant.q, [0.1, -0.5, 0.7])
    plant.fault(1, 0.0)  # locked
    plant.fault(2, -0.2)  # free, back-driven
    plant.move(np.array([5.0, 5.0, 5.0]), 0.1)
    np.testing.assert_allclose(plant.q, [0.2, -0.5, 0.68])


def test_schedule_sorts_checks_and_hands_out_due_events(arm4dof: Robot) -> None:
    from sparedof.sim.events import Schedule, pop_due

    tasks = [Switchable(Posture(arm4dof, {"joint3": GOAL}), on=False)]
    schedule = Schedule(
        [JointFault(0.5, "joint2"), TaskSwitch(0.2, "posture")], tasks, arm4dof.joint_index
    )
    queue = schedule.pending()
    assert pop_due(queue, 0.1) == []
    (switch,) = pop_due(queue, 0.2 - 1e-12)  # due within the 1e-9 s slack
    assert switch == TaskSwitch(0.2, "posture")
    schedule.switch(switch)
    assert tasks[0].active
    assert pop_due(queue, 1.0) == [JointFault(0.5, "joint2")] and queue == []
    assert len(schedule.pending()) == 2  # every run gets the whole schedule again
    with pytest.raises(errors.ConfigurationError, match="TaskSwitch, a JointFault"):
        Schedule([("posture", 0.1)], tasks, arm4dof.joint_index)  # type: ignore[list-item]


def test_final_reads_the_task_contract_only(arm4dof: Robot) -> None:
    from sparedof.tasks import LinearTask

    # a task that reports its own null space (as an adaptive one does) gets a final entry,
    # a model task (null_space None) and a switched-off one do not
    N = np.array([[0.0], [0.6], [-0.8], [0.0]])
    spared = LinearTask(np.eye(4)[:1], null_space=N, name="spared")
    model = Posture(arm4dof, {"joint3": GOAL})
    off = Switchable(LinearTask(np.eye(4)[1:2], null_space=N, name="off"), on=False)
    sim = Simulation(arm4dof, Stack([spared, model, off]), dt=0.01, q0=np.zeros(4))
    final = sim.run(0.05, progress=False).meta["final"]
    assert set(final) == {"spared"}
    np.testing.assert_array_equal(final["spared"]["redundant_directions"], N)
