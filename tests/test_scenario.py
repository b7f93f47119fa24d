"""Scenario files: loading, declared parameters, --param parsing and its errors."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sparedof import errors
from sparedof.scenario import (
    Scenario,
    coerce,
    find_task_file,
    load_scenario,
    parse_assignments,
)

POSTURE_FILE = '''
"""A posture-only scenario on the 4-DoF arm, for the loader's tests."""
import math
from sparedof.scenario import JointGoal, Run, Scenario

DESCRIPTION = "theta3 to a goal with a posture task"
PARAMETERS = {"dt": 0.01, "duration": 0.5, "gain": 2.0, "goal": -math.pi / 3,
              "steps": 3, "verbose": False, "solver": "pinv", "q0": [0.0, -0.9, 0.5, 1.5],
              "label": None}
CHOICES = {"solver": ("pinv", "qp")}


def build(params):
    from sparedof.resolve import Stack
    from sparedof.robot import Robot
    from sparedof.sim import Simulation
    from sparedof.tasks import Posture

    robot = Robot.load("arm4dof")
    stack = Stack([Posture(robot, {"joint3": params["goal"]}, gain=params["gain"])],
                  solver=params["solver"])
    sim = Simulation(robot, stack, dt=params["dt"], q0=params["q0"])
    goal = JointGoal("joint3", params["goal"], tol=0.01, key="theta3")
    return Scenario(runs=[Run("only", sim, params["duration"], primary="posture",
                              joint_goals=[goal])])
