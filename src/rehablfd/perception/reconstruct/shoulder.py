"""The exercising shoulder, the body frame's origin, without the readings of something in front
of it: before the arm is placed from it (stage 2a) and as the origin (stage 5)."""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import RehabError
from rehablfd.perception.arm_fit import point_segment_distance
from rehablfd.perception.body_frame import body_frames, trunk_anchored_origin
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.gaps import KeypointLostError, bridge_gaps, format_runs, runs
from rehablfd.perception.reconstruct.params import PLANE_CLEARANCE_M, Array, ReconstructParams, kp
from rehablfd.perception.reconstruct.series import TRUNK_KEYPOINTS, Prepared, smooth_finite_runs
from rehablfd.perception.smoothing import SmoothingParams, lowpass_zero_phase


def unoccluded_shoulder(
    raw: Array,
    smoothed: Array,
    carried: Array,
    times: Array,
    frames: NDArray[np.int64],
    fps: float,
    params: ReconstructParams,
    notes: list[str],
) -> Array:
    """The shoulder keypoint (m, 3) [m] without the readings of something in front of it.

    A reading (``raw``, before bridging and smoothing) nearer than the trunk-carried shoulder
    (``carried``) by more than ``params.shoulder_occluder_m`` is an occluder's: an occluder only
    reads nearer, and a hand or forearm passing in front of the shoulder does (docs/perception.md,
    "A hand in front of the shoulder"). Those readings are dropped and the keypoint bridged
    and smoothed again (``smoothed`` is the series before); over a gap longer than the gap rule
    allows, the keypoint keeps its pixel and takes the carried range. Its pixel, and so its rise
    with the raised arm, is the keypoint's throughout.
    """
    margin = params.shoulder_occluder_m
    if margin is None:
        return smoothed
    hidden = _occluded_readings(raw, carried, margin)
    if not hidden.any():
        return smoothed
    note = (
        f"shoulder: the depth read something in front of it in frames {format_runs(frames, runs(hidden))}; "
        "those readings were dropped"
    )
    if note not in notes:
        notes.append(note)
    r_tr = np.linalg.norm(carried, axis=1)
    r_s = np.linalg.norm(smoothed, axis=1)
    moved = smoothed / r_s[:, None] * r_tr[:, None]  # the keypoint's pixel at the carried range
    cleaned = raw.copy()
    cleaned[hidden] = np.nan
    try:
        cleaned, _ = bridge_gaps(times, cleaned, frames, "shoulder", params.gaps)
    except KeypointLostError:
        cleaned = raw.copy()
        cleaned[hidden] = moved[hidden]
    rest = ~np.all(np.isfinite(cleaned), axis=1)  # at the clip's ends, where nothing bridges
    cleaned[rest] = moved[rest]
    return smooth_finite_runs(cleaned, fps, params.smoothing)


def _occluded_readings(raw: Array, carried: Array, margin_m: float) -> NDArray[np.bool_]:
    """Frames whose reading (m, 3) [m] is nearer the camera than ``carried`` by more than ``margin_m``."""
    r_raw = np.linalg.norm(raw, axis=1)
    r_tr = np.linalg.norm(carried, axis=1)
    return np.isfinite(r_raw) & np.isfinite(r_tr) & (r_tr - r_raw > margin_m)


def _arm_covers(
    points: Array, out: Array, arm: str, intrinsics: Intrinsics, clearance_m: float
) -> NDArray[np.bool_]:
    """Frames where the image of the exercising arm (the upper arm's distal half, the forearm, the
    hand) passes within ``clearance_m`` of ``points`` (m, 3) [m] (at the points' depth)."""

    def px(q: Array) -> Array:
        return np.column_stack(
            (
                intrinsics.fx * q[:, 0] / q[:, 2] + intrinsics.cx,
                intrinsics.fy * q[:, 1] / q[:, 2] + intrinsics.cy,
            )
        )

    s, e, w = (out[:, kp(f"{arm}_{j}")] for j in ("shoulder", "elbow", "wrist"))
    hand = np.where(np.isfinite(out[:, kp("middle_mcp")]), out[:, kp("middle_mcp")], w)
    chain = [0.5 * (s + e), e, w, hand]
    target = px(points)
    radius = clearance_m * intrinsics.fx / points[:, 2]
    covered = np.zeros(len(points), dtype=bool)
    for a, b in itertools.pairwise(chain):
        d = point_segment_distance(target, px(a), px(b))
        covered |= np.nan_to_num(d, nan=np.inf) < radius
    return covered


