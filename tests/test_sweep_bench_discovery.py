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
