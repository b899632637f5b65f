"""Simulated hand-eye calibration data: robot poses around a board and the board's corners seen
from each (projected through the true camera mount, with pixel noise), for the tests and for
:func:`rehablfd.sim.cameras.wrist.register.register_in_simulation`.

What is simulated: the flange poses (exact, as the robot reports them), the true mount
``T_flange_wrist_cam`` (:data:`SIM_T_FLANGE_WRIST_CAM`), the board's chessboard corners projected
by the pinhole model plus Gaussian pixel noise (``noise_px``, default 0.2 px, typical of sub-pixel
ChArUco corners); the board's pose is then solved from the noisy corners as on the real camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration.charuco import BoardSpec
from rehablfd.registration.markers import NO_DISTORTION, camera_matrix, pose_from_rvec
from rehablfd.sim.mjcf import look_at

__all__ = [
    "SIM_INTRINSICS",
    "SIM_T_FLANGE_WRIST_CAM",
    "CalibrationViews",
    "look_at",
    "simulate_calibration_views",
]

Array = NDArray[np.float64]


_DEFAULT_BOARD = BoardSpec()


def _rot(rotvec: Array) -> Array:
    import cv2

    return np.asarray(cv2.Rodrigues(np.asarray(rotvec, float))[0], float)


#: the simulated wrist camera's mount: 7 cm off the tool axis (flange -y), 3 cm along it, optical
#: axis tilted 8 deg away from the tool axis, image x along the flange x
SIM_T_FLANGE_WRIST_CAM: Array = frames.transform(
    _rot(np.array([np.radians(8.0), 0.0, 0.0])), np.array([0.0, -0.07, 0.03])
)
#: the simulated wrist D435's colour stream (640x480, fx = fy = 615 px)
SIM_INTRINSICS = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)


#: the calibration poses' elevation above the board [deg] and roll about the optical axis [deg]
ELEVATION_DEG = (40.0, 85.0)
ROLL_DEG = 60.0


@dataclass(frozen=True, eq=False)
class CalibrationViews:
    """Robot poses and the board's pose seen at each (what :func:`calibrate_hand_eye` takes)."""

    T_base_flanges: list[Array]
    T_cam_boards: list[Array]


def simulate_calibration_views(
    T_base_board: Array,
    *,
    T_flange_cam: Array = SIM_T_FLANGE_WRIST_CAM,
    intrinsics: Intrinsics = SIM_INTRINSICS,
    board: BoardSpec = _DEFAULT_BOARD,
    n_poses: int = 12,
    distance_m: float = 0.45,
    noise_px: float = 0.2,
    seed: int = 0,
) -> CalibrationViews:
    """Views of a board at ``T_base_board`` from ``n_poses`` camera poses on a cap above it.

    Each camera looks at the board's centre from ``distance_m`` [m] at a random elevation
    (:data:`ELEVATION_DEG`) and azimuth, rolled by up to ±:data:`ROLL_DEG`; the flange pose follows through the mount.
    """
    import cv2

    rng = np.random.default_rng(seed)
    obj = board.corners_board()
    centre_board = np.array(
        [board.squares_x * board.square_m / 2, board.squares_y * board.square_m / 2, 0.0]
    )
    centre = frames.apply(T_base_board, centre_board)
    normal = T_base_board[:3, 2]
    k = camera_matrix(intrinsics)
    flanges: list[Array] = []
    cams: list[Array] = []
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    while len(flanges) < n_poses:
        elev, az = (
            np.radians(rng.uniform(ELEVATION_DEG[0], ELEVATION_DEG[1])),
            rng.uniform(0, 2 * np.pi),
        )
        d = np.cos(elev) * (np.cos(az) * e1 + np.sin(az) * e2) + np.sin(elev) * normal
        T_base_cam = look_at(centre + distance_m * d, centre, up=e2 if abs(d @ e2) < 0.9 else e1)
        T_base_cam[:3, :3] = T_base_cam[:3, :3] @ _rot(
            np.array([0.0, 0.0, np.radians(rng.uniform(-ROLL_DEG, ROLL_DEG))])
        )
        T_cam_board = frames.invert(T_base_cam) @ T_base_board
        p = frames.apply(T_cam_board, obj)
        if np.any(p[:, 2] < 0.1):
            continue
        uv = p[:, :2] / p[:, 2:] * [intrinsics.fx, intrinsics.fy] + [intrinsics.cx, intrinsics.cy]
        if np.any((uv < 0) | (uv > [intrinsics.width - 1, intrinsics.height - 1])):
            continue
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
        _, rvec, tvec = cv2.solvePnP(obj, uv, k, NO_DISTORTION, flags=cv2.SOLVEPNP_ITERATIVE)
        flanges.append(T_base_cam @ frames.invert(T_flange_cam))
        cams.append(pose_from_rvec(rvec, tvec))
    return CalibrationViews(flanges, cams)
