"""2D keypoints + aligned depth -> 3D joint centres in the camera frame.

Two steps per keypoint (pixel ``(u, v)``, depth image ``D`` [m], 0 = no data):

1. **Robust depth of the visible surface.** The depth values in a disc of radius ``radius_px``
   around the pixel are collected (holes dropped). At a silhouette edge the disc holds both the
   limb and the background behind it, so the *front-most cluster* is taken: the nearest depth
   ``z`` such that at least ``min_valid`` values lie in ``[z, z + cluster_m]``, and the median of
   those (isolated flying pixels in front are thus ignored). No such cluster means *no depth*
   (NaN).
2. **Surface-to-centre correction.** The camera sees the skin; the joint centre lies behind it.
   The point is pushed along its viewing ray by the joint's offset ``r_k`` [m]::

       p_surface = K^-1 (u, v, 1) * d            (pinhole back-projection, d along the optical axis)
       p_centre  = p_surface + r_k * p_surface / |p_surface|

   Offsets measured on this project's renders: 3 cm at the wrist to 5.5 cm at the shoulder
   (:class:`SurfaceOffsets`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SurfaceOffsets:
    """Distance from the visible skin to the joint centre along the viewing ray [m]."""

    shoulder: float = 0.055
    elbow: float = 0.040
    wrist: float = 0.030
    hip: float = 0.105
    nose: float = 0.0
    #: the knuckles (MCP joints): half the palm's thickness plus the curled fingers in front
    hand: float = 0.025

    def for_keypoint(self, name: str) -> float:
        """Offset [m] for a canonical keypoint name (``right_elbow`` -> ``elbow``)."""
        for part in ("shoulder", "elbow", "wrist", "hip", "nose"):
            if name.endswith(part) and not name.startswith("hand"):
                return float(getattr(self, part))
        return float(self.hand)


@dataclass(frozen=True)
class DepthSampling:
    """Parameters of the robust depth read-out around a keypoint."""

    radius_px: int = 5
    min_valid: int = 6
    cluster_m: float = 0.05
    min_depth_m: float = 0.2
    max_depth_m: float = 8.0

    def __post_init__(self) -> None:
        if self.radius_px < 0 or self.min_valid < 1 or self.cluster_m <= 0:
            raise ParameterError(f"DepthSampling: invalid parameters {self}")


def sample_depth(depth: NDArray[np.float32], u: float, v: float, params: DepthSampling) -> float:
    """Robust surface depth [m] at pixel ``(u, v)``, or NaN when there is too little depth data.

    Parameters
    ----------
    depth : (H, W) depth along the optical axis [m], 0 = no data.
    u, v : pixel coordinates [px] (u right, v down).
    """
    if not (np.isfinite(u) and np.isfinite(v)):
        return float("nan")
    h, w = depth.shape
    ui, vi = int(round(u)), int(round(v))
    r = params.radius_px
    u0, u1, v0, v1 = max(ui - r, 0), min(ui + r + 1, w), max(vi - r, 0), min(vi + r + 1, h)
    if u0 >= u1 or v0 >= v1:
        return float("nan")
    patch = depth[v0:v1, u0:u1].astype(np.float64)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    inside = (uu - ui) ** 2 + (vv - vi) ** 2 <= r * r
    values = patch[inside]
    values = values[(values > params.min_depth_m) & (values < params.max_depth_m)]
    if values.size < params.min_valid:
        return float("nan")
    values = np.sort(values)
    # count of values in [values[i], values[i] + cluster_m] for every i
    ends = np.searchsorted(values, values + params.cluster_m, side="right")
    dense = np.flatnonzero(ends - np.arange(values.size) >= params.min_valid)
    if dense.size == 0:
        return float("nan")
    i = int(dense[0])
    return float(np.median(values[i : ends[i]]))


def lift_keypoints(
    uv: Array,
    names: tuple[str, ...],
    depth: NDArray[np.float32],
    intrinsics: Intrinsics,
    sampling: DepthSampling = DepthSampling(),
    offsets: SurfaceOffsets = SurfaceOffsets(),
) -> Array:
    """3D joint centres [m], camera frame, of keypoints ``uv`` (k, 2) [px]; NaN rows lack depth.

    Returns
    -------
    (k, 3) array; a row is NaN when the pixel is NaN, outside the image, or has no depth.
    """
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 2 or uv.shape[1] != 2 or uv.shape[0] != len(names):
        raise ParameterError(f"lift_keypoints: expected uv ({len(names)}, 2), got {uv.shape}")
    out = np.full((len(names), 3), np.nan)
    for k, name in enumerate(names):
        d = sample_depth(depth, uv[k, 0], uv[k, 1], sampling)
        if not np.isfinite(d):
            continue
        p = intrinsics.backproject(uv[k, 0], uv[k, 1], d)
        out[k] = p + offsets.for_keypoint(name) * p / np.linalg.norm(p)
    return out


@dataclass(frozen=True)
class SegmentCheck:
    """Cross-check of a joint's depth against the depth *along its bone* (see :func:`segment_depth`)."""

    fractions: tuple[float, ...] = (0.35, 0.45, 0.55, 0.65, 0.75, 0.85)
    #: own reading kept when within this of the bone's extrapolation [m]
    tol_m: float = 0.04
    min_samples: int = 3


def segment_depth(
    depth: NDArray[np.float32],
    uv_parent: Array,
    uv_child: Array,
    z_parent: float,
    sampling: DepthSampling,
    check: SegmentCheck,
) -> float:
    """The child joint's surface depth [m] extrapolated along the bone from its parent.

    A joint is often hidden behind the limb in front of it (the elbow behind a forearm pointing at
    the camera) while the bone leading to it is still in view. The limb's visible surface depth is
    close to linear along the bone, ``z(λ) = z_parent + λ Δ`` for the pixel at fraction ``λ`` from
    parent to child, so each sample gives ``Δ_i = (z_i - z_parent) / λ_i``. An occluder only
    makes samples nearer (smaller ``Δ_i``), so the upper quartile of the ``Δ_i`` is taken: it
    ignores up to three quarters of the bone being covered. Returns ``z_parent + Δ`` (NaN if fewer
    than ``min_samples`` samples have depth).
    """
    if not np.isfinite(z_parent):
        return float("nan")
    slopes = []
    for lam in check.fractions:
        uv = (1.0 - lam) * uv_parent + lam * uv_child
        z = sample_depth(depth, uv[0], uv[1], sampling)
        if np.isfinite(z):
            slopes.append((z - z_parent) / lam)
    if len(slopes) < check.min_samples:
        return float("nan")
    return float(z_parent + np.percentile(slopes, 75.0))
