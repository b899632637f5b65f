"""Bridging short keypoint dropouts; refusing long ones.

A keypoint series is an (n, 3) array with NaN rows where the detector, the person choice or the
depth gave nothing. Interior gaps of at most ``max_gap_s`` are filled by shape-preserving cubic
interpolation (PCHIP, Fritsch & Carlson 1980, no overshoot) and flagged; a longer gap is an error
naming the frames, because inventing an arm motion for longer than that is not a measurement.
Missing frames at the start or end are not invented: the caller trims them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from rehablfd.errors import RehabError

Array = NDArray[np.float64]


class KeypointLostError(RehabError):
    """A keypoint needed for the trajectory is missing for longer than the bridgeable gap."""


@dataclass(frozen=True)
class GapPolicy:
    """How long a dropout may be bridged [s], and the shortest usable clip [frames]."""

    max_gap_s: float = 0.5
    min_frames: int = 10


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices (inclusive) of the runs of True in a 1-D boolean mask."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def format_runs(frames: NDArray[np.int64], spans: list[tuple[int, int]], limit: int = 4) -> str:
    """``'12-30, 51'`` for index spans mapped to recording frame numbers ``frames``."""
    parts = [f"{frames[a]}" if a == b else f"{frames[a]}-{frames[b]}" for a, b in spans[:limit]]
    if len(spans) > limit:
        parts.append(f"... ({len(spans) - limit} more)")
    return ", ".join(parts)


def bridge_gaps(
    times: Array, series: Array, frames: NDArray[np.int64], name: str, policy: GapPolicy
) -> tuple[Array, NDArray[np.bool_]]:
    """Fill interior NaN gaps of ``series`` (n, d) no longer than ``policy.max_gap_s``.

    Parameters
    ----------
    times : (n,) [s], increasing.
    series : (n, d); a row with any NaN counts as missing. Not modified.
    frames : (n,) recording frame numbers, for messages.
    name : what the series is (``'right wrist'``), for messages.

    Returns
    -------
    (filled copy, bridged mask (n,)). Leading / trailing missing rows stay NaN.

    Raises
    ------
    KeypointLostError
        An interior gap is longer than ``policy.max_gap_s``, or fewer than two valid rows.
    """
    out = np.array(series, dtype=float)
    missing = ~np.all(np.isfinite(out), axis=1)
    valid = np.flatnonzero(~missing)
    bridged = np.zeros(len(out), dtype=bool)
    if valid.size < 2:
        raise KeypointLostError(
            f"{name} is never seen with depth (frames {frames[0]}-{frames[-1]})"
        )
    inner = missing.copy()
    inner[: valid[0]] = False
    inner[valid[-1] + 1 :] = False
    spans = runs(inner)
    too_long = [(a, b) for a, b in spans if times[b + 1] - times[a - 1] > policy.max_gap_s]
    if too_long:
        worst = max(times[b + 1] - times[a - 1] for a, b in too_long)
        raise KeypointLostError(
            f"{name} lost in frames {format_runs(frames, too_long)} "
            f"(longest gap {worst:.2f} s > {policy.max_gap_s:.2f} s that can be bridged)"
        )
    if spans:
        interp = PchipInterpolator(times[valid], out[valid], axis=0)
        idx = np.flatnonzero(inner)
        out[idx] = interp(times[idx])
        bridged[idx] = True
    return out, bridged
