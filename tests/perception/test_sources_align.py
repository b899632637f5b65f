"""Depth-to-colour alignment and colour/depth pairing of RealSense playback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.perception.depth_align import align_depth_to_color
from rehablfd.perception.frame_pairing import FramePairer
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame

COLOR = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)
DEPTH = Intrinsics(80, 60, 70.0, 70.0, 40.2, 29.7)


def _scene_depth(step: float = 0.0) -> np.ndarray:
    d = np.full((60, 80), 2.0, np.float32)
    d[20:40, 30:50] = 1.2 + step
    d[0:5, :] = 0.0
    return d


def test_identity_alignment_is_the_identity() -> None:
    d = _scene_depth()
    out = align_depth_to_color(d, DEPTH, DEPTH, np.eye(4))
    np.testing.assert_array_equal(out, d)


def test_translation_shifts_by_the_disparity() -> None:
    d = np.full((60, 80), 2.0, np.float32)
    t = np.eye(4)
    t[0, 3] = 0.02  # the depth camera sits 2 cm along the colour camera's +x
    out = align_depth_to_color(d, DEPTH, DEPTH, t)
    shift_px = DEPTH.fx * 0.02 / 2.0  # 0.7 px
    assert np.all(out[:, 2:-2] == pytest.approx(2.0))
    cols = np.nonzero(out[30] > 0)[0]
    assert cols.min() == int(np.floor(-0.5 + shift_px + 0.5))


def test_matches_librealsense_align(tmp_path: Path) -> None:
    """Same pixels filled and same depths as rs.align on an unaligned .db3 (pure translation)."""
    rs = pytest.importorskip("pyrealsense2")
    from rehablfd.perception.sources import open_recording
    from rehablfd.sim.cameras.recording.db3_writer import write_db3

    t = np.eye(4)
    t[:3, 3] = [-0.015, 0.002, 0.0]
    rng = np.random.default_rng(0)
    frames = [
        RGBDFrame(
            i, i / 10, rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), _scene_depth(0.05 * i)
        )
        for i in range(12)
    ]
    path = write_db3(
        tmp_path / "unaligned.db3", frames, COLOR, 10.0, depth_intrinsics=DEPTH, T_color_depth=t
    )
    with open_recording(path) as reader:
        ours = {f.index: f for f in reader}
    assert len(ours) == 12
    for i, f in ours.items():
        np.testing.assert_array_equal(f.color, frames[i].color)
    pipe = rs.pipeline()
    cfg = rs.config()
    cfg.enable_device_from_file(str(path), repeat_playback=False)
    profile = pipe.start(cfg)
    profile.get_device().as_playback().set_real_time(False)
    align = rs.align(rs.stream.color)
    compared = 0
    try:
        while True:
            ok, fs = pipe.try_wait_for_frames(1000)
            if not ok:
                break
            n = fs.get_color_frame().get_frame_number()
            theirs = (
                np.asanyarray(align.process(fs).get_depth_frame().get_data()).astype(np.float64)
                * 0.001
            )
            mine = ours[n].depth
            np.testing.assert_array_equal(theirs > 0, mine > 0)
            np.testing.assert_allclose(mine, theirs, atol=1e-6)
            compared += 1
    finally:
        pipe.stop()
    assert compared >= 3  # the pipeline itself drops some frames at the start and the end


def test_pairer_handles_any_interleaving() -> None:
    p = FramePairer(tolerance=0.05)
    for k in range(5):
        p.add_depth(0.1 * k, f"d{k}")
    assert list(p.pairs()) == []
    for k in range(5):
        p.add_color(0.1 * k + 0.01, f"c{k}")
    got = list(p.pairs()) + list(p.pairs(final=True))
    assert [(c, d) for _, c, d in got] == [(f"c{k}", f"d{k}") for k in range(5)]


def test_pairer_drops_colour_without_depth() -> None:
    p = FramePairer(tolerance=0.05)
    p.add_color(0.0, "c0")
    p.add_depth(0.0, "d0")
    p.add_color(0.1, "c1")  # its depth frame was never recorded
    p.add_color(0.2, "c2")
    p.add_depth(0.2, "d2")
    got = [(c, d) for _, c, d in list(p.pairs()) + list(p.pairs(final=True))]
    assert got == [("c0", "d0"), ("c2", "d2")] and p.dropped == 1


@settings(max_examples=25, deadline=None)
@given(tx=st.floats(-0.05, 0.05), ty=st.floats(-0.02, 0.02), z=st.floats(0.8, 4.0))
def test_a_plane_stays_a_plane(tx: float, ty: float, z: float) -> None:
    """A fronto-parallel plane seen through a translated depth camera keeps its depth; the band
    it leaves empty at the border is no wider than the disparity."""
    t = np.eye(4)
    t[:3, 3] = [tx, ty, 0.0]
    out = align_depth_to_color(np.full((60, 80), z, np.float32), DEPTH, DEPTH, t)
    valid = out > 0
    np.testing.assert_allclose(out[valid], z, atol=1e-6)
    band_x = int(np.ceil(abs(DEPTH.fx * tx / z))) + 1
    band_y = int(np.ceil(abs(DEPTH.fy * ty / z))) + 1
    assert valid[band_y : 60 - band_y, band_x : 80 - band_x].all()
