"""The shoulder and elbow centres from the arm's depth points (pure numpy/scipy, no I/O).

The 2-D body detector's shoulder and elbow keypoints are not the joint centres: on the simulated
wrist-camera views the shoulder keypoint reads 1-1.8 cm above the humeral head and the elbow
keypoint about 1 cm below the elbow, both varying with the view, the body's size and its turn
(docs/registration.md), which puts up to 1.5 cm into the limb length. The depth image gives the
arm's own geometry instead; the keypoints only say where to look.

Per view, camera frame (all lengths [m]):

1. **Upper arm and forearm axes** (:mod:`rehablfd.perception.arm_fit`): the depth points of each
   segment's middle part, in a band around its 2-D segment, and the cylinder axis through them
   (anthropometric radii, :class:`~rehablfd.perception.limb_surface.ArmCapsules`). The upper arm
   from the shoulder to the elbow pixel, its distal part only (:attr:`ArmAxesParams.upper_range`:
   the proximal part is covered by the deltoid and the sleeve, which are wider than the arm); the
   forearm from the elbow pixel to the handle's grasp point, its proximal part
   (:attr:`ArmAxesParams.fore_range`: the cuff covers the distal part). Two passes
   (:func:`segment_axis`): the detector's joint pixels are a few pixels off, so the first band is
   widened by that error and takes in some of the trunk beside the upper arm; the second band is
   the first fit's own silhouette, refitted. Only the axis *points*
   near the inliers are used (``P_u``, ``P_f``): a fitted direction is a few degrees off, which
   over the 5-20 cm to the joints would be centimetres.
2. **Shoulder centre** ``S``: the centre of the sphere through the shoulder's cap, the depth points
   within :attr:`ArmAxesParams.cap_neighbourhood_m` of the lifted shoulder keypoint, above it (along
   the upper arm's axis, towards the shoulder) and within :attr:`ArmAxesParams.cap_radial_m` of the
   upper arm's axis (the humeral cap, not the trunk beside it); robust (Huber) least squares with
   the sphere's radius free (:func:`fit_sphere`). The deltoid wraps the humeral head, so the cap's
   centre of curvature is the head's centre; no keypoint height enters.
3. **Elbow centre** ``E``: where the upper arm's line ``S -> P_u`` and the forearm's line
   ``W -> P_f`` (``W`` the handle's grasp point, the wrist centre, measured to ~1 mm by the
   markers) come closest, the midpoint of the shortest segment between them
   (:func:`closest_points`). Well conditioned only when the elbow is bent (the standard posture:
   90°): below :attr:`ArmAxesParams.min_bend_deg` between the lines, no elbow.

Each line runs from a joint measured to a few millimetres (``S``, ``W``) to an axis point measured
near its own points, so an error ``d`` at ``P`` moves the elbow by about ``d / 0.7``.

**What it assumes about a real arm**: a roughly round upper arm and forearm near the elbow (bare
or a tight sleeve), a rounded shoulder cap centred near the humeral head, the cuff's grasp point on
the forearm's axis at the wrist. Any step that cannot be done returns ``ArmJoints.ok = False``
with the reason (callers keep the keypoints); the shoulder is kept when only the forearm or the
elbow fails (:attr:`ArmJoints.has_shoulder`). Measured (docs/registration.md): on exact ray-cast
capsule arms both joints within 0.05 mm for elbow angles of 90-140°; on the simulated wrist-camera
views the shoulder +0.7 ± 2.2 mm high (the keypoint +8.1 ± 5.0 mm), the elbow -1.3 ± 1.6 mm low.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from rehablfd.errors import ParameterError
from rehablfd.perception.arm_fit import AxisFit, SegmentBand, fit_segment_axis, segment_points
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.limb_surface import ArmCapsules

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ArmAxesParams:
    """Settings of :func:`arm_joints` (lengths [m], angles [deg])."""

    #: anthropometric radii of the upper arm and of the forearm below the elbow
    capsules: ArmCapsules = field(default_factory=ArmCapsules)
    #: part of the 2-D shoulder -> elbow segment whose depth points give the upper arm's axis
    upper_range: tuple[float, float] = (0.5, 0.85)
    #: part of the 2-D elbow -> grasp point segment whose depth points give the forearm's axis
    fore_range: tuple[float, float] = (0.1, 0.5)
    #: the second pass of each segment's band: its margin beyond the fitted cylinder's silhouette [px]
    refine_margin_px: float = 0.0
    #: the shoulder cap: depth points within this of the lifted shoulder keypoint ...
    cap_neighbourhood_m: float = 0.07
    #: ... and within this of the upper arm's axis (its radius plus 5 mm: not the trunk)
    cap_radial_m: float = 0.05
    #: fewer cap points than this: no shoulder centre
    cap_min_points: int = 50
    #: Huber threshold of the sphere fit: the D435's depth noise at ~1 m
    huber_m: float = 0.005
    #: a fitted cap radius outside this is not a shoulder (a fit onto the trunk or noise)
    cap_radius_range_m: tuple[float, float] = (0.03, 0.09)
    #: the upper arm's and the forearm's lines must make at least this angle
    min_bend_deg: float = 30.0
    #: and pass within this of each other
    max_gap_m: float = 0.03

    def __post_init__(self) -> None:
        for name in ("cap_neighbourhood_m", "cap_radial_m", "huber_m", "min_bend_deg", "max_gap_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"ArmAxesParams.{name} must be finite and > 0, got {v!r}")
        lo, hi = self.cap_radius_range_m
        if not 0 < lo < hi:
            raise ParameterError(
                f"ArmAxesParams.cap_radius_range_m must satisfy 0 < low < high, got {self.cap_radius_range_m}"
            )
        if not (math.isfinite(self.refine_margin_px) and self.refine_margin_px >= 0):
            raise ParameterError(
                f"ArmAxesParams.refine_margin_px must be finite and >= 0, got {self.refine_margin_px!r}"
            )
        if self.cap_min_points < 4:
            raise ParameterError(
                f"ArmAxesParams.cap_min_points must be >= 4, got {self.cap_min_points}"
            )


@dataclass(frozen=True)
class SphereFit:
    """A fitted sphere: ``centre`` (3,) [m], ``radius_m``, RMS residual of the points within 2 cm
    [m], the number of points."""

    centre: Array
    radius_m: float
    residual_rms_m: float
    n_points: int


def fit_sphere(
    points: ArrayLike, centre0: ArrayLike, radius0_m: float, huber_m: float = 0.005
) -> SphereFit:
    """The sphere through ``points`` (n, 3) [m]: ``min sum huber((|q_i - c| - r) / k)`` over
    ``c`` and ``r`` (scipy's trust-region least squares, ``k = huber_m``). Started at the
    algebraic fit (``|q|^2 = 2 c . q + r^2 - |c|^2``, linear in ``c`` and ``r^2 - |c|^2``; exact
    for points on a sphere, so the robust loss never starts far from the sphere, where it can slide
    off to a huge sphere through a small cap), or at ``centre0``, ``radius0_m`` when that fit is
    degenerate (points on a plane). Needs at least 4 points."""
    q = np.asarray(points, dtype=float)
    if q.ndim != 2 or q.shape[1] != 3 or len(q) < 4:
        raise ParameterError(f"fit_sphere: expected (n >= 4, 3) points, got shape {q.shape}")
    c0 = np.asarray(centre0, dtype=float).reshape(-1)
    if (
        c0.shape != (3,)
        or not np.all(np.isfinite(c0))
        or not (math.isfinite(radius0_m) and radius0_m > 0)
    ):
        raise ParameterError(
            f"fit_sphere: the start must be a finite (3,) centre and a radius > 0, got {centre0!r}, {radius0_m!r}"
        )

    def residuals(x: Array) -> Array:
        return np.asarray(np.linalg.norm(q - x[:3], axis=1) - x[3], dtype=float)

    def jacobian(x: Array) -> Array:
        diff = q - x[:3]
        n = diff / np.maximum(np.linalg.norm(diff, axis=1), 1e-12)[:, None]
        return np.column_stack((-n, -np.ones(len(q))))

    x0 = np.r_[c0, radius0_m]
    a = np.column_stack((2.0 * q, np.ones(len(q))))
    sol_alg, _, rank, _ = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)
    r2 = float(sol_alg[3] + sol_alg[:3] @ sol_alg[:3])
    if (
        rank == 4
        and r2 > 0
        and math.sqrt(r2) < 10.0 * max(radius0_m, float(np.ptp(q, axis=0).max()))
    ):
        x0 = np.r_[sol_alg[:3], math.sqrt(r2)]
    sol = least_squares(residuals, x0, jac=jacobian, loss="huber", f_scale=huber_m)
    e = np.abs(sol.fun)
    near = e[e <= 0.02]
    rms = float(np.sqrt(np.mean(near**2))) if near.size else float("nan")
    return SphereFit(np.asarray(sol.x[:3], float), float(sol.x[3]), rms, len(q))


def closest_points(
    p1: ArrayLike, u1: ArrayLike, p2: ArrayLike, u2: ArrayLike
) -> tuple[Array, Array]:
    """The points of the lines ``p1 + s u1`` and ``p2 + t u2`` (3,) that are nearest each other.
    :class:`ParameterError` for parallel lines."""
    a_, b_ = np.asarray(p1, float), np.asarray(p2, float)
    d1, d2 = np.asarray(u1, float), np.asarray(u2, float)
    w0 = a_ - b_
    a, b, c = d1 @ d1, d1 @ d2, d2 @ d2
    d, e = d1 @ w0, d2 @ w0
    den = a * c - b * b
    if den <= 1e-12 * a * c:
        raise ParameterError("closest_points: the lines are parallel")
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    return a_ + s * d1, b_ + t * d2


@dataclass(frozen=True)
class ArmJoints:
    """The arm's joints measured from one view's depth, camera frame [m].

    Attributes:
        ok: both joints usable; False: ``reason`` says why (the other fields may be NaN).
        shoulder: (3,) the shoulder centre ``S`` (centre of the cap's sphere); finite whenever the
            upper arm and the cap were fitted, even when the elbow was not (:attr:`has_shoulder`).
        elbow: (3,) the elbow centre ``E``.
        upper_point, fore_point: (3,) the axis points ``P_u``, ``P_f`` the elbow's lines pass through.
        cap_radius_m: the fitted radius of the shoulder's cap.
        bend_deg: angle between the upper arm's and the forearm's lines.
        gap_m: their distance at the elbow.
        cap_points: (n, 3) the shoulder cap's depth points the sphere was fitted to (the fusion
            fits one sphere to several views' points).
    """

    ok: bool
    reason: str
    shoulder: Array
    elbow: Array
    upper_point: Array
    fore_point: Array
    cap_radius_m: float = float("nan")
    bend_deg: float = float("nan")
    gap_m: float = float("nan")
    cap_points: Array = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def has_shoulder(self) -> bool:
        """The shoulder centre was measured (the elbow may not have been)."""
        return bool(np.all(np.isfinite(self.shoulder)))


def _failed(reason: str, shoulder: Array | None = None) -> ArmJoints:
    nan3 = np.full(3, np.nan)
    return ArmJoints(
        False, reason, nan3 if shoulder is None else shoulder, nan3.copy(), nan3.copy(), nan3.copy()
    )


def elbow_from_lines(
    shoulder: ArrayLike,
    upper_point: ArrayLike,
    grasp_point: ArrayLike,
    fore_point: ArrayLike,
    params: ArmAxesParams = ArmAxesParams(),
) -> tuple[Array, float, float, str]:
    """Step 3 of the module docstring: ``(elbow (3,), bend [deg], gap [m], reason)``; ``reason``
    is '' when usable (the elbow is NaN otherwise). Any frame; all four points in the same one."""
    s, pu, w, pf = (
        np.asarray(x, dtype=float).reshape(3)
        for x in (shoulder, upper_point, grasp_point, fore_point)
    )
    u1, u2 = pu - s, pf - w
    if min(np.linalg.norm(u1), np.linalg.norm(u2)) < 1e-6:
        return (
            np.full(3, np.nan),
            float("nan"),
            float("nan"),
            "an axis point coincides with its joint",
        )
    cos = abs(float(u1 @ u2)) / float(np.linalg.norm(u1) * np.linalg.norm(u2))
    bend = float(np.degrees(np.arccos(min(cos, 1.0))))
    if bend < params.min_bend_deg:
        return (
            np.full(3, np.nan),
            bend,
            float("nan"),
            (
                f"the elbow is nearly straight ({bend:.0f} deg between the upper "
                f"arm and the forearm, < {params.min_bend_deg:.0f})"
            ),
        )
    a, b = closest_points(s, u1, w, u2)
    gap = float(np.linalg.norm(a - b))
    if gap > params.max_gap_m:
        return (
            np.full(3, np.nan),
            bend,
            gap,
            (
                f"the upper arm's and the forearm's axes pass {100 * gap:.1f} cm apart "
                f"(> {100 * params.max_gap_m:.1f} cm)"
            ),
        )
    return 0.5 * (a + b), bend, gap, ""


def _pixel_on_axis(fit: AxisFit, uv: Array, intrinsics: Intrinsics) -> Array:
    """The pixel of the axis point nearest the viewing ray through ``uv``."""
    ray = np.array(
        [(uv[0] - intrinsics.cx) / intrinsics.fx, (uv[1] - intrinsics.cy) / intrinsics.fy, 1.0]
    )
    p, _ = closest_points(fit.point, fit.direction, np.zeros(3), ray)
    return intrinsics.project(p)


def segment_axis(
    depth: NDArray[np.floating],
    intrinsics: Intrinsics,
    uv_a: Array,
    uv_b: Array,
    radius_m: float,
    fraction_range: tuple[float, float],
    direction0: Array,
    params: ArmAxesParams = ArmAxesParams(),
) -> AxisFit:
    """Step 1 of the module docstring for one segment: the cylinder axis through the depth points
    of the band around the 2-D segment ``uv_a -> uv_b`` (its ``fraction_range``), in two passes.
    The first band is widened by the detector's pixel error (``SegmentBand.pixel_margin_px``) and
    so takes in some of what lies beside the limb (the trunk beside the upper arm); the second is
    the first fit's own silhouette (the band around the fitted axis's projection, exactly one
    projected radius wide, :attr:`ArmAxesParams.refine_margin_px`), refitted. The second pass is
    kept when it fits, else the first; ``ok=False`` with the reason when neither does."""
    pts = segment_points(
        depth, intrinsics, uv_a, uv_b, radius_m, params=SegmentBand(fraction_range=fraction_range)
    )
    first = fit_segment_axis(pts.points, radius_m, direction0=direction0)
    if not first.ok:
        return first if not pts.reason else replace(first, reason=pts.reason)
    a2, b2 = (
        _pixel_on_axis(first, np.asarray(uv_a, float), intrinsics),
        _pixel_on_axis(first, np.asarray(uv_b, float), intrinsics),
    )
    band = SegmentBand(fraction_range=fraction_range, pixel_margin_px=params.refine_margin_px)
    second = fit_segment_axis(
        segment_points(depth, intrinsics, a2, b2, radius_m, params=band).points,
        radius_m,
        direction0=first.direction,
    )
    return second if second.ok else first


def _depth_cloud(depth: Array, intrinsics: Intrinsics, uv: Array, half_px: float) -> Array:
    """Back-projected depth pixels (n, 3) [m] in a square of half-width ``half_px`` around ``uv``."""
    h, w = depth.shape
    u0, v0 = max(int(uv[0] - half_px), 0), max(int(uv[1] - half_px), 0)
    u1, v1 = min(int(uv[0] + half_px) + 1, w), min(int(uv[1] + half_px) + 1, h)
    if u0 >= u1 or v0 >= v1:
        return np.zeros((0, 3))
    vv, uu = np.mgrid[v0:v1, u0:u1]
    z = depth[v0:v1, u0:u1].astype(np.float64)
    ok = (z > 0.2) & (z < 8.0)
    z, uu, vv = z[ok], uu[ok], vv[ok]
    return np.column_stack(
        ((uu - intrinsics.cx) / intrinsics.fx * z, (vv - intrinsics.cy) / intrinsics.fy * z, z)
    )


def shoulder_cap_centre(
    cloud: ArrayLike,
    shoulder_keypoint: ArrayLike,
    upper_axis: AxisFit,
    params: ArmAxesParams = ArmAxesParams(),
) -> tuple[SphereFit | None, Array, str]:
    """Step 2 of the module docstring: ``(sphere, cap points (n, 3), '')`` through the shoulder's
    cap points of ``cloud`` (m, 3) [m], or ``(None, points, reason)``. ``upper_axis`` runs from
    the shoulder towards the elbow."""
    q = np.asarray(cloud, dtype=float)
    k = np.asarray(shoulder_keypoint, dtype=float)
    u = upper_axis.direction
    v = q - upper_axis.point
    radial = np.linalg.norm(v - np.outer(v @ u, u), axis=1)
    sel = (
        (np.linalg.norm(q - k, axis=1) < params.cap_neighbourhood_m)
        & ((q - k) @ u < 0.0)
        & (radial < params.cap_radial_m)
    )
    pts = q[sel]
    fit, why = cap_sphere(pts, k, params.capsules.upper_arm, params)
    return fit, pts, why


def cap_sphere(
    points: ArrayLike, centre0: ArrayLike, radius0_m: float, params: ArmAxesParams = ArmAxesParams()
) -> tuple[SphereFit | None, str]:
    """The sphere through a shoulder's cap points (n, 3) [m] (one view's, or several views' in one
    frame: :func:`~rehablfd.registration.fusion.fuse_views` fits the side views' together), or
    ``(None, reason)`` for too few points or a radius outside :attr:`ArmAxesParams.cap_radius_range_m`."""
    q = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(q) < params.cap_min_points:
        return (
            None,
            f"too few depth points on the shoulder's cap ({len(q)} < {params.cap_min_points})",
        )
    fit = fit_sphere(q, centre0, radius0_m, params.huber_m)
    lo, hi = params.cap_radius_range_m
    if not lo <= fit.radius_m <= hi:
        return (
            None,
            f"the shoulder's cap fits a sphere of radius {100 * fit.radius_m:.1f} cm (outside {100 * lo:.0f}-{100 * hi:.0f} cm)",
        )
    return fit, ""


def arm_joints(
    depth_m: NDArray[np.floating],
    intrinsics: Intrinsics,
    uv_shoulder: ArrayLike,
    uv_elbow: ArrayLike,
    shoulder_keypoint: ArrayLike,
    elbow_keypoint: ArrayLike,
    grasp_point: ArrayLike,
    params: ArmAxesParams = ArmAxesParams(),
) -> ArmJoints:
    """The shoulder and elbow centres of one view (module docstring), camera frame [m].

    Parameters
    ----------
    depth_m : (H, W) depth along the optical axis [m], aligned to the image, 0 = none.
    intrinsics : the image's pinhole intrinsics.
    uv_shoulder, uv_elbow : (2,) the detector's shoulder and elbow pixels [px].
    shoulder_keypoint, elbow_keypoint : (3,) the lifted keypoints [m] (they seed the fits).
    grasp_point : (3,) the handle's grasp point (the wrist centre) [m].
    """
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise ParameterError(f"arm_joints: depth must be an (H, W) image, got shape {depth.shape}")
    ks, ke, w = (
        np.asarray(x, dtype=float).reshape(-1)
        for x in (shoulder_keypoint, elbow_keypoint, grasp_point)
    )
    uvs, uve = np.asarray(uv_shoulder, float).reshape(-1), np.asarray(uv_elbow, float).reshape(-1)
    if not all(x.shape == (3,) and np.all(np.isfinite(x)) for x in (ks, ke, w)):
        return _failed("a keypoint or the grasp point is missing")
    if not all(x.shape == (2,) and np.all(np.isfinite(x)) for x in (uvs, uve)):
        return _failed("a joint pixel is missing")
    caps = params.capsules
    upper = segment_axis(
        depth, intrinsics, uvs, uve, caps.upper_arm, params.upper_range, ke - ks, params
    )
    if not upper.ok:
        return _failed(f"upper arm: {upper.reason}")
    f = 0.5 * (intrinsics.fx + intrinsics.fy)
    cloud = _depth_cloud(
        depth, intrinsics, uvs, 1.2 * params.cap_neighbourhood_m * f / max(float(ks[2]), 0.2)
    )
    cap, pts, why = shoulder_cap_centre(cloud, ks, upper, params)
    if cap is None:
        return _failed(f"shoulder: {why}")
    fore = segment_axis(
        depth,
        intrinsics,
        uve,
        intrinsics.project(w),
        caps.forearm,
        params.fore_range,
        w - ke,
        params,
    )
    if not fore.ok:  # the shoulder is still measured
        return ArmJoints(
            False,
            f"forearm: {fore.reason}",
            cap.centre,
            np.full(3, np.nan),
            upper.point,
            np.full(3, np.nan),
            cap.radius_m,
            cap_points=pts,
        )
    elbow, bend, gap, why = elbow_from_lines(cap.centre, upper.point, w, fore.point, params)
    if why:
        return ArmJoints(
            False,
            f"elbow: {why}",
            cap.centre,
            elbow,
            upper.point,
            fore.point,
            cap.radius_m,
            bend,
            gap,
            cap_points=pts,
        )
    return ArmJoints(
        True,
        "",
        cap.centre,
        elbow,
        upper.point,
        fore.point,
        cap.radius_m,
        bend,
        gap,
        cap_points=pts,
    )
