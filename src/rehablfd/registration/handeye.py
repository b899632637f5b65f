"""Hand-eye calibration of the wrist camera: ``T_flange_wrist_cam`` (eye-in-hand).

The robot holds the camera at ``n`` poses ``T_base_flange_i`` looking at a calibration target
(a ChArUco board, :mod:`rehablfd.registration.charuco`) that stays still in the base frame; each
image gives the board's pose ``T_wrist_cam_board_i``. The unknown ``X = T_flange_wrist_cam``
satisfies, for every pair ``(i, j)``, ``A X = X B`` with ``A = T_base_flange_i^-1 T_base_flange_j``
and ``B = T_cam_board_i T_cam_board_j^-1`` (Tsai & Lenz, IEEE T-RA 1989). OpenCV's
``cv2.calibrateHandEye`` solves it (Park & Martin's method by default: Park & Martin, IEEE T-RA
1994). The residual reported is the spread of the implied board pose
``T_base_board_i = T_base_flange_i X T_cam_board_i`` around its mean: zero for perfect data.

File format (JSON, ``rehab-lfd/hand-eye``): ``T_flange_wrist_cam`` (4x4), the camera's intrinsics,
the residuals and the number of poses; :func:`load_hand_eye` checks the transform is rigid, the
camera sits within :data:`MAX_CAMERA_OFFSET_M` of the flange and the residuals are below the
acceptance limits.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import InputFileError, ParameterError, RehabError
from rehablfd.files import read_versioned_json
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics, check_intrinsics

Array = NDArray[np.float64]

HAND_EYE_FORMAT = "rehab-lfd/hand-eye"
HAND_EYE_VERSION = 1
#: a wrist camera is mounted within this distance of the flange [m]
MAX_CAMERA_OFFSET_M = 0.30
#: acceptance limits of a calibration: board-pose spread [m] and [deg]
MAX_RESIDUAL_TRANSLATION_M = 0.005
MAX_RESIDUAL_ROTATION_DEG = 1.0
#: fewer poses than this cannot constrain the rotation reliably
MIN_POSES = 5
METHODS: dict[str, int] = {
    "park": 1,  # cv2.CALIB_HAND_EYE_PARK
    "tsai": 0,  # cv2.CALIB_HAND_EYE_TSAI
    "horaud": 2,
    "andreff": 3,
    "daniilidis": 4,
}


@dataclass(frozen=True, eq=False)
class HandEye:
    """The wrist camera's calibration.

    Attributes
    ----------
    T_flange_wrist_cam : (4, 4) the camera's optical frame (OpenCV axes) in the flange frame.
    intrinsics : the colour stream's pinhole intrinsics [px].
    residual_translation_m : RMS spread of the implied target position [m].
    residual_rotation_deg : RMS spread of the implied target orientation [deg].
    n_poses : number of robot poses used.
    method : the OpenCV hand-eye method.
    """

    T_flange_wrist_cam: Array
    intrinsics: Intrinsics
    residual_translation_m: float
    residual_rotation_deg: float
    n_poses: int
    method: str = "park"


def _rotation_angle_deg(r: Array) -> float:
    c = (float(np.trace(r)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _check_pose_list(poses: Sequence[ArrayLike], name: str) -> list[Array]:
    return [frames.check_transform(p, f"{name}[{i}]", tol=1e-5) for i, p in enumerate(poses)]


def target_spread(
    T_base_flanges: Sequence[Array], T_cam_targets: Sequence[Array], T_flange_cam: Array
) -> tuple[float, float]:
    """RMS spread ([m], [deg]) of ``T_base_target_i = T_base_flange_i X T_cam_target_i``.

    The rotation spread is about the chordal mean (SVD projection of the summed rotations).
    """
    implied = [f @ T_flange_cam @ c for f, c in zip(T_base_flanges, T_cam_targets)]
    p = np.array([t[:3, 3] for t in implied])
    dp = p - p.mean(axis=0)
    u, _, vt = np.linalg.svd(sum(t[:3, :3] for t in implied))
    r_mean = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    ang = np.array([_rotation_angle_deg(r_mean.T @ t[:3, :3]) for t in implied])
    return float(np.sqrt(np.mean(np.sum(dp**2, axis=1)))), float(np.sqrt(np.mean(ang**2)))


def calibrate_hand_eye(
    T_base_flanges: Sequence[ArrayLike],
    T_cam_targets: Sequence[ArrayLike],
    intrinsics: Intrinsics,
    method: str = "park",
) -> HandEye:
    """Solve ``A X = X B`` for ``X = T_flange_wrist_cam`` with ``cv2.calibrateHandEye``.

    Parameters
    ----------
    T_base_flanges : n robot poses (4, 4) [m], from the robot's forward kinematics.
    T_cam_targets : the target's pose (4, 4) [m] seen by the camera at each robot pose.
    intrinsics : the camera's intrinsics (stored with the result).
    method : one of :data:`METHODS`.

    Raises
    ------
    ParameterError
        Fewer than :data:`MIN_POSES` poses, lists of different lengths, an unknown method or a
        non-rigid transform.
    RehabError
        The solution is not finite (degenerate motions: rotate the wrist about at least two axes).
    """
    import cv2

    if method not in METHODS:
        raise ParameterError(f"hand-eye method must be one of {', '.join(METHODS)}, got {method!r}")
    flanges = _check_pose_list(T_base_flanges, "T_base_flanges")
    cams = _check_pose_list(T_cam_targets, "T_cam_targets")
    if len(flanges) != len(cams):
        raise ParameterError(f"hand-eye: {len(flanges)} robot poses but {len(cams)} target poses")
    if len(flanges) < MIN_POSES:
        raise ParameterError(f"hand-eye: need at least {MIN_POSES} poses, got {len(flanges)}")
    r, t = cv2.calibrateHandEye(
        [f[:3, :3] for f in flanges],
        [f[:3, 3].reshape(3, 1) for f in flanges],
        [c[:3, :3] for c in cams],
        [c[:3, 3].reshape(3, 1) for c in cams],
        method=METHODS[method],
    )
    X = frames.transform(np.asarray(r, float), np.asarray(t, float).ravel())
    if not np.all(np.isfinite(X)):
        raise RehabError(
            "hand-eye: no solution (the robot poses must rotate the wrist about two or more axes)"
        )
    u, _, vt = np.linalg.svd(X[:3, :3])
    X[:3, :3] = u @ vt
    res_t, res_r = target_spread(flanges, cams, X)
    return HandEye(X, intrinsics, res_t, res_r, len(flanges), method)


def save_hand_eye(path: str | Path, he: HandEye) -> None:
    """Write ``he`` as JSON (:data:`HAND_EYE_FORMAT`)."""
    k = he.intrinsics
    doc = {
        "format": HAND_EYE_FORMAT,
        "version": HAND_EYE_VERSION,
        "T_flange_wrist_cam": np.asarray(he.T_flange_wrist_cam, float).tolist(),
        "intrinsics": {
            "width": k.width,
            "height": k.height,
            "fx": k.fx,
            "fy": k.fy,
            "cx": k.cx,
            "cy": k.cy,
        },
        "residual_translation_m": he.residual_translation_m,
        "residual_rotation_deg": he.residual_rotation_deg,
        "n_poses": he.n_poses,
        "method": he.method,
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def _field(doc: dict[str, Any], name: str, path: str | Path) -> Any:
    if name not in doc:
        raise InputFileError(f"hand-eye {path}: missing field {name!r}")
    return doc[name]


def load_hand_eye(path: str | Path) -> HandEye:
    """Read and check a hand-eye file (:class:`InputFileError` naming the field otherwise)."""
    doc = read_versioned_json(path, HAND_EYE_FORMAT, HAND_EYE_VERSION, "hand-eye")
    try:
        X = frames.check_transform(
            np.asarray(_field(doc, "T_flange_wrist_cam", path), float), "T_flange_wrist_cam"
        )
    except (ParameterError, TypeError, ValueError) as exc:
        raise InputFileError(f"hand-eye {path}: field 'T_flange_wrist_cam': {exc}") from None
    offset = float(np.linalg.norm(X[:3, 3]))
    if offset > MAX_CAMERA_OFFSET_M:
        raise InputFileError(
            f"hand-eye {path}: field 'T_flange_wrist_cam': camera {offset:.3f} m from the flange "
            f"(a wrist camera is within {MAX_CAMERA_OFFSET_M} m)"
        )
    k = _field(doc, "intrinsics", path)
    try:
        intr = Intrinsics(
            int(k["width"]),
            int(k["height"]),
            float(k["fx"]),
            float(k["fy"]),
            float(k["cx"]),
            float(k["cy"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputFileError(f"hand-eye {path}: field 'intrinsics': {exc!r}") from None
    try:
        check_intrinsics(intr)
    except ParameterError as exc:
        raise InputFileError(f"hand-eye {path}: field 'intrinsics': {exc}") from None
    res_t = float(_field(doc, "residual_translation_m", path))
    res_r = float(_field(doc, "residual_rotation_deg", path))
    if not (res_t <= MAX_RESIDUAL_TRANSLATION_M and res_r <= MAX_RESIDUAL_ROTATION_DEG):
        raise InputFileError(
            f"hand-eye {path}: residuals {res_t * 1e3:.1f} mm / {res_r:.2f} deg exceed "
            f"{MAX_RESIDUAL_TRANSLATION_M * 1e3:.0f} mm / {MAX_RESIDUAL_ROTATION_DEG} deg: recalibrate"
        )
    return HandEye(
        X, intr, res_t, res_r, int(_field(doc, "n_poses", path)), str(doc.get("method", "park"))
    )
