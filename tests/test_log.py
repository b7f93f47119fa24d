"""Log: recording, atomic save, load round-trip, foreign files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sparedof.errors import ConfigurationError, LogFormatError, NameNotFound, ShapeError
from sparedof.log import Detection, Log, LogRecorder


def _recorded(steps: int = 30) -> Log:
    rec = LogRecorder(n=3, steps=4, joint_names=["a", "b", "c"], meta={"case": 2})
    for k in range(steps):  # more steps than reserved: the recorder must grow
        q = np.array([k, 2 * k, 3 * k], float)
        rec.record(0.01 * k, q, -q, {"servo": {"error": np.full(8, k), "sigma": np.ones(3)}})
    rec.detection(Detection("servo", 5, 0.05, "detect", np.eye(3)[:, :1]))
    return rec.finish()


def test_recorder_keeps_every_step() -> None:
    log = _recorded()
    assert len(log) == 30
    assert log.q[29].tolist() == [29, 58, 87]
    assert log.task("servo")["error"].shape == (30, 8)
    assert log.dt == pytest.approx(0.01)
    with pytest.raises(NameNotFound, match="servo"):
        log.task("nope")


def test_round_trip(tmp_path: Path) -> None:
    log = _recorded()
    path = log.save(tmp_path / "run.npz")
    back = Log.load(path)
    np.testing.assert_array_equal(back.q, log.q)
    np.testing.assert_array_equal(back.task("servo")["error"], log.task("servo")["error"])
    assert back.joint_names == ["a", "b", "c"]
    assert back.meta == {"case": 2}
    assert back.detections[0].step == 5
    np.testing.assert_array_equal(back.detections[0].directions, np.eye(3)[:, :1])
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]  # no temporary left behind


def test_failed_save_leaves_no_file(tmp_path: Path) -> None:
    log = _recorded()
    log.meta["bad"] = object()  # not JSON-serialisable: the save fails before any write
    with pytest.raises(ConfigurationError, match="object"):
        log.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def test_shape_change_is_an_error() -> None:
    rec = LogRecorder(n=1, steps=2)
    rec.record(0.0, np.zeros(1), np.zeros(1), {"t": {"e": np.zeros(2)}})
    with pytest.raises(ShapeError):
        rec.record(0.1, np.zeros(1), np.zeros(1), {"t": {"e": np.zeros(3)}})


def test_foreign_files_rejected(tmp_path: Path) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(LogFormatError):
        Log.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(2))
    with pytest.raises(LogFormatError, match=r"no meta\.json"):
        Log.load(other)
    with pytest.raises(LogFormatError, match="no such"):
        Log.load(tmp_path / "missing.npz")


def test_frame_indices_subsample() -> None:
    log = _recorded(100)  # 1 s at 100 Hz
    idx = log.frame_indices(fps=25)
    assert idx[0] == 0 and idx[-1] == 99
    assert len(idx) <= 27


def test_saved_file_has_the_usual_mode(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        path = _recorded().save(tmp_path / "run.npz")
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644


def _zip_member_offsets(path: Path) -> dict[str, tuple[int, int]]:
    """(start, size) of each member's compressed bytes in the archive."""
    import zipfile

    out = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            with path.open("rb") as fh:
                fh.seek(info.header_offset + 26)
                name_len, extra_len = np.frombuffer(fh.read(4), dtype="<u2")
            start = info.header_offset + 30 + int(name_len) + int(extra_len)
            out[info.filename] = (start, info.compress_size)
    return out


