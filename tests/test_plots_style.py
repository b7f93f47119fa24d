"""The paper's figures: every format asked for, no baked-in titles, both cases visible."""

from __future__ import annotations

from pathlib import Path

import pytest

from sparedof.errors import ConfigurationError
from sparedof.plots import style
from sparedof.scenario import find_task_file, load_scenario


@pytest.fixture(scope="module")
def logs() -> dict:
    sf = load_scenario(find_task_file("paper_4dof.py"))
    return {run.name: run.execute(progress=False) for run in sf.build({"duration": "4"}).runs}


def test_every_format_is_written(logs: dict, tmp_path: Path) -> None:
    from sparedof.plots.paper import paper_figures

    written = paper_figures(logs, tmp_path, formats=("png", "pdf", "svg"))
    assert sorted(p.name for p in written) == sorted(
        f"{stem}.{fmt}" for stem in ("fig2", "fig3", "detection") for fmt in ("png", "pdf", "svg")
    )
    assert (tmp_path / "fig2.pdf").read_bytes().startswith(b"%PDF")
    svg = (tmp_path / "fig3.svg").read_text()
    assert "<svg" in svg and "θ₃ (rad)" in svg  # text kept as text
    assert "Fig. 3" not in svg  # no baked-in title unless asked
    from PIL import Image

    with Image.open(tmp_path / "fig3.png") as im:
        assert im.size == (1400, 640)  # 7 x 3.2 in at 200 dpi


def test_fig2_draws_each_case_in_its_own_panel(logs: dict, tmp_path: Path) -> None:
    from sparedof.plots import paper

    titled = paper.fig2(logs, tmp_path / "t.svg", formats=("svg",), titles=True)[0]
    assert "Fig. 2" in titled.read_text()  # a title only when asked
    svg = paper.fig2(logs, tmp_path / "f.svg", formats=("svg",))[0].read_text()
    assert svg.count("x₁ − x₁d (px)") == 2  # two panels, one per case
    assert "case 1: RMS after 1 s" in svg and "case 2: RMS after 1 s" in svg
    assert "differs from case 1 by at most" in svg


def test_bad_formats_are_refused_in_one_line() -> None:
    assert style.parse_formats("PNG, pdf,png") == ("png", "pdf")
    with pytest.raises(ConfigurationError, match=r"figure format jpg is not one of png, pdf, svg"):
        style.parse_formats("png,jpg")
    with pytest.raises(ConfigurationError):
        style.parse_formats("")
