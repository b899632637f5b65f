"""Exact ground truth of a synthetic recording: joint centres, body frame, wrist pose, joint angles.

Definitions (docs/perception_data.md, "Ground truth"): with ``S, E, W`` the exercising shoulder,
elbow and wrist, ``I, P`` its index and pinky MCP knuckles, all in the body frame, and the lateral
axis ``x_lat = +x`` for a right arm, ``-x`` for a left arm (a left arm is computed in mirrored
coordinates ``x -> -x`` so both sides read the same)::

    u = unit(E - S)                upper-arm axis        f = unit(W - E)     forearm axis
    n = unit(I - P, made normal to f)                     thumb-side direction across the knuckles
    elbow_flexion      = acos(u . f)
    shoulder_abduction = atan2(u . x_lat, -u . z)         frontal-plane elevation, + away from the body
    shoulder_flexion   = asin(u . y)                      elevation out of the frontal plane, + forward
    shoulder_rotation  = atan2(f . (u x r0), f . r0),     r0 = unit(y made normal to u); + external
    forearm_pronation  = atan2((rp x n) . (-f), rp . n),  rp = unit(-u made normal to f); + pronation

``shoulder_rotation`` and ``forearm_pronation`` are NaN when the elbow is flexed less than
:data:`MIN_FLEXION_FOR_ROTATION_DEG` (the forearm then gives no rotation reference);
``shoulder_abduction`` is NaN when the upper arm is nearly normal to the frontal plane,
``hypot(u.x, u.z) < MIN_PROJECTION`` (flexion beyond ~72°). These are the exact Euler angles of the
chain ``R_y(-abduction) R_x(flexion) R_z(-rotation)`` (skeleton.py) for |flexion| < 90°.

Wrist frame: origin ``W``; x = f (along the forearm), y = n, z = x × y.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import CHART_ANGLES, arm_angles_from_joints
from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]

GT_FORMAT = "synthetic-gt/1"
MIN_FLEXION_FOR_ROTATION_DEG = 30.0
#: abduction is NaN when the upper arm's projection on the frontal plane is shorter than this
MIN_PROJECTION = 0.3
ANGLE_NAMES = (
    "elbow_flexion",
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "forearm_pronation",
)


def _unit(v: Array) -> Array:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _perp(v: Array, axis: Array) -> Array:
    """``v`` made normal to the unit ``axis`` (row-wise), normalised."""
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def body_frame(l_shoulder: Array, r_shoulder: Array, r_hip: Array, side: str) -> Array:
    """``T_camera_body`` from three camera-frame points [m] (docs/conventions.md).

    x from the left to the right shoulder; z from the right hip towards the right shoulder, made
    normal to x; y = z × x; origin at the ``side`` shoulder.
    """
    x = _unit(r_shoulder - l_shoulder)
    z = _perp(r_shoulder - r_hip, x)
    origin = r_shoulder if side == "right" else l_shoulder
    return frames.transform(np.column_stack((x, np.cross(z, x), z)), origin)


def joint_angles_deg(
    shoulder: Array, elbow: Array, wrist: Array, index_mcp: Array, pinky_mcp: Array, side: str
) -> dict[str, Array]:
    """Anatomical angles [deg] of body-frame point series (each (n, 3)); see the module docstring."""
    mirror = np.array([1.0, 1.0, 1.0]) if side == "right" else np.array([-1.0, 1.0, 1.0])
    s, e, w, i, p = (
        np.atleast_2d(a) * mirror for a in (shoulder, elbow, wrist, index_mcp, pinky_mcp)
    )
    u, f = _unit(e - s), _unit(w - e)
    n = _perp(i - p, f)
    flex = np.degrees(np.arccos(np.clip(np.sum(u * f, axis=1), -1.0, 1.0)))
    y = np.broadcast_to([0.0, 1.0, 0.0], u.shape)
    r0 = _perp(y, u)
    rot = np.degrees(np.arctan2(np.sum(f * np.cross(u, r0), axis=1), np.sum(f * r0, axis=1)))
    rp = _perp(-u, f)
    pron = np.degrees(np.arctan2(np.sum(np.cross(rp, n) * -f, axis=1), np.sum(rp * n, axis=1)))
    undefined = flex < MIN_FLEXION_FOR_ROTATION_DEG
    rot[undefined] = np.nan
    pron[undefined] = np.nan
    abd = np.degrees(np.arctan2(u[:, 0], -u[:, 2]))
    abd[np.hypot(u[:, 0], u[:, 2]) < MIN_PROJECTION] = np.nan
    sflex = np.degrees(np.arcsin(np.clip(u[:, 1], -1.0, 1.0)))
    chart = arm_angles_from_joints(shoulder, elbow, wrist, side).as_dict()
    return {
        "elbow_flexion": flex,
        "shoulder_abduction": abd,
        "shoulder_flexion": sflex,
        "shoulder_rotation": rot,
        "forearm_pronation": pron,
        **{k: chart[k] for k in CHART_ANGLES},
    }


def wrist_rotation(elbow: Array, wrist: Array, index_mcp: Array, pinky_mcp: Array) -> Array:
    """Rotation matrices (n, 3, 3) of the wrist frame in the points' frame."""
    f = _unit(np.atleast_2d(wrist) - np.atleast_2d(elbow))
    n = _perp(np.atleast_2d(index_mcp) - np.atleast_2d(pinky_mcp), f)
    return np.stack((f, n, np.cross(f, n)), axis=-1)


