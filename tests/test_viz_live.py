"""The live meshcat server: reachable on 127.0.0.1, on no other address, and stopped after."""

from __future__ import annotations

import re
import socket
import subprocess
import urllib.request
from urllib.parse import urlparse

import numpy as np
import pytest

from sparedof.errors import NonFiniteError, ShapeError


def other_addresses() -> list[str]:
    """Non-loopback IPv4 addresses of this machine (``ip -4 addr``, then a UDP probe)."""
    found: set[str] = set()
    try:
        out = subprocess.run(["ip", "-4", "-o", "addr"], capture_output=True, text=True).stdout
        found |= set(re.findall(r"inet (\d+\.\d+\.\d+\.\d+)", out))
    except FileNotFoundError:
        pass
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:  # no packet is sent: connect() on UDP only picks the outgoing interface
        probe.connect(("10.254.254.254", 1))
        found.add(probe.getsockname()[0])
    except OSError:
        pass
    finally:
        probe.close()
    return sorted(a for a in found if not a.startswith("127.") and a != "0.0.0.0")


def reachable(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2):
            return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def robot():  # type: ignore[no-untyped-def]
    from sparedof.robot import Robot

    return Robot.load("arm4dof")


def test_live_view_binds_loopback_only(robot, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    from sparedof.camera import StereoRig
    from sparedof.viz import LiveView

    cams = StereoRig.looking_at([0.6, -0.05, 0.55], [[1.6, 0.1, 0.65], [1.6, -0.2, 0.65]])
    view = LiveView(robot, cams, path=[[0.6, 0, 0.5], [0.6, 0.1, 0.6]])
    try:
        assert f"meshcat live view at {view.url}" in capsys.readouterr().out
        web = urlparse(view.url)
        zmq = urlparse(view.server.zmq_url)
        assert web.hostname == "127.0.0.1" and zmq.hostname == "127.0.0.1"
        with urllib.request.urlopen(view.url, timeout=5) as response:
            assert response.status == 200
            assert b"MeshCat.Viewer" in response.read()  # the viewer's index page
        assert reachable("127.0.0.1", web.port) and reachable("127.0.0.1", zmq.port)
        others = other_addresses()
        if not others:
            print("this machine has no non-loopback IPv4 address: only 127.0.0.1 was checked")
        for address in others:
            assert not reachable(address, web.port), f"web server reachable on {address}"
            assert not reachable(address, zmq.port), f"ZMQ socket reachable on {address}"
        print(f"live view {view.url}; refused on {others or 'no other address'}")

        q = np.array([0.0, -0.9, 0.5, 1.5])
        view.update(
            q, points=np.zeros((2, 3)), targets=np.ones((2, 3)), directions=np.eye(4)[:, :1]
        )
        view.update(q, directions=np.zeros((4, 0)))
        with pytest.raises(ShapeError, match=r"q: expected shape \(4,\)"):
            view.update(np.zeros(3))
        with pytest.raises(ShapeError, match="points"):
            view.update(q, points=np.zeros((2, 2)))
        with pytest.raises(NonFiniteError):
            view.update(q, directions=np.full((4, 1), np.nan))
        view.update(q)  # still talking to the server after rejected input
    finally:
        view.close()
    assert not view.server.running
    assert not reachable("127.0.0.1", web.port)


def test_play_serves_then_stops(robot) -> None:  # type: ignore[no-untyped-def]
    from sparedof.viz import play
    from test_viz_playback import paper_like_log

    server = play(paper_like_log(duration=1.0, detect_at=0.5), block=False)
    try:
        port = urlparse(server.web_url).port
        assert urlparse(server.web_url).hostname == "127.0.0.1"
        with urllib.request.urlopen(server.web_url, timeout=5) as response:
            assert response.status == 200
    finally:
        server.close()
    assert not server.running and not reachable("127.0.0.1", port)


def test_cli_play_serves_until_ctrl_c(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import signal
    import sys

    from test_viz_playback import paper_like_log

    run = paper_like_log(duration=1.0, detect_at=0.5).save(tmp_path / "run.npz")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sparedof.cli", "play", str(run), "--speed", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell without job control (nohup, CI runners) starts jobs with SIGINT
        # ignored and Python keeps it so: give the child the default, as a terminal would
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        match = re.search(r"playing back at (http://127\.0\.0\.1:(\d+)/static/)", line)
        assert match, line + proc.stderr.read() if proc.poll() is not None else line
        port = int(match.group(2))
        with urllib.request.urlopen(match.group(1), timeout=5) as response:
            assert response.status == 200
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        assert proc.wait(timeout=60) == 0  # the server stops too; slow on a loaded machine
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not reachable("127.0.0.1", port)  # the server went with it


def test_server_stops_when_its_owner_is_killed() -> None:
    import signal
    import sys
    import time

    code = (
        "from sparedof.viz.live import ViewerServer; s = ViewerServer(); "
        "print(s.web_url, flush=True); import time; time.sleep(60)"
    )
    owner = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout is not None
        port = urlparse(owner.stdout.readline().strip()).port
        assert port and reachable("127.0.0.1", port)
        owner.send_signal(signal.SIGKILL)  # no atexit, no cleanup
        owner.wait(timeout=10)
        deadline = time.monotonic() + 10
        while reachable("127.0.0.1", port) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not reachable("127.0.0.1", port)  # the orphaned server stopped itself
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()
