"""Local servers, bound to 127.0.0.1 only: meshcat's bridge and a one-page server.

:class:`PageServer` serves one HTML page (the playback page) from a thread.

meshcat 0.3.2's own server binds its ZMQ socket to 127.0.0.1 but its web
server (tornado's ``Application.listen(port)``) to every address of the machine.
This module runs the same bridge with the web server bound to the loopback
interface, so the viewer is never reachable from the network.

Run as ``python -m sparedof.viz.server``; it prints ``zmq_url=...`` and
``web_url=...`` on two lines, then serves until killed.
"""

from __future__ import annotations

import contextlib
import http.server
import sys
import threading
from typing import Any

HOST = "127.0.0.1"


class PageServer:
    """One HTML page served on 127.0.0.1 from a background thread, until :meth:`close`.

    Every GET answers the page (``web_url`` ends in ``/static/``, as meshcat's does).

    Attributes:
        web_url: the page's address, ``http://127.0.0.1:<port>/static/``.
    """

    def __init__(self, html: str) -> None:
        body = html.encode("utf-8")

        class _Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: Any) -> None:
                pass  # no request log on the terminal

        self._httpd = http.server.ThreadingHTTPServer((HOST, 0), _Handler)
        self._httpd.daemon_threads = True
        port = self._httpd.server_address[1]
        self.web_url = f"http://{HOST}:{port}/static/"
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)
        self._thread.start()
        self._closed = False

    @property
    def running(self) -> bool:
        """True until :meth:`close`."""
        return not self._closed and self._thread.is_alive()

    def close(self) -> None:
        """Stop serving and release the port (idempotent)."""
        if not self._closed:
            self._closed = True
            self._httpd.shutdown()
            self._httpd.server_close()
            self._thread.join(timeout=5)


def make_bridge() -> Any:
    """A ``ZMQWebSocketBridge`` whose ZMQ socket and web server listen on 127.0.0.1 only."""
    import tornado.web
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class _LoopbackApplication(tornado.web.Application):
        def listen(self, port: int, address: Any = None, **kwargs: Any) -> Any:
            return super().listen(port, address=HOST, **kwargs)

    class _LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            app.__class__ = _LoopbackApplication
            return app

    return _LoopbackBridge(host=HOST)


def main() -> int:
    """Start the bridge, print its URLs, serve until interrupted or orphaned."""
    import os

    import tornado.ioloop

    parent = os.getppid()
    bridge = make_bridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def stop_if_orphaned() -> None:
        # the process that started us died without stopping us (killed): stop too
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, 1000).start()
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
