"""The playback page's own player, in a real headless Chromium: the slider moves the
robot and the time display, the image planes follow, events are marked and announced,
the legend shows what is drawn; ``sparedof play`` serves the very same page.

Screenshots of the paper's case 2 at t = 1 s and t = 20 s are kept in
``$SPAREDOF_SHOTS`` when it is set, to look at.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from sparedof.log import Detection, Log
from test_viz_browser import CHROMIUM_FLAGS, _chromium_once, _timeout, chromium, cyan
from test_viz_playback import paper_like_log

WIDTH, HEIGHT = 1280, 800


def open_page(url: str, tmp_path: Path, name: str, budget_ms: int = 4000) -> tuple[np.ndarray, str]:
    """Load ``url`` in headless Chromium (``budget_ms`` of virtual time): (RGB pixels,
    the DOM).

    Driven as tests/test_viz_browser.py drives it (output to a file, its process group
    killed afterwards, a timeout that grows with the load, one retry).
    """
    from PIL import Image

    shot, log = tmp_path / f"{name}.png", tmp_path / f"{name}.chromium.log"
    why = None
    for attempt in range(2):
        cmd = [
            chromium(),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / f'profile-{name}-{attempt}'}",
            f"--screenshot={shot}",
            "--dump-dom",
            f"--window-size={WIDTH},{HEIGHT}",
            f"--virtual-time-budget={budget_ms}",
            url,
        ]
        shot.unlink(missing_ok=True)
        why = _chromium_once(cmd, shot, log, _timeout() * (attempt + 1))
        if why is None:
            break
        print(f"browser test: {why}; retrying once")
    assert why is None, (
        f"{why} twice; its log ends with:\n{log.read_text(errors='replace')[-2000:]}"
    )
    if os.environ.get("SPAREDOF_SHOTS"):
        shutil.copy(shot, Path(os.environ["SPAREDOF_SHOTS"]) / f"page_{name}.png")
    return np.asarray(Image.open(shot).convert("RGB")).astype(int), log.read_text(errors="replace")


def text_of(dom: str, element_id: str) -> str:
    match = re.search(rf'id="{element_id}"[^>]*>([^<]*)<', dom)
    assert match, element_id
    return match.group(1)


def attribute(dom: str, element_id: str, name: str) -> str:
    tag = re.search(rf'<[^>]*id="{element_id}"[^>]*>', dom)
    assert tag, element_id
    value = re.search(rf'{name}="([^"]*)"', tag.group(0))
    assert value, (element_id, name, tag.group(0))
    return value.group(1)


@pytest.fixture(scope="module")
def case2(tmp_path_factory: pytest.TempPathFactory) -> tuple[Log, Path]:
    """The paper's case 2, 22 s, and its page."""
    from sparedof.scenario import find_task_file, load_scenario
    from sparedof.viz import write_html

    sf = load_scenario(find_task_file("paper_4dof.py"))
    (run,) = sf.build({"case": "2", "duration": "22"}).runs
    log = run.execute(progress=False)
    return log, write_html(log, tmp_path_factory.mktemp("page") / "playback.html")


