"""Shared fixtures: the two robots (built once per session), a seeded generator, and
Python's default handlers of Ctrl-C and SIGTERM for one test."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import numpy as np
import pytest

from sparedof.robot import Robot

# A shell without job control (nohup, `cmd &` in a script, some CI runners) starts
# pytest with SIGINT ignored, and every child process would inherit that: the tests
# that stop a child with Ctrl-C need it delivered. A handler (unlike SIG_IGN) is
# reset to the default in a child at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def arm4dof() -> Robot:
    """sparedof's 4-DOF arm (robots/arm4dof). Treat it as read-only: it is shared."""
    return Robot.load("arm4dof")


@pytest.fixture(scope="session")
def panda() -> Robot:
    """The Franka Panda from example-robot-data, fingers locked (7 DoF). Read-only."""
    return Robot.load("panda")


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator per test, so tests do not depend on their order."""
    return np.random.default_rng(20261212)


@pytest.fixture
def default_signal_handlers() -> Iterator[None]:
    """SIGINT and SIGTERM on Python's defaults for the test, put back after it (a test
    runner or an embedding program may have its own; sparedof only replaces defaults)."""
    defaults = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    previous = {signum: signal.signal(signum, handler) for signum, handler in defaults.items()}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
