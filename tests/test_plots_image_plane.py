"""The image-plane figure draws exactly the recorded features and targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sparedof.errors import LogFormatError, NameNotFound
from test_viz_playback import paper_like_log


@pytest.fixture(scope="module")
def log():  # type: ignore[no-untyped-def]
    return paper_like_log(duration=4.0, detect_at=2.0)


def test_trails_are_the_recorded_pixels(log) -> None:  # type: ignore[no-untyped-def]
    from sparedof.plots.image_plane import image_plane_figure

    fig = image_plane_figure(log)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["cam1", "cam2"]
    x, xd = log.tasks["servo"]["x"], log.tasks["servo"]["x_d"]
    for ci, ax in enumerate(axes):
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
        for pi in range(2):
            k = 2 * (ci * 2 + pi)  # camera-major, then point, then (u, v)
            u, v = lines[f"feature-{ci}-{pi}"].get_data()
            np.testing.assert_array_equal(u, x[:, k])
            np.testing.assert_array_equal(v, x[:, k + 1])
            ud, vd = lines[f"target-{ci}-{pi}"].get_data()
            np.testing.assert_array_equal(ud, xd[:, k])
            np.testing.assert_array_equal(vd, xd[:, k + 1])
        bottom, top = ax.get_ylim()
        assert bottom > top  # v grows downwards, as in the image


def test_png_and_errors(log, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from sparedof.log import Log
    from sparedof.plots.image_plane import image_plane_png

    out = image_plane_png(log, tmp_path / "seen.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(NameNotFound, match="'servo'"):
        image_plane_png(log, tmp_path / "x.png", task="nope")
    bare = Log(t=log.t, q=log.q, command=log.command, tasks=log.tasks)
    with pytest.raises(LogFormatError, match="cameras"):
        image_plane_png(bare, tmp_path / "y.png")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()
