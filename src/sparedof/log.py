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

Saving is atomic: the archive is written to a temporary file in the target's
folder, flushed to disk, then renamed over the final name, so a crash mid-save
never leaves a half-written file under that name.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sparedof.errors import LogFormatError, NameNotFound, ShapeError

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
        blob = json.dumps(header, default=_json_default).encode()
        arrays["meta.json"] = np.frombuffer(blob, dtype=np.uint8)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
                fh.flush()
                os.fsync(fh.fileno())
            # mkstemp creates the file 0600; give the run file the usual mode (umask applies)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Log:
        """Read a log written by :meth:`save`. Raises ``LogFormatError`` on a foreign file."""
        path = Path(path)
        if not path.is_file():
            raise LogFormatError(f"no such run file: {str(path)!r}")
        try:
            archive = np.load(path, allow_pickle=False)
        except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError ...
            raise LogFormatError(f"{str(path)!r} is not a sparedof log: {exc}") from exc
        with archive:
            if "meta.json" not in archive.files:
                raise LogFormatError(f"{str(path)!r} is not a sparedof log (no meta.json)")
            header = json.loads(archive["meta.json"].tobytes().decode())
            if header.get("format") != FORMAT:
                raise LogFormatError(f"{str(path)!r} is not a sparedof log")
            if header.get("version") != VERSION:
                raise LogFormatError(
                    f"{str(path)!r} has log version {header.get('version')}, expected {VERSION}"
                )
            tasks: dict[str, dict[str, np.ndarray]] = {}
            for key in archive.files:
                if key.startswith("task/"):
                    _, name, quantity = key.split("/", 2)
                    tasks.setdefault(name, {})[quantity] = archive[key]
            detections = [
                Detection(
                    task=d["task"],
                    step=int(d["step"]),
                    t=float(d["t"]),
                    kind=d["kind"],
                    directions=archive[f"detection/{i}"],
                )
                for i, d in enumerate(header["detections"])
            ]
            return cls(
                t=archive["t"],
                q=archive["q"],
                command=archive["command"],
                tasks=tasks,
                detections=detections,
                joint_names=list(header["joint_names"]),
                meta=header["meta"],
            )


class LogRecorder:
    """Collects a run step by step into preallocated arrays, then gives a :class:`Log`.

    Args:
        n: number of joints.
        steps: number of steps to reserve (grows if exceeded).
        joint_names: the n joint names.
        meta: JSON-serialisable description of the run.
    """

    def __init__(
        self,
        n: int,
        steps: int,
        joint_names: Sequence[str] = (),
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        self._n = n
        self._cap = max(1, steps)
        self._k = 0
        self._t = np.zeros(self._cap)
        self._q = np.zeros((self._cap, n))
        self._cmd = np.zeros((self._cap, n))
        self._tasks: dict[str, dict[str, np.ndarray]] = {}
        self.detections: list[Detection] = []
        self.joint_names = list(joint_names)
        self.meta: dict[str, Any] = dict(meta or {})

    def _grow(self) -> None:
        self._cap *= 2
        self._t = np.resize(self._t, self._cap)
        self._q = np.resize(self._q, (self._cap, self._n))
        self._cmd = np.resize(self._cmd, (self._cap, self._n))
        for quantities in self._tasks.values():
            for key, arr in quantities.items():
                quantities[key] = np.resize(arr, (self._cap, *arr.shape[1:]))

    def record(
        self,
        t: float,
        q: np.ndarray,
        command: np.ndarray,
        tasks: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        """Append one step. Task quantities must keep their shape from step to step."""
        if self._k >= self._cap:
            self._grow()
        k = self._k
        self._t[k] = t
        self._q[k] = q
        self._cmd[k] = command
        for name, quantities in (tasks or {}).items():
            store = self._tasks.setdefault(name, {})
            for key, value in quantities.items():
                value = np.asarray(value, dtype=float)
                arr = store.get(key)
                if arr is None:
                    arr = np.full((self._cap, *value.shape), np.nan)
                    store[key] = arr
                elif arr.shape[1:] != value.shape:
                    raise ShapeError(f"log quantity {name}/{key}", arr.shape[1:], value.shape)
                arr[k] = value
        self._k += 1

    def detection(self, event: Detection) -> None:
        """Record a detection event."""
        self.detections.append(event)

    def finish(self) -> Log:
        """The recorded steps as a :class:`Log` (arrays trimmed to the steps recorded)."""
        k = self._k
        return Log(
            t=self._t[:k].copy(),
            q=self._q[:k].copy(),
            command=self._cmd[:k].copy(),
            tasks={
                n: {key: a[:k].copy() for key, a in qs.items()} for n, qs in self._tasks.items()
            },
            detections=list(self.detections),
            joint_names=self.joint_names,
            meta=self.meta,
        )


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot store {type(obj).__name__} in a log's meta")
