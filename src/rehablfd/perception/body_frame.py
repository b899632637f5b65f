"""The body-centric frame (paper §III-A, docs/conventions.md) from 3D keypoints.

Orientation from three stable landmarks, the two shoulders and the right hip (paper §III-A)::

    x = (r_shoulder - l_shoulder) / |.|                 towards the person's right
    z = (r_shoulder - r_hip) - ((r_shoulder - r_hip) . x) x,  normalised     up the trunk
    y = z x x                                           forward (anterior)
    R_camera_body = [x y z]  (columns)

Origin: the shoulder of the exercising arm, in every frame (the shoulder is the anchor). The
orientation is taken from the **first** frame by default (the paper's choice: the trunk turning
during the demonstration does not rotate the exercise) or recomputed **per frame**. "First" is
the chordal mean of the orientations over the first ``first_window`` frames (the demonstration
starts at rest; one frame's keypoint noise would tilt the whole exercise by 1-2°): the rotation
nearest ``sum R_i`` (SVD projection, Hartley et al., "Rotation averaging", IJCV 2013, §5.3). The same
definition holds for either arm; only the origin changes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError, RehabError

Array = NDArray[np.float64]
BODY_FRAME_MODES: tuple[str, ...] = ("first", "per-frame")
ARMS: tuple[str, ...] = ("right", "left")
#: shoulders closer than this [m], or a hip this close to the shoulder line, give no frame
MIN_SEGMENT_M = 0.05


def check_arm(arm: str) -> str:
    if arm not in ARMS:
        raise ParameterError(f"arm must be 'right' or 'left', got {arm!r}")
    return arm


def body_rotations(
    left_shoulder: Array,
    right_shoulder: Array,
    right_hip: Array,
    frames: NDArray[np.int64] | None = None,
) -> Array:
    """``R_camera_body`` (n, 3, 3) from camera-frame points (n, 3) [m], one per frame.

    Raises
    ------
    RehabError
        The shoulders coincide or the hip lies on the shoulder line in some frames (named).
    """
    ls, rs, rh = (
        np.atleast_2d(np.asarray(a, dtype=float))
        for a in (left_shoulder, right_shoulder, right_hip)
    )
    x = rs - ls
    nx = np.linalg.norm(x, axis=1)
    up = rs - rh
    z = (
        up
        - np.sum(up * (x / np.maximum(nx, 1e-12)[:, None]), axis=1)[:, None]
        * x
        / np.maximum(nx, 1e-12)[:, None]
    )
    nz = np.linalg.norm(z, axis=1)
    bad = ~((nx > MIN_SEGMENT_M) & (nz > MIN_SEGMENT_M))
    if np.any(bad):
        idx = np.flatnonzero(bad)
        names = idx if frames is None else np.asarray(frames)[idx]
        raise RehabError(
            "body frame: the shoulders and the right hip do not span a plane (camera frame) in "
            f"frames {', '.join(str(i) for i in names[:8])}{' ...' if len(names) > 8 else ''}"
        )
    x = x / nx[:, None]
    z = z / nz[:, None]
    y = np.cross(z, x)
    return np.stack((x, y, z), axis=2)


def body_frames(
    left_shoulder: Array,
    right_shoulder: Array,
    right_hip: Array,
    arm: str,
    mode: str = "first",
    frames: NDArray[np.int64] | None = None,
    first_window: int = 1,
) -> tuple[Array, Array]:
    """``(R_camera_body (n, 3, 3), origin_camera (n, 3))`` of the body frame in every frame.

    ``mode='first'`` repeats the orientation of the first frame (the chordal mean over the first
    ``first_window`` frames); ``'per-frame'`` recomputes it. The origin is the exercising
    shoulder of each frame.
    """
    check_arm(arm)
    if mode not in BODY_FRAME_MODES:
        raise ParameterError(
            f"body_frame must be one of {', '.join(BODY_FRAME_MODES)}, got {mode!r}"
        )
    ls = np.atleast_2d(np.asarray(left_shoulder, dtype=float))
    rs = np.atleast_2d(np.asarray(right_shoulder, dtype=float))
    rh = np.atleast_2d(np.asarray(right_hip, dtype=float))
    if mode == "first":
        m = max(1, min(int(first_window), len(ls)))
        rs0 = body_rotations(
            ls[:m], rs[:m], rh[:m], None if frames is None else np.asarray(frames)[:m]
        )
        u, _, vt = np.linalg.svd(rs0.sum(axis=0))
        r0 = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
        rotations = np.repeat(r0[None], len(ls), axis=0)
    else:
        rotations = body_rotations(ls, rs, rh, frames)
    origin = (rs if arm == "right" else ls).copy()
    return rotations, origin


def to_body(points_camera: Array, rotations: Array, origin: Array) -> Array:
    """Points (n, ..., 3) from the camera frame to the body frame: ``p_b = R_c_b^T (p_c - o_c)``."""
    p = np.asarray(points_camera, dtype=float)
    d = p - origin.reshape(origin.shape[0], *([1] * (p.ndim - 2)), 3)
    return np.einsum("nji,n...j->n...i", rotations, d)


def trunk_anchored_origin(
    shoulder: Array, carriers: Array, rotations: Array, first_window: int = 1
) -> Array:
    """The exercising shoulder (n, 3) as a point fixed in the trunk [m], camera frame.

    The shoulder keypoint moves with the arm it carries, not only with the trunk: raising the arm
    lifts it by 2-3 cm on the renders and a hand passing in front of it changes its depth reading
    by up to 5 cm (docs/perception.md). The joint centre itself is fixed in the trunk. So it is
    placed once, as the mean of its keypoint over the first ``first_window`` frames (the
    demonstration starts at rest, the same window as the 'first' orientation), and carried along
    by the trunk's pose in every frame: the orientation ``rotations`` (n, 3, 3) (``R_camera_body``
    of :func:`body_frames`) and the translation of the ``carriers`` (n, c, 3), trunk landmarks the
    exercising arm does not move (the other shoulder and the hips). Each carrier gives the
    shoulder's position by the same rigid motion; the component-wise median over the carriers
    stands a single landmark that is hidden or off (NaN rows are skipped; a carrier without a
    finite position in the first window is not used).
    """
    s = np.atleast_2d(np.asarray(shoulder, dtype=float))
    c = np.asarray(carriers, dtype=float)
    if c.ndim != 3 or c.shape[0] != s.shape[0] or c.shape[2] != 3:
        raise ParameterError(f"carriers must be (n, c, 3) with n = {s.shape[0]}, got {c.shape}")
    m = max(1, min(int(first_window), len(s)))
    usable = np.all(np.isfinite(c[:m]), axis=(0, 2))
    if not usable.any() or not np.all(np.isfinite(s[:m])):
        raise RehabError(
            "body frame: no trunk landmark and shoulder seen in all of the first "
            f"{m} frames to carry the shoulder with the trunk"
        )
    c = c[:, usable]
    r0 = rotations[0]
    rel = np.einsum("nij,jk->nik", rotations, r0.T)  # R_i R_0^T: the trunk's turn since the start
    s0, c0 = s[:m].mean(axis=0), c[:m].mean(axis=0)  # (3,), (c, 3)
    # the shoulder as each carrier sees it: c_i + R_i R_0^T (s0 - c0)
    seen = c + np.einsum("nij,cj->nci", rel, s0[None] - c0)
    return np.nanmedian(seen, axis=1)
