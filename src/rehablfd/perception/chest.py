"""The trunk's yaw from the chest's depth surface (pure: depth arrays in, numbers out).

The body frame's orientation (paper §III-A, :mod:`~rehablfd.perception.body_frame`) comes from
three keypoints, and its turn about the trunk's long axis (the yaw) from the *depth difference of
the two shoulders* alone: two samples at the silhouette's edge, where the arm hangs in front of the
shoulder. Measured on the renders (docs/perception.md, "The trunk's yaw from the chest"): with
MediaPipe's shoulder pixels 4-5 px off, one shoulder's depth sample lands on the sleeve 3-4 cm in
front of it and the body frame is turned 4-7°, which a 0.5 m reach turns into 3.5-6 cm.

The chest is the trunk's largest surface in view. Its depth pixels inside the quadrilateral of
the shoulders and hips, shrunk towards its centre (no silhouette edges, no neck, no hips' sides)
and without the pixels of either arm, give a plane whose normal is the trunk's anterior direction:
hundreds of samples, none of them at an edge. Only the **yaw** is taken from it. A person's front
is left-right symmetric, so the normal's turn about the trunk's axis is the trunk's; its tilt
forwards and backwards is not (chest and belly protrude differently from person to person), so
the pitch and the roll stay the keypoints', as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.perception.arm_fit import point_segment_distance
from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ChestParams:
    """How the chest's pixels are chosen and its plane fitted (lengths [m], pixels [px])."""

    #: the shoulders-hips quadrilateral shrunk towards its centre by this fraction
    shrink: float = 0.3
    #: an arm's pixels: within this distance [m] of its 2-D segments (shoulder-elbow, elbow-wrist
    #: and the hand, 0.8 forearm lengths past the wrist), converted at the shoulders' depth
    arm_radius_m: float = 0.07
    #: ... plus the detector's pixel error
    arm_margin_px: float = 8.0
    #: at most this many points a frame are kept (a regular subsample)
    max_points: int = 256
    #: a plane needs this many points (pooled over the frames it is fitted to)
    min_points: int = 100
    #: and this share of them within the inlier band
    min_inlier_share: float = 0.5
    #: a chest yaw further than this from the keypoints' is not used [deg] (something else in
    #: the quadrilateral: a panel, a second person)
    max_yaw_change_deg: float = 20.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.shrink < 1.0:
            raise ParameterError(f"ChestParams.shrink must be in [0, 1), got {self.shrink}")
        if self.max_points < 3 or self.min_points < 3:
            raise ParameterError("ChestParams.max_points and min_points must be at least 3")


def _inside(p: Array, quad: Array) -> NDArray[np.bool_]:
    """Pixels ``p`` (m, 2) inside the convex quadrilateral ``quad`` (4, 2), either winding."""
    signs = []
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        signs.append((b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0]))
    s = np.stack(signs, axis=1)
    return np.all(s >= 0.0, axis=1) | np.all(s <= 0.0, axis=1)


def chest_points(
    depth_m: NDArray[np.floating],
    intrinsics: Intrinsics,
    quad_uv: Array,
    arms_uv: tuple[tuple[Array, Array, Array], ...],
    shoulder_depth_m: float,
    params: ChestParams = ChestParams(),
) -> NDArray[np.float32]:
    """The chest's depth points of one frame, camera frame (P, 3) float32, P <= ``max_points``.

    ``quad_uv`` (4, 2): left shoulder, right shoulder, right hip, left hip pixels; ``arms_uv``:
    per arm its (shoulder, elbow, wrist) pixels (an arm with a NaN pixel is not cut out); the
    shoulders' depth converts the arm's radius to pixels. Empty (0, 3) where a corner is missing.
    """
    q = np.asarray(quad_uv, dtype=float)
    empty = np.zeros((0, 3), dtype=np.float32)
    if (
        q.shape != (4, 2)
        or not np.all(np.isfinite(q))
        or not np.isfinite(shoulder_depth_m)
        or shoulder_depth_m <= 0
    ):
        return empty
    c = q.mean(axis=0)
    q = c + (1.0 - params.shrink) * (q - c)
    h, w = depth_m.shape
    u0, v0 = np.maximum(np.floor(q.min(axis=0)).astype(int), 0)
    u1, v1 = np.minimum(np.ceil(q.max(axis=0)).astype(int) + 1, (w, h))
    if u1 <= u0 or v1 <= v0:
        return empty
    # a regular grid of about 4 candidates per point kept: the cost stays ~1.3 ms a frame whatever
    # the chest's size in the image (every pixel of the renders' chest: ~4 ms)
    step = max(1, int(np.sqrt((u1 - u0) * (v1 - v0) / (4.0 * params.max_points))))
    uu, vv = np.meshgrid(np.arange(u0, u1, step), np.arange(v0, v1, step))
    uv = np.column_stack((uu.ravel(), vv.ravel())).astype(float)
    keep = _inside(uv, q)
    r_px = (
        params.arm_radius_m * 0.5 * (intrinsics.fx + intrinsics.fy) / shoulder_depth_m
        + params.arm_margin_px
    )
    for s, e, wr in arms_uv:
        s, e, wr = (np.asarray(x, dtype=float) for x in (s, e, wr))
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e)) and np.all(np.isfinite(wr))):
            continue
        for a, b in ((s, e), (e, wr), (wr, wr + 0.8 * (wr - e))):
            keep &= point_segment_distance(uv, a, b) > r_px
    uv = uv[keep]
    z = np.asarray(depth_m, dtype=float)[uv[:, 1].astype(int), uv[:, 0].astype(int)]
    ok = np.isfinite(z) & (z > 0.0)
    uv, z = uv[ok], z[ok]
    if len(z) > params.max_points:
        pick = np.linspace(0, len(z) - 1, params.max_points).astype(int)
        uv, z = uv[pick], z[pick]
    x = (uv[:, 0] - intrinsics.cx) / intrinsics.fx * z
    y = (uv[:, 1] - intrinsics.cy) / intrinsics.fy * z
    return np.column_stack((x, y, z)).astype(np.float32)


