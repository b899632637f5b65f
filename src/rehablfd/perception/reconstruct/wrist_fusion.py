"""Stage 2: the wrist from both models: the hand model's wrist landmark fused with the body
model's (:func:`~rehablfd.perception.wrist.fuse_hand_wrist`), optionally refined with the middle
knuckle (:func:`~rehablfd.perception.wrist.refine_wrist`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.observe import Observations
from rehablfd.perception.reconstruct.clip import Clip
from rehablfd.perception.reconstruct.params import Array, ReconstructParams, kp
from rehablfd.perception.wrist import fuse_hand_wrist, refine_wrist


def fuse_wrist(
    obs: Observations, clip: Clip, out: Array, params: ReconstructParams, notes: list[str]
) -> tuple[Array, NDArray[np.bool_]]:
    """The wrist of ``out`` (m, k, 3) fused and refined (in place).

    Returns the fused wrist before the knuckle refinement (m, 3) [m] and, per kept frame and
    keypoint, whether observe took the depth from the bone's own surface (m, k) (not for a wrist
    that came from the hand model).
    """
    arm = params.arm
    wk = kp(f"{arm}_wrist")
    hand_used = np.zeros(len(clip.kept), dtype=bool)
    if params.hand_wrist is not None:
        hk = kp("hand_wrist")
        hand = out[:, hk]
        # re-offset the hand landmark's reading to the wrist's surface-to-centre offset
        t_h = np.linalg.norm(hand, axis=1, keepdims=True)
        hand = (
            hand
            / t_h
            * (
                t_h
                - params.offsets.for_keypoint("hand_wrist")
                + params.offsets.for_keypoint(f"{arm}_wrist")
            )
        )
        uv = obs.uv[clip.kept]
        out[:, wk], hand_used = fuse_hand_wrist(
            clip.times,
            out[:, wk],
            hand,
            uv[:, wk],
            uv[:, hk],
            uv[:, kp(f"{arm}_elbow")],
            params.hand_wrist,
        )
        if hand_used.any():
            notes.append(
                f"wrist: body and hand model landmarks fused in {int(hand_used.sum())} of {len(clip.kept)} frames"
            )
    fused_wrist = out[:, wk].copy()
    if params.wrist_from_hand:
        out[:, wk], _ = refine_wrist(
            clip.times, out[:, wk], out[:, kp(f"{arm}_elbow")], out[:, kp("middle_mcp")]
        )
    from_bone = (
        np.zeros(out.shape[:2], dtype=bool)
        if obs.depth_from_bone is None
        else obs.depth_from_bone[clip.kept].copy()
    )
    from_bone[hand_used, wk] = False
    return fused_wrist, from_bone
