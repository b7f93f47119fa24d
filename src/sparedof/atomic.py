"""The one way sparedof writes a file: atomically, durably, with one JSON encoder (ground floor).

Every file the project writes (run logs, summaries, figures, pages) goes through
:func:`atomic_open` or one of its wrappers. The contract:

- the bytes go to a temporary file in the target's folder, named
  ``.<name>.<pid>.<random>.sparedof-tmp``, created with mode 0666 minus the umask
  (the mode an ordinary ``open()`` would give);
- on success the temporary file is flushed, ``fsync``-ed, renamed over the final
  name (``os.replace``, atomic on POSIX) and the folder is ``fsync``-ed, so the
  final name always holds either the old complete file or the new complete one;
- on any exception, Ctrl-C (KeyboardInterrupt) included, the temporary file is
  removed before the exception goes on;
- a kill (SIGKILL) can still leave a temporary file: :func:`remove_stale_temps`
  (called by every write into a folder, once per folder and process) removes those
  whose writing process is gone;
- an ``OSError`` (full disk, read-only file system, permission, a folder in the
  way ...) becomes :class:`~sparedof.errors.OutputError`, one line naming the
  path and the cause.

:func:`check_output_dir` and :func:`check_output_file` validate output paths
before any work starts. :func:`json_default` and :func:`to_json` are the one JSON
encoder: numpy arrays and scalars become lists and numbers, paths strings; NaN and
inf become ``null`` so files are strict JSON; anything else is refused with
:class:`~sparedof.errors.ConfigurationError` naming the type.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from sparedof.errors import ConfigurationError, OutputError

__all__ = [
    "TEMP_SUFFIX",
    "atomic_open",
    "check_output_dir",
    "check_output_file",
    "json_default",
    "process_alive",
    "remove_stale_temps",
    "to_json",
    "write_bytes",
    "write_json",
    "write_text",
]

TEMP_SUFFIX = ".sparedof-tmp"
# .<name>.<pid>.<hex>.sparedof-tmp (this writer) and .<name>.<8 chars>.tmp (the
# mkstemp names of the writers it replaced, removed once old enough)
_TEMP_RE = re.compile(r"^\..+\.(\d+)\.[0-9a-f]+" + re.escape(TEMP_SUFFIX) + "$")
_LEGACY_RE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")
_LEGACY_AGE_S = 600.0
_cleaned: set[str] = set()

# what a folder must have free beyond the caller's estimate, bytes
MIN_FREE_BYTES = 1 << 20


def _cause(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _fail(path: Path, exc: OSError, action: str = "cannot write") -> OutputError:
    return OutputError(f"{action} {str(path)!r}: {_cause(exc)}", path=path)


def process_alive(pid: int) -> bool:
    """True if a process ``pid`` runs (or might: no permission to ask); this one counts."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def remove_stale_temps(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files a killed writer left in ``folder``. Returns those removed.

    A temporary file of this writer is removed when the process that made it is no
    longer running; one of the older ``mkstemp`` writers (``.<name>.XXXXXXXX.tmp``)
    when it is more than 10 minutes old. Files that cannot be removed are left.
    """
    import time

    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        name = entry.name
        if not name.startswith("."):
            continue
        m = _TEMP_RE.match(name)
        try:
            if m is not None:
                stale = not process_alive(int(m.group(1)))
            elif _LEGACY_RE.match(name):
                stale = now - entry.stat(follow_symlinks=False).st_mtime > _LEGACY_AGE_S
            else:
                continue
            if stale and entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _clean_once(folder: Path) -> None:
    key = str(folder.resolve())
    if key not in _cleaned:
        _cleaned.add(key)
        remove_stale_temps(folder)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot sync a folder; the rename itself is atomic
    finally:
        os.close(fd)


def _make_temp(path: Path) -> tuple[int, Path]:
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMP_SUFFIX}"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name next to {path}")


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str], mode: str = "wb", encoding: str = "utf-8"
) -> Iterator[IO[Any]]:
    """Open ``path`` for writing, atomically: the final name appears only when the block ends.

    Args:
        path: the file to write (its folder is created if missing).
        mode: ``"wb"`` (bytes) or ``"w"`` (text).
        encoding: of a text file.

    Yields:
        the open temporary file.

    Raises:
        OutputError: the folder or the file cannot be written (one line: path, cause).
        ConfigurationError: ``mode`` is not "wb" or "w".
    """
    if mode not in ("wb", "w"):
        raise ConfigurationError(f"atomic_open mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(path.parent, exc, "cannot create the folder") from None
    _clean_once(path.parent)
    try:
        fd, tmp = _make_temp(path)
    except OSError as exc:
        raise _fail(path, exc) from None
    try:
        kwargs: dict[str, Any] = {} if "b" in mode else {"encoding": encoding}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _unlink(tmp)
        raise _fail(path, exc) from None
    except BaseException:
        _unlink(tmp)
        raise
    _fsync_dir(path.parent)


def _unlink(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink()


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_open`). Returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_open`). Returns the path."""
    with atomic_open(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def json_default(obj: Any) -> Any:
    """The ``default=`` of every ``json.dump`` in sparedof.

    numpy arrays become lists, numpy scalars Python numbers, paths strings.

    Raises:
        ConfigurationError: any other type (named), so nothing is stored as its repr.
    """
    import numpy as np

    if isinstance(obj, np.ndarray):
        if np.iscomplexobj(obj):
            raise ConfigurationError("cannot store a complex array as JSON")
        return obj.tolist()
    if isinstance(obj, np.generic):
        if isinstance(obj, np.complexfloating):
            raise ConfigurationError(f"cannot store the complex number {obj!r} as JSON")
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=repr)
    raise ConfigurationError(
        f"cannot store a {type(obj).__name__} ({obj!r:.60}) as JSON: "
        "use numbers, strings, lists, dicts or numpy arrays"
    )


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def to_json(obj: Any, indent: int | None = None) -> str:
    """``obj`` as strict JSON text: :func:`json_default` for numpy and paths, NaN/inf as null.

    Raises:
        ConfigurationError: a value JSON cannot hold (named), or a key that is not a string.
    """
    try:
        # numpy values first become plain ones, so NaN inside arrays also becomes null
        plain = json.loads(json.dumps(obj, default=json_default, allow_nan=True))
        return json.dumps(_finite(plain), indent=indent, allow_nan=False)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigurationError):
            raise
        raise ConfigurationError(f"cannot store this as JSON: {exc}") from None


