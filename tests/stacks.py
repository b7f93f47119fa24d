"""Task-stack builders shared by the resolution tests (not a test module)."""

from __future__ import annotations

import numpy as np

from sparedof.tasks import LinearTask, Posture


def frame_task(robot, frame, target, gain=1.0, name="hand"):
    """A position task from the robot's real Jacobian (Pinocchio), as a LinearTask."""
    return LinearTask(
        lambda s: robot.point_jacobian(s.q, frame),
        lambda s: target - robot.frame_position(s.q, frame),
        gain=gain,
        name=name,
    )


def random_stack(robot, rng: np.random.Generator, q, reach=0.05, gain=2.0):
    """Three random levels on the Panda: a hand position ``reach`` m away (std), a random
    1-3 row linear task, a posture towards a random configuration."""
    n = robot.nv
    p = robot.frame_position(q, "panda_hand")
    t1 = frame_task(robot, "panda_hand", p + rng.normal(scale=reach, size=3), gain=gain)
    m2 = int(rng.integers(1, 4))
    t2 = LinearTask(rng.normal(size=(m2, n)), rng.normal(size=m2), name="rand", gain=0.7)
    t3 = Posture(robot, rng.uniform(robot.q_min, robot.q_max), gain=0.5)
    return [t1, t2, t3]
