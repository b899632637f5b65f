"""The wrist centre refined from the hand landmarks.

Body models place the wrist keypoint loosely (on the renders MediaPipe Pose puts it ~4.5 cm up
the forearm whenever the elbow is bent); the hand model's knuckles are sharper. The wrist joint
centre lies about :data:`WRIST_TO_MCP3_M` behind the middle finger's MCP knuckle ``M`` along the
hand, and the hand continues the forearm, so ::

    W_hand = M - WRIST_TO_MCP3_M * unit(M - E)

The correction ``W_hand - W_body`` (where both exist and it is below :data:`MAX_CORRECTION_M`) is
interpolated in time over the frames without a hand and added to the body model's wrist: the
hand fixes the bias, the body model keeps the frame-to-frame detail, and nothing jumps when the
hand drops out. Without any hand the body model's wrist is kept.

Anthropometry: wrist crease to the 3rd MCP ≈ 0.46 of the hand length (≈ 0.108 of the stature,
Winter 2009, Table 4.1), i.e. 8.5 cm for a 1.72 m adult.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
WRIST_TO_MCP3_M = 0.085
MAX_CORRECTION_M = 0.08


def refine_wrist(times: Array, wrist: Array, elbow: Array, middle_mcp: Array) -> tuple[Array, int]:
    """(refined wrist (n, 3) [m], number of frames where the hand gave the correction).

    All inputs camera frame, (n, 3), NaN where missing; ``wrist`` is not modified.
    """
    axis = middle_mcp - elbow
    w_hand = middle_mcp - WRIST_TO_MCP3_M * axis / np.linalg.norm(axis, axis=1, keepdims=True)
    corr = w_hand - wrist
    ok = np.all(np.isfinite(corr), axis=1) & (np.linalg.norm(np.nan_to_num(corr, nan=1e9), axis=1) < MAX_CORRECTION_M)
    if not ok.any():
        return wrist.copy(), 0
    smooth = np.column_stack([np.interp(times, times[ok], corr[ok, i]) for i in range(3)])
    return wrist + smooth, int(ok.sum())