def write_json(path: str | os.PathLike[str], obj: Any, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON (see :func:`to_json`) to ``path``, atomically."""
    return write_text(path, to_json(obj, indent=indent) + "\n")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_free(folder: Path, need_bytes: int, target: Path) -> None:
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # not knowable here
    need = need_bytes + MIN_FREE_BYTES
    if free < need:
        raise OutputError(
            f"not enough free space for {str(target)!r}: {free / 1e6:.1f} MB free in "
            f"{str(folder)!r}, about {need / 1e6:.1f} MB needed",
            path=target,
        )


def _probe(folder: Path, target: Path) -> None:
    """Create and remove a temporary file in ``folder``: the real test of writability."""
    try:
        fd, tmp = _make_temp(folder / "probe")
    except OSError as exc:
        raise _fail(target, exc) from None
    os.close(fd)
    _unlink(tmp)


def check_output_dir(
    path: str | os.PathLike[str], need_bytes: int = 0, what: str = "output folder"
) -> Path:
    """Validate (and create) an output folder before any work. Returns it as a Path.

    Raises:
        OutputError: ``path`` is an existing file (or a file is in the way), the folder
            cannot be created or written (read-only file system, permissions), or it has
            less than ``need_bytes`` + 1 MB free.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {str(path)!r} is an existing file, not a folder", path=path)
    base = _nearest_existing(path)
    if not base.is_dir():
        raise OutputError(f"{what} {str(path)!r}: {str(base)!r} is a file, not a folder", path=path)
    _check_free(base, need_bytes, path)  # before anything is created
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(path, exc, f"cannot create the {what}") from None
    _probe(path, path)
    _clean_once(path)
    return path


def check_output_file(
    path: str | os.PathLike[str], need_bytes: int = 0, what: str = "output file"
) -> Path:
    """Validate an output file's path before any work (nothing is created). Returns it.

    Raises:
        OutputError: ``path`` is a folder or not a regular file (a device, a pipe), its
            folder is a file or cannot be written, or the disk has too little space.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {str(path)!r} is a folder, not a file", path=path)
    if path.exists() and not path.is_file():
        raise OutputError(f"{what} {str(path)!r} is not a regular file", path=path)
    base = _nearest_existing(path.parent)
    if not base.is_dir():
        raise OutputError(f"{what} {str(path)!r}: {str(base)!r} is a file, not a folder", path=path)
    if base == path.parent:
        _probe(base, path)
    elif not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {str(path)!r}: {str(base)!r} is not writable", path=path)
    _check_free(base, need_bytes, path)
    return path
