"""A live meshcat view of a robot while it runs, served on 127.0.0.1 only."""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from sparedof.errors import ShapeError, SparedofError, check_finite
from sparedof.viz import scene

START_TIMEOUT = 30.0
"""How long to wait for the meshcat server to print its URLs, s."""


class ViewerServer:
    """A meshcat server process (``python -m sparedof.viz.server``) bound to 127.0.0.1.

    Attributes:
        zmq_url: where commands go (``tcp://127.0.0.1:<port>``).
        web_url: the page to open (``http://127.0.0.1:<port>/static/``).
        process: the server's ``subprocess.Popen``.
    """

    def __init__(self) -> None:
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "sparedof.viz.server"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # its own process group: Ctrl-C goes to us, we stop it
        )
        self.zmq_url = ""
        self.web_url = ""
        deadline = time.monotonic() + START_TIMEOUT
        stdout = self.process.stdout
        while stdout is not None and not self.web_url:
            line = stdout.readline().decode("utf-8", "replace").strip()
            if line.startswith("zmq_url="):
                self.zmq_url = line.split("=", 1)[1]
            elif line.startswith("web_url="):
                self.web_url = line.split("=", 1)[1]
            elif not line and self.process.poll() is not None:
                raise SparedofError(
                    f"the meshcat server exited with status {self.process.returncode} "
                    "before printing its URL"
                )
            if time.monotonic() > deadline:
                self.close()
                raise SparedofError(f"the meshcat server gave no URL within {START_TIMEOUT} s")
        atexit.register(self.close)

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self.process.poll() is None

    def close(self) -> None:
        """Stop the server process (idempotent)."""
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        atexit.unregister(self.close)


def connect(server: ViewerServer) -> Any:
    """A ``meshcat.Visualizer`` talking to ``server``."""
    import contextlib
    import io

    import meshcat
    from meshcat.visualizer import ViewerWindow

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; we do it once
        window = ViewerWindow(zmq_url=server.zmq_url, start_server=False, server_args=[])
    return meshcat.Visualizer(window=window)


class LiveView:
    """The robot in a meshcat page that follows ``update(q, ...)`` calls.

    The server binds to 127.0.0.1 only; the page is at :attr:`url`.

    Args:
        robot: a sparedof ``Robot`` (or a :class:`~sparedof.viz.scene.RobotGeometry`).
        cameras: ``PinholeCamera`` s to draw as frustums with their names.
        path: (N, 3) points of the target trajectory to draw as a line, m.
        geometry: ``"visual"`` (URDF meshes), ``"collision"`` or ``"auto"``.
        quiet: do not print the URL.

    Example:
        >>> view = LiveView(robot, cameras, path=circle_points)   # doctest: +SKIP
        >>> view.update(q, points=p_world, targets=t_world, directions=N)  # doctest: +SKIP
        >>> view.close()                                           # doctest: +SKIP
    """

    def __init__(
        self,
        robot: Any,
        cameras: Sequence[Any] = (),
        path: Any = None,
        *,
        geometry: str = "visual",
        quiet: bool = False,
    ) -> None:
        self.robot = scene.RobotGeometry.of(robot, geometry)
        self.cameras = list(cameras)
        path_points = None if path is None else scene.as_points("path", path)
        self.server = ViewerServer()
        try:
            self.vis = connect(self.server)
            self._counts = {scene.FEATURE_PATH: 0, scene.TARGET_PATH: 0}
            self._ghosts_shown: set[str] = set()
            q0 = np.zeros(self.robot.nv)
            extent = [p for _, T in self.robot.joint_placements(q0) for p in [T[:3, 3]]]
            extent += [np.zeros(3), np.array([0.0, 0.0, 0.5])]
            eye, target = scene.default_view(
                np.vstack(
                    extent
                    + ([] if path_points is None else list(path_points))
                    + [scene.camera_pose(c)[:3, 3] for c in self.cameras if scene.is_fixed(c)]
                )
            )
            scene.style(self.vis, eye, target)
            scene.draw_robot(self.vis, self.robot)
            self._ghost = scene.RobotGeometry.of(robot, "auto")  # light meshes for 6 copies
            scene.draw_ghosts(self.vis, self._ghost)
            scene.draw_cameras(self.vis, self.cameras, view_from=eye)
            if path_points is not None:
                scene.draw_path(self.vis, path_points)
            self._eye = eye
            self.update(q0)
        except BaseException:
            self.server.close()
            raise
        if not quiet:
            print(f"sparedof: meshcat live view at {self.url}", flush=True)

    @property
    def url(self) -> str:
        """The page's address (``http://127.0.0.1:<port>/static/``)."""
        return self.server.web_url

    def update(
        self,
        q: Any,
        points: Any = None,
        targets: Any = None,
        directions: Any = None,
    ) -> None:
        """Show the robot at ``q``, with feature points, targets and redundant directions.

        Args:
            q: (n,) joint positions, rad | m.
            points: (P, 3) feature points in the world, m (None: leave as they are).
            targets: (P, 3) target points in the world, m (None: leave as they are).
            directions: (n, k) detected redundant joint-space directions (k may be 0);
                each is shown as two translucent ghosts of the robot displaced along it.
                None hides the ghosts.

        Raises:
            ShapeError, NonFiniteError: bad input (nothing is sent then).
        """
        n = self.robot.nv
        qa = np.asarray(q, dtype=float)
        if qa.shape != (n,):
            raise ShapeError("q", f"({n},)", qa.shape)
        check_finite("q", qa)
        pts = None if points is None else scene.as_points("points", points)
        tgs = None if targets is None else scene.as_points("targets", targets)
        N = None
        if directions is not None:
            N = np.asarray(directions, dtype=float)
            if N.ndim != 2 or N.shape[0] != n:
                raise ShapeError("directions", f"({n}, k)", N.shape)
            check_finite("directions", N)
        # everything validated: now draw
        scene.place_robot(self.vis, self.robot, qa)
        scene.place_cameras(self.vis, self.cameras, qa, self._eye)
        for kind, arr in ((scene.FEATURE_PATH, pts), (scene.TARGET_PATH, tgs)):
            if arr is None:
                continue
            if arr.shape[0] != self._counts[kind]:
                self.vis[kind].delete()
                scene.draw_points(self.vis, arr.shape[0], kind)
                self._counts[kind] = arr.shape[0]
            scene.place_points(self.vis, arr, kind)
        shown = set()
        for d, sign, qg in scene.ghost_configurations(qa, N):
            p = scene.ghost_path(d, sign)
            scene.place_robot(self.vis, self._ghost, qg, p)
            shown.add(p)
        for p in shown ^ self._ghosts_shown:
            self.vis[p].set_property("visible", p in shown)
        self._ghosts_shown = shown

    def close(self) -> None:
        """Stop the server (idempotent)."""
        self.server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
