"""Priority stacks and their resolution: null-space projection (pinv) or a
hierarchical QP (qpsolvers, OSQP by default).

``qpsolvers`` (and scipy) load only when a QP stack is built.
"""

from __future__ import annotations

from sparedof.resolve.stack import Level, LevelReport, Stack

__all__ = ["Level", "LevelReport", "Stack"]
