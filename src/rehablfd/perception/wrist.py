"""The wrist centre refined from the hand landmarks.

Two steps: by default (``ReconstructParams.hand_wrist``, :func:`fuse_hand_wrist`) the hand
model's own wrist landmark, gated and averaged with the body model's wrist; optionally after it
(``wrist_from_hand``, :func:`refine_wrist`) the wrist from the middle knuckle, described next.

Body models place the wrist keypoint loosely (on the renders MediaPipe Pose puts it ~4.5 cm up
the forearm whenever the elbow is bent); the hand model's knuckles are sharper. The wrist joint
centre lies about :data:`WRIST_TO_MCP3_M` behind the middle finger's MCP knuckle ``M`` along the
hand, and the hand continues the forearm, so ::

    W_hand = M - WRIST_TO_MCP3_M * unit(M - E)

The correction ``W_hand - W_body`` (where both exist and it is below :data:`MAX_CORRECTION_M`) is
interpolated in time over the frames without a hand and added to the body model's wrist: the
hand fixes the bias, the body model keeps the frame-to-frame detail, and nothing jumps when the
hand drops out. Farther than ``max_bridge_s`` from a frame with the hand, and without any hand,
the wrist is left as it was.

On the rendered clips the body model's wrist pixel lies up the forearm and the hand model's
knuckles close to the truth, but the step's gain on one set of clips does not hold on a second
one, and the longer forearm it perceives makes `rehab demo`'s strapped patient time out in the
assisted calibration: so it is off by default (the figures: docs/perception.md, "The shoulder
fixed in the trunk and the knuckle wrist").

Anthropometry: wrist crease to the 3rd MCP ≈ 0.46 of the hand length (≈ 0.108 of the stature,
Winter 2009, Table 4.1), i.e. 8.5 cm for a 1.72 m adult.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
WRIST_TO_MCP3_M = 0.085
MAX_CORRECTION_M = 0.08


def _bridged(
    times: Array, where: NDArray[np.bool_], values: Array, max_bridge_s: float
) -> tuple[Array, NDArray[np.bool_]]:
    """``values`` (n, 3) known ``where`` (n,), linearly interpolated in ``times`` over the other
    frames, and which frames lie within ``max_bridge_s`` of a known one."""
    tb = times[where]
    full = np.column_stack([np.interp(times, tb, values[where, i]) for i in range(values.shape[1])])
    j = (
        np.clip(np.searchsorted(tb, times), 1, len(tb) - 1)
        if len(tb) > 1
        else np.zeros(len(times), dtype=int)
    )
    gap = np.minimum(np.abs(times - tb[j]), np.abs(times - tb[np.maximum(j - 1, 0)]))
    return full, gap <= max_bridge_s


def refine_wrist(
    times: Array, wrist: Array, elbow: Array, middle_mcp: Array, max_bridge_s: float = 0.5
) -> tuple[Array, int]:
    """(refined wrist (n, 3) [m], number of frames where the hand gave the correction).

    All inputs camera frame, (n, 3), NaN where missing; ``times`` (n,) [s] increasing; ``wrist``
    is not modified. The correction is interpolated up to ``max_bridge_s`` from a frame that
    gave it (as in :class:`HandWristFusion`); farther, the wrist is kept.
    """
    axis = middle_mcp - elbow
    with np.errstate(invalid="ignore"):
        w_hand = middle_mcp - WRIST_TO_MCP3_M * axis / np.linalg.norm(axis, axis=1, keepdims=True)
    corr = w_hand - wrist
    ok = np.all(np.isfinite(corr), axis=1) & (
        np.linalg.norm(np.nan_to_num(corr, nan=1e9), axis=1) < MAX_CORRECTION_M
    )
    if not ok.any():
        return wrist.copy(), 0
    smooth, near = _bridged(times, ok, corr, max_bridge_s)
    return np.where(near[:, None], wrist + smooth, wrist), int(ok.sum())


@dataclass(frozen=True)
class HandWristFusion:
    """How the hand model's wrist landmark is fused with the body model's wrist.

    Two detectors estimate the same joint: the body model's wrist (on the renders ~8-10 px off,
    up the forearm when the elbow is bent) and the hand model's wrist (3-7 px, but it fits the
    wrong hand or nothing at times). Where the hand was found and its pixel lies within
    ``gate_fraction`` of the image forearm length (body elbow -> body wrist) of the body model's
    wrist, the fused wrist is ``body + hand_weight * (hand - body)`` (0.5: the plain mean of two
    estimates of equal weight); farther, the hand is a different hand or a mis-fit and is not
    used. Between such frames the difference ``hand - body`` is interpolated in time (up to
    ``max_bridge_s`` from a used frame), so the body model's frame-to-frame motion is kept and
    nothing jumps where the hand drops out.
    """

    gate_fraction: float = 0.6
    max_bridge_s: float = 0.5
    #: weight of the hand's landmark (1: the hand's alone, 0: the body model's)
    hand_weight: float = 0.5


def fuse_hand_wrist(
    times: Array,
    body_wrist: Array,
    hand_wrist: Array,
    uv_body_wrist: Array,
    uv_hand_wrist: Array,
    uv_elbow: Array,
    params: HandWristFusion = HandWristFusion(),
) -> tuple[Array, NDArray[np.bool_]]:
    """(fused wrist (n, 3) [m], frames where the hand's wrist was used), camera frame.

    ``body_wrist`` / ``hand_wrist`` (n, 3): the two landmarks lifted to joint centres (same
    surface offset), NaN where missing; ``uv_*`` (n, 2) [px] their pixels and the body elbow's;
    ``times`` (n,) [s], increasing. Where only the hand's landmark exists it stands in for the
    body's (``hand - (1 - hand_weight) * difference``, the difference interpolated as above).
    """
    forearm_px = np.linalg.norm(uv_body_wrist - uv_elbow, axis=1)
    apart = np.linalg.norm(uv_hand_wrist - uv_body_wrist, axis=1)
    have_hand = np.all(np.isfinite(hand_wrist), axis=1)
    have_body = np.all(np.isfinite(body_wrist), axis=1)
    with np.errstate(invalid="ignore"):
        gated = have_hand & (
            ~have_body | ~np.isfinite(apart) | (apart <= params.gate_fraction * forearm_px)
        )
    out = np.array(body_wrist, dtype=float)
    both = gated & have_body
    diff = np.zeros_like(out)
    near = np.zeros(len(out), dtype=bool)
    if both.any():
        diff, near = _bridged(times, both, hand_wrist - body_wrist, params.max_bridge_s)
    w = params.hand_weight
    out = np.where((near & have_body)[:, None], body_wrist + w * diff, out)
    only_hand = gated & ~have_body
    out[only_hand] = hand_wrist[only_hand] - (1.0 - w) * np.where(
        near[only_hand, None], diff[only_hand], 0.0
    )
    return out, gated
