"""Log: recording, atomic save, load round-trip, foreign files."""

from __future__ import annotations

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
