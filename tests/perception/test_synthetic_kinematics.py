"""Ground-truth definitions: the arm chain and the geometric angle definitions agree exactly."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.geometry import quaternion as quat
from rehablfd.sim.bodies.motions import EXERCISES, exercise_angles
from rehablfd.sim.bodies.skeleton import ArmAngles, BodyShape, arm_points, trunk_points
from rehablfd.sim.cameras.recording.ground_truth import body_frame, joint_angles_deg, wrist_rotation

ANGLE_ATOL_DEG = 1e-6
POS_ATOL_M = 1e-9

deg = st.floats
# the definitions are the Euler angles of the chain for |flexion| < 90 (abduction NaN beyond ~72)
single_plane = st.tuples(st.floats(0, 150), st.floats(-40, 70))


def _close_or_undefined(got: np.ndarray, want: float, atol: float) -> None:
    if np.isnan(got).all():
        return
    np.testing.assert_allclose(got, want, atol=atol)


@settings(max_examples=200, deadline=None)
@given(
    plane=single_plane,
    rotation=st.floats(-80, 80),
    elbow=st.floats(31, 150),
    pronation=st.floats(-85, 85),
    side=st.sampled_from(["right", "left"]),
)
def test_geometric_angles_recover_the_chain(
    plane: tuple[float, float], rotation: float, elbow: float, pronation: float, side: str
) -> None:
    abd, flex = plane
    a = ArmAngles(*np.radians([abd, flex, rotation, elbow, pronation]))
    pts = arm_points(BodyShape(), a, side)
    got = joint_angles_deg(pts.shoulder, pts.elbow, pts.wrist, pts.index_mcp, pts.pinky_mcp, side)
    np.testing.assert_allclose(got["elbow_flexion"], elbow, atol=ANGLE_ATOL_DEG)
    _close_or_undefined(got["shoulder_abduction"], abd, ANGLE_ATOL_DEG)
    _close_or_undefined(got["shoulder_flexion"], flex, ANGLE_ATOL_DEG)
    assert not np.isnan(got["shoulder_abduction"]).any()
    np.testing.assert_allclose(got["shoulder_rotation"], rotation, atol=1e-5)
    np.testing.assert_allclose(got["forearm_pronation"], pronation, atol=1e-5)


@given(abd=st.floats(0, 90), rotation=st.floats(-80, 80))
def test_rotation_with_abducted_arm(abd: float, rotation: float) -> None:
    a = ArmAngles(
        shoulder_abduction=np.radians(abd),
        shoulder_rotation=np.radians(rotation),
        elbow_flexion=np.radians(90),
    )
    pts = arm_points(BodyShape(), a, "right")
    got = joint_angles_deg(
        pts.shoulder, pts.elbow, pts.wrist, pts.index_mcp, pts.pinky_mcp, "right"
    )
    np.testing.assert_allclose(got["shoulder_rotation"], rotation, atol=1e-5)


def test_rotation_and_pronation_undefined_with_straight_elbow() -> None:
    pts = arm_points(BodyShape(), ArmAngles(elbow_flexion=np.radians(10)), "right")
    got = joint_angles_deg(
        pts.shoulder, pts.elbow, pts.wrist, pts.index_mcp, pts.pinky_mcp, "right"
    )
    assert np.isnan(got["shoulder_rotation"]).all() and np.isnan(got["forearm_pronation"]).all()


def test_limb_lengths_and_mirror() -> None:
    shape = BodyShape(limb_length=0.61)
    a = ArmAngles(*np.radians([20, 0, 10, 60, 30]))
    r, left = arm_points(shape, a, "right"), arm_points(shape, a, "left")
    assert np.linalg.norm(r.wrist - r.shoulder) < 0.61
    assert np.linalg.norm(r.elbow - r.shoulder) == np.float64(shape.upper_arm_length) or np.isclose(
        np.linalg.norm(r.elbow - r.shoulder), shape.upper_arm_length
    )
    np.testing.assert_allclose(np.linalg.norm(r.wrist - r.elbow), shape.forearm_length)
    np.testing.assert_allclose(left.wrist, r.wrist * [-1, 1, 1], atol=POS_ATOL_M)
    assert left.shoulder[0] < 0 < r.shoulder[0]


def test_body_frame_of_upright_person_is_the_person_frame() -> None:
    p = trunk_points(BodyShape())
    t = body_frame(p["left_shoulder"], p["right_shoulder"], p["right_hip"], "right")
    np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(t[:3, 3], p["right_shoulder"])
    t_left = body_frame(p["left_shoulder"], p["right_shoulder"], p["right_hip"], "left")
    np.testing.assert_allclose(t_left[:3, 3], p["left_shoulder"])


def test_neutral_wrist_frame() -> None:
    """Elbow 90°, forearm forward, thumb up: x forward, y up, z lateral (right arm)."""
    pts = arm_points(BodyShape(), ArmAngles(elbow_flexion=np.pi / 2), "right")
    r = wrist_rotation(pts.elbow, pts.wrist, pts.index_mcp, pts.pinky_mcp)[0]
    np.testing.assert_allclose(r, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-9)
    np.testing.assert_allclose(quat.to_matrix(quat.from_matrix(r)), r, atol=1e-9)


def test_exercises_hit_their_range() -> None:
    """Every library exercise reaches its key poses: the moving angles at rest and at the far pose."""
    from rehablfd.patients import library

    t = np.linspace(0, 4, 81)
    for ex, moving, lo, hi in (
        ("elbow_flexion", "elbow_flexion", 20, 130),
        ("shoulder_abduction", "humerus_deg", 8, 95),
        ("shoulder_flexion", "humerus_deg", 5, 100),
    ):
        angles = exercise_angles(ex, t, 4.0, 2)
        vals = np.array(
            [
                a.humerus_deg[1] if moving == "humerus_deg" else np.degrees(getattr(a, moving))
                for a in angles
            ]
        )
        assert np.isclose(vals.min(), lo) and np.isclose(vals.max(), hi)
    rot = np.array([a.humerus_deg[2] for a in exercise_angles("shoulder_rotation", t, 4.0, 2)])
    assert np.isclose(rot.min(), -45.0) and np.isclose(rot.max(), 45.0)
    assert set(EXERCISES) == set(library.NAMES) and len(EXERCISES) >= 10


def test_proportional_body_scales_with_the_limb() -> None:
    a, b = BodyShape.proportional(0.55), BodyShape.proportional(0.61)
    assert a == BodyShape()
    assert b.upper_arm_length + b.forearm_length == np.float64(0.61) or np.isclose(
        b.upper_arm_length + b.forearm_length, 0.61
    )
    assert np.isclose(b.trunk_length / a.trunk_length, 0.61 / 0.55)
    assert np.isclose(b.hand_scale, 0.61 / 0.55)