@dataclass(frozen=True)
class GroundTruth:
    """Ground truth of one synthetic recording (all arrays per frame, shape (n_frames, ...)).

    Attributes:
        keypoints_camera: joint centre [m] in the camera frame per keypoint name.
        keypoints_pixel: projection (u, v) [px] of each joint centre.
        keypoints_visible: True where the joint's surface is what the camera sees at its pixel.
        T_camera_body: body frame of the first frame (orientation) at the exercising shoulder of
            the first frame; per-frame origins are ``shoulder_camera``.
        wrist_position_body: wrist centre [m] in the body frame (origin = that frame's shoulder).
        wrist_quat_body: w-x-y-z orientation of the wrist frame in the body frame.
        angles_deg: anatomical angles [deg] (NaN where undefined).
    """

    exercise: str
    arm: str
    scenario: str
    fps: float
    timestamps: Array
    intrinsics: Intrinsics
    limb_length_m: float
    upper_arm_length_m: float
    forearm_length_m: float
    trunk_yaw_deg: float
    T_world_camera: Array
    T_camera_body: Array
    keypoints_camera: dict[str, Array]
    keypoints_pixel: dict[str, Array]
    keypoints_visible: dict[str, NDArray[np.bool_]]
    wrist_position_body: Array
    wrist_quat_body: Array
    angles_deg: dict[str, Array]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.timestamps.shape[0])

    @property
    def shoulder_camera(self) -> Array:
        """Exercising shoulder per frame [m], camera frame."""
        return self.keypoints_camera[f"{self.arm}_shoulder"]

    def range_of_motion_deg(self, angle: str) -> float:
        """max - min of ``angle`` over the clip [deg] (NaN frames ignored)."""
        a = self.angles_deg[angle]
        return float(np.nanmax(a) - np.nanmin(a))

    def to_json(self) -> dict[str, Any]:
        def arr(a: Array) -> Any:
            if a.dtype.kind != "f":
                return a.tolist()
            out = np.round(a, 7).astype(object)
            out[np.isnan(a)] = None  # JSON has no NaN
            return out.tolist()

        i = self.intrinsics
        return {
            "format": GT_FORMAT,
            "exercise": self.exercise,
            "arm": self.arm,
            "scenario": self.scenario,
            "fps": self.fps,
            "timestamps": arr(self.timestamps),
            "intrinsics": {
                "width": i.width,
                "height": i.height,
                "fx": i.fx,
                "fy": i.fy,
                "cx": i.cx,
                "cy": i.cy,
            },
            "limb_length_m": self.limb_length_m,
            "upper_arm_length_m": self.upper_arm_length_m,
            "forearm_length_m": self.forearm_length_m,
            "trunk_yaw_deg": self.trunk_yaw_deg,
            "T_world_camera": arr(self.T_world_camera),
            "T_camera_body": arr(self.T_camera_body),
            "keypoints_camera": {k: arr(v) for k, v in self.keypoints_camera.items()},
            "keypoints_pixel": {k: arr(v) for k, v in self.keypoints_pixel.items()},
            "keypoints_visible": {k: v.tolist() for k, v in self.keypoints_visible.items()},
            "wrist_position_body": arr(self.wrist_position_body),
            "wrist_quat_body": arr(self.wrist_quat_body),
            "angles_deg": {k: arr(v) for k, v in self.angles_deg.items()},
            "extra": self.extra,
        }

    def save(self, path: str | Path) -> Path:
        out = Path(path)
        out.write_text(json.dumps(self.to_json()) + "\n", encoding="utf-8")
        return out


