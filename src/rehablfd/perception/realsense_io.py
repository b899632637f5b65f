"""Intel RealSense recordings through ``pyrealsense2``: ``.bag`` (ROS1) / ``.db3`` (ROS2) playback
(the live camera is in :mod:`~rehablfd.perception.realsense_live`).

Playback is not real-time and loses no frame (sensor callbacks with back-pressure, see
:class:`RealSenseReader`); depth is aligned to the colour stream with the algorithm of ``rs.align``
(:mod:`~rehablfd.perception.depth_align`; skipped when the file's depth already has the colour
intrinsics and identity extrinsics, as the synthetic ``.db3`` files do) and scaled to metres with the depth sensor's ``depth_units``; the
intrinsics are those of the colour stream profile. ``pyrealsense2`` needs Debian's
``libusb-1.0-0`` even for playback.
"""

from __future__ import annotations

import queue
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Self

import numpy as np

from rehablfd.errors import InputFileError, MissingDependencyError
from rehablfd.perception.depth_align import align_depth_to_color
from rehablfd.perception.frame_pairing import FramePairer
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame

#: frames buffered between the playback thread and the reader
_QUEUE_FRAMES = 4
#: poll period of the reader, and how long a playback may send nothing before it counts as stalled [s]
_POLL_S = 0.02
_STALL_S = 20.0
#: after the playback reports "stopped", frames still in flight get this long to arrive [s]
_END_GRACE_S = 1.0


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
    if fmt == rs.format.yuyv:
        import cv2

        return cv2.cvtColor(
            np.ascontiguousarray(img).reshape(img.shape[0], -1, 2), cv2.COLOR_YUV2RGB_YUYV
        )
    raise InputFileError(f"{where}: colour format {fmt} not supported (need rgb8/bgr8/rgba8/bgra8)")


def _already_aligned(depth_profile: Any, color_profile: Any) -> bool:
    """True when depth has the colour stream's intrinsics and identity extrinsics (then rs.align
    would only add rounding and splatting holes, so it is skipped)."""
    if intrinsics_from_profile(depth_profile) != intrinsics_from_profile(color_profile):
        return False
    try:
        ext = depth_profile.get_extrinsics_to(color_profile)
    except RuntimeError:
        return False
    return bool(
        np.allclose(ext.rotation, np.eye(3).ravel(), atol=1e-9)
        and np.allclose(ext.translation, 0.0, atol=1e-9)
    )


