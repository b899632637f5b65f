"""rgbd-folder/1 reader and writer: round trip, and clear errors on bad folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rehablfd.errors import InputFileError
from rehablfd.perception.folder_format import write_rgbd_folder
from rehablfd.perception.frames_io import Intrinsics, RecordingReader, RGBDFrame
from rehablfd.perception.sources import FolderReader, open_recording

INTR = Intrinsics(width=32, height=24, fx=30.0, fy=30.0, cx=15.5, cy=11.5)
DEPTH_QUANTUM_M = 0.001


def _frames(n: int = 3) -> list[RGBDFrame]:
    rng = np.random.default_rng(0)
    return [
        RGBDFrame(
            index=i,
            timestamp=i / 10.0,
            color=rng.integers(0, 256, (24, 32, 3), dtype=np.uint8),
            depth=rng.uniform(0.3, 4.0, (24, 32)).astype(np.float32),
        )
        for i in range(n)
    ]


def _write(tmp_path: Path, n: int = 3) -> Path:
    return write_rgbd_folder(tmp_path / "rec", _frames(n), INTR, 10.0)


def test_round_trip_is_lossless_within_quantisation(tmp_path: Path) -> None:
    src = _frames()
    folder = write_rgbd_folder(tmp_path / "rec", src, INTR, 10.0)
    with open_recording(folder) as reader:
        assert isinstance(reader, RecordingReader)
        assert reader.intrinsics == INTR and reader.fps == 10.0 and reader.n_frames == 3
        back = list(reader)
    for a, b in zip(src, back):
        assert b.index == a.index and b.timestamp == pytest.approx(a.timestamp)
        np.testing.assert_array_equal(b.color, a.color)
        assert b.depth.dtype == np.float32
        np.testing.assert_allclose(b.depth, a.depth, atol=DEPTH_QUANTUM_M / 2 + 1e-6)


def test_missing_frames_are_named(tmp_path: Path) -> None:
    folder = _write(tmp_path, 5)
    (folder / "depth" / "000003.png").unlink()
    (folder / "color" / "000001.png").unlink()
    with pytest.raises(
        InputFileError, match=r"colour missing for frames 1; depth missing for frames 3"
    ):
        FolderReader(folder)


def test_wrong_format_and_unaligned_depth_are_refused(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps({**meta, "format": "rgbd-folder/9"}))
    with pytest.raises(InputFileError, match="rgbd-folder/9"):
        open_recording(folder)
    (folder / "meta.json").write_text(json.dumps({**meta, "depth_aligned_to_color": False}))
    with pytest.raises(InputFileError, match="not aligned"):
        open_recording(folder)
    (folder / "meta.json").write_text("{not json")
    with pytest.raises(InputFileError, match="not valid JSON"):
        open_recording(folder)


def test_folder_without_meta_and_unknown_paths(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="meta.json"):
        open_recording(tmp_path / "empty")
    with pytest.raises(InputFileError, match="no such file"):
        open_recording(tmp_path / "nothing.bag")
    (tmp_path / "x.mp4").write_bytes(b"")
    with pytest.raises(InputFileError, match="unknown recording type"):
        open_recording(tmp_path / "x.mp4")


def test_corrupt_and_wrong_images_name_the_frame(tmp_path: Path) -> None:
    import cv2

    folder = _write(tmp_path)
    (folder / "color" / "000002.png").write_bytes(b"\x89PNG truncated")
    with (
        open_recording(folder) as reader,
        pytest.raises(InputFileError, match="frame 2: colour image unreadable"),
    ):
        list(reader)
    folder2 = write_rgbd_folder(tmp_path / "rec2", _frames(), INTR, 10.0)
    cv2.imwrite(str(folder2 / "depth" / "000001.png"), np.zeros((24, 32), np.uint8))
    with (
        open_recording(folder2) as reader,
        pytest.raises(InputFileError, match="frame 1: depth must be a 16-bit"),
    ):
        list(reader)
    folder3 = write_rgbd_folder(tmp_path / "rec3", _frames(), INTR, 10.0)
    cv2.imwrite(str(folder3 / "depth" / "000000.png"), np.zeros((20, 32), np.uint16))
    with (
        open_recording(folder3) as reader,
        pytest.raises(InputFileError, match="frame 0: image is 32x20"),
    ):
        list(reader)


def test_jpeg_colour_is_read(tmp_path: Path) -> None:
    src = _frames(2)
    folder = write_rgbd_folder(tmp_path / "rec", src, INTR, 10.0, color_format="jpg")
    with open_recording(folder) as reader:
        back = list(reader)
    assert back[1].color.dtype == np.uint8 and back[1].color.shape == (24, 32, 3)


def test_timestamps_from_meta_and_random_access(tmp_path: Path) -> None:
    folder = _write(tmp_path, 3)
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps({**meta, "timestamps": [0.0, 0.12, 0.2]}))
    reader = FolderReader(folder)
    assert reader.read_frame(1).timestamp == pytest.approx(0.12)
    assert [f.timestamp for f in reader] == pytest.approx([0.0, 0.12, 0.2])
    (folder / "meta.json").write_text(json.dumps({**meta, "timestamps": [0.0, 0.3, 0.2]}))
    with pytest.raises(InputFileError, match="strictly increasing"):
        FolderReader(folder)


def test_writer_refuses_bad_input(tmp_path: Path) -> None:
    from rehablfd.errors import ParameterError

    write_rgbd_folder(tmp_path / "a", _frames(1), INTR, 10.0)
    with pytest.raises(ParameterError, match="not empty"):
        write_rgbd_folder(tmp_path / "a", _frames(1), INTR, 10.0)
    bad = [RGBDFrame(0, 0.0, np.zeros((10, 10, 3), np.uint8), np.zeros((24, 32), np.float32))]
    with pytest.raises(ParameterError, match="frame 0: colour must be uint8"):
        write_rgbd_folder(tmp_path / "b", bad, INTR, 10.0)


# --- truncated images and absurd meta.json values (issue 20: both were accepted) ----------------------


def test_jpeg_truncated_to_a_third_is_refused_naming_the_file(tmp_path: Path) -> None:
    """Before: OpenCV decoded the first third and filled the rest grey, libjpeg's warning on stderr."""
    folder = write_rgbd_folder(tmp_path / "rec", _frames(), INTR, 10.0, color_format="jpg")
    jpg = folder / "color" / "000001.jpg"
    data = jpg.read_bytes()
    jpg.write_bytes(data[: len(data) // 3])
    with pytest.raises(InputFileError, match=r"color/000001\.jpg: frame 1: colour image truncated"):
        FolderReader(folder)


def test_depth_png_without_iend_is_refused(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    png = folder / "depth" / "000000.png"
    png.write_bytes(png.read_bytes()[:-12])  # the IEND chunk gone
    with pytest.raises(InputFileError, match=r"depth/000000\.png: frame 0: depth image truncated"):
        FolderReader(folder)


def test_complete_images_with_trailing_padding_are_read(tmp_path: Path) -> None:
    """A writer's padding after the end marker is not truncation."""
    folder = write_rgbd_folder(tmp_path / "rec", _frames(), INTR, 10.0, color_format="jpg")
    jpg = folder / "color" / "000002.jpg"
    jpg.write_bytes(jpg.read_bytes() + b"\0" * 64)
    with FolderReader(folder) as reader:
        assert len(list(reader)) == 3


@given(cut=st.floats(0.0, 1.0, exclude_max=True), progressive=st.booleans())
@example(cut=6.103515625e-05, progressive=False)  # 2 of the 39 kB: cut inside the SOI marker
@settings(max_examples=40, deadline=None)
def test_every_cut_of_a_jpeg_is_truncated(
    tmp_path_factory: pytest.TempPathFactory, cut: float, progressive: bool
) -> None:
    import cv2

    from rehablfd.perception.folder_format import image_truncated

    img = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)])
    data = buf.tobytes()
    path = tmp_path_factory.mktemp("cut") / "x.jpg"
    path.write_bytes(data)
    assert ok and not image_truncated(path)
    path.write_bytes(data[: int(cut * len(data))])
    assert image_truncated(path)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            lambda m: m["intrinsics"].update(fx=1e9),
            r"intrinsics fx: 1000000000\.0 px is not a camera's focal length",
        ),
        (lambda m: m["intrinsics"].update(fy=0.5), r"intrinsics fy: 0\.5 px"),
        (
            lambda m: m["intrinsics"].update(fy=90.0),
            r"intrinsics fx/fy: pixel aspect 0\.333 is outside",
        ),
        (
            lambda m: m["intrinsics"].update(cx=-3.0),
            r"intrinsics cx: principal point -3\.0 px is outside the image",
        ),
        (lambda m: m["intrinsics"].update(cy=1e6), r"intrinsics cy"),
        (lambda m: m["intrinsics"].update(width=0), r"intrinsics: image size 0x24 is not positive"),
        (lambda m: m.update(fps=1e6), r"fps 1000000\.0 is not a camera's frame rate"),
        (lambda m: m.update(fps=0.0), r"fps 0\.0"),
        (lambda m: m.update(depth_scale_m=1.0), r"depth_scale_m 1\.0 is not a depth unit"),
        (lambda m: m.update(depth_scale_m=-0.001), r"depth_scale_m -0\.001"),
    ],
)
def test_absurd_meta_values_are_refused_naming_the_field(tmp_path: Path, edit, expected) -> None:
    """fx = 1e9 was accepted and reported downstream as 'the shoulders and the right hip do not span
    a plane'."""
    folder = _write(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    edit(meta)
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(InputFileError, match=r"meta\.json: " + expected):
        FolderReader(folder)
