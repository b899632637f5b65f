"""Unit tests of the limb-segment axis fit (:mod:`rehablfd.perception.arm_fit`): synthetic
cylinders and cones sampled on their visible half with depth noise, depth images ray-cast from
capsules in front of a wall, and degenerate input. No detector, no rendering."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.perception.arm_fit import (
    AxisFit,
    SegmentBand,
    fit_arm_axes,
    fit_segment_axis,
    pack_axes,
    segment_points,
    taper,
)
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.limb_surface import capsule_entry

K = Intrinsics(640, 480, 615.0, 615.0, 320.0, 240.0)
#: noise-free points: the solver's own convergence [m] / [deg]
EXACT_AXIS_M = 1e-5
EXACT_DIR_DEG = 1e-3
#: 5 mm depth noise along the ray (a D435 at ~1.5 m), a 25 cm segment, 400 points
NOISY_AXIS_M = 0.004
NOISY_DIR_DEG = 2.5
#: the analytic Jacobian against forward differences with a 1e-7 step [m per unit]
JACOBIAN_ATOL = 1e-5
#: a radius 30 % off moves the axis by about the radius error (points are on the front half)
WRONG_RADIUS_DIR_DEG = 3.0


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _visible_cylinder(
    p0: np.ndarray,
    u: np.ndarray,
    length: float,
    r_a: float,
    r_b: float,
    n: int,
    noise_m: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Points on the camera-facing half of a (truncated-cone) segment from p0 along u, with noise
    along each point's viewing ray; returns (points, fractions along the segment)."""
    e2 = _unit(np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0]))
    e3 = np.cross(u, e2)
    s = rng.uniform(0.0, length, 8 * n)
    phi = rng.uniform(0.0, 2 * np.pi, 8 * n)
    lam = s / length
    r = r_a + lam * (r_b - r_a)
    normal = np.cos(phi)[:, None] * e2 + np.sin(phi)[:, None] * e3
    x = p0 + s[:, None] * u + r[:, None] * normal
    vis = np.sum(normal * -x, axis=1) > 0.0  # the surface faces the camera
    x, lam = x[vis][:n], lam[vis][:n]
    ray = x / np.linalg.norm(x, axis=1, keepdims=True)
    return x + rng.normal(0.0, noise_m, (len(x), 1)) * ray, lam


