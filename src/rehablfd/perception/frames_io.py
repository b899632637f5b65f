"""The one reader interface every RGB-D source implements (RealSense bag/db3, live D435, rgbd-folder/1,
the synthetic renderer). Downstream perception code sees only these types.

Camera frame: OpenCV optical convention (x right, y down, z forward), docs/conventions.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol, Self, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError

#: a camera's field of view [deg] lies in this range along each image axis; outside it the focal
#: length is not a camera's (a typo, the wrong unit): fx = width / (2 tan(fov / 2))
FOV_RANGE_DEG = (10.0, 170.0)
#: the pixel aspect fx / fy of a camera lies in this range (square pixels: 1)
PIXEL_ASPECT_RANGE = (0.5, 2.0)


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
            [
                self.fx * p_camera[0] / p_camera[2] + self.cx,
                self.fy * p_camera[1] / p_camera[2] + self.cy,
            ]
        )


def check_intrinsics(intr: Intrinsics) -> None:
    """Refuse intrinsics that no camera has, naming the field: a size that is not positive, a
    focal length outside :data:`FOV_RANGE_DEG` of field of view for its axis (``fx`` with the
    width, ``fy`` with the height), a pixel aspect ``fx / fy`` outside :data:`PIXEL_ASPECT_RANGE`,
    a principal point outside the image.

    Raises:
        ParameterError: the field, its value and the range it must be in.
    """
    if not (
        isinstance(intr.width, int)
        and isinstance(intr.height, int)
        and intr.width > 0
        and intr.height > 0
    ):
        raise ParameterError(f"intrinsics: image size {intr.width}x{intr.height} is not positive")
    lo, hi = FOV_RANGE_DEG
    for name, focal, size in (("fx", intr.fx, intr.width), ("fy", intr.fy, intr.height)):
        f_min, f_max = (
            size / (2.0 * math.tan(math.radians(hi / 2))),
            size / (2.0 * math.tan(math.radians(lo / 2))),
        )
        if not (math.isfinite(focal) and f_min <= focal <= f_max):
            raise ParameterError(
                f"intrinsics {name}: {focal!r} px is not a camera's focal length for a {size} px image "
                f"(expected {f_min:.3g}..{f_max:.3g} px, a field of view of {lo:g}..{hi:g} deg)"
            )
    aspect = intr.fx / intr.fy
    if not PIXEL_ASPECT_RANGE[0] <= aspect <= PIXEL_ASPECT_RANGE[1]:
        raise ParameterError(
            f"intrinsics fx/fy: pixel aspect {aspect:.3g} is outside "
            f"{PIXEL_ASPECT_RANGE[0]:g}..{PIXEL_ASPECT_RANGE[1]:g} (fx {intr.fx:g}, fy {intr.fy:g})"
        )
    for name, centre, size in (("cx", intr.cx, intr.width), ("cy", intr.cy, intr.height)):
        if not (math.isfinite(centre) and 0.0 <= centre <= size):
            raise ParameterError(
                f"intrinsics {name}: principal point {centre!r} px is outside the image (0..{size} px)"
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

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...
