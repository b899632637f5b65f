"""The one reader interface every RGB-D source implements (RealSense bag/db3, live D435, rgbd-folder/1,
the synthetic renderer). Downstream perception code sees only these types.

Camera frame: OpenCV optical convention (x right, y down, z forward), docs/conventions.md.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour stream (depth is aligned to it) [px]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def backproject(self, u: float, v: float, depth_m: float) -> NDArray[np.float64]:
        """3D point [m] in the camera frame of pixel (u, v) [px] at depth ``depth_m`` along z."""
        return np.array(
            [(u - self.cx) / self.fx * depth_m, (v - self.cy) / self.fy * depth_m, depth_m]
        )

    def project(self, p_camera: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixel (u, v) [px] of a camera-frame point [m] (z > 0)."""
        return np.array(
            [self.fx * p_camera[0] / p_camera[2] + self.cx, self.fy * p_camera[1] / p_camera[2] + self.cy]
        )


@dataclass(frozen=True)
class RGBDFrame:
    """One colour + aligned depth frame.

    Attributes:
        index: frame number in the recording, from 0.
        timestamp: time of the frame [s] from the start of the recording.
        color: (H, W, 3) uint8, **RGB** order.
        depth: (H, W) float32 depth along the optical axis [m], aligned to ``color``; 0 = no data.
    """

    index: int
    timestamp: float
    color: NDArray[np.uint8]
    depth: NDArray[np.float32]


@runtime_checkable
class RecordingReader(Protocol):
    """A source of aligned RGB-D frames. Use as a context manager; iterate once."""

    intrinsics: Intrinsics
    fps: float
    #: number of frames when known in advance (files), else None (live camera)
    n_frames: int | None

    def __iter__(self) -> Iterator[RGBDFrame]: ...

    def close(self) -> None: ...

    def __enter__(self) -> RecordingReader: ...

    def __exit__(self, *exc: object) -> None: ...