def _rewrite_member(src: Path, dst: Path, member: str, data: bytes | None) -> None:
    """Copy an archive, replacing (or with None dropping) one member, stored raw."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename != member:
                zout.writestr(info.filename, zin.read(info.filename))
            elif data is not None:
                zout.writestr(member, data)


def _npy(a: np.ndarray, allow_pickle: bool = False) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=allow_pickle)
    return buf.getvalue()


DAMAGES = [
    "flipped-array-bytes", "flipped-meta-bytes", "truncated-file", "truncated-meta",
    "non-utf8-meta", "missing-q", "missing-detection", "text-renamed", "pickled-array",
    "empty-file", "wrong-shape-command", "meta-not-object", "bad-detection-event",
]  # fmt: skip


@pytest.mark.parametrize("damage", DAMAGES)
def test_damaged_files_are_one_clear_error(tmp_path: Path, damage: str) -> None:
    good = _recorded().save(tmp_path / "good.npz")
    bad = tmp_path / "bad.npz"
    raw = good.read_bytes()
    offsets = _zip_member_offsets(good)
    assert Log.load(good).meta == {"case": 2}  # the good one loads
    text = '{"format": "sparedof-log", "version": 1, "joint_names": ["a", "b", "c"]'
    if damage.startswith("flipped"):
        member = "q.npy" if damage == "flipped-array-bytes" else "meta.json.npy"
        start, size = offsets[member]
        mid = start + size // 2
        bad.write_bytes(raw[:mid] + bytes([raw[mid] ^ 0xFF]) + raw[mid + 1 :])
    elif damage == "truncated-file":
        bad.write_bytes(raw[: len(raw) * 2 // 3])
    elif damage == "truncated-meta":
        blob = np.frombuffer(text.encode()[:-20], dtype=np.uint8)
        _rewrite_member(good, bad, "meta.json.npy", _npy(blob))
    elif damage == "non-utf8-meta":
        blob = np.frombuffer(b'{"format": "\xff\xfe"}', dtype=np.uint8)
        _rewrite_member(good, bad, "meta.json.npy", _npy(blob))
    elif damage == "missing-q":
        _rewrite_member(good, bad, "q.npy", None)
    elif damage == "missing-detection":
        _rewrite_member(good, bad, "detection/0.npy", None)
    elif damage == "text-renamed":
        bad.write_text("t,q\n0,1\n")
    elif damage == "pickled-array":
        _rewrite_member(good, bad, "t.npy", _npy(np.array([{"x": 1}], dtype=object), True))
    elif damage == "empty-file":
        bad.write_bytes(b"")
    elif damage == "wrong-shape-command":
        _rewrite_member(good, bad, "command.npy", _npy(np.zeros((3, 3))))
    elif damage in ("meta-not-object", "bad-detection-event"):
        full = json.loads(_meta_text(good))
        if damage == "meta-not-object":
            full["meta"] = [1, 2]
        else:
            full["detections"][0]["kind"] = "explode"
        blob = np.frombuffer(json.dumps(full).encode(), dtype=np.uint8)
        _rewrite_member(good, bad, "meta.json.npy", _npy(blob))
    with pytest.raises(LogFormatError) as err:
        Log.load(bad)
    message = str(err.value)
    assert "bad.npz" in message and "\n" not in message
    assert "pickle" not in message  # never suggests unpickling
    assert good.read_bytes() == raw  # the good file is untouched


def _meta_text(path: Path) -> str:
    with np.load(path) as archive:
        return archive["meta.json"].tobytes().decode()


def test_meta_that_is_not_json_is_a_typed_error(tmp_path: Path) -> None:
    log = _recorded()
    log.meta["when"] = 1 + 2j
    with pytest.raises(ConfigurationError, match="complex"):
        log.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def _record_steps(rec: LogRecorder, steps: int) -> None:
    for k in range(steps):
        q = np.array([k, 2 * k, 3 * k], float)
        extra = {"late": np.full(2, k)} if k >= 100 else {}  # a quantity that appears late
        rec.record(0.01 * k, q, -q, {"servo": {"error": np.full(8, k), **extra}})
        if k == 7:
            rec.detection(Detection("servo", k, 0.07, "detect", np.eye(3)[:, :1]))


def test_spooled_log_equals_the_in_memory_one(tmp_path: Path) -> None:
    steps = 10_000  # several chunks
    memory = LogRecorder(3, steps, ["a", "b", "c"])
    _record_steps(memory, steps)
    spool = LogRecorder(3, steps, ["a", "b", "c"], memory_bytes=50_000, spool_dir=tmp_path)
    _record_steps(spool, steps)
    assert spool.spooled and not memory.spooled
    assert len(list(tmp_path.iterdir())) == 1  # its spool folder, while recording
    a, b = memory.finish(), spool.finish()
    assert list(tmp_path.iterdir()) == []  # removed by finish (the maps keep the data)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.t, b.t)
    for key in ("error", "late"):
        np.testing.assert_array_equal(a.task("servo")[key], b.task("servo")[key])
    assert np.isnan(b.task("servo")["late"][:100]).all() and b.task("servo")["late"][100, 0] == 100
    back = Log.load(b.save(tmp_path / "run.npz"))  # the saved spooled log reads back
    np.testing.assert_array_equal(back.task("servo")["error"], a.task("servo")["error"])


def test_log_every_keeps_one_step_in_k() -> None:
    rec = LogRecorder(3, 1000, every=10)
    _record_steps(rec, 1000)
    log = rec.finish()
    assert len(log) == 100 and log.q[3, 0] == 30 and log.dt == pytest.approx(0.1)
    assert log.meta["log_every"] == 10 and log.detections[0].step == 7  # control step
    with pytest.raises(ConfigurationError, match="log_every"):
        LogRecorder(3, 10, every=0)


def test_a_log_that_cannot_fit_is_refused_at_the_first_step(tmp_path: Path) -> None:
    rec = LogRecorder(3, 10**15, spool_dir=tmp_path)
    with pytest.raises(ConfigurationError, match=r"log_every=\d+") as err:
        _record_steps(rec, 1)
    assert "TB" in str(err.value) or "PB" in str(err.value) or "GB" in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_bounded_memory_while_recording(tmp_path: Path) -> None:
    import tracemalloc

    steps = 12_000  # 12k rows of 712 B: 8.5 MB in memory, spooled with a 1 MB budget
    rec = LogRecorder(4, steps, memory_bytes=1 << 20, spool_dir=tmp_path)
    servo = {"x": np.zeros(8), "points_world": np.zeros((4, 3)), "P": np.zeros((4, 4)),
             "sigma": np.zeros(4), "J": np.zeros((8, 4)), "error": np.zeros(8)}  # fmt: skip
    row = {"servo": servo}
    tracemalloc.start()
    for k in range(steps):
        rec.record(k * 1e-3, np.zeros(4), np.zeros(4), row)
    log = rec.finish()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert rec.spooled and len(log) == steps
    assert peak < 4e6, peak  # about a chunk per quantity, not the 8.5 MB of the whole log


def test_stale_spool_of_a_killed_run_is_removed(tmp_path: Path) -> None:
    import subprocess
    import sys

    pid = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                             capture_output=True, text=True, check=True).stdout)  # fmt: skip
    stale = tmp_path / f"sparedof-spool-{pid}-abc"
    stale.mkdir()
    (stale / "0.f8").write_bytes(b"x" * 80)
    rec = LogRecorder(3, 10_000, memory_bytes=1000, spool_dir=tmp_path)
    _record_steps(rec, 1)
    assert not stale.exists() and rec.spooled
    rec.finish()


def test_simulation_keeps_one_step_in_log_every(tmp_path: Path) -> None:
    from sparedof.cli import main
    from sparedof.scenario import find_task_file

    argv = ["run", str(find_task_file("paper_4dof.py")), "--param", "case=2"]
    argv += ["--param", "duration=2", "--param", "dt=0.02", "--quiet", "--out", str(tmp_path)]
    assert main([*argv, "--log-every", "10"]) == 0
    log = Log.load(tmp_path / "case2.npz")
    assert len(log) == 10 and log.dt == pytest.approx(0.2)
    assert log.meta["log_every"] == 10 and log.meta["steps"] == 100
    assert np.isfinite(log.task("servo")["error"]).all()  # metrics on every kept step
