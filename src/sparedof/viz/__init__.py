"""meshcat views of sparedof runs: a live view, recorded playback, standalone pages.

- :class:`LiveView` (``viz.live``): the robot in a meshcat page served on 127.0.0.1,
  following ``update(q, points=, targets=, directions=)``.
- :func:`write_html` (``viz.playback``): a Log as one standalone page that plays
  offline, with its own player (``viz.page``); :func:`play`: the same page served
  on 127.0.0.1 until Ctrl-C.
- ``viz.scene``: the pieces (robot geometry, ghosts along redundant directions,
  camera frustums with names, feature and target spheres, the path as a line).

meshcat and Pinocchio load only when one of these is used.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "LiveView": "sparedof.viz.live",
    "ViewerServer": "sparedof.viz.live",
    "Animation": "sparedof.viz.animation",
    "PageServer": "sparedof.viz.server",
    "Playback": "sparedof.viz.playback",
    "build": "sparedof.viz.playback",
    "play": "sparedof.viz.playback",
    "write_html": "sparedof.viz.playback",
    "read_page_data": "sparedof.viz.playback",
    "RobotGeometry": "sparedof.viz.scene",
    "SceneRecorder": "sparedof.viz.scene",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sparedof.viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
