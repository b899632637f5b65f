"""One wrist-camera view -> the patient's body frame, limb length and grasp point (camera frame).

Per view (an :class:`~rehablfd.perception.frames_io.RGBDFrame`):

1. people: MediaPipe on the still image, plus a second pass for another person
   (:mod:`rehablfd.registration.people`); no person or two people -> :class:`ViewRejected`.
2. upper body: both shoulders, the right hip (it fixes the trunk's z, paper §III-A) and the
   exercising elbow must be detected (confidence >= :data:`MIN_CONFIDENCE`), inside the image and
   with depth; otherwise the view is rejected naming what is missing.
3. lifting: the perception module's robust depth read-out and surface-to-joint-centre offsets
   (:func:`rehablfd.perception.lifting.lift_keypoints`); the body frame from the shoulders and the
   right hip (:func:`rehablfd.perception.body_frame.body_rotations`), origin at the exercising
   shoulder.
4. the handle: its ArUco markers give the grasp frame ``T_cam_grasp`` (planar PnP, the
   candidate and its distance chosen with the depth image,
   :mod:`rehablfd.registration.markers`); a view without the markers keeps its skeleton (the
   body frame, the shoulder and the elbow) and says why it has no grasp
   (``ViewMeasurement.grasp_rejected``): :func:`~rehablfd.registration.fusion.fuse_views` takes
   the grasp point from the views that see the handle.
5. limb length ``L = |S − E| + |E − W|`` with ``W`` the handle's grasp point (the wrist centre:
   the cuff is built around it), which is far more precise than the detected wrist keypoint; a
   detected wrist more than :data:`MAX_WRIST_GAP_M` from it means the handle is not on this
   patient's exercising wrist (or the wrist keypoint is wrong): the view gives no grasp, with
   that reason.
6. with the grasp point, the shoulder and elbow *centres* from the arm's depth points
   (:func:`rehablfd.registration.arm_axes.arm_joints`: the shoulder cap's sphere, the elbow where
   the upper arm's and the forearm's lines meet), which the fusion prefers to the keypoints for
   the limb length (``ViewMeasurement.arm``; the keypoints read the shoulder 1-1.8 cm high).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import RehabError
from rehablfd.geometry import frames
from rehablfd.perception.body_frame import body_rotations
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.perception.keypoints import BODY_KEYPOINTS
from rehablfd.perception.lifting import lift_keypoints
from rehablfd.registration.arm_axes import ArmAxesParams, ArmJoints, arm_joints
from rehablfd.registration.markers import (
    HandleMarkers,
    MarkerDetection,
    detect_markers,
    grasp_pose,
)
from rehablfd.registration.people import StillImagePose, find_people

Array = NDArray[np.float64]
MIN_CONFIDENCE = 0.5
#: the detected wrist keypoint and the handle's grasp point may differ by this much [m]
MAX_WRIST_GAP_M = 0.12


class ViewRejected(RehabError):
    """A view that cannot be used, with the reason."""


@dataclass(frozen=True, eq=False)
class ViewMeasurement:
    """What one view measured, in its camera frame.

    Attributes
    ----------
    T_cam_body : (4, 4) body frame (origin at the exercising shoulder) [m].
    T_cam_grasp : (4, 4) the handle's grasp frame [m], or None when the view does not see the
        handle's markers (``grasp_rejected`` says why; the skeleton is still used).
    upper_arm_m, forearm_m : |S − E| and |E − W| [m] (``forearm_m`` NaN without the grasp).
    keypoints_cam : (len(BODY_KEYPOINTS), 3) lifted keypoints [m] (NaN rows: no depth).
    grasp_rejected : why the view gives no grasp (None when it does).
    handle_detections : the handle's markers detected in the view (their corners [px]), for the
        multi-view refinement of the grasp pose.
    arm : the shoulder and elbow centres from the arm's depth points
        (:func:`rehablfd.registration.arm_axes.arm_joints`; None without the grasp point, which
        it needs; ``arm.ok`` False with the reason when the geometry did not fit).
    """

    T_cam_body: Array
    T_cam_grasp: Array | None
    upper_arm_m: float
    forearm_m: float
    keypoints_cam: Array
    grasp_rejected: str | None = None
    handle_detections: tuple[MarkerDetection, ...] = ()
    arm: ArmJoints | None = None

    @property
    def limb_length_m(self) -> float:
        return self.upper_arm_m + self.forearm_m

    def keypoint(self, name: str) -> Array:
        """One lifted keypoint (3,) [m], camera frame (NaN: no depth)."""
        return self.keypoints_cam[BODY_KEYPOINTS.index(name)]


def _required(arm: str) -> tuple[str, ...]:
    return ("left_shoulder", "right_shoulder", "right_hip", f"{arm}_elbow")


@dataclass(frozen=True, eq=False)
class TrunkMeasurement:
    """The body frame ``T_cam_body`` (4, 4) [m] of one view and its lifted keypoints (k, 3) [m]."""

    T_cam_body: Array
    keypoints_cam: Array
    person_uv: Array


def measure_trunk(
    frame: RGBDFrame, intrinsics: Intrinsics, arm: str, detector: StillImagePose
) -> TrunkMeasurement:
    """Steps 1-3 of the module docstring: the body frame of the one person in view."""
    people = find_people(frame.color, detector)
    if not people:
        raise ViewRejected("no person in view")
    if len(people) > 1:
        raise ViewRejected("two people in view (cannot tell which is the patient)")
    person = people[0]
    xyz = lift_keypoints(person.uv, BODY_KEYPOINTS, frame.depth, intrinsics)
    missing = []
    for name in _required(arm):
        k = BODY_KEYPOINTS.index(name)
        u, v = person.uv[k]
        inside = 0 <= u < intrinsics.width and 0 <= v < intrinsics.height
        if not (inside and person.confidence[k] >= MIN_CONFIDENCE and np.all(np.isfinite(xyz[k]))):
            missing.append(name)
    if missing:
        raise ViewRejected(
            f"the whole upper body is not in view (missing or without depth: {', '.join(missing)})"
        )
    p = {n: xyz[BODY_KEYPOINTS.index(n)] for n in BODY_KEYPOINTS}
    r = body_rotations(p["left_shoulder"], p["right_shoulder"], p["right_hip"])[0]
    return TrunkMeasurement(frames.transform(r, p[f"{arm}_shoulder"]), xyz, person.uv)


def measure_view(
    frame: RGBDFrame,
    intrinsics: Intrinsics,
    arm: str,
    detector: StillImagePose,
    handle: HandleMarkers | None = None,
    arm_params: ArmAxesParams | None = None,
) -> ViewMeasurement:
    """Measure one view (see the module docstring); :class:`ViewRejected` names the reason."""
    hm = handle or HandleMarkers()
    trunk = measure_trunk(frame, intrinsics, arm, detector)
    xyz = trunk.keypoints_cam
    s = trunk.T_cam_body[:3, 3]
    e = xyz[BODY_KEYPOINTS.index(f"{arm}_elbow")]
    upper = float(np.linalg.norm(e - s))
    dets = detect_markers(frame.color)
    try:
        obs = grasp_pose(dets, hm, intrinsics, frame.depth)
    except RehabError as exc:
        return ViewMeasurement(trunk.T_cam_body, None, upper, float("nan"), xyz, str(exc))
    w = obs.T_cam_grasp[:3, 3]
    w_kp = xyz[BODY_KEYPOINTS.index(f"{arm}_wrist")]
    if np.all(np.isfinite(w_kp)) and np.linalg.norm(w_kp - w) > MAX_WRIST_GAP_M:
        return ViewMeasurement(
            trunk.T_cam_body,
            None,
            upper,
            float("nan"),
            xyz,
            f"the handle is {np.linalg.norm(w_kp - w):.2f} m from the patient's {arm} wrist "
            f"(more than {MAX_WRIST_GAP_M} m): is it on the exercising arm?",
        )
    joints = arm_joints(
        frame.depth,
        intrinsics,
        trunk.person_uv[BODY_KEYPOINTS.index(f"{arm}_shoulder")],
        trunk.person_uv[BODY_KEYPOINTS.index(f"{arm}_elbow")],
        s,
        e,
        w,
        arm_params or ArmAxesParams(),
    )
    return ViewMeasurement(
        trunk.T_cam_body,
        obs.T_cam_grasp,
        upper,
        float(np.linalg.norm(w - e)),
        xyz,
        handle_detections=tuple(d for d in dets if d.marker_id in hm.ids),
        arm=joints,
    )
