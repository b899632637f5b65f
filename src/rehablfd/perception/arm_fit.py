"""A limb segment's 3-D axis from its depth points (pure numpy, no I/O).

The standard remedy for a 2-D body detector's joint pixels when a depth image is available: fit a
body-part model to the depth points, initialised by the detector. Each arm segment (upper arm,
forearm) is modelled as a cylinder of known radius (a truncated cone where the radius is given
per point, e.g. the forearm tapering towards the wrist) whose axis is the bone between the two
joints. Two public primitives, used by :func:`arm_points` / :func:`fit_arm_points` here (observe
collects the points, reconstruct fits them) and by the registration module:

* :func:`segment_points`: the depth pixels of one segment, from the two joints' pixels: a band
  around the 2-D segment ``a -> b`` (its middle part, ``SegmentBand.fraction_range``, so the joints'
  neighbours — the deltoid, the other segment, the hand — stay out), as wide as the limb's
  projected radius plus the detector's pixel error, whose depth lies on the limb's visible
  surface (within ``depth_tol_m`` in front of / ``radius + depth_tol_m`` behind the surface line
  ``z(lambda)`` along the segment), optionally not nearer (in the image) to another segment
  given in ``exclude`` (the trunk, the other arm segment); back-projected to the camera frame.
* :func:`fit_segment_axis`: the cylinder's axis from those points, robust least squares.

**The fit.** With the points ``q_i``, radii ``r_i`` and the axis through ``p`` along the unit
``u``, the residual of a point is its distance to the axis minus the radius::

    e_i = | (q_i - p) - ((q_i - p) . u) u | - s r_i

(``s = 1``, or fitted when ``AxisFitParams.fit_radius``). ``sum huber(e_i / k)`` (``k =
huber_m``) is minimised by iteratively reweighted Gauss-Newton (Levenberg-damped) over four
parameters (``u`` tilted in the plane normal to it, ``p`` moved normal to ``u``; five with
``s``), with the analytic Jacobian (``n_i`` the unit normal from the axis to ``q_i``, ``v_i = q_i
- p``, ``e2, e3`` orthonormal to ``u``)::

    de_i/dx = -n_i . e2      de_i/dy = -n_i . e3          (p moved by x e2 + y e3)
    de_i/da = -(v_i . u)(n_i . e2)   de_i/db = -(v_i . u)(n_i . e3)   (u tilted by a e2 + b e3)
    de_i/ds = -r_i

A depth camera sees only the half of the limb facing it, so the axis lies *behind* the visible
points: the start is the points' principal direction (or ``direction0``, e.g. the lifted bone)
through their centroid pushed away from the camera by ``pi/4 r`` (the mean depth of a
cylinder's visible half seen from the front, uniform in the image). A known radius keeps a half
cylinder well conditioned; a fitted one is not (a wider cylinder farther back fits a half
cylinder almost as well), hence the anthropometric radii of
:class:`~rehablfd.perception.limb_surface.ArmCapsules` by default.

**What it assumes about a real arm.** A bare or tightly clothed limb whose cross-section is
roughly round with the given radius: a loose sleeve is a wider, non-round surface (the fit's
axis then sits too far back by about the sleeve's extra radius); a real forearm is a truncated,
flattened cone (radius per point); the segment's middle part must be in view for at least
``min_length_m`` along its axis. Degenerate input gives ``AxisFit.ok = False`` with the reason
(too few points, points on a line, too short along the axis, axis in front of the points, no
convergence) and NaN axis: callers keep their un-fitted joints.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# segmentation


@dataclass(frozen=True)
class SegmentBand:
    """Which depth pixels belong to a limb segment (see :func:`segment_points`)."""

    #: part of the 2-D segment used, as fractions from joint a to joint b: the joints' ends are
    #: where the neighbouring body parts (deltoid, other segment, hand) overlap the limb
    fraction_range: tuple[float, float] = (0.2, 0.8)
    #: half-width of the band in projected radii (1: exactly the limb's silhouette when the
    #: joint pixels are exact)
    width_radii: float = 1.0
    #: added to the half-width [px]: the detector's pixel error (MediaPipe at 640x480, person
    #: ~2 m away: 3-10 px)
    pixel_margin_px: float = 8.0
    #: a pixel counts as the limb's when its depth lies within this in front of the surface line,
    #: or within ``radius + depth_tol_m`` behind it [m]
    depth_tol_m: float = 0.04
    #: at most this many points (evenly thinned, deterministic)
    max_points: int = 400
    #: surface-line estimate without given depths: number of bins along the segment, and the
    #: front-most cluster in each (at least ``cluster_min`` values within ``cluster_m``)
    line_bins: int = 6
    cluster_m: float = 0.05
    cluster_min: int = 3
    min_depth_m: float = 0.2
    max_depth_m: float = 8.0

    def __post_init__(self) -> None:
        f0, f1 = self.fraction_range
        if not (0.0 <= f0 < f1 <= 1.0):
            raise ParameterError(
                f"SegmentBand.fraction_range must satisfy 0 <= start < end <= 1, got {self.fraction_range}"
            )
        for name in ("width_radii", "depth_tol_m", "cluster_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"SegmentBand.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.pixel_margin_px) and self.pixel_margin_px >= 0):
            raise ParameterError(
                f"SegmentBand.pixel_margin_px must be finite and >= 0, got {self.pixel_margin_px!r}"
            )
        if self.max_points < 1 or self.line_bins < 2 or self.cluster_min < 1:
            raise ParameterError(
                f"SegmentBand: max_points >= 1, line_bins >= 2, cluster_min >= 1 needed, got {self}"
            )


@dataclass(frozen=True)
class SegmentPoints:
    """Depth points of a limb segment (n of them), camera frame.

    Attributes
    ----------
    points : (n, 3) [m], on the limb's visible surface.
    fraction : (n,) position of each point's pixel along the 2-D segment, 0 at joint a, 1 at b
        (for a radius that tapers, :func:`taper`).
    uv : (n, 2) their pixels [px].
    reason : '' or why there are no points (a joint pixel not finite, no depth along the
        segment, ...).
    """

    points: Array
    fraction: Array
    uv: Array
    reason: str = ""

    @property
    def n(self) -> int:
        return int(self.points.shape[0])


def _empty(reason: str) -> SegmentPoints:
    return SegmentPoints(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2)), reason)


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance of points ``p`` (n, d) to the segment ``a -> b``: one segment (``a``, ``b`` of shape
    (d,)) for all of them, or one per row ((n, d) each); a degenerate segment is its point ``a``, a
    segment with a NaN end gives NaN."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    ok = den > 1e-12
    lam = np.where(
        ok,
        np.clip(np.sum((p - a) * ab, axis=-1) / np.where(ok, den, 1.0), 0.0, 1.0),
        np.where(np.isfinite(den), 0.0, np.nan),
    )
    return np.linalg.norm(p - (a + lam[..., None] * ab), axis=-1)


def _front_cluster(values: Array, cluster_m: float, min_count: int) -> float:
    """Median of the front-most cluster (>= min_count values within cluster_m); NaN: none."""
    if values.size < min_count:
        return float("nan")
    v = np.sort(values)
    ends = np.searchsorted(v, v + cluster_m, side="right")
    dense = np.flatnonzero(ends - np.arange(v.size) >= min_count)
    if dense.size == 0:
        return float("nan")
    i = int(dense[0])
    return float(np.median(v[i : ends[i]]))


def _surface_line(lam: Array, z: Array, params: SegmentBand) -> tuple[float, float] | None:
    """(z at a, z at b) of the visible surface along the segment's centre line, or None.

    Per bin of ``lam`` the front-most cluster of the centre-line pixels' depths (an occluder in
    front of part of the limb only affects its bins), then the Theil-Sen line through the bins
    (median of the pairwise slopes: robust to ~30 % of the bins being wrong).
    """
    f0, f1 = params.fraction_range
    edges = np.linspace(f0, f1, params.line_bins + 1)
    xs, ys = [], []
    for lo, hi in itertools.pairwise(edges):
        m = (lam >= lo) & (lam <= hi)
        zb = _front_cluster(z[m], params.cluster_m, params.cluster_min)
        if math.isfinite(zb):
            xs.append(0.5 * (lo + hi))
            ys.append(zb)
    if len(xs) < 2:
        return None
    x, y = np.array(xs), np.array(ys)
    i, j = np.triu_indices(len(x), 1)
    slope = float(np.median((y[j] - y[i]) / (x[j] - x[i])))
    icpt = float(np.median(y - slope * x))
    return icpt, icpt + slope


def _band_pixels(
    depth: NDArray[np.floating],
    a: Array,
    b: Array,
    half_px: float,
    params: SegmentBand,
    samples: int | None = None,
) -> tuple[Array, Array, Array, Array] | None:
    """(pixels (n, 2), depths (n,), fractions (n,), distances to the segment (n,) [px]) of the
    pixels with depth within ``half_px`` of the 2-D segment ``a -> b``, in its fraction range.

    The band is walked in the segment's own coordinates (along, across) on a grid of about
    ``samples`` points (every pixel when None), so a long diagonal segment costs no more than its
    band's area.
    """
    h, w = depth.shape
    half_px = min(half_px, float(max(h, w)))
    ab = b - a
    length = float(np.linalg.norm(ab))
    f0, f1 = params.fraction_range
    if length > 1e-6:
        along_dir = ab / length
        s_lo, s_hi = f0 * length, f1 * length
    else:  # both joints on one pixel: a disc around it
        along_dir = np.array([1.0, 0.0])
        s_lo, s_hi = -half_px, half_px
    across_dir = np.array([-along_dir[1], along_dir[0]])
    area = max((s_hi - s_lo) * 2.0 * half_px, 1.0)
    step = 1.0 if samples is None else max(1.0, math.sqrt(area / samples))
    ss = np.arange(s_lo, s_hi + 1e-9, step)
    tt = np.arange(-half_px, half_px + 1e-9, step)
    grid = a + ss[:, None, None] * along_dir + tt[None, :, None] * across_dir
    ui = np.rint(grid[..., 0]).astype(np.int64).ravel()
    vi = np.rint(grid[..., 1]).astype(np.int64).ravel()
    inside = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    if not inside.any():
        return None
    lin = np.unique(vi[inside] * w + ui[inside])
    vv, uu = np.divmod(lin, w)
    z = depth[vv, uu].astype(np.float64)
    valid = (z > params.min_depth_m) & (z < params.max_depth_m)
    if not valid.any():
        return None
    pix = np.column_stack((uu[valid], vv[valid])).astype(float)
    z = z[valid]
    lam = (pix - a) @ ab / length**2 if length > 1e-6 else np.full(len(pix), 0.5)
    dist = point_segment_distance(pix, a, b)
    keep = dist <= half_px
    if length > 1e-6:
        keep &= (lam >= f0) & (lam <= f1)
    if not keep.any():
        return None
    return pix[keep], z[keep], lam[keep], dist[keep]


def segment_points(
    depth_m: NDArray[np.floating],
    intrinsics: Intrinsics,
    uv_a: ArrayLike,
    uv_b: ArrayLike,
    radius_m: float,
    *,
    surface_depth_m: tuple[float, float] | None = None,
    exclude: Sequence[tuple[ArrayLike, ArrayLike]] = (),
    params: SegmentBand = SegmentBand(),
) -> SegmentPoints:
    """The depth points of the limb segment between the joint pixels ``uv_a`` and ``uv_b``.

    Parameters
    ----------
    depth_m : (H, W) depth along the optical axis [m], aligned to the image, 0 = none.
    intrinsics : the image's pinhole intrinsics.
    uv_a, uv_b : (2,) the two joints' pixels [px] (e.g. shoulder and elbow).
    radius_m : the limb's radius [m] (the largest, for a tapering limb): sets the band's width
        and the depth gate's depth behind the surface.
    surface_depth_m : (z_a, z_b) depth [m] of the limb's visible *surface* at the two joints
        (e.g. the robust depth readings there); None: estimated from the band's centre line.
    exclude : 2-D segments ``(uv_c, uv_d)`` of other body parts (the trunk's side, the other
        arm segment): a pixel nearer one of them than this segment is not this segment's.
    params : :class:`SegmentBand`.

    Returns
    -------
    :class:`SegmentPoints`; empty, with ``reason``, when a pixel is not finite or the band holds
    no usable depth.
    """
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise ParameterError(
            f"segment_points: depth must be an (H, W) image, got shape {depth.shape}"
        )
    a = np.asarray(uv_a, dtype=float).reshape(-1)
    b = np.asarray(uv_b, dtype=float).reshape(-1)
    if a.shape != (2,) or b.shape != (2,):
        raise ParameterError(
            f"segment_points: joint pixels must be (2,), got {a.shape} and {b.shape}"
        )
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise ParameterError(f"segment_points: radius must be finite and > 0 m, got {radius_m!r}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return _empty("a joint pixel is not finite")
    if surface_depth_m is not None and not all(math.isfinite(z) and z > 0 for z in surface_depth_m):
        surface_depth_m = None  # an unreadable joint depth: estimate the line instead
    f = 0.5 * (intrinsics.fx + intrinsics.fy)
    line = surface_depth_m
    if line is None:  # the surface line from the centre line's pixels first (a narrow band)
        narrow = _band_pixels(depth, a, b, max(2.0, 0.25 * params.pixel_margin_px), params)
        if narrow is None:
            return _empty("no depth along the segment's centre line")
        line = _surface_line(narrow[2], narrow[1], params)
        if line is None:
            return _empty("too little depth along the segment's centre line")
    z_near = max(min(line), params.min_depth_m)
    band = _band_pixels(
        depth,
        a,
        b,
        params.width_radii * radius_m * f / z_near + params.pixel_margin_px,
        params,
        samples=3 * params.max_points,
    )
    if band is None:
        return _empty("no depth in the band around the segment")
    pix, z, lam, dist = band
    z_line = line[0] + np.clip(lam, 0.0, 1.0) * (line[1] - line[0])
    half = (
        params.width_radii * radius_m * f / np.maximum(z_line, params.min_depth_m)
        + params.pixel_margin_px
    )
    keep = (
        (dist <= half)
        & (z >= z_line - params.depth_tol_m)
        & (z <= z_line + radius_m + params.depth_tol_m)
    )
    for c, d in exclude:
        c_, d_ = np.asarray(c, dtype=float).reshape(-1), np.asarray(d, dtype=float).reshape(-1)
        if c_.shape != (2,) or d_.shape != (2,):
            raise ParameterError(
                f"segment_points: exclude segments must be pairs of (2,) pixels, got {c_.shape}, {d_.shape}"
            )
        if np.all(np.isfinite(c_)) and np.all(np.isfinite(d_)):
            keep &= dist <= point_segment_distance(pix, c_, d_)
    pix, z, lam = pix[keep], z[keep], lam[keep]
    if z.size == 0:
        return _empty("no depth on the limb's surface in the band")
    if z.size > params.max_points:
        sel = np.linspace(0, z.size - 1, params.max_points).round().astype(int)
        pix, z, lam = pix[sel], z[sel], lam[sel]
    pts = np.column_stack(
        (
            (pix[:, 0] - intrinsics.cx) / intrinsics.fx * z,
            (pix[:, 1] - intrinsics.cy) / intrinsics.fy * z,
            z,
        )
    )
    return SegmentPoints(points=pts, fraction=np.clip(lam, 0.0, 1.0), uv=pix)


def taper(fraction: ArrayLike, radius_a_m: float, radius_b_m: float) -> Array:
    """Per-point radius [m] of a truncated cone from ``radius_a_m`` at joint a to ``radius_b_m`` at b."""
    lam = np.asarray(fraction, dtype=float)
    return radius_a_m + lam * (radius_b_m - radius_a_m)


# --------------------------------------------------------------------------------------------
# axis fit


@dataclass(frozen=True)
class AxisFitParams:
    """Settings of :func:`fit_segment_axis` (lengths [m])."""

    #: fewer points than this: no fit
    min_points: int = 30
    #: Huber threshold of the residual: depth noise of a D435 at 1-2 m (4-10 mm)
    huber_m: float = 0.008
    #: a point is an inlier within this of the cylinder's surface
    inlier_m: float = 0.02
    #: at least this share of the points must be inliers
    min_inlier_fraction: float = 0.5
    #: the inliers must span at least this along the axis (5 - 95 %), or its direction is
    #: ill-conditioned (a segment pointing at the camera shows only its end)
    min_length_m: float = 0.06
    #: spread of the points across their principal direction below this: on a line, no fit
    min_spread_m: float = 0.002
    #: also fit a scale of the radii (ill-conditioned on a half cylinder: off by default)
    fit_radius: bool = False
    max_iterations: int = 30

    def __post_init__(self) -> None:
        for name in ("huber_m", "inlier_m", "min_length_m", "min_spread_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"AxisFitParams.{name} must be finite and > 0, got {v!r}")
        if (
            self.min_points < 6
            or self.max_iterations < 1
            or not 0.0 < self.min_inlier_fraction <= 1.0
        ):
            raise ParameterError(
                f"AxisFitParams: min_points >= 6, max_iterations >= 1, "
                f"0 < min_inlier_fraction <= 1 needed, got {self}"
            )


@dataclass(frozen=True)
class AxisFit:
    """A fitted segment axis, camera frame.

    Attributes
    ----------
    ok : the fit is usable; False: see ``reason`` (``point`` and ``direction`` are NaN).
    reason : '' or why there is no fit.
    point : (3,) [m] the axis point nearest the inliers' centroid.
    direction : (3,) unit axis direction (towards ``direction0`` when given, else the sign
        of the points' principal direction).
    radius_scale : the fitted scale of the radii (1 unless ``fit_radius``).
    residual_rms_m : RMS residual of the inliers [m].
    n_points, n_inliers : points given, points within ``inlier_m`` of the surface.
    length_m : the inliers' extent along the axis (5 - 95 %) [m].
    direction_sigma_rad : the direction's standard error from the Gauss-Newton normal
        matrix and the residual spread [rad].
    """

    ok: bool
    reason: str
    point: Array
    direction: Array
    radius_scale: float
    residual_rms_m: float
    n_points: int
    n_inliers: int
    length_m: float
    direction_sigma_rad: float

    def closest_point(self, q: ArrayLike) -> Array:
        """The axis point [m] nearest ``q`` (3,)."""
        q_ = np.asarray(q, dtype=float)
        return self.point + float((q_ - self.point) @ self.direction) * self.direction


def _failed(n: int, reason: str, n_inliers: int = 0) -> AxisFit:
    nan3 = np.full(3, np.nan)
    return AxisFit(
        False,
        reason,
        nan3,
        nan3.copy(),
        float("nan"),
        float("nan"),
        n,
        n_inliers,
        float("nan"),
        float("nan"),
    )


def _normal_basis(u: Array) -> tuple[Array, Array]:
    """Two unit vectors orthonormal to the unit ``u``."""
    x, y, z = float(u[0]), float(u[1]), float(u[2])
    e2 = (
        np.array([0.0, z, -y]) if abs(x) < 0.9 else np.array([-z, 0.0, x])
    )  # u x (1,0,0) or (0,1,0) x u
    e2 /= math.sqrt(float(e2 @ e2))
    return e2, np.array([y * e2[2] - z * e2[1], z * e2[0] - x * e2[2], x * e2[1] - y * e2[0]])


def _jacobian(nrm: Array, along: Array, r: Array, e2: Array, e3: Array, fit_radius: bool) -> Array:
    """(n, 4 or 5) d e_i / d(x, y, a, b[, s]) at zero step (the module docstring's formulas)."""
    ne2, ne3 = np.sum(nrm * e2, axis=1), np.sum(nrm * e3, axis=1)  # no BLAS for tiny products
    cols = [-ne2, -ne3, -along * ne2, -along * ne3]
    if fit_radius:
        cols.append(-r)
    return np.column_stack(cols)


def _residuals(q: Array, r: Array, p: Array, u: Array, s: float) -> tuple[Array, Array, Array]:
    """(residuals e, unit normals n from the axis, axial coordinates v . u)."""
    v = q - p
    along = np.sum(v * u, axis=1)
    wv = v - along[:, None] * u
    rho = np.linalg.norm(wv, axis=1)
    n = wv / np.maximum(rho, 1e-12)[:, None]
    return rho - s * r, n, along


def fit_segment_axis(
    points: ArrayLike,
    radius_m: float | ArrayLike,
    *,
    direction0: ArrayLike | None = None,
    viewpoint: ArrayLike = (0.0, 0.0, 0.0),
    params: AxisFitParams = AxisFitParams(),
) -> AxisFit:
    """The axis of the cylinder (radius ``radius_m``, scalar or per point) that the limb's visible
    surface ``points`` (n, 3) [m] lie on (see the module docstring for the model and the solver).

    ``direction0`` (3,): a first guess of the axis direction (e.g. the lifted bone; it also fixes
    the sign of the result); ``viewpoint`` (3,): the camera centre in the points' frame [m] (the
    visible half faces it). Rows with a NaN are dropped. Degenerate input (too few points, points
    on a line, too short along the axis) returns ``ok=False`` with the reason, never raises.
    """
    q = np.asarray(points, dtype=float)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ParameterError(f"fit_segment_axis: points must be (n, 3), got shape {q.shape}")
    r_all = (
        np.broadcast_to(np.asarray(radius_m, dtype=float), (q.shape[0],))
        if np.ndim(radius_m) == 0
        else np.asarray(radius_m, dtype=float)
    )
    if r_all.shape != (q.shape[0],):
        raise ParameterError(
            f"fit_segment_axis: radius must be a scalar or ({q.shape[0]},), got shape {r_all.shape}"
        )
    if np.any(~np.isfinite(r_all)) or np.any(r_all <= 0):
        raise ParameterError("fit_segment_axis: radii must be finite and > 0 m")
    eye = np.asarray(viewpoint, dtype=float).reshape(-1)
    if eye.shape != (3,) or not np.all(np.isfinite(eye)):
        raise ParameterError(
            f"fit_segment_axis: viewpoint must be a finite (3,) point, got {viewpoint!r}"
        )
    d0 = None if direction0 is None else np.asarray(direction0, dtype=float).reshape(-1)
    if d0 is not None and (
        d0.shape != (3,) or not np.all(np.isfinite(d0)) or np.linalg.norm(d0) < 1e-12
    ):
        raise ParameterError(
            f"fit_segment_axis: direction0 must be a finite non-zero (3,) vector, got {direction0!r}"
        )
    finite = np.all(np.isfinite(q), axis=1)
    q, r = q[finite], np.array(r_all[finite], dtype=float)
    n = len(q)
    if n < params.min_points:
        return _failed(n, f"too few points ({n} < {params.min_points})")
    c = q.mean(axis=0)
    _, sv, vt = np.linalg.svd(q - c, full_matrices=False)
    if sv[1] / math.sqrt(n) < params.min_spread_m:
        return _failed(
            n, f"the points lie on a line (spread across it {1000 * sv[1] / math.sqrt(n):.1f} mm)"
        )
    u = vt[0].copy() if d0 is None else d0 / np.linalg.norm(d0)
    away = c - eye
    away -= (away @ u) * u
    norm_away = np.linalg.norm(away)
    away = away / norm_away if norm_away > 1e-12 else np.zeros(3)
    p = c + (math.pi / 4.0) * float(np.mean(r)) * away
    s = 1.0
    k = params.huber_m
    damping = 1e-6
    normal = np.eye(5 if params.fit_radius else 4)
    e, nrm, along = _residuals(q, r, p, u, s)
    converged = False
    for _ in range(params.max_iterations):
        e2, e3 = _normal_basis(u)
        jac = _jacobian(nrm, along, r, e2, e3, params.fit_radius)
        wgt = np.where(np.abs(e) <= k, 1.0, k / np.maximum(np.abs(e), 1e-12))
        jw = jac * wgt[:, None]
        normal = np.einsum("ij,ik->jk", jac, jw)
        grad = np.einsum("ij,i->j", jw, e)
        try:
            step = -_solve_spd(normal + damping * np.diag(np.diag(normal) + 1e-12), grad)
        except np.linalg.LinAlgError:
            return _failed(n, "the fit's normal equations are singular")
        u_new = u + step[2] * e2 + step[3] * e3
        u_new /= np.linalg.norm(u_new)
        p_new = p + step[0] * e2 + step[1] * e3
        s_new = s + (step[4] if params.fit_radius else 0.0)
        e_new, nrm_new, along_new = _residuals(q, r, p_new, u_new, s_new)
        if np.sum(_huber(e_new, k)) <= np.sum(_huber(e, k)) + 1e-15:
            u, p, s, e, nrm, along = u_new, p_new, s_new, e_new, nrm_new, along_new
            damping = max(damping * 0.3, 1e-9)
            if np.max(np.abs(step[:4])) < 1e-4:  # 0.1 mm, 0.1 mrad: far below the fit's accuracy
                converged = True
                break
        else:
            damping *= 10.0
            if damping > 1e6:
                converged = True  # no further descent: a (local) minimum
                break
    else:
        converged = bool(np.max(np.abs(step[:4])) < 1e-5)
    if not converged:
        return _failed(n, "the fit did not converge")
    inl = np.abs(e) <= params.inlier_m
    n_in = int(inl.sum())
    if n_in < max(params.min_points, params.min_inlier_fraction * n):
        return _failed(
            n,
            f"too few points on the fitted surface ({n_in} of {n} within {1000 * params.inlier_m:.0f} mm)",
            n_in,
        )
    # the visible half faces the camera: the points lie between the axis and the viewpoint
    to_eye = eye - p
    if float(np.mean(nrm[inl] @ to_eye)) <= 0.0:
        return _failed(n, "the fitted axis lies in front of the points (the mirror solution)", n_in)
    lo, hi = np.percentile(along[inl], [5.0, 95.0])
    length = float(hi - lo)
    if length < params.min_length_m:
        return _failed(
            n,
            f"the points span only {100 * length:.1f} cm along the axis (< {100 * params.min_length_m:.1f} cm): "
            "its direction is ill-conditioned",
            n_in,
        )
    # re-centre p at the inliers' axial centroid; orient u
    p = p + float(np.mean(along[inl])) * u
    if float(u @ (vt[0] if d0 is None else d0)) < 0:
        u = -u
    rms = float(np.sqrt(np.mean(e[inl] ** 2)))
    try:
        eye = np.eye(len(normal))
        var = [float(_solve_spd(normal, eye[:, k])[k]) for k in (2, 3)]
        sig_dir = float(math.sqrt(max(var[0], 0.0) + max(var[1], 0.0))) * max(rms, 1e-6)
    except (np.linalg.LinAlgError, ValueError):
        sig_dir = float("inf")
    return AxisFit(True, "", p, u, float(s), rms, n, n_in, length, sig_dir)


def _solve_spd(a: Array, b: Array) -> Array:
    """``a^-1 b`` for a small symmetric positive-definite ``a`` (Cholesky in plain Python: for a 4x4
    system LAPACK's call overhead is larger than the arithmetic)."""
    n = len(b)
    m = a.tolist()
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = m[i][j] - sum(low[i][k] * low[j][k] for k in range(j))
            if i == j:
                if acc <= 0.0:
                    raise np.linalg.LinAlgError("matrix not positive definite")
                low[i][i] = math.sqrt(acc)
            else:
                low[i][j] = acc / low[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = (float(b[i]) - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))) / low[i][i]
    return np.array(x)


def _huber(e: Array, k: float) -> Array:
    a = np.abs(e)
    return np.where(a <= k, 0.5 * e**2, k * (a - 0.5 * k))


# --------------------------------------------------------------------------------------------
# the arm: upper arm and forearm of one frame


@dataclass(frozen=True)
class ArmFitParams:
    """Settings of :func:`arm_points` and :func:`fit_arm_points`: the segmentation, the fit and
    the limb radii.

    The radii are :class:`~rehablfd.perception.limb_surface.ArmCapsules`' adult anthropometry
    (upper arm 4.5 cm; forearm 4.0 cm below the elbow tapering to 2.4 cm at the wrist), not
    values read off this project's renders.
    """

    #: the segments' middle 70 % (a narrower band is a shorter lever for the axis' tilt), at most
    #: 200 points (the depth noise is spatially correlated: more pixels of one blob add little;
    #: docs/perception.md, "The limb-axis fit")
    band: SegmentBand = SegmentBand(fraction_range=(0.15, 0.85), max_points=200)
    fit: AxisFitParams = AxisFitParams()
    upper_arm_radius_m: float = 0.045
    forearm_radius_m: float = 0.040
    wrist_radius_m: float = 0.024
    #: leave out pixels nearer (in the image) the trunk's side (shoulder -> hip) than the upper arm
    exclude_trunk: bool = True

    def __post_init__(self) -> None:
        for name in ("upper_arm_radius_m", "forearm_radius_m", "wrist_radius_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v < 0.3):
                raise ParameterError(f"ArmFitParams.{name} must lie in (0, 0.3) m, got {v!r}")


def arm_points(
    depth_m: NDArray[np.floating],
    intrinsics: Intrinsics,
    uv_shoulder: ArrayLike,
    uv_elbow: ArrayLike,
    uv_wrist: ArrayLike,
    uv_hip: ArrayLike | None = None,
    params: ArmFitParams = ArmFitParams(),
) -> NDArray[np.float32]:
    """The upper arm's and the forearm's depth points of one frame, packed: (2, P, 4) float32
    rows ``x, y, z [m], fraction along the segment`` (P = ``params.band.max_points``; NaN rows
    pad), from :func:`segment_points` (the upper arm's band excluding what is nearer the forearm's
    segment and, with ``exclude_trunk`` and ``uv_hip``, the trunk's side; the forearm's excluding
    the upper arm's)."""
    s, e, w = (np.asarray(x, dtype=float).reshape(-1) for x in (uv_shoulder, uv_elbow, uv_wrist))
    p = params
    ex_upper: list[tuple[ArrayLike, ArrayLike]] = [(e, w)]
    if p.exclude_trunk and uv_hip is not None:
        ex_upper.append((s, np.asarray(uv_hip, dtype=float).reshape(-1)))
    out = np.full((2, p.band.max_points, 4), np.nan, dtype=np.float32)
    ex_fore: list[tuple[ArrayLike, ArrayLike]] = [(s, e)]
    segments: tuple[tuple[Array, Array, float, list[tuple[ArrayLike, ArrayLike]]], ...] = (
        (s, e, p.upper_arm_radius_m, ex_upper),
        (e, w, p.forearm_radius_m, ex_fore),
    )
    for i, (a, b, r, ex) in enumerate(segments):
        sp = segment_points(depth_m, intrinsics, a, b, r, exclude=ex, params=p.band)
        out[i, : sp.n, :3], out[i, : sp.n, 3] = sp.points, sp.fraction
    return out


def fit_arm_points(
    points: ArrayLike,
    guess: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    params: ArmFitParams = ArmFitParams(),
) -> tuple[AxisFit, AxisFit]:
    """(upper-arm axis, forearm axis) from :func:`arm_points`' (2, P, 4) array, by
    :func:`fit_segment_axis` (the forearm as a truncated cone). ``guess``: the lifted (shoulder,
    elbow, wrist) [m], camera frame, whose bones give the fits' first directions and the axes'
    sense (NaN: the points' principal direction)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3 or pts.shape[0] != 2 or pts.shape[2] != 4:
        raise ParameterError(f"fit_arm_points: expected points (2, P, 4), got shape {pts.shape}")
    dirs: list[Array | None] = [None, None]
    if guess is not None:
        g = [np.asarray(x, dtype=float).reshape(-1) for x in guess]
        for i, (a, b) in enumerate(((g[0], g[1]), (g[1], g[2]))):
            d = b - a
            if np.all(np.isfinite(d)) and np.linalg.norm(d) > 1e-6:
                dirs[i] = d
    p = params
    fits = []
    for i, name in enumerate(("upper-arm", "forearm")):
        seg = pts[i][np.all(np.isfinite(pts[i]), axis=1)]
        if len(seg) == 0:
            fits.append(_failed(0, f"no {name} points"))
            continue
        r = (
            np.full(len(seg), p.upper_arm_radius_m)
            if i == 0
            else taper(seg[:, 3], p.forearm_radius_m, p.wrist_radius_m)
        )
        fits.append(fit_segment_axis(seg[:, :3], r, direction0=dirs[i], params=p.fit))
    return fits[0], fits[1]


def fit_arm_axes(
    depth_m: NDArray[np.floating],
    intrinsics: Intrinsics,
    uv_shoulder: ArrayLike,
    uv_elbow: ArrayLike,
    uv_wrist: ArrayLike,
    uv_hip: ArrayLike | None = None,
    guess: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    params: ArmFitParams = ArmFitParams(),
) -> tuple[AxisFit, AxisFit]:
    """(upper-arm axis, forearm axis) of one frame from the joints' pixels [px] and the depth
    image: :func:`arm_points` then :func:`fit_arm_points`."""
    return fit_arm_points(
        arm_points(depth_m, intrinsics, uv_shoulder, uv_elbow, uv_wrist, uv_hip, params),
        guess,
        params,
    )


def pack_axes(fits: Sequence[AxisFit]) -> Array:
    """(len(fits), 6) rows ``point (3) [m], direction (3)``; NaN rows for fits that are not ok."""
    out = np.full((len(fits), 6), np.nan)
    for i, f in enumerate(fits):
        if f.ok:
            out[i, :3], out[i, 3:] = f.point, f.direction
    return out
