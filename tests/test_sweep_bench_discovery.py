"""benchmarks/bench_discovery.py: the classes of a run, from its summary."""

from __future__ import annotations

import pytest
from benchmarks.bench_discovery import classify


def _summary(count: int, truth: int, worst: float | None, over: bool = False) -> dict:
    red = {"count": count, "true_count": truth, "worst_latched_angle_deg": worst}
    return {"redundancy": {**red, "over_count": over}}


@pytest.mark.parametrize(
    ("summary", "expected"),
    [
        (_summary(3, 3, 4.9), "right"),
        (_summary(3, 3, 5.1), "partial"),  # 5-10 deg: neither right nor wrong
        (_summary(2, 3, 1.0), "partial"),  # fewer than the truth
        (_summary(3, 3, 10.1), "wrong"),
        (_summary(0, 3, 45.0), "wrong"),  # released at the end, but was far off
        (_summary(3, 3, 2.0, over=True), "wrong"),  # held one too many at some check
        (_summary(4, 3, 2.0), "wrong"),
        (_summary(0, 3, None), "none"),
        ({"redundancy": None}, "none"),
    ],
)
def test_classes(summary: dict, expected: str) -> None:
    assert classify(summary) == expected


def test_why_table_counts_the_end_reasons_of_the_runs_not_right() -> None:
    """The reasons of the runs that were not right, most frequent first, and the median
    σ̂ per sensor over all runs; robots without a certified status (the paper's gap
    detector) are left out."""
    from benchmarks.bench_discovery import why_table

    def row(robot: str, cls: str, why: str | None, noise: float | None, sensor: str = "0"):
        return {"robot": robot, "sensor": sensor, "class": cls, "why": why, "noise_hat_px": noise}

    rows = [
        row("arm", "none", "insufficient excitation", 1.0),
        row("arm", "partial", "insufficient excitation", 3.0),
        row("arm", "none", "no evidence yet", 0.0),
        row("arm", "right", "latched", 0.5, sensor="0.1 px"),
        row("paper", "none", None, None),
    ]
    lines = why_table(rows).splitlines()
    assert lines[0] == "| robot | not right | why, at the end (runs) | σ̂ 0 | σ̂ 0.1 px |"
    assert lines[2] == "| arm | 3 | insufficient excitation 2, no evidence yet 1 | 1.00 | 0.50 |"
    assert len(lines) == 3  # no row for the paper's gap detector


def test_per_robot_table_gives_the_classes_and_the_truths_turn() -> None:
    """Per sensor the right/wrong/none/partial counts; the median worst angle, RMS and
    turn of the true null space in 1 s over the robot's runs ("-" without any)."""
    from benchmarks.bench_discovery import per_robot_table

    def row(robot: str, cls: str, sensor: str, turn: float | None, worst: float | None):
        return {"robot": robot, "sensor": sensor, "class": cls, "true_count": 2,
                "worst_deg": worst, "rms_px": 1.5, "turn_deg": turn}  # fmt: skip

    rows = [
        row("arm", "right", "0", 0.4, 2.0),
        row("arm", "none", "0", 0.8, None),
        row("arm", "wrong", "0.1 px", 1.2, 12.0),
        row("snake", "none", "0", None, None),
    ]
    lines = per_robot_table(rows).splitlines()
    assert lines[0].endswith("| median RMS (px) | truth's turn in 1 s (deg) |")
    assert lines[2] == "| arm | 2 | 1/0/1/0 | 0/1/0/0 | 7.0 | 1.50 | 0.8 |"
    assert lines[3] == "| snake | 2 | 0/0/1/0 | - | - | 1.50 | - |"