@pytest.mark.browser
def test_slider_moves_the_robot_the_time_and_the_image_planes(
    case2: tuple[Log, Path], tmp_path: Path
) -> None:
    log, page = case2
    found = log.detections[0].t
    early, dom1 = open_page(page.as_uri() + "#t=1", tmp_path, "t1")
    late, dom20 = open_page(page.as_uri() + "#t=20", tmp_path, "t20")
    # the time display and the slider say where the run is
    assert text_of(dom1, "sparedof-time").startswith("t = 1.00 s / 21.9")
    assert text_of(dom20, "sparedof-time").startswith("t = 20.00 s / 21.9")
    assert float(attribute(dom20, "sparedof-slider", "max")) == pytest.approx(21.978, abs=0.01)
    # the legend says what the detector holds at that moment
    assert text_of(dom1, "sparedof-status") == "no redundancy found yet"
    assert text_of(dom20, "sparedof-status") == f"servo: 1 redundant direction since {found:.2f} s"
    # the image planes are drawn up to the current time
    assert float(attribute(dom1, "sparedof-planes-canvas", "data-t")) == pytest.approx(
        1.0, abs=0.05
    )
    assert float(attribute(dom20, "sparedof-planes-canvas", "data-t")) == pytest.approx(
        20, abs=0.05
    )
    # the 3-D view changed where the robot is (the overlays excluded), and the cyan ghost
    # of the one detected direction shows at 20 s only
    view = (slice(150, 740), slice(0, 720))
    moved = np.abs(late[view] - early[view]).sum(axis=2) > 30
    assert moved.mean() > 0.003, moved.mean()
    cyan_late, cyan_early = cyan(late[view]).sum(), cyan(early[view]).sum()
    assert cyan_late > 300 and cyan_late > 5 * max(cyan_early, 1), (cyan_late, cyan_early)
    # one player: meshcat's own animation controls are hidden
    hidden = r'<li class="folder" style="display: none;"><div class="dg"><ul>'
    assert re.search(hidden + r'<li class="title">Animations', dom20)
    # the inset is drawn (not blank) and the bar is there
    inset = late[520:740, 750:1270]
    assert len(np.unique(inset.reshape(-1, 3) // 16, axis=0)) > 20


@pytest.mark.browser
def test_events_are_marked_and_announced_when_reached(tmp_path: Path) -> None:
    from sparedof.viz import write_html

    log = paper_like_log(duration=3.0, detect_at=1.0)
    n = log.q.shape[1]
    log.detections.append(Detection("servo", 48, 48 * 0.033, "release", np.zeros((n, 0))))
    page = write_html(log, tmp_path / "events.html")
    # it must play 0.8 s past the load: a load that took most of a 4 s budget (seen once
    # in 5 runs on a busy machine) left it short of the release at 1.58 s
    dom = open_page(page.as_uri() + "#t=0.8&play=1", tmp_path, "events", budget_ms=8000)[1]
    marks = re.findall(r'class="sparedof-mark sparedof-(\w+)"[^>]*style="left: ([0-9.]+)%', dom)
    assert [kind for kind, _ in marks] == ["detect", "release"]
    assert float(marks[0][1]) == pytest.approx(100 * (log.detections[0].t / log.t[-1]), abs=0.5)
    announced = attribute(dom, "sparedof-banner", "data-announced").split("|")
    assert announced == [
        "servo found 1 redundant direction at 0.99 s",
        "servo released its redundancy at 1.58 s (0 redundant directions left)",
    ]
    assert float(attribute(dom, "sparedof-time", "data-t")) > 1.6  # it played on
    # the legend: one ghost colour (one direction), features, targets, path, cameras
    legend = dom[dom.index('id="sparedof-legend"') : dom.index('id="sparedof-status"')]
    ghost_row = legend[legend.index('data-sparedof-group="ghosts"') :].split("</div>")[0]
    assert ghost_row.count('class="sw"') == 1
    for what in ("feature points", "their targets", "target path", "cameras"):
        assert what in legend


def test_served_page_is_the_written_page(tmp_path: Path) -> None:
    from sparedof.viz import play, write_html

    log = paper_like_log(duration=1.0, detect_at=0.5)
    written = write_html(log, tmp_path / "p.html").read_text()
    server = play(log, block=False)
    try:
        with urllib.request.urlopen(server.web_url, timeout=10) as response:
            served = response.read().decode("utf-8")
    finally:
        server.close()
    for part in ("sparedof-bar", "sparedof-slider", "sparedof-legend", "sparedof-planes-canvas"):
        assert part in served and part in written
    # the same page but for its title (the file name) and the scene's object ids
    strip = re.compile(
        r"<title>.*?</title>|\"title\":\"[^\"]*\"|var sparedofCommands = \[.*?\];", re.S
    )
    assert strip.sub("", served) == strip.sub("", written)
    assert served.count('"') == written.count('"')


def test_run_viz_keeps_the_live_view_open_until_ctrl_c() -> None:
    import signal
    import sys

    from sparedof.scenario import find_task_file

    cmd = [sys.executable, "-m", "sparedof.cli", "run", str(find_task_file("paper_4dof.py"))]
    cmd += ["--param", "case=2", "--param", "duration=0.3", "--viz"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = ""
        while "stays open" not in line:  # the run is over, the view is held
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        url = re.search(r"(http://127\.0\.0\.1:\d+/static/)", line)
        assert url and "Ctrl-C" in line, line
        with urllib.request.urlopen(url.group(1), timeout=10) as response:
            assert response.status == 200  # still served after the run
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0 and "redundancy found at (s)" in out  # the table follows
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with pytest.raises(OSError):
        urllib.request.urlopen(url.group(1), timeout=2)
