"""The generated chains: files up to date, spatial geometry, rank 3 at the bent start."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHAINS = ROOT / "robots" / "chains"


def _generator():  # robots/ is not a package: load generate.py by path
    spec = importlib.util.spec_from_file_location("chain_generate", CHAINS / "generate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("chain_generate", module)
    spec.loader.exec_module(module)
    return module


gen = _generator()


@pytest.mark.parametrize("n", gen.SIZES)
def test_committed_files_match_the_generator(n: int) -> None:
    assert (CHAINS / f"chain{n}.urdf").read_text() == gen.chain_urdf(n)


@pytest.mark.parametrize("n", [7, 14, 56])
def test_chain_geometry_and_rank(n: int) -> None:
    import sparedof as sd

    robot = sd.Robot.from_urdf(CHAINS / f"chain{n}.urdf")
    assert robot.nv == n
    assert robot.joint_names == [f"joint{i}" for i in range(1, n + 1)]
    np.testing.assert_allclose(robot.q_max, gen.LIMIT)
    np.testing.assert_allclose(robot.v_max, gen.VELOCITY)
    # straight up: tip at base height + 1 m, and singular: only pitches move it, along x
    zero = np.zeros(n)
    np.testing.assert_allclose(robot.frame_position(zero, "tool"), [0, 0, 1.05], atol=1e-12)
    assert np.linalg.matrix_rank(robot.point_jacobian(zero, "tool", None), tol=1e-9) == 1
    # bent: rank 3, well conditioned, so a point task leaves n - 3 directions
    q0 = np.array(gen.bent_configuration(n))
    J = robot.point_jacobian(q0, "tool", None)
    s = np.linalg.svd(J, compute_uv=False)
    assert s[2] / s[0] > 0.1
    # consecutive axes orthogonal: z for odd joints, y for even ones, in the parent frame
    model = robot.model
    for i in range(1, n + 1):
        axis = model.joints[model.getJointId(f"joint{i}")].shortname()
        assert axis == ("JointModelRZ" if i % 2 else "JointModelRY")


def test_generator_cli_and_errors(tmp_path: Path) -> None:
    out = tmp_path / "chain3.urdf"
    assert gen.main(["3", "--length", "0.6", "--out", str(out)]) == 0
    text = out.read_text()
    assert text.count('type="revolute"') == 3 and 'name="tool"' in text
    with pytest.raises(ValueError, match="at least 1 joint"):
        gen.chain_urdf(0)
    with pytest.raises(ValueError, match="length"):
        gen.chain_urdf(3, length=-1.0)
