"""The run log: what a simulation (or a real run) recorded, step by step.

File format (``Log.save``): one ``.npz`` archive (numpy's zip of ``.npy`` arrays)
holding

- ``t`` (K,) s, ``q`` (K, n) rad | m, ``command`` (K, n) rad/s | m/s;
- ``task/<name>/<key>`` (K, ...) per task and per recorded quantity, e.g.
  ``task/servo/x`` (features, px), ``task/servo/x_d`` (targets, px),
  ``task/servo/error`` (px), ``task/servo/sigma`` (singular values of the estimate),
  ``task/servo/d`` (UD pivots);
- ``detection/<i>`` (n, k) joint-space basis of the i-th detection event;
- ``meta.json``: a uint8 array holding UTF-8 JSON with ``format`` ("sparedof-log"),
  ``version`` (1), ``joint_names``, ``detections`` (task, step, t, kind, k per event)
  and ``meta`` (free-form: scenario, parameters, robot, cameras ...).

Saving goes through :mod:`sparedof.atomic` (temporary file, fsync, rename), so a
crash mid-save never leaves a half-written file under the final name.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.atomic import atomic_open, to_json
from sparedof.errors import ConfigurationError, LogFormatError, NameNotFound, ShapeError

FORMAT = "sparedof-log"
VERSION = 1


@dataclass(frozen=True)
class Detection:
    """One change of a task's detected redundancy.

    Attributes:
        task: name of the task.
        step: control step index at which it happened.
        t: time, s.
        kind: ``"detect"`` (directions latched) or ``"release"`` (latch dropped).
        directions: (n, k) orthonormal joint-space basis after the event (k may be 0).
    """

    task: str
    step: int
    t: float
    kind: str
    directions: np.ndarray

    def __repr__(self) -> str:
        """One readable line: task, kind, time (s), step and the directions held after it."""
        N = np.asarray(self.directions, dtype=float)
        k = int(N.shape[1]) if N.ndim == 2 else 0
        held = f"{k} direction{'s' if k != 1 else ''}"
        if k:
            first = np.array2string(N[:, 0], precision=3, suppress_small=True, separator=", ")
            held += f", the first {first}"
        return f"Detection({self.task} {self.kind} at t = {self.t:.3f} s, step {self.step}: {held})"


@dataclass
class Log:
    """A recorded run. Arrays are indexed by control step first.

    Attributes:
        t: (K,) time of each step, s.
        q: (K, n) joint positions at each step, rad | m.
        command: (K, n) joint-velocity command of each step, rad/s | m/s.
        tasks: per task name, per quantity, a (K, ...) array.
        detections: the detection events, in time order.
        joint_names: the n joint names.
        meta: JSON-serialisable description of the run.
    """

    t: np.ndarray
    q: np.ndarray
    command: np.ndarray
    tasks: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    detections: list[Detection] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Sampling period, s (0 for a log of fewer than 2 steps)."""
        return float(self.t[1] - self.t[0]) if len(self) > 1 else 0.0

    def task(self, name: str) -> dict[str, np.ndarray]:
        """The recorded quantities of one task; ``NameNotFound`` lists the task names."""
        if name not in self.tasks:
            raise NameNotFound(name, sorted(self.tasks), context="this log's tasks")
        return self.tasks[name]

    def detections_of(self, task: str) -> list[Detection]:
        """The detection events of one task."""
        return [d for d in self.detections if d.task == task]

    def frame_indices(self, fps: float) -> np.ndarray:
        """Step indices that subsample the run to at most ``fps`` frames per second."""
        if len(self) == 0:
            return np.zeros(0, dtype=int)
        if self.dt <= 0 or fps <= 0:
            return np.arange(len(self))
        stride = max(1, round(1.0 / (fps * self.dt)))
        idx = np.arange(0, len(self), stride)
        if idx[-1] != len(self) - 1:
            idx = np.append(idx, len(self) - 1)
        return idx

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the log to ``path`` (``.npz``), atomically. Returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = (
                path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {"t": self.t, "q": self.q, "command": self.command}
        for name, quantities in self.tasks.items():
            if "/" in name:
                raise LogFormatError(f"task name {name!r} may not contain '/'")
            for key, value in quantities.items():
                arrays[f"task/{name}/{key}"] = np.asarray(value)
        for i, det in enumerate(self.detections):
            arrays[f"detection/{i}"] = np.asarray(det.directions, dtype=float)
        header = {
            "format": FORMAT,
            "version": VERSION,
            "joint_names": list(self.joint_names),
            "detections": [
                {
                    "task": d.task,
                    "step": d.step,
                    "t": d.t,
                    "kind": d.kind,
                    "k": int(np.asarray(d.directions).shape[1])
                    if np.ndim(d.directions) == 2
                    else 0,
                }
                for d in self.detections
            ],
            "meta": self.meta,
        }
        blob = to_json(header).encode()
        arrays["meta.json"] = np.frombuffer(blob, dtype=np.uint8)
        with atomic_open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Log:
        """Read a log written by :meth:`save`. Nothing is unpickled.

        Raises:
            LogFormatError: the file is missing, not a zip archive, damaged (flipped or
                missing bytes), not a sparedof log, of another version, or its meta.json
                or arrays are missing or inconsistent. The message names the file and
                the reason.
        """
        path = Path(path)
        if not path.is_file():
            raise LogFormatError(f"no such run file: {str(path)!r}")
        try:
            with path.open("rb") as fh:
                magic = fh.read(4)
        except OSError as exc:
            raise LogFormatError(f"cannot read {str(path)!r}: {exc.strerror}") from None
        if magic not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise LogFormatError(f"{str(path)!r} is not a sparedof log: not a .npz (zip) archive")
        try:
            with np.load(path, allow_pickle=False) as archive:
                return _read_archive(cls, archive, path)
        except LogFormatError:
            raise
        except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error) as exc:
            if "pickle" in str(exc):  # numpy's wording would suggest allow_pickle=True
                raise _bad(path, "it holds Python objects, which sparedof never loads") from None
            kind = "zlib error" if isinstance(exc, zlib.error) else type(exc).__name__
            raise LogFormatError(
                f"{str(path)!r} is damaged: {kind}: {' '.join(str(exc).split())}"
            ) from None


