"""The arm model without a singularity where people exercise (rehablfd.patients.arm_model)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.patients.arm_model import (
    MIN_FLEXION_FOR_ROTATION_DEG,
    arm_angles,
    arm_angles_from_joints,
    swing_reference,
    upper_arm_direction,
)
from rehablfd.perception.limbs import arm_kinematics

#: exact geometry [deg]
EXACT_DEG = 1e-7
#: largest step of an angle between samples 0.5° of motion apart on a regular path [deg]
SMOOTH_STEP_DEG = 1.0


def _rotate_about(axis: np.ndarray, v: np.ndarray, angle_deg: float) -> np.ndarray:
    a = np.radians(angle_deg)
    k = axis / np.linalg.norm(axis)
    return v * np.cos(a) + np.cross(k, v) * np.sin(a) + k * (k @ v) * (1.0 - np.cos(a))


def _forearm(u: np.ndarray, rotation_deg: float, elbow_deg: float) -> np.ndarray:
    """The forearm direction at ``elbow_deg`` of flexion, turned ``rotation_deg`` about u from the
    swing reference (the definition, built independently with Rodrigues)."""
    r = swing_reference(u[None])[0]
    fn = _rotate_about(u, r, rotation_deg)
    e = np.radians(elbow_deg)
    return np.cos(e) * u + np.sin(e) * fn


@settings(max_examples=200, deadline=None)
@given(
    plane=st.floats(-90.0, 179.0),
    elevation=st.floats(10.5, 165.0),
    rotation=st.floats(-85.0, 85.0),
    elbow=st.floats(MIN_FLEXION_FOR_ROTATION_DEG + 1.0, 150.0),
)
def test_the_chart_inverts_everywhere_people_exercise(
    plane: float, elevation: float, rotation: float, elbow: float
) -> None:
    u = upper_arm_direction(plane, elevation)
    a = arm_angles(u[None], _forearm(u, rotation, elbow)[None])
    assert a.elevation[0] == pytest.approx(elevation, abs=1e-6)
    assert a.plane_of_elevation[0] == pytest.approx(plane, abs=1e-6)
    assert a.axial_rotation[0] == pytest.approx(rotation, abs=1e-6)
    assert a.elbow_flexion[0] == pytest.approx(elbow, abs=1e-6)


def test_forward_flexion_through_90_degrees_is_smooth_where_the_euler_chain_locks() -> None:
    """Flexion 0 -> 150° in the sagittal plane, elbow 90°, forearm neutral: every angle of the model
    moves smoothly (the old chain R_y(-abd) R_x(flex) R_z(-rot) loses abduction and swings the rotation
    near 90°)."""
    flex = np.linspace(0.0, 150.0, 301)
    shoulder = np.zeros((flex.size, 3))
    u = np.stack([upper_arm_direction(90.0, f) for f in flex])
    f = np.stack([_forearm(ui, 0.0, 90.0) for ui in u])
    elbow = 0.3 * u
    wrist = elbow + 0.25 * f
    a = arm_angles_from_joints(shoulder, elbow, wrist)
    assert np.allclose(a.elevation, flex, atol=1e-6)
    assert np.all(np.isfinite(a.axial_rotation)) and np.max(np.abs(a.axial_rotation)) < 1e-6
    assert (
        np.all(np.isfinite(a.forward_flexion))
        and np.max(np.abs(np.diff(a.forward_flexion))) < SMOOTH_STEP_DEG
    )
    defined = flex > 10.5
    assert np.allclose(a.plane_of_elevation[defined], 90.0, atol=1e-6)
    old = arm_kinematics(
        shoulder, elbow, wrist, wrist + np.array([-1.0, 0.0, 0.0]), wrist, "right"
    ).angles_deg
    old_abd = old["shoulder_abduction"]
    assert np.isnan(old_abd).any(), "the Euler chain's abduction is undefined near 90° of flexion"


def test_hanging_arm_rotation_is_the_conventions_rotation() -> None:
    """With the upper arm hanging and the elbow at 90°, the axial rotation equals docs/conventions.md's
    shoulder_rotation (+ external: the forearm turned out)."""
    rot = np.linspace(-60.0, 60.0, 25)
    u = np.array([0.0, 0.0, -1.0])
    f = np.stack([_rotate_about(u, np.array([0.0, 1.0, 0.0]), r) for r in rot])
    shoulder, elbow = np.zeros((rot.size, 3)), np.tile(0.3 * u, (rot.size, 1))
    wrist = elbow + 0.25 * f
    a = arm_angles_from_joints(shoulder, elbow, wrist)
    old = arm_kinematics(
        shoulder, elbow, wrist, wrist + np.array([0.0, 0.0, 1.0]), wrist, "right"
    ).angles_deg
    assert np.allclose(a.axial_rotation, old["shoulder_rotation"], atol=1e-6)
    assert (
        a.axial_rotation[-1] > 0 and wrist[-1, 0] > 0
    )  # external moves the hand out (+x, right arm)


def test_external_rotation_at_90_abduction_points_the_forearm_up() -> None:
    u = upper_arm_direction(0.0, 90.0)
    a = arm_angles(u[None], np.array([[0.0, 0.0, 1.0]]))
    assert a.axial_rotation[0] == pytest.approx(90.0, abs=EXACT_DEG)
    assert a.abduction[0] == pytest.approx(90.0, abs=EXACT_DEG)
    assert np.isnan(a.forward_flexion[0])  # undefined for an arm pointing straight sideways


def test_left_arm_reads_like_the_right_one_mirrored() -> None:
    rng = np.random.default_rng(3)
    e = rng.normal(size=(20, 3)) * 0.2
    w = e + rng.normal(size=(20, 3)) * 0.2
    s = np.zeros((20, 3))
    m = np.array([-1.0, 1.0, 1.0])
    right = arm_angles_from_joints(s, e, w, "right").as_dict()
    left = arm_angles_from_joints(s, e * m, w * m, "left").as_dict()
    for name in right:
        assert np.allclose(right[name], left[name], equal_nan=True), name
