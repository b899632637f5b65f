"""A live Intel RealSense D435 through ``rs.pipeline`` (thin; untested: no camera on the build
machines). Frames are converted by the same helpers as the playback reader; depth is aligned to
colour with ``rs.align`` (a live pipeline may drop frames when the consumer is slow, as a camera
would).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Self

import numpy as np

from rehablfd.errors import HardwareError, InputFileError
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.perception.realsense_io import (
    _already_aligned,
    _color_to_rgb,
    import_pyrealsense2,
    intrinsics_from_profile,
)

#: a live camera that sends nothing for this long has failed [ms]
_WAIT_MS = 2000


class _PipelineReader:
    """Pipeline set-up and frame conversion of a live camera."""

    intrinsics: Intrinsics
    fps: float
    n_frames: int | None

    def __init__(self, where: str) -> None:
        self._where = where
        self._rs = import_pyrealsense2()
        self._pipeline: Any = None
        self._align: Any = None
        self._depth_scale_m = 0.001
        self._t0_ms: float | None = None

    def _setup_from_profile(self, profile: Any) -> None:
        rs = self._rs
        color = profile.get_stream(rs.stream.color)
        self.intrinsics = intrinsics_from_profile(color)
        self.fps = float(color.fps())
        sensor = profile.get_device().first_depth_sensor()
        self._depth_scale_m = float(sensor.get_depth_scale())
        depth = profile.get_stream(rs.stream.depth)
        self._align = None if _already_aligned(depth, color) else rs.align(rs.stream.color)

    def _convert(self, frames: Any, index: int) -> RGBDFrame:
        rs = self._rs
        aligned = self._align.process(frames) if self._align is not None else frames
        color = aligned.get_color_frame()
        depth = aligned.get_depth_frame()
        if not color or not depth:
            raise InputFileError(f"{self._where}: frame {index}: colour or depth missing")
        rgb = _color_to_rgb(rs, color, self._where)
        z = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self._depth_scale_m)
        shape = (self.intrinsics.height, self.intrinsics.width)
        if rgb.shape[:2] != shape or z.shape != shape:
            raise InputFileError(
                f"{self._where}: frame {index}: image sizes {rgb.shape[:2]} / {z.shape} "
                f"differ from the colour stream's {shape}"
            )
        t_ms = float(color.get_timestamp())
        if self._t0_ms is None:
            self._t0_ms = t_ms
        return RGBDFrame(index=index, timestamp=(t_ms - self._t0_ms) / 1000.0, color=rgb, depth=z)

    def close(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
            self._pipeline = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        self.close()


class LiveRealSense(_PipelineReader):
    """A connected RealSense D435 (implements ``RecordingReader``; ``n_frames`` is None).

    Untested on the build machines (no camera). Streams colour RGB8 and depth Z16 at
    ``width`` x ``height`` and ``fps``, depth aligned to colour. Iterate and ``break`` to stop.

    Parameters
    ----------
    serial
        Serial number of the camera to use; None takes the first one.
    width, height
        Stream size [px].
    fps
        Frame rate [Hz].
    """

    def __init__(
        self, serial: str | None = None, width: int = 640, height: int = 480, fps: int = 30
    ) -> None:
        super().__init__(f"realsense://{serial or ''}")
        rs = self._rs
        self.n_frames = None
        serials = [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]
        if not serials or (serial and serial not in serials):
            found = ", ".join(serials) or "none"
            raise HardwareError(f"{self._where}: RealSense camera not connected (found: {found})")
        self._pipeline = rs.pipeline()
        config = rs.config()
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            self._pipeline = None
            raise HardwareError(
                f"{self._where}: cannot start the RealSense camera ({exc})"
            ) from None
        self._setup_from_profile(profile)

    def __iter__(self) -> Iterator[RGBDFrame]:
        index = 0
        while self._pipeline is not None:
            try:
                frames = self._pipeline.wait_for_frames(_WAIT_MS)
            except RuntimeError as exc:
                raise HardwareError(f"{self._where}: frame {index}: no frames ({exc})") from None
            yield self._convert(frames, index)
            index += 1
