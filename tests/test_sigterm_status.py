"""A SIGTERM always ends a command with status 143, a Ctrl-C with 130, whatever
exception carried it out.

The handlers raise ``Terminated`` and ``KeyboardInterrupt`` where the signal lands;
inside a C extension's callback that can come back as another error (CI runs saw a
figure write, SIGTERM'd and later Ctrl-C'd mid-write, end with status 1, "internal
error"). Here a scenario file catches the interrupt and raises its own error, as such
a library would.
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


DEFAULTS = {"SIGTERM": signal.SIG_DFL, "SIGINT": signal.default_int_handler}


CASES = [("SIGTERM", 143, "terminated"), ("SIGINT", 130, "interrupted")]


@pytest.mark.usefixtures("default_signal_handlers")
@pytest.mark.parametrize(("name", "status", "said"), CASES)
def test_an_interrupt_turned_into_another_error_keeps_its_status(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, status: int, said: str
) -> None:
    assert main(["run", _scenario(tmp_path, f"signal.raise_signal(signal.{name})")]) == status
    assert said in capsys.readouterr().err
    assert signal.getsignal(getattr(signal, name)) is DEFAULTS[name]  # the default is put back


def test_without_sigterm_the_same_error_is_an_ordinary_failure(tmp_path: Path) -> None:
    status = main(["run", _scenario(tmp_path, "pass")])
    assert status in (1, 2)  # the error's own status, not a termination
