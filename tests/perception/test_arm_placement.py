"""Unit tests of the arm placement geometry (engineer P5): the capsule model of the arm's surface,
the ray solve (depth reading + bone length + continuity) and the hand/body wrist fusion.
No detector, no rendering; synthetic points with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.perception.bones import RaySolve, solve_on_rays
from rehablfd.perception.limb_surface import (
    ArmCapsules,
    PalmPlate,
    capsule_entry,
    joint_offsets,
    palm_offset,
)
from rehablfd.perception.wrist import (
    WRIST_TO_MCP3_M,
    HandWristFusion,
    fuse_hand_wrist,
    refine_wrist,
)

#: exact geometry [m]
EXACT_M = 1e-9
#: the ray solve on a 5 mm grid refined by a parabola, with 1 cm reading noise [m]
RAY_SOLVE_TOL_M = 0.01
CAPS = ArmCapsules()


def test_capsule_entry_across_along_and_oblique() -> None:
    d = np.array([[0.0, 0.0, 1.0]])
    along = capsule_entry(d, np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, 1.8]]), 0.05)
    across = capsule_entry(d, np.array([[-0.1, 0.0, 2.0]]), np.array([[0.1, 0.0, 2.0]]), 0.05)
    th = np.radians(45.0)
    oblique = capsule_entry(
        d,
        np.array([[0.0, 0.0, 2.0]]),
        np.array([[0.2 * np.sin(th), 0.0, 2.0 - 0.2 * np.cos(th)]]),
        0.05,
    )
    miss = capsule_entry(d, np.array([[0.5, 0.0, 2.0]]), np.array([[0.6, 0.0, 2.0]]), 0.05)
    assert along[0] == pytest.approx(1.75, abs=EXACT_M)  # the far end's cap, towards the camera
    assert across[0] == pytest.approx(1.95, abs=EXACT_M)  # the radius
    assert oblique[0] == pytest.approx(2.0 - 0.05 / np.sin(th), abs=EXACT_M)  # r / sin(theta)
    assert np.isnan(miss[0])


def _palm_offset_by_marching(elbow, wrist, index_mcp, pinky_mcp, palm: PalmPlate) -> float:  # type: ignore[no-untyped-def]
    """The same offset by stepping along the ray in 0.1 mm steps and testing each point."""
    f = (wrist - elbow) / np.linalg.norm(wrist - elbow)
    n = pinky_mcp - index_mcp
    n = n - (n @ f) * f
    n /= np.linalg.norm(n)
    axes = np.column_stack((f, n, np.cross(f, n)))
    centre = wrist + 0.5 * palm.length * f
    half = np.array([0.5 * palm.length, palm.half_width, palm.half_thickness])
    t_j = np.linalg.norm(wrist)
    d = wrist / t_j
    for t in np.arange(t_j - 0.25, t_j + 1e-9, 1e-4):
        if np.all(np.abs(axes.T @ (t * d - centre)) <= half):
            return float(t_j - t)
    return 0.0


@given(st.floats(0.0, np.pi), st.floats(0.0, 2.0 * np.pi), st.floats(0.0, 2.0 * np.pi))
@settings(max_examples=60, deadline=None)
def test_palm_offset_matches_a_ray_march_for_any_hand_orientation(
    polar: float, azimuth: float, roll: float
) -> None:
    # the forearm (elbow -> wrist) in any direction, the knuckle line rolled about it
    palm = PalmPlate()
    wrist = np.array([0.05, -0.1, 1.8])
    f = np.array([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), -np.cos(polar)])
    e1 = np.cross(f, [0.0, 1.0, 0.0] if abs(f[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    across = np.cos(roll) * e1 + np.sin(roll) * np.cross(f, e1)
    elbow = wrist - 0.25 * f
    index_mcp, pinky_mcp = wrist + 0.09 * f - 0.03 * across, wrist + 0.09 * f + 0.03 * across
    got = palm_offset(elbow[None], wrist[None], index_mcp[None], pinky_mcp[None], palm)[0]
    assert got == pytest.approx(
        _palm_offset_by_marching(elbow, wrist, index_mcp, pinky_mcp, palm), abs=2e-4
    )  # [m]
    assert (
        0.0
        <= got
        <= np.sqrt(palm.length**2 + 4 * palm.half_width**2 + 4 * palm.half_thickness**2) + 1e-9
    )


def test_palm_offset_towards_away_and_without_knuckles() -> None:
    wrist, towards = (
        np.array([[0.0, 0.0, 2.0]]),
        np.array([[0.0, 0.0, 2.25]]),
    )  # forearm points at the camera
    idx, pky = np.array([[-0.03, 0.0, 1.91]]), np.array([[0.03, 0.0, 1.91]])
    assert palm_offset(towards, wrist, idx, pky)[0] == pytest.approx(
        0.09, abs=1e-9
    )  # the palm's length [m]
    away = np.array([[0.0, 0.0, 1.75]])
    assert (
        palm_offset(away, wrist, idx + [0, 0, 0.18], pky + [0, 0, 0.18])[0] == 0.0
    )  # the palm behind the wrist
    assert np.isnan(
        palm_offset(towards, wrist, np.full((1, 3), np.nan), pky)[0]
    )  # knuckles not seen


def test_joint_offsets_follow_the_forearm_orientation() -> None:
    s = np.array([[0.2, -0.1, 2.0]])
    e = s + [0.0, 0.3, 0.0]  # upper arm hanging, across the ray
    w_across = e + [0.25, 0.0, 0.0]  # forearm sideways, across the ray
    w_towards = e - 0.25 * e / np.linalg.norm(e)  # forearm pointing straight at the camera
    oe, ow = joint_offsets(s, e, w_across, CAPS)
    assert ow[0] == pytest.approx(
        CAPS.wrist, abs=1e-3
    )  # the distal forearm's radius (1 mm: ray not quite normal)
    assert oe[0] == pytest.approx(CAPS.upper_arm, abs=2e-3)
    oe2, ow2 = joint_offsets(s, e, w_towards, CAPS)
    # the ray through the elbow runs down the forearm and the hand: it meets the hand's front
    assert oe2[0] == pytest.approx(0.25 + CAPS.hand_length + CAPS.hand, abs=0.01)
    assert ow2[0] == pytest.approx(CAPS.hand_length + CAPS.hand, abs=0.01)


def _bone_clip(n: int = 40, towards: bool = True):  # type: ignore[no-untyped-def]
    """Parent fixed 2 m away; child on a 0.25 m bone swinging in a plane containing the ray."""
    t = np.arange(n) / 15.0
    parent = np.tile([0.1, 0.2, 2.0], (n, 1))
    ang = np.radians(20.0 + 60.0 * (1 - np.cos(2 * np.pi * t / t[-1])) / 2)
    if towards:  # swings from across the ray towards the camera
        child = parent + 0.25 * np.column_stack((np.zeros(n), np.cos(ang), -np.sin(ang)))
    else:  # stays across the ray (ill-conditioned for the bone)
        child = parent + 0.25 * np.column_stack((np.sin(ang), np.cos(ang), np.zeros(n)))
    return t, parent, child


def test_ray_solve_recovers_occluded_frames_from_the_bone_length() -> None:
    t, parent, child = _bone_clip()
    rng = np.random.default_rng(0)
    reading = child * (1.0 + rng.normal(0.0, 0.004, (len(t), 1)))  # ~1 cm along the ray
    hidden = np.zeros(len(t), bool)
    hidden[15:25] = True  # the hand in front: 12 cm too near
    r = np.linalg.norm(reading, axis=1, keepdims=True)
    reading[hidden] *= (r[hidden] - 0.12) / r[hidden]
    solved, inlier, _ = solve_on_rays(parent, reading, t, 0.25, RaySolve(), occluded=hidden)
    err = np.linalg.norm(solved - child, axis=1)
    assert err[hidden].max() <= RAY_SOLVE_TOL_M
    assert err.max() <= 2 * RAY_SOLVE_TOL_M
    assert not inlier[hidden].any() and inlier[~hidden].mean() > 0.9
    assert np.linalg.norm(reading - child, axis=1)[hidden].min() > 0.1  # what the camera saw


def test_ray_solve_keeps_the_reading_where_the_bone_lies_across_the_ray() -> None:
    t, parent, child = _bone_clip(towards=False)
    reading = child.copy()
    reading[:, :] *= 1.0 + 0.01 / np.linalg.norm(child, axis=1, keepdims=True)  # 1 cm too far
    solved, _, sigma = solve_on_rays(parent, reading, t, 0.25, RaySolve(), focal_px=615.0)
    # the bone cannot tell: the reading decides, so the 1 cm stays (within the grid's 5 mm)
    dr = np.linalg.norm(solved, axis=1) - np.linalg.norm(child, axis=1)
    assert np.all(np.abs(dr - 0.01) <= 0.005)
    assert np.all(sigma >= RaySolve().sigma_depth_m * 0.5)


def test_ray_solve_leaves_nan_rows_and_short_clips_alone() -> None:
    t, parent, child = _bone_clip(10)
    reading = child.copy()
    reading[3] = np.nan
    solved, _, _ = solve_on_rays(parent, reading, t, 0.25)
    assert np.isnan(solved[3]).all() and np.isfinite(solved[[0, 9]]).all()
    one, _, _ = solve_on_rays(parent[:1], child[:1], t[:1], 0.25)
    np.testing.assert_allclose(one, child[:1], atol=EXACT_M)


def test_fuse_hand_wrist_gates_averages_and_bridges() -> None:
    n = 10
    t = np.arange(n) / 10.0
    body = np.tile([0.0, 0.0, 2.0], (n, 1))
    hand = body + [0.0, 0.04, 0.0]  # 4 cm lower in the image: the body model's wrist slid up
    uv_e = np.tile([320.0, 100.0], (n, 1))
    uv_b = np.tile([320.0, 200.0], (n, 1))  # 100 px forearm
    uv_h = uv_b + [0.0, 12.0]
    hand[4] = np.nan  # hand lost
    uv_h[7] = uv_b[7] + [0.0, 80.0]  # another hand, 80 px away (> 0.6 forearm): not used
    fused, used = fuse_hand_wrist(t, body, hand, uv_b, uv_h, uv_e, HandWristFusion(hand_weight=0.5))
    assert used.tolist() == [i not in (4, 7) for i in range(n)]
    np.testing.assert_allclose(fused[used], body[used] + [0.0, 0.02, 0.0], atol=EXACT_M)
    np.testing.assert_allclose(
        fused[[4, 7]], body[[4, 7]] + [0.0, 0.02, 0.0], atol=EXACT_M
    )  # bridged
    body_gap = body.copy()
    body_gap[2] = np.nan  # the body model lost the wrist, the hand did not: no jump
    gap, _ = fuse_hand_wrist(t, body_gap, hand, uv_b, uv_h, uv_e, HandWristFusion(hand_weight=0.5))
    np.testing.assert_allclose(gap[2], body[2] + [0.0, 0.02, 0.0], atol=EXACT_M)
    alone, used_alone = fuse_hand_wrist(t, body * np.nan, hand, uv_b, uv_h, uv_e)
    assert used_alone[0] and np.allclose(alone[0], hand[0])


def test_refine_wrist_from_the_knuckle_bridges_short_losses_only() -> None:
    """The wrist 8.5 cm behind the middle knuckle along elbow -> knuckle; the body model's wrist
    2 cm up the forearm is corrected, a 0.3 s hand loss is bridged, beyond 0.5 s the wrist is kept."""
    n = 30
    t = np.arange(n) / 10.0
    elbow = np.tile([0.0, 0.0, 2.0], (n, 1))
    true_wrist = elbow + [0.0, 0.25, 0.0]
    knuckle = true_wrist + [0.0, WRIST_TO_MCP3_M, 0.0]
    body = true_wrist - [0.0, 0.02, 0.0]
    knuckle[5:8] = np.nan  # 0.3 s without the hand: bridged
    knuckle[15:] = np.nan  # the hand gone for good: kept 0.5 s, then the body model's wrist
    out, used = refine_wrist(t, body, elbow, knuckle)
    assert used == 12
    np.testing.assert_allclose(out[:20], true_wrist[:20], atol=EXACT_M)
    np.testing.assert_allclose(out[20:], body[20:], atol=EXACT_M)


def test_ray_solve_takes_a_hidden_joints_range_from_a_limb_axis() -> None:
    """Bone across the ray, reading only a bound (the forearm in front, 10 cm too near) and the
    clip's bone length 1 cm long (the sphere then meets the ray ~7 cm off): the fitted upper-arm
    axis through the joint decides the range; an axis that misses the ray by far (a fit of the
    wrong surface) changes nothing (the capped cost is flat)."""
    t, parent, child = _bone_clip(towards=False)
    n = len(t)
    reading = child * (1.0 - 0.10 / np.linalg.norm(child, axis=1, keepdims=True))
    hidden = np.ones(n, bool)
    # the axis through parent and child, 2 mm off (a fit's error)
    u = (child - parent) / np.linalg.norm(child - parent, axis=1, keepdims=True)
    axis = ((parent + [0.002, 0.0, 0.0], u),)
    with_axis, _, _ = solve_on_rays(
        parent, reading, t, 0.26, RaySolve(), hidden, focal_px=615.0, axes=axis
    )
    assert np.linalg.norm(with_axis - child, axis=1).max() <= RAY_SOLVE_TOL_M
    without, _, _ = solve_on_rays(parent, reading, t, 0.26, RaySolve(), hidden, focal_px=615.0)
    assert (
        np.linalg.norm(without - child, axis=1).max() > 3 * RAY_SOLVE_TOL_M
    )  # what the axis fixes
    far = ((parent + [1.0, 0.0, 0.0], u),)
    with_far, _, _ = solve_on_rays(
        parent, reading, t, 0.26, RaySolve(), hidden, focal_px=615.0, axes=far
    )
    np.testing.assert_allclose(with_far, without, atol=EXACT_M)
    nan_axis = ((np.full((n, 3), np.nan), u),)
    with_nan, _, _ = solve_on_rays(
        parent, reading, t, 0.26, RaySolve(), hidden, focal_px=615.0, axes=nan_axis
    )
    np.testing.assert_allclose(with_nan, without, atol=EXACT_M)


def test_axis_cost_names_are_checked() -> None:
    from rehablfd.errors import ParameterError
    from rehablfd.perception.reconstruct import AXIS_COSTS, ReconstructParams

    assert ReconstructParams(axis_cost=AXIS_COSTS).axis_cost == AXIS_COSTS
    assert ReconstructParams(axis_cost=()).axis_cost == ()
    with pytest.raises(ParameterError, match="unknown 'wrist/upper_arm'"):
        ReconstructParams(axis_cost=("wrist/upper_arm",))