class RealSenseReader:
    """Playback of a RealSense ``.bag`` or ``.db3`` recording (implements ``RecordingReader``).

    The file is played through its sensors, not through ``rs.pipeline``: the pipeline drops frames
    at the start and the end of a non-real-time playback (measured: 0 to 4 of 20), so each sensor
    callback hands its frame to a bounded queue and blocks while the queue is full — the playback
    waits for the reader and no frame is lost. Colour and depth frames are paired by timestamp.

    Parameters
    ----------
    path
        The recording; it must hold a depth (Z16) and a colour stream.

    Raises
    ------
    InputFileError
        The file is missing, unreadable, truncated, lacks a colour or depth stream, or uses a lens
        distortion this reader does not model.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._rs = rs = import_pyrealsense2()
        if not self.path.is_file():
            raise InputFileError(f"{self.path}: no such recording")
        try:
            self._device = rs.context().load_device(str(self.path))
            self._playback = self._device.as_playback()
            self._playback.set_real_time(False)
            self._sensors = self._pick_streams(self._device.query_sensors())
        except RuntimeError as exc:
            raise InputFileError(
                f"{self.path}: cannot open as a RealSense recording ({exc})"
            ) from None
        color_profile, depth_profile = self._profiles["color"], self._profiles["depth"]
        self.intrinsics: Intrinsics = intrinsics_from_profile(color_profile)
        self.fps: float = float(color_profile.fps())
        #: colour frames in a .db3 (from its index); None for a .bag until it has been read
        self.n_frames: int | None = None
        #: colour frames without a depth frame within half a frame period (known after reading)
        self.unpaired_color_frames = 0
        self._depth_intrinsics = intrinsics_from_profile(depth_profile)
        self._T_color_depth = _extrinsics(depth_profile, color_profile, str(self.path))
        self._aligned = _already_aligned(depth_profile, color_profile)
        if not self._aligned:
            _check_pinhole(depth_profile, "depth", str(self.path))
            _check_pinhole(color_profile, "colour", str(self.path))
        self._expected = _db3_frame_counts(self.path)
        self.n_frames = None if self._expected is None else self._expected["color"]
        self._started = False
        self._closed = False

    def _pick_streams(self, sensors: Any) -> list[Any]:
        rs = self._rs
        self._profiles: dict[str, Any] = {}
        self._depth_scale_m = 0.001
        chosen = []
        for sensor in sensors:
            for prof in sensor.get_stream_profiles():
                kind = prof.stream_type()
                if (
                    kind == rs.stream.depth
                    and "depth" not in self._profiles
                    and prof.format() == rs.format.z16
                ):
                    self._profiles["depth"] = prof
                    if sensor.supports(rs.option.depth_units):
                        self._depth_scale_m = float(sensor.get_option(rs.option.depth_units))
                    chosen.append((sensor, prof))
                elif kind == rs.stream.color and "color" not in self._profiles:
                    self._profiles["color"] = prof
                    chosen.append((sensor, prof))
        missing = {"color", "depth"} - set(self._profiles)
        if missing:
            raise InputFileError(
                f"{self.path}: the recording has no {' and no '.join(sorted(missing))} stream"
            )
        return chosen

    def _start(self) -> queue.Queue[Any]:
        frames: queue.Queue[Any] = queue.Queue(maxsize=_QUEUE_FRAMES)

        def on_frame(frame: Any) -> None:
            frame.keep()
            while not self._closed:
                try:
                    frames.put(frame, timeout=0.1)  # blocks the playback thread: back-pressure
                    return
                except queue.Full:
                    continue

        # playback begins with the first started sensor: pause it until every sensor listens,
        # or the other sensors' first frames are lost
        self._playback.pause()
        for sensor, prof in self._sensors:
            sensor.open(prof)
            sensor.start(on_frame)
        self._started = True
        self._playback.resume()
        return frames

    def _frames(self, frames: queue.Queue[Any]) -> Iterator[tuple[str, Any, float]]:
        """Frames in playback order until the file is done.

        Done means: all colour frames (and as many depth frames) arrived (``.db3``: counted in
        the file's index), or the playback has stopped and nothing arrived for ``_END_GRACE_S``.
        librealsense stops the sensors as soon as it reads the file's last message, which can drop
        the last frame or two still being dispatched; the synthetic writer appends sacrificial
        depth-only frames for that reason, a real recording may lose its last frame.
        """
        rs = self._rs
        idle_s = 0.0
        counts = {"color": 0, "depth": 0}
        while True:
            if (
                self._expected is not None
                and counts["color"] >= self._expected["color"]
                and counts["depth"] >= min(self._expected["depth"], self._expected["color"])
            ):
                return
            try:
                f = frames.get(timeout=_POLL_S)
            except queue.Empty:
                idle_s += _POLL_S
                stopped = self._playback.current_status() == rs.playback_status.stopped
                if stopped and idle_s >= _END_GRACE_S:
                    return
                if idle_s > _STALL_S:
                    raise InputFileError(
                        f"{self.path}: playback stalled (no frame for {_STALL_S:.0f} s)"
                    ) from None
                continue
            idle_s = 0.0
            kind = "depth" if f.get_profile().stream_type() == rs.stream.depth else "color"
            counts[kind] += 1
            yield kind, f, float(f.get_timestamp())

    def __iter__(self) -> Iterator[RGBDFrame]:
        if self._closed or self._started:
            raise InputFileError(f"{self.path}: a recording reader iterates once")
        index = 0
        t0: float | None = None
        pairer = FramePairer(tolerance=0.5 / self.fps)
        try:
            for kind, f, t_ms in self._frames(self._start()):
                if kind == "depth":
                    pairer.add_depth(t_ms / 1000.0, np.asanyarray(f.get_data()).copy())
                else:
                    pairer.add_color(t_ms / 1000.0, self._rgb(f, index + len(pairer.colors)))
                for t_s, rgb, z16 in pairer.pairs():
                    t0 = t_s if t0 is None else t0
                    yield RGBDFrame(
                        index=index, timestamp=t_s - t0, color=rgb, depth=self._depth(z16, index)
                    )
                    index += 1
            for t_s, rgb, z16 in pairer.pairs(final=True):
                t0 = t_s if t0 is None else t0
                yield RGBDFrame(
                    index=index, timestamp=t_s - t0, color=rgb, depth=self._depth(z16, index)
                )
                index += 1
        except RuntimeError as exc:
            raise InputFileError(f"{self.path}: frame {index}: playback failed ({exc})") from None
        finally:
            self.close()
        if index == 0:
            raise InputFileError(f"{self.path}: the recording holds no colour + depth frame pairs")
        self.n_frames = index
        self.unpaired_color_frames = pairer.dropped

    def _rgb(self, frame: Any, index: int) -> np.ndarray:
        rgb = _color_to_rgb(self._rs, frame, f"{self.path}: frame {index}")
        if rgb.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            raise InputFileError(
                f"{self.path}: frame {index}: colour is {rgb.shape[1]}x{rgb.shape[0]}, "
                f"the stream says {self.intrinsics.width}x{self.intrinsics.height}"
            )
        return rgb

    def _depth(self, z16: np.ndarray, index: int) -> np.ndarray:
        z = z16.astype(np.float32) * np.float32(self._depth_scale_m)
        if self._aligned:
            return z
        return align_depth_to_color(z, self._depth_intrinsics, self.intrinsics, self._T_color_depth)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._started:
            for sensor, _ in self._sensors:
                for stop in (sensor.stop, sensor.close):
                    try:
                        stop()
                    except RuntimeError:
                        pass

    def __enter__(self) -> Self:
        return self

    def __del__(
        self,
    ) -> None:  # pragma: no cover - stop the playback threads of an abandoned reader
        if getattr(self, "_started", False):
            self.close()

    def __exit__(self, *exc: object) -> None:
        self.close()


def _db3_frame_counts(path: Path) -> dict[str, int] | None:
    """Colour and depth image messages in a ROS2 ``.db3`` (an SQLite file); None if not countable."""
    if path.suffix.lower() != ".db3":
        return None
    import sqlite3

    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            rows = db.execute(
                "SELECT t.name, COUNT(m.id) FROM topics t JOIN messages m ON m.topic_id = t.id "
                "WHERE t.name LIKE '%/image/data%' GROUP BY t.name"
            ).fetchall()
    except sqlite3.Error:
        return None
    counts = {"color": 0, "depth": 0}
    for name, n in rows:
        if "/Color_" in name:
            counts["color"] += int(n)
        elif "/Depth_" in name:
            counts["depth"] += int(n)
    return counts if counts["color"] > 0 and counts["depth"] > 0 else None


def _extrinsics(depth_profile: Any, color_profile: Any, where: str) -> np.ndarray:
    """``T_color_depth`` (4, 4) [m] from the stream extrinsics (rotation stored column-major)."""
    try:
        ext = depth_profile.get_extrinsics_to(color_profile)
    except RuntimeError:
        raise InputFileError(f"{where}: the recording has no depth-to-colour extrinsics") from None
    t = np.eye(4)
    t[:3, :3] = np.asarray(ext.rotation, dtype=float).reshape(3, 3).T
    t[:3, 3] = ext.translation
    return t


def _check_pinhole(profile: Any, what: str, where: str) -> None:
    """Refuse a stream whose distortion changes its projection (only pinhole is modelled)."""
    i = profile.as_video_stream_profile().get_intrinsics()
    name = str(i.model).split(".")[-1]
    harmless = (
        name in ("none", "inverse_brown_conrady")
        if what == "colour"
        else name in ("none", "brown_conrady")
    )
    if not harmless and np.any(np.abs(np.asarray(i.coeffs, dtype=float)) > 1e-9):
        raise InputFileError(
            f"{where}: {what} stream distortion {name} with coefficients {list(i.coeffs)} "
            "is not supported for depth alignment"
        )
