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
