"""Stages 3 and 4: bridge the keypoints' short dropouts, drop what stays unplaced at the clip's
ends, low-pass every series; the thumb-side direction from the knuckles, likewise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.gaps import KeypointLostError, bridge_gaps, format_runs, runs
from rehablfd.perception.knuckles import thumb_directions
from rehablfd.perception.observe import ALL_KEYPOINTS, Observations
from rehablfd.perception.reconstruct.clip import Clip, why_missing
from rehablfd.perception.reconstruct.params import Array, ReconstructParams, kp
from rehablfd.perception.smoothing import SmoothingParams, lowpass_zero_phase


def smooth_finite_runs(series: Array, fps: float, params: SmoothingParams) -> Array:
    """Low-pass each run of finite rows separately; NaN rows stay NaN."""
    out = series.copy()
    ok = np.all(np.isfinite(series), axis=1)
    for a, b in runs(ok):
        out[a : b + 1] = lowpass_zero_phase(series[a : b + 1], fps, params)
    return out


#: the trunk's keypoints, which the arm does not move
TRUNK_KEYPOINTS = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Prepared:
    """One keypoint's series (m, 3) [m] as read, bridged (with the bridged samples (m,)) and smoothed."""

    reading: Array
    bridged: Array
    was_bridged: NDArray[np.bool_]
    smoothed: Array


def prepare_trunk(
    out: Array, clip: Clip, fps: float, params: ReconstructParams
) -> dict[int, Prepared]:
    """The trunk keypoints of ``out`` (m, k, 3) bridged and smoothed once, by keypoint index (those
    that bridge), for the shoulder's occluder test before the arm is placed and for the main pass
    after it (:func:`bridge_keypoints`, :func:`smooth_keypoints`), which takes them as they are
    where their readings did not change."""
    done: dict[int, Prepared] = {}
    for name in TRUNK_KEYPOINTS:
        k = kp(name)
        reading = out[:, k].copy()
        try:
            series, was = bridge_gaps(
                clip.times, reading, clip.frames, name.replace("_", " "), params.gaps
            )
        except KeypointLostError:
            continue  # the main pass says why, if the keypoint is required
        done[k] = Prepared(reading, series, was, smooth_finite_runs(series, fps, params.smoothing))
    return done


def bridge_keypoints(
    out: Array,
    obs: Observations,
    clip: Clip,
    req: list[int],
    hidden: NDArray[np.bool_],
    params: ReconstructParams,
    notes: list[str],
    done: dict[int, Prepared] | None = None,
) -> NDArray[np.bool_]:
    """Bridge the short dropouts of every keypoint of ``out`` (m, k, 3) (in place); returns which
    samples were bridged (m, k).

    A required keypoint lost for longer than the gap rule allows is an error naming the frames
    and why (:func:`~rehablfd.perception.reconstruct.clip.why_missing`); a lost knuckle leaves
    pronation undefined there, with a note; other keypoints keep their gaps. A keypoint of
    ``done`` (:func:`prepare_trunk`) whose readings are still those is taken as bridged there.
    """
    done = done or {}
    bridged = np.zeros(out.shape[:2], dtype=bool)
    for k, name in enumerate(ALL_KEYPOINTS):
        if not np.any(np.isfinite(out[:, k, 0])):
            continue
        pre = done.get(k)
        if pre is not None and np.array_equal(out[:, k], pre.reading, equal_nan=True):
            out[:, k], bridged[:, k] = pre.bridged, pre.was_bridged
            continue
        label = name.replace("_", " ")
        try:
            out[:, k], bridged[:, k] = bridge_gaps(
                clip.times, out[:, k], clip.frames, label, params.gaps
            )
        except KeypointLostError as exc:
            if k in req:
                missing = clip.kept[~np.all(np.isfinite(out[:, k]), axis=1)]
                raise KeypointLostError(
                    f"{exc}; {why_missing(obs, k, missing, hidden)} frames"
                ) from None
            if name in ("index_mcp", "pinky_mcp"):
                lost = ~np.all(np.isfinite(obs.points_camera[clip.kept, k]), axis=1)
                notes.append(
                    f"hand ({label}) not seen in frames {format_runs(clip.frames, runs(lost))}: "
                    "pronation undefined there"
                )
    return bridged


