"""The standalone playback page and the live view, in a real headless Chromium (Debian's).

The page is written offline (a Content-Security-Policy forbids any request),
Chromium renders it with SwiftShader's software WebGL, and the screenshot must
show the robot: not blank, and the arm4dof's orange link where the page's own
camera puts it.

Robust to a loaded machine (issue 16): Chromium's output goes to a file, never a pipe;
its timeout scales with the load and a failed render is retried once with a message;
the live page is polled until it is served before Chromium opens it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from test_viz_playback import paper_like_log

WIDTH, HEIGHT = 800, 600
ORANGE_LINK = ("joint2", "joint3")  # arm4dof's link2 (URDF colour 0.95 0.55 0.15) spans these

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    # WebGL without a GPU: SwiftShader through ANGLE (what renders here)
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def chromium() -> str:
    """Debian's chromium, or a failure that says how to install it."""
    for candidate in (os.environ.get("SPAREDOF_CHROMIUM"), "/usr/bin/chromium", "chromium"):
        if candidate and (path := shutil.which(candidate)):
            return path
    pytest.fail(
        "Chromium is missing: the browser test needs Debian's chromium at /usr/bin/chromium. "
        "Install it with `bash scripts/setup.sh --browser`."
    )


# Chromium's own timeout, s, on an idle machine; scaled by the load (see _timeout)
BASE_TIMEOUT_S = 60.0
MAX_TIMEOUT_S = 300.0


def _timeout() -> float:
    """BASE_TIMEOUT_S times the load per core (at least 1), at most MAX_TIMEOUT_S."""
    per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    return min(MAX_TIMEOUT_S, BASE_TIMEOUT_S * max(1.0, per_core))


def _chromium_once(cmd: list[str], out: Path, log: Path, timeout: float) -> str | None:
    """Run Chromium once; None when it wrote ``out``, else why not.

    Its stdout and stderr go to ``log`` (a file, not a pipe: a helper process that keeps
    an inherited pipe open made a captured run wait for EOF until the timeout). It runs
    in its own process group, which is killed afterwards so no helper outlives it.
    """
    with log.open("wb") as sink:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=sink, stderr=sink, start_new_session=True
        )
        try:
            status = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            status = None
        finally:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if status is None:
        return f"Chromium did not finish within {timeout:.0f} s"
    if status != 0 or not out.exists():
        return f"Chromium exited with status {status} without a screenshot"
    return None


def screenshot(url: str, out: Path, profile: Path) -> np.ndarray:
    """Render ``url`` in headless Chromium with a new empty profile; the RGB pixels.

    Robust to a loaded machine: the timeout scales with the load, and a run that times
    out (or leaves no screenshot) is retried once, with a printed message, in a fresh
    profile and with twice the time.
    """
    from PIL import Image

    log = out.with_suffix(".chromium.log")
    timeout = _timeout()
    why = None
    for attempt in range(2):
        folder = profile if attempt == 0 else profile.with_name(profile.name + "-retry")
        folder.mkdir()
        cmd = [
            chromium(),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={folder}",
            f"--screenshot={out}",
            f"--window-size={WIDTH},{HEIGHT}",
            "--virtual-time-budget=4000",
            "--enable-logging=stderr",
            url,
        ]
        out.unlink(missing_ok=True)
        why = _chromium_once(cmd, out, log, timeout * (attempt + 1))
        if why is None:
            break
        load = os.getloadavg()[0]
        print(f"browser test: {why} (load {load:.1f} on {os.cpu_count()} cores); retrying once")
    stderr = log.read_text(errors="replace")
    assert why is None, f"{why} twice; its log ends with:\n{stderr[-2000:]}"
    errors = [
        line
        for line in stderr.splitlines()
        if "CONSOLE" in line and ("Uncaught" in line or "Refused" in line or "Error" in line)
    ]
    assert not errors, "\n".join(errors)  # no JS error, no request refused by the CSP
    return np.asarray(Image.open(out).convert("RGB")).astype(int)


def wait_until_served(url: str, timeout: float = 30.0) -> None:
    """Readiness: poll ``url`` until it answers HTTP 200, or fail saying how long it took."""
    import urllib.request

    deadline = time.monotonic() + timeout
    last: Exception | None = None
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=5) as response:
                if response.status == 200:
                    return
        except OSError as exc:
            last = exc
        time.sleep(0.2)
    pytest.fail(f"{url} did not answer within {timeout:.0f} s: {last}")


