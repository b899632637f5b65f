"""From per-frame observations to the body-frame 6-DoF wrist trajectory (pure numpy, no I/O).

Stages (paper §III-A, with the choices docs/perception.md explains), one module each:

1. **Trim** (:mod:`.clip`) leading / trailing frames where the arm or the trunk is not seen.
2. **Fuse** (:mod:`.wrist_fusion`) the hand model's wrist landmark with the body model's
   (:mod:`~rehablfd.perception.wrist`); **clear** (:mod:`.shoulder`) the exercising shoulder of
   readings of the arm in front of it; **place** (:mod:`.arm`) the elbow and the wrist on their
   pixel rays from the depth readings, the bone lengths and continuity, with the arm modelled
   as capsules for the surface offsets and self-occlusion (:mod:`~rehablfd.perception.bones`,
   :mod:`~rehablfd.perception.limb_surface`).
3. **Bridge** (:mod:`.series`) short dropouts of every required keypoint
   (:mod:`~rehablfd.perception.gaps`); a longer loss is an error naming the frames and why (not
   detected / no depth). Hand landmarks are optional: a long hand loss only leaves pronation
   undefined there.
4. **Smooth** (:mod:`.series`) every 3D keypoint series with the zero-phase low-pass of
   :mod:`~rehablfd.perception.smoothing` (orientations are built from smoothed points, so they
   are smooth and quaternion-safe by construction).
5. **Body frame** (:mod:`.trunk_frame`, :mod:`~rehablfd.perception.body_frame`), first-frame or
   per-frame, and its origin (:mod:`.shoulder`).
6. **Arm kinematics** (:mod:`.kinematics`, :mod:`~rehablfd.perception.limbs`): joint angles,
   wrist frame, limb lengths.
"""

from __future__ import annotations

import numpy as np

from rehablfd.perception.body_frame import check_arm
from rehablfd.perception.gaps import format_runs, runs
from rehablfd.perception.limbs import range_of_motion
from rehablfd.perception.observe import Observations
from rehablfd.perception.reconstruct.arm import fit_limb_axes, place_arm
from rehablfd.perception.reconstruct.clip import trim_to_seen
from rehablfd.perception.reconstruct.kinematics import arm_in_body, limb_lengths
from rehablfd.perception.reconstruct.params import (
    AXIS_COSTS,
    PLANE_CLEARANCE_M,
    SHOULDER_MODES,
    TRUNK_YAW_MODES,
    NoPersonError,
    Reconstruction,
    ReconstructParams,
    kp,
    required_keypoints,
)
from rehablfd.perception.reconstruct.series import (
    bridge_keypoints,
    placed_span,
    prepare_trunk,
    smooth_keypoints,
    thumb_side,
)
from rehablfd.perception.reconstruct.shoulder import body_origin, clear_shoulder_before_arm
from rehablfd.perception.reconstruct.trunk_frame import body_rotation
from rehablfd.perception.reconstruct.wrist_fusion import fuse_wrist

__all__ = [
    "AXIS_COSTS",
    "PLANE_CLEARANCE_M",
    "SHOULDER_MODES",
    "TRUNK_YAW_MODES",
    "NoPersonError",
    "ReconstructParams",
    "Reconstruction",
    "reconstruct",
    "required_keypoints",
]

_DEFAULT_PARAMS = ReconstructParams()


