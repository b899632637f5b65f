"""Write RGB-D frames as an Intel RealSense ROS2 ``.db3`` recording through ``rs.software_device``.

A software device with a depth sensor (Z16, ``depth_units`` 1 mm) and a colour sensor (RGB8) —
by default of the same intrinsics and identity extrinsics — is recorded by ``rs.recorder``; each frame's
timestamp is ``index / fps`` [ms in the file], its frame number ``index``. The file plays back
with :class:`~rehablfd.perception.realsense_io.RealSenseReader` (or the RealSense Viewer).

Note: the recorder stamps the file's own clock by arrival time, so the recorded *duration* of a
synthetic file is short; the per-frame timestamps carry the real timing. The file ends with
:data:`TAIL_DEPTH_FRAMES` depth-only frames (see there); readers pair colour with depth and ignore
them.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd.errors import ParameterError
from rehablfd.perception.folder_format import depth_to_uint16
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.perception.realsense_io import import_pyrealsense2

DEPTH_UNITS_M = 0.001
#: depth-only frames written after the last colour + depth pair: librealsense's playback stops
#: its sensors as soon as it reads the file's last message, which can drop the last one or two
#: frames still being dispatched (measured: the last colour frame in 15 % of reads)
TAIL_DEPTH_FRAMES = 3
#: pause between pushed frames so the recorder stores them in push order [s]
_PUSH_GAP_S = 0.003


def _stream(rs: Any, kind: Any, fmt: Any, bpp: int, uid: int, intr: Intrinsics, fps: float) -> Any:
    ri = rs.intrinsics()
    ri.width, ri.height = intr.width, intr.height
    ri.fx, ri.fy, ri.ppx, ri.ppy = intr.fx, intr.fy, intr.cx, intr.cy
    ri.model = rs.distortion.none
    ri.coeffs = [0.0] * 5
    vs = rs.video_stream()
    vs.type, vs.index, vs.uid = kind, 0, uid
    vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = intr.width, intr.height, round(fps), bpp, fmt
    vs.intrinsics = ri
    return vs


def _frame(
    rs: Any, pixels: np.ndarray, bpp: int, width: int, t_ms: float, number: int, profile: Any
) -> Any:
    f = rs.software_video_frame()
    f.pixels = np.ascontiguousarray(pixels)
    f.stride, f.bpp = width * bpp, bpp
    f.timestamp, f.domain, f.frame_number = t_ms, rs.timestamp_domain.hardware_clock, number
    f.profile = profile.as_video_stream_profile()
    return f


def write_db3(
    path: str | Path,
    frames: Iterable[RGBDFrame],
    intrinsics: Intrinsics,
    fps: float,
    *,
    depth_intrinsics: Intrinsics | None = None,
    T_color_depth: np.ndarray | None = None,
) -> Path:
    """Record ``frames`` (RGB uint8 colour, depth [m]) to the ``.db3`` file ``path``.

    Depth is quantised to 1 mm (0 = no data). The file must not exist yet. By default depth is
    aligned to colour (same ``intrinsics``, identity extrinsics). To record an unaligned depth
    stream, as a real D435 does, give the depth camera's ``depth_intrinsics`` (the frames' depth
    images must then have its size) and ``T_color_depth`` (4, 4) [m].
    """
    rs = import_pyrealsense2()
    out = Path(path)
    if out.suffix.lower() != ".db3":
        raise ParameterError(f"{out}: a RealSense ROS2 recording must end in .db3")
    if out.exists():
        raise ParameterError(f"{out}: exists already")
    out.parent.mkdir(parents=True, exist_ok=True)
    dev = rs.software_device()
    depth_sensor, color_sensor = dev.add_sensor("Depth"), dev.add_sensor("Color")
    d_intr = depth_intrinsics or intrinsics
    dp = depth_sensor.add_video_stream(
        _stream(rs, rs.stream.depth, rs.format.z16, 2, 0, d_intr, fps)
    )
    cp = color_sensor.add_video_stream(
        _stream(rs, rs.stream.color, rs.format.rgb8, 3, 1, intrinsics, fps)
    )
    depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS_M)
    t_cd = np.eye(4) if T_color_depth is None else np.asarray(T_color_depth, dtype=float)
    ext = rs.extrinsics()
    # librealsense stores the rotation column-major
    ext.rotation, ext.translation = t_cd[:3, :3].T.ravel().tolist(), t_cd[:3, 3].tolist()
    dp.register_extrinsics_to(cp, ext)
    recorder = rs.recorder(str(out), dev)
    depth_sensor.open(dp)
    color_sensor.open(cp)
    depth_sensor.start(lambda f: None)
    color_sensor.start(lambda f: None)
    shape = (intrinsics.height, intrinsics.width)
    d_shape = (d_intr.height, d_intr.width)
    n = 0
    try:
        for frame in frames:
            if frame.color.shape != shape + (3,) or frame.depth.shape != d_shape:
                raise ParameterError(
                    f"frame {frame.index}: colour must be {shape}, depth {d_shape}; "
                    f"got {frame.color.shape}, {frame.depth.shape}"
                )
            t_ms = 1000.0 * frame.index / fps
            z16 = depth_to_uint16(frame.depth, DEPTH_UNITS_M)
            depth_sensor.on_video_frame(_frame(rs, z16, 2, d_intr.width, t_ms, frame.index, dp))
            time.sleep(_PUSH_GAP_S)
            color_sensor.on_video_frame(
                _frame(rs, frame.color, 3, intrinsics.width, t_ms, frame.index, cp)
            )
            time.sleep(_PUSH_GAP_S)
            n += 1
        for k in range(1, TAIL_DEPTH_FRAMES + 1):  # sacrificial depth frames after the last pair
            t_ms = 1000.0 * (n - 1 + k) / fps
            depth_sensor.on_video_frame(_frame(rs, z16, 2, d_intr.width, t_ms, n - 1 + k, dp))
            time.sleep(_PUSH_GAP_S)
    finally:
        for s in (depth_sensor, color_sensor):
            s.stop()
            s.close()
        del recorder  # the file is finalised when the recorder goes
    if n == 0:
        out.unlink(missing_ok=True)
        raise ParameterError("no frames to write")
    return out