def _bad(path: Path, reason: str) -> LogFormatError:
    return LogFormatError(f"{str(path)!r} is not a valid sparedof log: {reason}")


def _header(archive: Any, path: Path) -> dict[str, Any]:
    """meta.json of an archive, decoded and checked (format, version, field types)."""
    if "meta.json" not in archive.files:
        raise LogFormatError(f"{str(path)!r} is not a sparedof log (no meta.json)")
    raw = archive["meta.json"]
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise _bad(path, f"meta.json is a {raw.dtype} array of shape {raw.shape}, not bytes")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise _bad(path, f"meta.json is not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise _bad(
            path, f"meta.json is not valid JSON (truncated?): {exc.msg} at {exc.pos}"
        ) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise LogFormatError(f"{str(path)!r} is not a sparedof log")
    if header.get("version") != VERSION:
        raise LogFormatError(
            f"{str(path)!r} has log version {header.get('version')}, expected {VERSION}"
        )
    names = header.get("joint_names")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise _bad(path, "meta.json's joint_names is not a list of names")
    if not isinstance(header.get("detections"), list):
        raise _bad(path, "meta.json's detections is not a list")
    if not isinstance(header.get("meta"), dict):
        raise _bad(path, "meta.json's meta is not an object")
    return header


def _array(archive: Any, key: str, path: Path, shape: tuple[int | None, ...]) -> np.ndarray:
    """One numeric array of the archive, of ``shape`` (None: any length on that axis)."""
    if key not in archive.files:
        raise _bad(path, f"the array {key!r} is missing")
    a = archive[key]
    if a.dtype.kind not in "biuf":
        raise _bad(path, f"the array {key!r} holds {a.dtype}, not numbers")
    wrong = [s is not None and s != d for s, d in zip(shape, a.shape, strict=False)]
    if a.ndim != len(shape) or any(wrong):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise _bad(path, f"the array {key!r} has shape {a.shape}, expected {want}")
    return np.asarray(a)


def _detections(archive: Any, header: dict[str, Any], path: Path, n: int) -> list[Detection]:
    events = []
    for i, d in enumerate(header["detections"]):
        ok = (
            isinstance(d, dict)
            and isinstance(d.get("task"), str)
            and isinstance(d.get("step"), int)
            and isinstance(d.get("t"), (int, float))
            and d.get("kind") in ("detect", "release")
        )
        if not ok:
            raise _bad(path, f"detection event {i} in meta.json is malformed: {d!r:.80}")
        directions = _array(archive, f"detection/{i}", path, (n, None))
        events.append(Detection(d["task"], d["step"], float(d["t"]), d["kind"], directions))
    return events


