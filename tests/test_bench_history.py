"""A benchmark's section of RESULTS.md is re-recorded, and what was written by hand in
its history block stays (bench_discovery's record used to drop the earlier versions'
narrative)."""

from __future__ import annotations

from pathlib import Path

from benchmarks.harness import Bench


def _record(path: Path, seconds: float) -> str:
    bench = Bench("demo", "A demo section")
    bench.add("one case", seconds)
    bench.write(path)
    return path.read_text()


def test_the_history_block_is_kept_and_the_tables_are_replaced(tmp_path: Path) -> None:
    path = tmp_path / "RESULTS.md"
    path.write_text("# Results\n\n<!-- bench:other -->\nother section\n<!-- /bench:other -->\n")
    first = _record(path, 1.0)
    history = "\n**First version**: 1.00 s, measured by hand.\n"
    marked = f"<!-- history:demo -->{history}<!-- /history:demo -->"
    path.write_text(first.replace("<!-- /bench:demo -->", f"{marked}\n<!-- /bench:demo -->"))

    second = _record(path, 2.0)
    section = second.split("<!-- bench:demo -->")[1].split("<!-- /bench:demo -->")[0]
    assert "| one case | 2.00 s |" in section and "| one case | 1.00 s |" not in section
    assert section.count(marked) == 1
    assert section.index("| one case |") < section.index(marked)  # after the new tables
    assert "<!-- bench:other -->\nother section\n<!-- /bench:other -->" in second


def test_a_section_without_history_is_replaced_whole(tmp_path: Path) -> None:
    path = tmp_path / "RESULTS.md"
    _record(path, 1.0)
    text = _record(path, 3.0)
    assert text.count("<!-- bench:demo -->") == 1
    assert "| one case | 3.00 s |" in text and "history" not in text