def _shoulder_on_trunk_plane(raw: Array, trunk: dict[str, Array], arm: str) -> Array:
    """The exercising shoulder's pixel ray (``raw`` (m, 3) [m]) met with the trunk's frontal plane:
    the plane through the other shoulder spanned by the hips' lateral axis and the trunk's up
    (other shoulder minus the hips' midpoint). The shoulders lie in it when the thorax turns with
    the pelvis; an arm held in front of the shoulder (a reach or a horizontal sweep that starts
    forward) cannot move it, unlike the shoulder's own depth reading or a reference placed over
    the clip's first frames. NaN where a point is missing or the ray runs along the plane."""
    other = "left" if arm == "right" else "right"
    s_o = trunk[f"{other}_shoulder"]
    lateral = trunk[f"{arm}_hip"] - trunk[f"{other}_hip"]
    up = s_o - 0.5 * (trunk["left_hip"] + trunk["right_hip"])
    normal = np.cross(lateral, up)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    d = raw / np.linalg.norm(raw, axis=1, keepdims=True)
    den = np.sum(normal * d, axis=1)
    t = np.sum(normal * s_o, axis=1) / np.where(np.abs(den) > 0.2, den, np.nan)
    return d * t[:, None]


def _shoulder_onto_trunk_plane(
    out: Array,
    trunk: dict[str, Array],
    times: Array,
    frames: NDArray[np.int64],
    fps: float,
    intrinsics: Intrinsics,
    params: ReconstructParams,
    margin_m: float,
    notes: list[str],
) -> None:
    """The exercising shoulder's readings (in ``out``, in place) nearer than the trunk's frontal
    plane by more than ``margin_m`` where the arm's image covers it, put on the plane; ``trunk``'s
    smoothed shoulder made again from them."""
    arm = params.arm
    other = "left" if arm == "right" else "right"
    sk = kp(f"{arm}_shoulder")
    on_plane = _shoulder_on_trunk_plane(out[:, sk], trunk, arm)
    # the plane needs the other shoulder and the hips themselves: not where the arm covers one
    carriers_covered = np.zeros(len(out), dtype=bool)
    for name in (f"{other}_shoulder", "left_hip", "right_hip"):
        carriers_covered |= _arm_covers(out[:, kp(name)], out, arm, intrinsics, PLANE_CLEARANCE_M)
    on_plane[carriers_covered] = np.nan
    # an occluder of the shoulder is the arm itself: its image must cover the shoulder's
    hidden = _occluded_readings(out[:, sk], on_plane, margin_m) & _arm_covers(
        out[:, sk], out, arm, intrinsics, PLANE_CLEARANCE_M
    )
    if hidden.any():
        notes.append(
            f"shoulder: the arm covered it in frames {format_runs(frames, runs(hidden))}; placed on "
            "the plane of the other shoulder and the hips there"
        )
        out[hidden, sk] = on_plane[hidden]
        series, _ = bridge_gaps(times, out[:, sk].copy(), frames, "shoulder", params.gaps)
        trunk[f"{arm}_shoulder"] = smooth_finite_runs(series, fps, params.smoothing)


