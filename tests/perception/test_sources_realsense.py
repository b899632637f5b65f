"""RealSense .db3 playback: the synthetic .db3 reads back identical to the folder version."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rehablfd.errors import InputFileError
from rehablfd.perception.frames_io import RecordingReader
from rehablfd.perception.sources import RealSenseReader, open_recording

pytest.importorskip("pyrealsense2")
DEPTH_QUANTUM_M = 0.001


def test_db3_matches_the_folder_recording(
    synthetic_recording: Callable[..., Path], elbow_db3: Path
) -> None:
    folder = synthetic_recording("elbow_flexion", color_format="png")
    with open_recording(elbow_db3) as a, open_recording(folder) as b:
        assert isinstance(a, RealSenseReader) and isinstance(a, RecordingReader)
        assert a.intrinsics == b.intrinsics and a.fps == b.fps
        fa, fb = list(a), list(b)
    assert len(fa) == len(fb) == 20
    for x, y in zip(fa, fb):
        assert x.index == y.index and x.timestamp == pytest.approx(y.timestamp, abs=1e-6)
        np.testing.assert_array_equal(x.color, y.color)
        np.testing.assert_allclose(x.depth, y.depth, atol=DEPTH_QUANTUM_M / 10)


def test_truncated_and_garbage_files_are_refused(elbow_db3: Path, tmp_path: Path) -> None:
    data = elbow_db3.read_bytes()
    cut = tmp_path / "cut.db3"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(InputFileError, match="cut.db3"), open_recording(cut) as reader:
        list(reader)
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a rosbag" * 100)
    with pytest.raises(InputFileError, match="junk.bag"):
        open_recording(junk)


def test_end_of_file_without_an_index(elbow_db3: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The .bag path: no frame count in advance, the end is found from the playback status."""
    import rehablfd.perception.realsense_io as rio

    monkeypatch.setattr(rio, "_db3_frame_counts", lambda path: None)
    reader = RealSenseReader(elbow_db3)
    assert reader.n_frames is None
    frames = list(reader)
    assert len(frames) == 20 and reader.n_frames == 20 and reader.unpaired_color_frames == 0
    assert [f.index for f in frames] == list(range(20))


def test_db3_announces_its_frame_count(elbow_db3: Path) -> None:
    with open_recording(elbow_db3) as reader:
        assert reader.n_frames == 20


def test_live_camera_absent_is_a_clear_error() -> None:
    """No camera on the build machines: the live source says so at once."""
    import pyrealsense2 as rs

    from rehablfd.errors import HardwareError

    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense camera is connected")
    with pytest.raises(HardwareError, match="not connected"):
        open_recording("live")
    with pytest.raises(HardwareError, match="realsense://123: RealSense camera not connected"):
        open_recording("realsense://123")
