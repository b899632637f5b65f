"""Unit tests of the pipeline's pure geometry: depth lifting, gaps, smoothing, body frame, limbs,
bone repair, knuckle fit. No detector, no rendering."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import RehabError
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.body_frame import (
    body_frames,
    body_rotations,
    to_body,
    trunk_anchored_origin,
)
from rehablfd.perception.bones import ray_to_sphere, repair_bone
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.perception.gaps import GapPolicy, KeypointLostError, bridge_gaps
from rehablfd.perception.knuckles import thumb_directions
from rehablfd.perception.lifting import DepthSampling, SurfaceOffsets, lift_keypoints, sample_depth
from rehablfd.perception.limbs import arm_kinematics, range_of_motion
from rehablfd.perception.smoothing import lowpass_zero_phase, smooth_quaternions
from rehablfd.sim.bodies.skeleton import rot_z

DEPTH_ATOL_M = 1e-6
POS_ATOL_M = 1e-9
ANGLE_ATOL_DEG = 1e-6
SMOOTH_LAG_TOL_S = 1e-3
KNUCKLE_TOL_DEG = 2.0
INTR = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)


# --- depth lifting ---------------------------------------------------------------------------


def test_sample_depth_takes_the_front_surface_at_a_silhouette_edge() -> None:
    depth = np.full((40, 40), 3.0, dtype=np.float32)  # wall
    depth[:, :20] = 2.0  # the arm covers the left half
    assert sample_depth(depth, 20.0, 20.0, DepthSampling()) == pytest.approx(2.0, abs=DEPTH_ATOL_M)


def test_sample_depth_ignores_holes_and_a_flying_pixel() -> None:
    depth = np.full((40, 40), 2.0, dtype=np.float32)
    depth[18:23, 18:23] = 0.0  # hole at the joint
    depth[15, 20] = 1.2  # one flying pixel in front
    assert sample_depth(depth, 20.0, 20.0, DepthSampling()) == pytest.approx(2.0, abs=DEPTH_ATOL_M)


def test_sample_depth_is_nan_without_data() -> None:
    depth = np.zeros((40, 40), dtype=np.float32)
    assert np.isnan(sample_depth(depth, 20.0, 20.0, DepthSampling()))
    assert np.isnan(sample_depth(np.ones((40, 40), np.float32), 500.0, 20.0, DepthSampling()))


def test_lift_pushes_the_point_behind_the_surface_along_its_ray() -> None:
    depth = np.full((480, 640), 2.0, dtype=np.float32)
    uv = np.array([[100.0, 50.0]])
    p = lift_keypoints(uv, ("right_wrist",), depth, INTR)[0]
    surface = INTR.backproject(100.0, 50.0, 2.0)
    assert np.linalg.norm(p - surface) == pytest.approx(SurfaceOffsets().wrist, abs=POS_ATOL_M)
    np.testing.assert_allclose(INTR.project(p), uv[0], atol=1e-9)  # same pixel


# --- gaps --------------------------------------------------------------------------------------


def test_short_gap_is_bridged_and_flagged_long_gap_names_the_frames() -> None:
    t = np.arange(30) / 15.0
    x = np.column_stack((np.sin(t), np.cos(t), t))
    frames = np.arange(100, 130)
    gap = x.copy()
    gap[10:13] = np.nan  # 0.27 s
    filled, bridged = bridge_gaps(t, gap, frames, "right wrist", GapPolicy(max_gap_s=0.5))
    assert bridged.tolist() == [10 <= i < 13 for i in range(30)]
    np.testing.assert_allclose(filled, x, atol=2e-3)
    gap[5:20] = np.nan  # 1.07 s
    with pytest.raises(KeypointLostError, match=r"right wrist lost in frames 105-119"):
        bridge_gaps(t, gap, frames, "right wrist", GapPolicy(max_gap_s=0.5))


def test_leading_and_trailing_gaps_are_not_invented() -> None:
    t = np.arange(10) / 10.0
    x = np.ones((10, 3))
    x[:2] = np.nan
    x[-1] = np.nan
    filled, bridged = bridge_gaps(t, x, np.arange(10), "elbow", GapPolicy())
    assert np.isnan(filled[:2]).all() and np.isnan(filled[-1]).all() and not bridged.any()


# --- smoothing ---------------------------------------------------------------------------------


def test_zero_phase_filter_has_no_lag_and_removes_noise() -> None:
    fps = 30.0
    t = np.arange(300) / fps
    slow = np.sin(2 * np.pi * 0.5 * t)
    noisy = slow + np.random.default_rng(0).normal(0, 0.05, t.shape)
    out = lowpass_zero_phase(noisy[:, None], fps)[:, 0]
    lags = np.arange(-10, 11)
    xc = [np.dot(np.roll(out, k)[20:-20], slow[20:-20]) for k in lags]
    assert lags[int(np.argmax(xc))] == 0
    # white noise keeps ~sqrt(f_c / f_Nyquist) = 0.63 of its std through a 6 Hz low-pass at 30 fps
    assert np.std(out[20:-20] - slow[20:-20]) < 0.75 * np.std(noisy - slow)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_quaternion_smoothing_is_unit_and_ignores_sign_flips(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rv = np.cumsum(rng.normal(0, 0.02, (40, 3)), axis=0)
    q = np.array([quat.from_rotvec(r) for r in rv])
    flipped = q * rng.choice([-1.0, 1.0], size=(40, 1))
    a, b = smooth_quaternions(q, 30.0), smooth_quaternions(flipped, 30.0)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-12)
    assert np.degrees(quat.angle_between(a, b)).max() < 1e-5


# --- body frame --------------------------------------------------------------------------------


def _facing_camera(yaw_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shoulders and right hip of a person 2 m in front of the camera, trunk turned by yaw."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    facing = np.column_stack(([-1.0, 0, 0], [0, 0, -1.0], [0, -1.0, 0]))  # person x, y, z in camera
    yaw_about_up = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # rotation about camera -y (up)
    r_cam_person = yaw_about_up @ facing
    base = np.array([0.0, 0.0, 2.0])
    pts = [base + r_cam_person @ p for p in ([-0.18, 0, 0.5], [0.18, 0, 0.5], [0.09, 0, 0.0])]
    return tuple(np.array(p)[None] for p in pts)  # type: ignore[return-value]


def test_body_frame_axes_for_a_person_facing_the_camera() -> None:
    ls, rs, rh = _facing_camera()
    r = body_rotations(ls, rs, rh)[0]
    np.testing.assert_allclose(r[:, 0], [-1, 0, 0], atol=1e-12)  # person's right = camera's left
    np.testing.assert_allclose(r[:, 1], [0, 0, -1], atol=1e-12)  # forward = towards the camera
    np.testing.assert_allclose(r[:, 2], [0, -1, 0], atol=1e-12)  # up = image up
    assert np.linalg.det(r) == pytest.approx(1.0)


@pytest.mark.parametrize("yaw", [-20.0, 15.0])
def test_body_coordinates_do_not_depend_on_the_trunk_yaw(yaw: float) -> None:
    ref = _facing_camera(0.0)
    turned = _facing_camera(yaw)
    for arm in ("right", "left"):
        r0, o0 = body_frames(*ref, arm)
        r1, o1 = body_frames(*turned, arm)
        for a, b in zip(ref, turned):  # every point keeps its body coordinates
            np.testing.assert_allclose(to_body(a, r0, o0), to_body(b, r1, o1), atol=1e-12)


def test_first_frame_orientation_is_kept_per_frame_follows() -> None:
    ls, rs, rh = (np.vstack((a, b)) for a, b in zip(_facing_camera(0.0), _facing_camera(30.0)))
    first, _ = body_frames(ls, rs, rh, "right", "first")
    per, _ = body_frames(ls, rs, rh, "right", "per-frame")
    np.testing.assert_allclose(first[1], first[0])
    assert not np.allclose(per[1], per[0])


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-0.1, 0.1),
    st.floats(-0.1, 0.1),
    st.floats(-15.0, 15.0),
    st.integers(0, 2),
    st.integers(0, 10**6),
)
def test_trunk_anchored_shoulder_rides_with_the_trunk_not_with_its_keypoint(
    dx: float, dz: float, turn_deg: float, bad_carrier: int, seed: int
) -> None:
    """A rigid trunk that shifts and turns after a still start: the anchored shoulder is the true
    one in every frame although its keypoint wanders off after the start (the arm pulling it) and
    one of the three carriers is 6 cm off in the second half (hidden, misread)."""
    rng = np.random.default_rng(seed)
    n, m = 40, 8
    local = np.array(
        [[0.18, 0.0, 0.0], [-0.18, 0.0, 0.0], [-0.1, 0.0, -0.5], [0.1, 0.0, -0.5]]
    )  # R sh, L sh, hips
    frac = np.clip((np.arange(n) - m) / (n - m), 0.0, 1.0)
    poses = [(rot_z(np.radians(turn_deg * f)), np.array([dx * f, 0.0, 2.0 + dz * f])) for f in frac]
    pts = np.stack([[r @ p + t for p in local] for r, t in poses])  # (n, 4, 3) camera frame
    truth = pts[:, 0].copy()
    keypoint = truth + np.where(np.arange(n)[:, None] >= m, rng.normal(0.0, 0.03, (n, 3)), 0.0)
    carriers = pts[:, 1:].copy()
    carriers[n // 2 :, bad_carrier] += [0.0, 0.06, 0.0]
    rotations = np.stack([r for r, _ in poses])
    got = trunk_anchored_origin(keypoint, carriers, rotations, first_window=m)
    np.testing.assert_allclose(got, truth, atol=POS_ATOL_M)


def test_trunk_anchored_shoulder_needs_the_start_seen() -> None:
    carriers = np.full((5, 3, 3), np.nan)
    with pytest.raises(RehabError, match="first 2 frames"):
        trunk_anchored_origin(
            np.zeros((5, 3)), carriers, np.repeat(np.eye(3)[None], 5, axis=0), first_window=2
        )


def test_degenerate_trunk_names_the_frames() -> None:
    ls, _, rh = _facing_camera()
    with pytest.raises(RehabError, match="frames 7"):
        body_rotations(ls, ls, rh, np.array([7]))


# --- limbs -------------------------------------------------------------------------------------


def test_joint_angles_and_wrist_frame_match_the_synthetic_ground_truth() -> None:
    synth = pytest.importorskip("rehablfd.sim.bodies.skeleton")
    gt = pytest.importorskip("rehablfd.sim.cameras.recording.ground_truth")
    rng = np.random.default_rng(3)
    for side in ("right", "left"):
        for _ in range(20):
            angles = synth.ArmAngles(
                *np.radians(
                    [
                        rng.uniform(0, 90),
                        rng.uniform(-30, 60),
                        rng.uniform(-60, 60),
                        rng.uniform(0, 140),
                        rng.uniform(-80, 80),
                    ]
                )
            )
            p = synth.arm_points(synth.BodyShape(), angles, side)
            kin = arm_kinematics(p.shoulder, p.elbow, p.wrist, p.index_mcp, p.pinky_mcp, side)
            ref = gt.joint_angles_deg(p.shoulder, p.elbow, p.wrist, p.index_mcp, p.pinky_mcp, side)
            assert set(kin.angles_deg) <= set(ref)  # the ground truth adds the arm model's angles
            for name in kin.angles_deg:
                np.testing.assert_allclose(
                    kin.angles_deg[name], ref[name], atol=ANGLE_ATOL_DEG, equal_nan=True
                )
            np.testing.assert_allclose(
                kin.wrist[0],
                gt.wrist_rotation(p.elbow, p.wrist, p.index_mcp, p.pinky_mcp)[0],
                atol=1e-9,
            )


def test_wrist_frame_is_a_rotation_without_a_hand() -> None:
    s, e, w = np.zeros((1, 3)), np.array([[0.05, 0.0, -0.3]]), np.array([[0.05, 0.25, -0.3]])
    nan = np.full((1, 3), np.nan)
    kin = arm_kinematics(s, e, w, nan, nan, "right")
    r = kin.wrist[0]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.isnan(kin.angles_deg["forearm_pronation"][0])
    assert kin.angles_deg["elbow_flexion"][0] == pytest.approx(90.0)


def test_range_of_motion_ignores_undefined_frames() -> None:
    rom = range_of_motion({"a": np.array([10.0, np.nan, 40.0]), "b": np.array([np.nan])})
    assert rom["a"] == pytest.approx(30.0) and np.isnan(rom["b"])


# --- bones, knuckles ---------------------------------------------------------------------------


def test_ray_to_sphere_keeps_the_pixel_and_sets_the_length() -> None:
    parent = np.array([[0.1, 0.2, 2.0]])
    child_true = np.array([[0.15, 0.45, 1.8]])
    length = float(np.linalg.norm(child_true - parent))
    occluded = child_true * (1.6 / 1.8)  # read on the same ray, 20 cm too near
    fixed = ray_to_sphere(occluded, parent, length, t_ref=np.linalg.norm(child_true, axis=1) + 0.02)
    np.testing.assert_allclose(fixed, child_true, atol=1e-9)


def test_repair_bone_fixes_only_implausible_frames() -> None:
    t = np.arange(20) / 10.0
    parent = np.tile([0.0, 0.0, 2.0], (20, 1))
    # the forearm pointing at the camera: a depth error changes the bone's length
    child = parent + np.column_stack((0.05 * np.sin(t), np.full(20, 0.1), np.full(20, -0.22)))
    bad = child.copy()
    bad[7] *= 0.92  # 14 cm too near along the ray: the hand in front of the wrist
    bad[12] *= 0.7  # 53 cm too near: a panel in front of the arm, not the joint at all
    out, flagged, med = repair_bone(parent, bad, t)
    assert flagged.tolist() == [i in (7, 12) for i in range(20)]
    np.testing.assert_allclose(out[7], child[7], atol=5e-3)  # the median length differs by 3 mm
    assert np.isnan(out[12]).all()
    assert med == pytest.approx(np.median(np.linalg.norm(child - parent, axis=1)), rel=1e-2)


def test_knuckle_fit_recovers_the_direction_from_pixels_and_depth_sign() -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        f = rng.normal(size=3)
        f /= np.linalg.norm(f)
        n = np.cross(f, rng.normal(size=3))
        n /= np.linalg.norm(n)
        h = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(1.5, 2.5)])
        i, p = h + 0.025 * n, h - 0.025 * n
        got = thumb_directions(
            f[None],
            h[None],
            INTR.project(i)[None],
            INTR.project(p)[None],
            np.array([i[2] - p[2]]),
            INTR,
        )[0]
        assert np.degrees(np.arccos(np.clip(got @ n, -1, 1))) < KNUCKLE_TOL_DEG


def test_knuckle_fit_does_not_flip_where_the_depth_difference_lies() -> None:
    n_frames = 40
    f = np.tile([0.0, 0.3, -1.0], (n_frames, 1))
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    a = np.cross(f[0], [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(f[0], a)
    th = np.linspace(0.2, 1.4, n_frames)  # slow pronation
    n = np.cos(th)[:, None] * a + np.sin(th)[:, None] * b
    h = np.tile([0.1, 0.2, 2.0], (n_frames, 1))
    i, p = h + 0.025 * n, h - 0.025 * n
    dz = i[:, 2] - p[:, 2]
    dz[10:16] *= -1.0  # the pinky hidden behind the index: wrong sign for a few frames
    got = thumb_directions(
        f,
        h,
        np.array([INTR.project(x) for x in i]),
        np.array([INTR.project(x) for x in p]),
        dz,
        INTR,
    )
    err = np.degrees(np.arccos(np.clip(np.sum(got * n, axis=1), -1, 1)))
    assert err.max() < KNUCKLE_TOL_DEG + 2.0


def test_limb_length_is_at_least_the_observed_reach() -> None:
    from rehablfd.perception.pipeline import consistent_limb_length

    wrist = np.array([[0.0, 0.0, -0.60]] * 50 + [[0.0, 0.3, -0.2]] * 50)
    limb, notes = consistent_limb_length(0.58, wrist)
    assert limb == pytest.approx(0.60, abs=1e-9) and notes and "raised" in notes[0]
    limb, notes = consistent_limb_length(0.62, wrist)
    assert limb == 0.62 and notes == ()
