"""Which implementation of the hand-unrolled kernels runs: the fast ones or their references.

sparedof keeps each speed-tuned kernel (the UD covariance update, the damped
least-squares step) in a module of its own next to a plain reference that reads like
the maths. Both must give the same numbers; the tests check that directly, and the
whole suite can run on the references:

    SPAREDOF_KERNELS=reference python -m pytest

The switch is read once, when a kernel is chosen (at object construction), not per step.
"""

from __future__ import annotations

import os

from sparedof.errors import ConfigurationError

__all__ = ["ENV_VAR", "use_reference"]

ENV_VAR = "SPAREDOF_KERNELS"
_CHOICES = ("fast", "reference")


def use_reference() -> bool:
    """True when ``$SPAREDOF_KERNELS`` is ``reference``; ``fast`` or unset gives False."""
    value = os.environ.get(ENV_VAR, "fast").strip().lower() or "fast"
    if value not in _CHOICES:
        raise ConfigurationError(f"${ENV_VAR} must be one of {_CHOICES}, got {value!r}")
    return value == "reference"
