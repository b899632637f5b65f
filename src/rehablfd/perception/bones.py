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

That repair is kept for readings that are not of the arm at all (they would have to move more
than ``max_move_m``). Every elbow and wrist is then placed by :func:`solve_on_rays`: the same
ray, but the range chosen over the whole clip from the depth reading, the bone length and
continuity together, which also covers the frames whose bone length looks plausible but whose
reading is of the hand in front (docs/perception.md, "arm placement").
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


def ray_to_sphere(
    points: Array, parents: Array, length: float, t_ref: Array | None = None
) -> Array:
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


@dataclass(frozen=True)
class RaySolve:
    """Settings of :func:`solve_on_rays` (lengths [m], speeds [m/s])."""

    #: spread of the bone-length constraint: pixel noise, length estimate, joint-centre model
    sigma_length_m: float = 0.015
    #: spread of a depth reading of the joint's own surface
    sigma_depth_m: float = 0.015
    #: cost (in squared sigmas) of a reading that lies in front of the joint by more than the
    #: spread: something in front of it (the forearm, the hand). Capped: an occluder may be any
    #: distance in front.
    occluded_cost: float = 4.0
    #: cost cap of a reading *behind* the joint (its pixel slipped off the limb onto the background)
    behind_cost: float = 16.0
    #: radial speed of the joint whose frame-to-frame change costs one squared sigma
    sigma_speed_m_s: float = 0.5
    #: the detector's pixel error [px]: widens the bone term where the bone lies across the ray,
    #: where a pixel error changes the length most (body models at 640x480 with the person ~2 m
    #: away: 3-10 px, measured here for MediaPipe; 0: exact pixels)
    pixel_sigma_px: float = 6.0
    #: the cap of ``occluded_cost`` where the arm itself is expected in front of the joint
    #: (``occluded`` frames): the prior odds of the reading being the occluder, not the joint
    self_occluded_cost: float = 0.0
    #: acceleration of the range that costs one squared sigma, for the weighted re-estimate
    #: after the grid search (0: none)
    sigma_accel_m_s2: float = 4.0
    grid_m: float = 0.005
    margin_m: float = 0.1
    #: spread of a limb axis fitted to the depth points (:mod:`~rehablfd.perception.arm_fit`):
    #: the joint's distance from it costs ``(distance / sigma_axis_m)^2`` (measured on the
    #: renders: the fitted axes pass 1.2-2.5 cm (median) from the true joints, mostly their tilt
    #: towards the camera under the depth noise)
    sigma_axis_m: float = 0.02
    #: cap of that cost (in squared sigmas): a fit of the wrong surface pulls no harder
    axis_cost_cap: float = 9.0


