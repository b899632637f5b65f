"""Bone-length consistency: repairing a joint whose depth reading is implausible.

A joint hidden behind the limb in front of it (the elbow behind the forearm pointing at the
camera) or a wrist pixel that slipped off the arm onto the wall reads the *wrong surface*. Bone
lengths are constant, so such readings show up as a bone of the wrong length. For those frames the
joint is moved along its own viewing ray (its pixel is kept: the 2D detection is the reliable
part) to the point at the bone's length from its parent: with ``d`` the unit ray, ``c`` the parent
and ``L`` the length, ``|t d - c| = L`` gives ::

    t = d.c ± sqrt((d.c)^2 - |c|^2 + L^2)

The two roots are the bone leaning towards or away from the camera. The measured range cannot
choose (it read the wrong surface), so the root nearest a *reference range* is taken: the range of
the same joint interpolated in time from the frames whose bone length is plausible (an occlusion
lasts a few frames; the arm moves smoothly). When the ray misses the sphere, the point of the ray
nearest the parent (``t = d.c``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BoneCheck:
    """A bone whose length is off the clip's median by more than this is repaired."""

    rel_tol: float = 0.2
    abs_tol_m: float = 0.05
    #: a reading that would have to move farther than this [m] is not of the joint at all (an
    #: object in front of the arm, e.g. a panel): it is dropped, not repaired (measured on the
    #: renders: hand-over-wrist occlusions move ≤ 0.2 m, a panel 0.4-0.8 m)
    max_move_m: float = 0.3


def ray_to_sphere(points: Array, parents: Array, length: float, t_ref: Array | None = None) -> Array:
    """Points (n, 3) moved along their camera rays to distance ``length`` [m] from ``parents``.

    Of the two intersections, the one whose range is nearest ``t_ref`` (n,) [m] (default: the
    points' own range).
    """
    t_meas = np.linalg.norm(points, axis=1) if t_ref is None else np.asarray(t_ref, dtype=float)
    d = points / np.linalg.norm(points, axis=1, keepdims=True)
    dc = np.sum(d * parents, axis=1)
    disc = dc**2 - np.sum(parents**2, axis=1) + length**2
    root = np.sqrt(np.maximum(disc, 0.0))
    t1, t2 = dc - root, dc + root
    t = np.where(np.abs(t1 - t_meas) <= np.abs(t2 - t_meas), t1, t2)
    t = np.where(disc > 0, t, dc)
    return d * t[:, None]


def repair_bone(
    parents: Array, children: Array, times: Array, check: BoneCheck = BoneCheck()
) -> tuple[Array, NDArray[np.bool_], float]:
    """(repaired children, which frames were repaired, median bone length [m]).

    ``times`` (n,) [s] orders the frames for the reference range. NaN rows are left alone; rows
    that would move more than ``check.max_move_m`` become NaN (flagged as repaired too). The
    median is over the frames where both points are finite.
    """
    out = np.array(children, dtype=float)
    lengths = np.linalg.norm(out - parents, axis=1)
    ok = np.isfinite(lengths)
    if ok.sum() < 3:
        return out, np.zeros(len(out), dtype=bool), float("nan")
    med = float(np.median(lengths[ok]))
    bad = ok & (np.abs(lengths - med) > max(check.rel_tol * med, check.abs_tol_m))
    good = ok & ~bad
    if bad.any() and good.any():
        ranges = np.linalg.norm(out, axis=1)
        t_ref = np.interp(times[bad], times[good], ranges[good])
        moved = ray_to_sphere(out[bad], parents[bad], med, t_ref)
        far = np.linalg.norm(moved - out[bad], axis=1) > check.max_move_m
        moved[far] = np.nan
        out[bad] = moved
    return out, bad, med
