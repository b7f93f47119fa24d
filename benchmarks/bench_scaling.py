"""How one full adaptive control step grows with the number of joints: 7 to 56.

    python -m benchmarks.bench_scaling            # from the repo root

The stack is the URDF swap-in's (``tasks/urdf_swap.py``) on the generated chains
``robots/chains/chain{7,14,28,56}.urdf``, with the library's defaults: an
AdaptiveVisualServo on the tool point (4 features seen by two cameras, no J0: the
certified estimator, ``sparedof.estimation.CertifiedEstimator``), a Posture on all n
joints in the spared null space, and JointLimits (hard bounds in both: saturation in
the null space in pinv, bounds on every level in qp; pinv also adds the soft
avoidance task).

A step is everything a controller does per sample, timed in closed loop
(q ← q + dt·v): the servo measures its features (the simulated camera: Pinocchio
forward kinematics and a projection), updates its estimator (the control estimate
every step; every 5th step, the check: the nested window fits, their SVDs and the
designed excitation's plan), then the stack resolves. The time reported is the mean
step over one check cycle of 5 steps (a single step is bimodal: timed one at a time,
the figures were not monotone in n). Before timing, each chain runs through its
identification phase and 2 s more, so the steps timed are those of the operation the
defaults reach. That is not the same state on every chain: chain7
latches its redundancy, the longer chains under the defaults latch nothing
(docs/notes/discovery.md: their window's misfit is J's own change), so their servo
still excites every trailing direction and the posture acts in no spared space. The
number latched is printed, and is in each row's note.

Two stacks are timed on the same warmed-up tasks: **servo + posture + limits** (the
swap-in stack without its last level, the posture's dither, ``Probe``) and **servo +
limits** (the adaptive step alone).

BLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1``, set before numpy loads): on
this 2-core machine a threaded 56×56 eigh takes ~5 ms under load against ~0.3 ms on
one thread. The ratio column is against the 7-joint chain of the same group.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small matrices: threads only cost

from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.harness import Bench, measure  # noqa: E402
from benchmarks.stepping import HandStepped  # noqa: E402
from sparedof.resolve import Stack  # noqa: E402
from sparedof.scenario import load_scenario  # noqa: E402
from sparedof.tasks import State  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SIZES = (7, 14, 28, 56)


def _loop(
    stack: Any, robot: Any, box: dict[str, Any], dt: float, steps: int
) -> Callable[[], object]:
    """``steps`` closed-loop control steps per call, continuing from ``box`` (q, k)."""

    def cycle() -> object:
        v = None
        for _ in range(steps):
            k = box["k"]
            v = stack.solve(State(k * dt, box["q"]), dt)
            box["q"] = box["q"] + dt * np.clip(v, -robot.v_max, robot.v_max)
            box["k"] = k + 1
        return v

    return cycle


def _warm_stack(n: int, solver: str) -> Any:
    """The swap-in stack on chain<n>, run past its detection (its warm state in
    ``stack.box``)."""
    swap = load_scenario(ROOT / "tasks" / "urdf_swap.py")
    params = {"urdf": str(ROOT / f"robots/chains/chain{n}.urdf"), "tool_frame": "tool"}
    (run,) = swap.build({**params, "solver": solver}).runs
    loop = HandStepped(run.simulation, State)
    stack = loop.stack
    servo = stack.task("servo")
    warm = servo.estimator.identification_pairs + int((loop.start + 2.0) / loop.dt)
    for _ in range(warm):
        loop.step()
    k = servo.estimator.redundant_directions.shape[1]
    print(f"chain{n} {solver}: {k} redundant directions latched after {warm} warm-up steps")
    # the warm state, for the timed stacks
    stack.box = {"q": loop.q.copy(), "k": loop.k}  # type: ignore[attr-defined]
    return stack


def _steady(n: int, solver: str) -> dict[str, Any]:
    """Closed-loop steps of the two timed stacks, built on the warmed-up tasks."""
    stack = _warm_stack(n, solver)
    # the levels themselves, unwrapped where the scenario made them switchable
    servo = getattr(stack.task("servo"), "inner", stack.task("servo"))
    posture = getattr(stack.task("posture"), "inner", stack.task("posture"))
    robot = servo.sensor.features.robot
    dt = 0.02
    # one call is one check cycle (``refresh`` steps, the last with the check): a single
    # step is bimodal, and the harness calibrates its repeats on one call
    cycle = servo.estimator.refresh
    latched = servo.estimator.redundant_directions.shape[1]
    out: dict[str, Any] = {"latched": latched, "cycle": cycle}
    for label, levels in (
        ("servo + posture + limits", [servo, posture]),
        ("servo + limits", [servo]),
    ):
        timed = Stack(levels, limits=stack.limits, solver=solver, qp_solver=stack.qp_solver)
        out[label] = _loop(timed, robot, stack.box, dt, cycle)
    return out


def main(rounds: int = 3) -> None:
    """Time every case in ``rounds`` interleaved rounds; report each case's best round."""
    bench = Bench(
        "scaling",
        "One full adaptive control step vs number of joints (generated chains)",
        notes=(__doc__ or "").split("\n\n", 2)[2].strip()
        + f"\n\nEach case is measured in {rounds} interleaved rounds (other processes share "
        "this machine); the row is the round with the lowest median.",
    )
    labels = ("servo + posture + limits", "servo + limits")
    for solver in ("pinv", "qp"):
        steps = {n: _steady(n, solver) for n in SIZES}
        best: dict[tuple[str, int], tuple[float, float, float]] = {}
        for _ in range(rounds):
            for label in labels:
                for n in SIZES:
                    m = measure(steps[n][label], repeat=15)
                    if (label, n) not in best or m[0] < best[label, n][0]:
                        best[label, n] = m
        for label in labels:
            for n in SIZES:
                med, q1, q3 = (t / steps[n]["cycle"] for t in best[label, n])
                bench.add(
                    f"chain{n}, {label}",
                    med,
                    q1,
                    q3,
                    group=f"{solver}, {label}",
                    baseline=n == SIZES[0],
                    note=f"n = {n}, {steps[n]['latched']} of {n - 3} latched",
                )
    bench.write()


if __name__ == "__main__":
    main()
