"""The arm's joints from its depth points (registration.arm_axes) against exact synthetic geometry:
the sphere fit, the lines' closest points, the elbow from the two lines, and the whole per-view
measurement on a ray-cast depth image of a capsule arm (no noise)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.limb_surface import ArmCapsules, capsule_entry
from rehablfd.registration.arm_axes import (
    ArmAxesParams,
    arm_joints,
    closest_points,
    elbow_from_lines,
    fit_sphere,
)

#: exact synthetic points: the fits recover the geometry to numerical precision
EXACT_ATOL_M = 1e-6
#: the whole measurement on a ray-cast (pixel-sampled, noise-free) depth image, elbow at 90° or
#: more open (measured <= 0.05 mm; at 70° the forearm's band takes in the upper arm's surface near
#: the elbow: 2.2 mm, limb -3.1 mm; docs/registration.md)
JOINT_ATOL_M = 0.001

K = Intrinsics(width=640, height=480, fx=615.0, fy=615.0, cx=319.5, cy=239.5)
CAPS = ArmCapsules()
DELTOID_M = 0.055

finite = st.floats(-1.0, 1.0, allow_nan=False)
vec = st.tuples(finite, finite, finite).map(np.array)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(rotvec))
    if theta < 1e-12:
        return np.eye(3)
    k = rotvec / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


@settings(max_examples=40, deadline=None)
@given(centre=vec, radius=st.floats(0.03, 0.2), seed=st.integers(0, 10_000))
def test_sphere_fit_recovers_a_cap_exactly(centre, radius, seed) -> None:  # type: ignore[no-untyped-def]
    """Points on a third of a sphere (as a camera sees a shoulder's cap) -> its centre and radius."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] < -0.3][:150]  # the cap facing a camera on -z
    start = centre + rng.uniform(-0.3, 0.3, 3) * radius
    fit = fit_sphere(centre + radius * d, start, 0.8 * radius)
    assert np.linalg.norm(fit.centre - centre) < EXACT_ATOL_M
    assert abs(fit.radius_m - radius) < EXACT_ATOL_M


def test_sphere_fit_rejects_too_few_points() -> None:
    with pytest.raises(ParameterError, match="n >= 4"):
        fit_sphere(np.zeros((3, 3)), np.zeros(3), 0.05)


@settings(max_examples=60, deadline=None)
@given(p=vec, n=vec, u1=vec, u2=vec, gap=st.floats(0.0, 0.5), s=finite, t=finite)
def test_closest_points_of_skew_lines(p, n, u1, u2, gap, s, t) -> None:  # type: ignore[no-untyped-def]
    """Two lines through ``p`` and ``p + gap n`` along directions normal to ``n``: their nearest
    points are those two points, wherever along the lines they are given from."""
    if np.linalg.norm(n) < 0.1:
        return
    n = _unit(n)
    d1, d2 = u1 - (u1 @ n) * n, u2 - (u2 @ n) * n
    if (
        min(np.linalg.norm(d1), np.linalg.norm(d2)) < 0.1
        or np.linalg.norm(np.cross(_unit(d1), _unit(d2))) < 0.2
    ):
        return
    a, b = closest_points(p + s * d1, d1, p + gap * n + t * d2, d2)
    assert np.linalg.norm(a - p) < EXACT_ATOL_M
    assert np.linalg.norm(b - (p + gap * n)) < EXACT_ATOL_M


def test_closest_points_refuses_parallel_lines() -> None:
    with pytest.raises(ParameterError, match="parallel"):
        closest_points(np.zeros(3), np.array([1.0, 0, 0]), np.ones(3), np.array([2.0, 0, 0]))


@settings(max_examples=60, deadline=None)
@given(
    rotvec=vec,
    shift=vec,
    bend_deg=st.floats(40.0, 140.0),
    fu=st.floats(0.3, 0.9),
    ff=st.floats(0.3, 0.9),
)
def test_elbow_from_lines_is_the_joint_in_any_frame(rotvec, shift, bend_deg, fu, ff) -> None:  # type: ignore[no-untyped-def]
    """Shoulder, elbow, wrist of a bent arm, the axis points anywhere on the bones: the elbow is
    found exactly, and moving the whole arm rigidly moves the elbow with it."""
    r = _rotation(2.0 * rotvec)
    b = np.radians(bend_deg)
    s, e = np.zeros(3), np.array([0.0, 0.0, -0.3])
    w = e + 0.26 * np.array([np.sin(b), 0.0, np.cos(b)])
    pu, pf = s + fu * (e - s), w + ff * (e - w)
    moved = [r @ x + shift for x in (s, pu, w, pf)]
    elbow, bend, gap, why = elbow_from_lines(*moved)
    assert why == ""
    assert np.linalg.norm(elbow - (r @ e + shift)) < EXACT_ATOL_M
    assert gap < EXACT_ATOL_M
    assert bend == pytest.approx(180.0 - bend_deg if bend_deg > 90 else bend_deg, abs=1e-6)


def test_elbow_from_lines_refuses_a_straight_arm() -> None:
    s, e = np.zeros(3), np.array([0.0, 0.0, -0.3])
    w = e + 0.26 * np.array([np.sin(np.radians(10.0)), 0.0, -np.cos(np.radians(10.0))])
    elbow, bend, _, why = elbow_from_lines(s, 0.5 * (s + e), w, 0.5 * (w + e))
    assert "nearly straight" in why and np.all(np.isnan(elbow))
    assert bend == pytest.approx(10.0, abs=1e-6)


def _render_arm(
    s: np.ndarray,
    e: np.ndarray,
    w: np.ndarray,
    extra: tuple[tuple[np.ndarray, np.ndarray, float], ...] = (),
) -> np.ndarray:
    """Depth image [m] (camera at the origin, looking along +z) of a capsule arm: the deltoid
    (a sphere at the shoulder), the upper arm and the forearm (the anthropometric radii), the
    ``extra`` capsules ``(a, b, radius)``, a wall at 3 m behind."""
    vv, uu = np.mgrid[0 : K.height, 0 : K.width]
    d = np.column_stack(((uu.ravel() - K.cx) / K.fx, (vv.ravel() - K.cy) / K.fy, np.ones(uu.size)))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = len(d)
    parts = (
        (s, s + 1e-4 * (e - s), DELTOID_M),
        (s, e, CAPS.upper_arm),
        (e, w, CAPS.forearm),
        *extra,
    )
    hits = [capsule_entry(d, np.tile(a, (n, 1)), np.tile(b, (n, 1)), r) for a, b, r in parts]
    t = np.nanmin(np.where(np.isnan(hits), np.inf, hits), axis=0)
    z = np.where(np.isfinite(t), t * d[:, 2], 3.0)
    return z.reshape(K.height, K.width).astype(np.float32)


@pytest.mark.parametrize(
    ("bend_deg", "yaw_deg"),
    [(90.0, 35.0), (90.0, 60.0), (105.0, 45.0), (120.0, 50.0), (140.0, 50.0)],
)
def test_arm_joints_on_a_ray_cast_arm(bend_deg: float, yaw_deg: float) -> None:
    """A side view of a capsule arm, the keypoints as a detector reads them (the shoulder 15 mm
    high, the elbow 10 mm low): the shoulder and the elbow centres come from the depth geometry,
    within JOINT_ATOL_M of the truth (the keypoints are 10-15 mm off)."""
    s = np.array([0.0, -0.15, 1.0])
    e = s + np.array([0.0, 0.28, 0.0])  # the upper arm hangs (image y is down)
    b, yaw = np.radians(bend_deg), np.radians(yaw_deg)
    fwd = np.array(
        [np.sin(yaw), 0.0, -np.cos(yaw)]
    )  # the forearm points forward, towards the camera's side
    w = e + 0.26 * (np.sin(b) * fwd - np.cos(b) * np.array([0.0, 1.0, 0.0]))
    depth = _render_arm(s, e, w)
    ks, ke = s + np.array([0.0, -0.015, 0.0]), e + np.array([0.0, 0.010, 0.0])
    joints = arm_joints(depth, K, K.project(ks), K.project(ke), ks, ke, w)
    assert joints.ok, joints.reason
    assert np.linalg.norm(joints.shoulder - s) < JOINT_ATOL_M
    assert np.linalg.norm(joints.elbow - e) < JOINT_ATOL_M
    assert joints.cap_radius_m == pytest.approx(DELTOID_M, abs=JOINT_ATOL_M)
    limb = np.linalg.norm(joints.shoulder - joints.elbow) + np.linalg.norm(joints.elbow - w)
    assert limb == pytest.approx(0.28 + 0.26, abs=JOINT_ATOL_M)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_arm_joints_beside_a_trunk_with_the_pixels_off(side: float) -> None:
    """A trunk (a 12 cm capsule) just beside the upper arm and the detector's joint pixels 6 px off
    towards it: the first band takes in the trunk's surface (one pass: elbow 6.5 mm off), the
    second, the first fit's own silhouette, does not."""
    s = np.array([0.0, -0.15, 1.0])
    e = s + np.array([0.0, 0.28, 0.0])
    w = e + 0.26 * np.array([np.sin(np.radians(50.0)), 0.0, -np.cos(np.radians(50.0))])
    trunk = (np.array([0.17 * side, -0.2, 1.06]), np.array([0.17 * side, 0.35, 1.06]), 0.12)
    depth = _render_arm(s, e, w, (trunk,))
    ks, ke = s + np.array([0.0, -0.015, 0.0]), e + np.array([0.0, 0.010, 0.0])
    off = np.array([6.0 * side, 0.0])
    joints = arm_joints(depth, K, K.project(ks) + off, K.project(ke) + off, ks, ke, w)
    assert joints.ok, joints.reason
    assert np.linalg.norm(joints.shoulder - s) < JOINT_ATOL_M
    assert np.linalg.norm(joints.elbow - e) < JOINT_ATOL_M


def test_arm_joints_keeps_the_shoulder_without_the_forearm() -> None:
    """The forearm outside the depth image's range (nothing to fit): no elbow, but the shoulder's
    cap is still measured (the body origin can use it)."""
    s = np.array([0.0, -0.15, 1.0])
    e = s + np.array([0.0, 0.28, 0.0])
    w = e + np.array([0.2, 0.0, -0.15])
    depth = _render_arm(s, e, e + 1e-4 * (w - e))  # no forearm rendered
    ks, ke = s + np.array([0.0, -0.015, 0.0]), e + np.array([0.0, 0.010, 0.0])
    joints = arm_joints(depth, K, K.project(ks), K.project(ke), ks, ke, w)
    assert not joints.ok and joints.reason.startswith("forearm:")
    assert joints.has_shoulder and np.linalg.norm(joints.shoulder - s) < JOINT_ATOL_M
    assert np.all(np.isnan(joints.elbow))


def test_arm_joints_without_depth_says_why() -> None:
    depth = np.zeros((K.height, K.width), np.float32)
    s, e, w = np.array([0.0, -0.15, 1.0]), np.array([0.0, 0.13, 1.0]), np.array([0.2, 0.13, 0.85])
    joints = arm_joints(depth, K, K.project(s), K.project(e), s, e, w)
    assert not joints.ok and joints.reason.startswith("upper arm:")
    assert np.all(np.isnan(joints.elbow))


def test_arm_joints_missing_keypoint_says_why() -> None:
    depth = np.full((K.height, K.width), 1.0, np.float32)
    nan3 = np.full(3, np.nan)
    joints = arm_joints(depth, K, (300.0, 200.0), (300.0, 300.0), nan3, np.ones(3), np.ones(3))
    assert not joints.ok and "missing" in joints.reason


def test_params_are_checked() -> None:
    with pytest.raises(ParameterError, match="cap_radial_m"):
        ArmAxesParams(cap_radial_m=0.0)
    with pytest.raises(ParameterError, match="cap_radius_range_m"):
        ArmAxesParams(cap_radius_range_m=(0.09, 0.03))
