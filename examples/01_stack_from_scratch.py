"""Define a stack in Python from scratch: robot, cameras, an adaptive servo, a posture.

The paper's experiment, built piece by piece: sparedof's 4-DoF arm, two fixed
cameras, two points on its hand tracking a circle. The adaptive servo learns its
Jacobian from what it sees, finds the one joint direction it does not need, and
spares it to the posture task below (θ3 → −π/3).

    python examples/01_stack_from_scratch.py          # 20 s of simulated time
"""

import os

import numpy as np

import sparedof as sd

duration = float(os.environ.get("SPAREDOF_EXAMPLE_DURATION", "20"))  # s

robot = sd.Robot.load("arm4dof")  # robots/arm4dof/arm4dof.urdf
q0 = np.array([0.0, -0.918, np.pi / 6, 1.553])  # rad
cams = sd.StereoRig.looking_at((0.6, -0.05, 0.55), eyes=[(1.6, 0.1, 0.65), (1.6, -0.2, 0.65)])
points = sd.FramePoints(robot, ["point1", "point2"])  # the hand's crossbar
features = sd.ImageFeatures(cams, points)  # 2 cameras x 2 points x (u, v) = 8 px values

# the target: the points carried along a 0.1 m circle, 5 s a turn, seen by the cameras
tip = robot.frame_position(q0, "tool")
circle = sd.Circle(tip - (0.0, 0.05, 0.0), diameter=0.1, period=5.0, cycles=10)
target = sd.ImageTarget(cams, points.positions(q0), circle)

# the servo sees (Δθ, Δx) only: FeatureSensor is the simulated camera. The paper's settings,
# as tasks/paper_4dof.py (`sparedof paper`): ρ = 0.8, P(0) = I, Ĵ(0) = 100·[I; I], its gap
# detector and its law u = Ĵ⁺ K e (no feed-forward)
estimator = sd.JacobianEstimator(100 * np.vstack([np.eye(4), np.eye(4)]), rho=0.8, detector="gap")
servo = sd.AdaptiveVisualServo(
    sd.FeatureSensor(features), target, estimator, gain=10.0, feedforward=False
)
# a ±0.05 rad/s excitation of the posture on alternate steps keeps the estimator seeing
# that motion along what it spares does nothing (docs/notes/excitation.md)
posture = sd.AlternatingDither(sd.Posture(robot, {"joint3": -np.pi / 3}, gain=1.0), 0.05, 0.033)
stack = sd.Stack([servo, posture], limits=[sd.JointLimits(robot)])

log = sd.Simulation(robot, stack, dt=0.033, q0=q0).run(duration, progress=False)

for d in log.detections:
    print(f"{d.task}: {d.kind} {d.directions.shape[1]} direction(s) at t = {d.t:.2f} s")
    if d.kind == "detect":
        print("   direction (unit vector in joint space):", np.round(d.directions[:, 0], 3))
# the servo lags the moving target (it starts on the features: no error at t = 0)
err = log.tasks["servo"]["error"]  # (steps, 8): 2 cameras x 2 points x (u, v), px
lag = np.sqrt(np.mean(err[log.t >= 1.0] ** 2))
print(f"tracking lag: RMS {lag:.1f} px per image coordinate after 1 s (8 coordinates)")
print(f"theta3: {log.q[0, 2]:+.3f} rad -> {log.q[-1, 2]:+.3f} rad (goal {-np.pi / 3:+.3f})")
