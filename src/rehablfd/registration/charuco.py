"""The ChArUco calibration board: its definition, image, and pose in a camera image.

A ChArUco board is a chessboard whose white squares hold ArUco markers (Garrido-Jurado et al.,
Pattern Recognition 2014): markers identify the corners, chessboard corners localise them to a
fraction of a pixel. The board's frame is OpenCV's (origin at a corner of the board, x and y
along its edges, z normal to it). The board's marker ids start at :data:`BOARD_FIRST_ID`, so they
never clash with the handle's markers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import RehabError
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.registration.markers import (
    NO_DISTORTION,
    aruco_dictionary,
    camera_matrix,
    pose_from_rvec,
)

Array = NDArray[np.float64]
BOARD_FIRST_ID = 20
#: fewer chessboard corners than this give no pose
MIN_CORNERS = 6


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: squares along x and y, square and marker sides [m]."""

    squares_x: int = 5
    squares_y: int = 4
    square_m: float = 0.05
    marker_m: float = 0.037

    def board(self):  # type: ignore[no-untyped-def]
        """The ``cv2.aruco.CharucoBoard``."""
        import cv2

        n = (self.squares_x * self.squares_y) // 2
        ids = np.arange(BOARD_FIRST_ID, BOARD_FIRST_ID + n, dtype=np.int32)
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, aruco_dictionary(), ids
        )

    def corners_board(self) -> Array:
        """(n, 3) chessboard corners in the board frame [m], in the board's id order."""
        return np.asarray(self.board().getChessboardCorners(), float).reshape(-1, 3)

    def image(self, px_per_m: float) -> NDArray[np.uint8]:
        """The printable board as an (H, W) uint8 image at ``px_per_m`` (no margin)."""
        w = round(self.squares_x * self.square_m * px_per_m)
        h = round(self.squares_y * self.square_m * px_per_m)
        return np.asarray(self.board().generateImage((w, h), marginSize=0, borderBits=1), np.uint8)


def board_pose(rgb: NDArray[np.uint8], spec: BoardSpec, intrinsics: Intrinsics) -> Array:
    """``T_cam_board`` (4, 4) [m] of the board in an (H, W, 3) RGB image.

    Raises
    ------
    RehabError
        Fewer than :data:`MIN_CORNERS` chessboard corners are found.
    """
    import cv2

    board = spec.board()
    detector = cv2.aruco.CharucoDetector(board)
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    ch_corners, ch_ids, _, _ = detector.detectBoard(gray)
    n = 0 if ch_ids is None else len(ch_ids)
    if n < MIN_CORNERS:
        raise RehabError(f"calibration board: {n} chessboard corners found, need {MIN_CORNERS}")
    obj, img = board.matchImagePoints(ch_corners, ch_ids)
    ok, rvec, tvec = cv2.solvePnP(
        obj, img, camera_matrix(intrinsics), NO_DISTORTION, flags=cv2.SOLVEPNP_ITERATIVE
    )
    if not ok:
        raise RehabError("calibration board: no pose from its corners")
    return pose_from_rvec(rvec, tvec)
