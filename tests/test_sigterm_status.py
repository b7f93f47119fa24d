"""A SIGTERM always ends a command with status 143, whatever exception carried it out.

The handler raises ``_Terminated`` where the signal lands; inside a C extension's
callback that can come back as another error (a CI run once saw a figure write,
SIGTERM'd mid-write, end with status 1, "internal error"). Here a scenario file
catches the termination and raises its own error, as such a library would.
"""

from __future__ import annotations

import signal
import textwrap
from pathlib import Path

import pytest

from sparedof.cli import main

SWALLOWS = """
import signal
PARAMETERS = {{}}
def build(params):
    try:
        {send}
    except BaseException as exc:
        raise RuntimeError("a library's own error") from exc
    raise RuntimeError("a plain failure")
"""


def _scenario(tmp_path: Path, send: str) -> str:
    path = tmp_path / "swallows.py"
    path.write_text(textwrap.dedent(SWALLOWS.format(send=send)))
    return str(path)


@pytest.mark.skipif(signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL, reason="handler set")
def test_sigterm_turned_into_another_error_still_exits_143(tmp_path: Path, capsys) -> None:
    assert main(["run", _scenario(tmp_path, "signal.raise_signal(signal.SIGTERM)")]) == 143
    assert "terminated" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is put back


def test_without_sigterm_the_same_error_is_an_ordinary_failure(tmp_path: Path) -> None:
    status = main(["run", _scenario(tmp_path, "pass")])
    assert status in (1, 2)  # the error's own status, not a termination