def _read_archive(cls: type[Log], archive: Any, path: Path) -> Log:
    header = _header(archive, path)
    t = _array(archive, "t", path, (None,))
    k = t.shape[0]
    n = len(header["joint_names"]) or None  # a log may leave its joints unnamed
    q = _array(archive, "q", path, (k, n))
    n = q.shape[1]
    command = _array(archive, "command", path, (k, n))
    tasks: dict[str, dict[str, np.ndarray]] = {}
    for key in archive.files:
        if key.startswith("task/"):
            parts = key.split("/", 2)
            if len(parts) != 3 or not parts[1] or not parts[2]:
                raise _bad(path, f"array name {key!r} is not task/<name>/<quantity>")
            a = archive[key]
            if a.dtype.kind not in "biuf" or a.ndim < 1 or a.shape[0] != k:
                raise _bad(path, f"the array {key!r} has shape {a.shape}, expected ({k}, ...)")
            tasks.setdefault(parts[1], {})[parts[2]] = a
    return cls(
        t=t,
        q=q,
        command=command,
        tasks=tasks,
        detections=_detections(archive, header, path, n),
        joint_names=list(header["joint_names"]),
        meta=header["meta"],
    )


# the in-memory budget of a recorder's log, bytes; a larger log is spooled to disk
DEFAULT_MEMORY_BYTES = 256 << 20
CHUNK_ROWS = 4096
SPOOL_PREFIX = "sparedof-spool-"


def _size(nbytes: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.1f} {unit}"
    return f"{nbytes:.0f} B"


class _Column:
    """One recorded quantity: a chunk buffer of rows, then full chunks in memory or on disk."""

    def __init__(self, rest: tuple[int, ...], chunk_rows: int, leading: int) -> None:
        self.rest = rest
        self.buf = np.full((chunk_rows, *rest), np.nan)
        self.chunks: list[np.ndarray] = []
        self.leading = leading  # rows before it first appeared (NaN)
        self.file: Any = None
        self.path: Path | None = None

    @property
    def row_bytes(self) -> int:
        return int(self.buf[0].nbytes)

    def spool_to(self, path: Path) -> None:
        """From now on, full chunks go to the raw file ``path`` (what is held goes first)."""
        self.path = path
        self.file = path.open("wb")
        block = np.full((min(max(self.leading, 1), len(self.buf)), *self.rest), np.nan)
        left = self.leading
        while left > 0:
            self.file.write(block[: min(left, len(block))].tobytes())
            left -= len(block)
        for chunk in self.chunks:
            self.file.write(chunk.tobytes())
        self.chunks = []
        self.leading = 0

    def flush(self, rows: int) -> None:
        if self.file is not None:
            self.file.write(self.buf[:rows].tobytes())
        else:
            self.chunks.append(self.buf[:rows].copy())
        self.buf.fill(np.nan)

    def array(self, total: int) -> np.ndarray:
        if self.file is not None and self.path is not None:
            self.file.close()
            if total == 0:
                return np.zeros((0, *self.rest))
            return np.memmap(str(self.path), dtype=np.float64, mode="r", shape=(total, *self.rest))
        parts = [np.full((self.leading, *self.rest), np.nan), *self.chunks]
        return np.concatenate(parts) if parts else np.zeros((0, *self.rest))