def clear_shoulder_before_arm(
    out: Array,
    trunk_series: dict[int, Prepared],
    times: Array,
    frames: NDArray[np.int64],
    fps: float,
    intrinsics: Intrinsics,
    params: ReconstructParams,
    first_window: int,
    notes: list[str],
) -> None:
    """The exercising shoulder's readings of something in front of it replaced (in place) before
    the elbow is placed from it.

    A hand reaching towards the camera passes in front of its own shoulder: the shoulder then reads
    the hand, up to an arm's length nearer, and the elbow solved at the upper arm's length from
    that point lands on the root behind it, at the true shoulder (the upper arm collapses, the
    limb length and the path follow). The trunk keypoints do not depend on the arm, so the trunk
    frame (from ``trunk_series``, :func:`~rehablfd.perception.reconstruct.series.prepare_trunk`),
    the trunk-carried shoulder and the occluder test (:func:`unoccluded_shoulder`) can run first;
    the readings it drops take its bridged values. A trunk too incomplete for this is left to the
    main pass, which reports it.
    """
    if params.shoulder_occluder_m is None:
        return
    if any(kp(name) not in trunk_series for name in TRUNK_KEYPOINTS):
        return
    arm = params.arm
    other = "left" if arm == "right" else "right"
    trunk = {name: trunk_series[kp(name)].smoothed for name in TRUNK_KEYPOINTS}
    sk = kp(f"{arm}_shoulder")
    if params.shoulder_plane_occluder_m is not None:
        _shoulder_onto_trunk_plane(
            out,
            trunk,
            times,
            frames,
            fps,
            intrinsics,
            params,
            params.shoulder_plane_occluder_m,
            notes,
        )
    rot, origin = body_frames(
        trunk["left_shoulder"],
        trunk["right_shoulder"],
        trunk["right_hip"],
        arm,
        params.body_frame,
        frames,
        first_window=first_window,
    )
    carriers = np.stack([trunk[n] for n in (f"{other}_shoulder", "left_hip", "right_hip")], axis=1)
    try:
        carried = trunk_anchored_origin(trunk[f"{arm}_shoulder"], carriers, rot, first_window)
    except RehabError:
        return
    carried = lowpass_zero_phase(carried, fps, SmoothingParams(cutoff_hz=params.trunk_cutoff_hz))
    hidden = _occluded_readings(out[:, sk], carried, params.shoulder_occluder_m)
    if hidden.any():
        cleaned = unoccluded_shoulder(
            out[:, sk], origin, carried, times, frames, fps, params, notes
        )
        out[hidden, sk] = cleaned[hidden]


def body_origin(
    out: Array,
    origin: Array,
    raw_shoulder: Array,
    rot: Array,
    times: Array,
    frames: NDArray[np.int64],
    fps: float,
    params: ReconstructParams,
    first_window: int,
    notes: list[str],
) -> Array:
    """The body frame's origin (m, 3) [m] by ``params.shoulder``, written into ``out``'s exercising
    shoulder (in place).

    ``'trunk'``: the shoulder carried by the trunk (other shoulder and hips) from where it sat in
    the first window, low-passed at ``trunk_cutoff_hz``. ``'keypoint'``: the shoulder keypoint
    (``origin``, bridged and smoothed), with the readings (``raw_shoulder``) of something in
    front of it replaced by way of the carried one (:func:`unoccluded_shoulder`); without a
    trunk to carry it, the keypoint as it is.
    """
    arm = params.arm
    if params.shoulder == "trunk" or params.shoulder_occluder_m is not None:
        other = "left" if arm == "right" else "right"
        carriers = np.stack(
            [out[:, kp(n)] for n in (f"{other}_shoulder", "left_hip", "right_hip")], axis=1
        )
        try:
            carried = trunk_anchored_origin(
                out[:, kp(f"{arm}_shoulder")], carriers, rot, first_window
            )
        except RehabError:
            if params.shoulder == "trunk":
                raise
            carried = None  # no trunk to carry a shoulder with: the keypoint as it is
        if carried is not None:
            carried = lowpass_zero_phase(
                carried, fps, SmoothingParams(cutoff_hz=params.trunk_cutoff_hz)
            )
            if params.shoulder == "trunk":
                origin = carried
            else:
                origin = unoccluded_shoulder(
                    raw_shoulder, origin, carried, times, frames, fps, params, notes
                )
        out[:, kp(f"{arm}_shoulder")] = origin
    return origin
