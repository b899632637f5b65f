"""Intel RealSense sources through ``pyrealsense2``: recorded ``.bag`` (ROS1) / ``.db3`` (ROS2)
playback and a thin live-camera wrapper.

Playback is not real-time (every recorded frame is delivered), depth is aligned to the colour
stream with ``rs.align`` and scaled to metres with the depth sensor's ``depth_units``; the
intrinsics are those of the colour stream profile. ``pyrealsense2`` needs Debian's
``libusb-1.0-0`` even for playback.

:class:`LiveRealSense` is untested here (no camera on the build machines): it only configures a
pipeline with the same alignment and yields the same frames.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd.errors import HardwareError, InputFileError, MissingDependencyError
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame

#: playback waits this long for the next frame before deciding the file has ended [ms]
_WAIT_MS = 2000


def import_pyrealsense2() -> Any:
    """Import ``pyrealsense2`` or raise :class:`MissingDependencyError` saying how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            "pyrealsense2 is needed for RealSense recordings: pip install 'rehab-lfd[perception]' "
            f"(and apt-get install libusb-1.0-0) ({exc})"
        ) from None
    return rs


def intrinsics_from_profile(profile: Any) -> Intrinsics:
    """:class:`Intrinsics` of a ``rs.video_stream_profile``."""
    i = profile.as_video_stream_profile().get_intrinsics()
    return Intrinsics(width=i.width, height=i.height, fx=i.fx, fy=i.fy, cx=i.ppx, cy=i.ppy)


def _color_to_rgb(rs: Any, frame: Any, where: str) -> np.ndarray:
    fmt = frame.get_profile().format()
    img = np.asanyarray(frame.get_data())
    if fmt == rs.format.rgb8:
        return np.ascontiguousarray(img)
    if fmt == rs.format.bgr8:
        return np.ascontiguousarray(img[:, :, ::-1])
    if fmt == rs.format.rgba8:
        return np.ascontiguousarray(img[:, :, :3])
    if fmt == rs.format.bgra8:
        return np.ascontiguousarray(img[:, :, 2::-1])
    raise InputFileError(f"{where}: colour format {fmt} not supported (need rgb8/bgr8/rgba8/bgra8)")


class _PipelineReader:
    """Shared frame loop of playback and live sources."""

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
        self._align = rs.align(rs.stream.color)

    def _convert(self, frames: Any, index: int) -> RGBDFrame:
        rs = self._rs
        aligned = self._align.process(frames)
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

    def __enter__(self) -> "_PipelineReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        self.close()


class RealSenseReader(_PipelineReader):
    """Playback of a RealSense ``.bag`` or ``.db3`` recording (implements ``RecordingReader``).

    Parameters
    ----------
    path
        The recording; it must hold a depth and a colour stream.

    Raises
    ------
    InputFileError
        The file is missing, unreadable, truncated, or lacks a colour or depth stream.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        super().__init__(str(self.path))
        if not self.path.is_file():
            raise InputFileError(f"{self.path}: no such recording")
        rs = self._rs
        self._pipeline = rs.pipeline()
        config = rs.config()
        try:
            config.enable_device_from_file(str(self.path), repeat_playback=False)
            config.enable_stream(rs.stream.depth)
            config.enable_stream(rs.stream.color)
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            self._pipeline = None
            raise InputFileError(
                f"{self.path}: cannot open as a RealSense recording with colour and depth ({exc})"
            ) from None
        playback = profile.get_device().as_playback()
        playback.set_real_time(False)
        self._playback = playback
        self._setup_from_profile(profile)
        self.n_frames = self._count_frames(profile)

    def _count_frames(self, profile: Any) -> int | None:
        """Frame count from the recorded duration and colour fps (approximate: None if unknown)."""
        try:
            duration_s = self._playback.get_duration().total_seconds()
        except (AttributeError, RuntimeError):
            return None
        return max(1, int(round(duration_s * self.fps)) + 1) if duration_s > 0 else None

    def __iter__(self) -> Iterator[RGBDFrame]:
        if self._pipeline is None:
            raise InputFileError(f"{self.path}: reader is closed")
        index = 0
        last_number = -1
        while True:
            try:
                ok, frames = self._pipeline.try_wait_for_frames(_WAIT_MS)
            except RuntimeError as exc:
                raise InputFileError(f"{self.path}: frame {index}: playback failed ({exc})") from None
            if not ok:
                break
            number = frames.get_color_frame().get_frame_number() if frames.get_color_frame() else -1
            if number == last_number:
                continue
            last_number = number
            yield self._convert(frames, index)
            index += 1
        if index == 0:
            raise InputFileError(f"{self.path}: the recording holds no colour + depth frames")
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
            raise HardwareError(f"{self._where}: cannot start the RealSense camera ({exc})") from None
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
