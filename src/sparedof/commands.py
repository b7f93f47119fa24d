"""Implementations of the ``sparedof`` sub-commands (kept apart from argument parsing)."""

from __future__ import annotations

import argparse

from sparedof.errors import SparedofError


def _not_yet(name: str) -> int:
    raise SparedofError(f"'sparedof {name}' is not available in this build yet")


def cmd_paper(args: argparse.Namespace) -> int:
    return _not_yet("paper")


def cmd_run(args: argparse.Namespace) -> int:
    return _not_yet("run")


def cmd_play(args: argparse.Namespace) -> int:
    from sparedof.viz.cli import play_command

    return play_command(args)


def cmd_bench(args: argparse.Namespace) -> int:
    return _not_yet("bench")
