"""The evidence figure: a certified detector's logged evidence, against the live
estimator; written for the swap-in's runs, nothing for a run without that evidence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sparedof.errors import NameNotFound
from sparedof.estimation import STATUS_REASONS
from sparedof.plots.evidence import evidence_figure, evidence_series
from sparedof.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ur5_run():
    """The UR5 swap-in, noise-free, 6 s: it detects its 3 directions within the run."""
    swap = load_scenario(ROOT / "tasks" / "urdf_swap.py")
    (run,) = swap.build({"urdf": "ur5", "tool_frame": "tool0", "duration": 6.0}).runs
    log = run.execute(progress=False)
    (servo,) = [t for t in run.simulation.stack.tasks if t.name == "servo"]
    return swap, log, servo


def test_the_logged_evidence_is_the_estimators(ur5_run) -> None:
    _, log, servo = ur5_run
    s = evidence_series(log, "servo")
    assert s is not None and s.t.shape == s.upper.shape == s.reason.shape == (len(log),)
    live = servo.estimator.status
    assert STATUS_REASONS[s.reason[-1]] == live["reason"]
    assert s.noise[-1] == pytest.approx(float(live["noise"] or 0.0))
    for value, key in ((s.upper[-1], "upper"), (s.threshold[-1], "threshold")):
        assert (np.isnan(value) and live[key] is None) or value == pytest.approx(live[key])
    assert s.count[-1] == servo.null_space(None).shape[1] == 3
    assert s.reason[0] == STATUS_REASONS.index("no evidence yet") and s.noise[0] == 0.0
    # the count steps up at the detection event's step, not before
    first = next(d for d in log.detections if d.kind == "detect")
    assert s.count[s.t < first.t - 1e-9].max() == 0


def test_the_swap_in_writes_the_figure_in_every_format(ur5_run, tmp_path: Path) -> None:
    swap, log, _ = ur5_run
    written = swap.figures({"ur5": log}, tmp_path, formats=("png", "svg"))
    assert [p.name for p in written] == ["evidence.png", "evidence.svg"]
    assert all(p.stat().st_size > 20_000 for p in written)
    assert b"why nothing (more) is spared" in (tmp_path / "evidence.svg").read_bytes()


def test_no_evidence_no_figure_and_unknown_tasks_are_named(tmp_path: Path) -> None:
    paper = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    (run,) = paper.build({"case": "2", "duration": 0.5}).runs  # the paper's gap detector
    log = run.execute(progress=False)
    assert evidence_series(log, "servo") is None
    assert evidence_figure({"case2": log}, tmp_path / "evidence.png") == []
    assert not list(tmp_path.iterdir())
    with pytest.raises(NameNotFound, match="servo"):
        evidence_series(log, "no_such_task")


def test_the_paper_scenario_adds_it_with_the_certified_detector(tmp_path: Path) -> None:
    paper = load_scenario(ROOT / "tasks" / "paper_4dof.py")
    (run,) = paper.build({"case": "2", "detector": "certified", "duration": 3.0}).runs
    log = run.execute(progress=False)
    written = paper.figures({"case2": log}, tmp_path)
    assert [p.name for p in written] == ["fig2.png", "fig3.png", "detection.png", "evidence.png"]
