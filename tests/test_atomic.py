"""sparedof.atomic: the one writer (temp, fsync, rename), stale temp removal, JSON, path checks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sparedof import atomic
from sparedof.errors import ConfigurationError, OutputError, SparedofError


def _dead_pid() -> int:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    return int(proc.stdout)


def test_write_replaces_and_leaves_nothing_else(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    atomic.write_bytes(target, b"old")
    atomic.write_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() would make it


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError, OSError])
def test_interrupted_write_keeps_the_old_file(tmp_path: Path, exc: type[BaseException]) -> None:
    target = tmp_path / "fig.png"
    atomic.write_bytes(target, b"complete old figure")
    expected = OutputError if exc is OSError else exc
    with pytest.raises(expected), atomic.atomic_open(target) as fh:
        fh.write(b"half")
        raise exc("stop")
    assert target.read_bytes() == b"complete old figure"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_a_folder_in_the_way_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "x.json").mkdir()
    with pytest.raises(OutputError) as err:
        atomic.write_text(tmp_path / "x.json", "{}")
    assert "x.json" in str(err.value) and "\n" not in str(err.value)
    assert isinstance(err.value, OSError) and isinstance(err.value, SparedofError)
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_stale_temps_of_dead_writers_are_removed(tmp_path: Path) -> None:
    dead = tmp_path / f".fig2.png.{_dead_pid()}.0badc0de{atomic.TEMP_SUFFIX}"
    alive = tmp_path / f".fig3.png.{os.getppid()}.0badc0de{atomic.TEMP_SUFFIX}"
    legacy_old = tmp_path / ".run.npz.abcd1234.tmp"
    legacy_new = tmp_path / ".run.npz.wxyz9876.tmp"
    other = tmp_path / ".keep.tmp"
    for p in (dead, alive, legacy_old, legacy_new, other):
        p.write_bytes(b"x")
    os.utime(legacy_old, (0, 0))
    removed = atomic.remove_stale_temps(tmp_path)
    assert sorted(removed) == sorted([dead, legacy_old])
    assert alive.exists() and legacy_new.exists() and other.exists()


def test_the_next_write_into_a_folder_cleans_it(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    stale = folder / f".summary.json.{_dead_pid()}.12345678{atomic.TEMP_SUFFIX}"
    stale.write_bytes(b"{")
    atomic.write_json(folder / "summary.json", {"a": 1})
    assert not stale.exists()


def test_json_encoder() -> None:
    data = {"a": np.arange(3), "b": np.float32(0.5), "p": Path("x/y"), "n": float("nan"),
            "arr": np.array([1.0, np.inf]), "i": np.int64(7)}  # fmt: skip
    text = atomic.to_json(data)
    assert json.loads(text) == {"a": [0, 1, 2], "b": 0.5, "p": "x/y", "n": None,
                                "arr": [1.0, None], "i": 7}  # fmt: skip
    with pytest.raises(ConfigurationError, match="object"):
        atomic.to_json({"x": object()})
    with pytest.raises(ConfigurationError, match="complex"):
        atomic.to_json({"x": np.array([1j])})


def test_output_folder_checks(tmp_path: Path) -> None:
    afile = tmp_path / "file"
    afile.write_text("keep me")
    with pytest.raises(OutputError, match="existing file"):
        atomic.check_output_dir(afile)
    with pytest.raises(OutputError, match="file"):
        atomic.check_output_dir(afile / "sub")
    assert afile.read_text() == "keep me"
    made = atomic.check_output_dir(tmp_path / "new" / "deep")
    assert made.is_dir() and list(made.iterdir()) == []
    with pytest.raises(OutputError, match="free space"):
        atomic.check_output_dir(tmp_path, need_bytes=1 << 62)


def test_output_file_checks(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="is a folder"):
        atomic.check_output_file(tmp_path)
    with pytest.raises(OutputError, match="not a regular file"):
        atomic.check_output_file("/dev/null")
    afile = tmp_path / "file"
    afile.write_text("")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        atomic.check_output_file(afile / "x.json")
    assert atomic.check_output_file(tmp_path / "a" / "b.json") == tmp_path / "a" / "b.json"
    assert not (tmp_path / "a").exists()


def test_unwritable_folder(tmp_path: Path) -> None:
    if os.geteuid() == 0:  # root writes into any chmod-ed folder, but not into sysfs
        with pytest.raises(OutputError, match="/sys"):
            atomic.check_output_dir("/sys")
        with pytest.raises(OutputError, match="ermission"):
            atomic.write_text(Path("/sys") / "sparedof-probe", "")
        return
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="ermission"):
            atomic.check_output_dir(locked)
        with pytest.raises(OutputError, match="ermission"):
            atomic.write_text(locked / "x", "")
    finally:
        locked.chmod(0o700)
