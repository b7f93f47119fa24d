"""The QP resolution with joint limits: hard bounds that hold, and a problem you can inspect.

A Panda reaches for a point with its hand (a model-based FrameTask) while a posture
task below turns the wrist (joint 7) towards a goal past its upper limit. With
``solver="qp"`` the limits are hard inequalities of every level's QP (OSQP by
default; any installed qpsolvers solver by name), so joint 7 stops at its limit;
``build_qp`` returns the ``qpsolvers.Problem`` of a level before it is solved.

    python examples/04_qp_with_limits.py [SOLVER]    # osqp (default), daqp, proxqp, quadprog
"""

import os
import sys

import numpy as np

import sparedof as sd

solver = sys.argv[1] if len(sys.argv) > 1 else "osqp"
duration = float(os.environ.get("SPAREDOF_EXAMPLE_DURATION", "4"))  # s

robot = sd.Robot.load("panda")
q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
goal = robot.frame_position(q0, "panda_hand_tcp") + np.array([0.1, 0.1, -0.1])  # m
reach = sd.FrameTask(robot, "panda_hand_tcp", goal, gain=2.0, name="reach")
j7 = robot.joint_index("panda_joint7")
push = sd.Posture(robot, {"panda_joint7": robot.q_max[j7] + 0.5}, gain=2.0, name="push")
stack = sd.Stack([reach, push], limits=[sd.JointLimits(robot)], solver="qp", qp_solver=solver)

state = sd.State(0.0, q0)
problem = stack.build_qp(state, dt=0.01, level=1)  # the posture's QP, after the reach level
print(
    f"level 1 QP: P {problem.P.shape}, bounds on v: lb {problem.lb is not None}, "
    f"G {None if problem.G is None else problem.G.shape}"
)

log = sd.Simulation(robot, stack, dt=0.01, q0=q0).run(duration, progress=False)
lim = sd.JointLimits(robot)
worst = max(lim.violation(q) for q in log.q)
print(f"joint 7: {log.q[0, j7]:+.4f} -> {log.q[-1, j7]:+.4f} rad, limit {robot.q_max[j7]:+.4f}")
print(f"worst limit violation over the run: {worst:.2e} rad")
reached = np.linalg.norm(robot.frame_position(log.q[-1], "panda_hand_tcp") - goal)
print(f"hand {1000 * reached:.1f} mm from the goal; solver {solver}")
for r in stack.report:
    print(f"  level {r.name}: rank {r.rank}, free after {r.free_space.shape[1]}, by {r.solved_by}")