def project(points: np.ndarray, eye: np.ndarray, target: np.ndarray, fov: float) -> np.ndarray:
    """Pixels (N, 2) of world points in meshcat's perspective camera (z up, vertical fov)."""
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    f = (HEIGHT / 2) / np.tan(np.radians(fov) / 2)
    rel = points - eye
    depth = rel @ fwd
    return np.stack(
        [WIDTH / 2 + f * (rel @ right) / depth, HEIGHT / 2 - f * (rel @ up) / depth], axis=1
    )


@pytest.mark.browser
def test_standalone_page_draws_the_robot(tmp_path: Path) -> None:
    from sparedof import viz
    from sparedof.robot import Robot

    log = paper_like_log(duration=2.0, detect_at=1.0)
    page = viz.write_html(log, tmp_path / "playback.html", autoplay=False)
    img = screenshot(page.as_uri() + "#ui=0", tmp_path / "shot.png", tmp_path / "profile")
    assert img.shape == (HEIGHT, WIDTH, 3)
    if os.environ.get("SPAREDOF_SHOTS"):  # keep the screenshot to look at
        shutil.copy(tmp_path / "shot.png", Path(os.environ["SPAREDOF_SHOTS"]) / "playback.png")

    # not blank: many distinct colours and real contrast
    colours = np.unique(img.reshape(-1, 3) // 8, axis=0)
    assert len(colours) > 50, len(colours)
    assert img.std() > 10

    # the orange link is drawn, where the page's camera projects it
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 140) & (r - b > 100) & (g > 0.35 * r) & (g < 0.8 * r)
    assert orange.sum() > 300, orange.sum()
    view = viz.read_page_data(page.read_text())["view"]
    robot = Robot.from_description(log.meta["robot"])
    ends = np.array([robot.frame_position(log.q[0], f) for f in ORANGE_LINK])
    uv = project(ends, np.array(view["eye"]), np.array(view["target"]), view["fov"])
    ys, xs = np.nonzero(orange)
    centre = uv.mean(axis=0)
    assert np.hypot(xs.mean() - centre[0], ys.mean() - centre[1]) < 30, (xs.mean(), ys.mean(), uv)
    lo, hi = uv.min(axis=0) - 30, uv.max(axis=0) + 30
    inside = (xs > lo[0]) & (xs < hi[0]) & (ys > lo[1]) & (ys < hi[1])
    assert inside.mean() > 0.9, inside.mean()
    # and nowhere else: the top band of the sky is background
    assert not orange[:100].any()


def cyan(img: np.ndarray) -> np.ndarray:
    """Pixels of the first ghost's tint (0x00B8D4 over the scene): green and blue over red."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (g > r + 30) & (b > r + 30) & (np.abs(g - b) < 40)


@pytest.mark.browser
def test_ghosts_appear_after_the_detection(tmp_path: Path) -> None:
    from sparedof import viz

    log = paper_like_log(duration=2.0, detect_at=1.0)
    page = viz.write_html(log, tmp_path / "playback.html", image_plane=False)
    before = screenshot(page.as_uri() + "#t=0.5&ui=0", tmp_path / "before.png", tmp_path / "p1")
    after = screenshot(page.as_uri() + "#t=1.8&ui=0", tmp_path / "after.png", tmp_path / "p2")
    if os.environ.get("SPAREDOF_SHOTS"):
        for name in ("before.png", "after.png"):
            shutil.copy(tmp_path / name, Path(os.environ["SPAREDOF_SHOTS"]) / f"ghost_{name}")
    print(f"ghost-cyan pixels: {cyan(before).sum()} at 0.5 s, {cyan(after).sum()} at 1.8 s")
    assert cyan(after).sum() > 300
    assert cyan(after).sum() > 5 * max(cyan(before).sum(), 1)
    # seeking moved the robot: the two moments differ
    assert np.abs(after - before).sum(axis=2).astype(bool).mean() > 0.005


@pytest.mark.browser
def test_live_view_draws_the_robot(tmp_path: Path) -> None:
    from sparedof.features import paper_rig
    from sparedof.viz import LiveView

    rig = paper_rig()
    with LiveView(rig.robot, rig.cameras, path=rig.path.sample(60), quiet=True) as view:
        q = np.array(rig.q0)
        view.update(q, points=rig.points.positions(q), targets=rig.target.points(0.0))
        wait_until_served(view.url)
        img = screenshot(view.url, tmp_path / "live.png", tmp_path / "profile")
    assert img.std() > 10
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 140) & (r - b > 100) & (g > 0.35 * r) & (g < 0.8 * r)
    assert orange.sum() > 200, orange.sum()  # the arm came over the websocket