def _f(x: Any) -> Array:
    return np.asarray(x, dtype=float)  # None -> nan


def load_ground_truth(path: str | Path) -> GroundTruth:
    """Read a ground-truth file; ``path`` may also be the recording it belongs to."""
    p = ground_truth_path(Path(path)) if not str(path).endswith(".json") else Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputFileError(f"{p}: cannot read ground truth ({exc})") from None
    if d.get("format") != GT_FORMAT:
        raise InputFileError(f"{p}: format {d.get('format')!r} is not {GT_FORMAT!r}")
    return GroundTruth(
        exercise=d["exercise"],
        arm=d["arm"],
        scenario=d["scenario"],
        fps=float(d["fps"]),
        timestamps=_f(d["timestamps"]),
        intrinsics=Intrinsics(**d["intrinsics"]),
        limb_length_m=d["limb_length_m"],
        upper_arm_length_m=d["upper_arm_length_m"],
        forearm_length_m=d["forearm_length_m"],
        trunk_yaw_deg=d["trunk_yaw_deg"],
        T_world_camera=_f(d["T_world_camera"]),
        T_camera_body=_f(d["T_camera_body"]),
        keypoints_camera={k: _f(v) for k, v in d["keypoints_camera"].items()},
        keypoints_pixel={k: _f(v) for k, v in d["keypoints_pixel"].items()},
        keypoints_visible={k: np.asarray(v, dtype=bool) for k, v in d["keypoints_visible"].items()},
        wrist_position_body=_f(d["wrist_position_body"]),
        wrist_quat_body=_f(d["wrist_quat_body"]),
        angles_deg={k: _f(v) for k, v in d["angles_deg"].items()},
        extra=d.get("extra", {}),
    )


def ground_truth_path(recording: Path) -> Path:
    """Where the ground truth of ``recording`` lives: ``FOLDER/ground_truth.json`` or ``X.gt.json``."""
    if recording.suffix.lower() in (".db3", ".bag"):
        return recording.with_suffix(".gt.json")
    return recording / "ground_truth.json"


def build_ground_truth(
    keypoints_camera: dict[str, Array],
    side: str,
    intrinsics: Intrinsics,
    visible: dict[str, NDArray[np.bool_]] | None = None,
    **meta: Any,
) -> GroundTruth:
    """Derive body frame, wrist pose, angles and pixels from camera-frame joint centres (n, 3) [m].

    ``visible`` (per keypoint, (n,) bool) defaults to all True; ``meta`` fills the remaining
    :class:`GroundTruth` fields.
    """
    kp = keypoints_camera
    t_cb = body_frame(kp["left_shoulder"][0], kp["right_shoulder"][0], kp["right_hip"][0], side)
    r_bc = t_cb[:3, :3].T
    names = ("shoulder", "elbow", "wrist", "index_mcp", "pinky_mcp")
    pts_b = {k: (kp[f"{side}_{k}"] - kp[f"{side}_shoulder"]) @ r_bc.T for k in names}
    rots = wrist_rotation(pts_b["elbow"], pts_b["wrist"], pts_b["index_mcp"], pts_b["pinky_mcp"])
    q = quat.make_continuous(np.stack([quat.from_matrix(r) for r in rots]))
    angles = joint_angles_deg(
        pts_b["shoulder"],
        pts_b["elbow"],
        pts_b["wrist"],
        pts_b["index_mcp"],
        pts_b["pinky_mcp"],
        side,
    )
    pixels = {
        k: np.column_stack(
            (
                intrinsics.fx * v[:, 0] / v[:, 2] + intrinsics.cx,
                intrinsics.fy * v[:, 1] / v[:, 2] + intrinsics.cy,
            )
        )
        for k, v in kp.items()
    }
    if visible is None:
        visible = {k: np.ones(len(v), dtype=bool) for k, v in kp.items()}
    return GroundTruth(
        intrinsics=intrinsics,
        T_camera_body=t_cb,
        keypoints_camera=kp,
        keypoints_pixel=pixels,
        keypoints_visible=visible,
        wrist_position_body=pts_b["wrist"],
        wrist_quat_body=q,
        angles_deg=angles,
        arm=side,
        **meta,
    )


#: a joint counts as visible when the surface seen at its pixel is at most this far in front [m]
VISIBLE_SURFACE_DEPTH_M = 0.09
