"""Stage 1: the kept frames, from the first to the last one where the arm and the trunk are all
seen with depth, and why a keypoint is missing where it is."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.gaps import KeypointLostError
from rehablfd.perception.observe import Observations
from rehablfd.perception.reconstruct.params import (
    Array,
    NoPersonError,
    ReconstructParams,
    kp,
    required_keypoints,
)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Clip:
    """The kept frames of the observations.

    Attributes
    ----------
    kept : (m,) int
        Indices into the observations.
    times : (m,) [s]
        From the first kept frame.
    frames : (m,) int
        The recording's frame numbers.
    complete : (n,) bool
        Over all the observations: every required keypoint seen with depth.
    """

    kept: NDArray[np.int64]
    times: Array
    frames: NDArray[np.int64]
    complete: NDArray[np.bool_]

    def sliced(self, span: slice) -> Clip:
        """The frames of ``span``, their times again from the first one."""
        times = self.times[span]
        return Clip(self.kept[span], times - times[0], self.frames[span], self.complete)


def why_missing(
    obs: Observations, k: int, idx: NDArray[np.int64], hidden: NDArray[np.bool_] | None = None
) -> str:
    """'not detected in 12, no depth in 30' for keypoint ``k`` over observation indices ``idx``."""
    uv = obs.uv[idx, k]
    w, h = obs.intrinsics.width, obs.intrinsics.height
    outside = np.isfinite(uv).all(axis=1) & (
        (uv[:, 0] < 0) | (uv[:, 0] > w - 1) | (uv[:, 1] < 0) | (uv[:, 1] > h - 1)
    )
    no_depth = int((obs.no_depth[idx, k] & ~outside).sum())
    out_of_view = int((obs.no_depth[idx, k] & outside).sum())
    no_person = int((obs.people[idx] == 0).sum())
    skipped = int((obs.people[idx] < 0).sum())
    behind = int(hidden[idx, k].sum()) if hidden is not None else 0
    other = len(idx) - no_depth - out_of_view - no_person - behind - skipped
    parts = []
    if out_of_view:
        parts.append(
            f"outside the image (the camera does not frame the arm there) in {out_of_view}"
        )
    if behind:
        parts.append(f"hidden behind something in front of the arm in {behind}")
    if no_person:
        parts.append(f"no person in {no_person}")
    if other:
        parts.append(f"not detected in {other}")
    if no_depth:
        parts.append(f"no depth at the joint in {no_depth}")
    return ", ".join(parts)


def trim_to_seen(obs: Observations, arm: str, params: ReconstructParams, notes: list[str]) -> Clip:
    """The frames from the first to the last one with the arm and the trunk all seen with depth.

    Raises
    ------
    NoPersonError
        Nobody, or no complete arm and trunk, in any frame (names the keypoint seen least and why).
    KeypointLostError
        Fewer than ``params.gaps.min_frames`` such frames.
    """
    n = obs.n_frames
    frames_all = obs.frame_indices
    if not np.any(obs.people > 0):
        raise NoPersonError(
            f"no person detected in any of the {n} frames (frames {frames_all[0]}-{frames_all[-1]})"
        )
    req = [kp(nm) for nm in required_keypoints(arm)]
    seen = np.all(np.isfinite(obs.points_camera[:, req]), axis=2)  # (n, len(req))
    complete = np.all(seen, axis=1)
    if not complete.any():
        worst = int(np.argmin(seen.sum(axis=0)))
        name = required_keypoints(arm)[worst].replace("_", " ")
        raise NoPersonError(
            f"the {arm} arm and trunk are never all seen with depth in the {n} frames; {name}: "
            f"{why_missing(obs, req[worst], np.arange(n))}"
        )
    first, last = int(np.flatnonzero(complete)[0]), int(np.flatnonzero(complete)[-1])
    kept = np.arange(first, last + 1)
    if first > 0 or last < n - 1:
        notes.append(
            f"arm or trunk not seen in frames outside {frames_all[first]}-{frames_all[last]}; those were dropped"
        )
    if kept.size < params.gaps.min_frames:
        raise KeypointLostError(
            f"the {arm} arm and trunk are seen together in only {kept.size} frames "
            f"({frames_all[first]}-{frames_all[last]}); at least {params.gaps.min_frames} needed"
        )
    return Clip(kept, obs.timestamps[kept] - obs.timestamps[kept[0]], frames_all[kept], complete)
