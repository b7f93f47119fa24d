"""meshcat's server (ZMQ in, websocket and page out), bound to 127.0.0.1 only.

meshcat 0.3.2's own server binds its ZMQ socket to 127.0.0.1 but its web
server (tornado's ``Application.listen(port)``) to every address of the machine.
This module runs the same bridge with the web server bound to the loopback
interface, so the viewer is never reachable from the network.

Run as ``python -m sparedof.viz.server``; it prints ``zmq_url=...`` and
``web_url=...`` on two lines, then serves until killed.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Any

HOST = "127.0.0.1"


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
