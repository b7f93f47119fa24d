"""benchmarks/against.py: the working tree against a commit of its own history, in one
process (a renamed copy of the commit's package beside the installed one)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from benchmarks import against


def test_a_round_against_head_writes_both_windows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SPAREDOF_BENCH_OUT", str(tmp_path))
    monkeypatch.delenv("SPAREDOF_BENCH_RECORD", raising=False)
    short = ["--rounds", "1", "--duration", "2", "--settle", "1", "--ident-steps", "20"]
    rounds = against.main(["HEAD", *short])
    assert len(rounds) == 1 and isinstance(rounds[0]["same"], bool)
    for window in ("identification", "steady"):
        old_s, new_s, ratio = rounds[0][window]
        assert old_s > 0 and new_s > 0 and math.isclose(ratio, new_s / old_s)
    text = (tmp_path / "RESULTS.md").read_text()
    assert "## Paired step cost: the working tree against HEAD" in text
    assert "| identification | working tree |" in text and "| steady | HEAD |" in text
    import sys

    assert not any(m.split(".")[0] == against.RENAMED for m in sys.modules)  # cleaned up


def test_bad_revisions_and_options_are_refused() -> None:
    with pytest.raises(SystemExit, match="git archive 'no-such-rev'"):
        against.main(["no-such-rev", "--rounds", "1"])
    with pytest.raises(SystemExit):
        against.parse(["HEAD", "--param", "urdf"])  # not k=v
    with pytest.raises(SystemExit):
        against.parse(["HEAD", "--settle", "9", "--duration", "8"])