def fit_plane(points: Array, iterations: int = 4) -> tuple[Array, float]:
    """(unit normal (3,), inlier share) of the plane through the depth points ``points`` (m, 3)
    [m], camera frame; the normal points towards the camera. NaN normal for fewer than 3 finite
    points in front of the camera.

    A plane ``k . p = 1`` seen by a pinhole camera is linear in the inverse depth:
    ``1 / z = k . (x / z, y / z, 1)``. So ``k`` is an ordinary least-squares fit with the error
    where the sensor's is, along the ray, instead of a total-least-squares fit (SVD), which
    assumes it isotropic and tilts the normal of a turned chest towards the rays: 0.6° for a chest
    turned by 29° under 8 mm of depth noise. Refitted on the points within 3 robust sigmas (at
    least 5 mm of depth) of the plane.
    """
    p = np.asarray(points, dtype=float)
    p = (
        p[np.all(np.isfinite(p), axis=1) & (p[:, 2] > 0.0)]
        if p.ndim == 2 and p.shape[1:] == (3,)
        else p[:0]
    )
    if len(p) < 3:
        return np.full(3, np.nan), 0.0
    a = np.column_stack((p[:, 0] / p[:, 2], p[:, 1] / p[:, 2], np.ones(len(p))))
    w = 1.0 / p[:, 2]
    keep = np.ones(len(p), dtype=bool)
    k = np.full(3, np.nan)
    for _ in range(iterations):
        k = np.linalg.lstsq(a[keep], w[keep], rcond=None)[0]
        r = np.abs(w - a @ k) * p[:, 2] ** 2  # the residual as a depth [m]
        keep = r <= max(3.0 * 1.4826 * float(np.median(r[keep])), 0.005)
        if keep.sum() < 3:
            return np.full(3, np.nan), 0.0
    norm = float(np.linalg.norm(k))
    if not np.isfinite(norm) or norm <= 0.0:
        return np.full(3, np.nan), 0.0
    return -k / norm, float(keep.mean())  # k points from the camera to the plane


def chest_turn(rotation: Array, normal: Array) -> float:
    """The signed turn [rad] about ``rotation``'s own z (the trunk's long axis) that brings its y
    (the anterior direction) onto the chest ``normal``'s component perpendicular to z, within
    ±90° (a normal pointing backwards counts as the same plane); NaN for a NaN normal.
    :func:`turned_about_z` applies it: x and y turn, z (so pitch and roll) stays."""
    r = np.asarray(rotation, dtype=float)
    z = r[:, 2]
    a = np.asarray(normal, dtype=float)
    a = a - (a @ z) * z
    if a @ r[:, 1] < 0.0:
        a = -a
    return float(np.arctan2(-(a @ r[:, 0]), a @ r[:, 1]))  # y' = R Rz(angle) e_y = -sin x + cos y


def turned_about_z(rotations: Array, angles: Array) -> Array:
    """``R_i Rz(angle_i)`` (n, 3, 3): each rotation turned about its own z by ``angles`` (n,) [rad]."""
    a = np.asarray(angles, dtype=float)
    ca, sa = np.cos(a), np.sin(a)
    rz = np.zeros((len(a), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = ca, -sa, sa, ca, 1.0
    return np.einsum("nij,njk->nik", np.asarray(rotations, dtype=float), rz)
