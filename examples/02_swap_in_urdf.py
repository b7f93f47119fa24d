"""Swap in your own URDF: the same adaptive servo and posture, on any serial robot.

    python examples/02_swap_in_urdf.py [URDF] [TOOL_FRAME]   # default: robots/prismatic5

Cameras are placed automatically around the tool. The servo needs no prior: it
first identifies its Jacobian by small exploratory motions (the target holds still
meanwhile), then tracks a small circle and spares only the n − 3 directions its
evidence certifies (sparedof.estimation.CertifiedEstimator, the default).
The ready-made version is ``sparedof run tasks/urdf_swap.py --param urdf=...``.
"""

import os
import sys
from pathlib import Path

import numpy as np

import sparedof as sd

here = Path(__file__).resolve().parent.parent
urdf = sys.argv[1] if len(sys.argv) > 1 else here / "robots/prismatic5/prismatic5.urdf"
tool = sys.argv[2] if len(sys.argv) > 2 else "tool"
duration = float(os.environ.get("SPAREDOF_EXAMPLE_DURATION", "10"))  # s

robot = sd.Robot.from_urdf(urdf)  # revolute, prismatic, continuous; fixed joints between
n, dt, hold_s = robot.nv, 0.02, 1.5  # s: the identification phase (about 6 n + 8 steps)
q0 = np.clip([0.0, 0.15, -0.3, 0.1, 0.6] if n == 5 else robot.q_neutral, robot.q_min, robot.q_max)
p0 = robot.frame_position(q0, tool)
circle = sd.Circle(p0 - (0, 0.025, 0), diameter=0.05, period=5.0, cycles=100)
ring = circle.sample(48)
cams = sd.place_stereo(robot, tool, q0, extra_points=ring, baseline_deg=90.0).cameras
features = sd.ImageFeatures(cams, sd.FramePoints(robot, tool))

target = sd.ImageTarget(cams, [p0], lambda t: circle(max(0.0, t - hold_s)))
servo = sd.AdaptiveVisualServo(sd.FeatureSensor(features), target, gain=10.0, name="servo")
posture = sd.Posture(robot, q0, gain=1.0)
stack = sd.Stack([servo, posture], limits=[sd.JointLimits(robot)])
log = sd.Simulation(robot, stack, dt=dt, q0=q0).run(duration, progress=False)

N = servo.estimator.redundant_directions
truth = sd.subspace.null_space(features.jacobian(log.q[-1]), rtol=1e-6)  # Pinocchio's
angle = sd.subspace.largest_angle_deg(N, truth) if N.shape[1] == truth.shape[1] else 90.0
print(f"{robot.name}: {n} joints {robot.joint_names}")
print(
    f"found {N.shape[1]} redundant directions (n - 3 = {n - 3}), at t = "
    f"{[round(d.t, 2) for d in log.detections if d.kind == 'detect']} s"
)
print(f"angle to Pinocchio's null space: {angle:.2f} deg")
