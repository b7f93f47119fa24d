"""The one exception family of sparedof.

Every error raised on bad input is a :class:`SparedofError`. Subclasses also
derive from the matching built-in (``ValueError``, ``LookupError``,
``FileNotFoundError`` ...) so that generic ``except`` clauses keep working.
Messages name the bad value, the expected shape and, for names, the valid ones.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class SparedofError(Exception):
    """Base class of every error sparedof raises on purpose."""


class ModelError(SparedofError):
    """A robot description could not be loaded (missing or malformed URDF)."""


class ModelFileNotFound(ModelError, FileNotFoundError):
    """The URDF file (or a mesh directory it needs) does not exist."""


class UnsupportedJointError(ModelError):
    """The model has a joint type sparedof does not handle (it needs 1-DoF joints)."""


def _listing(valid: Iterable[str], limit: int = 60) -> str:
    names = list(valid)
    shown = ", ".join(repr(n) for n in names[:limit])
    more = f", ... ({len(names) - limit} more)" if len(names) > limit else ""
    return f"[{shown}{more}]"


class NameNotFound(SparedofError, LookupError):
    """A name (robot, joint, frame, solver, parameter ...) is not known.

    Attributes:
        name: the name that was asked for.
        valid: the names that would have been accepted.
    """

    kind = "name"

    def __init__(self, name: str, valid: Iterable[str], context: str = "") -> None:
        self.name = name
        self.valid = list(valid)
        where = f" in {context}" if context else ""
        super().__init__(
            f"unknown {self.kind} {name!r}{where}; valid {self.kind}s: {_listing(self.valid)}"
        )

    def __str__(self) -> str:  # LookupError would quote the message otherwise
        return str(self.args[0])


class RobotNotFound(NameNotFound):
    """No robot of that name in example-robot-data (or sparedof's robots/)."""

    kind = "robot"


class JointNotFound(NameNotFound):
    """No joint of that name in the model."""

    kind = "joint"


class FrameNotFound(NameNotFound):
    """No frame of that name in the model."""

    kind = "frame"


class SolverNotFound(NameNotFound):
    """No installed QP solver (or resolution method) of that name."""

    kind = "solver"


class ParameterNotFound(NameNotFound):
    """A scenario parameter that the scenario does not declare."""

    kind = "parameter"


class ShapeError(SparedofError, ValueError):
    """An array has the wrong shape."""

    def __init__(self, what: str, expected: Any, got: Any) -> None:
        self.what = what
        self.expected = expected
        self.got = got
        super().__init__(f"{what}: expected shape {expected}, got {got}")


class NonFiniteError(SparedofError, ValueError):
    """An input holds NaN or inf."""


class ConfigurationError(SparedofError, ValueError):
    """An argument has a value outside its domain (a gain <= 0, rho outside (0, 1] ...)."""


class NotVisibleError(SparedofError, ValueError):
    """A point is behind a camera (or on its optical centre), so it has no pixel."""


class SolverError(SparedofError, RuntimeError):
    """A QP solve failed. ``problem`` holds the ``qpsolvers.Problem`` that failed."""

    def __init__(self, message: str, problem: Any = None, level: int | None = None) -> None:
        self.problem = problem
        self.level = level
        super().__init__(message)


class InfeasibleError(SolverError):
    """The QP has no solution that satisfies its constraints."""


class LogFormatError(SparedofError, ValueError):
    """A saved run file is not a sparedof log, or is of an unknown version."""


class ScenarioError(SparedofError):
    """A scenario file in tasks/ is malformed or a parameter value is invalid."""


class OutputError(SparedofError, OSError):
    """An output path cannot be written: a file or folder in the way, no permission,
    a read-only file system, no free space. The message names the path and the cause.

    Attributes:
        path: the path that could not be written (None if unknown).
    """

    def __init__(self, message: str, path: Any = None) -> None:
        super().__init__(message)
        self.path = path

    def __str__(self) -> str:
        return str(self.args[0])


def check_shape(name: str, array: Any, shape: tuple[int | None, ...]) -> None:
    """Raise :class:`ShapeError` unless ``array.shape`` matches ``shape``.

    ``None`` in ``shape`` matches any length along that axis.
    """
    got = getattr(array, "shape", None)
    if (
        got is None
        or len(got) != len(shape)
        or any(s is not None and s != g for s, g in zip(shape, got, strict=False))
    ):
        expected = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ShapeError(name, expected, got)


def check_finite(name: str, array: Any) -> None:
    """Raise :class:`NonFiniteError` if ``array`` holds NaN or inf."""
    import numpy as np

    a = np.asarray(array)
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))
        raise NonFiniteError(
            f"{name} holds non-finite values at indices {bad[:5].tolist()}"
            f"{' ...' if len(bad) > 5 else ''}: {a.ravel()[: min(a.size, 8)].tolist()}"
        )
