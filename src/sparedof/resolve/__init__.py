"""Priority stacks and their resolution: null-space projection (pinv) or a
hierarchical QP (qpsolvers, OSQP by default), peers behind one interface.

Open first: ``stack.py`` (the user's object), ``level_maths.py`` (what every
resolution does to a level), then ``pinv.py`` and ``qp.py``.
``qpsolvers`` loads only when a QP stack is built.
"""

from __future__ import annotations

from sparedof.resolve.level import Level, LevelReport, Tolerances
from sparedof.resolve.resolution import Resolution, Resolver
from sparedof.resolve.stack import Stack

__all__ = ["Level", "LevelReport", "Resolution", "Resolver", "Stack", "Tolerances"]