def solve_on_rays(
    parents: Array,
    children: Array,
    times: Array,
    length: float,
    params: RaySolve = RaySolve(),
    occluded: NDArray[np.bool_] | None = None,
    parent_sigma_m: Array | None = None,
    focal_px: float | None = None,
    axes: tuple[tuple[Array, Array], ...] = (),
) -> tuple[Array, NDArray[np.bool_], Array]:
    """Children (n, 3) [m] placed on their camera rays by depth reading, bone length and continuity.

    The child's pixel fixes its ray ``d`` (the direction of ``children``: lifting keeps the pixel);
    its range ``t`` along the ray is the unknown. Per frame the cost of a range is

    * the bone: ``((|t d - c| - L) / sigma_length)^2`` with the parent ``c``;
    * the depth reading ``t_meas = |child|``: ``((t - t_meas) / sigma_depth)^2``, capped at
      ``occluded_cost`` when the joint lies behind the reading (an occluder only reads nearer) and
      at ``behind_cost`` in front of it (a reading of the background);

    in ``occluded`` frames (the arm itself is expected in front of the joint, see
    :mod:`~rehablfd.perception.limb_surface`) the reading is only a bound: no cost behind it;

    and between consecutive frames ``((t_i - t_{i-1}) / (sigma_speed dt))^2``. The sum over the
    clip is minimised exactly on a ``grid_m`` grid by dynamic programming (Viterbi), then each
    range refined between its grid neighbours (parabola through the frame's cost). Where the bone
    points along the ray the bone term fixes the range (the depth reading there sees the limb in
    front); where it lies across the ray the ray is tangent to the sphere and the depth reading
    decides; the continuity term picks the root (towards / away from the camera) and carries the
    range through frames where neither decides.

    With ``focal_px`` [px], the bone term is widened by the pixel's own error
    (``pixel_sigma_px``): it moves the point across its ray by ``t * pixel_sigma / focal``, which
    changes the distance to the parent by that times the sine of the angle between the ray and
    the bone, so the length constrains the range least where the bone lies across the ray.
    ``parent_sigma_m`` (n,) widens the bone term where the parent itself is uncertain
    (``sigma_length`` and it added in quadrature), so a badly placed parent does not drag the
    child off its own reading.

    ``axes``: limb axes the joint lies on, each ``(points (n, 3) [m], unit directions (n, 3))``
    (NaN rows: none that frame), e.g. the upper arm's and the forearm's for the elbow, fitted to
    the depth points: each adds ``min((distance of t d from the axis / sigma_axis)^2, axis_cost_cap)``. It decides
    the range where the bone lies across the ray and the reading is only a bound (the elbow
    hidden behind a forearm pointing at the camera): there the ray crosses the upper arm's axis.

    Returns (points, inlier, sigma): ``inlier`` marks the frames whose reading agrees with the
    solution within ``2 sigma_depth`` (their bone length is a measurement); ``sigma`` [m] is the
    spread of each frame's range from the curvature of its cost at the solution (large where
    neither the reading nor the bone decides, capped at ``margin_m``). NaN rows stay NaN.
    """
    out = np.array(children, dtype=float)
    ok = np.all(np.isfinite(out), axis=1) & np.all(np.isfinite(parents), axis=1)
    inlier = np.zeros(len(out), dtype=bool)
    sigma = np.full(len(out), params.margin_m)
    if ok.sum() < 2 or not np.isfinite(length):
        return out, inlier, sigma
    idx = np.flatnonzero(ok)
    ch, c = out[idx], np.asarray(parents, dtype=float)[idx]
    t_meas = np.linalg.norm(ch, axis=1)
    d = ch / t_meas[:, None]
    # the ranges searched, per frame: the parent's range +- (length + margin), on one offset grid
    rho = np.linalg.norm(c, axis=1)
    offsets = np.arange(
        -(length + params.margin_m), length + params.margin_m + params.grid_m, params.grid_m
    )
    grid = np.maximum(rho[:, None] + offsets[None, :], 0.05)  # (m, T) ranges [m]
    dc = np.sum(d * c, axis=1)[:, None]
    cc = np.sum(c * c, axis=1)[:, None]
    dist = np.sqrt(np.maximum(cc - 2.0 * grid * dc + grid**2, 0.0))
    sig_l = np.full(len(idx), params.sigma_length_m)
    if parent_sigma_m is not None:
        sig_l = np.hypot(
            sig_l, np.nan_to_num(np.asarray(parent_sigma_m, dtype=float)[idx], nan=params.margin_m)
        )
    ray_sigma = params.pixel_sigma_px / focal_px if focal_px else 0.0  # [rad]
    if ray_sigma > 0:
        # the pixel's own error moves the point across its ray by ~ t * ray_sigma; that changes
        # its distance to the parent by the bone's component across the ray (sin beta)
        along = (dc - grid) / np.maximum(dist, 1e-9)  # cos beta: ray . unit(parent - point)
        lateral2 = (grid * ray_sigma) ** 2 * np.clip(1.0 - along**2, 0.0, 1.0)
        cost = (dist - length) ** 2 / (sig_l[:, None] ** 2 + lateral2)
    else:
        cost = ((dist - length) / sig_l[:, None]) ** 2
    e = grid - t_meas[:, None]
    sq = (e / params.sigma_depth_m) ** 2
    front = np.minimum(sq, params.occluded_cost)
    if occluded is not None:
        occ_cost = np.minimum(sq, params.self_occluded_cost)
        front = np.where(np.asarray(occluded, dtype=bool)[idx, None], occ_cost, front)
    cost += np.where(e >= 0.0, front, np.minimum(sq, params.behind_cost))
    for ax_p, ax_u in axes:
        pa, ua = np.asarray(ax_p, dtype=float)[idx], np.asarray(ax_u, dtype=float)[idx]
        has = np.all(np.isfinite(pa), axis=1) & np.all(np.isfinite(ua), axis=1)
        if not has.any():
            continue
        pa, ua = np.where(has[:, None], pa, 0.0), np.where(has[:, None], ua, 0.0)
        # |t d - p|^2 - ((t d - p) . u)^2, a quadratic in t
        du, pu = np.sum(d * ua, axis=1)[:, None], np.sum(pa * ua, axis=1)[:, None]
        dp, pp = np.sum(d * pa, axis=1)[:, None], np.sum(pa * pa, axis=1)[:, None]
        d2 = np.maximum(grid**2 - 2.0 * grid * dp + pp - (grid * du - pu) ** 2, 0.0)
        cost += np.where(
            has[:, None], np.minimum(d2 / params.sigma_axis_m**2, params.axis_cost_cap), 0.0
        )
    dt = np.diff(np.asarray(times, dtype=float)[idx])
    diff = offsets[:, None] - offsets[None, :]
    n_states = len(offsets)
    acc = cost[0].copy()
    back = np.zeros(cost.shape, dtype=np.int64)
    for i in range(1, len(idx)):
        sig = params.sigma_speed_m_s * max(float(dt[i - 1]), 1e-3)
        total = (
            acc[None, :] + ((diff + (rho[i] - rho[i - 1])) / sig) ** 2
        )  # row: state at i, column: at i-1
        back[i] = np.argmin(total, axis=1)
        acc = total[np.arange(n_states), back[i]] + cost[i]
    path = np.empty(len(idx), dtype=np.int64)
    path[-1] = int(np.argmin(acc))
    for i in range(len(idx) - 1, 0, -1):
        path[i - 1] = back[i, path[i]]
    k = np.clip(path, 1, n_states - 2)
    rows = np.arange(len(idx))
    y0, y1, y2 = cost[rows, k - 1], cost[rows, k], cost[rows, k + 1]
    den = y0 - 2.0 * y1 + y2
    shift = np.where(den > 1e-12, 0.5 * (y0 - y2) / np.where(den > 1e-12, den, 1.0), 0.0)
    t = grid[rows, k] + np.clip(shift, -1.0, 1.0) * params.grid_m
    curv = den / params.grid_m**2  # d2 cost / dt2; cost is in squared sigmas: 2 / sigma^2
    sig = np.minimum(np.sqrt(2.0 / np.maximum(curv, 1e-12)), params.margin_m)
    if params.sigma_accel_m_s2 > 0 and len(idx) >= 3:
        t = _smooth_ranges(t, sig, np.asarray(times, dtype=float)[idx], params.sigma_accel_m_s2)
    out[idx] = d * t[:, None]
    inlier[idx] = np.abs(t - t_meas) <= 2.0 * params.sigma_depth_m
    sigma[idx] = sig
    return out, inlier, sigma