class LogRecorder:
    """Collects a run step by step in bounded memory, then gives a :class:`Log`.

    Rows are kept in chunks of :data:`CHUNK_ROWS`. When the whole log (estimated at the
    first step from its size per row) would pass ``memory_bytes``, full chunks go to
    raw files in a spool folder instead, and :meth:`finish` maps them read-only
    (``np.memmap``), so the process holds about one chunk per quantity however long the
    run. ``every=k`` keeps one step in k (steps 0, k, 2k ...); ``Detection.step`` stays
    the control step.

    Args:
        n: number of joints.
        steps: number of steps the run will record (to size chunks and check the fit;
            more may be recorded).
        joint_names: the n joint names.
        meta: JSON-serialisable description of the run.
        every: keep every ``every``-th step, a positive integer (``log_every``).
        memory_bytes: in-memory budget of the log, bytes (default
            :data:`DEFAULT_MEMORY_BYTES`, 256 MB, read at construction).
        spool_dir: where a log beyond the budget is spooled (default: the system's
            temporary folder); a ``sparedof-spool-<pid>-*`` folder, removed by
            :meth:`finish`, and by a later recorder if its process was killed.

    Raises:
        ConfigurationError: ``every`` is not a positive integer; at the first step, the
            log would not fit in the budget nor in the spool folder's free space (the
            message says how much it needs and which ``log_every`` would fit).
    """

    def __init__(
        self,
        n: int,
        steps: int,
        joint_names: Sequence[str] = (),
        meta: Mapping[str, Any] | None = None,
        *,
        every: int = 1,
        memory_bytes: int | None = None,
        spool_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        from sparedof.checks import positive

        self._n = n
        self._every = positive("log_every", every, integer=True)
        self._expected = max(1, -(-max(1, int(steps)) // self._every))
        self._chunk = min(CHUNK_ROWS, max(64, self._expected))
        self._memory = int(DEFAULT_MEMORY_BYTES if memory_bytes is None else memory_bytes)
        self._spool_dir = spool_dir
        self._spool: Path | None = None
        self._calls = 0
        self._rows = 0  # rows kept
        self._in_buf = 0  # rows in the current chunk
        self._columns: dict[str, _Column] = {}
        self._t = self._column("t", np.zeros(()))
        self._q = self._column("q", np.zeros(n))
        self._cmd = self._column("command", np.zeros(n))
        self.detections: list[Detection] = []
        self.joint_names = list(joint_names)
        self.meta: dict[str, Any] = dict(meta or {})
        if self._every > 1:
            self.meta["log_every"] = self._every

    @property
    def next_kept(self) -> bool:
        """True if the next :meth:`record` call keeps its step (one in ``every``)."""
        return self._calls % self._every == 0

    @property
    def steps(self) -> int:
        """The steps recorded so far (kept or not)."""
        return self._calls

    @property
    def spooled(self) -> bool:
        """True when the log goes to disk (it would not fit the memory budget)."""
        return self._spool is not None

    def _column(self, key: str, value: np.ndarray) -> _Column:
        col = self._columns.get(key)
        if col is None:
            col = _Column(value.shape, self._chunk, self._rows - self._in_buf)
            if self._spool is not None:
                col.spool_to(self._spool / f"{len(self._columns)}.f8")
            self._columns[key] = col
        elif col.rest != value.shape:
            raise ShapeError(f"log quantity {key.removeprefix('task/')}", col.rest, value.shape)
        return col

    def record(
        self,
        t: float,
        q: np.ndarray,
        command: np.ndarray,
        tasks: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        """Append one step (kept if it is one of every ``every``). Task quantities must keep
        their shape from step to step."""
        call = self._calls
        self._calls += 1
        if call % self._every:
            return
        i = self._in_buf
        self._t.buf[i] = t
        self._q.buf[i] = q
        self._cmd.buf[i] = command
        for name, quantities in (tasks or {}).items():
            for key, value in quantities.items():
                value = np.asarray(value, dtype=float)
                self._column(f"task/{name}/{key}", value).buf[i] = value
        self._rows += 1
        self._in_buf += 1
        if self._rows == 1:
            self._check_fit()
        if self._in_buf == self._chunk:
            for col in self._columns.values():
                col.flush(self._in_buf)
            self._in_buf = 0

    def _check_fit(self) -> None:
        """At the first row: keep the log in memory, spool it, or refuse the run."""
        import shutil
        import tempfile

        row = sum(c.row_bytes for c in self._columns.values())
        need = row * self._expected
        if need <= self._memory:
            return
        base = Path(self._spool_dir) if self._spool_dir is not None else Path(tempfile.gettempdir())
        try:
            free = shutil.disk_usage(base).free
        except OSError:
            free = 0
        if need > 0.9 * free:
            fit = -(-need // max(1, int(0.9 * free))) * self._every
            raise ConfigurationError(
                f"this run's log would need {_size(need)} ({self._expected} steps x {row} B): "
                f"more than the {_size(self._memory)} memory budget and the {_size(free)} "
                f"free in {str(base)!r} to spool it; record one step in {fit} or more "
                f"(log_every={fit}) or shorten the run"
            )
        _remove_stale_spools(base)
        self._spool = Path(tempfile.mkdtemp(prefix=f"{SPOOL_PREFIX}{os.getpid()}-", dir=base))
        for i, col in enumerate(self._columns.values()):
            col.spool_to(self._spool / f"{i}.f8")

    def detection(self, event: Detection) -> None:
        """Record a detection event."""
        self.detections.append(event)

    def finish(self) -> Log:
        """The recorded steps as a :class:`Log`. A spooled log's arrays are read-only maps
        of files already unlinked (the disk space returns when the Log is dropped)."""
        for col in self._columns.values():
            col.flush(self._in_buf)
        self._in_buf = 0
        k = self._rows
        arrays = {key: col.array(k) for key, col in self._columns.items()}
        if self._spool is not None:
            import shutil

            shutil.rmtree(self._spool, ignore_errors=True)  # maps keep their data alive
        tasks: dict[str, dict[str, np.ndarray]] = {}
        for key, a in arrays.items():
            if key.startswith("task/"):
                _, name, quantity = key.split("/", 2)
                tasks.setdefault(name, {})[quantity] = a
        return Log(
            t=arrays["t"],
            q=arrays["q"],
            command=arrays["command"],
            tasks=tasks,
            detections=list(self.detections),
            joint_names=self.joint_names,
            meta=self.meta,
        )


def _remove_stale_spools(base: Path) -> None:
    """Remove the spool folders of recorders whose process is gone (killed mid-run)."""
    import shutil

    from sparedof.atomic import process_alive

    for folder in base.glob(f"{SPOOL_PREFIX}*"):
        pid = folder.name[len(SPOOL_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)