def placed_span(
    out: Array,
    obs: Observations,
    kept: NDArray[np.int64],
    req: list[int],
    hidden: NDArray[np.bool_],
    params: ReconstructParams,
    notes: list[str],
) -> slice:
    """The kept frames from the first to the last one with every required joint of ``out`` placed.

    After bridging, only the clip's ends can lack a required joint (a reading dropped there has
    no neighbour on one side to bridge from): those frames are dropped with a note naming the
    joint; too few left is an error that names the joint and the frames.
    """
    fr = obs.frame_indices[kept]
    unplaced = ~np.all(np.isfinite(out[:, req]), axis=2)  # (m, len(req))
    placed = ~unplaced.any(axis=1)
    worst = int(np.argmax(unplaced.sum(axis=0)))
    name = ALL_KEYPOINTS[req[worst]].replace("_", " ")
    good = np.flatnonzero(placed)
    if good.size < params.gaps.min_frames:
        raise KeypointLostError(
            f"{name} could not be placed in frames {format_runs(fr, runs(unplaced[:, worst]))}: only {good.size} "
            f"of {len(kept)} frames have every arm and trunk joint, at least {params.gaps.min_frames} needed; "
            f"{why_missing(obs, req[worst], kept[unplaced[:, worst]], hidden)} frames"
        )
    notes.append(
        f"{name} could not be placed at the clip's ends (frames {format_runs(fr, runs(~placed))}): "
        "those frames were dropped"
    )
    return slice(int(good[0]), int(good[-1]) + 1)


def smooth_keypoints(
    out: Array, fps: float, params: SmoothingParams, done: dict[int, Prepared] | None = None
) -> None:
    """Low-pass every keypoint series of ``out`` (m, k, 3) (in place), run by finite run; a
    keypoint of ``done`` (:func:`prepare_trunk`) still as it was bridged there (the same frames:
    not trimmed since) is taken as smoothed there."""
    done = done or {}
    for k in range(out.shape[1]):
        pre = done.get(k)
        if pre is not None and np.array_equal(out[:, k], pre.bridged, equal_nan=True):
            out[:, k] = pre.smoothed
        else:
            out[:, k] = smooth_finite_runs(out[:, k], fps, params)


def thumb_side(
    obs: Observations, kept: NDArray[np.int64], pts: Array, arm: str, params: ReconstructParams
) -> Array:
    """Thumb-side direction per kept frame (camera frame), bridged and smoothed; NaN: no hand."""
    ik, pk = kp("index_mcp"), kp("pinky_mcp")
    raw = obs.points_camera[kept]
    forearm = pts[:, kp(f"{arm}_wrist")] - pts[:, kp(f"{arm}_elbow")]
    centre = np.where(
        np.isfinite(pts[:, kp("middle_mcp")]),
        pts[:, kp("middle_mcp")],
        0.5 * (pts[:, ik] + pts[:, pk]),
    )
    seen = np.all(np.isfinite(obs.uv[kept][:, [ik, pk]]), axis=(1, 2)) & (
        obs.confidence[kept, ik] >= 0.0
    )
    n = thumb_directions(
        forearm,
        centre,
        np.where(seen[:, None], obs.uv[kept, ik], np.nan),
        np.where(seen[:, None], obs.uv[kept, pk], np.nan),
        raw[:, ik, 2] - raw[:, pk, 2],
        obs.intrinsics,
        params.knuckles,
    )
    ok = np.all(np.isfinite(n), axis=1)
    if ok.sum() < 2:
        return n
    times = obs.timestamps[kept]
    try:
        n, _ = bridge_gaps(times, n, obs.frame_indices[kept], "hand", params.gaps)
    except KeypointLostError:
        pass  # long hand losses stay NaN: pronation undefined there (noted by the caller)
    n = smooth_finite_runs(n, obs.fps, params.smoothing)
    return n / np.linalg.norm(n, axis=1, keepdims=True)