'''


@pytest.fixture
def posture_file(tmp_path: Path) -> Path:
    path = tmp_path / "posture_only.py"
    path.write_text(POSTURE_FILE)
    return path


def test_parse_assignments() -> None:
    assert parse_assignments(["dt=0.01", "detector = pivot", "q0=1,2"]) == {
        "dt": "0.01",
        "detector": "pivot",
        "q0": "1,2",
    }
    with pytest.raises(errors.ScenarioError, match="key=value"):
        parse_assignments(["dt"])
    with pytest.raises(errors.ScenarioError, match="key=value"):
        parse_assignments(["=3"])


@pytest.mark.parametrize(
    ("text", "default", "expected"),
    [
        ("0.01", 0.033, 0.01),
        ("3", 0.5, 3.0),
        ("7", 1, 7),
        ("yes", False, True),
        ("off", True, False),
        ("pivot", "gap", "pivot"),
        ("1, 2.5", [0.0], [1.0, 2.5]),
        ("[1, 2]", (0.0, 0.0), (1.0, 2.0)),
        ("none", None, None),
        ("4", None, 4),
        ("word", None, "word"),
    ],
)
def test_coerce_by_the_defaults_type(text: str, default: object, expected: object) -> None:
    value = coerce("p", text, default)
    assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize(
    ("text", "default", "match"),
    [
        ("fast", 0.033, "expected a float"),
        ("nan", 0.033, "expected a number"),
        ("2.5", 1, "expected an int"),
        ("maybe", False, "expected a bool"),
        ("1,x", [0.0], "expected a list of float"),
        ("[1,", [0.0], "expected a list"),
    ],
)
def test_coerce_rejects_bad_text(text: str, default: object, match: str) -> None:
    with pytest.raises(errors.ScenarioError, match=match) as info:
        coerce("p", text, default)
    assert "'p'" in str(info.value) and repr(text) in str(info.value)


def test_coerce_checks_python_values() -> None:
    assert coerce("dt", 1, 0.5) == 1.0
    with pytest.raises(errors.ScenarioError, match="expected int"):
        coerce("n", True, 3)
    with pytest.raises(errors.ScenarioError, match="expected float"):
        coerce("dt", b"0.1", 0.5)


def test_load_resolve_and_build(posture_file: Path) -> None:
    sf = load_scenario(posture_file)
    assert sf.name == "posture_only"
    assert sf.description.startswith("theta3")
    params = sf.resolve({"dt": "0.02", "gain": 4, "q0": "0, -0.9, 0.2, 1.5"})
    assert params["dt"] == 0.02 and params["gain"] == 4.0
    assert params["q0"] == [0.0, -0.9, 0.2, 1.5]
    assert params["goal"] == pytest.approx(-math.pi / 3)  # defaults kept
    scenario = sf.build({"duration": "0.2", "dt": "0.02"})
    assert isinstance(scenario, Scenario) and scenario.name == "posture_only"
    (run,) = scenario.runs
    log = run.execute(progress=False)
    assert len(log) == 10
    assert log.meta["scenario"] == "posture_only"
    assert log.meta["parameters"]["dt"] == 0.02
    assert log.meta["report"]["primary"] == "posture"
    assert "solver" in sf.help() and "one of 'pinv', 'qp'" in sf.help()


def test_unknown_parameter_lists_the_declared_ones(posture_file: Path) -> None:
    sf = load_scenario(posture_file)
    with pytest.raises(errors.ParameterNotFound) as info:
        sf.resolve({"detecter": "gap"})
    assert info.value.name == "detecter"
    assert set(info.value.valid) == set(sf.parameters)
    assert "'dt'" in str(info.value) and "posture_only.py" in str(info.value)


def test_bad_values_raise_scenario_error(posture_file: Path) -> None:
    sf = load_scenario(posture_file)
    with pytest.raises(errors.ScenarioError, match=r"'dt'.*float"):
        sf.resolve({"dt": "fast"})
    with pytest.raises(errors.ScenarioError, match=r"'solver'.*\['pinv', 'qp'\]"):
        sf.resolve({"solver": "magic"})
    before = dict(sf.parameters)
    with pytest.raises(errors.ScenarioError):
        sf.build({"steps": "2.5"})
    assert sf.parameters == before  # declared defaults untouched


def test_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(errors.ScenarioError, match="no scenario file"):
        load_scenario(tmp_path / "missing.py")
    broken = tmp_path / "broken.py"
    broken.write_text("import nowhere_to_be_found\n")
    with pytest.raises(errors.ScenarioError, match=r"failed to load.*nowhere_to_be_found"):
        load_scenario(broken)
    no_params = tmp_path / "no_params.py"
    no_params.write_text("def build(params):\n    return None\n")
    with pytest.raises(errors.ScenarioError, match="PARAMETERS"):
        load_scenario(no_params)
    no_build = tmp_path / "no_build.py"
    no_build.write_text("PARAMETERS = {}\n")
    with pytest.raises(errors.ScenarioError, match="build"):
        load_scenario(no_build)
    wrong = tmp_path / "wrong.py"
    wrong.write_text(
        textwrap.dedent(
            """
            PARAMETERS = {"a": 1}
            def build(params):
                return [params]
            """
        )
    )
    with pytest.raises(errors.ScenarioError, match=r"must return a sparedof\.scenario\.Scenario"):
        load_scenario(wrong).build()
    bad_choices = tmp_path / "bad_choices.py"
    bad_choices.write_text("PARAMETERS = {'a': 1}\nCHOICES = {'b': (1,)}\ndef build(p): pass\n")
    with pytest.raises(errors.ScenarioError, match="CHOICES"):
        load_scenario(bad_choices)


def test_the_papers_file_is_found_and_declares_its_parameters() -> None:
    path = find_task_file("paper_4dof.py")
    sf = load_scenario(path)
    p = sf.parameters
    assert p["dt"] == 0.033 and p["rho"] == 0.8 and p["detector"] == "gap"
    assert p["gain"] == 10.0 and p["damping"] == 20.0 and p["posture_gain"] == 1.0
    assert p["duration"] == 50.0
    assert set(sf.choices["detector"]) == {"gap", "pivot", "certified"}
    with pytest.raises(errors.ScenarioError, match=r"tasks/nothing_here\.py"):
        find_task_file("nothing_here.py")
    assert np.isclose(p["theta3_goal"], -math.pi / 3)


PARAM_FILE = """
from sparedof.scenario import Param, Scenario

DESCRIPTION = "declared parameters"
PARAMETERS = {
    "dt": Param(0.033, "s", "control period", low=1e-4, high=1.0),
    "mode": Param("a", "", "which mode", choices=("a", "b")),
    "gains": Param([1.0, 2.0], "1/s", "gain per level", low=0.0),
    "plain": 3,  # a plain default still works
}


def build(params):
    return Scenario(runs=[])
"""


def test_declared_parameters_are_described_and_checked(tmp_path: Path) -> None:
    path = tmp_path / "declared.py"
    path.write_text(PARAM_FILE)
    sf = load_scenario(path)
    assert sf.parameters == {"dt": 0.033, "mode": "a", "gains": [1.0, 2.0], "plain": 3}
    assert sf.choices == {"mode": ("a", "b")}
    text = sf.help()
    assert "0.033 s" in text and "control period [0.0001 to 1]" in text
    assert "which mode [one of 'a', 'b']" in text and "plain" in text
    assert sf.resolve({"dt": "0.01", "gains": "0.5,3", "plain": "4"}) == {
        "dt": 0.01, "mode": "a", "gains": [0.5, 3.0], "plain": 4,
    }  # fmt: skip
    for overrides, match in [
        ({"dt": "0"}, r"^parameter 'dt': 0.0 is below 0.0001 s \(control period\)$"),
        ({"dt": "2"}, r"^parameter 'dt': 2.0 is above 1 s \(control period\)$"),
        ({"mode": "c"}, r"^parameter 'mode': 'c' is not one of \['a', 'b'\] \(which mode\)$"),
        ({"gains": "1,-1"}, r"^parameter 'gains': -1.0 is below 0 1/s"),
        ({"plain": "x"}, r"^parameter 'plain': expected an int, got 'x'$"),
    ]:
        with pytest.raises(errors.ScenarioError, match=match):
            sf.resolve(overrides)


def test_run_file_help_lists_the_parameters(capsys: pytest.CaptureFixture[str]) -> None:
    from sparedof.cli import main
    from sparedof.scenario import find_task_file

    with pytest.raises(SystemExit) as info:
        main(["run", str(find_task_file("paper_4dof.py")), "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "parameters (--param NAME=VALUE):" in out
    assert "0.033 s" in out and "control and camera period" in out
    assert "one of 'gap', 'pivot'" in out