def reconstruct(obs: Observations, params: ReconstructParams = _DEFAULT_PARAMS) -> Reconstruction:
    """The body-frame wrist trajectory and joint angles from ``obs`` (see the module docstring).

    Raises
    ------
    NoPersonError
        Nobody (or no complete arm + trunk) is seen in any frame.
    KeypointLostError
        A required keypoint is lost for longer than ``params.gaps.max_gap_s``; names the frames.
    """
    arm = check_arm(params.arm)
    notes: list[str] = []
    clip = trim_to_seen(obs, arm, params, notes)
    req = [kp(nm) for nm in required_keypoints(arm)]
    out = obs.points_camera[clip.kept].copy()
    fused_wrist, from_bone = fuse_wrist(obs, clip, out, params, notes)
    axes = (
        fit_limb_axes(obs.arm_points[clip.kept], out, arm, params.arm_fit)
        if params.arm_fit is not None and obs.arm_points is not None and params.axis_cost
        else None
    )
    # the limb lengths from the arm placed without the axes' pull and with the wrist before the
    # knuckle refinement, between the shoulder keypoint of each frame (not the trunk-anchored one):
    # the pull trades a hidden joint's range for bone length, and the body model's keypoints are
    # off up the arm together, which their distances cancel and a corrected joint alone does not
    # (docs/perception.md)
    unpulled = out.copy() if (axes is not None or params.wrist_from_hand) else None
    if unpulled is not None:
        unpulled[:, kp(f"{arm}_wrist")] = fused_wrist
    first_window = max(1, round(params.first_window_s * obs.fps))
    trunk = prepare_trunk(
        out, clip, obs.fps, params
    )  # bridged and smoothed once: the arm does not move it
    clear_shoulder_before_arm(
        out, trunk, clip.times, clip.frames, obs.fps, obs.intrinsics, params, first_window, notes
    )
    if unpulled is not None:
        unpulled[:, kp(f"{arm}_shoulder")] = out[:, kp(f"{arm}_shoulder")]
    focal = 0.5 * (obs.intrinsics.fx + obs.intrinsics.fy)
    repaired, dropped = place_arm(out, clip.times, from_bone, focal, params, axes)
    if unpulled is not None:
        place_arm(unpulled, clip.times, from_bone, focal, params, None)
    hidden = np.zeros(
        obs.points_camera.shape[:2], dtype=bool
    )  # depth far off the arm: something in front
    for ck, d in dropped.items():
        hidden[clip.kept[d], ck] = True
    if repaired:
        notes.append(
            f"{repaired} elbow/wrist depth readings inconsistent with the bone lengths were moved along their rays"
        )
    raw_shoulder = out[:, kp(f"{arm}_shoulder")].copy()  # as read, before bridging and smoothing
    bridged = bridge_keypoints(out, obs, clip, req, hidden, params, notes, trunk)
    if not np.all(np.isfinite(out[:, req])):
        # bridging fills interior gaps only: a joint dropped at the clip's ends stays unplaced there
        span = placed_span(out, obs, clip.kept, req, hidden, params, notes)
        clip, out, bridged, raw_shoulder = (
            clip.sliced(span),
            out[span],
            bridged[span],
            raw_shoulder[span],
        )
        if unpulled is not None:
            unpulled = unpulled[span]
    smooth_keypoints(out, obs.fps, params.smoothing, trunk)
    many = obs.people[clip.kept] > 1
    if many.any():
        notes.append(
            f"{int(obs.people[clip.kept].max())} people in view in frames {format_runs(clip.frames, runs(many))}; "
            "following the one nearest the camera"
        )
    thumb = thumb_side(obs, clip.kept, out, arm, params)
    rot, origin = body_rotation(
        out, obs, clip.kept, clip.times, clip.frames, params, first_window, notes
    )
    origin = body_origin(
        out,
        origin,
        raw_shoulder,
        rot,
        clip.times,
        clip.frames,
        obs.fps,
        params,
        first_window,
        notes,
    )
    body = arm_in_body(out, rot, origin, thumb, arm)
    upper, fore, measured = limb_lengths(
        out if unpulled is None else unpulled, clip.complete[clip.kept], arm
    )
    return Reconstruction(
        kept=clip.kept,
        times=clip.times,
        points_camera=out,
        bridged=bridged,
        R_camera_body=rot,
        origin_camera=origin,
        wrist_position_body=body.wrist_position,
        wrist_quat_body=body.wrist_quat,
        angles_deg=body.angles_deg,
        rom_deg=range_of_motion(body.angles_deg),
        upper_arm_m=upper,
        forearm_m=fore,
        valid_frames=int(measured.sum()),
        notes=tuple(notes),
    )