def _smooth_ranges(t: Array, sigma: Array, times: Array, sigma_accel: float) -> Array:
    """Ranges re-estimated with a constant-acceleration prior, each frame weighted by its spread.

    Minimises ``sum ((t_i - t^_i) / sigma_i)^2 + sum ((t_{i-1} - 2 t_i + t_{i+1}) / (sigma_accel dt^2))^2``:
    frames whose own cost is flat (a large ``sigma``: the bone across the ray and the reading only a
    bound) follow their neighbours; well-determined frames barely move.
    """
    from scipy.sparse import diags
    from scipy.sparse.linalg import spsolve

    n = len(t)
    dt = float(np.median(np.diff(times))) if n > 1 else 1.0
    lam = 1.0 / (sigma_accel * max(dt, 1e-3) ** 2) ** 2
    d2 = diags([np.ones(n - 2), -2.0 * np.ones(n - 2), np.ones(n - 2)], [0, 1, 2], shape=(n - 2, n))
    w = diags(1.0 / sigma**2)
    return np.asarray(spsolve((w + lam * (d2.T @ d2)).tocsc(), w @ t), dtype=float)


def bone_length(parents: Array, children: Array, use: NDArray[np.bool_] | None = None) -> float:
    """Median distance [m] between ``parents`` and ``children`` (n, 3) over the ``use`` frames with both finite."""
    lengths = np.linalg.norm(np.asarray(children, float) - np.asarray(parents, float), axis=1)
    ok = np.isfinite(lengths) & (np.ones(len(lengths), bool) if use is None else use)
    return float(np.median(lengths[ok])) if ok.sum() >= 3 else float("nan")
