"""Re-project a depth image into the colour camera (depth aligned to colour), in numpy.

The algorithm of librealsense's ``rs2::align`` (align to colour): every depth pixel with data is
de-projected at its two opposite corners ``(u ± 0.5, v ± 0.5)`` to 3D points in the depth camera,
moved into the colour camera by ``T_color_depth`` and projected; the colour pixels of the
rectangle between the two projections take that depth, the nearest depth winning where rectangles
overlap. Pinhole model only: distortion coefficients must be zero (the D435's are), or the caller
refuses the stream.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.frames_io import Intrinsics

#: largest splat rectangle side [px]; bigger ones (grazing surfaces) are clipped
_MAX_SPLAT_PX = 4


def align_depth_to_color(
    depth_m: NDArray[np.floating],
    depth_intrinsics: Intrinsics,
    color_intrinsics: Intrinsics,
    T_color_depth: NDArray[np.float64],
) -> NDArray[np.float32]:
    """Depth [m] of the colour image (H_c, W_c) from a depth image [m] of another camera.

    Parameters
    ----------
    depth_m
        (H_d, W_d) depth along the depth camera's optical axis [m], 0 = none.
    depth_intrinsics, color_intrinsics
        Pinhole intrinsics [px].
    T_color_depth
        (4, 4) depth camera frame in the colour camera frame [m].

    Returns
    -------
    (H_c, W_c) float32 depth along the **colour** camera's optical axis [m], 0 = none.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    v, u = np.nonzero(d > 0)
    z = d[v, u]
    r, t = T_color_depth[:3, :3], T_color_depth[:3, 3]
    di, ci = depth_intrinsics, color_intrinsics

    def to_color(du: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        p = (
            np.stack(((u + du - di.cx) / di.fx * z, (v + du - di.cy) / di.fy * z, z), axis=1) @ r.T
            + t
        )
        return ci.fx * p[:, 0] / p[:, 2] + ci.cx, ci.fy * p[:, 1] / p[:, 2] + ci.cy, p[:, 2]

    u0, v0, z0 = to_color(-0.5)
    u1, v1, _ = to_color(0.5)
    x0 = np.floor(np.minimum(u0, u1) + 0.5).astype(int)
    y0 = np.floor(np.minimum(v0, v1) + 0.5).astype(int)
    x1 = np.maximum(np.floor(np.maximum(u0, u1) + 0.5).astype(int) - 1, x0)
    y1 = np.maximum(np.floor(np.maximum(v0, v1) + 0.5).astype(int) - 1, y0)
    out = np.full((ci.height, ci.width), np.inf)
    for dy in range(_MAX_SPLAT_PX):
        for dx in range(_MAX_SPLAT_PX):
            xs, ys = x0 + dx, y0 + dy
            ok = (
                (xs <= x1)
                & (ys <= y1)
                & (xs >= 0)
                & (ys >= 0)
                & (xs < ci.width)
                & (ys < ci.height)
                & (z0 > 0)
            )
            np.minimum.at(out, (ys[ok], xs[ok]), z0[ok])
    out[~np.isfinite(out)] = 0.0
    return out.astype(np.float32)