def _axis_errors(fit: AxisFit, p0: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(angle between the axes [deg], distance of the fitted axis point from the true axis [m])."""
    ang = float(np.degrees(np.arccos(min(1.0, abs(float(fit.direction @ u))))))
    d = fit.point - p0
    return ang, float(np.linalg.norm(d - (d @ u) * u))


def test_exact_half_cylinder_gives_the_axis() -> None:
    rng = np.random.default_rng(0)
    p0, u = np.array([0.1, -0.1, 1.8]), _unit(np.array([0.2, 1.0, -0.4]))
    pts, _ = _visible_cylinder(p0, u, 0.25, 0.045, 0.045, 300, 0.0, rng)
    fit = fit_segment_axis(pts, 0.045)
    ang, off = _axis_errors(fit, p0, u)
    assert fit.ok, fit.reason
    assert ang < EXACT_DIR_DEG and off < EXACT_AXIS_M
    assert fit.n_inliers == len(pts) and fit.residual_rms_m < EXACT_AXIS_M
    assert fit.closest_point(p0 + 0.1 * u) == pytest.approx(p0 + 0.1 * u, abs=EXACT_AXIS_M)


@settings(max_examples=40, deadline=None)
@given(
    theta=st.floats(30.0, 150.0),
    phi=st.floats(0.0, 360.0),
    radius=st.floats(0.02, 0.06),
    depth=st.floats(1.0, 2.5),
    seed=st.integers(0, 10_000),
)
def test_axis_recovered_for_any_orientation_off_the_ray(
    theta: float, phi: float, radius: float, depth: float, seed: int
) -> None:
    """Any orientation at least 30 deg off the viewing ray (nearer, the camera sees the segment's end)."""
    rng = np.random.default_rng(seed)
    p0 = np.array([0.05, 0.0, depth])
    ray = _unit(p0)
    a = _unit(np.cross(ray, [0.0, 1.0, 0.0]))
    b = np.cross(ray, a)
    th, ph = np.radians(theta), np.radians(phi)
    u = np.cos(th) * ray + np.sin(th) * (np.cos(ph) * a + np.sin(ph) * b)
    pts, _ = _visible_cylinder(p0 - 0.125 * u, u, 0.25, radius, radius, 400, 0.005, rng)
    fit = fit_segment_axis(pts, radius, direction0=u + rng.normal(0.0, 0.15, 3))
    ang, off = _axis_errors(fit, p0, u)
    assert fit.ok, fit.reason
    assert ang < NOISY_DIR_DEG, ang
    assert off < NOISY_AXIS_M, off
    assert float(fit.direction @ u) > 0  # oriented like direction0


def test_tapered_forearm_with_per_point_radius() -> None:
    rng = np.random.default_rng(3)
    p0, u = np.array([-0.1, 0.05, 1.6]), _unit(np.array([1.0, 0.3, -0.5]))
    pts, lam = _visible_cylinder(p0, u, 0.25, 0.040, 0.024, 400, 0.005, rng)
    fit = fit_segment_axis(pts, taper(lam, 0.040, 0.024))
    ang, off = _axis_errors(fit, p0, u)
    assert fit.ok and ang < NOISY_DIR_DEG and off < NOISY_AXIS_M
    mean_r = fit_segment_axis(pts, 0.032)  # one mean radius: the cone's axis tilts
    assert _axis_errors(mean_r, p0, u)[0] > ang


@pytest.mark.parametrize("scale", [0.7, 1.3])
def test_radius_30_percent_wrong_moves_the_axis_by_about_the_radius_error(scale: float) -> None:
    rng = np.random.default_rng(4)
    r = 0.045
    p0, u = np.array([0.1, -0.1, 1.8]), _unit(np.array([0.2, 1.0, -0.4]))
    pts, _ = _visible_cylinder(p0, u, 0.25, r, r, 400, 0.005, rng)
    fit = fit_segment_axis(pts, scale * r)
    ang, off = _axis_errors(fit, p0, u)
    assert fit.ok and ang < WRONG_RADIUS_DIR_DEG
    assert 0.5 * abs(scale - 1) * r < off < 1.5 * abs(scale - 1) * r + NOISY_AXIS_M


def test_analytic_jacobian_matches_finite_differences() -> None:
    from rehablfd.perception.arm_fit import _jacobian, _normal_basis, _residuals

    rng = np.random.default_rng(7)
    q = rng.normal(0.0, 0.1, (50, 3)) + [0.0, 0.0, 2.0]
    r = rng.uniform(0.02, 0.05, 50)
    p, u, s = np.array([0.01, -0.02, 2.05]), _unit(np.array([0.3, 1.0, -0.2])), 1.1
    e0, nrm, along = _residuals(q, r, p, u, s)
    e2, e3 = _normal_basis(u)
    jac = _jacobian(nrm, along, r, e2, e3, fit_radius=True)
    h = 1e-7
    steps = [
        (h * e2, u, s),
        (h * e3, u, s),
        (0.0, _unit(u + h * e2), s),
        (0.0, _unit(u + h * e3), s),
        (0.0, u, s + h),
    ]
    for k, (dp, uk, sk) in enumerate(steps):
        fd = (_residuals(q, r, p + dp, uk, sk)[0] - e0) / h
        np.testing.assert_allclose(jac[:, k], fd, atol=JACOBIAN_ATOL)


def test_degenerate_input_is_a_clear_fallback() -> None:
    rng = np.random.default_rng(5)
    few = fit_segment_axis(rng.normal(size=(10, 3)) * 0.02 + [0, 0, 2], 0.04)
    assert not few.ok and "too few points" in few.reason and np.all(np.isnan(few.point))
    line = np.outer(np.linspace(0, 0.2, 100), [0.0, 1.0, 0.0]) + [0.0, 0.0, 2.0]
    collinear = fit_segment_axis(line, 0.04)
    assert not collinear.ok and "line" in collinear.reason
    # a 3 cm patch of a cylinder's surface (a segment seen end-on shows no more): its axis'
    # direction is not determined, the fit says so
    pts, _ = _visible_cylinder(
        np.array([0.0, 0.0, 2.0]), np.array([0.0, 1.0, 0.0]), 0.03, 0.04, 0.04, 300, 0.0, rng
    )
    end_on = fit_segment_axis(pts, 0.04)
    assert not end_on.ok and "ill-conditioned" in end_on.reason
    nan_rows = np.vstack([line, np.full((5, 3), np.nan)])
    assert fit_segment_axis(nan_rows, 0.04).n_points == len(line)


def test_bad_arguments_are_named_errors() -> None:
    pts = np.zeros((50, 3))
    with pytest.raises(ParameterError, match="points must be"):
        fit_segment_axis(np.zeros((50, 2)), 0.04)
    with pytest.raises(ParameterError, match="radii"):
        fit_segment_axis(pts, -0.04)
    with pytest.raises(ParameterError, match="radius must be"):
        fit_segment_axis(pts, np.ones(3))
    with pytest.raises(ParameterError, match="direction0"):
        fit_segment_axis(pts, 0.04, direction0=[0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="fraction_range"):
        SegmentBand(fraction_range=(0.8, 0.2))
    with pytest.raises(ParameterError, match="depth must be"):
        segment_points(np.zeros(10), K, (1, 1), (5, 5), 0.04)
    with pytest.raises(ParameterError, match="radius"):
        segment_points(np.zeros((48, 64)), K, (1, 1), (5, 5), 0.0)


# ------------------------------------------------------------------------------------------
# segmentation from a depth image


def _render(
    caps: list[tuple[np.ndarray, np.ndarray, float]],
    wall_m: float = 3.0,
    noise_m: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """Depth image [m] (along z) of capsules (a, b, r) in front of a wall, ray-cast exactly."""
    vv, uu = np.mgrid[0 : K.height, 0 : K.width]
    d = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones(uu.shape)], axis=-1).reshape(
        -1, 3
    )
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.full(len(d), np.inf)
    for a, b, r in caps:
        hit = capsule_entry(d, np.broadcast_to(a, d.shape), np.broadcast_to(b, d.shape), r)
        t = np.fmin(t, np.where(np.isfinite(hit), hit, np.inf))
    z = np.where(np.isfinite(t), t * d[:, 2], wall_m)
    z = z + np.random.default_rng(seed).normal(0.0, noise_m, z.shape)
    return z.reshape(K.height, K.width).astype(np.float32)


#: shoulder, elbow, wrist [m] of an arm 1.8 m away, the upper arm hanging, the forearm forwards
S = np.array([0.15, -0.25, 1.8])
E = S + 0.28 * _unit(np.array([0.1, 1.0, 0.05]))
W = E + 0.25 * _unit(np.array([0.3, 0.2, -1.0]))
R_UPPER = 0.045
#: a surface point belongs to the capsule within the noise [m]
ON_SURFACE_M = 0.003


def _surface_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    u = _unit(b - a)
    v = points - a
    s = np.clip(v @ u, 0.0, np.linalg.norm(b - a))
    return np.abs(np.linalg.norm(v - s[:, None] * u, axis=1) - r)


def test_segment_points_are_the_limbs_surface_and_give_its_axis() -> None:
    depth = _render([(S, E, R_UPPER), (E, W, 0.04)])
    for given_depth in (None, (float(S[2] - R_UPPER), float(E[2] - R_UPPER))):
        sp = segment_points(
            depth,
            K,
            K.project(S),
            K.project(E),
            R_UPPER,
            surface_depth_m=given_depth,
            exclude=[(K.project(E), K.project(W))],
        )
        assert sp.reason == "" and sp.n >= 100
        assert np.all(_surface_distance(sp.points, S, E, R_UPPER) < ON_SURFACE_M)
        assert np.all((sp.fraction >= 0.2) & (sp.fraction <= 0.8))
        fit = fit_segment_axis(sp.points, R_UPPER, direction0=E - S)
        ang, off = _axis_errors(fit, S, _unit(E - S))
        assert (
            fit.ok and ang < EXACT_DIR_DEG * 1000 and off < 0.002
        )  # 1 deg, 2 mm: pixel quantisation


def test_segment_points_with_pixels_off_and_depth_noise_and_a_trunk_behind() -> None:
    """The detector's pixels 8-10 px off, 8 mm depth noise, the trunk 6 cm behind the upper arm."""
    trunk = (S + [-0.2, 0.0, 0.17], S + [-0.2, 0.5, 0.17], 0.12)
    depth = _render([(S, E, R_UPPER), (E, W, 0.04), trunk], noise_m=0.008, seed=2)
    uv_e = K.project(E) + [9.0, -8.0]  # the network's elbow pixel, off
    sp = segment_points(
        depth, K, K.project(S) + [-6.0, 5.0], uv_e, R_UPPER, exclude=[(uv_e, K.project(W))]
    )
    fit = fit_segment_axis(sp.points, R_UPPER, direction0=E - S)
    ang, off = _axis_errors(fit, S, _unit(E - S))
    assert fit.ok, fit.reason
    assert ang < 3.0 and off < 0.006


def test_segment_points_degenerate_input() -> None:
    depth = _render([(S, E, R_UPPER)])
    nan_px = segment_points(depth, K, (np.nan, 10.0), K.project(E), R_UPPER)
    assert nan_px.n == 0 and "not finite" in nan_px.reason
    outside = segment_points(depth, K, (-500.0, -500.0), (-400.0, -450.0), R_UPPER)
    assert outside.n == 0 and outside.reason
    no_depth = segment_points(
        np.zeros((K.height, K.width), np.float32), K, K.project(S), K.project(E), R_UPPER
    )
    assert no_depth.n == 0 and "depth" in no_depth.reason
    # the forearm pointing straight at the camera: only its end is seen, the fit says so
    w_on_ray = E - 0.25 * _unit(E)
    depth2 = _render([(S, E, R_UPPER), (E, w_on_ray, 0.04)])
    sp = segment_points(depth2, K, K.project(E), K.project(w_on_ray) + [0.5, 0.5], 0.04)
    fit = fit_segment_axis(sp.points, 0.04, direction0=w_on_ray - E)
    assert not fit.ok and fit.reason


def test_fit_arm_axes_on_a_ray_cast_arm() -> None:
    """Upper arm and tapering forearm (the model's own radii: what it assumes), exact pixels."""
    steps = np.linspace(0.0, 1.0, 9)  # the cone as 8 short capsules
    fore = [
        (E + a * (W - E), E + b * (W - E), float(taper(0.5 * (a + b), 0.040, 0.024)))
        for a, b in itertools.pairwise(steps)
    ]
    depth = _render([(S, E, R_UPPER), *fore], noise_m=0.005, seed=3)
    upper, forearm = fit_arm_axes(
        depth, K, K.project(S), K.project(E), K.project(W), guess=(S, E, W)
    )
    assert upper.ok and forearm.ok, (upper.reason, forearm.reason)
    for fit, (a, b) in ((upper, (S, E)), (forearm, (E, W))):
        ang, off = _axis_errors(fit, a, _unit(b - a))
        assert ang < NOISY_DIR_DEG and off < NOISY_AXIS_M
        assert float(fit.direction @ (b - a)) > 0  # shoulder -> elbow, elbow -> wrist
    packed = pack_axes(
        [
            upper,
            forearm,
            AxisFit(False, "x", *[np.full(3, np.nan)] * 2, *[np.nan] * 2, 0, 0, np.nan, np.nan),
        ]
    )
    assert packed.shape == (3, 6) and np.isnan(packed[2]).all()
    np.testing.assert_allclose(packed[0, 3:], upper.direction)
    # the forearm pointing straight at the camera: its fit says why it has none, the upper arm's stands
    w_on_ray = E - 0.25 * _unit(E)
    depth2 = _render([(S, E, R_UPPER), (E, w_on_ray, 0.04)], noise_m=0.005, seed=4)
    upper2, fore2 = fit_arm_axes(
        depth2, K, K.project(S), K.project(E), K.project(w_on_ray) + [0.5, 0.5]
    )
    assert upper2.ok and not fore2.ok and fore2.reason
