"""Stage 5a: the body frame's orientation from the smoothed trunk keypoints
(:mod:`~rehablfd.perception.body_frame`), its yaw from the chest's depth points by default
(:mod:`~rehablfd.perception.chest`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.body_frame import body_frames
from rehablfd.perception.chest import chest_turn, fit_plane, turned_about_z
from rehablfd.perception.observe import Observations
from rehablfd.perception.reconstruct.params import Array, ReconstructParams, kp
from rehablfd.perception.smoothing import lowpass_zero_phase


def chest_yaw(
    rot: Array,
    obs: Observations,
    kept: NDArray[np.int64],
    params: ReconstructParams,
    first_window: int,
    times: Array,
    notes: list[str],
) -> Array:
    """The body rotations (m, 3, 3) with their yaw from the chest's plane
    (:func:`~rehablfd.perception.chest.chest_turn`).

    'first': one plane through the first window's points. 'per-frame': a plane per frame with
    chest points, the turn it asks for (about each frame's z) interpolated over the frames
    without one (the body model skipped, ``pose_rate_hz``) and low-passed like the keypoints, so
    the frame does not jump between the chest's yaw and the keypoints'. The keypoints' yaw where
    the chest gives no plane (too few points, too few of them on it, or a turn beyond
    ``max_yaw_change_deg``), with a note.
    """
    c = params.chest
    if obs.chest_points is None:
        notes.append("trunk yaw: no chest points were collected; the keypoints' yaw is used")
        return rot
    pts = obs.chest_points[kept].astype(float)

    def turn(points: Array, r: Array) -> float:
        """The signed turn [rad] about ``r``'s z to the chest's plane; NaN: no plane."""
        p = points.reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) < c.min_points:
            return float("nan")
        normal, share = fit_plane(p)
        if share < c.min_inlier_share:
            return float("nan")
        a = chest_turn(r, normal)
        return a if abs(a) <= np.radians(c.max_yaw_change_deg) else float("nan")

    if params.body_frame == "first":
        a = np.full(len(kept), turn(pts[: min(first_window, len(kept))], rot[0]))
        if not np.isfinite(a[0]):
            notes.append(
                "trunk yaw: the chest gave no plane in the first window; the keypoints' yaw is used"
            )
            return rot
    else:
        seen = np.any(np.isfinite(pts[:, :, 0]), axis=1)  # frames the body model ran on
        a = np.array([turn(pts[i], rot[i]) if seen[i] else np.nan for i in range(len(kept))])
        ok = np.isfinite(a)
        if not ok.any():
            notes.append(
                "trunk yaw: the chest gave no plane in any frame; the keypoints' yaw is used"
            )
            return rot
        if (seen & ~ok).any():
            notes.append(
                f"trunk yaw: the chest gave no plane in {int((seen & ~ok).sum())} of {int(seen.sum())} "
                "frames with the body model; interpolated there"
            )
        a = np.interp(times, times[ok], a[ok])
        a = lowpass_zero_phase(a[:, None], obs.fps, params.smoothing)[:, 0]
    return turned_about_z(rot, a)


def body_rotation(
    out: Array,
    obs: Observations,
    kept: NDArray[np.int64],
    times: Array,
    frames: NDArray[np.int64],
    params: ReconstructParams,
    first_window: int,
    notes: list[str],
) -> tuple[Array, Array]:
    """The body frame (rotations (m, 3, 3), origins (m, 3) [m], camera frame) of the trunk
    keypoints of ``out`` (m, k, 3), by ``params.body_frame``, the yaw by ``params.trunk_yaw``."""
    rot, origin = body_frames(
        out[:, kp("left_shoulder")],
        out[:, kp("right_shoulder")],
        out[:, kp("right_hip")],
        params.arm,
        params.body_frame,
        frames,
        first_window=first_window,
    )
    if params.trunk_yaw == "chest":
        rot = chest_yaw(rot, obs, kept, params, first_window, times, notes)
    return rot, origin
